"""``mhhtof reproduce``: train the variants of a budget over seeds, evaluate them and the fixed-weight planner on
held-out scenarios, and write REPORT.md with the paper's tables and figures (trainer/reproduce/)."""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import Optional

import typer

from mhhtof.cli import app


@app.command("reproduce")
def reproduce_command(
    budget: str = typer.Option("smoke", "--budget", help="smoke (minutes: a test of the pipeline), small (a "
                               "working day on 2 cores) or full (the paper's); trainer/reproduce/budgets.py."),
    out: Path = typer.Option(..., "--out", file_okay=False, help="Output folder: runs/, eval/, figures/, the CSV "
                             "files and REPORT.md. Run it again to resume an interrupted sweep."),
    runs: Optional[Path] = typer.Option(None, "--runs", file_okay=False, help="Use the run folders "
                                        "<profile>-<variant>-s<seed> in this folder instead of OUT/runs (finished "
                                        "ones are never retrained, unfinished ones resumed unless --report-only; "
                                        "one changed in the last 10 minutes is left alone as in training)."),
    report_only: bool = typer.Option(False, "--report-only", help="Train nothing: evaluate and report the run "
                                     "folders as they are."),
    include_unfinished: bool = typer.Option(False, "--include-unfinished", help="Report the best model so far of "
                                            "runs that have not finished too (default: the tables use finished "
                                            "runs only; the Runs table lists all)."),
    ray_address: Optional[str] = typer.Option(None, "--ray-address", help="Run the tasks as Ray remote tasks on "
                                              "this cluster ('auto', 'ray://HOST:10001', ...; 'local' starts one "
                                              "here). Needs the ray extra."),
    workers: int = typer.Option(1, "--workers", min=1, help="Local processes for the tasks (default 1: a "
                                "training run already uses 2 environment processes)."),
    variants: list[str] = typer.Option(None, "--variants", help="Variants instead of the budget's (repeatable)."),
    profiles: list[str] = typer.Option(None, "--profiles", help="Profiles instead of the budget's (repeatable)."),
    seeds: Optional[int] = typer.Option(None, "--seeds", min=1, help="Seeds 0..N-1 instead of the budget's."),
    scenario_cache: Optional[Path] = typer.Option(None, "--scenario-cache", file_okay=False,
                                                  help="Cache of generated pedestrian scenarios."),
) -> None:
    """Train, evaluate and report (OUT/REPORT.md); the exit status is 1 when a task failed (the report says
    which), 2 for bad input."""
    from mhhtof.cli.extras import require_train_extra

    require_train_extra("mhhtof reproduce")
    from mhhtof.cli.evaluate import silence_native_leak_report

    silence_native_leak_report()
    from mhhtof.trainer.reproduce.budgets import get_budget
    from mhhtof.trainer.reproduce.executors import make_executor
    from mhhtof.trainer.reproduce.pipeline import reproduce
    from mhhtof.trainer.training_data import NoScenariosError
    from mhhtof.trainer.variants import get_variant

    try:
        chosen = get_budget(budget).with_choices(tuple(variants or ()), tuple(profiles or ()), seeds)
        for name in chosen.variants:
            get_variant(name)
    except ValueError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(2) from None
    if runs is not None and not runs.is_dir():
        typer.echo(f"error: --runs {runs}: not a folder", err=True)
        raise typer.Exit(2)
    command = _command_line(budget, out, runs, report_only, ray_address, workers, variants, profiles, seeds,
                            scenario_cache, include_unfinished)
    try:
        executor = make_executor(workers, ray_address)
    except RuntimeError as error:  # ray missing, or the cluster cannot be reached
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(2) from None
    except Exception as error:  # ray.init's own errors (ConnectionError, ...)
        typer.echo(f"error: --ray-address {ray_address}: {type(error).__name__}: {error}", err=True)
        raise typer.Exit(2) from None
    try:
        result = reproduce(chosen, out, executor, runs_root=runs, report_only=report_only,
                           scenario_cache=scenario_cache, command=command, include_unfinished=include_unfinished)
    except NoScenariosError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(2) from None
    finally:
        executor.close()
    typer.echo(f"wrote {result.report}")
    if result.failures:
        for failure in result.failures:
            typer.echo(f"failed: {failure.get('run') or failure.get('label')}: {failure.get('error')}", err=True)
        raise typer.Exit(1)


def _command_line(budget, out, runs, report_only, ray_address, workers, variants, profiles, seeds,
                  scenario_cache, include_unfinished=False) -> str:
    """The invocation as one shell line (for the report), from the parsed options."""
    parts = ["mhhtof", "reproduce", "--budget", budget, "--out", str(out)]
    if runs is not None:
        parts += ["--runs", str(runs)]
    if report_only:
        parts.append("--report-only")
    if include_unfinished:
        parts.append("--include-unfinished")
    if ray_address:
        parts += ["--ray-address", ray_address]
    if workers != 1:
        parts += ["--workers", str(workers)]
    for name in variants or ():
        parts += ["--variants", name]
    for name in profiles or ():
        parts += ["--profiles", name]
    if seeds is not None:
        parts += ["--seeds", str(seeds)]
    if scenario_cache is not None:
        parts += ["--scenario-cache", str(scenario_cache)]
    return shlex.join(parts)


__all__ = ["reproduce_command"]
