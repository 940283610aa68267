"""The report's figures (PNG), drawn by trainer/curve_plot.py and trainer/plots.py:

    fig07_reward_<profile>.png        Fig. 7: mean validation reward over training, (a) all variants,
                                      (b) those that converged (at least half of the seeds have a CS),
                                      (c) the others; the fixed-weight planner's level dashed
    fig08_length_<profile>.png        Fig. 8: the same for the mean episode length
    fig09_cost_risk_<profile>.png     Fig. 9: box plots over held-out scenarios and seeds of the average cost,
                                      its variance, ego and obstacle risk, per policy
    fig10_paths_<scenario>.png        Fig. 10: the paths driven on a Table 10 scenario
    fig11_13_profiles_<scenario>.png  Figs. 11/13: speed, acceleration, cumulative weighted cost against s
    fig12_14_actions_<scenario>.png   Figs. 12/14: cumulative change of the predicted action against s

Figs. 10-14 compare the fixed-weight planner with ``lstm-resb`` and ``ppo-mlp`` (the paper's pair), every seed
as its own line; the paper's Figs. 10a/11/12 are DEU_Lengede (ours: DEU_Salzwedel-80_1_T-2, the substitute),
10b/13/14 ZAM_Tjunction-1_119_T-1.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mhhtof.trainer.curves import group_metrics
from mhhtof.trainer.reproduce.results import FIXED_LABEL, EvalRecord, RunRecord
from mhhtof.trainer.reproduce.sweep import FIXED

FIGURE_VARIANTS = ("lstm-resb", "ppo-mlp")
BOX_KEYS = (("avg_cost", "average cost (λ₀·φ)"), ("var_cost", "cost variance"), ("avg_ego_risk", "ego risk"),
            ("avg_obstacle_risk", "obstacle risk"))


def curve_figures(profile: str, runs: Sequence[RunRecord], fixed: EvalRecord | None, val_names: set[str],
                  folder: Path) -> list[Path]:
    """Figs. 7 and 8 of one profile."""
    from mhhtof.trainer.curve_plot import plot_series_panels

    groups: dict[str, list] = {}
    for run in runs:
        if run.curves is not None:
            groups.setdefault(run.spec.variant, []).append(run.curves)
    if not groups:
        return []
    written = []
    for series, number in (("reward", 7), ("length", 8)):
        converged = set()
        for name, group in groups.items():
            per_run, _ = group_metrics(group, series)
            if 2 * sum(m.cs is not None for m in per_run) >= len(per_run):
                converged.add(name)
        level = None
        if fixed is not None:
            ok = [r for r in fixed.rows_of(val_names).rows if r.status == "ok"]
            if ok:
                level = float(np.mean([r.episode_return if series == "reward" else r.clusters for r in ok]))
        written.append(plot_series_panels(groups, series, folder / f"fig{number:02d}_{series}_{profile}.png",
                                          converged, level, FIXED_LABEL))
    return written


def box_figure(profile: str, evals: Sequence[EvalRecord], folder: Path) -> Path | None:
    """Fig. 9 of one profile."""
    from mhhtof.trainer.plots import _pyplot

    groups: dict[str, list[EvalRecord]] = {}
    for rec in evals:
        if rec.profile == profile:
            groups.setdefault(rec.variant, []).append(rec)
    if not groups:
        return None
    names = sorted(groups, key=lambda n: (n != FIXED, n))
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(BOX_KEYS), figsize=(4 * len(BOX_KEYS), 4.2), constrained_layout=True)
    for ax, (key, label) in zip(axes, BOX_KEYS):
        data = []
        for name in names:
            values = [getattr(r, key) for rec in groups[name] for r in rec.report.rows if r.status == "ok"]
            data.append([v for v in values if v is not None and math.isfinite(v)] or [math.nan])
        ax.boxplot(data, showmeans=True)
        ax.set_xticks(range(1, len(names) + 1), ["fixed" if n == FIXED else n for n in names], rotation=30,
                      fontsize=8)
        ax.set_title(label, fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle(f"{profile}: per held-out scenario and seed (box: quartiles, triangle: mean)", fontsize=10)
    path = folder / f"fig09_cost_risk_{profile}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def scenario_figures(scenario_files: Sequence[Path], evals: Sequence[EvalRecord], folder: Path) -> list[Path]:
    """Figs. 10-14 for each vehicle Table 10 scenario that has kept episode logs."""
    from mhhtof.trainer.env import MhhtofEnv
    from mhhtof.trainer.plots import plot_action_panels, plot_driven_paths, plot_profiles

    vehicle = [e for e in evals if e.profile == "vehicle"]
    present = {e.variant for e in vehicle} - {FIXED}
    chosen = [v for v in FIGURE_VARIANTS if v in present] or sorted(present)[:2]
    written = []
    for path in scenario_files:
        name = path.stem
        logs: dict[str, list] = {}
        for variant in (FIXED, *chosen):
            group = [lg for e in vehicle if e.variant == variant for lg in [e.log(name)] if lg is not None]
            if group:
                logs["fixed" if variant == FIXED else variant] = group
        if not logs:
            continue
        written.append(plot_profiles(logs, folder / f"fig11_13_profiles_{name}.png",
                                     f"{name}: speed, acceleration and cumulative cost against s"))
        written.append(plot_action_panels(logs, folder / f"fig12_14_actions_{name}.png",
                                          f"{name}: cumulative change of the predicted action"))
        try:
            env = MhhtofEnv([path], profile="vehicle", split="all")
        except ValueError:
            continue
        try:
            written.append(plot_driven_paths(env.worlds[0], logs, folder / f"fig10_paths_{name}.png"))
        finally:
            env.close()
    return written


__all__ = ["curve_figures", "box_figure", "scenario_figures", "FIGURE_VARIANTS"]
