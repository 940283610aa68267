"""``mhhtof record SCENARIO.xml -o FILE``: a compact recording the runtime replays without commonroad-io."""

from __future__ import annotations

from pathlib import Path

import typer

from mhhtof.cli import app


@app.command("record")
def record(
    scenario: Path = typer.Argument(..., exists=True, dir_okay=False, help="CommonRoad scenario (XML)."),
    output: Path = typer.Option(..., "-o", "--output", dir_okay=False, help="Recording to write (.npz)."),
    profile: str = typer.Option("pedestrian", help="Ego profile: pedestrian or vehicle."),
) -> None:
    """The planning context of SCENARIO (reference path, lane and planner corridors, speed limits, goal, its span
    and window, desired speed), its obstacle tracks and time step, as one .npz file (the environment's defaults)."""
    from mhhtof.cli.extras import SCENARIO_MODULES, require_train_extra

    require_train_extra("mhhtof record", modules=SCENARIO_MODULES)
    from mhhtof.trainer.recording_writer import recording_from_world
    from mhhtof.trainer.scenario_adapter import ScenarioError, load_scenario

    if profile not in ("pedestrian", "vehicle"):
        raise typer.BadParameter("profile must be 'pedestrian' or 'vehicle'", param_hint="--profile")
    try:
        world = load_scenario(scenario, profile)
    except ScenarioError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    rec = recording_from_world(world)
    rec.save(output)
    typer.echo(f"{output}: {rec.name} ({profile}), path {world.reference_path.length_m:.1f} m "
               f"[{world.route_source}], {rec.obstacle_ids.size} obstacles over {rec.n_track_steps} steps "
               f"of {rec.dt_s:g} s, goal steps {world.goal_time_steps[0]}-{world.goal_time_steps[1]}"
               + (f", dropped {', '.join(str(i) for i, _ in world.dropped_obstacles)}"
                  if world.dropped_obstacles else ""))
