"""``benchmarks/train.py`` runs and reports the JSON shape of `mhhtof bench train --json` (a smoke test: it never
checks speed)."""

from __future__ import annotations

from mhhtof.benchmarks.train import run
from mhhtof.trainer.train_config import PPOConfig


def test_bench_train_reports_steps_per_second_per_workload():
    result = run(steps=64, n_envs_list=(1,), profiles=("pedestrian",), ppo=PPOConfig(rollout_steps=32, batch_size=16,
                                                                                     n_epochs=1))
    (row,) = result["workloads"]
    assert (row["profile"], row["n_envs"]) == ("pedestrian", 1)
    assert row["steps"] >= 64 and row["steps_per_s"] > 0 and 0 < row["update_share"] < 1
    assert set(result["target"]) >= {"steps_per_s_min", "value", "met"}
