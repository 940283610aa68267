"""Issue 11: one step of the training environment and one cycle computed from the saved and reloaded recording
of the same scenario give the planner the same inputs, bit for bit: the reference path, the planner corridor, the
obstacle arrays, the cycle time, the target speed, the stop position, the speed limit, and the observation.

The environment is driven for a few dozen steps with random actions; at every step the planner call it makes is
captured (a pass-through wrapper around the real ``Planner.plan``) and recomputed with ``CycleInputs`` on the
recording's context alone, and its observation is rebuilt from the recording with the environment's ego state,
plan result and weights. Real scenarios (skipped when ../shared/scenarios is absent), each chosen for a branch of
the inputs, and a generated assistive one.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from mhhtof.runtime.cycle_inputs import CycleInputs
from mhhtof.runtime.recording import Recording
from mhhtof.trainer.env import MhhtofEnv
from mhhtof.trainer.recording_writer import recording_from_world
from mhhtof.trainer.scenario_generator import write_scenario

STEPS = 30


def _bytes(a) -> bytes:
    return np.ascontiguousarray(a).tobytes()


def _same_context(a, b) -> None:
    """Every array and value of two PlanningContexts is the same, bit for bit."""
    for name in ("s", "x", "y", "theta", "kappa", "dkappa"):
        assert _bytes(getattr(a.reference_path, name)) == _bytes(getattr(b.reference_path, name)), name
    assert a.reference_path.ds_m == b.reference_path.ds_m
    for name in ("lane_corridor", "planner_corridor"):
        assert _bytes(getattr(a, name).kernel_array()) == _bytes(getattr(b, name).kernel_array()), name
    for name in ("speed_limit_mps", "speed_limit_from_sign"):
        assert _bytes(getattr(a, name)) == _bytes(getattr(b, name)), name
    for name in ("time_steps", "velocity_mps", "orientation_rad", "polygon_vertices", "polygon_offsets",
                 "polygon_state", "circles", "center_xy"):
        assert _bytes(getattr(a.goal, name)) == _bytes(getattr(b.goal, name)), name
    for name in ("name", "profile", "dt_s", "goal_s_m", "goal_span", "goal_window", "v_desired_mps",
                 "initial_state", "shaping", "goal_circles"):
        assert getattr(a, name) == getattr(b, name), name
    for name in ("states", "valid", "static", "length_m", "width_m", "types"):
        assert _bytes(getattr(a.tracks, name)) == _bytes(getattr(b.tracks, name)), name


def _run_and_compare(path, profile: str, tmp_path) -> dict:
    """Drive the env on ``path`` and compare every cycle with the recording's; returns what the cycles saw."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = MhhtofEnv([path], profile=profile, split="all", seed=0)
    env.reset(options={"scenario": 0})
    calls = []
    plan = env._planner.plan

    def capture(ego, obstacles, weights, result, **kwargs):
        calls.append((env.time_step, ego, obstacles, kwargs))
        return plan(ego, obstacles, weights, result, **kwargs)

    env._planner.plan = capture
    obs, _ = env.reset(options={"scenario": 0})
    rec_path = recording_from_world(env.world, env.env_config).save(tmp_path / "rec.npz")
    context = Recording.load(rec_path).context()
    _same_context(context, env.context)
    # what the env's planner holds is the recording's path and planner corridor
    assert _bytes(env._planner.corridor.kernel_array()) == _bytes(context.planner_corridor.kernel_array())
    cycle = CycleInputs(context, env.config, env.obs_config)

    def check_observation(obs):
        mine = np.zeros_like(obs)
        cycle.fill_observation(mine, env.ego, cycle.observation_inputs(env.ego, env.time_step), env.last_result,
                               env.weights.weights)
        assert _bytes(mine) == _bytes(obs), (env.time_step, mine, obs)

    check_observation(obs)
    rng = np.random.default_rng(1)
    seen = {"cases": set(), "stop": 0, "limit": 0, "steps": 0}
    for _ in range(STEPS):
        obs, _, terminated, truncated, _ = env.step(rng.uniform(-1.0, 1.0, 6).astype(np.float32))
        check_observation(obs)
        seen["steps"] += 1
        if terminated or truncated:
            break
    assert len(calls) == seen["steps"] + 1  # the reset's plan and one per step
    for time_step, ego, obstacles, kwargs in calls:
        inputs = cycle.planner_inputs(ego, time_step)
        for name in ("states", "cov", "geom", "valid", "types"):
            assert _bytes(getattr(inputs.obstacles, name)) == _bytes(getattr(obstacles, name)), (time_step, name)
        assert inputs.obstacles.dt_s == obstacles.dt_s
        mine = dict(t_s=inputs.t_s, v_desired_mps=inputs.v_desired_mps, stop_s_m=inputs.stop_s_m,
                    v_limit_mps=inputs.v_limit_mps)
        assert mine == kwargs, time_step
        seen["cases"].add(inputs.goal_case)
        seen["stop"] += inputs.stop_s_m is not None
        seen["limit"] += inputs.v_limit_mps is not None
    seen["context"] = context
    return seen


def _narrowed(context) -> bool:
    """The planner corridor is narrower than the lane's less the margin somewhere (goal narrowing)."""
    margin = context.shaping.margin_m
    lane, planner = context.lane_corridor, context.planner_corridor
    return bool(np.any(planner.d_left_m < lane.d_left_m - margin - 1e-6)
                or np.any(planner.d_right_m > lane.d_right_m + margin + 1e-6))


REAL = {
    # early for a window with a speed interval: stop positions and speed limits
    "ZAM_Tjunction-1_100_T-1": lambda seen: seen["stop"] > 0 and seen["limit"] > 0,
    # a goal rectangle in one lane of a two-lane road: the corridor is narrowed over the goal
    "USA_Lanker-1_3_T-1": lambda seen: _narrowed(seen["context"]) and seen["limit"] > 0,
    # no position goal: the desired speed, no stop, no limit
    "BEL_Nivelles-3_2_T-1": lambda seen: seen["cases"] == {"free"} and not seen["stop"] and not seen["limit"],
    # a goal pose (position and heading interval)
    "USA_Lanker-1_8_T-1": lambda seen: seen["context"].goal.pose_state() is not None,
}


@pytest.mark.parametrize("name", sorted(REAL))
def test_env_and_recording_give_the_planner_the_same_inputs_on_real_scenarios(name, scenarios_dir, tmp_path):
    path = scenarios_dir / f"{name}.xml"
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    seen = _run_and_compare(path, "vehicle", tmp_path)
    assert REAL[name](seen), (name, seen)


def test_env_and_recording_give_the_planner_the_same_inputs_on_a_generated_crosswalk(tmp_path):
    path = write_scenario("crosswalk", 5, tmp_path)
    seen = _run_and_compare(path, "pedestrian", tmp_path)
    assert seen["steps"] >= 10 and len(seen["context"].tracks) > 0
