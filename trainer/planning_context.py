"""ScenarioWorld (commonroad) -> PlanningContext (numpy only): what the environment and a recording plan with.

The commonroad-dependent parts stay on this side: the scenario's reference path and lane corridor
(``scenario_adapter``), the route's MAX_SPEED signs (``speed_limits``) and the parsed goal (``goal_parser``).
``runtime/planning_context.py`` shapes the planner corridor and measures the goal's span from them, the same
code the device runs on a recording.
"""

from __future__ import annotations

from mhhtof.runtime.planning_context import CorridorShaping, PlanningContext
from mhhtof.runtime.profiles import EgoProfile, get_profile
from mhhtof.runtime.scenario_tracks import ObstacleTracks
from mhhtof.trainer.env_config import EnvConfig
from mhhtof.trainer.scenario_adapter import ScenarioWorld


def world_tracks(world: ScenarioWorld) -> ObstacleTracks:
    """The world's obstacle tracks (its read-only arrays, not copied)."""
    return ObstacleTracks(states=world.obstacle_states, valid=world.obstacle_valid, static=world.obstacle_static,
                          length_m=world.obstacle_length_m, width_m=world.obstacle_width_m,
                          types=world.obstacle_types, dt_s=float(world.dt_s))


def context_from_world(world: ScenarioWorld, env_config: EnvConfig | None = None,
                       profile: EgoProfile | None = None,
                       shaping: CorridorShaping | None = None) -> PlanningContext:
    """The planning context of ``world``: its path, lane corridor (as ``lane_corridor``), goal, desired speed,
    speed limits and tracks; the planner corridor shaped with ``shaping`` (default: ``env_config``'s, itself
    defaulting to ``EnvConfig()``). ``profile``: the ego profile (default: the one the world was built for;
    it must be that one)."""
    prof = profile if profile is not None else get_profile(world.profile)
    if prof.name != world.profile:
        raise ValueError(f"the world was built for the {world.profile!r} profile, not {prof.name!r}")
    if shaping is None:
        shaping = (env_config if env_config is not None else EnvConfig()).corridor_shaping(prof)
    return PlanningContext.build(
        name=world.name, profile=prof, dt_s=float(world.dt_s), reference_path=world.reference_path,
        lane_corridor=world.corridor, goal=world.goal, goal_s_m=world.goal_s_m,
        v_desired_mps=float(world.v_desired_mps), tracks=world_tracks(world), initial_state=world.initial_state,
        shaping=shaping, speed_limit_mps=world.speed_limit_mps, speed_limit_from_sign=world.speed_limit_from_sign)


__all__ = ["context_from_world", "world_tracks"]
