"""The runtime stays light (STYLE: dependency direction): importing it in a fresh interpreter leaves the
trainer's stack out of sys.modules."""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY = ("torch", "commonroad", "stable_baselines3", "sb3_contrib", "gymnasium")


def test_runtime_import_leaves_heavy_packages_out():
    code = (
        "import json, sys\n"
        "import mhhtof.runtime, mhhtof.runtime.planner, mhhtof.runtime.warmup, mhhtof.runtime.plan_input\n"
        "import mhhtof.runtime.world_model, mhhtof.runtime.config, mhhtof.runtime.profiles\n"
        "import mhhtof.runtime.loop, mhhtof.runtime.guidance, mhhtof.runtime.loop.replay\n"
        "from mhhtof.runtime.kernels import cycle, candidates, frenet, polynomials, feasibility, collision\n"
        "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    loaded = set(json.loads(out.stdout.strip().splitlines()[-1]))
    assert not loaded & set(HEAVY), loaded & set(HEAVY)


def test_loading_and_running_a_policy_leaves_heavy_packages_out(tmp_path):
    """The device's policy path: the runner, its metadata and manifest checks, the bundled lookup, a model loaded
    (with its manifest verified) and run for a few cycles with a reset, in a fresh interpreter."""
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from reference.policy_graphs import counting_policy

    from mhhtof.runtime.model_manifest import build_manifest, manifest_path, write_manifest

    model = counting_policy(tmp_path / "p.onnx")
    write_manifest(manifest_path(model), build_manifest(model.read_bytes(), model.name, {}, {}))
    code = (
        "import json, sys\n"
        "import numpy as np\n"
        "from mhhtof.runtime.onnx_policy import OnnxPolicy, PolicyConfig\n"
        "from mhhtof.runtime.bundled_models import bundled_models_dir\n"
        "import mhhtof.runtime.weights\n"
        f"policy = OnnxPolicy({str(model)!r}, obs_dim=21, profile='vehicle', "
        "config=PolicyConfig(require_manifest=True))\n"
        "policy.reset()\n"
        "actions = [policy.act(np.full(21, 0.1)).copy() for _ in range(3)]\n"
        "policy.reset()\n"
        "again = policy.act(np.full(21, 0.1)).copy()\n"
        "assert np.allclose(again, actions[0]) and not np.allclose(actions[2], actions[0])\n"
        "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    loaded = set(json.loads(out.stdout.strip().splitlines()[-1]))
    assert "onnxruntime" in loaded  # the policy did run
    assert not loaded & set(HEAVY + ("onnx",)), loaded & set(HEAVY + ("onnx",))
