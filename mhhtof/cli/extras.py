"""One-line answers for commands that need an optional extra which is not installed.

The base install is the device runtime (no torch, no commonroad). A trainer command run there must say, in one
line, which extra it needs, instead of a traceback from deep inside an import. ``require_train_extra`` looks the
modules up without importing them (``importlib.util.find_spec``), so the check costs nothing where they exist.
"""

from __future__ import annotations

import importlib.util

import typer

#: Import names the trainer's commands need, with the distribution that brings each.
TRAIN_MODULES: tuple[tuple[str, str], ...] = (
    ("torch", "torch"),
    ("stable_baselines3", "stable-baselines3"),
    ("sb3_contrib", "sb3-contrib"),
    ("gymnasium", "gymnasium"),
    ("commonroad", "commonroad-io"),
    ("commonroad_dc", "commonroad-drivability-checker"),
)


#: What the CommonRoad side of the trainer needs (scenarios, the environment, evaluation, recordings): no torch.
SCENARIO_MODULES: tuple[tuple[str, str], ...] = (
    ("gymnasium", "gymnasium"),
    ("commonroad", "commonroad-io"),
    ("commonroad_dc", "commonroad-drivability-checker"),
    ("commonroad_route_planner", "commonroad-route-planner"),
    ("tqdm", "tqdm"),
)


def missing_modules(modules: tuple[tuple[str, str], ...] = TRAIN_MODULES) -> list[str]:
    """Distributions of ``modules`` that cannot be imported here."""
    missing = []
    for module, dist in modules:
        try:
            found = importlib.util.find_spec(module) is not None
        except (ImportError, ValueError):  # a parent package missing, or a module blocked in sys.modules
            found = False
        if not found:
            missing.append(dist)
    return missing


def require_train_extra(command: str, modules: tuple[tuple[str, str], ...] = TRAIN_MODULES) -> None:
    """Exit with status 2 and one line on stderr when the train extra is not installed."""
    missing = missing_modules(modules)
    if missing:
        typer.echo(f"error: `{command}` needs the train extra ({', '.join(missing)} missing): "
                   "pip install 'mhhtof[train]'", err=True)
        raise typer.Exit(2)


__all__ = ["require_train_extra", "missing_modules", "TRAIN_MODULES", "SCENARIO_MODULES"]
