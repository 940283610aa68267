"""``mhhtof bench loop`` runs (it never checks speed): the JSON keys, no torch in the measuring process, a short
soak whose resident memory stays flat, and the start-to-first-cue measurement."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from mhhtof.benchmarks.loop import BenchSource, planner_config_for


def test_bench_loop_json_short_run():
    proc = subprocess.run([sys.executable, "-m", "mhhtof", "bench", "loop", "--json", "--cycles", "10",
                           "--fast-cycles", "50", "--soak-cycles", "300", "--workload", "vehicle-800"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    for key in ("cycles", "deadline_misses", "cycle_ms_p50", "cycle_ms_p99", "cycle_ms_p999", "rss_mb", "candidates",
                "workloads", "torch_loaded"):
        assert key in result, key
    assert result["torch_loaded"] is False
    assert result["kernels"] in ("aot", "jit")
    assert result["numba_loaded"] is (result["kernels"] == "jit")      # the extension runs without numba
    assert result["start_to_first_cue"]["kernels"] == result["kernels"]
    assert result["cycles"] == 10 and result["candidates"] == 800 and len(result["workloads"]) == 1
    w = result["workloads"][0]
    assert w["fast"]["cycles"] == 50 and w["obstacles"] == 10 and w["candidates_generated"] == 800
    assert set(w["timed"]["stages_ms"]) >= {"state", "observation", "policy", "weights", "plan", "guidance", "send",
                                             "telemetry"}
    assert 0 < w["timed"]["cpu_share"] and w["timed"]["cues_sent"] == 10
    for run, n in (("timed", 10), ("fast", 50)):                  # what the budget left of the plans
        assert 0 <= w[run]["budget_cut_cycles"] <= n
        assert 0 < w[run]["candidates_generated_min"] <= w[run]["candidates_generated_p50"] <= 800
    assert result["busy_cpu"] is not None                         # the second CPU was loaded
    soak = result["soak"]
    assert soak["cycles"] == 300 and soak["rss_growth_mb"] < 5.0
    first = result["start_to_first_cue"]
    assert 0 < first["interpreter_and_imports_s"] < first["first_cue_sent_s"] <= first["first_cue_received_s"]


def test_bench_source_moves_the_obstacles_without_allocating():
    config = planner_config_for("vehicle", (8, 10, 10), 7.0)
    source = BenchSource("vehicle", config)
    a = source.snapshot(0, 0.0)
    before = a.obstacles.states.copy()
    b = source.snapshot(1, 0.1)
    assert b.obstacles is a.obstacles and not np.array_equal(before, b.obstacles.states)
    # tau = 0 is the planner benchmark's scene: the car 25 m ahead in the ego's lane
    c = source.snapshot(30, 3.0)
    assert c.obstacles.states[0, 0, 0] == 25.0 and c.obstacles.states[0, 0, 1] == 0.0


def test_plan_tally_counts_the_cycles_the_budget_cut():
    from mhhtof.benchmarks.loop import PlanTally
    from mhhtof.runtime.loop.telemetry import COL, N_COLUMNS
    from mhhtof.runtime.planner import PlanStatus

    tally = PlanTally(4)
    for status, generated, plan_ms in ((PlanStatus.OK, 800, 2.0), (PlanStatus.OK_DEADLINE, 800, 4.0),
                                       (PlanStatus.OK_DEADLINE, 430, 3.0), (PlanStatus.EMERGENCY_BRAKE, 800, 9.0),
                                       (PlanStatus.OK, 800, 1.0)):    # one past capacity
        row = np.full(N_COLUMNS, np.nan)
        row[COL["status"]], row[COL["n_candidates"]], row[COL["plan_ms"]] = float(status), float(generated), plan_ms
        tally(row)
    out = tally.as_dict(800)
    by_answer = out.pop("plan_ms_by_answer")
    assert out == {"budget_cut_cycles": 2, "candidates_generated_min": 430,
                   "candidates_generated_p50": 800.0, "cycles_with_fewer_candidates": 1}
    # the plan time per answer: the comfort cycles apart from the emergency pass's (which plans two clusters)
    assert by_answer["comfort"]["cycles"] == 3 and by_answer["comfort"]["plan_ms_p50"] == 3.0
    assert by_answer["comfort"]["plan_ms_max"] == 4.0
    assert by_answer["emergency"] == {"cycles": 1, "plan_ms_p50": 9.0, "plan_ms_p99": 9.0, "plan_ms_max": 9.0}
    tally.reset()
    assert tally.as_dict(800)["budget_cut_cycles"] == 0 and tally.as_dict(800)["candidates_generated_min"] is None
    assert tally.as_dict(800)["plan_ms_by_answer"]["emergency"]["cycles"] == 0
