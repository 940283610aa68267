"""Shared test fixtures.

The real CommonRoad scenarios live outside the repository (``../shared/scenarios`` beside the checkout, or the
folder named by ``MHHTOF_SCENARIOS``); tests that need them skip with a clear message when they are absent.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


def shared_scenarios_dir() -> Path | None:
    """The folder of real CommonRoad scenarios, or None when this machine has none."""
    env = os.environ.get("MHHTOF_SCENARIOS")
    candidates = [Path(env)] if env else []
    candidates.append(REPO_ROOT.parent / "shared" / "scenarios")
    for path in candidates:
        if path.is_dir() and any(path.glob("*.xml")):
            return path
    return None


@pytest.fixture(scope="session")
def scenarios_dir() -> Path:
    path = shared_scenarios_dir()
    if path is None:
        pytest.skip("real CommonRoad scenarios not found (set MHHTOF_SCENARIOS or provide ../shared/scenarios)")
    return path


@pytest.fixture(scope="session")
def warm_planner_kernels() -> None:
    """Compile (or load from the cache) the kernels the real-time loop calls, once per test process, for the tests
    that build a loop with ``warm_kernels=False`` and check what a cycle answers within its deadline: a cold cache
    would otherwise put a kernel's first compilation (seconds, more on a loaded machine) inside a timed cycle and
    turn its answer into a deadline miss. With the tests spread over several worker processes, which test of a
    process runs first is not fixed, so no test may rely on an earlier one having compiled them."""
    from mhhtof.runtime.warmup import warmup

    warmup(("vehicle", "pedestrian"), anytime_only=True)
