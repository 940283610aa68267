"""``mhhtof bench policy``: per-step latency of the policy, onnxruntime vs torch eager vs SB3 (benchmarks/policy.py)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from mhhtof.cli import bench_app


@bench_app.command("policy")
def bench_policy(
    json_output: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
    run_dir: Path = typer.Option(None, "--run", help="A training run folder (or checkpoint) to measure; default: "
                                 "a freshly initialised LSTM-ResB."),
    variant: str = typer.Option("lstm-resb", "--variant", help="Variant of the freshly initialised model."),
    ort_steps: int = typer.Option(20_000, "--ort-steps", min=100, help="Timed onnxruntime steps per round."),
    torch_steps: int = typer.Option(5_000, "--torch-steps", min=100, help="Timed torch eager steps per round."),
    sb3_steps: int = typer.Option(2_000, "--sb3-steps", min=100, help="Timed SB3 predict steps per round."),
    rounds: int = typer.Option(3, "--rounds", min=1, help="Interleaved rounds; each runner's quietest is reported."),
    core: int = typer.Option(None, "--core", help="CPU core to pin to (default: the highest allowed)."),
) -> None:
    """Latency per policy step (p50, p99, max in µs) of the runners of one model (onnxruntime on the export's graph
    and on the traced graph, torch eager, SB3), their ratios and load times."""
    from mhhtof.cli.extras import require_train_extra

    require_train_extra("mhhtof bench policy", modules=(("torch", "torch"), ("stable_baselines3", "stable-baselines3"),
                                                        ("sb3_contrib", "sb3-contrib"), ("gymnasium", "gymnasium"),
                                                        ("onnx", "onnx")))
    from mhhtof.benchmarks.policy import run

    try:
        result = run(run_dir=run_dir, variant=variant, ort_steps=ort_steps, torch_steps=torch_steps,
                     sb3_steps=sb3_steps, rounds=rounds, core=core)
    except ValueError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(2) from None
    if json_output:
        typer.echo(json.dumps(result, indent=2))
        return
    from rich.console import Console
    from rich.table import Table

    console = Console(width=max(Console().width, 100))
    m = result["model"]
    table = Table(title=f"policy step latency, one core: {m['variant']} ({m['label']}), obs {m['obs_dim']}, "
                        f"H {m['hidden_size']}")
    for column in ("runner", "p50 µs", "p99 µs", "max µs", "CPU p50 / p99 µs", "p50 ÷ ort", "p99 ÷ ort", "load ms"):
        table.add_column(column, justify="right")
    r = result
    rows = (("onnxruntime (device)", "ort", "1.0", "1.0", f"{r['ort_load_ms']:.1f}"),
            ("onnxruntime, traced graph", "ort_traced", f"{r['traced_over_ort_p50']:.2f}",
             f"{r['ort_traced_us_p99'] / r['ort_us_p99']:.2f}", f"{r['ort_traced_load_ms']:.1f}"),
            ("torch eager", "torch", f"{r['torch_over_ort_p50']:.1f}", f"{r['torch_over_ort_p99']:.1f}", "—"),
            ("SB3 predict", "sb3", f"{r['sb3_over_ort_p50']:.1f}", f"{r['sb3_over_ort_p99']:.1f}",
             f"{r['sb3_load_ms']:.1f}"),
            ("reference: fixed work (host jitter)", "reference", f"{r['reference_us_p50'] / r['ort_us_p50']:.2f}",
             f"{r['reference_us_p99'] / r['ort_us_p99']:.2f}", "—"))
    for label, key, ratio50, ratio99, load in rows:
        table.add_row(label, f"{r[key + '_us_p50']:.1f}", f"{r[key + '_us_p99']:.1f}", f"{r[key + '_us_max']:.0f}",
                      f"{r[key + '_cpu_us_p50']:.1f} / {r[key + '_cpu_us_p99']:.1f}", ratio50, ratio99, load)
    console.print(table)
    t = r["targets"]
    console.print(f"targets: ort p99 <= {t['ort_us_p99_max']:.0f} µs — {'met' if t['ort_p99_met'] else 'NOT met'}; "
                  f">= {t['speedup_vs_torch_min']:.0f}x torch eager (p50) — {'met' if t['speedup_met'] else 'NOT met'}")
    console.print(f"p99 / p50: ort {r['ort_p99_over_p50']:.2f}, the same length of fixed work "
                  f"{r['reference_p99_over_p50']:.2f} (what this host does to any step that long)")
    mach = r["machine"]
    console.print(f"runners agree to {r['agreement_max_abs_action_diff']:.1e}; machine: {mach['cpu']}, core "
                  f"{mach['pinned_core']}, load {mach['load_avg_1min_at_start']}")
