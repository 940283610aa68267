"""The exported actor written out node by node from the policy's own weights: the default graph of `mhhtof export`.

The same function as export/actor_graph.py's ``ActorGraph`` (SPEC §13 interface, batch 1, static shapes), in
fewer onnxruntime kernels, because one kernel costs about as much as its arithmetic at these sizes (README,
"Policy step latency"): no float64, no Cast, no Shape/Gather/Unsqueeze chains, every bias and the observation
statistics folded into the linear layers. With D = obs_dim, H = hidden size, the graph of LSTM-ResB is

    d      = obs - mean32                                          Sub     [1, D]  (float32 mean, rounding e)
    d      = min(max(d, lo), hi)                                   Max,Min lo/hi = -/+ clip std - e, per feature
    x0     = relu(W0' d + b0')                                     Gemm+Relu  W0' = W0 / std, b0' = b0 + W0' e
    block  t = relu([W1; 0] x + [b1; 1])      (t[64] = 1 exactly)  Gemm+Relu  (x2 ResBlocks)
           x = relu([W2, b2] t + x)           (residual as C)      Gemm+Relu
    keep   = 1 - episode_start;  h_in = h keep;  c_in = c keep     Sub, Mul, Mul
    h_out, c_out = LSTM(reshape(x, [1, 1, 64]), h_in, c_in)        Reshape, LSTM (no Y output)
    action = clip(Wa reshape(h_out, [1, H]) + ba, low, high)       Reshape, Gemm, Clip

21 ONNX nodes, 16 kernels once onnxruntime has fused each Gemm with its Relu (or Tanh), where the trace of
``ActorGraph`` runs 23. Why each fold is exact up to float32 rounding:

* normalisation: VecNormalize computes n = clip((obs - mean) / std, +-clip) in float64 (std = sqrt(var + eps))
  and casts n to float32. Here mean32 = float32(mean) and e = mean32 - mean (float64), so
  obs - mean = d + e and  n = clip((d + e) / std) = (clip(d, -clip std - e, clip std - e) + e) / std; the
  first affine map W n + b is then W' d + b' with W' = W / std, b' = b + W' e (both formed in float64, then
  rounded once). obs - mean32 is exact for an observation within a factor 2 of the mean (Sterbenz) and
  rounds by 2^-24 relative otherwise, so a feature of tiny variance (std near sqrt(eps)) keeps its precision
  (the float32 mean's own rounding, amplified by 1 / std, is the constant e, taken care of in float64):
  this is why the graph needs no float64. The first affine map is the extractor's projection, the first
  policy layer (ppo-mlp) or the LSTM's input weights (frenetix-rl).
* ResBlock relu(x + W2 relu(W1 x + b1) + b2): the first Gemm gets one more output row, weight 0 and bias 1, so
  t[-1] = relu(1) = 1; the second Gemm takes [W2, b2] (b2 as the last column, multiplied by that 1) and the
  block input x as its C operand: W2 t + b2 + x in one Gemm, fused with its Relu.
* the mask h (1 - episode_start) is the trace's, unconditional (export/actor_graph.py says why).

Measured, not kept: the LSTM step as explicit gate arithmetic (one Gemm and one MatMul for the gates, one
Sigmoid with tanh(z) = 2 sigmoid(2 z) - 1, Split, then c and h elementwise: 13 kernels instead of LSTM and two
Reshapes) costs ~2 µs more per step than the ONNX LSTM op at H = 8; folding the mean into the first layer's
bias (dropping the Sub) loses the precision argument above for a feature of tiny variance (the pedestrian
run's goal_flag has std 1e-4), for ~0.5 µs.

Non-recurrent variants (resb, ppo-mlp) pass the masked state through (h_out = h_in, c_out = c_in). The module
walk knows the layers the variants are built of (Linear, ReLU, Tanh, sequences of them, ResidualExtractor,
FlattenExtractor, a one-layer LSTM); anything else raises ``LeanGraphError`` (the traced graph, ``mhhtof export
--graph traced``, handles any torch module). The parity check (export/parity.py) verifies the result against the
trainer's policy before anything is written.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

class LeanGraphError(ValueError):
    """The policy has a module the lean graph does not know (one line)."""


@dataclass(frozen=True)
class _Dense:
    """y = act(W x + b); W (out, in), b (out,) float64; act "Relu", "Tanh" or None."""

    weight: np.ndarray
    bias: np.ndarray
    act: str | None


@dataclass(frozen=True)
class _ResBlock:
    """y = relu(x + W2 relu(W1 x + b1) + b2) (trainer/networks.py ResBlock), float64 weights."""

    w1: np.ndarray
    b1: np.ndarray
    w2: np.ndarray
    b2: np.ndarray


@dataclass(frozen=True)
class _Lstm:
    """One LSTM step, torch's gate order (i, f, g, o): w_ih (4H, in), w_hh (4H, H), bias = b_ih + b_hh (4H,)."""

    w_ih: np.ndarray
    w_hh: np.ndarray
    bias: np.ndarray


def _f64(tensor) -> np.ndarray:
    return tensor.detach().cpu().double().numpy().copy()


def _layers_of(module) -> list:
    """The layers of an extractor or MLP in order (module docstring: the modules it knows)."""
    from stable_baselines3.common.torch_layers import FlattenExtractor
    from torch import nn

    from mhhtof.trainer.networks import ResBlock, ResidualExtractor

    if isinstance(module, FlattenExtractor):
        return []  # a flat Box observation [1, D] is already flat
    if isinstance(module, ResidualExtractor):
        return _layers_of(module.projection) + _layers_of(module.blocks)
    if isinstance(module, ResBlock):
        if not isinstance(module.act, nn.ReLU):
            raise LeanGraphError(f"a ResBlock with {type(module.act).__name__} (the lean graph knows ReLU)")
        return [_ResBlock(_f64(module.fc1.weight), _f64(module.fc1.bias), _f64(module.fc2.weight),
                          _f64(module.fc2.bias))]
    if isinstance(module, nn.Sequential):
        layers: list = []
        for child in module:
            if isinstance(child, (nn.ReLU, nn.Tanh)):
                act = "Relu" if isinstance(child, nn.ReLU) else "Tanh"
                if not layers or not isinstance(layers[-1], _Dense) or layers[-1].act is not None:
                    raise LeanGraphError(f"an activation {act} that does not follow a Linear layer")
                layers[-1] = _Dense(layers[-1].weight, layers[-1].bias, act)
            else:
                layers.extend(_layers_of(child))
        return layers
    if isinstance(module, nn.Linear):
        bias = _f64(module.bias) if module.bias is not None else np.zeros(module.out_features)
        return [_Dense(_f64(module.weight), bias, None)]
    if isinstance(module, nn.Identity):
        return []
    raise LeanGraphError(f"the lean graph does not know the module {type(module).__name__}")


class _Graph:
    """Nodes and float32 initialisers under construction, with unique names."""

    def __init__(self) -> None:
        self.nodes: list = []
        self.initializers: list = []

    def const(self, name: str, value: np.ndarray, dtype=np.float32) -> str:
        from onnx import numpy_helper

        self.initializers.append(numpy_helper.from_array(np.ascontiguousarray(value, dtype=dtype), name))
        return name

    def node(self, op: str, inputs: list[str], name: str, outputs: list[str] | None = None, **attrs) -> str:
        from onnx import helper

        outputs = outputs or [name]
        self.nodes.append(helper.make_node(op, inputs, outputs, name=f"{name}/{op}", **attrs))
        return outputs[0]


def _emit_dense(g: _Graph, x: str, layer: _Dense, name: str, out: str | None = None) -> str:
    y = g.node("Gemm", [x, g.const(f"{name}/weight", layer.weight), g.const(f"{name}/bias", layer.bias)],
               f"{name}/gemm" if layer.act else (out or name), transB=1)
    if layer.act:
        y = g.node(layer.act, [y], out or name)
    return y


def _emit_resblock(g: _Graph, x: str, block: _ResBlock, name: str) -> str:
    width = block.w1.shape[1]
    # t = relu([W1; 0] x + [b1; 1]): one more row whose output is relu(1) = 1
    w1 = np.vstack([block.w1, np.zeros((1, width))])
    b1 = np.concatenate([block.b1, [1.0]])
    t = g.node("Relu", [g.node("Gemm", [x, g.const(f"{name}/fc1/weight", w1), g.const(f"{name}/fc1/bias", b1)],
                               f"{name}/fc1", transB=1)], f"{name}/fc1/relu")
    # relu([W2, b2] t + x): the bias rides on t's constant 1, the shortcut is Gemm's C operand
    w2 = np.hstack([block.w2, block.b2[:, None]])
    y = g.node("Gemm", [t, g.const(f"{name}/fc2/weight", w2), x], f"{name}/fc2", transB=1)
    return g.node("Relu", [y], f"{name}/out")


def _emit_lstm(g: _Graph, x: str, cell: _Lstm, h_in: str, c_in: str, features: int) -> tuple[str, str]:
    """The ONNX LSTM op on x [1, features]: outputs named h_out, c_out [1, 1, H]."""
    hidden = cell.w_hh.shape[1]
    # torch's gate blocks (i, f, g, o) -> ONNX's (i, o, f, c)
    order = np.concatenate([np.arange(k * hidden, (k + 1) * hidden) for k in (0, 3, 1, 2)])
    x3 = g.node("Reshape", [x, g.const("lstm/x_shape", np.array([1, 1, features]), np.int64)], "lstm/x")
    bias = np.concatenate([cell.bias[order], np.zeros(4 * hidden)])  # Wb + Rb: the sum in Wb, Rb zero
    g.node("LSTM", [x3, g.const("lstm/W", cell.w_ih[order][None]), g.const("lstm/R", cell.w_hh[order][None]),
                    g.const("lstm/B", bias[None]), "", h_in, c_in], "lstm", outputs=["", "h_out", "c_out"],
           hidden_size=hidden)
    return "h_out", "c_out"


def _fold_input(layer, inv_std: np.ndarray, shift: np.ndarray):
    """``layer`` with its input columns scaled by inv_std and the constant input shift taken into its bias."""
    if isinstance(layer, _Dense):
        weight = layer.weight * inv_std[None, :]
        return _Dense(weight, layer.bias + weight @ shift, layer.act)
    if isinstance(layer, _Lstm):
        w_ih = layer.w_ih * inv_std[None, :]
        return _Lstm(w_ih, layer.w_hh, layer.bias + w_ih @ shift)
    raise LeanGraphError(f"the observation normalisation cannot fold into a {type(layer).__name__.strip('_')}")


def build_lean_graph(actor):
    """The onnx.ModelProto (no metadata yet) of ``actor`` (an export.actor_graph.ActorGraph) as the module
    docstring writes it; ``LeanGraphError`` for a module it does not know."""
    import onnx
    from onnx import TensorProto, helper

    from mhhtof.export.onnx_export import OPSET  # the traced graph's, recorded as mhhtof.opset

    g = _Graph()
    layers = _layers_of(actor.extractor)
    head = _layers_of(actor.policy_net)
    lstm = None
    if actor.lstm is not None:
        lstm = _Lstm(_f64(actor.lstm.weight_ih_l0), _f64(actor.lstm.weight_hh_l0),
                     _f64(actor.lstm.bias_ih_l0) + _f64(actor.lstm.bias_hh_l0))
    action = _layers_of(actor.action_net)
    if len(action) != 1 or not isinstance(action[0], _Dense) or action[0].act is not None:
        raise LeanGraphError("the action head must be one Linear layer")

    x = "obs"
    stats = actor.normalization
    if stats is not None:
        mean = np.asarray(stats.mean, dtype=np.float64)
        std = np.sqrt(np.asarray(stats.var, dtype=np.float64) + stats.epsilon)
        mean32 = mean.astype(np.float32)
        shift = mean32.astype(np.float64) - mean  # e: obs - mean = (obs - mean32) + e
        clip = float(stats.clip_obs)
        x = g.node("Sub", ["obs", g.const("norm/mean", mean32[None])], "norm/centred")
        x = g.node("Max", [x, g.const("norm/low", (-clip * std - shift)[None])], "norm/clip_low")
        x = g.node("Min", [x, g.const("norm/high", (clip * std - shift)[None])], "norm/clip_high")
        # the first affine map after the observation: extractor, else LSTM, else policy layers, else the head
        if layers:
            layers[0] = _fold_input(layers[0], 1.0 / std, shift)
        elif lstm is not None:
            lstm = _fold_input(lstm, 1.0 / std, shift)
        elif head:
            head[0] = _fold_input(head[0], 1.0 / std, shift)
        else:
            action[0] = _fold_input(action[0], 1.0 / std, shift)

    for k, layer in enumerate(layers):
        x = (_emit_dense(g, x, layer, f"extractor/{k}") if isinstance(layer, _Dense)
             else _emit_resblock(g, x, layer, f"extractor/{k}"))
    hidden = actor.hidden_size
    keep = g.node("Sub", [g.const("mask/one", np.ones(1)), "episode_start"], "mask/keep")
    if lstm is not None:
        h_in = g.node("Mul", ["h", keep], "mask/h")
        c_in = g.node("Mul", ["c", keep], "mask/c")
        h_out, _ = _emit_lstm(g, x, lstm, h_in, c_in, lstm.w_ih.shape[1])
        x = g.node("Reshape", [h_out, g.const("lstm/y_shape", np.array([1, hidden]), np.int64)], "lstm/y")
    else:
        g.node("Mul", ["h", keep], "mask/h", outputs=["h_out"])
        g.node("Mul", ["c", keep], "mask/c", outputs=["c_out"])
    for k, layer in enumerate(head):
        x = _emit_dense(g, x, layer, f"policy_net/{k}")
    x = _emit_dense(g, x, action[0], "action_net")
    g.node("Clip", [x, g.const("action/low", np.array(actor.low)), g.const("action/high", np.array(actor.high))],
           "action/clamp", outputs=["action"])

    f32 = TensorProto.FLOAT
    inputs = [helper.make_tensor_value_info("obs", f32, [1, actor.obs_dim]),
              helper.make_tensor_value_info("h", f32, [1, 1, hidden]),
              helper.make_tensor_value_info("c", f32, [1, 1, hidden]),
              helper.make_tensor_value_info("episode_start", f32, [1])]
    outputs = [helper.make_tensor_value_info("action", f32, [1, actor.action_dim]),
               helper.make_tensor_value_info("h_out", f32, [1, 1, hidden]),
               helper.make_tensor_value_info("c_out", f32, [1, 1, hidden])]
    graph = helper.make_graph(g.nodes, "mhhtof_actor", inputs, outputs, g.initializers)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)])
    model.ir_version = 8
    return onnx.shape_inference.infer_shapes(model, strict_mode=True)


__all__ = ["build_lean_graph", "LeanGraphError"]
