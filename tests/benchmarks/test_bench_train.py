"""``benchmarks/train.py`` runs and reports the JSON shape of `mhhtof bench train --json` (a smoke test: it never
checks speed)."""

from __future__ import annotations

import pytest

from mhhtof.benchmarks.train import run
from mhhtof.trainer.train_config import PPOConfig


@pytest.mark.parametrize("rollout", ["lean", "stock"])
def test_bench_train_reports_steps_per_second_per_workload(rollout):
    result = run(steps=64, n_envs_list=(1,), profiles=("pedestrian",), ppo=PPOConfig(rollout_steps=32, batch_size=16,
                                                                                     n_epochs=1), rollout=rollout)
    (row,) = result["workloads"]
    assert (row["profile"], row["n_envs"], row["rollout"]) == ("pedestrian", 1, rollout)
    assert row["steps"] >= 64 and row["steps_per_s"] > 0 and 0 < row["update_share"] < 1
    assert set(result["target"]) >= {"steps_per_s_min", "value", "met"}


def test_bench_train_refuses_an_unknown_rollout():
    with pytest.raises(ValueError, match="rollout must be one of"):
        run(steps=64, n_envs_list=(1,), profiles=("pedestrian",), rollout="fast")
