"""What the report reads back from disk: the run folders (state, steps, learning curves) and the cached
evaluations (each one an ``EvaluationReport`` again, so the aggregates are evaluation.py's own).

Nothing here trains or evaluates; the report can be rebuilt from the files alone.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from mhhtof.trainer.curves import RunCurves, load_run
from mhhtof.trainer.evaluation import EpisodeLog, EvaluationReport, ScenarioMetrics
from mhhtof.trainer.reproduce.sweep import FIXED, RunSpec, run_state
from mhhtof.trainer.run_folder import RunPaths, read_json

FIXED_LABEL = "fixed-weight planner (λ₀)"


@dataclass(frozen=True)
class RunRecord:
    """One run folder of the sweep as the report sees it."""

    spec: RunSpec
    run_dir: Path
    state: str
    detail: str
    steps: int | None
    """Steps trained (summary.json, else the newest checkpoint) [env steps]."""
    total_steps: int | None
    """The recorded total it trains for [env steps]."""
    wall_s: float | None
    """Seconds of training of the last session (summary.json) [s]."""
    curves: RunCurves | None
    """The evaluation series (None without one)."""
    commit: str | None

    @property
    def has_model(self) -> bool:
        return (RunPaths(self.run_dir).best / "model.zip").is_file()


def collect_runs(specs: list[RunSpec], runs_root: Path, busy_after_s: float = 0.0) -> list[RunRecord]:
    """The runs of ``specs`` under ``runs_root`` (missing ones included, with state "missing")."""
    out = []
    for spec in specs:
        run_dir = runs_root / spec.name
        paths = RunPaths(run_dir)
        state, detail = run_state(run_dir, busy_after_s=busy_after_s)
        steps = total = wall = commit = None
        curves = None
        if paths.config.is_file():
            config = read_json(paths.config)
            total = int(config["train"]["total_steps"])
            commit = (config.get("git") or {}).get("commit")
            if paths.summary.is_file():
                summary = read_json(paths.summary)
                steps, wall = int(summary["steps"]), float(summary.get("wall_s") or math.nan)
            elif paths.latest_checkpoint() is not None:
                steps = paths.latest_checkpoint()[0]
            try:
                curves = load_run(run_dir)
            except (FileNotFoundError, ValueError, KeyError):
                curves = None
        out.append(RunRecord(spec, run_dir, state, detail, steps, total, wall, curves, commit))
    return out


@dataclass(frozen=True)
class EvalRecord:
    """One cached evaluation: a policy on one profile's held-out scenarios."""

    label: str
    """The run's name, or ``fixed``."""
    profile: str
    variant: str
    """The run's variant, or ``fixed``."""
    seed: int | None
    report: EvaluationReport
    out_dir: Path

    def log(self, scenario: str) -> EpisodeLog | None:
        """The kept episode log of ``scenario`` (Table 10 scenarios), None when not kept."""
        path = self.out_dir / "logs" / f"{scenario}.json"
        if not path.is_file():
            return None
        return EpisodeLog.from_record(json.loads(path.read_text()))

    def rows_of(self, names: set[str]) -> EvaluationReport:
        """The same evaluation restricted to the scenarios ``names``."""
        return EvaluationReport([r for r in self.report.rows if r.name in names], self.report.policy,
                                self.report.profile)


_FLOAT_FIELDS = {f.name for f in fields(ScenarioMetrics) if f.type in ("float", float)}


def _row(record: dict[str, Any]) -> ScenarioMetrics:
    """A ScenarioMetrics from its summary.json form (None back to NaN; inf clearance was written as None)."""
    known = {f.name for f in fields(ScenarioMetrics)}
    data = {k: v for k, v in record.items() if k in known}
    for name in _FLOAT_FIELDS:
        if data.get(name) is None and name in data:
            data[name] = math.nan
    return ScenarioMetrics(**data)


def load_evaluation(out_dir: Path, label: str, profile: str, variant: str, seed: int | None) -> EvalRecord:
    summary = json.loads((out_dir / "summary.json").read_text())
    report = EvaluationReport([_row(r) for r in summary["scenarios"]], policy=summary.get("policy", label),
                              profile=profile, wall_s=float(summary.get("wall_s") or 0.0))
    return EvalRecord(label, profile, variant, seed, report, out_dir)


def collect_evaluations(eval_root: Path, runs: list[RunRecord], profiles: tuple[str, ...]) -> list[EvalRecord]:
    """The fixed-weight planner's and every run's evaluation that exists under ``eval_root``."""
    out = []
    for profile in profiles:
        folder = eval_root / profile / FIXED
        if (folder / "summary.json").is_file():
            out.append(load_evaluation(folder, FIXED, profile, FIXED, None))
    for run in runs:
        folder = eval_root / run.spec.profile / run.spec.name
        if (folder / "summary.json").is_file():
            out.append(load_evaluation(folder, run.spec.name, run.spec.profile, run.spec.variant, run.spec.seed))
    return out


__all__ = ["RunRecord", "collect_runs", "EvalRecord", "load_evaluation", "collect_evaluations", "FIXED_LABEL"]
