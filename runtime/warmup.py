"""Compile every planner kernel ahead of the first deadline (STYLE: warm every kernel).

``warmup()`` plans a tiny problem through every code path (fused and anytime schedules, with and without
obstacles, a tight budget, the emergency answers and the braking trajectory, the refinement, the off-path exit,
projection and conversion). Kernels are compiled
with ``cache=True``, so after the first run in an environment this mostly loads the cache.

Numba's cache is keyed on the source file of each kernel only, not on the kernels it calls; importing
``mhhtof.runtime.kernels`` drops the cached kernels when any kernel source changed (``drop_stale_cache``).
``clear_cache()`` (``mhhtof warmup --clear-cache``) drops them unconditionally (a cold start).
"""

from __future__ import annotations

import time

import numpy as np


def clear_cache() -> int:
    """Delete the Numba cache files (*.nbi, *.nbc) of mhhtof.runtime.kernels; returns how many."""
    import mhhtof.runtime.kernels as kernels

    return sum(kernels.remove_cached_kernels(folder) for folder in kernels.cache_dirs())


def warmup(profiles: tuple[str, ...] = ("vehicle",), *, anytime_only: bool = False) -> float:
    """Compile (or load) every kernel; returns the seconds it took.

    ``anytime_only``: only the paths of a planner that always plans under a budget (the runtime loop): the
    anytime schedule with and without obstacles, a stop, the emergency answers and the braking trajectory,
    a tight budget, the off-path exit; not the fused schedule (no budget) nor the refinement (off by default).
    """
    t0 = time.perf_counter_ns()
    from mhhtof.runtime.config import PlannerConfig
    from mhhtof.runtime.planner import Planner
    from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ReferencePath

    for name in profiles:
        config = PlannerConfig.for_profile(name, n_t=2, n_v=2, n_d=2, budget_ms=50.0 if anytime_only else None)
        path = ReferencePath.from_points(np.array([[0.0, 0.0], [20.0, 0.0], [40.0, 5.0]]))
        path.project(1.0, 0.5)
        path.to_cartesian(np.array([1.0, 2.0]), np.array([0.0, 0.1]))
        corridor = Corridor.constant(path, 3.0, -3.0)
        planner = Planner(config, path, corridor)
        result = planner.new_result()
        n = config.n_steps
        states = np.zeros((1, n, 4))
        states[0, :, 0] = 10.0
        obstacles = ObstacleSet.from_arrays(states, [2.0], [1.0], [1], dt_s=config.dt_s)
        ego = EgoState(0.0, 0.0, 0.0, 1.0)
        weights = np.ones(6)
        planner.plan(ego, obstacles, weights, result)
        if not anytime_only:
            planner.plan(ego, obstacles, weights, result, budget_ms=50.0)
        planner.plan(ego, ObstacleSet.empty(n), weights, result, stop_s_m=15.0)
        blocked = np.zeros((1, n, 4))
        planner.plan(ego, ObstacleSet.from_arrays(blocked, [3.0], [3.0], [7]), weights, result)
        planner.plan(ego, ObstacleSet.from_arrays(blocked, [3.0], [3.0], [7]), weights, result, budget_ms=0.05)
        planner.plan(EgoState(0.0, 50.0, 0.0, 1.0), obstacles, weights, result)
        if anytime_only:
            continue
        refining = Planner(config.with_overrides(refine_steps=1), path, corridor)
        refining.plan(ego, obstacles, weights, refining.new_result())
        refining.plan(ego, obstacles, weights, refining.new_result(), budget_ms=50.0)
    return (time.perf_counter_ns() - t0) * 1e-9


__all__ = ["warmup", "clear_cache"]
