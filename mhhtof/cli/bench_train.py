"""``mhhtof bench train``: training steps per second including the PPO updates (benchmarks/train.py)."""

from __future__ import annotations

import json

import typer

from mhhtof.cli import bench_app


@bench_app.command("train")
def bench_train(
    json_output: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
    steps: int = typer.Option(4704, "--steps", min=64, help="Timed steps per workload (after one warm-up "
                              "rollout); the default is two 2352-step updates."),
    n_envs: list[int] = typer.Option([1, 2], "--n-envs", min=1, help="Environment counts (repeatable)."),
    profile: list[str] = typer.Option(["vehicle", "pedestrian"], "--profile", help="Profiles (repeatable)."),
    rollout: str = typer.Option("lean", "--rollout", help="lean: the fused rollout step mhhtof train uses; "
                                "stock: sb3-contrib's own RecurrentPPO loop (to compare)."),
    vec_env: str = typer.Option("local-first", "--vec-env", help="How 2 or more environments run: "
                                "local-first (mhhtof train's default) or subproc (SB3's SubprocVecEnv, to "
                                "compare)."),
) -> None:
    """LSTM-ResB learning on ZAM_Tjunction-1_119_T-1 (vehicle) and a bundled assistive scenario (pedestrian)."""
    from mhhtof.cli.extras import require_train_extra

    require_train_extra("mhhtof bench train")
    from mhhtof.benchmarks.train import run
    from mhhtof.cli.evaluate import silence_native_leak_report

    for name in profile:
        if name not in ("vehicle", "pedestrian"):
            raise typer.BadParameter(f"unknown profile {name!r}; choose vehicle or pedestrian", param_hint="--profile")
    if rollout not in ("lean", "stock"):
        raise typer.BadParameter(f"unknown rollout {rollout!r}; choose lean or stock", param_hint="--rollout")
    if vec_env not in ("local-first", "subproc"):
        raise typer.BadParameter(f"unknown vec env {vec_env!r}; choose local-first or subproc",
                                 param_hint="--vec-env")
    silence_native_leak_report()
    result = run(steps=steps, n_envs_list=tuple(n_envs), profiles=tuple(profile), rollout=rollout, vec_env=vec_env)
    if json_output:
        typer.echo(json.dumps(result, indent=2))
        return
    from rich.console import Console
    from rich.table import Table

    console = Console(width=max(Console().width, 110))
    table = Table(title="mhhtof train throughput: env steps/s including PPO updates (LSTM-ResB, Table 5 settings, "
                        f"{rollout} rollout, {vec_env} with 2+ environments)")
    for column in ("profile", "scenario", "envs", "steps", "seconds", "steps/s", "updates", "update share",
                   "steps per learner CPU s"):
        table.add_column(column, justify="right")
    for w in result["workloads"]:
        if w["skipped"]:
            table.add_row(w["profile"], "—", str(w["n_envs"]), "—", "—", "—", "—", "—", w["note"])
            continue
        table.add_row(w["profile"], w["scenario"], str(w["n_envs"]), str(w["steps"]), f"{w['seconds']:.1f}",
                      f"{w['steps_per_s']:.0f}", str(w["updates"]), f"{100 * w['update_share']:.0f} %",
                      f"{w['steps_per_learner_cpu_s']:.0f}")
    console.print(table)
    t = result["target"]
    met = "—" if t["met"] is None else ("yes" if t["met"] else "NO")
    console.print(f"target: >= {t['steps_per_s_min']:.0f} steps/s, vehicle, 2 environments — met: {met}")
    m = result["machine"]
    console.print(f"machine: {m['cpu']}, {m['logical_cores']} logical cores, load {m['load_avg_1min_at_start']}")
