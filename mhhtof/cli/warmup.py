"""``mhhtof warmup``: compile every planner kernel and print the seconds it took."""

from __future__ import annotations

import typer

from mhhtof.cli import app


@app.command("warmup")
def warmup_command(
    profile: list[str] = typer.Option(["vehicle", "pedestrian"], "--profile", help="Profiles to warm up."),
) -> None:
    """Compile (or load from the Numba cache) every planner kernel."""
    from mhhtof.runtime.profiles import get_profile
    from mhhtof.runtime.warmup import warmup

    for name in profile:
        try:
            get_profile(name)
        except ValueError as exc:
            raise typer.BadParameter(str(exc)) from None
    seconds = warmup(tuple(profile))
    typer.echo(f"planner kernels ready in {seconds:.2f} s")
