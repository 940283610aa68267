"""``mhhtof bench planner``: our planner side by side with frenetix 0.4.0 and commonroad-reactive-planner.

Each planner runs in a process of its own, pinned to one core with its thread pools at one thread ("one process and
one thread each"), so imports and thread settings do not interfere and the reactive planner's heavy imports do not
slow ours:

- ours (``benchmarks/ours.py``): the like-for-like workload and the full MHHTOF cycle at each grid, plus a
  steady-state allocation check;
- frenetix (``benchmarks/anchors/frenetix_anchor.py``): the same scene and end-condition grids, the work that
  Frenetix-Motion-Planner does per step (its module docstring lists every function), and its matched variant
  (our profile's comfort limits in frenetix's checks, costs on feasible trajectories only: ``frenetix_matched_*``);
- commonroad-reactive-planner (``benchmarks/anchors/reactive_planner_anchor.py``): ZAM_Tjunction-1_119_T-1 at
  the candidate count closest to 800 that its sampling allows;
- first-call time of our kernels: a fresh interpreter with an empty ``NUMBA_CACHE_DIR`` (every kernel compiles),
  then a second one on the cache the first wrote (``cache=True`` loads instead of compiling).

Timings are medians and 99th percentiles of per-cycle ``perf_counter_ns`` after warm-up. The whole set of
processes runs ``rounds`` times (3 by default) and each planner's quietest round (lowest median) is reported, with
every round's median beside it: the development machine is shared, and a neighbour's burst inside one process's
timing window would otherwise decide a ratio. Targets (from the
issue): >= 10x faster than frenetix at 800 candidates, >= 20x at 10,000; the full cycle at 800 candidates within
0.3x frenetix's 800-candidate time; >= 100x faster than commonroad-reactive-planner.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from mhhtof.benchmarks.anchors.harness import GRIDS, grid_name, machine_description
from mhhtof.benchmarks.scenario_paths import shared_scenarios_folder

#: Targets of the issue.
TARGET_FRENETIX_OVER_OURS_800 = 10.0
TARGET_FRENETIX_OVER_OURS_10000 = 20.0
TARGET_FULL_800_OVER_FRENETIX_800_MAX = 0.3
TARGET_REACTIVE_OVER_OURS_800 = 100.0
#: Issue 8: the p99 of a whole plan under a budget stays within this of the budget [ms].
TARGET_BUDGET_OVERRUN_MS = 0.2


@dataclass(frozen=True)
class BenchPlannerOptions:
    """What ``run_benchmark`` measures and how long."""

    grids: tuple[tuple[int, int, int], ...] = GRIDS
    """(n_T, n_v, n_d) end-condition grids."""
    ours_repeats_800: int = 2000
    """Timed cycles of ours at 800 candidates; larger grids get proportionally fewer (at least ``min_repeats``)."""
    frenetix_repeats_800: int = 500
    """Timed cycles of frenetix at 800 candidates; scaled like ``ours_repeats_800``."""
    reactive_repeats: int = 30
    """Timed ``plan()`` calls of commonroad-reactive-planner."""
    min_repeats: int = 50
    """Fewest timed cycles at any grid."""
    warmup: int = 20
    """Untimed cycles before timing (each planner, each grid)."""
    alloc_cycles: int = 20
    """Cycles of ours watched by the allocation check (0 = skip)."""
    rounds: int = 3
    """Rounds of (ours, frenetix, reactive planner) processes; each planner's quietest round is reported."""
    reactive: bool = True
    """Run the commonroad-reactive-planner anchor."""
    cold_compile: bool = True
    """Measure the first call with an empty Numba cache (every kernel compiles: slow)."""
    core: int | None = None
    """Core to pin every process to; None = the last allowed core."""
    scenarios_dir: Path | None = None
    """Folder of CommonRoad scenarios; None = ``MHHTOF_SCENARIOS`` or ``../shared/scenarios`` beside the repo."""
    timeout_s: float = 1800.0
    """Wall-clock limit of each subprocess [s]."""
    extra: dict[str, Any] = field(default_factory=dict)
    """Free-form notes copied into the result (e.g. the command line)."""

    def __post_init__(self) -> None:
        for name in ("ours_repeats_800", "frenetix_repeats_800", "reactive_repeats", "min_repeats", "rounds"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"BenchPlannerOptions.{name} must be >= 1")
        if self.warmup < 0 or self.alloc_cycles < 0:
            raise ValueError("BenchPlannerOptions.warmup and alloc_cycles must be >= 0")
        if not self.grids:
            raise ValueError("BenchPlannerOptions.grids must name at least one grid")

    @classmethod
    def quick(cls, **overrides: Any) -> "BenchPlannerOptions":
        """A smoke run: few repeats, no cold compile."""
        base: dict[str, Any] = dict(ours_repeats_800=30, frenetix_repeats_800=10, reactive_repeats=3,
                                    min_repeats=3, warmup=3, alloc_cycles=5, cold_compile=False, rounds=1)
        base.update(overrides)
        return cls(**base)

    def repeats(self, base: int, grid: tuple[int, int, int]) -> int:
        n = grid[0] * grid[1] * grid[2]
        return max(min(self.min_repeats, base), int(round(base * 800 / n)))


def scenario_dir(options: BenchPlannerOptions) -> Path:
    if options.scenarios_dir is not None:
        return Path(options.scenarios_dir)
    return shared_scenarios_folder()


def _run_json(module: str, args: list[str], timeout_s: float, env: dict[str, str] | None = None) -> dict[str, Any]:
    """Run ``python -m module args`` and parse the JSON object on its last stdout line."""
    proc = subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True,
                          timeout=timeout_s, env=env)
    lines = proc.stdout.strip().splitlines()
    if proc.returncode != 0 or not lines:
        raise RuntimeError(f"{module} failed (rc {proc.returncode}):\n{proc.stderr[-4000:]}")
    return json.loads(lines[-1])


def _version(dist: str) -> str | None:
    try:
        return version(dist)
    except PackageNotFoundError:
        return None


def _ratio(num: float | None, den: float | None) -> float | None:
    if num is None or den is None or den <= 0:
        return None
    return num / den


def _by_name(rounds: list[dict[str, Any]], name: str) -> list[dict[str, Any]]:
    return [w for result in rounds for w in result["workloads"] if w["name"] == name]


def _best_rounds(rounds: list[dict[str, Any]], labels: tuple[str, ...]) -> dict[str, Any]:
    """Merge rounds: per workload and label, the fields of the round with the lowest median.

    Each round is one uninterrupted process per planner; on a shared machine a neighbour's burst can slow one of
    them, so the quietest round of each planner is reported (the medians of all rounds are kept beside it).
    """
    merged = json.loads(json.dumps(rounds[0]))
    for w in merged["workloads"]:
        candidates = _by_name(rounds, w["name"])
        for label in labels:
            key = f"{label}_ms_median"
            if w.get(key) is None:
                continue
            best = min(candidates, key=lambda x: x[key])
            for field_name, value in best.items():
                if field_name.startswith(f"{label}_") and not field_name.endswith("_allocation"):
                    w[field_name] = value
    return merged


def _allocation_summary(workloads: list[dict[str, Any]]) -> dict[str, Any]:
    """Steady-state allocation of ours across grids.

    Numba counts one NRT allocation per array argument a kernel call receives (the adapter of the caller's
    array), so a count that stays the same from 800 to 10,000 candidates means the kernels create no arrays of
    their own; tracemalloc sees the Python/NumPy side (argument tuples, small temporaries of input checks).
    """
    rows = []
    for w in workloads:
        for label in ("ours", "full_cycle"):
            a = w.get(f"{label}_allocation")
            if a:
                rows.append({"workload": w["name"], "kind": label, "candidates": w["candidates"], **a})
    nrt = {r["numba_nrt_allocations_per_cycle"] for r in rows}
    peak = max((r["tracemalloc_peak_bytes_per_cycle"] for r in rows), default=None)
    smallest = min((r["candidates"] for r in rows), default=0)
    return {
        "per_workload": rows,
        "numba_nrt_allocations_constant_across_grids": (len(nrt) == 1 and None not in nrt) if rows else None,
        "tracemalloc_peak_bytes_max": peak,
        # A candidate-sized float64 buffer at the smallest grid would be 8 * candidates bytes.
        "no_candidate_sized_python_arrays": (peak < 8 * smallest) if peak is not None else None,
    }


def run_benchmark(options: BenchPlannerOptions, progress: Any = None) -> dict[str, Any]:
    """Run every part of the benchmark; returns the result object (see ``mhhtof bench planner --json``)."""
    say = progress or (lambda message: None)
    grids = options.grids
    names = [grid_name(g) for g in grids]
    core = [] if options.core is None else ["--core", str(options.core)]
    started = time.perf_counter_ns()

    reactive_path = scenario_dir(options) / "ZAM_Tjunction-1_119_T-1.xml"
    reactive_note = None
    if not options.reactive:
        reactive_note = "skipped (--no-reactive)"
    elif not reactive_path.is_file():
        reactive_note = (f"scenario not found at {reactive_path}; point MHHTOF_SCENARIOS at a folder holding "
                         "ZAM_Tjunction-1_119_T-1.xml, or run python -m "
                         "mhhtof.benchmarks.anchors.reactive_planner_anchor --scenario <file>")
    ours_rounds: list[dict[str, Any]] = []
    frenetix_rounds: list[dict[str, Any]] = []
    reactive_rounds: list[dict[str, Any]] = []
    for r in range(options.rounds):
        tag = f" (round {r + 1}/{options.rounds})"
        say("ours: like-for-like and full cycle" + tag)
        ours_rounds.append(_run_json("mhhtof.benchmarks.ours", [
            "run", "--grids", ",".join(names),
            "--repeats", ",".join(str(options.repeats(options.ours_repeats_800, g)) for g in grids),
            "--warmup", str(options.warmup), "--alloc-cycles", str(options.alloc_cycles if r == 0 else 0),
            *core], options.timeout_s))
        say("frenetix 0.4.0" + tag)
        frenetix_rounds.append(_run_json("mhhtof.benchmarks.anchors.frenetix_anchor", [
            "--grids", ",".join(names),
            "--repeats", ",".join(str(options.repeats(options.frenetix_repeats_800, g)) for g in grids),
            "--warmup", str(max(1, options.warmup // 2)), *core], options.timeout_s))
        if reactive_note is None:
            say("commonroad-reactive-planner" + tag)
            reactive_rounds.append(_run_json("mhhtof.benchmarks.anchors.reactive_planner_anchor", [
                "--scenario", str(reactive_path), "--repeats", str(options.reactive_repeats),
                "--warmup", str(min(3, options.warmup)), *core], options.timeout_s))
    ours = _best_rounds(ours_rounds, ("ours", "full_cycle"))
    # "frenetix_matched" after "frenetix": the "frenetix_" prefix also takes the matched fields, which the second
    # label then sets from the matched variant's own quietest round.
    frenetix = _best_rounds(frenetix_rounds, ("frenetix", "frenetix_matched"))
    reactive = min(reactive_rounds, key=lambda x: x["reactive_planner_ms_median"]) if reactive_rounds else None
    round_medians = {
        "ours": {w["name"]: [x["ours_ms_median"] for x in _by_name(ours_rounds, w["name"])]
                 for w in ours["workloads"]},
        "full_cycle": {w["name"]: [x.get("full_cycle_ms_median") for x in _by_name(ours_rounds, w["name"])]
                       for w in ours["workloads"]},
        "frenetix": {w["name"]: [x["frenetix_ms_median"] for x in _by_name(frenetix_rounds, w["name"])]
                     for w in frenetix["workloads"]},
        "frenetix_matched": {w["name"]: [x.get("frenetix_matched_ms_median")
                                         for x in _by_name(frenetix_rounds, w["name"])]
                             for w in frenetix["workloads"]},
        "reactive_planner": [x["reactive_planner_ms_median"] for x in reactive_rounds],
    }

    say("ours: whole-plan budgets (800 and 10,000 candidates, 10 and 30 obstacles, 2 and 10 ms)")
    budget_rows = _run_json("mhhtof.benchmarks.ours", [
        "budgets", "--repeats", str(max(options.min_repeats, options.ours_repeats_800 // 10)),
        "--warmup", str(options.warmup), *core], options.timeout_s)["budgets"]

    say("first call: warm Numba cache" + (" and cold compile" if options.cold_compile else ""))
    from mhhtof.benchmarks.ours import first_call_subprocess
    compile_info: dict[str, Any] = {}
    if options.cold_compile:
        with tempfile.TemporaryDirectory(prefix="mhhtof-numba-cache-") as cache:
            compile_info["cold_cache"] = first_call_subprocess(grids[0], cache, options.timeout_s)
            compile_info["warm_cache_after_cold"] = first_call_subprocess(grids[0], cache, options.timeout_s)
    compile_info["warm_cache"] = first_call_subprocess(grids[0], None, options.timeout_s)

    workloads = []
    fx_by_name = {w["name"]: w for w in frenetix["workloads"]}
    for ours_w in ours["workloads"]:
        name = ours_w["name"]
        fx = fx_by_name[name]
        counts = ours_w["ours_counts"]
        workloads.append({
            "name": name,
            "candidates": counts["candidates"],
            "ours_ms_median": ours_w["ours_ms_median"],
            "ours_ms_p99": ours_w["ours_ms_p99"],
            "frenetix_ms_median": fx["frenetix_ms_median"],
            "frenetix_ms_p99": fx["frenetix_ms_p99"],
            "full_cycle_ms_median": ours_w.get("full_cycle_ms_median"),
            "full_cycle_ms_p99": ours_w.get("full_cycle_ms_p99"),
            "frenetix_over_ours": _ratio(fx["frenetix_ms_median"], ours_w["ours_ms_median"]),
            "frenetix_feasible_costs_only_ms_median": fx.get("frenetix_feasible_costs_only_ms_median"),
            "frenetix_feasible_costs_only_over_ours": _ratio(fx.get("frenetix_feasible_costs_only_ms_median"),
                                                             ours_w["ours_ms_median"]),
            "frenetix_matched_ms_median": fx.get("frenetix_matched_ms_median"),
            "frenetix_matched_ms_p99": fx.get("frenetix_matched_ms_p99"),
            "frenetix_matched_feasible": fx.get("frenetix_matched_feasible"),
            "frenetix_matched_over_ours": _ratio(fx.get("frenetix_matched_ms_median"), ours_w["ours_ms_median"]),
            "frenetix_matched_repeats": fx.get("frenetix_matched_n"),
            "frenetix_matched_limits": fx.get("frenetix_matched_limits"),
            "frenetix_phases": fx.get("frenetix_phases"),
            "ours_phases": ours_w.get("ours_phases"),
            "full_cycle_phases": ours_w.get("full_cycle_phases"),
            "full_cycle_over_frenetix": _ratio(ours_w.get("full_cycle_ms_median"), fx["frenetix_ms_median"]),
            "ours_repeats": ours_w["ours_n"],
            "frenetix_repeats": fx["frenetix_n"],
            "ours_counts": counts,
            "full_cycle_counts": ours_w.get("full_cycle_counts"),
            "frenetix_counts": {k: fx[k] for k in ("candidates", "evaluated", "feasible", "valid",
                                                   "states_per_candidate")},
            "ours_allocation": ours_w.get("ours_allocation"),
            "full_cycle_allocation": ours_w.get("full_cycle_allocation"),
        })

    by_candidates = {w["candidates"]: w for w in workloads}
    w800 = by_candidates.get(800)
    w10k = by_candidates.get(10000)
    ours_800 = w800["ours_ms_median"] if w800 else None
    reactive_ms = reactive["reactive_planner_ms_median"] if reactive else None
    ratios = {
        "frenetix_over_ours_800": w800["frenetix_over_ours"] if w800 else None,
        "frenetix_over_ours_10000": w10k["frenetix_over_ours"] if w10k else None,
        "full_800_over_frenetix_800": w800["full_cycle_over_frenetix"] if w800 else None,
        "reactive_over_ours_800": _ratio(reactive_ms, ours_800),
        "reactive_over_full_cycle_800": _ratio(reactive_ms, w800["full_cycle_ms_median"] if w800 else None),
        "frenetix_feasible_costs_only_over_ours_800":
            w800["frenetix_feasible_costs_only_over_ours"] if w800 else None,
        "frenetix_matched_over_ours_800": w800["frenetix_matched_over_ours"] if w800 else None,
        "frenetix_matched_over_ours_10000": w10k["frenetix_matched_over_ours"] if w10k else None,
    }
    targets = {
        "frenetix_over_ours_800": {"target_min": TARGET_FRENETIX_OVER_OURS_800},
        "frenetix_over_ours_10000": {"target_min": TARGET_FRENETIX_OVER_OURS_10000},
        "full_800_over_frenetix_800": {"target_max": TARGET_FULL_800_OVER_FRENETIX_800_MAX},
        "reactive_over_ours_800": {"target_min": TARGET_REACTIVE_OVER_OURS_800},
    }
    for key, target in targets.items():
        value = ratios[key]
        target["value"] = value
        if value is None:
            target["met"] = None
        elif "target_min" in target:
            target["met"] = value >= target["target_min"]
        else:
            target["met"] = value <= target["target_max"]

    allocation = _allocation_summary(workloads)

    machine = dict(machine_description())
    machine.update({"numba": ours.get("numba_version"), "numpy": ours.get("numpy_version"),
                    "frenetix": frenetix.get("frenetix_version"),
                    "commonroad_reactive_planner": _version("commonroad-reactive-planner"),
                    "pinned_core": ours.get("pinned_core"),
                    "load_avg_1min_at_start": ours["machine"].get("load_avg_1min")})
    return {
        "workloads": workloads,
        "reactive_planner_ms_median": reactive_ms,
        "reactive_planner_ms_p99": reactive["reactive_planner_ms_p99"] if reactive else None,
        "reactive_planner_candidates": reactive["candidates"] if reactive else None,
        "reactive_planner_grid": reactive["grid"] if reactive else None,
        "reactive_planner_detail": reactive,
        "reactive_planner_note": reactive_note,
        "ours_800_ms_median": ours_800,
        "ratios": ratios,
        "targets": targets,
        "budgets": budget_rows,
        "budget_overrun_target_ms": TARGET_BUDGET_OVERRUN_MS,
        "budget_overrun_met": all(r["plan_ms_p99"] <= r["budget_ms"] + TARGET_BUDGET_OVERRUN_MS for r in budget_rows),
        "rounds": options.rounds,
        "round_medians_ms": round_medians,
        "first_call": compile_info,
        "allocation": allocation,
        "machine": machine,
        "benchmark_wall_s": (time.perf_counter_ns() - started) / 1e9,
        **options.extra,
    }
