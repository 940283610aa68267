"""``reproduce``: the whole sweep, from the runs to REPORT.md.

    1. train    every run of the budget (sweep.plan_runs) that is not finished: fresh, resumed, or skipped
                (sweep.execute_train), on the executor (executors.py); skipped with ``report_only``
    2. evaluate the fixed-weight planner and every run with a best model on its profile's held-out scenarios
                (sweep.held_out, sweep.execute_eval), cached in OUT/eval
    3. report   tables, CSV files, figures and REPORT.md (report.py) from the files alone

``OUT/sweep.json`` keeps one record per invocation (command, what each task did, wall times).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mhhtof.trainer.reproduce.budgets import Budget
from mhhtof.trainer.reproduce.sweep import (BUSY_AFTER_S, FINISHED, HeldOut, TrainTask, eval_tasks, execute_eval,
                                            execute_train, held_out, plan_runs)


@dataclass
class SweepResult:
    report: Path
    train: list[dict[str, Any]] = field(default_factory=list)
    evaluations: list[dict[str, Any]] = field(default_factory=list)
    train_wall_s: float | None = None
    eval_wall_s: float = 0.0

    @property
    def failures(self) -> list[dict[str, Any]]:
        return [r for r in (*self.train, *self.evaluations) if r.get("action") == "failed"]


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _train_cpus(task: TrainTask) -> int:
    """CPUs a training task keeps busy: its environment processes (the learner waits on them)."""
    settings = task.budget.train_settings
    return int(settings.get("n_envs", 2)) if settings.get("vec_env", "local-first") in ("local-first", "subproc") \
        else 1


def reproduce(budget: Budget, out: Path, executor, *, runs_root: Path | None = None, report_only: bool = False,
              scenario_cache: Path | None = None, command: str = "mhhtof reproduce", include_unfinished: bool = False,
              log: Callable[[str], None] = _stderr) -> SweepResult:
    """The sweep of ``budget`` into ``out`` (module docstring). ``runs_root``: a folder of run folders made
    elsewhere (default ``out/runs``): its runs are resumed or skipped like the sweep's own, but a folder that
    changed in the last ``BUSY_AFTER_S`` seconds is taken to be in training and left alone. The tables, figures
    and findings use the finished runs only (an unfinished run's best model so far is no result; the Runs table
    lists every run); ``include_unfinished`` reports the others' best models too."""
    from mhhtof.trainer.reproduce.report import Provenance, write_report
    from mhhtof.trainer.reproduce.results import collect_evaluations, collect_runs
    from mhhtof.trainer.run_folder import write_json

    out.mkdir(parents=True, exist_ok=True)
    own_runs = runs_root is None
    runs_root = (out / "runs") if own_runs else runs_root
    busy_after = 0.0 if own_runs else BUSY_AFTER_S
    specs = plan_runs(budget)
    result = SweepResult(report=out / "REPORT.md")
    log(f"reproduce: budget {budget.name}, {len(specs)} runs in {runs_root}, tasks in {executor.description}")

    if not report_only:
        started = time.perf_counter()
        tasks = [TrainTask(s, str(runs_root / s.name), budget, None if scenario_cache is None else str(scenario_cache),
                           busy_after) for s in specs]
        for k, (task, record) in enumerate(executor.map(execute_train, tasks, cpus=_train_cpus), start=1):
            record.setdefault("run", task.spec.name)
            result.train.append(record)
            log(f"[train {k}/{len(tasks)}] {task.spec.name}: {record.get('action')}"
                + (f" ({record['detail']})" if record.get("detail") else "")
                + (f" in {record['wall_s']:.0f} s" if record.get("wall_s") else "")
                + (f": {record['error']}" if record.get("error") else ""))
        result.train_wall_s = time.perf_counter() - started

    runs = collect_runs(specs, runs_root, busy_after_s=busy_after)
    reported = [r for r in runs if include_unfinished or r.state == FINISHED]
    started = time.perf_counter()
    held: dict[str, HeldOut] = {}
    tasks = []
    for profile in budget.profiles:
        dirs = [r.run_dir for r in reported if r.spec.profile == profile and (r.run_dir / "config.json").is_file()]
        held[profile] = held_out(profile, dirs, budget, scenario_cache)
        tasks += eval_tasks(held[profile], [r.run_dir for r in reported if r.spec.profile == profile and r.has_model],
                            out / "eval")
    for k, (task, record) in enumerate(executor.map(execute_eval, tasks), start=1):
        record.setdefault("label", task.label)
        result.evaluations.append(record)
        log(f"[evaluate {k}/{len(tasks)}] {task.profile} {task.label}: {record.get('action')}"
            + (f": {record['error']}" if record.get("error") else ""))
    result.eval_wall_s = time.perf_counter() - started

    evals = collect_evaluations(out / "eval", reported, budget.profiles)
    provenance = Provenance(command, executor.description, result.train_wall_s, result.eval_wall_s, runs_root)
    result.report = write_report(out, budget, runs, evals, held, provenance, log, reported=reported)
    _append_record(out / "sweep.json", {"command": command, "budget": budget.as_record(), "runs_root": str(runs_root),
                                        "executor": executor.description, "train": result.train,
                                        "evaluations": result.evaluations, "train_wall_s": result.train_wall_s,
                                        "eval_wall_s": result.eval_wall_s}, write_json)
    return result


def _append_record(path: Path, record: dict[str, Any], write_json) -> None:
    import json

    from mhhtof.trainer.run_folder import now_iso

    history = []
    if path.is_file():
        try:
            history = json.loads(path.read_text()).get("invocations", [])
        except ValueError:
            history = []
    history.append({"time": now_iso(), **record})
    write_json(path, {"invocations": history})


__all__ = ["reproduce", "SweepResult"]
