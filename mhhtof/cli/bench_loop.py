"""``mhhtof bench loop``: latency of the real-time loop on 2 CPUs, one of them loaded (benchmarks/loop.py)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Optional

import typer

from mhhtof.cli import bench_app


@bench_app.command("loop")
def bench_loop(
    cycles: int = typer.Option(10_000, "--cycles", min=1, help="Cycles of the 10 Hz run of each workload "
                                                               "(10,000 take 1000 s each)."),
    fast_cycles: int = typer.Option(10_000, "--fast-cycles", min=1, help="Cycles of the as-fast-as-possible run."),
    soak_cycles: int = typer.Option(100_000, "--soak-cycles", min=0, help="Fast cycles of the memory soak (0: none)."),
    profile: str = typer.Option("vehicle", help="Workload scene: vehicle (bench planner's) or pedestrian."),
    workload: list[str] = typer.Option([], "--workload", help="Only these workloads (e.g. vehicle-800)."),
    model: Optional[Path] = typer.Option(None, "--model", exists=True, dir_okay=False,
                                         help="ONNX weight policy to run in the cycle (default: fixed weights)."),
    budget_ms: float = typer.Option(20.0, "--budget-ms", min=0.5, help="The planner's budget per cycle [ms] "
                                    "(LoopConfig.budget_ms; the anytime planner cuts stage 2 and shrinks the "
                                    "cluster to fit it, and the JSON counts the cycles it cut)."),
    no_busy: bool = typer.Option(False, "--no-busy", help="Leave the second CPU idle."),
    no_first_cue: bool = typer.Option(False, "--no-first-cue", help="Skip the start-to-first-cue measurement."),
    kernels: str = typer.Option("auto", "--kernels",
                                help="Planner kernels: auto (the ahead-of-time build when fresh, else the JIT), "
                                     "jit, aot."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """p50 / p99 / p99.9 / max per stage, deadline misses, memory, CPU share, soak, start to first cue."""
    from mhhtof.benchmarks.loop import LoopBenchConfig, run_subprocess
    from mhhtof.runtime import kernel_backend

    want = os.environ.get(kernel_backend.ENV) or kernels
    if want == "aot" and kernel_backend.find_build()[0] is None:
        typer.echo(f"error: kernels: aot requested but {kernel_backend.find_build()[1]}", err=True)
        raise typer.Exit(2)

    try:
        bench = LoopBenchConfig(cycles=cycles, fast_cycles=fast_cycles, soak_cycles=soak_cycles, profile=profile,
                                budget_ms=budget_ms,
                                busy_cpu=not no_busy, model=None if model is None else str(model),
                                first_cue=not no_first_cue, workloads=tuple(workload), kernels=kernels)
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    result = run_subprocess(bench)
    if as_json:
        typer.echo(json.dumps(result))
        return
    typer.echo(f"cpus {result['cpus']} (loop on {result['loop_cpu']}, busy {result['busy_cpu']}), "
               f"policy {result['policy']}, kernels {result['kernels_source']}, torch loaded "
               f"{result['torch_loaded']}, rss {result['rss_mb']} MB "
               f"(peak {result['rss_peak_mb']} MB)")
    for w in result["workloads"]:
        for label in ("timed", "fast"):
            r = w[label]
            typer.echo(f"{w['name']:16s} {label:5s} {r['cycles']:7d} cycles  cycle p50 {r['cycle_ms_p50']:.3f} "
                       f"p99 {r['cycle_ms_p99']:.3f} p99.9 {r['cycle_ms_p999']:.3f} max {r['cycle_ms_max']:.3f} ms  "
                       f"misses {r['deadline_misses']}  cpu {r['cpu_share']}  {r['cycles_per_s']} cycles/s  "
                       f"budget-cut {r['budget_cut_cycles']}  candidates p50 {r['candidates_generated_p50']}")
        for stage, s in w["timed"]["stages_ms"].items():
            if s["n"]:
                typer.echo(f"    {stage:12s} p50 {s['p50']:.3f}  p99 {s['p99']:.3f}  p99.9 {s['p999']:.3f}  "
                           f"max {s['max']:.3f} ms")
    if "soak" in result:
        s = result["soak"]
        typer.echo(f"soak {s['cycles']} cycles: rss {s['rss_mb_before']} -> {s['rss_mb_after']} MB "
                   f"(+{s['rss_growth_mb']} MB), p99 {s['cycle_ms_p99']} ms")
    if "start_to_first_cue" in result:
        typer.echo(f"start to first cue: {result['start_to_first_cue']}")
