"""The lean graph (export/lean_graph.py), the default of `mhhtof export`: float32 only, static shapes, no tracer
chains, the state outputs straight from the LSTM, and the kernel count onnxruntime runs after its fusions; a
module it does not know is refused with the way out (the traced graph), which still exports with parity.
Parity itself for every variant is test_onnx_export.py's (the default form)."""

from __future__ import annotations

import numpy as np
import onnx
import onnxruntime as ort
import pytest
from torch import nn

from mhhtof.export.onnx_export import ExportError, build, export_policy
from mhhtof.export.source import fresh_source
from mhhtof.trainer.variants import VARIANTS

#: Ops a traced graph brings and the lean graph must not have (dynamic-shape chains, dtype casts).
TRACER_OPS = {"Cast", "Shape", "Gather", "Unsqueeze", "Squeeze", "Concat", "ConstantOfShape", "Expand"}
RECURRENT = {"lstm-resb", "lstm8", "frenetix-rl"}


def _source(variant: str, seed: int = 0):
    rng = np.random.default_rng(seed + 100)
    mean, var = rng.normal(0.0, 1.0, 21), rng.uniform(0.05, 3.0, 21)
    var[3], (mean[6], var[6]) = 1e-7, (0.0, 0.0)  # a feature of tiny variance, a constant one
    return fresh_source(variant, obs_mean=mean, obs_var=var, seed=seed)


def _optimised_ops(data: bytes, tmp_path) -> list[str]:
    """The op types onnxruntime runs for ``data`` (its graph after the device's optimisation level)."""
    options = ort.SessionOptions()
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    options.optimized_model_filepath = str(tmp_path / "optimised.onnx")
    options.log_severity_level = 3
    ort.InferenceSession(data, sess_options=options, providers=["CPUExecutionProvider"])
    return [n.op_type for n in onnx.load(str(tmp_path / "optimised.onnx")).graph.node]


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_lean_graph_is_float32_static_and_without_tracer_chains(variant):
    data, props = build(_source(variant))
    assert props["mhhtof.graph"] == "lean"
    model = onnx.load_from_string(data)
    ops = [n.op_type for n in model.graph.node]
    assert not TRACER_OPS & set(ops), TRACER_OPS & set(ops)
    for tensor in model.graph.initializer:  # float32 weights; int64 only as Reshape's target shapes
        assert tensor.data_type in (onnx.TensorProto.FLOAT, onnx.TensorProto.INT64), tensor.name
    reshape_shapes = {n.input[1] for n in model.graph.node if n.op_type == "Reshape"}
    assert {t.name for t in model.graph.initializer if t.data_type == onnx.TensorProto.INT64} == reshape_shapes
    inferred = onnx.shape_inference.infer_shapes(model, strict_mode=True).graph
    for value in list(inferred.value_info) + list(inferred.output):
        tensor_type = value.type.tensor_type
        assert tensor_type.elem_type == onnx.TensorProto.FLOAT, value.name  # no float64 anywhere
        assert all(d.HasField("dim_value") and d.dim_value >= 1 for d in tensor_type.shape.dim), value.name
    producers = {out: n.op_type for n in model.graph.node for out in n.output}
    if variant in RECURRENT:  # one LSTM node writes the state outputs itself
        assert ops.count("LSTM") == 1 and producers["h_out"] == producers["c_out"] == "LSTM"
    else:  # the masked pass-through
        assert "LSTM" not in ops and producers["h_out"] == producers["c_out"] == "Mul"
    assert producers["action"] == "Clip"


def test_traced_graph_has_the_float64_casts_the_lean_one_removes():
    """The contrast that makes the test above able to fail: the traced form normalises in float64."""
    data, props = build(_source("lstm-resb"), graph="traced")
    model = onnx.load_from_string(data)
    assert props["mhhtof.graph"] == "traced"
    assert "Cast" in {n.op_type for n in model.graph.node}
    assert any(t.data_type == onnx.TensorProto.DOUBLE for t in model.graph.initializer)


def test_onnxruntime_runs_fewer_kernels_of_the_lean_graph(tmp_path):
    """LSTM-ResB: each Gemm fused with its Relu (5 FusedGemm), 16 kernels, where the traced graph runs 23."""
    source = _source("lstm-resb")
    lean = _optimised_ops(build(source)[0], tmp_path)
    traced = _optimised_ops(build(source, graph="traced")[0], tmp_path)
    assert lean.count("FusedGemm") == 5 and "Relu" not in lean and lean.count("LSTM") == 1
    assert len(lean) == 16 and len(traced) == 23


class _Float64Normalize(nn.Module):
    """VecNormalize's normalisation without the float32 cast, for a float64 copy of the actor."""

    def __init__(self, normalize) -> None:
        super().__init__()
        self.mean, self.std, self.clip = normalize.mean, normalize.std, normalize.clip

    def forward(self, obs):
        return (obs - self.mean).div(self.std).clamp(-self.clip, self.clip)


def test_lean_graph_computes_the_actor_to_float32_rounding():
    """Step by step from the same state, over the whole observation box (the normalisation's clip active, a
    feature of tiny variance), against the actor evaluated in float64."""
    import copy

    import torch as th

    from mhhtof.export.actor_graph import ActorGraph, ObsNormalization

    source = _source("lstm-resb", seed=3)
    session = ort.InferenceSession(build(source)[0], providers=["CPUExecutionProvider"])
    actor = ActorGraph(source.model.policy, ObsNormalization.from_vec_normalize(source.vec_normalize)).eval()
    exact = copy.deepcopy(actor).double()
    exact.normalize = _Float64Normalize(exact.normalize)
    rng = np.random.default_rng(5)
    h = c = np.zeros((1, 1, 8), np.float32)
    for k in range(200):
        feeds = {"obs": rng.uniform(-5.0, 5.0, (1, 21)).astype(np.float32), "h": h, "c": c,
                 "episode_start": np.array([float(k % 50 == 0)], np.float32)}
        action, h, c = session.run(None, feeds)
        with th.no_grad():
            ref = [t.numpy() for t in exact(*(th.from_numpy(feeds[n]).double() for n in feeds))]
        np.testing.assert_allclose(action, ref[0], rtol=0, atol=1e-5)  # SPEC §13's tolerance
        for ours, theirs in zip((h, c), ref[1:]):  # the cell state is unbounded: its rounding scales with it
            np.testing.assert_allclose(ours, theirs, rtol=1e-5, atol=1e-5)


def test_a_module_the_lean_graph_does_not_know_needs_the_traced_graph(tmp_path):
    source = _source("resb", seed=6)
    policy = source.model.policy
    policy.mlp_extractor.policy_net = nn.Sequential(nn.Linear(64, 8), nn.GELU())
    with pytest.raises(ExportError, match=r"does not know the module GELU; `--graph traced` exports any"):
        build(source)
    result = export_policy(source, tmp_path / "gelu.onnx", graph="traced")
    assert result.parity.passed and result.metadata["mhhtof.graph"] == "traced"
    with pytest.raises(ExportError, match="unknown graph form 'fused'"):
        build(source, graph="fused")
