"""``mhhtof warmup``: compile every planner kernel and print the seconds it took; ``--aot`` also builds the
ahead-of-time extension the device loop runs on without Numba (runtime/aot_build.py)."""

from __future__ import annotations

import typer

from mhhtof.cli import app


@app.command("warmup")
def warmup_command(
    profile: list[str] = typer.Option(["vehicle", "pedestrian"], "--profile", help="Profiles to warm up."),
    clear_cache: bool = typer.Option(False, "--clear-cache",
                                     help="Drop the cached kernels first (after editing a kernel module)."),
    aot: bool = typer.Option(False, "--aot", help="Then build the ahead-of-time kernel extension (needs a C "
                                                  "compiler; minutes) into ~/.cache/mhhtof/kernels-aot "
                                                  "($MHHTOF_CACHE/kernels-aot)."),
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
    from mhhtof.runtime import kernel_backend

    kernel_backend.select("jit")              # this process compiles with the JIT
    seconds = warmup(tuple(profile))
    typer.echo(f"planner kernels ready in {seconds:.2f} s")
    if aot:
        from mhhtof.runtime.aot_build import build_subprocess

        ok, line = build_subprocess()
        typer.echo(line if ok else f"kernels: jit ({line})")
        if not ok:
            raise typer.Exit(1)
