"""The onnxruntime policy runner against a tiny hand-built graph with the SPEC §13 interface."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper, numpy_helper

from mhhtof.runtime.onnx_policy import OnnxPolicy

OBS_DIM = 21
HIDDEN = 8


def _tiny_policy(path: Path, obs_dim: int = OBS_DIM, action_dim: int = 6) -> Path:
    """action = 0.5 obs[:6] + 0.1 h_eff[:6], h_eff = h (1 - episode_start), h_out = h_eff + 1, c_out = c.

    So h counts the calls since the last episode start, and the action shows it.
    """
    w_obs = np.zeros((obs_dim, action_dim), dtype=np.float32)
    w_obs[:action_dim, :action_dim] = 0.5 * np.eye(action_dim)
    w_h = np.zeros((HIDDEN, action_dim), dtype=np.float32)
    w_h[:action_dim, :action_dim] = 0.1 * np.eye(action_dim)
    inits = [numpy_helper.from_array(w_obs, "w_obs"), numpy_helper.from_array(w_h, "w_h"),
             numpy_helper.from_array(np.ones(1, dtype=np.float32), "one"),
             numpy_helper.from_array(np.array([1, HIDDEN], dtype=np.int64), "flat")]
    nodes = [
        helper.make_node("Sub", ["one", "episode_start"], ["keep"]),
        helper.make_node("Mul", ["h", "keep"], ["h_eff"]),
        helper.make_node("Add", ["h_eff", "one"], ["h_out"]),
        helper.make_node("Identity", ["c"], ["c_out"]),
        helper.make_node("Reshape", ["h_eff", "flat"], ["h_flat"]),
        helper.make_node("MatMul", ["obs", "w_obs"], ["a_obs"]),
        helper.make_node("MatMul", ["h_flat", "w_h"], ["a_h"]),
        helper.make_node("Add", ["a_obs", "a_h"], ["action"]),
    ]
    f32 = TensorProto.FLOAT
    graph = helper.make_graph(
        nodes, "tiny_policy",
        [helper.make_tensor_value_info("obs", f32, [1, obs_dim]), helper.make_tensor_value_info("h", f32, [1, 1, HIDDEN]),
         helper.make_tensor_value_info("c", f32, [1, 1, HIDDEN]),
         helper.make_tensor_value_info("episode_start", f32, [1])],
        [helper.make_tensor_value_info("action", f32, [1, action_dim]),
         helper.make_tensor_value_info("h_out", f32, [1, 1, HIDDEN]),
         helper.make_tensor_value_info("c_out", f32, [1, 1, HIDDEN])],
        inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    helper.set_model_props(model, {"profile": "vehicle"})
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def test_runs_and_carries_the_recurrent_state(tmp_path):
    policy = OnnxPolicy(_tiny_policy(tmp_path / "p.onnx"), obs_dim=OBS_DIM)
    assert policy.hidden_size == HIDDEN and policy.metadata["profile"] == "vehicle"
    obs = np.zeros(OBS_DIM)
    obs[:6] = [0.2, -0.2, 0.4, 0.0, 1.0, -1.0]
    policy.reset()
    first = policy.act(obs).copy()
    np.testing.assert_allclose(first, 0.5 * obs[:6], atol=1e-6)
    second = policy.act(obs).copy()
    np.testing.assert_allclose(second, np.clip(0.5 * obs[:6] + 0.1, -1, 1), atol=1e-6)
    policy.reset()
    np.testing.assert_allclose(policy.act(obs), first, atol=1e-6)


def test_action_is_clamped_and_finite(tmp_path):
    policy = OnnxPolicy(_tiny_policy(tmp_path / "p.onnx"))
    policy.reset()
    obs = np.zeros(OBS_DIM)
    obs[:6] = [10.0, -10.0, 0.5, 0.0, 0.0, 0.0]
    action = policy.act(obs)
    assert action[0] == 1.0 and action[1] == -1.0 and action[2] == pytest.approx(0.25)
    obs[2] = np.nan  # NaN spreads through the MatMul to every action: all of them read as "keep"
    np.testing.assert_array_equal(policy.act(obs), 0.0)


def test_rejects_mismatched_or_missing_files(tmp_path):
    with pytest.raises(ValueError, match="obs_dim"):
        OnnxPolicy(_tiny_policy(tmp_path / "p.onnx"), obs_dim=15)
    with pytest.raises(ValueError, match="6"):
        OnnxPolicy(_tiny_policy(tmp_path / "q.onnx", action_dim=4))
    with pytest.raises(ValueError, match="not found"):
        OnnxPolicy(tmp_path / "absent.onnx")
    broken = tmp_path / "broken.onnx"
    broken.write_bytes(b"not an onnx graph")
    with pytest.raises(ValueError, match="cannot be loaded"):
        OnnxPolicy(broken)


def test_act_rejects_a_wrong_shape_naming_obs(tmp_path):
    # a scalar used to broadcast into all OBS_DIM entries; a wrong length failed with numpy's unnamed message
    policy = OnnxPolicy(_tiny_policy(tmp_path / "p.onnx"))
    for bad in (0.5, np.zeros(3), np.zeros(OBS_DIM + 1), None):
        with pytest.raises(ValueError, match="obs"):
            policy.act(bad)
