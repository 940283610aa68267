"""``mhhtof warmup``: compile every planner kernel and print the seconds it took."""

from __future__ import annotations

import typer

from mhhtof.cli import app


@app.command("warmup")
def warmup_command(
    profile: list[str] = typer.Option(["vehicle", "pedestrian"], "--profile", help="Profiles to warm up."),
    clear_cache: bool = typer.Option(False, "--clear-cache",
                                     help="Drop the cached kernels first (after editing a kernel module)."),
) -> None:
    """Compile (or load from the Numba cache) every planner kernel."""
    from mhhtof.runtime.profiles import get_profile
    from mhhtof.runtime.warmup import clear_cache as drop_cache
    from mhhtof.runtime.warmup import warmup

    for name in profile:
        try:
            get_profile(name)
        except ValueError as exc:
            raise typer.BadParameter(str(exc)) from None
    if clear_cache:
        typer.echo(f"removed {drop_cache()} cached kernel files")
    seconds = warmup(tuple(profile))
    typer.echo(f"planner kernels ready in {seconds:.2f} s")
