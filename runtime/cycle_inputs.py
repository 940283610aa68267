"""Per cycle: exactly what ``Planner.plan`` and the policy's observation get (numpy only; issue 11).

The training environment (``trainer/env.py``) and the runtime loop both call :class:`CycleInputs`, so a
policy trained in the environment sees on the device the observation it was trained on, and the planner gets
the inputs it got in training: same corridor, same target speed, same stop position, same speed limit, same
obstacle arrays, bit for bit (``tests/runtime/test_cycle_inputs.py`` checks it on real scenarios against a
saved and reloaded recording).

One cycle at scenario step ``time_step`` (the scenario time is ``time_step * context.dt_s``) with the ego state
``ego``:

* :meth:`CycleInputs.locate`: (s, d) of the ego on the reference path;
* :meth:`CycleInputs.planner_inputs`: the obstacles' predictions (the context's tracks sampled at the
  planner's dt, ``runtime/scenario_tracks.py``, or the ``ObstacleSet`` a perception stack gives), the cycle
  time ``t_s``, and from the goal approach (``runtime/goal_approach.py``) the target speed, the stop position
  and the speed limit (the goal approach chooses them from a bend-aware travel-time estimate: late -> hurry;
  early with standing allowed -> drive to the goal centre, stop and wait; early with a positive speed floor ->
  a slower cruise that arrives as the window opens; on time -> cruise; no position goal -> the desired speed
  capped by the goal's speed top);
* :meth:`CycleInputs.observation_inputs`: the observation's geometric features: heading relative to the path,
  distance to the goal along the path, time to the window's end, the goal flag (every goal condition but the
  time holds), the footprint's clearance to the lane corridor's edges and to the nearest obstacle;
* :meth:`CycleInputs.fill_observation`: those, the ego's motion, the previous plan's candidate statistics and
  the current weights into the observation vector (``runtime/observation.py``).

The order of a cycle (SPEC §14; the environment does the same, one step = one cycle): the state arrives ->
``observation_inputs`` + ``fill_observation`` with the PREVIOUS cycle's ``PlanResult`` -> policy -> weights ->
``planner_inputs`` -> ``Planner.plan``. :meth:`CycleInputs.at` computes both input sets of one state at once.
The environment's first observation of an episode carries the statistics of a plan made at the initial state
with the default weights, after which it calls ``Planner.reset()`` (so the first executed cycle plans afresh);
a loop that wants the training's first observation does the same.

Time. ``time_step`` counts scenario steps (``context.dt_s``); the environment passes whole steps, one per cycle.
A replay at another rate may pass fractional steps (the tracks are interpolated); a whole step computed in
floats (0.3 / 0.1) counts as that step, but only a whole number keeps ``t_s = time_step * dt_s`` bit-identical
to the environment's.

Allocation: the cycle allocates small arrays (the obstacle predictions, the covariance model); the
observation is written into a preallocated array.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.goal_approach import GoalApproach
from mhhtof.runtime.kernels.layout import G_HALF_LENGTH, G_HALF_WIDTH
from mhhtof.runtime.observation import ObservationConfig, build_observation, nearest_obstacle_clearance, planner_features
from mhhtof.runtime.planning_context import PlanningContext
from mhhtof.runtime.scenario_tracks import TrackPredictor
from mhhtof.runtime.world_model import EgoState, ObstacleSet


class PlannerInputs(NamedTuple):
    """The arguments of one ``Planner.plan`` call besides the weights and the result (``plan_kwargs``)."""

    ego: EgoState
    """The measured ego state."""
    obstacles: ObstacleSet
    """Predictions over the planner's horizon from the cycle time."""
    t_s: float
    """Cycle time [s] (scenario time: time_step x dt), for the planner's start-state continuity."""
    v_desired_mps: float
    """Target speed [m/s] (the goal approach's)."""
    stop_s_m: float | None
    """Stop position on the path [m], None: none."""
    v_limit_mps: float | None
    """Speed limit of this cycle [m/s] (a goal's speed top), None: none."""
    goal_case: str
    """The goal approach's case: "free", "late", "stand", "timed" or "cruise" (for telemetry)."""
    s_m: float
    """The ego's arc length on the path [m] the speeds were chosen at."""

    def plan_kwargs(self) -> dict:
        """``Planner.plan(weights=..., result=..., **inputs.plan_kwargs())``."""
        return dict(ego=self.ego, obstacles=self.obstacles, t_s=self.t_s, v_desired_mps=self.v_desired_mps,
                    stop_s_m=self.stop_s_m, v_limit_mps=self.v_limit_mps)


class ObservationInputs(NamedTuple):
    """The geometric features of the observation at one state (``build_observation``'s arguments)."""

    s_m: float
    """Arc length of the ego on the path [m]."""
    d_m: float
    """Lateral offset of the ego from the path [m] (left positive)."""
    heading_error_rad: float
    """Ego heading minus the path's heading at s [rad] (not wrapped; the observation wraps it)."""
    goal_distance_m: float
    """Goal centre's arc length minus s [m]; 0 without a position goal."""
    time_remaining_s: float
    """Time to the goal window's last step [s]."""
    goal_flag: bool
    """Every goal condition but the time holds (``GoalRegion.met_except_time``)."""
    lane_left_m: float
    """Lane corridor's left edge offset at s [m]."""
    lane_right_m: float
    """Lane corridor's right edge offset at s [m]."""
    clearance_left_m: float
    """Footprint's clearance to the left lane edge [m]: lane_left - d - half width."""
    clearance_right_m: float
    """Footprint's clearance to the right lane edge [m]: d - lane_right - half width."""
    obstacle_clearance_m: float
    """Clearance of the ego's covering circles to the nearest present obstacle's rectangle [m] (inf: none)."""


class CycleFrame(NamedTuple):
    """Both input sets of one state (``CycleInputs.at``)."""

    planner: PlannerInputs
    observation: ObservationInputs


class CycleInputs:
    """The per-cycle inputs of one planning context for one planner config (module docstring).

    context: built once per scenario (``PlanningContext``); config: the planner's config (its profile must be
    the context's; n_steps, dt_s and the covariance model shape the predictions, curve_speed_share the goal
    approach); obs_config: the observation's scales (default ``ObservationConfig.for_planner(config)``).
    """

    def __init__(self, context: PlanningContext, config: PlannerConfig,
                 obs_config: ObservationConfig | None = None) -> None:
        if not isinstance(context, PlanningContext):
            raise ValueError(f"context must be a PlanningContext, got {type(context).__name__}")
        if not isinstance(config, PlannerConfig):
            raise ValueError(f"config must be a PlannerConfig, got {type(config).__name__}")
        if config.profile.name != context.profile:
            raise ValueError(f"the planning context was built for the {context.profile!r} profile, the planner "
                             f"config is for {config.profile.name!r}")
        self.context = context
        self.config = config
        self.obs_config = obs_config if obs_config is not None else ObservationConfig.for_planner(config)
        prof = config.profile
        #: The goal approach (runtime/goal_approach.py): target speed, stop point and speed limit per cycle.
        self.approach = GoalApproach(v_max_mps=prof.v_max_mps, v_cruise_mps=prof.v_desired_mps,
                                     a_max_mps2=prof.a_max_mps2,
                                     a_lat_mps2=config.curve_speed_share * prof.a_lat_max_mps2,
                                     length_m=prof.length_m)
        self._circle_offsets = np.asarray(prof.circle_offsets_m, dtype=np.float64)
        tracks = context.tracks
        self._half_length = 0.5 * tracks.length_m
        self._half_width = 0.5 * tracks.width_m
        #: The tracks' predictions at the planner's steps (``tracks.obstacle_set``, its per-step work prepared).
        self.predictor = TrackPredictor(tracks, config.n_steps, config.dt_s, sigma0_m=config.sigma0_m,
                                        sigma_rate_lon_mps=config.sigma_rate_lon_mps,
                                        sigma_rate_lat_mps=config.sigma_rate_lat_mps)

    # ------------------------------------------------------------------ pieces
    def locate(self, ego: EgoState) -> tuple[float, float]:
        """(s, d) [m] of the ego on the reference path."""
        return self.context.reference_path.project(ego.x_m, ego.y_m)

    def speeds(self, s_m: float, v_mps: float, t_s: float) -> tuple[float, float | None, float | None, str]:
        """(target speed [m/s], stop position [m] or None, speed limit [m/s] or None, goal case) for an ego at
        arc length ``s_m`` moving at ``v_mps`` at scenario time ``t_s`` (``GoalApproach.command`` and
        ``speed_limit`` on the context's goal window)."""
        ctx = self.context
        ref = ctx.reference_path
        v, stop, case = self.approach.command(ctx.goal_window, ref.s, ref.kappa, s_m, v_mps, t_s, ctx.v_default_mps)
        return v, stop, self.approach.speed_limit(ctx.goal_window, s_m), case

    def planner_inputs(self, ego: EgoState, time_step: float, *, s_m: float | None = None,
                       obstacles: ObstacleSet | None = None) -> PlannerInputs:
        """What ``Planner.plan`` gets at scenario step ``time_step`` (module docstring).

        s_m: the ego's arc length when already known (``locate``); obstacles: a perception stack's predictions
        (None: the context's tracks sampled at the planner's dt from this step).
        """
        ctx = self.context
        if s_m is None:
            s_m = self.locate(ego)[0]
        t_s = time_step * ctx.dt_s
        if obstacles is None:
            obstacles = self.predictor.obstacle_set(time_step)
        v, stop, v_limit, case = self.speeds(s_m, ego.v_mps, t_s)
        return PlannerInputs(ego, obstacles, t_s, v, stop, v_limit, case, s_m)

    def observation_inputs(self, ego: EgoState, time_step: float, *, s_m: float | None = None,
                           d_m: float | None = None, obstacles: ObstacleSet | None = None) -> ObservationInputs:
        """The observation's geometric features at scenario step ``time_step`` (module docstring).

        s_m, d_m: the ego's Frenet position when already known; obstacles: a perception stack's predictions
        (their first step is "now"; None: the context's tracks at this step, ``ObstacleTracks.current``).
        """
        ctx = self.context
        ref = ctx.reference_path
        prof = self.config.profile
        if s_m is None or d_m is None:
            s_m, d_m = self.locate(ego)
        s, d = s_m, d_m
        heading_ref = float(np.interp(s, ref.s, ref.theta))
        d_left, d_right = ctx.lane_corridor.bounds_at(s)
        if obstacles is None:
            now, present = ctx.tracks.current(time_step)
            half_length, half_width = self._half_length, self._half_width
        else:
            now, present = obstacles.states[:, 0], obstacles.valid[:, 0]
            half_length, half_width = obstacles.geom[:, G_HALF_LENGTH], obstacles.geom[:, G_HALF_WIDTH]
        clearance = nearest_obstacle_clearance(ego.x_m, ego.y_m, ego.theta_rad, self._circle_offsets,
                                               prof.circle_radius_m, now, half_length, half_width, present)
        goal_distance = (ctx.goal_s_m - s) if (ctx.has_position_goal and ctx.goal_s_m is not None) else 0.0
        goal_flag = ctx.goal.met_except_time(ego.x_m, ego.y_m, ego.theta_rad, ego.v_mps, ctx.goal_circles)
        return ObservationInputs(
            s_m=s, d_m=d, heading_error_rad=ego.theta_rad - heading_ref, goal_distance_m=goal_distance,
            time_remaining_s=(ctx.goal_time_steps[1] - time_step) * ctx.dt_s, goal_flag=goal_flag,
            lane_left_m=d_left, lane_right_m=d_right, clearance_left_m=d_left - d - prof.half_width_m,
            clearance_right_m=d - d_right - prof.half_width_m, obstacle_clearance_m=clearance)

    def clearance_to_types_m(self, ego: EgoState, time_step: float, types: Sequence[int]) -> float:
        """Clearance [m] between the ego's covering circles and the nearest obstacle of one of ``types``
        (``ObstacleType`` values) present at scenario step ``time_step``; inf if none (the same exact
        circle-to-box distance as the observation's ``obstacle_clearance_m``). For evaluation: how close the
        ego came to a person (trainer/evaluation.py), not a planner input."""
        tracks = self.context.tracks
        now, present = tracks.current(time_step)
        wanted = present & np.isin(tracks.types, np.asarray(list(types), dtype=np.int64))
        return nearest_obstacle_clearance(ego.x_m, ego.y_m, ego.theta_rad, self._circle_offsets,
                                          self.config.profile.circle_radius_m, now, self._half_length,
                                          self._half_width, wanted)

    def at(self, ego: EgoState, time_step: float, obstacles: ObstacleSet | None = None) -> CycleFrame:
        """Both input sets of the state ``ego`` at scenario step ``time_step`` (one projection)."""
        s, d = self.locate(ego)
        return CycleFrame(self.planner_inputs(ego, time_step, s_m=s, obstacles=obstacles),
                          self.observation_inputs(ego, time_step, s_m=s, d_m=d, obstacles=obstacles))

    def fill_observation(self, out: np.ndarray, ego: EgoState, inputs: ObservationInputs, result: object,
                         weights: np.ndarray) -> np.ndarray:
        """Write the observation (``runtime/observation.py``) into ``out`` (float, (obs_dim,)) and return it.

        result: the previous cycle's ``PlanResult`` (its candidate statistics; None before the first plan);
        weights: the current six lambda (the observation's last six features, when the config has them).
        """
        return build_observation(
            self.obs_config, out, v_mps=ego.v_mps, a_mps2=ego.a_mps2, yaw_rate_radps=ego.yaw_rate_radps,
            heading_error_rad=inputs.heading_error_rad, goal_distance_m=inputs.goal_distance_m,
            time_remaining_s=inputs.time_remaining_s, goal_flag=inputs.goal_flag,
            clearance_left_m=inputs.clearance_left_m, clearance_right_m=inputs.clearance_right_m,
            obstacle_clearance_m=inputs.obstacle_clearance_m, weights=weights, **planner_features(result))


__all__ = ["CycleInputs", "CycleFrame", "PlannerInputs", "ObservationInputs"]
