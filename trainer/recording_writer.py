"""ScenarioWorld (commonroad) -> Recording (numpy only), for ``mhhtof record`` and the runtime's demo.

The recording stores the world's ``PlanningContext`` (``trainer/planning_context.py``), the one the training
environment plans with for the same ``EnvConfig``, so that a replay on the device plans with the inputs of
training (issue 11).
"""

from __future__ import annotations

import numpy as np

from mhhtof.runtime.planning_context import PlanningContext
from mhhtof.runtime.recording import Recording
from mhhtof.trainer.env_config import EnvConfig
from mhhtof.trainer.planning_context import context_from_world
from mhhtof.trainer.scenario_adapter import ScenarioWorld


def recording_from_world(world: ScenarioWorld, env_config: EnvConfig | None = None,
                         context: PlanningContext | None = None) -> Recording:
    """The world's planning context (built with ``env_config``'s corridor shaping, default ``EnvConfig()``;
    or the given ``context``, which must be the world's) and its provenance as a :class:`Recording`."""
    if context is None:
        context = context_from_world(world, env_config)
    elif context.name != world.name or context.reference_path is not world.reference_path:
        raise ValueError(f"the planning context {context.name!r} is not the one of world {world.name!r}")
    dropped = world.dropped_obstacles
    return Recording.from_context(
        context, reference_points=np.array(world.reference_points, dtype=np.float64),
        reference_ds_m=float(world.reference_ds_m), obstacle_ids=np.array(world.obstacle_ids, dtype=np.int64),
        dropped_ids=np.array([d[0] for d in dropped], dtype=np.int64),
        dropped_reasons=np.array([d[1] for d in dropped], dtype=str))


__all__ = ["recording_from_world"]
