"""The training reward's per-scenario baseline (trainer/reward_baseline.py)."""

from __future__ import annotations

import numpy as np
import pytest

from mhhtof.trainer.bundled import bundled_scenarios
from mhhtof.trainer.env_config import EnvConfig
from mhhtof.trainer.env_factory import EnvFactory
from mhhtof.trainer.reward_baseline import FixedWeightsBaseline, wrap_reward
from mhhtof.trainer.train_config import TrainConfig

GAMMA = 0.9


@pytest.fixture(scope="module")
def env():
    files = {p.stem: p for p in bundled_scenarios()}
    names = ("ZAM_PedCrosswalk-1_1_T-1", "ZAM_PedSidewalk-1_1_T-1")
    factory = EnvFactory(files=tuple(str(files[n]) for n in names), profile="pedestrian", seed=0,
                         env_config=EnvConfig.for_profile("pedestrian"), monitor=False,
                         reward_baseline="fixed", reward_baseline_gamma=GAMMA)
    wrapped = factory()
    assert isinstance(wrapped, FixedWeightsBaseline)
    yield wrapped
    wrapped.close()


def _episode(env, name, actions):
    """(shifted rewards, raw rewards, baselines) of one episode; actions(k) gives the k-th action."""
    obs, info = env.reset(options={"scenario": name})
    assert info["scenario"] == name
    shifted, raw, base = [], [], []
    k = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(actions(k))
        shifted.append(reward)
        raw.append(info["reward_raw"])
        base.append(info["reward_baseline"])
        k += 1
        if terminated or truncated:
            return np.array(shifted), np.array(raw), np.array(base)


def _discounted(rewards):
    return float(np.dot(rewards, GAMMA ** np.arange(len(rewards))))


def test_the_fixed_weights_earn_exactly_zero_at_every_step(env):
    name = env.unwrapped.scenario_names[0]
    shifted, raw, base = _episode(env, name, lambda k: np.zeros(6, dtype=np.float32))
    np.testing.assert_array_equal(shifted, 0.0)
    np.testing.assert_array_equal(base, env.baselines[name])   # the same episode the baseline ran
    assert abs(raw.sum()) > 1.0                                # and its raw reward is not trivially zero


def test_another_policy_is_paid_its_discounted_return_less_the_fixed_one(env):
    name = env.unwrapped.scenario_names[1]
    rng = np.random.default_rng(7)
    # the weights driven to one corner: another trajectory, most likely another episode length
    shifted, raw, _ = _episode(env, name, lambda k: rng.uniform(-1.0, 1.0, 6).astype(np.float32))
    fixed = env.baselines[name]
    assert not np.array_equal(raw, fixed[:len(raw)]) or len(raw) != len(fixed)
    # whatever the length, the discounted sum subtracted is the fixed episode's discounted return
    assert _discounted(shifted) == pytest.approx(_discounted(raw) - _discounted(fixed), rel=1e-9, abs=1e-6)


def test_a_scenario_is_measured_once_and_its_start_is_unchanged(env):
    name = env.unwrapped.scenario_names[0]
    env.reset(options={"scenario": name})          # measured already (or now)
    before = env.baselines[name]
    obs_a, _ = env.reset(options={"scenario": name})
    assert env.baselines[name] is before
    obs_b, _ = env.unwrapped.reset(options={"scenario": name})
    np.testing.assert_array_equal(obs_a, obs_b)


def test_unknown_baselines_are_refused():
    with pytest.raises(ValueError, match="reward_baseline"):
        TrainConfig(reward_baseline="mean")
    with pytest.raises(ValueError, match="reward baseline"):
        wrap_reward(object(), "mean")
    assert TrainConfig().reward_baseline == "none"


def test_cli_train_records_the_baseline_and_refuses_an_unknown_one(tmp_path):
    from typer.testing import CliRunner

    from mhhtof.cli import _register, app
    from mhhtof.trainer.run_folder import RunPaths, read_json

    _register()
    files = {p.stem: p for p in bundled_scenarios()}
    out = tmp_path / "run"
    args = ["train", "--variant", "ppo-mlp", "--profile", "pedestrian", "--steps", "128", "--seed", "1",
            "--out", str(out), "--vec-env", "dummy", "--n-envs", "1", "--no-progress", "--reward-baseline", "fixed",
            "--scenarios", str(files["ZAM_PedCrosswalk-1_1_T-1"]),
            "--val-scenarios", str(files["ZAM_PedSidewalk-2_1_T-1"]),
            "--ppo", "rollout_steps=64", "--ppo", "batch_size=32", "--set", "eval_max_episode_steps=5",
            "--env", "max_episode_steps=40"]
    runner = CliRunner()
    done = runner.invoke(app, args)
    assert done.exit_code == 0, done.output
    assert read_json(RunPaths(out).config)["train"]["reward_baseline"] == "fixed"
    refused = runner.invoke(app, ["train", "--out", str(tmp_path / "x"), "--reward-baseline", "mean"])
    assert refused.exit_code == 2 and "reward_baseline must be one of" in refused.output
