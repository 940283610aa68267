"""``benchmarks/policy.py`` runs and reports the JSON shape of `mhhtof bench policy --json` (a smoke test: it never
checks speed)."""

from __future__ import annotations

import os

from mhhtof.benchmarks.policy import run

KEYS = {"ort_us_p50", "ort_us_p99", "ort_us_max", "torch_us_p50", "torch_us_p99", "torch_us_max", "sb3_us_p50",
        "sb3_us_p99", "sb3_us_max", "torch_over_ort_p50", "sb3_over_ort_p50", "ort_load_ms", "sb3_load_ms",
        "ort_traced_us_p50", "ort_traced_us_p99", "ort_traced_cpu_us_p50", "ort_traced_cpu_us_p99",
        "traced_over_ort_p50", "numba_init_ms", "reference_us_p50", "reference_us_p99", "ort_p99_over_p50",
        "reference_p99_over_p50", "reference_iterations"}


def test_bench_policy_reports_the_three_runners_side_by_side():
    affinity = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    result = run(ort_steps=300, torch_steps=200, sb3_steps=100, rounds=2, warmup=20)
    if affinity is not None:
        assert os.sched_getaffinity(0) == affinity  # pinned for the measurement only
    assert KEYS <= set(result)
    for name in ("ort", "ort_traced", "torch", "sb3", "reference"):
        assert 0 < result[f"{name}_us_p50"] <= result[f"{name}_us_p99"] <= result[f"{name}_us_max"]
        assert len(result["rounds"][name]) == 2
    assert result["agreement_max_abs_action_diff"] <= 1e-5  # one function, four runners
    assert result["model"]["graph_nodes"] < result["model"]["graph_traced_nodes"]  # the lean graph vs the trace
    assert result["model"]["variant"] == "lstm-resb" and result["model"]["hidden_size"] == 8
    assert set(result["targets"]) >= {"ort_p99_met", "speedup_met"}


def test_the_reference_step_is_the_same_work_every_call():
    from mhhtof.benchmarks.policy import FixedWork

    reference = FixedWork(target_us=20.0)
    assert reference.n >= 1
    assert reference.act(None) == reference.act(None)          # no state: the same iterations each call
