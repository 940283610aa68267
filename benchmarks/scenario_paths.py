"""Where the benchmarks find the real CommonRoad scenarios (never shipped with the project).

``MHHTOF_SCENARIOS`` names the folder; otherwise it is ``../shared/scenarios`` beside the checkout.
"""

from __future__ import annotations

import os
from pathlib import Path


def shared_scenarios_folder() -> Path:
    """The folder the real scenarios are expected in (it may not exist)."""
    env = os.environ.get("MHHTOF_SCENARIOS")
    if env:
        return Path(env).resolve()
    return (Path(__file__).resolve().parents[1].parent / "shared" / "scenarios").resolve()


def shared_scenarios_dir() -> Path | None:
    """The folder of real scenarios when it exists and holds XML files, else None."""
    path = shared_scenarios_folder()
    return path if path.is_dir() and any(path.glob("*.xml")) else None


__all__ = ["shared_scenarios_folder", "shared_scenarios_dir"]
