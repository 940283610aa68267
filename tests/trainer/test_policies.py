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
