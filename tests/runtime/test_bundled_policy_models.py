"""The policy models this build bundles (runtime/data/models/): each one loads strictly on the device (its
manifest required), passed the export's checks against its training checkpoint, says where it came from, and
was trained for the observation the runtime builds today for its profile. Skipped for a profile without one."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mhhtof.runtime.bundled_models import bundled_models_dir
from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.model_manifest import manifest_path, read_manifest
from mhhtof.runtime.observation import ObservationConfig
from mhhtof.runtime.onnx_policy import OnnxPolicy, PolicyConfig


@pytest.mark.parametrize("profile", ["pedestrian", "vehicle"])
def test_bundled_model(profile):
    path = bundled_models_dir() / f"{profile}.onnx"
    if not path.exists():
        pytest.skip(f"this build bundles no {profile} model")
    assert path.stat().st_size < 2_000_000
    policy = OnnxPolicy(path, profile=profile, config=PolicyConfig(require_manifest=True))
    manifest = read_manifest(manifest_path(path))
    # the export's checks against the run's torch policy, recorded when it was installed
    assert manifest["checks"]["onnx_checker"] == "passed"
    parity = manifest["checks"]["parity"]
    assert parity["passed"] and parity["max_abs_action_diff"] <= 1e-5 and parity["episode_starts"] >= 1
    # provenance: the command, seed, steps and the scenario lists, validation disjoint from training
    prov = manifest["provenance"]
    assert prov["profile"] == profile and "mhhtof train" in prov["command"]
    assert prov["training_steps"] == int(policy.meta.training_steps) > 0
    assert prov["train_scenarios"] and prov["val_scenarios"]
    assert not set(prov["train_scenarios"]) & set(prov["val_scenarios"])
    assert prov["evaluations"] and all(0.0 <= e["goal_rate"] <= 1.0 for e in prov["evaluations"])
    # trained on the observation the runtime builds for this profile now (same scales and layout)
    built = ObservationConfig.for_planner(PlannerConfig.for_profile(profile), include_weights=policy.obs_dim == 21)
    recorded = json.loads(manifest["metadata"]["mhhtof.obs_config"])
    for key, value in recorded.items():
        assert np.allclose(getattr(built, key), value), key
    # and it acts: a finite action in the box for a zero observation, on a fresh episode
    policy.reset()
    action = policy.act(np.zeros(policy.obs_dim, np.float32))
    assert action.shape == (6,) and np.all(np.isfinite(action)) and np.all(np.abs(action) <= 1.0)
