"""Policy loading for the evaluation: fixed weights, ONNX files, checkpoints (not yet), bad specs."""

from __future__ import annotations

import numpy as np
import pytest

from mhhtof.trainer.policies import FixedWeightPolicy, load_policy


def test_fixed_policy_is_the_zero_action():
    policy = load_policy("fixed", obs_dim=21)
    assert isinstance(policy, FixedWeightPolicy)
    policy.reset()
    np.testing.assert_array_equal(policy.act(np.ones(21)), np.zeros(6))


def test_checkpoint_gets_a_clear_message(tmp_path):
    ckpt = tmp_path / "model.zip"
    ckpt.write_bytes(b"PK")
    with pytest.raises(ValueError, match="checkpoint"):
        load_policy(str(ckpt), obs_dim=21)


@pytest.mark.parametrize("name", ["nonexistent.onnx", "policy.txt"])
def test_bad_specs(tmp_path, name):
    path = tmp_path / name
    if name.endswith(".txt"):
        path.write_text("x")
    with pytest.raises(ValueError, match="policy"):
        load_policy(str(path), obs_dim=21)


def _constant_policy(path, obs_dim: int, value: float):
    """An ONNX graph with the SPEC §13 interface whose action is ``value`` everywhere."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    f32 = TensorProto.FLOAT
    w = numpy_helper.from_array(np.zeros((obs_dim, 6), dtype=np.float32), "w")
    b = numpy_helper.from_array(np.full((1, 6), value, dtype=np.float32), "b")
    nodes = [helper.make_node("MatMul", ["obs", "w"], ["z"]), helper.make_node("Add", ["z", "b"], ["action"]),
             helper.make_node("Identity", ["h"], ["h_out"]), helper.make_node("Identity", ["c"], ["c_out"])]
    graph = helper.make_graph(
        nodes, "constant_policy",
        [helper.make_tensor_value_info("obs", f32, [1, obs_dim]), helper.make_tensor_value_info("h", f32, [1, 1, 8]),
         helper.make_tensor_value_info("c", f32, [1, 1, 8]), helper.make_tensor_value_info("episode_start", f32, [1])],
        [helper.make_tensor_value_info("action", f32, [1, 6]), helper.make_tensor_value_info("h_out", f32, [1, 1, 8]),
         helper.make_tensor_value_info("c_out", f32, [1, 1, 8])], [w, b])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.save(model, str(path))
    return path


def test_exported_policy_drives_the_weights(tmp_path):
    from crafted_scenarios import add_moving_car, planning_problem, straight_scenario, write_scenario
    from mhhtof.trainer.env import MhhtofEnv
    from mhhtof.trainer.evaluation import run_episode

    scenario = straight_scenario("ZAM_OnnxPolicy-1_1_T-1")
    add_moving_car(scenario, 150.0, 2.0, 100)
    path = write_scenario(tmp_path / "s.xml", scenario, planning_problem(150.0, (80, 90)))
    env = MhhtofEnv([path], split="all")
    policy = load_policy(str(_constant_policy(tmp_path / "p.onnx", 21, 0.5)), obs_dim=21)
    log, metrics = run_episode(env, 0, policy, max_steps=6)
    assert metrics.status == "ok" and len(log.action) == 6
    np.testing.assert_allclose(log.action[0], 0.5, atol=1e-6)
    # lambda_0 = 1 in [0, 5], delta = 0.5: six steps of +0.25 each
    np.testing.assert_allclose(log.weights[-1], 1.0 + 6 * 0.25, atol=1e-6)
