"""Learning curves like the paper's Figs. 7–8: mean reward and mean episode length over training steps, one
line per variant (the mean over its seeds) with a ±1 std band, each seed's series smoothed as the metrics
read it (trainer/curves.py). Seeds whose evaluation steps differ are interpolated onto the union of the
steps, each only within its own range."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from mhhtof.trainer.curves import SMOOTH_WINDOW, RunCurves, smooth


def mean_band(runs: list[RunCurves], series: str, window: int = SMOOTH_WINDOW
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(steps, mean, std, count) over the runs' smoothed ``series`` on the union of their steps."""
    grid = np.unique(np.concatenate([r.steps for r in runs]))
    stack = np.full((len(runs), grid.size), np.nan)
    for i, run in enumerate(runs):
        values = getattr(run, series)
        ok = np.isfinite(values)
        if not ok.any():
            continue
        x, y = run.steps[ok], smooth(values[ok], window)
        inside = (grid >= x[0]) & (grid <= x[-1])
        stack[i, inside] = np.interp(grid[inside], x, y)
    count = np.isfinite(stack).sum(axis=0)
    with warnings.catch_warnings():  # an all-NaN column (no run covers the step) is NaN, quietly
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(stack, axis=0)
        std = np.nanstd(stack, axis=0, ddof=1)  # sample std, as the tables (curves.aggregate)
    std[count < 2] = 0.0
    return grid, mean, std, count


def plot_curves(groups: dict[str, list[RunCurves]], out_path: Path | str, title: str = "") -> Path:
    """Write the two-panel PNG (reward, episode length) to ``out_path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), constrained_layout=True)
    for ax, series, label in ((axes[0], "reward", "mean reward"), (axes[1], "length", "mean episode length")):
        for name, runs in groups.items():
            x, mean, std, count = mean_band(runs, series)
            line, = ax.plot(x, mean, lw=1.6, label=f"{name}, {len(runs)} seed{'s' if len(runs) > 1 else ''}")
            if len(runs) > 1:
                ax.fill_between(x, mean - std, mean + std, color=line.get_color(), alpha=0.2, lw=0)
        ax.set_xlabel("training steps")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 3))
    axes[0].legend(fontsize=8)
    fig.suptitle(title or f"learning curves (validation, deterministic; smoothed over {SMOOTH_WINDOW} evaluations,"
                 " mean ± std over seeds)", fontsize=10)
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


__all__ = ["plot_curves", "mean_band"]
