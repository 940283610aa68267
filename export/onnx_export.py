"""`mhhtof export`: a trained policy's actor as one self-contained ONNX file, checked before it is written.

The contract (SPEC §13; runtime/onnx_policy.py is the reader):

    file      one ONNX file, every weight inside it (no external-data sidecar), opset 17, batch 1
    inputs    obs [1, obs_dim] f32 RAW observation (runtime/observation.py), h [1, 1, H] f32, c [1, 1, H] f32,
              episode_start [1] f32
    outputs   action [1, 6] f32 = the deterministic (mean) action clamped to [-1, 1]; h_out, c_out [1, 1, H]
    inside    VecNormalize's observation normalisation and clip; the episode-start mask on the incoming state
              (export/actor_graph.py says why it is written out); the actor only (no critic, no log std)
    state     recurrent variants (lstm-resb, lstm8: H = 8; frenetix-rl: H = 256) carry the LSTM's (h, c);
              non-recurrent ones (resb, ppo-mlp) pass h, c through (H = 8), so every model has one interface
    metadata  the mhhtof.* props of runtime/policy_metadata.py (schema version, profile, obs and action sizes
              and layouts, weight bounds, defaults and delta, variant, training steps, seed, source run, ...)
    manifest  <stem>.manifest.json beside it (runtime/model_manifest.py): SHA-256, size, the metadata, the
              results of the checks below

Before anything is written: ``onnx.checker.check_model(full_check=True)``; the runtime's own loader accepts
the graph (metadata and shapes); and the parity check (export/parity.py) passes: max |Δaction| <= 1e-5 over
1000 steps with episode resets against the trainer's torch policy, the graph's mask confirmed. A failure
raises ``ExportError`` and leaves the destination untouched. The file and its manifest are written to
temporary names and renamed into place, the model first.

Two ways to write the graph, both of the same function and interface (``graph``, ``mhhtof export --graph``):

    lean      (the default) export/lean_graph.py writes the graph node by node from the policy's weights:
              float32 throughout, the observation statistics and every bias folded into the linear layers,
              static shapes, one ONNX LSTM node: 16 onnxruntime kernels for LSTM-ResB instead of 23, ~3 µs
              less per step (README, "Policy step latency")
    traced    torch's TorchScript exporter (``dynamo=False``) traces export/actor_graph.py's ``ActorGraph``:
              any torch module, float64 normalisation and Cast nodes, the tracer's Unsqueeze/Squeeze; kept for
              a policy the lean writer does not know, and as the A/B reference. Its deprecation and tracer
              warnings (the LSTM's parameter checks, fixed batch 1) are expected and silenced.

The parity check verifies either one against the trainer's policy; the form is recorded as ``mhhtof.graph``.
"""

from __future__ import annotations

import io
import json
import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

from mhhtof.export.actor_graph import ActorGraph, ObsNormalization
from mhhtof.export.parity import PARITY_STEPS, PARITY_TOLERANCE, ParityReport, check_parity
from mhhtof.export.source import ExportSource, run_provenance
from mhhtof.runtime.model_manifest import build_manifest, manifest_path, write_manifest
from mhhtof.runtime.observation import OBS_BOUND
from mhhtof.runtime.policy_metadata import ACTION_LAYOUT, SCHEMA_VERSION, PolicyMetadata, obs_layout

OPSET = 17
#: Hidden size of the pass-through state of the non-recurrent variants (SPEC §13's h [1, 1, 8]).
PASS_THROUGH_HIDDEN = 8
#: The graph forms (module docstring); the first is the default.
GRAPHS = ("lean", "traced")
DEFAULT_GRAPH = GRAPHS[0]
#: A bundled default model must stay under this [bytes] (issue 10: "well under 2 MB").
BUNDLED_MAX_BYTES = 2_000_000


class ExportError(RuntimeError):
    """The export failed a check; nothing was written (one line)."""


@dataclass(frozen=True)
class ExportResult:
    path: Path
    manifest_path: Path
    sha256: str
    size_bytes: int
    parity: ParityReport
    metadata: dict[str, str]
    checker: str
    """"passed" (onnx.checker.check_model with full_check)."""
    seconds: float

    def as_record(self) -> dict:
        return {"path": str(self.path), "manifest": str(self.manifest_path), "sha256": self.sha256,
                "size_bytes": self.size_bytes, "onnx_checker": self.checker, "parity": self.parity.as_record(),
                "metadata": self.metadata, "seconds": round(self.seconds, 3)}


def _versions() -> dict[str, str | None]:
    from importlib import metadata

    out: dict[str, str | None] = {}
    for name in ("mhhtof", "torch", "onnx", "onnxruntime", "stable-baselines3", "sb3-contrib"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def policy_metadata(source: ExportSource, actor: ActorGraph, graph: str = DEFAULT_GRAPH) -> PolicyMetadata:
    """The mhhtof.* metadata of ``source`` exported as ``actor`` in the form ``graph``."""
    from mhhtof.trainer.variants import get_variant

    normalization = ObsNormalization.from_vec_normalize(source.vec_normalize)
    extra = {"git_commit": source.git_commit, "exported": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
             "exporter": json.dumps(_versions(), sort_keys=True), "opset": str(OPSET), "graph": graph}
    if normalization is not None:
        extra["normalization"] = json.dumps({"epsilon": normalization.epsilon, "clip_obs": normalization.clip_obs})
    extra.update(source.extra)
    return PolicyMetadata(
        schema_version=SCHEMA_VERSION, profile=source.profile, obs_dim=actor.obs_dim,
        obs_layout=obs_layout(actor.obs_dim), obs_bound=OBS_BOUND,
        obs_normalization="vecnormalize" if normalization is not None else "none", action_dim=actor.action_dim,
        action_layout=ACTION_LAYOUT, action_low=actor.low, action_high=actor.high,
        lambda_min=tuple(source.lambda_min), lambda_max=tuple(source.lambda_max),
        lambda_default=tuple(source.lambda_default), lambda_delta=source.lambda_delta,
        hidden_size=actor.hidden_size, recurrent=actor.recurrent, variant=source.variant,
        algorithm=get_variant(source.variant).algorithm, training_steps=int(source.training_steps),
        seed=int(source.seed), source_run=source.source_run, source_model=source.source_model, extra=extra)


def trace(actor: ActorGraph):
    """The onnx.ModelProto of ``actor`` (weights inside, static batch-1 shapes)."""
    import onnx
    import torch as th

    buffer = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # module docstring: expected exporter and tracer warnings
        with th.no_grad():
            th.onnx.export(actor, actor.example_inputs(), buffer, dynamo=False, opset_version=OPSET,
                           input_names=["obs", "h", "c", "episode_start"],
                           output_names=["action", "h_out", "c_out"], do_constant_folding=True)
    return onnx.load_from_string(buffer.getvalue())


def build(source: ExportSource, graph: str = DEFAULT_GRAPH) -> tuple[bytes, dict[str, str]]:
    """The checked graph of ``source`` in the form ``graph`` (module docstring) as bytes, and its metadata props
    (onnx.checker passed; not yet parity)."""
    import onnx
    from onnx.external_data_helper import uses_external_data

    from mhhtof.export.lean_graph import LeanGraphError, build_lean_graph

    if graph not in GRAPHS:
        raise ExportError(f"unknown graph form {graph!r}; choose one of {', '.join(GRAPHS)}")
    if source.profile not in ("vehicle", "pedestrian"):
        raise ExportError(f"unknown profile {source.profile!r}")
    try:
        actor = ActorGraph(source.model.policy, ObsNormalization.from_vec_normalize(source.vec_normalize),
                           pass_through_hidden=PASS_THROUGH_HIDDEN).eval()
    except ValueError as error:
        raise ExportError(f"{source.source_model}: {error}") from None
    meta = policy_metadata(source, actor, graph)
    if graph == "lean":
        try:
            model = build_lean_graph(actor)
        except LeanGraphError as error:
            raise ExportError(f"{source.source_model}: {error}; `--graph traced` exports any torch module") from None
    else:
        model = trace(actor)
    if any(uses_external_data(t) for t in model.graph.initializer):
        raise ExportError("the traced graph stores weights outside the file; the contract wants one file")
    names_in = [i.name for i in model.graph.input]
    if names_in != ["obs", "h", "c", "episode_start"]:
        raise ExportError(f"the traced graph's inputs are {names_in}: an input was dropped by the trace")
    props = meta.as_props()
    onnx.helper.set_model_props(model, props)
    model.producer_name = "mhhtof export"
    model.doc_string = ("mhhtof policy actor (SPEC §13): obs, h, c, episode_start -> action (clamped), h_out, "
                        f"c_out; variant {source.variant}, profile {source.profile}")
    try:
        onnx.checker.check_model(model, full_check=True)
    except onnx.checker.ValidationError as error:
        raise ExportError(f"onnx.checker refused the graph: {' '.join(str(error).split())[:200]}") from None
    return model.SerializeToString(), props


def export_policy(source: ExportSource, out_path: Path | str, *, parity_steps: int = PARITY_STEPS,
                  parity_seed: int = 0, max_bytes: int | None = None, graph: str = DEFAULT_GRAPH) -> ExportResult:
    """Export ``source`` to ``out_path`` (+ its manifest) after every check of the module docstring passed;
    ExportError, with nothing written, otherwise. ``max_bytes``: refuse a larger graph (the bundled limit);
    ``graph``: the form of the graph (module docstring)."""
    from mhhtof.runtime.onnx_policy import OnnxPolicy, PolicyLoadError

    started = time.perf_counter()
    out_path = Path(out_path)
    if out_path.suffix.lower() != ".onnx":
        raise ExportError(f"{out_path}: the output must be an .onnx file")
    if out_path.exists() and not out_path.is_file():
        raise ExportError(f"{out_path} exists and is not a file")
    data, props = build(source, graph)
    if max_bytes is not None and len(data) > max_bytes:
        raise ExportError(f"the graph is {len(data)} bytes, over the {max_bytes}-byte limit")
    try:  # the device's loader must accept it: shapes, metadata, profile, obs size, weight bounds
        OnnxPolicy(out_path, model_bytes=data, profile=source.profile, obs_dim=source.obs_dim,
                   lambda_min=source.lambda_min, lambda_max=source.lambda_max, lambda_default=source.lambda_default)
    except PolicyLoadError as error:
        raise ExportError(f"the runtime refuses the exported graph: {error}") from None
    parity = check_parity(data, source, steps=parity_steps, seed=parity_seed, tolerance=PARITY_TOLERANCE)
    if not parity.passed:
        raise ExportError(f"parity check failed: max |Δaction| {parity.max_abs_action_diff:.3g} (runtime "
                          f"{parity.max_abs_action_diff_runtime:.3g}), max |Δstate| {parity.max_abs_state_diff:.3g}, "
                          f"mask {parity.mask_max_abs_diff:.3g} over {parity.steps} steps; tolerance "
                          f"{parity.tolerance:g}; nothing written")
    manifest = build_manifest(data, out_path.name, props, {"onnx_checker": "passed", "parity": parity.as_record()})
    provenance = run_provenance(source)
    if provenance:
        manifest["provenance"] = provenance
    out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_path.with_name(out_path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, out_path)
    write_manifest(manifest_path(out_path), manifest)
    return ExportResult(path=out_path, manifest_path=manifest_path(out_path), sha256=manifest["sha256"],
                        size_bytes=len(data), parity=parity, metadata=props, checker="passed",
                        seconds=time.perf_counter() - started)


def install_bundled(source: ExportSource, folder: Path | None = None, **kwargs) -> ExportResult:
    """Export ``source`` as the bundled model of its profile: ``<folder>/<profile>.onnx`` + manifest, ``folder``
    by default the package data (runtime/data/models/; the source tree in an editable install), at most
    BUNDLED_MAX_BYTES."""
    from mhhtof.runtime.bundled_models import bundled_models_dir

    folder = bundled_models_dir() if folder is None else Path(folder)
    return export_policy(source, folder / f"{source.profile}.onnx", max_bytes=BUNDLED_MAX_BYTES, **kwargs)


__all__ = ["export_policy", "install_bundled", "build", "trace", "policy_metadata", "ExportError", "ExportResult",
           "OPSET", "PASS_THROUGH_HIDDEN", "BUNDLED_MAX_BYTES", "GRAPHS", "DEFAULT_GRAPH"]
