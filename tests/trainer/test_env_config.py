"""EnvConfig (issue 9): validation, the JSON round trip a run folder relies on, and the environment using it."""

from __future__ import annotations

import json
from dataclasses import FrozenInstanceError, fields

import numpy as np
import pytest

from crafted_scenarios import planning_problem, straight_scenario, write_scenario
from mhhtof.runtime.profiles import get_profile
from mhhtof.trainer.env import MhhtofEnv
from mhhtof.trainer.env_config import ENV_CONFIG_VERSION, EnvConfig
from mhhtof.trainer.reward import RewardConfig


def test_defaults_are_the_environment_before_the_config():
    """The values the module globals and keywords of env.py had (issue 8)."""
    cfg = EnvConfig()
    assert (cfg.corridor_margin_m, cfg.disc_corridor_margin_m) == (0.1, 0.1)
    assert (cfg.goal_taper_m, cfg.start_hold_m, cfg.start_fade_m) == (20.0, 10.0, 30.0)
    assert cfg.max_episode_steps is None and cfg.paper_obs is False and cfg.reward == RewardConfig()
    assert cfg.late_arrival_grace_s == 2.0
    assert cfg.corridor_margin_for(get_profile("vehicle")) == 0.1
    assert cfg.corridor_margin_for(get_profile("pedestrian")) == 0.1


def test_frozen_and_documented():
    cfg = EnvConfig()
    with pytest.raises(FrozenInstanceError):
        cfg.goal_taper_m = 5.0  # type: ignore[misc]
    import inspect
    source = inspect.getsource(EnvConfig)
    for f in fields(EnvConfig):  # each field carries a docstring line right after it
        assert f'{f.name}:' in source and '"""' in source.split(f"{f.name}:", 1)[1].split("\n", 2)[1]


@pytest.mark.parametrize("field, value", [
    ("corridor_margin_m", -0.1), ("corridor_margin_m", 5.0), ("corridor_margin_m", float("nan")),
    ("disc_corridor_margin_m", "0.1"), ("goal_taper_m", 0.0), ("start_fade_m", -1.0), ("start_hold_m", -1.0),
    ("start_hold_m", True), ("max_episode_steps", 0), ("max_episode_steps", 2.0), ("max_episode_steps", True),
    ("paper_obs", 1), ("reward", {"success": 1.0}), ("late_arrival_grace_s", -0.1),
    ("late_arrival_grace_s", float("inf")),
])
def test_validation(field, value):
    with pytest.raises(ValueError, match=field):
        EnvConfig(**{field: value})


def test_late_grace_steps():
    """ceil(grace / dt) scenario steps, robust to 2.0 / 0.1 = 20.000000000000004."""
    cfg = EnvConfig()
    assert [cfg.late_grace_steps(dt) for dt in (0.1, 0.2, 0.25, 0.04, 0.3)] == [20, 10, 8, 50, 7]
    assert EnvConfig(late_arrival_grace_s=0.0).late_grace_steps(0.1) == 0
    with pytest.raises(ValueError, match="dt_s"):
        cfg.late_grace_steps(0.0)


def test_json_round_trip(tmp_path):
    cfg = EnvConfig(corridor_margin_m=0.2, goal_taper_m=15.0, max_episode_steps=300, paper_obs=True,
                    reward=RewardConfig(success=500.0, no_feasible_cycles=3))
    data = cfg.to_dict()
    assert data["version"] == ENV_CONFIG_VERSION and data["reward"]["success"] == 500.0
    assert EnvConfig.from_dict(json.loads(json.dumps(data))) == cfg
    path = cfg.save_json(tmp_path / "env_config.json")
    assert EnvConfig.load_json(path) == cfg
    assert EnvConfig.from_dict({}) == EnvConfig()  # missing keys take their defaults


@pytest.mark.parametrize("data, match", [
    ({"goal_taper": 3.0}, "unknown keys"), ({"reward": {"sucess": 1.0}}, "unknown keys"),
    ({"version": 99}, "version"), ({"reward": 3}, "reward"), ({"goal_taper_m": -3.0}, "goal_taper_m"),
])
def test_from_dict_refuses_what_it_does_not_know(data, match):
    with pytest.raises(ValueError, match=match):
        EnvConfig.from_dict(data)


def test_env_takes_the_config(tmp_path):
    path = write_scenario(tmp_path / "ZAM_Cfg-1_1_T-1.xml", straight_scenario("ZAM_Cfg-1_1_T-1"),
                          planning_problem(150.0, (80, 90)))
    env = MhhtofEnv([path], split="all", seed=0)
    assert env.env_config == EnvConfig() and env.reward_config == RewardConfig()
    cfg = EnvConfig(corridor_margin_m=0.3, max_episode_steps=3, paper_obs=True,
                    reward=RewardConfig(no_feasible_cycles=2))
    env = MhhtofEnv([path], split="all", seed=0, env_config=cfg)
    assert env.env_config is cfg and env.observation_space.shape == (15,)
    assert env.corridor_margin_m == 0.3 and env.reward_config.no_feasible_cycles == 2
    env.reset(options={"scenario": 0})
    assert env.checker.no_feasible_cycles == 2
    # the wider margin narrows the planner's corridor by 0.3 m per side (the lane is 4 m wide, room to spare)
    corridor = env._planner_corridor(0)
    world = env.worlds[0]
    k = int(np.searchsorted(world.reference_path.s, 60.0))
    assert corridor.d_left_m[k] == pytest.approx(world.corridor.d_left_m[k] - 0.3)
    for _ in range(3):
        _, _, terminated, truncated, info = env.step(np.zeros(6, dtype=np.float32))
    assert truncated and not terminated and info["reason"] == "step_limit"
    with pytest.raises(ValueError, match="EnvConfig"):
        MhhtofEnv([path], split="all", env_config={"paper_obs": True})  # type: ignore[arg-type]


def test_the_pedestrian_reward_weights_risk_at_the_walkers_scale():
    assert EnvConfig.for_profile("vehicle") == EnvConfig()
    ped = EnvConfig.for_profile("pedestrian")
    assert ped.reward == RewardConfig(layer_risk=0.01, close_pass_m=0.3) and ped.reward == RewardConfig.for_profile("pedestrian")
    assert EnvConfig.for_profile("pedestrian", paper_obs=True).paper_obs
    assert RewardConfig.for_profile("custom").layer_risk == 1.0


def test_a_walk_that_reaches_the_goal_is_worth_more_than_any_failure():
    """The bundled sidewalk walk past oncoming people: the fixed-weight planner reaches the goal, and the
    episode's return must beat a collision or a failure at any step (with lambda_risk = 1 it summed to about
    -18,000: the risk of walking past people outweighed the goal, reward.py)."""
    from mhhtof.trainer.scenario_generator import BUNDLE_DIR

    env = MhhtofEnv(BUNDLE_DIR / "ZAM_PedSidewalk-1_1_T-1.xml", profile="pedestrian", split="all")
    assert env.env_config == EnvConfig.for_profile("pedestrian")
    env.reset(seed=0)
    total, info, done = 0.0, {}, False
    while not done:
        _, reward, terminated, truncated, info = env.step(np.zeros(6, np.float32))
        total += reward
        done = terminated or truncated
    assert info["goal_reached"]
    cfg = env.reward_config
    assert total > max(cfg.collision, cfg.failure) + 0.5 * cfg.success
