"""``mhhtof evaluate``: one episode per scenario with a policy; SPEC §12 metrics, tables and plots."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer

from mhhtof.cli import app


def silence_native_leak_report() -> None:
    """pycrcc (nanobind) prints "leaked N instances" at interpreter exit; it is harmless (scenarios' NOTES.md)
    but buries the command's output, so stderr is closed right before the interpreter tears modules down."""
    import atexit
    import os

    def _close_stderr() -> None:
        try:
            sys.stderr.flush()
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 2)
        except OSError:
            pass

    atexit.register(_close_stderr)


@app.command("evaluate")
def evaluate(
    scenarios: list[Path] = typer.Option(None, "--scenarios", help="Scenario XML files or folders (several "
                                         "may follow one --scenarios). Default: the bundled assistive "
                                         "scenarios."),
    more: list[Path] = typer.Argument(None, hidden=True, help="Further scenario paths after --scenarios."),
    policy: str = typer.Option("fixed", "--policy", help="'fixed' (the fixed-weight planner) or an exported "
                               ".onnx policy."),
    profile: str = typer.Option(None, "--profile", help="vehicle or pedestrian (default: pedestrian for the "
                                "bundled scenarios, vehicle otherwise)."),
    out: Path = typer.Option(Path("mhhtof-eval"), "--out", file_okay=False, help="Output folder."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout."),
    plots: bool = typer.Option(True, "--plots/--no-plots", help="Write the per-scenario figures."),
    max_steps: int = typer.Option(None, "--max-steps", min=1, help="Cap each episode at this many cycles."),
) -> None:
    """Run POLICY on every scenario; write OUT/metrics.csv, OUT/metrics.md and OUT/<scenario>/*.png.

    The exit status is 1 when some scenario could not be evaluated (its row says why), 0 otherwise.
    """
    silence_native_leak_report()
    from tqdm import tqdm

    from mhhtof.trainer.env import scenario_files
    from mhhtof.trainer.evaluation import evaluate as run_evaluation

    paths = list(scenarios or []) + list(more or [])
    if not paths:
        from mhhtof.trainer.bundled import bundled_scenarios
        paths = bundled_scenarios()
        profile = profile or "pedestrian"
    profile = profile or "vehicle"
    if profile not in ("vehicle", "pedestrian"):
        raise typer.BadParameter(f"unknown profile {profile!r}; choose vehicle or pedestrian", param_hint="--profile")
    try:
        files = scenario_files(paths)
    except ValueError as error:
        raise typer.BadParameter(str(error), param_hint="--scenarios") from None

    bar = tqdm(total=len(files), desc="evaluate", unit="scenario", file=sys.stderr, disable=None)

    def progress(name: str) -> None:
        bar.set_postfix_str(name[:40])
        bar.update(1)

    try:
        report = run_evaluation(files, policy, profile, out_dir=out, plots=plots, max_steps=max_steps,
                                progress=progress)
    except ValueError as error:  # an unusable policy: nothing was evaluated
        bar.close()
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(2) from None
    bar.close()
    summary = report.as_json()
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
    else:
        typer.echo((out / "metrics.md").read_text())
        typer.echo(f"wrote {out / 'metrics.csv'}, {out / 'metrics.md'} and the per-scenario plots")
    if report.n_errors:
        raise typer.Exit(1)
