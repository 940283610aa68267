"""``benchmarks/env.py`` runs (a smoke test: it never checks speed)."""

from __future__ import annotations

from mhhtof.benchmarks.env import bench_workload
from mhhtof.trainer.bundled import bundled_scenarios


def test_bench_env_workload_runs_and_accounts_for_the_step():
    path = bundled_scenarios()[0]
    result = bench_workload(path, "pedestrian", steps=15)
    assert result["steps"] == 15 and result["step_ms_median"] > 0
    shares = result["share_planner"] + result["share_collision_checks"] + result["share_rest"]
    assert abs(shares - 1.0) < 1e-9 and 0 < result["share_planner"] < 1
