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
