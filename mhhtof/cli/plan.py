"""``mhhtof plan``: plan one cycle on the built-in demo or on a planning-input JSON file.

The input schema is documented in ``mhhtof.runtime.plan_input``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from mhhtof.cli import app

_COLUMNS = ("t", "x", "y", "theta", "v", "a", "kappa", "yaw_rate")


@app.command("plan")
def plan_command(
    demo: bool = typer.Option(False, "--demo", help="Plan on the built-in demo (curved path, a few obstacles)."),
    input_file: Optional[Path] = typer.Option(None, "--input", help="Planning input JSON (see plan_input.py)."),
    profile: Optional[str] = typer.Option(None, "--profile", help="vehicle | pedestrian (overrides the input)."),
    budget_ms: Optional[float] = typer.Option(None, "--budget-ms", help="Stage-2 time budget [ms]; none = all."),
    out: Optional[Path] = typer.Option(None, "--out", help="Save the chosen trajectory as CSV."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
) -> None:
    """Plan once and print the chosen trajectory, its costs, counts and timings."""
    import numpy as np

    from mhhtof.runtime import kernel_backend

    kernel_backend.select("auto")             # the ahead-of-time kernels when built and fresh, else the JIT
    from mhhtof.runtime.plan_input import demo_input, load_input, parse_input
    from mhhtof.runtime.planner import Planner
    from mhhtof.runtime.warmup import warmup

    if demo == (input_file is not None):
        raise typer.BadParameter("give exactly one of --demo or --input FILE")
    if profile is not None and profile not in ("vehicle", "pedestrian"):
        raise typer.BadParameter(f"--profile must be vehicle or pedestrian, got {profile!r}")
    try:
        if demo:
            inp = parse_input(demo_input(profile or "vehicle"), profile)
        else:
            inp = load_input(input_file, profile)
    except ValueError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(code=2) from None
    budget = budget_ms if budget_ms is not None else inp.budget_ms
    if budget is not None and not budget > 0:
        typer.echo("error: --budget-ms must be > 0", err=True)
        raise typer.Exit(code=2)
    compile_s = warmup((inp.config.profile.name,))
    planner = Planner(inp.config, inp.reference_path, inp.corridor)
    result = planner.new_result()
    status = planner.plan(inp.ego, inp.obstacles, inp.weights, result, budget_ms=budget,
                          v_desired_mps=inp.v_desired_mps)
    if out is not None:
        np.savetxt(out, result.trajectory, delimiter=",", header=",".join(_COLUMNS), comments="", fmt="%.6f")
    counts = {"n_candidates": result.n_candidates, "n_feasible": result.n_feasible,
              "n_evaluated": result.n_evaluated, "n_collision_free": result.n_collision_free,
              "n_obstacles": result.n_obstacles}
    timings = {"total_ms": result.time_ms_total, "generate_ms": result.time_ms_generate,
               "stage1_ms": result.time_ms_stage1, "stage2_ms": result.time_ms_stage2,
               "warmup_s": compile_s, "kernels": kernel_backend.active()}
    if as_json:
        payload = {"status": status.name, "status_code": int(status), "profile": inp.config.profile.name,
                   "replanned": result.replanned, "complexity": result.complexity, "alpha_p": result.alpha_p,
                   "trajectory": {"columns": list(_COLUMNS), "rows": result.trajectory.round(6).tolist()},
                   "costs": result.cost_breakdown(), "counts": counts, "timings": timings}
        typer.echo(json.dumps(payload, allow_nan=False))
        return
    from rich.console import Console
    from rich.table import Table

    console = Console()
    console.print(f"[bold]status[/bold] {status.name}  profile {inp.config.profile.name}  "
                  f"candidates {counts['n_candidates']}  feasible {counts['n_feasible']}  "
                  f"collision-free {counts['n_collision_free']}  obstacles {counts['n_obstacles']}")
    costs = result.cost_breakdown()
    names = ("AE", "JM", "VO", "OPP", "RFP", "SC")
    console.print("phi " + "  ".join(f"{n}={v:.3g}" for n, v in zip(names, costs["phi"])))
    console.print(" ".join(f"{k}={v:.4g}" if v is not None else f"{k}=n/a"
                           for k, v in costs.items() if k != "phi"))
    console.print(f"time {timings['total_ms']:.3f} ms (generate {timings['generate_ms']:.3f}, stage 1 "
                  f"{timings['stage1_ms']:.3f}, stage 2 {timings['stage2_ms']:.3f}); warm-up {compile_s:.2f} s")
    table = Table(*_COLUMNS)
    for row in result.trajectory[::5]:
        table.add_row(*(f"{v:.3f}" for v in row))
    console.print(table)
    if out is not None:
        console.print(f"trajectory saved to {out}")
