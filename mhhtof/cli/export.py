"""``mhhtof export``: a trained policy to one checked ONNX file + manifest (export/onnx_export.py)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from mhhtof.cli import app


@app.command("export")
def export(
    source: Path = typer.Argument(..., help="A run folder of `mhhtof train`, a model folder inside one (best/, "
                                  "final/, checkpoints/step_N/) or its model.zip."),
    out: Path = typer.Option(None, "-o", "--out", dir_okay=False, help="The .onnx file to write (its manifest "
                             "goes beside it as <stem>.manifest.json)."),
    which: str = typer.Option("best", "--which", help="For a run folder: best or final."),
    install_bundled: bool = typer.Option(False, "--install-bundled", help="Write the model as this build's "
                                         "bundled default of its profile (runtime/data/models/<profile>.onnx)."),
    profile: str = typer.Option(None, "--profile", help="Refuse a run of another profile (a check; the profile "
                                "always comes from the run)."),
    parity_steps: int = typer.Option(1000, "--parity-steps", min=1000, help="Steps of the parity check (SPEC §13: "
                                     "at least 1000, with episode resets)."),
    graph: str = typer.Option("lean", "--graph", help="The graph's form: lean (written node by node from the "
                              "weights, the fast default) or traced (torch's exporter; any module)."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
) -> None:
    """Export SOURCE's actor to ONNX after onnx.checker and the torch-vs-onnxruntime parity check passed.

    Exit status: 0 written; 1 a check failed (nothing written); 2 unusable arguments or source.
    """
    from mhhtof.cli.extras import require_train_extra

    require_train_extra("mhhtof export", modules=(("torch", "torch"), ("stable_baselines3", "stable-baselines3"),
                                                  ("sb3_contrib", "sb3-contrib"), ("gymnasium", "gymnasium"),
                                                  ("onnx", "onnx")))
    if (out is None) == (not install_bundled):
        typer.echo("error: give exactly one of -o FILE.onnx and --install-bundled", err=True)
        raise typer.Exit(2)
    if profile is not None and profile not in ("vehicle", "pedestrian"):
        typer.echo(f"error: unknown profile {profile!r}; choose vehicle or pedestrian", err=True)
        raise typer.Exit(2)
    from mhhtof.export.onnx_export import GRAPHS, ExportError, export_policy, install_bundled as install

    if graph not in GRAPHS:
        typer.echo(f"error: unknown graph form {graph!r}; choose one of {', '.join(GRAPHS)}", err=True)
        raise typer.Exit(2)
    from mhhtof.export.source import load_source

    try:
        src = load_source(source, which=which)
    except ValueError as error:
        typer.echo(f"error: {error}", err=True)
        raise typer.Exit(2) from None
    if profile is not None and src.profile != profile:
        typer.echo(f"error: {source} is a {src.profile} run, not {profile}", err=True)
        raise typer.Exit(2)
    from mhhtof.cli.evaluate import run_folder_of, untrained_best

    run_dir = run_folder_of(str(source))
    note = (untrained_best(str(source), run_dir, hint="--which final exports the model training ended with")
            if run_dir is not None and which == "best" else None)
    if note:
        typer.echo(note, err=True)
    try:
        if install_bundled:
            result = install(src, parity_steps=parity_steps, graph=graph)
        else:
            result = export_policy(src, out, parity_steps=parity_steps, graph=graph)
    except ExportError as error:
        typer.echo(f"error: export refused: {error}", err=True)
        raise typer.Exit(1) from None
    if as_json:
        typer.echo(json.dumps(result.as_record(), indent=2))
        return
    p = result.parity
    typer.echo(f"wrote {result.path} ({result.size_bytes} bytes, sha256 {result.sha256[:16]}...) and "
               f"{result.manifest_path.name}")
    typer.echo(f"  {src.variant}, {src.profile}, obs {src.obs_dim}, {graph} graph, {src.training_steps} training "
               f"steps, from {src.source_run}/{src.source_model}")
    typer.echo(f"  onnx.checker passed; parity over {p.steps} steps with {p.episode_starts} episode starts: "
               f"max |Δaction| {p.max_abs_action_diff:.2e} (runtime runner {p.max_abs_action_diff_runtime:.2e}), "
               f"tolerance {p.tolerance:g}")
