"""``mhhtof bench planner``: the anchors do the work they claim, and the command runs end to end.

Never asserts speed (STYLE: a test may check that a benchmark runs, never that it is fast).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from mhhtof.benchmarks.anchors.harness import BenchScene, parse_grid, summarise_ns, time_cycles

pytest.importorskip("frenetix")


def test_end_conditions_follow_the_grid_and_spec_ranges():
    scene = BenchScene()
    ec = scene.end_conditions(8, 10, 10)
    assert ec.shape == (800, 3)
    t_values = np.unique(ec[:, 0])
    assert len(t_values) == 8 and t_values[0] == pytest.approx(1.1) and t_values[-1] == pytest.approx(3.0)
    d_lo, d_hi = scene.d_range_m()
    assert ec[:, 2].min() == pytest.approx(d_lo) and ec[:, 2].max() == pytest.approx(d_hi)
    for t_end in t_values:
        v = ec[ec[:, 0] == t_end, 1]
        assert v.min() == pytest.approx(max(0.0, scene.ego_v_mps - scene.a_sample_mps2 * t_end))
        assert v.max() == pytest.approx(min(scene.v_max_mps, scene.ego_v_mps + scene.a_sample_mps2 * t_end))
    with pytest.raises(ValueError, match="grid"):
        parse_grid("8x10")
    with pytest.raises(ValueError, match="grid sizes"):
        scene.end_conditions(0, 10, 10)


@pytest.mark.parametrize("grid", [(2, 3, 4), (8, 10, 10)])
def test_frenetix_anchor_evaluates_every_candidate_with_the_listed_functions(grid):
    from mhhtof.benchmarks.anchors.frenetix_anchor import COST_NAMES, FEASIBILITY_NAMES, FrenetixAnchor

    scene = BenchScene()
    anchor = FrenetixAnchor(scene, scene.end_conditions(*grid))
    anchor.cycle()
    audit = anchor.audit()
    n = grid[0] * grid[1] * grid[2]
    assert audit["candidates"] == n
    assert audit["evaluated"] == n          # feasible + infeasible: every row became a trajectory
    assert audit["valid"] == n              # FillCoordinates did not abandon any
    assert audit["states_per_candidate"] == [scene.n_steps]
    assert audit["cost_functions"] == sorted(COST_NAMES)
    assert audit["cost_functions_on_every_candidate"]
    assert audit["feasibility_functions"] == sorted(FEASIBILITY_NAMES)
    assert 0 < audit["feasible"] <= n
    assert math.isfinite(audit["best_feasible_cost"])
    # A second cycle starts from scratch (reset_Trajectories), not from an accumulating list.
    anchor.cycle()
    assert anchor.audit()["evaluated"] == n


def test_frenetix_matched_variant_uses_our_limits_and_keeps_close_to_our_feasible_count():
    from mhhtof.benchmarks.anchors.frenetix_anchor import (COST_NAMES, FEASIBILITY_NAMES, FrenetixAnchor,
                                                           FrenetixVehicle, matched_vehicle)
    from mhhtof.benchmarks.ours import OursWorkload
    from mhhtof.runtime.profiles import VEHICLE

    scene = BenchScene()
    vehicle = matched_vehicle()
    limits = vehicle.limits()
    assert limits["a_max_mps2"] == VEHICLE.a_max_mps2
    assert limits["v_switch_mps"] > 10 * VEHICLE.v_max_mps       # a_max at every reachable speed
    assert limits["kappa_max_per_m"] == pytest.approx(VEHICLE.kappa_max_per_m, rel=1e-12)
    # The yaw check's speed-proportional limit equals our omega_max at the scene's ego speed.
    assert limits["yaw_rate_kappa_per_m"] * scene.ego_v_mps == pytest.approx(VEHICLE.yaw_rate_max_radps, rel=1e-12)
    assert vehicle.wheelbase_m == FrenetixVehicle().wheelbase_m   # same body as the plain anchor

    grid = (8, 10, 10)
    physical = FrenetixAnchor(scene, scene.end_conditions(*grid))
    physical.cycle()
    matched = FrenetixAnchor(scene, scene.end_conditions(*grid), vehicle=vehicle)
    matched.cycle_feasible_costs_only()
    audit = matched.audit()
    n = 800
    assert audit["evaluated"] == n and audit["valid"] == n
    assert audit["feasibility_functions"] == sorted(FEASIBILITY_NAMES)
    # Costs only on the feasible trajectories: the feasible ones carry all six, the others none.
    with_costs = [t for t in matched.handler.get_sorted_trajectories() if len(t.costMap) > 0]
    assert len(with_costs) == audit["feasible"]
    assert all(t.feasible and sorted(t.costMap) == sorted(COST_NAMES) for t in with_costs)
    # Tighter limits, fewer feasible; a trajectory frenetix rejects with physical limits it rejects matched too.
    feasible_physical = physical.audit()["feasible"]
    assert 0 < audit["feasible"] < feasible_physical

    ours = OursWorkload(scene, grid, full_cycle=False)
    ours.cycle()
    ours_feasible = ours.counts()["feasible"]
    assert 0 < ours_feasible <= n
    # frenetix has no jerk, speed or corridor check (module docstring), so the matched count stays above ours;
    # the limits it can express are ours, so it keeps no more than the physical count and at least ours.
    assert ours_feasible <= audit["feasible"]


def test_frenetix_anchor_rejects_bad_end_conditions():
    from mhhtof.benchmarks.anchors.frenetix_anchor import FrenetixAnchor

    with pytest.raises(ValueError, match="end_conditions"):
        FrenetixAnchor(BenchScene(), np.zeros((4, 2)))
    bad = BenchScene().end_conditions(2, 2, 2)
    bad[0, 1] = np.nan
    with pytest.raises(ValueError, match="finite"):
        FrenetixAnchor(BenchScene(), bad)


def test_timing_helpers_report_what_they_measured():
    calls = []
    samples = time_cycles(lambda: calls.append(1), repeats=7, warmup=2)
    assert len(calls) == 9 and samples.shape == (7,) and (samples >= 0).all()
    stats = summarise_ns(np.array([1_000_000, 2_000_000, 3_000_000]))
    assert stats["ms_median"] == pytest.approx(2.0) and stats["n"] == 3
    with pytest.raises(ValueError):
        time_cycles(lambda: None, repeats=0, warmup=0)


def _positive_finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0


def test_bench_planner_quick_json_runs_and_reports_every_key(scenarios_dir_or_none):
    args = [sys.executable, "-m", "mhhtof", "bench", "planner", "--quick", "--json"]
    if scenarios_dir_or_none is None:
        args.append("--no-reactive")
    proc = subprocess.run(args, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])

    for key in ("workloads", "reactive_planner_ms_median", "ours_800_ms_median", "machine"):
        assert key in result
    assert [w["name"] for w in result["workloads"]] == ["8x10x10", "8x20x20", "16x25x25"]
    for w in result["workloads"]:
        for key in ("ours_ms_median", "ours_ms_p99", "frenetix_ms_median", "frenetix_ms_p99",
                    "full_cycle_ms_median", "full_cycle_ms_p99"):
            assert _positive_finite(w[key]), (w["name"], key, w[key])
        assert w["candidates"] == math.prod(parse_grid(w["name"]))
        assert w["frenetix_counts"]["evaluated"] == w["candidates"]
        assert w["ours_ms_p99"] >= w["ours_ms_median"]
        for key in ("frenetix_matched_ms_median", "frenetix_matched_ms_p99", "frenetix_matched_over_ours"):
            assert _positive_finite(w[key]), (w["name"], key, w[key])
        assert 0 < w["frenetix_matched_feasible"] <= w["frenetix_counts"]["feasible"]
    for key in ("frenetix_matched_over_ours_800", "frenetix_matched_over_ours_10000"):
        assert _positive_finite(result["ratios"][key]), key
    assert result["ours_800_ms_median"] == result["workloads"][0]["ours_ms_median"]
    assert result["machine"]["cpu"]
    assert _positive_finite(result["first_call"]["warm_cache"]["first_plan_ms"])
    if scenarios_dir_or_none is not None:
        assert _positive_finite(result["reactive_planner_ms_median"])
        assert result["reactive_planner_candidates"] > 0
    else:
        assert result["reactive_planner_ms_median"] is None and result["reactive_planner_note"]


@pytest.fixture
def scenarios_dir_or_none():
    from conftest import shared_scenarios_dir  # tests/conftest.py, importable by its rootdir-relative name

    path = shared_scenarios_dir()
    if path is None or not (path / "ZAM_Tjunction-1_119_T-1.xml").is_file():
        return None
    return path
