"""The export (export/): parity with the trainer's torch policy for every variant on freshly initialised
networks, the episode-start mask inside the graph, metadata and manifest, and nothing written on a failure."""

from __future__ import annotations

import json

import numpy as np
import onnx
import onnxruntime as ort
import pytest

from mhhtof.export.onnx_export import ExportError, build, export_policy, install_bundled, trace
from mhhtof.export.parity import PARITY_TOLERANCE, check_parity, mask_difference
from mhhtof.export.source import fresh_source
from mhhtof.runtime.bundled_models import BundledModelMissing, bundled_model_path
from mhhtof.runtime.model_manifest import manifest_path, sha256_hex
from mhhtof.runtime.onnx_policy import OnnxPolicy, PolicyConfig
from mhhtof.runtime.policy_metadata import SCHEMA_VERSION
from mhhtof.trainer.variants import VARIANTS

HIDDEN = {"lstm-resb": 8, "lstm8": 8, "resb": 8, "ppo-mlp": 8, "frenetix-rl": 256}


def _source(variant: str, seed: int = 0, obs_dim: int = 21, profile: str = "pedestrian"):
    """A fresh model with non-trivial VecNormalize statistics (the normalisation must be in the graph)."""
    rng = np.random.default_rng(seed + 100)
    return fresh_source(variant, profile=profile, obs_dim=obs_dim, seed=seed,
                        obs_mean=rng.normal(0.0, 1.0, obs_dim), obs_var=rng.uniform(0.05, 3.0, obs_dim))


def _session(data: bytes) -> ort.InferenceSession:
    return ort.InferenceSession(data, providers=["CPUExecutionProvider"])


def test_every_variant_is_covered():
    assert set(HIDDEN) == set(VARIANTS)


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_parity_with_resets_for_every_variant(tmp_path, variant):
    source = _source(variant)
    result = export_policy(source, tmp_path / f"{variant}.onnx")
    parity = result.parity
    assert parity.steps == 1000 and parity.episode_starts >= 5 and parity.passed
    assert parity.max_abs_action_diff <= PARITY_TOLERANCE and parity.max_abs_action_diff_runtime <= PARITY_TOLERANCE
    assert parity.mask_max_abs_diff <= 1e-6
    # one self-contained file (no external-data sidecar) and its manifest, nothing else
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([f"{variant}.onnx", f"{variant}.manifest.json"])
    model = onnx.load(str(result.path), load_external_data=False)
    assert all(t.data_location == onnx.TensorProto.DEFAULT for t in model.graph.initializer)
    assert [i.name for i in model.graph.input] == ["obs", "h", "c", "episode_start"]
    assert [o.name for o in model.graph.output] == ["action", "h_out", "c_out"]
    policy = OnnxPolicy(result.path, obs_dim=21, profile="pedestrian",
                        config=PolicyConfig(require_manifest=True))
    assert policy.hidden_size == HIDDEN[variant] and policy.meta.variant == variant
    assert policy.meta.recurrent == (variant in ("lstm-resb", "lstm8", "frenetix-rl"))


def test_paper_observation_of_15_features_exports(tmp_path):
    result = export_policy(_source("lstm-resb", obs_dim=15, profile="vehicle"), tmp_path / "p15.onnx")
    policy = OnnxPolicy(result.path)
    assert policy.obs_dim == 15 and policy.meta.profile == "vehicle" and len(policy.meta.obs_layout) == 15
    assert result.parity.passed


def test_episode_start_resets_the_state_inside_the_graph():
    """episode_start = 1 with a non-zero state gives what a zero state gives; with 0 the state matters."""
    data, _ = build(_source("lstm-resb", seed=3))
    session = _session(data)
    assert mask_difference(session) <= 1e-6
    rng = np.random.default_rng(0)
    x = rng.standard_normal((1, 21)).astype(np.float32)
    h = 3 * rng.standard_normal((1, 1, 8)).astype(np.float32)
    c = 3 * rng.standard_normal((1, 1, 8)).astype(np.float32)
    zero = np.zeros_like(h)
    feeds = {"obs": x, "h": h, "c": c}
    started = session.run(None, {**feeds, "episode_start": np.ones(1, np.float32)})
    fresh = session.run(None, {"obs": x, "h": zero, "c": zero, "episode_start": np.ones(1, np.float32)})
    carried = session.run(None, {**feeds, "episode_start": np.zeros(1, np.float32)})
    for a, b in zip(started, fresh):
        np.testing.assert_allclose(a, b, atol=1e-7)
    assert np.max(np.abs(carried[0] - fresh[0])) > 1e-4  # the state does reach the action mid-episode


def test_a_naive_trace_that_drops_the_mask_fails_the_mask_check():
    """Tracing sb3-contrib's own forward bakes in the branch of the example input (no episode start): the
    graph then ignores or drops episode_start. The mask check must catch it, and the export refuse such a graph."""
    import io
    import warnings

    import torch as th
    from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
    from stable_baselines3.common.policies import ActorCriticPolicy

    policy = _source("lstm-resb", seed=4).model.policy

    class SB3Actor(th.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.policy = policy

        def forward(self, obs, h, c, episode_start):
            # as sb3-contrib's get_distribution does it (its own _process_sequence: the trainer's policies carry
            # LeanRecurrentPPO's, which masks without a branch)
            features = super(ActorCriticPolicy, self.policy).extract_features(obs, self.policy.pi_features_extractor)
            latent, (h_out, c_out) = RecurrentActorCriticPolicy._process_sequence(features, (h, c), episode_start,
                                                                                  self.policy.lstm_actor)
            return self.policy.action_net(self.policy.mlp_extractor.forward_actor(latent)), h_out, c_out

    buffer = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        th.onnx.export(SB3Actor().eval(), (th.zeros(1, 21), th.ones(1, 1, 8), th.ones(1, 1, 8), th.zeros(1)), buffer,
                       dynamo=False, opset_version=17, input_names=["obs", "h", "c", "episode_start"],
                       output_names=["action", "h_out", "c_out"])
    assert mask_difference(_session(buffer.getvalue())) > 1e-3


def test_metadata_and_manifest(tmp_path):
    source = _source("lstm-resb", seed=5)
    source.training_steps, source.source_run, source.source_model = 1234, "/runs/x", "best"
    result = export_policy(source, tmp_path / "m.onnx")
    props = {p.key: p.value for p in onnx.load(str(result.path)).metadata_props}
    assert props["mhhtof.schema_version"] == str(SCHEMA_VERSION)
    assert props["mhhtof.profile"] == "pedestrian" and props["mhhtof.variant"] == "lstm-resb"
    assert props["mhhtof.obs_dim"] == "21" and len(json.loads(props["mhhtof.obs_layout"])) == 21
    assert props["mhhtof.action_dim"] == "6" and json.loads(props["mhhtof.action_layout"])[0] == "ae"
    assert props["mhhtof.training_steps"] == "1234" and props["mhhtof.seed"] == "5"
    assert props["mhhtof.source_run"] == "/runs/x" and props["mhhtof.source_model"] == "best"
    assert props["mhhtof.obs_normalization"] == "vecnormalize"
    assert json.loads(props["mhhtof.lambda_delta"]) == [0.5] * 6
    manifest = json.loads(manifest_path(result.path).read_text())
    assert manifest["sha256"] == sha256_hex(result.path.read_bytes()) == result.sha256
    assert manifest["file"] == "m.onnx" and manifest["metadata"] == props
    assert manifest["checks"]["onnx_checker"] == "passed" and manifest["checks"]["parity"]["passed"] is True


def test_nothing_is_written_when_parity_fails(tmp_path, monkeypatch):
    """A graph of another network (a different seed) for this source: the parity check must refuse it."""
    import mhhtof.export.onnx_export as onnx_export

    other, _ = build(_source("ppo-mlp", seed=8))
    source = _source("ppo-mlp", seed=9)
    _, props = build(source)
    report = check_parity(other, source, steps=1000)
    assert not report.passed and report.max_abs_action_diff > PARITY_TOLERANCE
    monkeypatch.setattr(onnx_export, "build", lambda src, graph="lean": (other, props))
    out = tmp_path / "refused.onnx"
    with pytest.raises(ExportError, match="parity check failed"):
        export_policy(source, out)
    assert list(tmp_path.iterdir()) == []


def test_refuses_bad_destinations(tmp_path):
    source = _source("ppo-mlp")
    with pytest.raises(ExportError, match=r"must be an \.onnx file"):
        export_policy(source, tmp_path / "model.bin")
    (tmp_path / "dir.onnx").mkdir()
    with pytest.raises(ExportError, match="not a file"):
        export_policy(source, tmp_path / "dir.onnx")


def test_install_bundled_and_the_lookup(tmp_path):
    with pytest.raises(BundledModelMissing, match="no bundled vehicle model in this build; train and export one: "
                                                  "mhhtof train .* mhhtof export .* --install-bundled"):
        bundled_model_path("vehicle", folder=tmp_path)
    result = install_bundled(_source("lstm-resb", profile="vehicle"), folder=tmp_path)
    assert result.path == tmp_path / "vehicle.onnx" and result.size_bytes < 2_000_000
    path = bundled_model_path("vehicle", folder=tmp_path)
    assert OnnxPolicy(path, profile="vehicle", config=PolicyConfig(require_manifest=True)).meta.profile == "vehicle"
    manifest_path(path).unlink()
    with pytest.raises(BundledModelMissing, match="has no manifest"):
        bundled_model_path("vehicle", folder=tmp_path)


def test_trace_keeps_every_input():
    for variant in ("ppo-mlp", "resb"):  # the non-recurrent ones: episode_start must survive the trace
        from mhhtof.export.actor_graph import ActorGraph, ObsNormalization

        source = _source(variant)
        actor = ActorGraph(source.model.policy, ObsNormalization.from_vec_normalize(source.vec_normalize)).eval()
        assert [i.name for i in trace(actor).graph.input] == ["obs", "h", "c", "episode_start"]


def test_normalisation_edge_cases_keep_parity(tmp_path):
    """Features of (near) zero variance (a constant flag; std = sqrt(epsilon)) are normalised in float64 as
    VecNormalize does; a run without observation normalisation exports without it."""
    rng = np.random.default_rng(11)
    mean, var = rng.normal(size=21), rng.uniform(0.1, 2.0, 21)
    var[3], var[9], (mean[6], var[6]) = 1e-7, 1e-5, (0.0, 0.0)
    source = fresh_source("lstm8", obs_mean=mean, obs_var=var)
    data, props = build(source)
    assert props["mhhtof.obs_normalization"] == "vecnormalize"
    report = check_parity(data, source)
    assert report.passed, report.as_record()
    plain = _source("ppo-mlp", seed=12)
    plain.vec_normalize.norm_obs = False
    result = export_policy(plain, tmp_path / "plain.onnx")
    assert result.metadata["mhhtof.obs_normalization"] == "none" and result.parity.passed
