"""Environment throughput: steps per second of ``MhhtofEnv`` with the fixed-weight policy, on one core.

Workloads: ZAM_Tjunction-1_119_T-1 (vehicle profile; the real CommonRoad scenario beside the repository, or
``MHHTOF_SCENARIOS``) and a bundled assistive scenario (pedestrian profile). Each is warmed up with one
episode (Numba compilation, scenario load, collision-checker construction), then stepped for ``steps``
steps over as many episodes as that takes (a reset is not counted as a step, and its time is left out).

Reported per workload: median and p90 step time, steps/s from the median and from the total (throughput),
and where a step's time goes — the planner (``Planner.plan``), the commonroad-drivability-checker queries
(obstacles, road boundary, off-road; ``EpisodeChecker.check``) and the rest (obstacle predictions, λ update,
reward, observation, bookkeeping). Target: >= 300 steps/s on the T-junction.
"""

from __future__ import annotations

import os
import platform
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from mhhtof.benchmarks.scenario_paths import shared_scenarios_dir

TARGET_STEPS_PER_S = 300.0
TJUNCTION = "ZAM_Tjunction-1_119_T-1.xml"
ASSISTIVE = "ZAM_PedCrosswalk-1_1_T-1.xml"


def pin_to_one_core() -> int | None:
    """Pin this process to one allowed core (the lowest); None where the OS has no affinity call."""
    if not hasattr(os, "sched_setaffinity"):
        return None
    core = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {core})
    return core


def _workloads() -> list[tuple[str, Path | None, str, str]]:
    """(label, path or None, profile, note)."""
    from mhhtof.trainer.bundled import bundled_scenarios

    shared = shared_scenarios_dir()
    tj = shared / TJUNCTION if shared is not None and (shared / TJUNCTION).is_file() else None
    bundled = {p.name: p for p in bundled_scenarios()}
    assistive = bundled.get(ASSISTIVE) or (sorted(bundled.values())[0] if bundled else None)
    return [
        ("ZAM_Tjunction-1_119_T-1 (vehicle)", tj, "vehicle",
         "" if tj is not None else "real scenarios not found (set MHHTOF_SCENARIOS)"),
        (f"{assistive.stem if assistive else 'bundled'} (pedestrian)", assistive, "pedestrian",
         "" if assistive is not None else "no bundled scenario"),
    ]


def bench_workload(path: Path, profile: str, steps: int) -> dict[str, Any]:
    from mhhtof.trainer.env import MhhtofEnv
    from mhhtof.trainer.policies import FixedWeightPolicy

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        env = MhhtofEnv([path], profile=profile, split="all", seed=0)
    policy = FixedWeightPolicy()

    def episode(limit: int | None, record: list | None) -> int:
        obs, _ = env.reset(options={"scenario": 0})
        policy.reset()
        n = 0
        while limit is None or n < limit:
            plan0, check0 = env.time_ns["plan"], env.time_ns["check"]
            t0 = time.perf_counter_ns()
            obs, _, terminated, truncated, _ = env.step(policy.act(obs))
            t1 = time.perf_counter_ns()
            n += 1
            if record is not None:
                record.append((t1 - t0, env.time_ns["plan"] - plan0, env.time_ns["check"] - check0))
            if terminated or truncated:
                break
        return n

    warm_steps = episode(None, None)  # compile, build the collision checker, fill caches
    samples: list[tuple[int, int, int]] = []
    episodes = 0
    while len(samples) < steps:
        episode(steps - len(samples), samples)
        episodes += 1
    arr = np.array(samples, dtype=np.float64)  # (n, 3) ns: step, plan, check
    step_ns, plan_ns, check_ns = arr[:, 0], arr[:, 1], arr[:, 2]
    total = step_ns.sum()
    median_ms = float(np.median(step_ns)) * 1e-6
    return {
        "steps": int(arr.shape[0]), "episodes": episodes, "episode_length": warm_steps,
        "step_ms_median": median_ms, "step_ms_p90": float(np.percentile(step_ns, 90)) * 1e-6,
        "steps_per_s_median": 1e3 / median_ms if median_ms > 0 else None,
        "steps_per_s_throughput": float(arr.shape[0] / (total * 1e-9)) if total > 0 else None,
        "plan_ms_median": float(np.median(plan_ns)) * 1e-6,
        "check_ms_median": float(np.median(check_ns)) * 1e-6,
        "share_planner": float(plan_ns.sum() / total), "share_collision_checks": float(check_ns.sum() / total),
        "share_rest": float((total - plan_ns.sum() - check_ns.sum()) / total),
        "obstacles": len(env.worlds[0].obstacle_ids), "candidates": env.config.n_candidates,
    }


def run(steps: int = 600) -> dict[str, Any]:
    """All workloads on one pinned core; see the module docstring."""
    core = pin_to_one_core()
    results = []
    for label, path, profile, note in _workloads():
        row: dict[str, Any] = {"name": label, "profile": profile, "path": str(path) if path else None}
        if path is None:
            row.update(skipped=True, note=note)
        else:
            row.update(skipped=False, note=note, **bench_workload(path, profile, steps))
        results.append(row)
    tj = results[0]
    value = tj.get("steps_per_s_median")
    return {
        "workloads": results,
        "target": {"steps_per_s_tjunction_min": TARGET_STEPS_PER_S, "value": value,
                   "met": None if value is None else bool(value >= TARGET_STEPS_PER_S)},
        "machine": {"cpu": platform.processor() or platform.machine(), "logical_cores": os.cpu_count(),
                    "pinned_core": core, "load_avg_1min_at_start": os.getloadavg()[0]
                    if hasattr(os, "getloadavg") else None, "python": platform.python_version()},
    }


__all__ = ["run", "bench_workload", "pin_to_one_core", "TARGET_STEPS_PER_S"]
