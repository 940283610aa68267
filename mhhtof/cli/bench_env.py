"""``mhhtof bench env``: environment steps per second with the fixed-weight policy (benchmarks/env.py)."""

from __future__ import annotations

import json

import typer

from mhhtof.cli import bench_app


@bench_app.command("env")
def bench_env(
    json_output: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
    steps: int = typer.Option(600, "--steps", min=10, help="Timed steps per workload (after a warm-up episode)."),
) -> None:
    """Steps/s of the training environment on ZAM_Tjunction-1_119_T-1 and a bundled assistive scenario, one core."""
    from mhhtof.benchmarks.env import run
    from mhhtof.cli.evaluate import silence_native_leak_report

    silence_native_leak_report()
    result = run(steps=steps)
    if json_output:
        typer.echo(json.dumps(result, indent=2))
        return
    from rich.console import Console
    from rich.table import Table

    console = Console(width=max(Console().width, 130))
    table = Table(title="MhhtofEnv.step, fixed-weight policy, one core")
    for column in ("workload", "steps", "median ms", "p90 ms", "steps/s (median)", "steps/s (total)",
                   "planner", "collision checks", "rest"):
        table.add_column(column, justify="right")
    for w in result["workloads"]:
        if w["skipped"]:
            table.add_row(w["name"], "—", "—", "—", "—", "—", "—", "—", w["note"])
            continue
        table.add_row(w["name"], str(w["steps"]), f"{w['step_ms_median']:.3f}", f"{w['step_ms_p90']:.3f}",
                      f"{w['steps_per_s_median']:.0f}", f"{w['steps_per_s_throughput']:.0f}",
                      f"{100 * w['share_planner']:.0f} %", f"{100 * w['share_collision_checks']:.0f} %",
                      f"{100 * w['share_rest']:.0f} %")
    console.print(table)
    t = result["target"]
    met = "—" if t["met"] is None else ("yes" if t["met"] else "NO")
    console.print(f"target: >= {t['steps_per_s_tjunction_min']:.0f} steps/s on the T-junction — met: {met}")
    m = result["machine"]
    console.print(f"machine: {m['cpu']}, {m['logical_cores']} logical cores, pinned to core {m['pinned_core']}, "
                  f"load {m['load_avg_1min_at_start']}")
