"""Our planner on the bench scene: the like-for-like workload, the full MHHTOF cycle, first-call and allocation checks.

Run in a process of its own (``python -m mhhtof.benchmarks.ours ...``, started by ``mhhtof.benchmarks.planner``),
pinned to one core with Numba at one thread.

Like-for-like (against frenetix, ``anchors/frenetix_anchor.py``): ``PlannerConfig.for_profile("vehicle", n_t, n_v,
n_d, use_mto=False)``, the scene's one obstacle ahead, weights zero except VO, OPP and RFP - the closest
equivalents of frenetix's velocity offset, distance-to-obstacle and collision-probability costs; frenetix's lateral
and longitudinal jerk and distance-to-reference costs correspond to our stage 1 (J_d, J_s), which always runs; no
time budget, so every feasible candidate is evaluated in stage 2. Feasibility checks ours: speed, acceleration,
jerk, curvature, yaw rate, corridor, 1 - kappa_r d > 0 and exact circle-OBB collision (SPEC §5) - a superset of
frenetix's four.

Full cycle: the default vehicle config (MTO on, both DCMM stages, default weights lambda_0) with the scene's ten
obstacles, at each grid.

One timed cycle is one ``Planner.plan`` call: candidate generation from the measured state through selection.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import tracemalloc
from typing import Any

import numpy as np

from mhhtof.benchmarks.anchors.harness import (
    GRIDS,
    BenchScene,
    ObstacleSpec,
    grid_name,
    machine_description,
    parse_grid,
    pin_to_core,
    single_thread_env,
    summarise_ns,
    thread_count,
    time_cycles,
)

#: Stage-2 terms that stand in for frenetix's velocity offset, distance-to-obstacle and collision probability.
LIKE_FOR_LIKE_TERMS: tuple[str, ...] = ("VO", "OPP", "RFP")


def _obstacle_type(kind: str) -> int:
    from mhhtof.runtime.world_model import ObstacleType
    return int({"car": ObstacleType.CAR, "pedestrian": ObstacleType.PEDESTRIAN, "bicycle": ObstacleType.BICYCLE,
                "static": ObstacleType.STATIC}.get(kind, ObstacleType.UNKNOWN))


def build_obstacles(scene: BenchScene, specs: tuple[ObstacleSpec, ...], n_steps: int) -> Any:
    """Our ObstacleSet of constant-velocity predictions (step k at t0 + k dt)."""
    from mhhtof.runtime.world_model import ObstacleSet
    states = np.stack([spec.states(n_steps, scene.dt_s) for spec in specs])
    return ObstacleSet.from_arrays(
        states, np.array([s.length_m for s in specs]), np.array([s.width_m for s in specs]),
        np.array([_obstacle_type(s.kind) for s in specs], dtype=np.int64), dt_s=scene.dt_s,
        sigma0_m=scene.sigma0_m, sigma_rate_lon_mps=scene.sigma_rate_lon_mps,
        sigma_rate_lat_mps=scene.sigma_rate_lat_mps)


class OursWorkload:
    """A constructed planner with its inputs for one workload; ``cycle`` is one timed planning step."""

    def __init__(self, scene: BenchScene, grid: tuple[int, int, int], full_cycle: bool) -> None:
        from mhhtof.runtime.config import WEIGHT_NAMES, PlannerConfig
        from mhhtof.runtime.planner import Planner
        from mhhtof.runtime.world_model import Corridor, EgoState, ReferencePath

        n_t, n_v, n_d = grid
        if full_cycle:
            config = PlannerConfig.for_profile("vehicle", n_t=n_t, n_v=n_v, n_d=n_d)
            weights = config.lambda_default_array()
            specs = (scene.obstacle_ahead,) + tuple(scene.extra_obstacles)
        else:
            config = PlannerConfig.for_profile("vehicle", n_t=n_t, n_v=n_v, n_d=n_d, use_mto=False, budget_ms=None)
        # The end offsets are alpha_p * Delta_0 apart around the corridor centre and clipped to the corridor
        # (SPEC §3), so the default Delta_0 = 0.5 m fits only ~10 distinct offsets into the scene's 5.4 m:
        # beyond that Delta_0 is shrunk so that n_d offsets span the corridor at alpha_p_max - the same lateral
        # grid frenetix gets (BenchScene.end_conditions) and the candidate count the grid names.
        d_lo, d_hi = scene.d_range_m()
        fit = (d_hi - d_lo) / (max(n_d - 1, 1) * config.alpha_p_max)
        if n_d > 1 and (n_d - 1) * config.lateral_spacing_m * config.alpha_p_max > (d_hi - d_lo) + 0.05:
            config = config.with_overrides(lateral_spacing_m=fit)
        if not full_cycle:
            defaults = config.lambda_default_array()
            weights = np.zeros(len(WEIGHT_NAMES))
            for name in LIKE_FOR_LIKE_TERMS:
                i = WEIGHT_NAMES.index(name)
                weights[i] = defaults[i] if defaults[i] > 0 else 1.0
            specs = (scene.obstacle_ahead,)
        self.config = config
        self.weights = np.ascontiguousarray(weights, dtype=np.float64)
        self.reference = ReferencePath.from_points(scene.reference_xy(), ds_m=scene.path_ds_m)
        self.corridor = Corridor.constant(self.reference, scene.d_left_m, scene.d_right_m)
        self.obstacles = build_obstacles(scene, specs, config.n_steps)
        self.ego = EgoState(0.0, 0.0, 0.0, scene.ego_v_mps, 0.0, 0.0)
        self.planner = Planner(config, self.reference, self.corridor)
        self.result = self.planner.new_result()
        self.status = None

    def cycle(self) -> None:
        self.status = self.planner.plan(self.ego, self.obstacles, self.weights, self.result, t_s=0.0,
                                        budget_ms=None)

    def phase_breakdown(self, cycles: int) -> dict[str, float]:
        """Medians of the planner's own phase timers over ``cycles`` extra cycles [ms]."""
        keys = ("time_ms_generate", "time_ms_stage1", "time_ms_stage2", "time_ms_total")
        values = np.zeros((len(keys), max(cycles, 1)))
        for i in range(values.shape[1]):
            self.cycle()
            for k, key in enumerate(keys):
                values[k, i] = float(getattr(self.result, key, float("nan")))
        return {f"{key[8:]}_ms_median": float(np.median(values[k])) for k, key in enumerate(keys)}

    def counts(self) -> dict[str, Any]:
        r = self.result
        return {
            "candidates": int(getattr(r, "n_candidates", self.config.n_candidates)),
            "feasible": int(getattr(r, "n_feasible", -1)),
            "collision_free": int(getattr(r, "n_collision_free", -1)),
            "evaluated": int(getattr(r, "n_evaluated", -1)),
            "status": int(self.status) if self.status is not None else None,
            "status_name": getattr(self.status, "name", str(self.status)),
            "lateral_spacing_m": float(self.config.lateral_spacing_m),
            "alpha_p": float(getattr(r, "alpha_p", float("nan"))),
            "obstacles": len(self.obstacles),
            "use_mto": bool(self.config.use_mto),
            "weights": [float(v) for v in self.weights],
        }


def _nrt_allocations() -> int | None:
    """Allocations made so far by Numba's runtime (arrays created inside kernels); None unless NUMBA_NRT_STATS=1
    was set before numba was imported."""
    try:
        from numba.core.runtime import rtsys
        return int(rtsys.get_allocation_stats().alloc)
    except Exception:  # pragma: no cover - depends on the numba build
        return None


def allocation_check(workload: OursWorkload, cycles: int) -> dict[str, Any]:
    """Steady-state allocation per cycle: Python/NumPy heap (tracemalloc) and Numba runtime (NRT) allocations.

    ``tracemalloc_peak_bytes_per_cycle`` is the largest rise of traced memory within one cycle above its start
    (any Python object counts, so a few hundred bytes of glue are expected; a candidate-sized array would be
    >= 8 * n_candidates bytes); ``tracemalloc_retained_bytes_per_cycle`` what stays allocated after it.
    """
    for _ in range(3):
        workload.cycle()
    peaks = np.zeros(cycles, dtype=np.int64)       # allocated before tracing starts
    nrt_before = _nrt_allocations()
    tracemalloc.start()
    try:
        start_total = tracemalloc.get_traced_memory()[0]
        for i in range(cycles):
            before = tracemalloc.get_traced_memory()[0]
            tracemalloc.reset_peak()
            workload.cycle()
            peaks[i] = tracemalloc.get_traced_memory()[1] - before
        end_total = tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    nrt_after = _nrt_allocations()
    nrt = None if nrt_before is None or nrt_after is None else (nrt_after - nrt_before) / cycles
    return {
        "tracemalloc_peak_bytes_per_cycle": int(peaks.max()),
        "tracemalloc_retained_bytes_per_cycle": float(end_total - start_total) / cycles,
        "numba_nrt_allocations_per_cycle": nrt,
        "cycles": cycles,
    }


def run(grids: list[tuple[int, int, int]], repeats: dict[str, int], warmup: int, core: int | None,
        full_cycle: bool, alloc_cycles: int) -> dict[str, Any]:
    """Time our planner at each grid (like-for-like and, with ``full_cycle``, the full cycle) in this process."""
    single_thread_env()
    os.environ["NUMBA_NRT_STATS"] = "1"     # count kernel-side allocations (read when numba is imported)
    pinned = pin_to_core(core)
    import numba
    numba.set_num_threads(1)

    scene = BenchScene()
    out: dict[str, Any] = {"workloads": [], "pinned_core": pinned, "machine": machine_description(),
                           "numba_version": numba.__version__, "numpy_version": np.__version__}
    for grid in grids:
        name = grid_name(grid)
        entry: dict[str, Any] = {"name": name}
        kinds = [("ours", False)] + ([("full_cycle", True)] if full_cycle else [])
        for label, full in kinds:
            t0 = time.perf_counter_ns()
            workload = OursWorkload(scene, grid, full)
            workload.cycle()
            entry[f"{label}_first_cycle_ms"] = (time.perf_counter_ns() - t0) / 1e6
            samples = time_cycles(workload.cycle, repeats[name], warmup)
            stats = summarise_ns(samples)
            entry.update({f"{label}_{k}": v for k, v in stats.items()})
            entry[f"{label}_counts"] = workload.counts()
            entry[f"{label}_phases"] = workload.phase_breakdown(max(3, repeats[name] // 5))
            if alloc_cycles > 0:
                entry[f"{label}_allocation"] = allocation_check(workload, alloc_cycles)
            del workload
        out["workloads"].append(entry)
    out["threads_in_process"] = thread_count()
    return out


#: The whole-plan budget cases of issue 8: (grid, obstacles, budget_ms).
BUDGET_CASES: tuple[tuple[tuple[int, int, int], int, float], ...] = tuple(
    (grid, n_obs, budget) for grid in ((8, 10, 10), (16, 25, 25)) for n_obs in (10, 30) for budget in (2.0, 10.0))


def budget_obstacles(scene: BenchScene, n_obs: int, n_steps: int) -> Any:
    """The scene's obstacles, repeated along the road (shifted 12 m per copy) up to n_obs of them."""
    import dataclasses
    base = (scene.obstacle_ahead,) + tuple(scene.extra_obstacles)
    specs = [dataclasses.replace(base[i % len(base)], x_m=base[i % len(base)].x_m + 12.0 * (i // len(base)))
             for i in range(n_obs)]
    return build_obstacles(scene, tuple(specs), n_steps)


def budgets(repeats: int, warmup: int, core: int | None,
            cases: tuple[tuple[tuple[int, int, int], int, float], ...] = BUDGET_CASES) -> dict[str, Any]:
    """The full MHHTOF cycle under a budget of the whole plan (issue 8): per case the time of the whole
    ``Planner.plan`` call (perf_counter_ns around it) p50 / p99 / max, and how often the deadline cut it."""
    single_thread_env()
    pin_to_core(core)
    import numba
    numba.set_num_threads(1)
    from mhhtof.runtime.planner import PlanStatus
    scene = BenchScene()
    rows = []
    for grid, n_obs, budget in cases:
        workload = OursWorkload(scene, grid, True)
        workload.obstacles = budget_obstacles(scene, n_obs, workload.config.n_steps)
        planner, result = workload.planner, workload.result
        samples = np.zeros(repeats, dtype=np.int64)
        cut = 0
        for i in range(warmup + repeats):
            t0 = time.perf_counter_ns()
            status = planner.plan(workload.ego, workload.obstacles, workload.weights, result, t_s=0.0,
                                  budget_ms=budget)
            dt_ns = time.perf_counter_ns() - t0
            if i >= warmup:
                samples[i - warmup] = dt_ns
                cut += status == PlanStatus.OK_DEADLINE
        ms = samples / 1e6
        rows.append({"candidates": grid[0] * grid[1] * grid[2], "grid": grid_name(grid), "obstacles": n_obs,
                     "budget_ms": budget, "plan_ms_p50": float(np.percentile(ms, 50)),
                     "plan_ms_p99": float(np.percentile(ms, 99)), "plan_ms_max": float(ms.max()),
                     "deadline_share": cut / repeats, "n_obstacles_used": int(result.n_obstacles),
                     "candidates_generated": int(result.n_candidates), "evaluated": int(result.n_evaluated),
                     "repeats": repeats})
        del workload
    return {"budgets": rows}


def first_call(grid: tuple[int, int, int]) -> dict[str, Any]:
    """Import, construct and run one full cycle from a fresh interpreter, then ``runtime.warmup`` for the code
    paths that cycle did not take; times each step (ms)."""
    t0 = time.perf_counter_ns()
    single_thread_env()
    import mhhtof.runtime.planner  # noqa: F401
    t1 = time.perf_counter_ns()
    workload = OursWorkload(BenchScene(), grid, True)
    t2 = time.perf_counter_ns()
    workload.cycle()
    t3 = time.perf_counter_ns()
    workload.cycle()
    t4 = time.perf_counter_ns()
    # Then every other code path (anytime schedule, emergency, off-path, ...), as `mhhtof warmup` does.
    from mhhtof.runtime.warmup import warmup
    warmup_s = warmup()
    return {"import_ms": (t1 - t0) / 1e6, "construct_ms": (t2 - t1) / 1e6, "first_plan_ms": (t3 - t2) / 1e6,
            "second_plan_ms": (t4 - t3) / 1e6, "total_to_first_plan_ms": (t3 - t0) / 1e6,
            "warmup_rest_ms": warmup_s * 1e3, "numba_cache_dir": os.environ.get("NUMBA_CACHE_DIR")}


def first_call_subprocess(grid: tuple[int, int, int], cache_dir: str | None, timeout_s: float) -> dict[str, Any]:
    """``first_call`` in a fresh interpreter; ``cache_dir`` sets NUMBA_CACHE_DIR (an empty folder = cold)."""
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    t0 = time.perf_counter_ns()
    proc = subprocess.run([sys.executable, "-m", "mhhtof.benchmarks.ours", "first-call", "--grid", grid_name(grid)],
                          capture_output=True, text=True, env=env, timeout=timeout_s)
    wall_ms = (time.perf_counter_ns() - t0) / 1e6
    if proc.returncode != 0:
        raise RuntimeError(f"first-call subprocess failed (rc {proc.returncode}):\n{proc.stderr[-3000:]}")
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    result["process_wall_ms"] = wall_ms
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Time our planner on the mhhtof bench scene; prints JSON.")
    sub = parser.add_subparsers(dest="command", required=True)
    p_run = sub.add_parser("run")
    p_run.add_argument("--grids", default=",".join(grid_name(g) for g in GRIDS))
    p_run.add_argument("--repeats", default="300", help="one number, or one per grid, comma-separated")
    p_run.add_argument("--warmup", type=int, default=20)
    p_run.add_argument("--core", type=int, default=None)
    p_run.add_argument("--no-full-cycle", action="store_true")
    p_run.add_argument("--alloc-cycles", type=int, default=20)
    p_first = sub.add_parser("first-call")
    p_first.add_argument("--grid", default="8x10x10")
    p_budget = sub.add_parser("budgets")
    p_budget.add_argument("--repeats", type=int, default=200)
    p_budget.add_argument("--warmup", type=int, default=10)
    p_budget.add_argument("--core", type=int, default=None)
    args = parser.parse_args(argv)
    if args.command == "first-call":
        result = first_call(parse_grid(args.grid))
    elif args.command == "budgets":
        result = budgets(args.repeats, args.warmup, args.core)
    else:
        grids = [parse_grid(g) for g in args.grids.split(",") if g]
        counts = [int(r) for r in args.repeats.split(",")]
        if len(counts) == 1:
            counts = counts * len(grids)
        if len(counts) != len(grids):
            raise ValueError(f"--repeats needs 1 or {len(grids)} values, got {len(counts)}")
        result = run(grids, {grid_name(g): n for g, n in zip(grids, counts)}, args.warmup, args.core,
                     not args.no_full_cycle, args.alloc_cycles)
    json.dump(result, sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
