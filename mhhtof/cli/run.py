"""``mhhtof run``: the main job — the real-time loop on a recording against the device (simulated by default).

With no arguments: the bundled assistive recording (the crosswalk scenario, pedestrian profile) replayed closed
loop at 10 Hz with the bundled pedestrian model (the fixed weights while the build has none), against the device
simulator on a pseudo-terminal; a live status line, a summary, and in ``--out``: ``telemetry.jsonl`` (one line
per cycle), ``summary.json``, ``cues.csv`` and, where matplotlib is installed (the train extra), the trajectory
with the cues along it (``trajectory.png``) and the cue timeline (``cues.png``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from mhhtof.cli import app


@app.command("run")
def run_command(
    port: Optional[str] = typer.Option(None, "--port", help="Serial port of a real belt (default: the device "
                                                            "simulator on a pseudo-terminal)."),
    recording: Optional[Path] = typer.Option(None, "--recording", dir_okay=False,
                                             help="A recording (.npz, `mhhtof record`) to replay (default: the "
                                                  "bundled one)."),
    scenario: Optional[Path] = typer.Option(None, "--scenario", exists=True, dir_okay=False,
                                            help="A CommonRoad scenario (.xml) to record and replay (needs the "
                                                 "train extra)."),
    profile: str = typer.Option("pedestrian", "--profile", help="Ego profile of a --scenario (pedestrian or "
                                                                "vehicle); a recording carries its own."),
    model: Optional[Path] = typer.Option(None, "--model", dir_okay=False,
                                         help="ONNX weight policy (SPEC §13; default: the bundled model of the "
                                              "profile, else the fixed weights)."),
    fixed: bool = typer.Option(False, "--fixed", help="Plan with the fixed weights lambda_0, no policy."),
    rate: float = typer.Option(10.0, "--rate", min=0.5, max=200.0, help="Cycle rate [Hz]."),
    budget: float = typer.Option(20.0, "--budget-ms", "--budget", min=0.1, max=1000.0,
                                help="Planner budget per cycle [ms] (--budget: the same, the older name)."),
    duration: Optional[float] = typer.Option(None, "--duration", min=0.1,
                                             help="Stop after this much time [s] (default: at the goal, or the "
                                                  "goal's window plus 2 s)."),
    out: Path = typer.Option(Path("mhhtof-run"), "--out", file_okay=False, help="Output folder."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as one JSON object."),
    quiet: bool = typer.Option(False, "--quiet", help="No live status line."),
    kernels: str = typer.Option("auto", "--kernels",
                                help="Planner kernels: auto (the ahead-of-time build of `mhhtof warmup --aot` "
                                     "when it is fresh, else the Numba JIT), jit, aot. $MHHTOF_KERNELS overrides."),
) -> None:
    """Run the device loop: plan, guide and send cues in real time on a replayed recording."""
    from mhhtof.runtime import kernel_backend

    try:                                      # before anything imports the kernels
        kernel_backend.select(kernels)
    except (kernel_backend.AotUnavailable, ValueError) as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(2) from None
    from mhhtof.cli.run_job import RunError, RunOptions, run_job

    if recording is not None and scenario is not None:
        raise typer.BadParameter("give --recording or --scenario, not both")
    if model is not None and fixed:
        raise typer.BadParameter("give --model or --fixed, not both")
    if profile not in ("pedestrian", "vehicle"):
        raise typer.BadParameter("profile must be 'pedestrian' or 'vehicle'", param_hint="--profile")
    options = RunOptions(port=port, recording=recording, scenario=scenario, profile=profile, model=model,
                         fixed=fixed, rate_hz=rate, budget_ms=budget, duration_s=duration, out=out,
                         live=not (quiet or as_json))
    try:
        summary = run_job(options, echo=None if as_json else typer.echo)
    except RunError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(2) from None
    if as_json:
        typer.echo(json.dumps(summary))
    if summary.get("cues_mismatched"):
        raise typer.Exit(1)
