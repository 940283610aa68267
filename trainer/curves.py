"""Learning-curve metrics of SPEC §11 (the paper's Tables 6 and 7) from the evaluation series of run folders.

For a series R_k at steps x_k (mean reward, or mean episode length, of the deterministic validation episodes):

* S = R smoothed with a trailing window of 5: S_k = mean(R_max(0,k-4) .. R_k) (fewer at the start, so S_0 = R_0).
  Every metric below reads S.
* FP (final performance) = S_last.
* PR (peak; PEL for episode length) = max S.
* CS (convergence step) = x_k for the first k after which S stays within +-(2 % |FP| + 5) of FP. The final point
  is always within its own band, so convergence must hold for at least ``min_tail`` = 5 evaluations (the
  smoothing window); a shorter tail is "—" (never converged), and so are CP and MR.
* CP (converged performance) = mean of S from CS on (CS included); MR (minimum; MEL for episode length) = min
  of S from CS on.
* NF (number of fluctuations) = drops of S more than 10 % of (PR - S_0) below its running maximum; after a
  drop is counted, the next one counts only once S has come back within that threshold of the running maximum.
  A series that never rises above its start (PR = S_0) has no fluctuation by this rule.

The episode-length metrics are the same rules on the length series (the paper's Table 7 names PR and MR
PEL and MEL there). Several seeds of one variant and profile are aggregated as mean ± sample std; CS over the
seeds that converged, with their count.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mhhtof.trainer.run_folder import RunPaths, read_json, read_series

SMOOTH_WINDOW = 5
BAND_REL = 0.02
BAND_ABS = 5.0
DROP_SHARE = 0.10


@dataclass(frozen=True)
class CurveMetrics:
    """SPEC §11 metrics of one series; None where the series did not converge."""

    cs: float | None
    """Convergence step [env steps] (None: "—")."""
    fp: float
    cp: float | None
    pr: float
    mr: float | None
    nf: int

    def as_dict(self) -> dict[str, Any]:
        return {"CS": self.cs, "FP": self.fp, "CP": self.cp, "PR": self.pr, "MR": self.mr, "NF": self.nf}


def smooth(values: Sequence[float], window: int = SMOOTH_WINDOW) -> np.ndarray:
    """Trailing moving mean with ``window`` points (fewer at the start)."""
    v = np.asarray(values, dtype=np.float64)
    if window < 1:
        raise ValueError(f"window must be >= 1, got {window}")
    csum = np.concatenate(([0.0], np.cumsum(v)))
    k = np.arange(v.size)
    lo = np.maximum(k - window + 1, 0)
    return (csum[k + 1] - csum[lo]) / (k + 1 - lo)


def count_fluctuations(smoothed: Sequence[float], threshold: float) -> int:
    """Drops more than ``threshold`` below the running maximum, re-armed when back within it."""
    if not threshold > 0.0:
        return 0
    running = -math.inf
    armed = True
    count = 0
    for value in smoothed:
        running = max(running, value)
        below = value < running - threshold
        if armed and below:
            count += 1
            armed = False
        elif not armed and not below:
            armed = True
    return count


def curve_metrics(steps: Sequence[float], values: Sequence[float], window: int = SMOOTH_WINDOW,
                  band_rel: float = BAND_REL, band_abs: float = BAND_ABS, drop_share: float = DROP_SHARE,
                  min_tail: int | None = None) -> CurveMetrics:
    """The metrics of the series ``values`` at ``steps`` (module docstring). NaN values are dropped."""
    x = np.asarray(steps, dtype=np.float64)
    r = np.asarray(values, dtype=np.float64)
    if x.shape != r.shape or x.ndim != 1:
        raise ValueError(f"steps and values must be 1-D of one length, got {x.shape} and {r.shape}")
    keep = np.isfinite(r) & np.isfinite(x)
    x, r = x[keep], r[keep]
    if r.size == 0:
        raise ValueError("the series has no finite value")
    order = np.argsort(x, kind="stable")
    x, r = x[order], r[order]
    s = smooth(r, window)
    final = float(s[-1])
    peak = float(s.max())
    band = band_rel * abs(final) + band_abs
    outside = np.flatnonzero(np.abs(s - final) > band)
    first = int(outside[-1]) + 1 if outside.size else 0  # the tail from here on stays in the band
    tail = s.size - first
    min_tail = window if min_tail is None else min_tail
    nf = count_fluctuations(s, drop_share * (peak - float(s[0])))
    if tail < min_tail:
        return CurveMetrics(cs=None, fp=final, cp=None, pr=peak, mr=None, nf=nf)
    return CurveMetrics(cs=float(x[first]), fp=final, cp=float(s[first:].mean()), pr=peak,
                        mr=float(s[first:].min()), nf=nf)


# --------------------------------------------------------------------------------------------------- runs
@dataclass(frozen=True)
class RunCurves:
    """The series of one run folder."""

    run_dir: Path
    variant: str
    profile: str
    seed: int | None
    steps: np.ndarray
    reward: np.ndarray
    length: np.ndarray

    @property
    def label(self) -> str:
        return f"{self.variant} ({self.profile})"


def load_run(run_dir: Path | str) -> RunCurves:
    """The evaluation series and identity of a run folder."""
    paths = RunPaths(run_dir)
    rows = read_series(paths.root)
    if not rows:
        raise ValueError(f"{paths.root}: the evaluation series is empty")
    variant, profile, seed = "?", "?", None
    if paths.config.is_file():
        cfg = read_json(paths.config)
        variant = cfg.get("variant", {}).get("name", "?")
        profile = cfg.get("profile", "?")
        seed = cfg.get("seed")
    return RunCurves(run_dir=paths.root, variant=variant, profile=profile, seed=seed,
                     steps=np.array([r["step"] for r in rows], dtype=np.float64),
                     reward=np.array([r["mean_reward"] for r in rows], dtype=np.float64),
                     length=np.array([r["mean_length"] for r in rows], dtype=np.float64))


def group_runs(runs: Sequence[RunCurves]) -> dict[str, list[RunCurves]]:
    """Runs by "variant (profile)", in the order first seen."""
    groups: dict[str, list[RunCurves]] = {}
    for run in runs:
        groups.setdefault(run.label, []).append(run)
    return groups


@dataclass(frozen=True)
class Aggregate:
    """Mean and std over seeds of one metric (``n`` values; CS over the converged seeds only)."""

    mean: float | None
    std: float | None
    n: int
    of: int

    def text(self, digits: int = 3, integer: bool = False) -> str:
        if self.mean is None:
            return "—"
        fmt = (lambda v: f"{v:,.0f}") if integer else (lambda v: f"{v:.{digits}f}")
        core = fmt(self.mean) if self.of == 1 or self.std is None else f"{fmt(self.mean)} ± {fmt(self.std)}"
        return core if self.n == self.of else f"{core} ({self.n}/{self.of})"


def aggregate(values: Sequence[float | None]) -> Aggregate:
    got = np.array([v for v in values if v is not None], dtype=np.float64)
    if got.size == 0:
        return Aggregate(None, None, 0, len(values))
    std = float(got.std(ddof=1)) if got.size > 1 else 0.0
    return Aggregate(float(got.mean()), std, int(got.size), len(values))


KEYS = ("CS", "FP", "CP", "PR", "MR", "NF")


def group_metrics(runs: Sequence[RunCurves], series: str) -> tuple[list[CurveMetrics], dict[str, Aggregate]]:
    """Per-run metrics of ``series`` ("reward" or "length") and their aggregates."""
    per_run = [curve_metrics(r.steps, getattr(r, series)) for r in runs]
    agg = {k: aggregate([m.as_dict()[k] for m in per_run]) for k in KEYS}
    return per_run, agg


def metrics_table(groups: dict[str, list[RunCurves]], series: str) -> str:
    """The Table 6 (reward) / Table 7 (episode length) layout as Markdown."""
    title = ("Performance comparison about mean reward (paper Table 6 layout)" if series == "reward" else
             "Performance comparison about mean episode length (paper Table 7 layout)")
    peak, low = ("PR", "MR") if series == "reward" else ("PEL", "MEL")
    lines = [f"**{title}**", "", f"| Algorithm | seeds | CS | FP | CP | {peak} | {low} | NF |",
             "|---|---|---|---|---|---|---|---|"]
    for label, runs in groups.items():
        _, agg = group_metrics(runs, series)
        lines.append(f"| {label} | {len(runs)} | {agg['CS'].text(integer=True)} | {agg['FP'].text()} | "
                     f"{agg['CP'].text()} | {agg['PR'].text()} | {agg['MR'].text()} | {agg['NF'].text(digits=1)} |")
    return "\n".join(lines)


def curves_report(groups: dict[str, list[RunCurves]]) -> dict[str, Any]:
    """Everything as JSON-able data: per group and series, per-run metrics and aggregates."""
    out: dict[str, Any] = {"groups": []}
    for label, runs in groups.items():
        entry: dict[str, Any] = {"label": label, "runs": [str(r.run_dir) for r in runs],
                                 "seeds": [r.seed for r in runs]}
        for series in ("reward", "length"):
            per_run, agg = group_metrics(runs, series)
            entry[series] = {"per_run": [m.as_dict() for m in per_run],
                             "mean": {k: a.mean for k, a in agg.items()},
                             "std": {k: a.std for k, a in agg.items()},
                             "n": {k: a.n for k, a in agg.items()}}
        out["groups"].append(entry)
    return out


__all__ = ["CurveMetrics", "curve_metrics", "smooth", "count_fluctuations", "RunCurves", "load_run",
           "group_runs", "group_metrics", "metrics_table", "curves_report", "aggregate", "Aggregate"]
