"""The one command line, ``mhhtof``.

Each part of the project adds its subcommands in a module of this package and is listed in
``_COMMAND_MODULES``. Command modules import their heavy dependencies (numba kernels, torch,
commonroad-io) inside the command functions, so ``mhhtof --help`` stays fast and the runtime
commands never import the trainer's stack.
"""

from __future__ import annotations

import importlib

import typer

app = typer.Typer(
    name="mhhtof",
    help="Assistive trajectory planner (MHHTOF): run the device loop, plan, evaluate, train, export, benchmark; "
         "the serial link and its device simulator.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
bench_app = typer.Typer(help="Benchmarks, side by side with the anchors; reports ratios and percentiles.",
                        no_args_is_help=True)
app.add_typer(bench_app, name="bench")

# Modules that register commands on `app` or `bench_app` when imported.
_COMMAND_MODULES: tuple[str, ...] = (
    "link",
    "device_sim",
    "bench_link",
    "bench_planner",
    "record",
    "generate",
    "evaluate",
    "bench_env",
    "bench_train",
    "train",
    "curves",
    "reproduce",
    "export",
    "bench_policy",
    "plan",
    "warmup",
    "run",
    "bench_loop",
)


def _register() -> None:
    for name in _COMMAND_MODULES:
        importlib.import_module(f"{__name__}.{name}")


def main() -> None:
    _register()
    app()
