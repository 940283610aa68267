"""A tiny sweep on a local Ray instance gives what the same sweep gives in this process: the same evaluation
series of the run and the same evaluation of its best model (the seeds decide, not the executor).

Skipped when the ``ray`` extra is not installed."""

from __future__ import annotations

import csv
import importlib.util
from dataclasses import replace
from pathlib import Path

import pytest

from mhhtof.trainer.reproduce.budgets import get_budget
from mhhtof.trainer.reproduce.executors import LocalExecutor
from mhhtof.trainer.reproduce.pipeline import reproduce
from mhhtof.trainer.run_folder import read_json

pytestmark = [pytest.mark.timeout(900),
              pytest.mark.skipif(importlib.util.find_spec("ray") is None,
                                 reason="the ray extra is not installed (pip install 'mhhtof[ray]')")]

#: One pedestrian run of 256 steps (the generated scenarios need no shared folder), evaluated once.
TINY = replace(get_budget("smoke").with_choices(("ppo-mlp",), ("pedestrian",), 1), steps=256)


def _sweep(out: Path, executor):
    try:
        return reproduce(TINY, out, executor, log=lambda message: None)
    finally:
        executor.close()


def _series(out: Path) -> list[dict]:
    rows = read_json(out / "runs" / "pedestrian-ppo-mlp-s0" / "eval.json")["evaluations"]
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def _metrics(out: Path, label: str) -> list[dict]:
    with (out / "eval" / "pedestrian" / label / "metrics.csv").open() as handle:
        return [{k: v for k, v in r.items() if k != "mean_plan_ms"} for r in csv.DictReader(handle)]


def test_a_sweep_on_local_ray_gives_the_results_of_the_local_executor(tmp_path):
    from mhhtof.trainer.reproduce.executors import RayExecutor

    local = _sweep(tmp_path / "local", LocalExecutor(1))
    remote = _sweep(tmp_path / "ray", RayExecutor("local", num_cpus=2))
    assert not local.failures and not remote.failures, (local.failures, remote.failures)
    assert [r["action"] for r in remote.train] == ["trained 256 steps"]
    assert {r["action"] for r in remote.evaluations} == {"evaluated"}
    assert _series(tmp_path / "ray") == _series(tmp_path / "local")
    for label in ("fixed", "pedestrian-ppo-mlp-s0"):
        assert _metrics(tmp_path / "ray", label) == _metrics(tmp_path / "local", label)
    assert (tmp_path / "ray" / "REPORT.md").is_file()
