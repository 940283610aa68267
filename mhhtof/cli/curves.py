"""``mhhtof curves RUN_DIR...``: SPEC §11 learning-curve metrics (Tables 6/7 layout) and the curves' plot."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from mhhtof.cli import app


@app.command("curves")
def curves_command(
    run_dirs: list[Path] = typer.Argument(..., help="Run folders of `mhhtof train` (several seeds of a variant "
                                          "are averaged; variants and profiles are told apart by config.json)."),
    out: Optional[Path] = typer.Option(Path("curves.png"), "--out", dir_okay=False,
                                       help="The plot (PNG); --no-plot to skip it."),
    plot: bool = typer.Option(True, "--plot/--no-plot", help="Write the plot."),
    as_json: bool = typer.Option(False, "--json", help="Print the metrics as JSON instead of the tables."),
) -> None:
    """CS, FP, CP, PR, MR, NF of the mean validation reward and episode length, mean ± std over seeds."""
    from mhhtof.trainer.curves import curves_report, group_runs, load_run, metrics_table

    runs = []
    for run_dir in run_dirs:
        try:
            runs.append(load_run(run_dir))
        except (FileNotFoundError, ValueError, KeyError) as error:
            typer.echo(f"error: {run_dir}: {error}", err=True)
            raise typer.Exit(2) from None
    groups = group_runs(runs)
    if as_json:
        typer.echo(json.dumps(curves_report(groups), indent=2))
    else:
        typer.echo(metrics_table(groups, "reward"))
        typer.echo("")
        typer.echo(metrics_table(groups, "length"))
    if plot and out is not None:
        from mhhtof.cli.extras import missing_modules

        if missing_modules((("matplotlib", "matplotlib"),)):
            typer.echo("error: the plot needs matplotlib (in the train extra): pip install 'mhhtof[train]', "
                       "or pass --no-plot", err=True)
            raise typer.Exit(2)
        from mhhtof.trainer.curve_plot import plot_curves

        path = plot_curves(groups, out)
        if not as_json:
            typer.echo(f"\nwrote {path}")


__all__ = ["curves_command"]
