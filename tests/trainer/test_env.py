"""MhhtofEnv (SPEC §9): gymnasium's checker, determinism under a seed, the train/val split, termination flags
through the whole loop (adapter -> planner -> ego motion -> drivability checker) on crafted scenarios."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from crafted_scenarios import (add_moving_car, add_pedestrian_track, add_static_car, planning_problem,
                               straight_scenario, write_scenario)
from mhhtof.trainer.env import MhhtofEnv, select_split, split_of
from mhhtof.trainer.env_config import EnvConfig


def _write(folder: Path, name: str, goal_x, goal_steps, cars=(), v0=5.0, moving=(), dt_s=0.1) -> Path:
    scenario = straight_scenario(name, dt_s=dt_s)
    for k, x in enumerate(cars):
        add_static_car(scenario, x, obstacle_id=200 + k)
    for k, (x0, v, n) in enumerate(moving):
        add_moving_car(scenario, x0, v, n, obstacle_id=300 + k)
    return write_scenario(folder / f"{name}.xml", scenario, planning_problem(goal_x, goal_steps, v0_mps=v0))


@pytest.fixture(scope="module")
def crafted(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("crafted")
    return {
        "free": _write(folder, "ZAM_Free-1_1_T-1", 150.0, (80, 90), moving=[(120.0, 3.0, 100)]),
        "parked": _write(folder, "ZAM_Parked-1_1_T-1", 150.0, (80, 90), cars=[60.0], moving=[(130.0, 2.0, 100)]),
        "rear_end": _write(folder, "ZAM_RearEnd-1_1_T-1", 150.0, (80, 90), moving=[(0.0, 25.0, 100)]),
        "goal_now": _write(folder, "ZAM_GoalNow-1_1_T-1", 12.0, (0, 50), moving=[(120.0, 3.0, 100)]),
        "timeout": _write(folder, "ZAM_Timeout-1_1_T-1", 190.0, (0, 3), moving=[(120.0, 3.0, 100)]),
        "data_end": _write(folder, "ZAM_DataEnd-1_1_T-1", 100.0, (0, 100), moving=[(120.0, 3.0, 5)]),
        "survive": _write(folder, "ZAM_SurviveDataEnd-1_1_T-1", None, (33, 33), moving=[(120.0, 3.0, 5)]),
        "late_window": _write(folder, "ZAM_LateWindow-1_1_T-1", 100.0, (100, 101), moving=[(190.0, 1.0, 120)]),
        "wait": _write(folder, "ZAM_Wait-1_1_T-1", 40.0, (60, 70), moving=[(190.0, 1.0, 120)]),
        "long_wait": _write(folder, "ZAM_LongWait-1_1_T-1", 40.0, (150, 160), moving=[(290.0, 1.0, 200)]),
        # 55 m to the goal region (60-70 m) from 5 m/s with a window closing at step 45: out of reach in time
        # (about 46 m by then), reached about 1.3 s into the 2 s grace period
        "late": _write(folder, "ZAM_Late-1_1_T-1", 65.0, (0, 45), moving=[(195.0, 0.5, 100)]),
    }


def _run(env: MhhtofEnv, scenario: str, limit: int = 60):
    obs, info = env.reset(options={"scenario": scenario})
    for _ in range(limit):
        obs, reward, terminated, truncated, info = env.step(np.zeros(6, dtype=np.float32))
        if terminated or truncated:
            return terminated, truncated, info, reward
    return False, False, info, None


@pytest.fixture(scope="module")
def env(crafted) -> MhhtofEnv:
    return MhhtofEnv(list(crafted.values()), split="all", seed=0)


def test_spaces(env):
    assert env.observation_space.shape == (21,) and env.action_space.shape == (6,)
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    assert info["scenario"] in env.scenario_names


def test_paper_obs_flag(crafted):
    env = MhhtofEnv([crafted["free"]], split="all", env_config=EnvConfig(paper_obs=True))
    assert env.observation_space.shape == (15,)
    assert env.reset(seed=0)[0].shape == (15,)


def test_check_env_passes(crafted):
    from gymnasium.utils.env_checker import check_env

    env = MhhtofEnv([crafted["free"], crafted["parked"]], split="all", seed=0,
                    env_config=EnvConfig(max_episode_steps=8))
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # gymnasium reports problems as warnings
        check_env(env, skip_render_check=True)


def test_deterministic_under_a_seed(crafted):
    files = [crafted["free"], crafted["parked"], crafted["rear_end"]]
    runs = []
    for _ in range(2):
        env = MhhtofEnv(files, split="all", env_config=EnvConfig(max_episode_steps=15))
        rng = np.random.default_rng(7)
        trace = []
        obs, info = env.reset(seed=123)
        trace.append((info["scenario"], obs))
        for _ in range(2):  # two episodes: the scenario choice follows the seeded generator too
            done = False
            while not done:
                obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
                trace.append((obs, reward, terminated, truncated))
                done = terminated or truncated
            obs, info = env.reset()
            trace.append((info["scenario"], obs))
        runs.append(trace)
    assert len(runs[0]) == len(runs[1])
    for a, b in zip(*runs):
        for x, y in zip(a, b):
            if isinstance(x, np.ndarray):
                np.testing.assert_array_equal(x, y)
            else:
                assert x == y


def test_split_is_deterministic_and_disjoint():
    names = [Path(f"/some/where/SCN_{i}-1_1_T-1.xml") for i in range(200)]
    train = select_split(names, "train", 0.2)
    val = select_split(names, "val", 0.2)
    assert set(train).isdisjoint(val) and set(train) | set(val) == set(names)
    assert 20 <= len(val) <= 60  # about a fifth
    assert select_split(names, "val", 0.2) == val
    # the split depends on the file name only, not on the folder
    assert split_of(Path("/a/X-1.xml"), 0.5) == split_of(Path("/b/c/X-1.xml"), 0.5)
    with pytest.raises(ValueError, match="split"):
        select_split(names, "test", 0.2)
    with pytest.raises(ValueError, match="val_fraction"):
        select_split(names, "val", 1.5)


def test_unusable_scenarios_are_skipped_or_raise(crafted, tmp_path):
    broken = tmp_path / "ZAM_Broken-1_1_T-1.xml"
    broken.write_text(crafted["free"].read_text()[:500])  # truncated XML
    with pytest.warns(RuntimeWarning, match="Broken"):
        env = MhhtofEnv([crafted["free"], broken], split="all")
    assert env.scenario_names == ["ZAM_Free-1_1_T-1"] and env.load_errors[0][0] == broken
    with pytest.raises(ValueError, match="no usable scenario"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        MhhtofEnv([broken], split="all")


def test_free_road_makes_progress(env):
    env.reset(options={"scenario": "ZAM_Free-1_1_T-1"})
    s0 = env.s_m
    rewards = []
    for _ in range(10):
        _, reward, terminated, truncated, info = env.step(np.zeros(6, dtype=np.float32))
        rewards.append(reward)
        assert not terminated and not truncated
    assert env.s_m - s0 > 3.0 and info["status"] >= 0
    assert np.isfinite(rewards).all()


def test_collision_terminates(env):
    terminated, truncated, info, reward = _run(env, "ZAM_RearEnd-1_1_T-1")
    assert terminated and not truncated and info["collision"] and info["reason"] == "collision"
    assert reward <= -10000.0 + 50.0


def test_goal_terminates(env):
    terminated, truncated, info, reward = _run(env, "ZAM_GoalNow-1_1_T-1")
    assert terminated and not truncated and info["goal_reached"] and reward > 1000.0


def test_timeout_terminates(env):
    """180 m to a goal whose window ends at step 3: the episode times out when the 2 s (20-step) grace period
    after the window is over."""
    terminated, truncated, info, reward = _run(env, "ZAM_Timeout-1_1_T-1")
    assert terminated and not truncated and info["timeout"] and not info["late_arrival"]
    assert info["time_step"] == 3 + 20 and info["reason"] == "timeout"
    assert reward < -7000.0 and info["reward_terms"]["task/failure"] == -8000.0


def test_late_arrival_is_reached_through_step(env):
    """Issue 9: the goal region is reached after its window's last step (45) but within the grace period: the
    episode ends there as a late arrival (-300), not as a timeout (-8000) and not as a goal."""
    terminated, truncated, info, reward = _run(env, "ZAM_Late-1_1_T-1", limit=80)
    assert terminated and not truncated and info["reason"] == "late_arrival"
    assert info["late_arrival"] and not info["timeout"] and not info["goal_reached"]
    assert 45 < info["time_step"] <= 45 + 20 and 60.0 <= info["x"] <= 70.0
    terms = info["reward_terms"]
    assert terms["task/late_arrival"] == -300.0 and terms["task/failure"] == 0.0 and terms["task/success"] == 0.0
    assert -310.0 < reward < -290.0


def test_without_grace_a_late_ego_times_out_at_the_windows_end(crafted):
    env = MhhtofEnv([crafted["late"]], split="all", seed=0, env_config=EnvConfig(late_arrival_grace_s=0.0))
    terminated, truncated, info, reward = _run(env, "ZAM_Late-1_1_T-1", limit=80)
    assert terminated and info["reason"] == "timeout" and info["time_step"] == 45 and reward < -7000.0


def test_episode_goes_on_past_the_obstacle_data(env):
    """The car's data ends at step 5 (CommonRoad: it is absent from then on): no truncation there, the episode
    runs on to the goal 90 m ahead (SPEC §9, issue 8)."""
    terminated, truncated, info, _ = _run(env, "ZAM_DataEnd-1_1_T-1", limit=120)
    assert terminated and not truncated and info["reason"] == "goal_reached" and info["time_step"] > 5


def test_time_only_goal_is_survived_past_the_data_end(env):
    """'Be at step 33' with obstacle data to step 5 only: reached at step 33, not cut off at step 5."""
    terminated, truncated, info, _ = _run(env, "ZAM_SurviveDataEnd-1_1_T-1", limit=60)
    assert terminated and not truncated and info["goal_reached"] and info["time_step"] == 33


def test_step_limit_truncates(crafted):
    env = MhhtofEnv([crafted["survive"]], split="all", seed=0, env_config=EnvConfig(max_episode_steps=10))
    terminated, truncated, info, _ = _run(env, "ZAM_SurviveDataEnd-1_1_T-1", limit=60)
    assert truncated and not terminated and info["reason"] == "step_limit" and info["time_step"] == 10


@pytest.mark.parametrize("dt_s", [0.2, 0.25, 0.04])
def test_scenario_time_step_other_than_the_planners(tmp_path, dt_s):
    """A straight lane in a scenario of dt_s (the inD files use 0.2 s, ZAM_Urban-4_1_S-1 0.25 s, DEU_AAH1-2
    0.04 s; the planner 0.1 s): the ego drives down the lane to the goal without leaving it, and each step moves
    it by the scenario's dt (distance and speed change consistent with dt, not with the planner's)."""
    n_goal = int(round(12.0 / dt_s))
    path = _write(tmp_path, "ZAM_StepSize-1_1_T-1", 120.0, (0, n_goal), moving=[(195.0, 0.5, n_goal)], dt_s=dt_s)
    env = MhhtofEnv([path], split="all", seed=0)
    assert env.worlds[0].dt_s == pytest.approx(dt_s)
    obs, info = env.reset(options={"scenario": 0})
    trace = [(info["s"], info["d"], info["theta"], info["v"])]
    for _ in range(n_goal + 1):
        obs, reward, terminated, truncated, info = env.step(np.zeros(6, dtype=np.float32))
        trace.append((info["s"], info["d"], info["theta"], info["v"]))
        assert not info["collision"] and not info["off_road"], info["reason"]
        if terminated or truncated:
            break
    assert info["reason"] == "goal_reached"
    s, d, theta, v = np.array(trace).T
    assert np.abs(d).max() < 0.5 and np.abs(theta).max() < 0.05  # the lane leaves 1.1 m of room either side
    a_max = env.profile.a_max_mps2
    assert np.abs(np.diff(v)).max() <= a_max * dt_s * 1.5 + 1e-6
    np.testing.assert_allclose(np.diff(s), 0.5 * (v[1:] + v[:-1]) * dt_s, atol=0.05 * max(v.max(), 1.0) * dt_s)


def test_scenario_step_longer_than_the_horizon_is_refused(crafted, tmp_path):
    slow = _write(tmp_path, "ZAM_SlowSteps-1_1_T-1", 100.0, (0, 10), dt_s=5.0)
    with pytest.warns(RuntimeWarning, match="longer than the planner's horizon"):
        env = MhhtofEnv([crafted["free"], slow], split="all")
    assert env.scenario_names == ["ZAM_Free-1_1_T-1"] and env.load_errors[0][0] == slow


def test_interpolated_step_keeps_the_heading_across_pi(tmp_path):
    """With a 0.04 s scenario the ego's next state lies between two trajectory samples: a heading going from
    +3.13 to -3.13 rad (across pi) is blended along the shorter arc, not through 0."""
    from mhhtof.runtime.planner import PlanStatus

    path = _write(tmp_path, "ZAM_Wrap-1_1_T-1", 100.0, (0, 300), dt_s=0.04)
    env = MhhtofEnv([path], split="all", seed=0)
    env.reset(options={"scenario": 0})
    traj = env.last_result.trajectory
    traj[0, 3], traj[1, 3] = 3.13, -3.13  # columns [t, x, y, theta, ...]
    ego = env._advance(int(PlanStatus.OK))
    assert abs(abs(ego.theta_rad) - math.pi) < 0.02


def test_goal_window_far_ahead_is_met_on_time(env):
    """90 m to a goal whose window is steps 100-101: the target speed must neither dawdle nor arrive early."""
    terminated, truncated, info, _ = _run(env, "ZAM_LateWindow-1_1_T-1", limit=120)
    assert terminated and info["goal_reached"] and info["time_step"] in (100, 101)


def test_early_arrival_waits_in_the_goal(env):
    """The goal region is 30 m ahead but opens at step 60: stop inside it and wait."""
    terminated, truncated, info, _ = _run(env, "ZAM_Wait-1_1_T-1", limit=80)
    assert terminated and info["goal_reached"] and info["time_step"] == 60
    # reached at the window's opening (steps 60-70): the whole early bonus (issue 9; the episode share gave 43)
    assert info["reward_terms"]["task/early_bonus"] == 300.0 and info["reward_terms"]["task/success"] == 1000.0


def test_an_early_ego_stops_inside_the_goal_region_and_waits(env):
    """The goal region (35-45 m) is 30 m ahead but its window opens only at step 150: the ego drives there,
    stands inside the region (not creeping, not rolling through) and is in it when the window opens."""
    env.reset(options={"scenario": "ZAM_LongWait-1_1_T-1"})
    trace = []
    for _ in range(170):
        _, _, terminated, truncated, info = env.step(np.zeros(6, dtype=np.float32))
        trace.append((info["time_step"], info["x"], info["v"]))
        if terminated or truncated:
            break
    assert terminated and info["goal_reached"] and info["time_step"] == 150
    waiting = [(x, v) for t, x, v in trace if t >= 100]           # the last 5 s before the window opens
    assert all(35.0 <= x <= 45.0 and v < 1.0 for x, v in waiting)
    assert min(v for _, v in waiting) < 0.05                     # at rest (it may close up to the centre)


def test_parked_car_is_passed_or_waited_for_without_collision(env):
    env.reset(options={"scenario": "ZAM_Parked-1_1_T-1"})
    for _ in range(60):
        _, _, terminated, truncated, info = env.step(np.zeros(6, dtype=np.float32))
        assert not info["collision"]
        if terminated or truncated:
            break


def test_step_after_end_raises(env):
    _run(env, "ZAM_Timeout-1_1_T-1")
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(6, dtype=np.float32))


def test_bad_scenario_option(env):
    with pytest.raises(ValueError, match="scenario"):
        env.reset(options={"scenario": "nope"})
    with pytest.raises(ValueError, match="out of range"):
        env.reset(options={"scenario": 99})


def test_close_pass_terms_through_step(tmp_path):
    """The reward's close-pass terms come from the clearance the evaluation measures: a person standing 3 m
    beside the lane centre, passed by the ego on its lane, with a threshold (3 m) that the pass falls below (the car keeps about 2.3 m).
    The one-off term fires on exactly the first step below it; the dense term on every such step and with
    the clearance of that step. The same scene with the vehicle's reward (no threshold) has neither."""
    from mhhtof.runtime.world_model import PERSON_TYPES
    from mhhtof.trainer.reward import RewardConfig
    scenario = straight_scenario("ZAM_PersonBeside-1_1_T-1")
    add_pedestrian_track(scenario, list(range(0, 121)), [[45.0, 3.0]] * 121, v_mps=0.0, orientation_rad=0.0)
    path = write_scenario(tmp_path / "ZAM_PersonBeside-1_1_T-1.xml", scenario,
                          planning_problem(150.0, (80, 120), v0_mps=8.0))
    threshold = 3.0
    env = MhhtofEnv([path], split="all", seed=0,
                    env_config=EnvConfig(reward=RewardConfig(close_pass_m=threshold)))
    env.reset(options={"scenario": 0})
    firsts, dense, clearances = [], [], []
    for _ in range(150):
        _, _, terminated, truncated, info = env.step(np.zeros(6, dtype=np.float32))
        terms = info["reward_terms"]
        firsts.append(terms["task/close_pass"])
        dense.append(terms["behaviour/personal_space"])
        clearances.append(env.clearance_to_m(PERSON_TYPES))
        if terminated or truncated:
            break
    close = [c < threshold for c in clearances]
    assert any(close) and not all(close), [round(c, 2) for c in clearances]
    first = close.index(True)
    assert firsts[first] == -3000.0 and sum(1 for f in firsts if f != 0.0) == 1
    for c, d in zip(clearances, dense):
        expected = -20.0 * (1.0 - max(c, 0.0) / threshold) if c < threshold else 0.0
        assert d == pytest.approx(expected)
    vehicle = MhhtofEnv([path], split="all", seed=0)
    assert vehicle.reward_config.close_pass_m == 0.0
    vehicle.reset(options={"scenario": 0})
    for _ in range(first + 5):
        _, _, terminated, truncated, info = vehicle.step(np.zeros(6, dtype=np.float32))
        assert info["reward_terms"]["task/close_pass"] == 0.0 and info["reward_terms"]["behaviour/personal_space"] == 0.0
        if terminated or truncated:
            break
