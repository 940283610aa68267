"""CycleInputs (runtime/cycle_inputs.py): the planner's inputs and the observation of one cycle, on a synthetic
straight-sidewalk context whose answers are known. (The bit-for-bit agreement with the training environment on
real scenarios: tests/trainer/test_cycle_inputs_parity.py.)"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.cycle_inputs import CycleInputs
from mhhtof.runtime.goal_region import GoalRegion
from mhhtof.runtime.observation import ObservationConfig, build_observation
from mhhtof.runtime.planner import Planner, PlanStatus
from mhhtof.runtime.planning_context import CorridorShaping, PlanningContext
from mhhtof.runtime.scenario_tracks import ObstacleTracks
from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ReferencePath

CFG = PlannerConfig.for_profile("pedestrian")
NAN2 = (math.nan, math.nan)


def _context(goal_steps=(150, 200), velocity=NAN2, obstacle_y=0.8) -> PlanningContext:
    """A 60 m straight sidewalk (edges +-1.5 m), a 2 x 3 m goal rectangle at x 27..29, one pedestrian standing
    at (5, obstacle_y) over 40 steps of 0.1 s."""
    ref = ReferencePath.from_points(np.array([[0.0, 0.0], [60.0, 0.0]]), ds_m=0.5)
    goal = GoalRegion(time_steps=np.array([goal_steps], dtype=np.int64), velocity_mps=np.array([velocity]),
                      orientation_rad=np.array([NAN2]),
                      polygon_vertices=np.array([[27.0, -1.5], [29.0, -1.5], [29.0, 1.5], [27.0, 1.5]]),
                      polygon_offsets=np.array([0, 4], dtype=np.int64), polygon_state=np.array([0], dtype=np.int64),
                      circles=np.zeros((0, 4)), center_xy=np.array([28.0, 0.0]))
    states = np.zeros((1, 40, 4))
    states[0, :, :2] = (5.0, obstacle_y)
    tracks = ObstacleTracks(states=states, valid=np.ones((1, 40), dtype=bool), static=np.zeros(1, dtype=bool),
                            length_m=np.array([0.6]), width_m=np.array([0.6]), types=np.array([6]), dt_s=0.1)
    return PlanningContext.build(name="sidewalk", profile=CFG.profile, dt_s=0.1, reference_path=ref,
                                 lane_corridor=Corridor.constant(ref, 1.5, -1.5), goal=goal,
                                 goal_s_m=float(ref.project(28.0, 0.0)[0]), v_desired_mps=1.2, tracks=tracks,
                                 initial_state=EgoState(1.0, 0.0, 0.0, 1.0), shaping=CorridorShaping())


def _bytes(a) -> bytes:
    return np.ascontiguousarray(a).tobytes()


def test_planner_inputs_early_goal_stands_at_its_centre():
    ctx = _context(goal_steps=(300, 400))  # 27 m away (~23 s at 1.2 m/s), window opens at 30 s: early
    cycle = CycleInputs(ctx, CFG)
    ego = EgoState(1.0, 0.0, 0.0, 1.0)
    inputs = cycle.planner_inputs(ego, 3)
    assert inputs.goal_case == "stand" and inputs.t_s == pytest.approx(0.3)
    assert inputs.stop_s_m == pytest.approx(ctx.goal_s_m) and 0.0 < inputs.v_desired_mps <= CFG.profile.v_desired_mps
    assert inputs.v_limit_mps is None and inputs.ego is ego
    expected = ctx.tracks.obstacle_set(3, CFG.n_steps, CFG.dt_s, sigma0_m=CFG.sigma0_m,
                                       sigma_rate_lon_mps=CFG.sigma_rate_lon_mps,
                                       sigma_rate_lat_mps=CFG.sigma_rate_lat_mps)
    for name in ("states", "cov", "geom", "valid", "types"):
        assert _bytes(getattr(inputs.obstacles, name)) == _bytes(getattr(expected, name)), name
    # the track ends at step 39: absent after
    assert inputs.obstacles.n_steps == CFG.n_steps
    assert inputs.obstacles.valid[0].tolist() == [3 + k <= 39 for k in range(CFG.n_steps)]


def test_planner_inputs_late_goal_hurries_and_a_speed_top_limits():
    ego = EgoState(1.0, 0.0, 0.0, 1.0)
    late = CycleInputs(_context(goal_steps=(100, 110)), CFG).planner_inputs(ego, 0)  # 27 m in 11 s: ~2.5 m/s
    assert late.goal_case == "late" and late.stop_s_m is None and late.v_limit_mps is None
    assert late.v_desired_mps == CFG.profile.v_max_mps
    ctx = _context(goal_steps=(100, 110), velocity=(0.0, 1.5))
    inputs = CycleInputs(ctx, CFG).planner_inputs(ego, 0)
    # the speed limit keeps the goal's top: braking at a_max / 2 from it reaches 1.5 - 0.2 at the entry
    entry = ctx.goal_span.entry_m
    s = inputs.s_m
    assert inputs.v_limit_mps == pytest.approx(math.sqrt(1.3 ** 2 + CFG.profile.a_max_mps2 * (entry - s)))


def test_observation_inputs_match_the_geometry():
    ctx = _context(obstacle_y=0.8)
    cycle = CycleInputs(ctx, CFG)
    ego = EgoState(1.0, 0.2, 0.1, 1.0, 0.1, 0.05)
    s, d = cycle.locate(ego)
    obs = cycle.observation_inputs(ego, 7)
    assert (obs.s_m, obs.d_m) == (s, d) and d == pytest.approx(0.2, abs=1e-6)
    assert obs.heading_error_rad == pytest.approx(0.1, abs=1e-6)
    assert obs.goal_distance_m == pytest.approx(28.0 - s) and obs.time_remaining_s == pytest.approx((200 - 7) * 0.1)
    assert obs.clearance_left_m == pytest.approx(1.5 - d - 0.35) and obs.clearance_right_m == pytest.approx(d + 1.5 - 0.35)
    # disc of 0.35 m at (1, 0.2), box of half size 0.3 at (5, 0.8): the nearest point is on its left edge
    assert obs.obstacle_clearance_m == pytest.approx(math.hypot(4.0 - 0.3, max(0.6 - 0.3, 0.0)) - 0.35)
    assert not obs.goal_flag
    assert cycle.observation_inputs(EgoState(28.0, 0.0, 2.0, 3.0), 7).goal_flag  # the time is not asked
    # a step counted in floats (2.9999999999999996) is the step; between steps the tracks are interpolated
    assert cycle.observation_inputs(ego, 0.3 / 0.1) == cycle.observation_inputs(ego, 3)
    assert ctx.tracks.current(3.5)[1].all()
    # past the track's end the pedestrian is gone
    assert cycle.observation_inputs(ego, 40).obstacle_clearance_m == math.inf
    # a perception stack's predictions: their first step is "now"
    live = ObstacleSet.from_arrays(np.tile([[[1.0, 2.0, 0.0, 0.0]]], (1, CFG.n_steps, 1)), [1.0], [1.0], [6])
    assert cycle.observation_inputs(ego, 7, obstacles=live).obstacle_clearance_m == pytest.approx(1.8 - 0.5 - 0.35)


def test_fill_observation_is_build_observation_of_those_inputs():
    ctx = _context()
    obs_config = ObservationConfig.for_planner(CFG)
    cycle = CycleInputs(ctx, CFG, obs_config)
    planner = Planner(CFG, ctx.reference_path, ctx.planner_corridor)
    result = planner.new_result()
    weights = np.array(CFG.lambda_default, dtype=np.float64)
    ego = ctx.initial_state
    frame = cycle.at(ego, 0)
    status = planner.plan(weights=weights, result=result, **frame.planner.plan_kwargs())
    assert status in (PlanStatus.OK, PlanStatus.OK_DEADLINE)
    out = np.zeros(obs_config.obs_dim, dtype=np.float32)
    cycle.fill_observation(out, ego, frame.observation, result, weights)
    o = frame.observation
    expected = build_observation(
        obs_config, np.zeros(obs_config.obs_dim, dtype=np.float32), v_mps=ego.v_mps, a_mps2=ego.a_mps2,
        yaw_rate_radps=ego.yaw_rate_radps, heading_error_rad=o.heading_error_rad, goal_distance_m=o.goal_distance_m,
        time_remaining_s=o.time_remaining_s, goal_flag=o.goal_flag, clearance_left_m=o.clearance_left_m,
        clearance_right_m=o.clearance_right_m, obstacle_clearance_m=o.obstacle_clearance_m,
        n_candidates=int(result.n_candidates), n_feasible=int(result.n_feasible),
        n_collision_free=int(result.n_collision_free), j2_mean=float(result.j2_mean), j2_std=float(result.j2_std),
        ego_risk=float(result.ego_risk), weights=weights)
    assert _bytes(out) == _bytes(expected) and 0.0 < out[10] <= 1.0  # a real cluster's feasible share


def test_the_context_must_be_for_the_planners_profile():
    with pytest.raises(ValueError, match="pedestrian"):
        CycleInputs(_context(), PlannerConfig.for_profile("vehicle"))
    with pytest.raises(ValueError, match="PlanningContext"):
        CycleInputs("not a context", CFG)  # type: ignore[arg-type]


def test_cycle_modules_import_no_heavy_package():
    code = ("import sys, mhhtof.runtime.cycle_inputs, mhhtof.runtime.planning_context, mhhtof.runtime.goal_region, "
            "mhhtof.runtime.scenario_tracks, mhhtof.runtime.recording; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('commonroad', 'torch', 'gymnasium', "
            "'stable_baselines3', 'shapely')]; assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)
