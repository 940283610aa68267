"""Policy loading for the evaluation: fixed weights, ONNX files (observation size from their metadata), the
bundled lookup, training checkpoints through the trainer's torch policy, bad specs."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from reference.policy_graphs import constant_policy, example_metadata  # noqa: E402

from mhhtof.runtime.config import PlannerConfig  # noqa: E402
from mhhtof.trainer.policies import ExportedPolicy, FixedWeightPolicy, load_policy  # noqa: E402


def test_fixed_policy_is_the_zero_action():
    policy = load_policy("fixed", obs_dim=21)
    assert isinstance(policy, FixedWeightPolicy) and policy.obs_dim is None
    policy.reset()
    np.testing.assert_array_equal(policy.act(np.ones(21)), np.zeros(6))


def test_a_checkpoint_outside_a_run_folder_gets_a_clear_message(tmp_path):
    ckpt = tmp_path / "model.zip"
    ckpt.write_bytes(b"PK")
    with pytest.raises(ValueError, match="not inside a run folder"):
        load_policy(str(ckpt), obs_dim=21)


@pytest.mark.parametrize("name", ["nonexistent.onnx", "policy.txt"])
def test_bad_specs(tmp_path, name):
    path = tmp_path / name
    if name.endswith(".txt"):
        path.write_text("x")
    with pytest.raises(ValueError, match="policy"):
        load_policy(str(path), obs_dim=21)


def test_bundled_without_a_model_says_how_to_make_one():
    # no trained default models exist in this build yet (issue 10): the lookup must say so in one line
    from mhhtof.runtime.bundled_models import bundled_models_dir

    if (bundled_models_dir() / "pedestrian.onnx").exists():
        pytest.skip("this build bundles a pedestrian model")
    with pytest.raises(ValueError) as info:
        load_policy("bundled", profile="pedestrian")
    message = str(info.value)
    assert message.startswith("no bundled pedestrian model in this build; train and export one: mhhtof train")
    assert "--install-bundled" in message and "\n" not in message


def test_observation_size_comes_from_the_metadata(tmp_path):
    path = constant_policy(tmp_path / "p15.onnx", 15, 0.0, metadata=example_metadata(obs_dim=15))
    assert load_policy(str(path)).obs_dim == 15
    with pytest.raises(ValueError, match="obs size differs: the model takes 15, this run gives 21"):
        load_policy(str(path), obs_dim=21)


def test_profile_and_weight_bounds_must_match(tmp_path):
    path = constant_policy(tmp_path / "p.onnx", 21, 0.0)  # metadata: vehicle, lambda in [0, 5], defaults 1
    with pytest.raises(ValueError, match="profile differs"):
        load_policy(str(path), profile="pedestrian")
    config = PlannerConfig.for_profile("vehicle", lambda_max=(4.0,) * 6)
    with pytest.raises(ValueError, match="lambda_max differs"):
        load_policy(str(path), profile="vehicle", planner_config=config)
    policy = load_policy(str(path), profile="vehicle", planner_config=PlannerConfig.for_profile("vehicle"))
    assert isinstance(policy, ExportedPolicy) and policy.metadata["mhhtof.profile"] == "vehicle"


def test_exported_policy_drives_the_weights(tmp_path):
    from crafted_scenarios import add_moving_car, planning_problem, straight_scenario, write_scenario
    from mhhtof.trainer.env import MhhtofEnv
    from mhhtof.trainer.evaluation import run_episode

    scenario = straight_scenario("ZAM_OnnxPolicy-1_1_T-1")
    add_moving_car(scenario, 150.0, 2.0, 100)
    path = write_scenario(tmp_path / "s.xml", scenario, planning_problem(150.0, (80, 90)))
    env = MhhtofEnv([path], split="all")
    policy = load_policy(str(constant_policy(tmp_path / "p.onnx", 21, 0.5)), obs_dim=21)
    log, metrics = run_episode(env, 0, policy, max_steps=6)
    assert metrics.status == "ok" and len(log.action) == 6
    np.testing.assert_allclose(log.action[0], 0.5, atol=1e-6)
    # lambda_0 = 1 in [0, 5], delta = 0.5: six steps of +0.25 each
    np.testing.assert_allclose(log.weights[-1], 1.0 + 6 * 0.25, atol=1e-6)


def test_evaluate_builds_the_observation_the_model_takes(tmp_path):
    """A 15-feature model (the paper's o_cog) is evaluated on the paper's observation, not refused for 21."""
    from crafted_scenarios import planning_problem, straight_scenario, write_scenario
    from mhhtof.trainer.evaluation import evaluate

    scenario = straight_scenario("ZAM_Onnx15-1_1_T-1")
    path = write_scenario(tmp_path / "s.xml", scenario, planning_problem(40.0, (0, 60)))
    model = constant_policy(tmp_path / "p15.onnx", 15, 0.0, metadata=example_metadata(obs_dim=15))
    report = evaluate([path], str(model), "vehicle", out_dir=None, plots=False, max_steps=3)
    (row,) = report.rows
    assert row.status == "ok" and row.clusters == 3
