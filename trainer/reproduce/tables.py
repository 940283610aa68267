"""The report's tables in the paper's layout, ours beside the paper's, each as CSV rows and as Markdown.

    Table 6 / 7   learning-curve metrics (SPEC §11, trainer/curves.py) of the mean validation reward / episode
                  length, per variant: mean ± sample std over seeds (CS over the seeds that converged, "(k/n)"),
                  the paper's row beside ours; the fixed-weight planner's row is its own validation episodes
                  (no training: FP = CP = PR = MR, no CS, NF 0)
    Table 8       cost and risk on the held-out scenarios: per policy the means over scenarios of avg_cost (at
                  the default weights), var_cost, ego and obstacle risk (evaluation.py's aggregates), then
                  mean ± std over seeds; goal and collision rates beside them; then, because one dear
                  scenario can carry a mean over scenarios, the median of avg_cost and the paired share of the
                  scenarios on which the policy's avg_cost is below the fixed-weight planner's
    Table 10      per Table 10 scenario and policy: goal reached, trajectory clusters, ego risk, cost (mean ±
                  std over seeds), and how far the policy moved the weights from λ₀

A CSV row holds each figure's mean, std and count (``<key>_mean``, ``<key>_std``, ``<key>_n``); the Markdown
cell is ``cell(mean, std, n, of)`` of the same row, so a table can be checked against its CSV file.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mhhtof.trainer.curves import KEYS, aggregate, group_metrics
from mhhtof.trainer.evaluation import _fmt as fmt_value
from mhhtof.trainer.reproduce import paper
from mhhtof.trainer.reproduce.results import FIXED_LABEL, EvalRecord, RunRecord
from mhhtof.trainer.reproduce.sweep import FIXED
from mhhtof.trainer.variants import UNAVAILABLE_VARIANTS

CURVE_KEYS = KEYS  # CS, FP, CP, PR, MR, NF
TABLE8_KEYS = ("mean_avg_cost", "mean_var_cost", "mean_avg_ego_risk", "mean_avg_obstacle_risk", "goal_rate",
               "collision_rate", "close_pass_rate", "success_rate", "median_avg_cost", "cheaper_than_fixed_share")
TABLE8_HEADERS = ("avg cost (mean)", "avg cost (variance)", "avg ego risk", "avg obstacle risk", "goal rate",
                  "collision rate", "close-pass rate (pedestrian: < 0.3 m to a person)",
                  "safe goal rate (no collision, no close pass)", "avg cost (median over the scenarios)",
                  "share of the scenarios cheaper than λ₀ (paired)")
TABLE10_KEYS = ("goal_reached", "clusters", "avg_ego_risk", "avg_cost", "weight_shift")
TABLE10_HEADERS = ("goal reached", "trajectory clusters", "avg ego risk", "avg cost", "weight shift")


@dataclass
class Table:
    """One table: its CSV rows and its Markdown."""

    name: str
    """File stem: ``table6_reward`` ..."""
    title: str
    columns: list[str]
    rows: list[dict[str, Any]] = field(default_factory=list)
    markdown: list[str] = field(default_factory=list)

    def write_csv(self, folder: Path) -> Path:
        path = folder / f"{self.name}.csv"
        with path.open("w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=self.columns, extrasaction="raise")
            writer.writeheader()
            for row in self.rows:
                writer.writerow({k: _csv_value(row.get(k)) for k in self.columns})
        return path


def _csv_value(value: Any) -> Any:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    return value


def cell(mean: float | None, std: float | None, n: int, of: int, integer: bool = False) -> str:
    """The Markdown cell of a figure: "mean ± std", "(k/n)" when only k of n runs have it, "—" for none."""
    if mean is None or (isinstance(mean, float) and not math.isfinite(mean)) or n == 0:
        return "—"
    text = (f"{mean:,.0f}" if integer else fmt_value(float(mean)))
    if of > 1 and std is not None and math.isfinite(std):
        text += " ± " + (f"{std:,.0f}" if integer else fmt_value(float(std)))
    return text if n == of else f"{text} ({n}/{of})"


def paper_cell(value: float | int | None, integer: bool = False) -> str:
    if value is None:
        return "—"
    return f"{value:,.0f}" if integer else fmt_value(float(value))


def _stats(values: Sequence[float | None]) -> tuple[float | None, float | None, int, int]:
    finite = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    agg = aggregate(finite)
    std = agg.std
    if std is not None and agg.mean is not None and std <= 1e-12 * max(abs(agg.mean), 1.0):
        std = 0.0  # equal values: rounding noise of the mean, not a spread
    return agg.mean, std, agg.n, len(values)


def _stat_columns(keys: Sequence[str]) -> list[str]:
    return [f"{k}_{part}" for k in keys for part in ("mean", "std", "n")]


def _put(row: dict[str, Any], key: str, stats: tuple[float | None, float | None, int, int]) -> None:
    mean, std, n, _ = stats
    row[f"{key}_mean"], row[f"{key}_std"], row[f"{key}_n"] = mean, std, n


def _row_cells(row: dict[str, Any], keys: Sequence[str], of: int, integer_keys: Sequence[str] = ()) -> list[str]:
    return [cell(row.get(f"{k}_mean"), row.get(f"{k}_std"), int(row.get(f"{k}_n") or 0), of,
                 integer=k in integer_keys) for k in keys]


def variant_label(variant: str, with_paper: bool = True) -> str:
    """The variant's name, with the paper's algorithm it stands for where the table has the paper's columns."""
    mapped = paper.PAPER_ROW_OF.get(variant) if with_paper else None
    return f"{variant} (paper: {mapped})" if mapped else variant


def _md_table(header: Sequence[str], lines: Sequence[Sequence[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + \
        ["| " + " | ".join(cells) + " |" for cells in lines]


# ---------------------------------------------------------------------------------------------- Tables 6, 7
def curve_table(series: str, profile: str, runs: Sequence[RunRecord], fixed: EvalRecord | None,
                val_names: set[str]) -> Table:
    """Table 6 (``series`` = "reward") or Table 7 ("length") of one profile (module docstring)."""
    number = 6 if series == "reward" else 7
    peak, low = ("PR", "MR") if series == "reward" else ("PEL", "MEL")
    name = f"table{number}_{'reward' if series == 'reward' else 'length'}_{profile}"
    title = (f"Table {number} ({profile}): mean {'reward' if series == 'reward' else 'episode length'} on the "
             "validation scenarios during training")
    columns = ["profile", "algorithm", "source", "seeds"] + _stat_columns(CURVE_KEYS)
    table = Table(name, title, columns)
    with_paper = profile == "vehicle"
    paper_rows = {r.algorithm: r for r in (paper.TABLE6 if series == "reward" else paper.TABLE7)}
    header = ["algorithm", "seeds", "CS", "FP", "CP", peak, low, "NF"]
    if with_paper:
        header += [f"paper {k}" for k in ("CS", "FP", "CP", peak, low, "NF")]
    lines: list[list[str]] = []

    def paper_cells(algorithm: str | None) -> list[str]:
        if not with_paper:
            return []
        row = paper_rows.get(algorithm) if algorithm else None
        if row is None:
            return ["—"] * 6
        d = row.as_dict()
        return [paper_cell(d[k], integer=k in ("CS", "NF")) for k in CURVE_KEYS]

    if fixed is not None:
        ok = [r for r in fixed.rows_of(val_names).rows if r.status == "ok"]
        values = [r.episode_return for r in ok] if series == "reward" else [float(r.clusters) for r in ok]
        level = float(np.mean(values)) if values else math.nan
        row = {"profile": profile, "algorithm": FIXED, "source": "ours", "seeds": 1}
        for key in CURVE_KEYS:
            value = None if key == "CS" else (0.0 if key == "NF" else level)
            _put(row, key, (value, None, 0 if value is None else 1, 1))
        table.rows.append(row)
        lines.append([FIXED_LABEL, "—", "— (no training)"] + _row_cells(row, CURVE_KEYS[1:], 1, ("NF",))
                     + (["—"] * 6 if with_paper else []))
    by_variant: dict[str, list[RunRecord]] = {}
    for run in runs:
        if run.curves is not None:
            by_variant.setdefault(run.spec.variant, []).append(run)
    for variant, group in by_variant.items():
        _, agg = group_metrics([r.curves for r in group], series)
        row = {"profile": profile, "algorithm": variant, "source": "ours", "seeds": len(group)}
        for key in CURVE_KEYS:
            a = agg[key]
            row[f"{key}_mean"], row[f"{key}_std"], row[f"{key}_n"] = a.mean, a.std, a.n
        table.rows.append(row)
        lines.append([variant_label(variant, with_paper), str(len(group))]
                     + _row_cells(row, CURVE_KEYS, len(group), ("CS",)) + paper_cells(paper.PAPER_ROW_OF.get(variant)))
    if with_paper:
        for algorithm, prow in paper_rows.items():
            d = prow.as_dict()
            table.rows.append({"profile": profile, "algorithm": algorithm, "source": "paper", "seeds": 1,
                               **{f"{k}_mean": d[k] for k in CURVE_KEYS},
                               **{f"{k}_n": (0 if d[k] is None else 1) for k in CURVE_KEYS}})
            if paper.VARIANT_OF_PAPER_ROW.get(algorithm) in by_variant:
                continue
            ours = paper.VARIANT_OF_PAPER_ROW.get(algorithm)
            why = "not in this sweep" if ours else _unavailable_reason(algorithm)
            lines.append([f"{algorithm} (paper only: {why})", "—"] + ["—"] * 6 + paper_cells(algorithm))
    table.markdown = [f"**{title}**", ""] + _md_table(header, lines)
    if with_paper and series == "reward":
        table.markdown += ["", f"Note: {paper.TABLE6_NOTE}."]
    return table


def _unavailable_reason(algorithm: str) -> str:
    if algorithm.startswith("bi-"):
        return "no bidirectional recurrent policy in sb3-contrib"
    cell_name = algorithm.split("-")[0].lower()
    return "not trainable here: " + ("no other cell than LSTM in sb3-contrib's RecurrentPPO"
                                     if f"{cell_name}-resb" in UNAVAILABLE_VARIANTS else "no counterpart")


# ---------------------------------------------------------------------------------------------- Table 8
def _groups(evals: Sequence[EvalRecord], profile: str) -> dict[str, list[EvalRecord]]:
    """The profile's evaluations by variant, the fixed-weight planner first."""
    out: dict[str, list[EvalRecord]] = {}
    for rec in sorted((e for e in evals if e.profile == profile), key=lambda e: (e.variant != FIXED,)):
        out.setdefault(rec.variant, []).append(rec)
    return out


def _costs(report) -> dict[str, float]:
    """Scenario name -> avg cost at λ₀, for the scenarios the evaluation ran with a finite cost."""
    return {r.name: float(r.avg_cost) for r in report.rows
            if r.status == "ok" and r.avg_cost is not None and math.isfinite(float(r.avg_cost))}


def _figure(report, key: str, fixed_report=None) -> float:
    """One Table 8 figure of an evaluation. ``median_avg_cost``: the median over its scenarios of their average
    cost (a mean over scenarios is carried by one dear scenario); ``cheaper_than_fixed_share``: of the scenarios
    both it and the fixed-weight planner ran with a finite cost, the share where its cost is lower (NaN for the
    fixed weights themselves or without them)."""
    if key == "median_avg_cost":
        costs = sorted(_costs(report).values())
        return float(np.median(costs)) if costs else math.nan
    if key == "cheaper_than_fixed_share":
        if fixed_report is None or fixed_report is report:
            return math.nan
        ours, theirs = _costs(report), _costs(fixed_report)
        common = [n for n in ours if n in theirs]
        return sum(ours[n] < theirs[n] for n in common) / len(common) if common else math.nan
    value = report.rates().get(key, report.aggregates().get(key))
    return math.nan if value is None else float(value)


def cost_risk_table(profile: str, evals: Sequence[EvalRecord], n_scenarios: int, which: str = "held-out",
                    suffix: str = "", note: str = "") -> Table:
    """Table 8 of one profile (module docstring); ``which`` (and ``note``) name the scenario set in the title,
    ``suffix`` tells the CSV files of two sets apart."""
    title = (f"Table 8 ({profile}{', ' + suffix if suffix else ''}): cost and risk of the best models on the "
             f"{n_scenarios} {which} scenarios{' (' + note + ')' if note else ''} (means over the scenarios; "
             "mean ± std over seeds)")
    table = Table(f"table8_cost_risk_{profile}{'_' + suffix if suffix else ''}", title,
                  ["profile", "algorithm", "source", "seeds"]
                  + _stat_columns(TABLE8_KEYS))
    with_paper = profile == "vehicle"
    header = ["algorithm", "seeds", *TABLE8_HEADERS]
    if with_paper:
        header += [f"paper {h}" for h in TABLE8_HEADERS[:4]]
    lines = []
    groups = _groups(evals, profile)
    fixed_report = groups[FIXED][0].report if groups.get(FIXED) else None
    for variant, group in groups.items():
        row = {"profile": profile, "algorithm": variant, "source": "ours", "seeds": len(group)}
        for key in TABLE8_KEYS:
            _put(row, key, _stats([_figure(e.report, key, None if variant == FIXED else fixed_report)
                                   for e in group]))
        table.rows.append(row)
        theirs = paper.TABLE8.get(paper.PAPER_ROW_OF.get(variant, ""))
        label = FIXED_LABEL if variant == FIXED else variant_label(variant, with_paper)
        paper_part = ([paper_cell(v) for v in theirs] if theirs else ["—"] * 4) if with_paper else []
        lines.append([label, str(len(group))] + _row_cells(row, TABLE8_KEYS, len(group)) + paper_part)
    if with_paper:
        for algorithm, values in paper.TABLE8.items():
            table.rows.append({"profile": profile, "algorithm": algorithm, "source": "paper", "seeds": 1,
                               **{f"{k}_mean": v for k, v in zip(TABLE8_KEYS, values)},
                               **{f"{k}_n": 1 for k in TABLE8_KEYS[:4]}})
    table.markdown = [f"**{title}**", ""] + _md_table(header, lines)
    return table


# ---------------------------------------------------------------------------------------------- Table 10
def weight_shift(log, lambda_min: Sequence[float], lambda_max: Sequence[float],
                 lambda_default: Sequence[float]) -> float:
    """Mean over the cycles and the six weights of |λ - λ₀| / (λ_max - λ_min): 0 for the fixed planner, 1 if every
    weight sat at the far end of its range all the time [-]."""
    if log is None or not log.weights:
        return math.nan
    w = np.asarray(log.weights, dtype=np.float64).reshape(-1, 6)
    span = np.asarray(lambda_max, dtype=np.float64) - np.asarray(lambda_min, dtype=np.float64)
    return float(np.nanmean(np.abs(w - np.asarray(lambda_default, dtype=np.float64)) / span))


def scenario_table(evals: Sequence[EvalRecord], scenarios: Sequence[str], planner_config) -> Table:
    """Table 10 over the vehicle Table 10 scenarios (module docstring)."""
    title = ("Table 10 (vehicle): per scenario, never seen in training or model selection (mean ± std over "
             "seeds)")
    table = Table("table10_scenarios", title, ["scenario", "paper_scenario", "algorithm", "source", "seeds"]
                  + _stat_columns(TABLE10_KEYS))
    header = ["scenario", "algorithm", "seeds", *TABLE10_HEADERS,
              "paper goal", "paper clusters", "paper ego risk", "paper cost"]
    bounds = (planner_config.lambda_min, planner_config.lambda_max, planner_config.lambda_default)
    lines = []
    for scenario in scenarios:
        theirs_name = paper.PAPER_SCENARIO_OF.get(scenario, scenario)
        shown = scenario + (f" (substitute for {theirs_name})" if theirs_name != scenario else "")
        for variant, group in _groups(evals, "vehicle").items():
            per_seed = []
            for rec in group:
                rows = [r for r in rec.report.rows if r.name == scenario and r.status == "ok"]
                if rows:
                    per_seed.append((rows[0], rec.log(scenario)))
            row = {"scenario": scenario, "paper_scenario": theirs_name, "algorithm": variant, "source": "ours",
                   "seeds": len(group)}
            _put(row, "goal_reached", _stats([float(r.goal_reached) for r, _ in per_seed] + [None] *
                                             (len(group) - len(per_seed))))
            _put(row, "clusters", _stats([float(r.clusters) for r, _ in per_seed]))
            _put(row, "avg_ego_risk", _stats([r.avg_ego_risk for r, _ in per_seed]))
            _put(row, "avg_cost", _stats([r.avg_cost for r, _ in per_seed]))
            _put(row, "weight_shift", _stats([weight_shift(log, *bounds) for _, log in per_seed]))
            table.rows.append(row)
            theirs = paper.TABLE10.get(scenario, {}).get(paper.PAPER_ROW_OF.get(variant, ""))
            label = FIXED_LABEL if variant == FIXED else variant_label(variant)
            lines.append([shown, label, str(len(group))] + _row_cells(row, TABLE10_KEYS, len(group))
                         + ([paper_cell(theirs[0], True), paper_cell(theirs[1], True), paper_cell(theirs[2]),
                             paper_cell(theirs[3])] if theirs else ["—"] * 4))
        for algorithm, values in paper.TABLE10.get(scenario, {}).items():
            table.rows.append({"scenario": scenario, "paper_scenario": theirs_name, "algorithm": algorithm,
                               "source": "paper", "seeds": 1,
                               **{f"{k}_mean": v for k, v in zip(TABLE10_KEYS, values)},
                               **{f"{k}_n": 1 for k in TABLE10_KEYS[:4]}})
    table.markdown = [f"**{title}**", ""] + _md_table(header, lines)
    return table


# ---------------------------------------------------------------------------------------------- runs
def runs_table(runs: Sequence[RunRecord]) -> Table:
    """One row per run of the sweep: its state, steps and per-run curve metrics (runs.csv)."""
    columns = ["run", "profile", "variant", "seed", "state", "detail", "steps", "total_steps", "wall_s", "commit"] \
        + [f"reward_{k}" for k in CURVE_KEYS] + [f"length_{k}" for k in CURVE_KEYS]
    table = Table("runs", "The runs of the sweep", columns)
    lines = []
    for run in runs:
        row = {"run": run.spec.name, "profile": run.spec.profile, "variant": run.spec.variant,
               "seed": run.spec.seed, "state": run.state, "detail": run.detail, "steps": run.steps,
               "total_steps": run.total_steps, "wall_s": None if run.wall_s is None else round(run.wall_s, 1),
               "commit": (run.commit or "")[:12]}
        if run.curves is not None:
            for series in ("reward", "length"):
                per_run, _ = group_metrics([run.curves], series)
                for key, value in per_run[0].as_dict().items():
                    row[f"{series}_{key}"] = value
        table.rows.append(row)
        lines.append([f"`{run.spec.name}`", run.state, run.detail,
                      "—" if run.steps is None else f"{run.steps:,}",
                      "—" if run.wall_s is None or not math.isfinite(run.wall_s) else f"{run.wall_s:,.0f}",
                      row["commit"] or "—"])
    table.markdown = _md_table(["run", "state", "detail", "steps", "training s (last session)", "commit"], lines)
    return table


__all__ = ["Table", "cell", "paper_cell", "curve_table", "cost_risk_table", "scenario_table", "runs_table",
           "weight_shift", "variant_label", "CURVE_KEYS", "TABLE8_KEYS", "TABLE10_KEYS"]
