"""The onnxruntime policy runner against tiny hand-built graphs with the SPEC §13 interface: the state it
carries, its session settings, and the strict load (metadata, manifest, damaged files), each refusal one line."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from reference.policy_graphs import HIDDEN, counting_policy, example_metadata  # noqa: E402

from mhhtof.runtime.model_manifest import build_manifest, manifest_path, write_manifest  # noqa: E402
from mhhtof.runtime.onnx_policy import OnnxPolicy, PolicyConfig, PolicyLoadError  # noqa: E402

OBS_DIM = 21


def _with_manifest(path: Path) -> Path:
    data = path.read_bytes()
    write_manifest(manifest_path(path), build_manifest(data, path.name, {}, {}))
    return path


def test_runs_and_carries_the_recurrent_state(tmp_path):
    policy = OnnxPolicy(counting_policy(tmp_path / "p.onnx"), obs_dim=OBS_DIM)
    assert policy.hidden_size == HIDDEN and policy.meta.profile == "vehicle"
    assert policy.metadata["mhhtof.profile"] == "vehicle" and policy.load_time_s > 0
    obs = np.zeros(OBS_DIM)
    obs[:6] = [0.2, -0.2, 0.4, 0.0, 1.0, -1.0]
    policy.reset()
    first = policy.act(obs).copy()
    np.testing.assert_allclose(first, 0.5 * obs[:6], atol=1e-6)
    second = policy.act(obs).copy()
    np.testing.assert_allclose(second, np.clip(0.5 * obs[:6] + 0.1, -1, 1), atol=1e-6)
    third = policy.act(obs).copy()
    np.testing.assert_allclose(third, np.clip(0.5 * obs[:6] + 0.2, -1, 1), atol=1e-6)
    policy.reset()
    np.testing.assert_allclose(policy.act(obs), first, atol=1e-6)


def test_state_swaps_between_two_bound_buffer_pairs(tmp_path):
    """act writes the new state into the other pair (no copy back); reset zeroes the pair the next act reads."""
    policy = OnnxPolicy(counting_policy(tmp_path / "p.onnx"), obs_dim=OBS_DIM)
    policy.reset()
    seen = set()
    for count in range(1, 6):  # h counts the calls since the start (counting_policy)
        policy.act(np.zeros(OBS_DIM))
        h, c = policy.state
        np.testing.assert_array_equal(h, count)
        np.testing.assert_array_equal(c, 0.0)
        seen.add(h.ctypes.data)
    assert len(seen) == 2  # two buffers, alternating
    policy.reset()
    np.testing.assert_array_equal(policy.state[0], 0.0)
    policy.act(np.zeros(OBS_DIM))
    np.testing.assert_array_equal(policy.state[0], 1.0)


def test_session_is_set_up_for_the_device(tmp_path):
    policy = OnnxPolicy(counting_policy(tmp_path / "p.onnx"))
    options = policy.session.get_session_options()
    import onnxruntime as ort

    assert options.intra_op_num_threads == 1 and options.inter_op_num_threads == 1
    assert options.execution_mode == ort.ExecutionMode.ORT_SEQUENTIAL
    assert options.get_session_config_entry("session.intra_op.allow_spinning") == "0"
    assert options.get_session_config_entry("session.inter_op.allow_spinning") == "0"
    assert options.enable_cpu_mem_arena is False
    assert policy.session.get_providers() == ["CPUExecutionProvider"]


def test_action_is_a_reused_buffer_clamped_and_finite(tmp_path):
    policy = OnnxPolicy(counting_policy(tmp_path / "p.onnx"))
    policy.reset()
    obs = np.zeros(OBS_DIM)
    obs[:6] = [10.0, -10.0, 0.5, 0.0, 0.0, 0.0]
    action = policy.act(obs)
    assert action[0] == 1.0 and action[1] == -1.0 and action[2] == pytest.approx(0.25)
    assert policy.act(obs) is action  # bound once: the same output buffer every cycle
    obs[2] = np.nan  # NaN spreads through the MatMul to every action: all of them read as "keep"
    np.testing.assert_array_equal(policy.act(obs), 0.0)


def test_checks_what_the_caller_expects(tmp_path):
    path = counting_policy(tmp_path / "p.onnx")
    with pytest.raises(PolicyLoadError, match="obs size differs: the model takes 21, this run gives 15"):
        OnnxPolicy(path, obs_dim=15)
    with pytest.raises(PolicyLoadError, match="profile differs"):
        OnnxPolicy(path, profile="pedestrian")
    with pytest.raises(PolicyLoadError, match="lambda_max differs"):
        OnnxPolicy(path, lambda_max=(4.0,) * 6)
    OnnxPolicy(path, obs_dim=21, profile="vehicle", lambda_min=(0.0,) * 6, lambda_max=(5.0,) * 6,
               lambda_default=(1.0,) * 6)


@pytest.mark.parametrize("change, message", [
    ({"schema_version": "2"}, "schema version 2, this runtime reads version 1"),
    ({"obs_dim": "15"}, "obs_layout must be a JSON list of 15 names"),
    ({"profile": "bicycle"}, "profile 'bicycle' is not one of"),
    ({"lambda_min": "[0, 0]"}, "lambda_min must be a JSON list of 6"),
    ({"hidden_size": "4"}, "hidden_size 4 but the graph"),
    ({"variant": None}, "mhhtof.variant missing"),
])
def test_refuses_inconsistent_metadata(tmp_path, change, message):
    props = example_metadata()
    for key, value in change.items():
        if value is None:
            del props["mhhtof." + key]
        else:
            props["mhhtof." + key] = value
    path = counting_policy(tmp_path / "p.onnx", metadata=props)
    with pytest.raises(PolicyLoadError, match=message):
        OnnxPolicy(path)


def test_refuses_wrong_sizes_and_missing_metadata(tmp_path):
    with pytest.raises(PolicyLoadError, match=r"outputs \[1, 4\] actions, the planner takes \[1, 6\]"):
        OnnxPolicy(counting_policy(tmp_path / "q.onnx", action_dim=4))
    # a graph of 17 observations is no layout of this runtime, whatever its metadata says
    with pytest.raises(PolicyLoadError, match="obs size 17 is not one this runtime builds"):
        OnnxPolicy(counting_policy(tmp_path / "r.onnx", obs_dim=17,
                                   metadata=example_metadata() | {"mhhtof.obs_dim": "17"}))
    with pytest.raises(PolicyLoadError, match="has no mhhtof metadata"):
        OnnxPolicy(counting_policy(tmp_path / "s.onnx", with_metadata=False))


def test_refuses_missing_damaged_and_foreign_files(tmp_path):
    with pytest.raises(PolicyLoadError, match="not found"):
        OnnxPolicy(tmp_path / "absent.onnx")
    with pytest.raises(PolicyLoadError, match="not a regular file"):
        OnnxPolicy(tmp_path)
    good = counting_policy(tmp_path / "good.onnx").read_bytes()
    cases = {"truncated.onnx": good[: len(good) // 2], "random.onnx": np.random.default_rng(0).bytes(4096),
             "text.onnx": b"not an onnx graph", "empty.onnx": b""}
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(PolicyLoadError) as info:
            OnnxPolicy(tmp_path / name)
        assert "\n" not in str(info.value) and name in str(info.value)
    with pytest.raises(PolicyLoadError, match="over the 100-byte limit"):
        OnnxPolicy(tmp_path / "good.onnx", config=PolicyConfig(max_model_bytes=100))


def test_manifest_is_verified_when_present(tmp_path):
    path = _with_manifest(counting_policy(tmp_path / "p.onnx"))
    assert OnnxPolicy(path, config=PolicyConfig(require_manifest=True)).manifest["sha256"]
    data = bytearray(path.read_bytes())
    data[-1] ^= 0x01  # one flipped bit in the last initializer byte... or the metadata: either way not the file
    path.write_bytes(bytes(data))
    with pytest.raises(PolicyLoadError, match="SHA-256 mismatch"):
        OnnxPolicy(path)
    # a manifest of another file, and an unreadable one
    other = counting_policy(tmp_path / "other.onnx")
    manifest = json.loads(manifest_path(path).read_text())
    manifest_path(other).write_text(json.dumps(manifest))
    with pytest.raises(PolicyLoadError, match="describes 'p.onnx', not 'other.onnx'"):
        OnnxPolicy(other)
    manifest_path(other).write_text("{not json")
    with pytest.raises(PolicyLoadError, match="cannot be read"):
        OnnxPolicy(other)
    alone = counting_policy(tmp_path / "alone.onnx")
    with pytest.raises(PolicyLoadError, match="no manifest alone.manifest.json"):
        OnnxPolicy(alone, config=PolicyConfig(require_manifest=True))


def test_act_rejects_a_wrong_shape_naming_obs(tmp_path):
    # a scalar used to broadcast into all OBS_DIM entries; a wrong length failed with numpy's unnamed message
    policy = OnnxPolicy(counting_policy(tmp_path / "p.onnx"))
    for bad in (0.5, np.zeros(3), np.zeros(OBS_DIM + 1), None):
        with pytest.raises(ValueError, match="obs"):
            policy.act(bad)
