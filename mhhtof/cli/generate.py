"""``mhhtof generate-scenarios``: assistive CommonRoad scenarios (pedestrian profile) by family and seed."""

from __future__ import annotations

from pathlib import Path

import typer

from mhhtof.cli import app


@app.command("generate-scenarios")
def generate_scenarios(
    family: list[str] = typer.Option(None, "--family", help="sidewalk, crosswalk, narrow_passage, t_junction, "
                                     "crowd, shared_path, parked_obstacles, turning_cars or bus_stop (repeatable; "
                                     "default: all)."),
    seed: list[int] = typer.Option(None, "--seed", min=0, help="Seed (repeatable; default: 0). The difficulty "
                                   "level of crowd ... bus_stop is seed % 3 (0 easy, 1 medium, 2 hard)."),
    out: Path = typer.Option(Path("."), "--out", file_okay=False, help="Output folder."),
) -> None:
    """Write one CommonRoad XML file per family and seed into OUT."""
    from mhhtof.cli.extras import SCENARIO_MODULES, require_train_extra
    from mhhtof.trainer.scenario_generator import FAMILIES, JUPEDSIM_FAMILIES

    families = family or list(FAMILIES)
    for f in families:
        if f not in FAMILIES:
            raise typer.BadParameter(f"unknown family {f!r}; choose from {', '.join(FAMILIES)}",
                                     param_hint="--family")
    needs_jupedsim = any(f in JUPEDSIM_FAMILIES for f in families)
    require_train_extra("mhhtof generate-scenarios",
                        modules=SCENARIO_MODULES + ((("jupedsim", "jupedsim"),) if needs_jupedsim else ()))
    from mhhtof.trainer.scenario_generator import write_scenario

    for f in families:
        for s in seed or [0]:
            typer.echo(str(write_scenario(f, s, out)))
