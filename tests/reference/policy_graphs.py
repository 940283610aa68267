"""Tiny hand-built ONNX graphs with the SPEC §13 interface whose answers are known, for the runtime's policy
runner and the evaluation (no torch needed: onnx.helper only)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mhhtof.runtime.policy_metadata import ACTION_LAYOUT, SCHEMA_VERSION, PolicyMetadata, obs_layout

HIDDEN = 8


def example_metadata(obs_dim: int = 21, profile: str = "vehicle", hidden: int = HIDDEN) -> dict[str, str]:
    """Complete mhhtof.* metadata props for a graph of ``obs_dim``/``hidden``."""
    meta = PolicyMetadata(
        schema_version=SCHEMA_VERSION, profile=profile, obs_dim=obs_dim, obs_layout=obs_layout(obs_dim),
        obs_bound=5.0, obs_normalization="none", action_dim=6, action_layout=ACTION_LAYOUT, action_low=-1.0,
        action_high=1.0, lambda_min=(0.0,) * 6, lambda_max=(5.0,) * 6, lambda_default=(1.0,) * 6,
        lambda_delta=(0.5,) * 6, hidden_size=hidden, recurrent=True, variant="hand-built", algorithm="none",
        training_steps=0, seed=0, source_run="", source_model="tests/reference/policy_graphs.py", extra={})
    return meta.as_props()


def _save(nodes, inits, path: Path, obs_dim: int, action_dim: int, hidden: int,
          metadata: dict[str, str] | None) -> Path:
    import onnx
    from onnx import TensorProto, helper

    f32 = TensorProto.FLOAT
    graph = helper.make_graph(
        nodes, "hand_built_policy",
        [helper.make_tensor_value_info("obs", f32, [1, obs_dim]),
         helper.make_tensor_value_info("h", f32, [1, 1, hidden]),
         helper.make_tensor_value_info("c", f32, [1, 1, hidden]),
         helper.make_tensor_value_info("episode_start", f32, [1])],
        [helper.make_tensor_value_info("action", f32, [1, action_dim]),
         helper.make_tensor_value_info("h_out", f32, [1, 1, hidden]),
         helper.make_tensor_value_info("c_out", f32, [1, 1, hidden])],
        inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    if metadata:
        helper.set_model_props(model, metadata)
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def counting_policy(path: Path, obs_dim: int = 21, action_dim: int = 6,
                    metadata: dict[str, str] | None = None, with_metadata: bool = True) -> Path:
    """action = 0.5 obs[:6] + 0.1 h_eff[:6], h_eff = h (1 - episode_start), h_out = h_eff + 1, c_out = c.

    So h counts the calls since the last episode start, and the action shows it.
    """
    from onnx import helper, numpy_helper

    w_obs = np.zeros((obs_dim, action_dim), dtype=np.float32)
    k = min(action_dim, obs_dim)
    w_obs[:k, :k] = 0.5 * np.eye(k)
    w_h = np.zeros((HIDDEN, action_dim), dtype=np.float32)
    w_h[:k, :k] = 0.1 * np.eye(k)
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
    if metadata is None and with_metadata:
        metadata = example_metadata(obs_dim=obs_dim)
    return _save(nodes, inits, path, obs_dim, action_dim, HIDDEN, metadata)


def constant_policy(path: Path, obs_dim: int, value: float, metadata: dict[str, str] | None = None) -> Path:
    """action = ``value`` everywhere; h, c passed through (episode_start is an input the graph does not use)."""
    from onnx import helper, numpy_helper

    w = numpy_helper.from_array(np.zeros((obs_dim, 6), dtype=np.float32), "w")
    b = numpy_helper.from_array(np.full((1, 6), value, dtype=np.float32), "b")
    nodes = [helper.make_node("MatMul", ["obs", "w"], ["z"]), helper.make_node("Add", ["z", "b"], ["action"]),
             helper.make_node("Identity", ["h"], ["h_out"]), helper.make_node("Identity", ["c"], ["c_out"])]
    return _save(nodes, [w, b], path, obs_dim, 6, HIDDEN, metadata or example_metadata(obs_dim=obs_dim))


__all__ = ["example_metadata", "counting_policy", "constant_policy", "HIDDEN"]
