"""Learning curves like the paper's Figs. 7–8: mean reward and mean episode length over training steps, one
line per variant (the mean over its seeds) with a ±1 std band, each seed's series smoothed as the metrics
read it (trainer/curves.py). Seeds whose evaluation steps differ are interpolated onto the union of the
steps, each only within its own range, and the line and band are drawn only where every seed has data."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from mhhtof.trainer.curves import SMOOTH_WINDOW, RunCurves, smooth


def mean_band(runs: list[RunCurves], series: str, window: int = SMOOTH_WINDOW
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(steps, mean, std, count) over the runs' smoothed ``series``, on the union of their steps where every run
    with data in ``series`` covers the step: beyond the shortest run's last evaluation the "mean" would be the
    longer runs' alone, and the curve would jump to one seed's level at its end."""
    grid = np.unique(np.concatenate([r.steps for r in runs]))
    stack = np.full((len(runs), grid.size), np.nan)
    with_data = 0
    for i, run in enumerate(runs):
        values = getattr(run, series)
        ok = np.isfinite(values)
        if not ok.any():
            continue
        with_data += 1
        x, y = run.steps[ok], smooth(values[ok], window)
        inside = (grid >= x[0]) & (grid <= x[-1])
        stack[i, inside] = np.interp(grid[inside], x, y)
    count = np.isfinite(stack).sum(axis=0)
    keep = (count == with_data) & (count > 0)
    grid, stack, count = grid[keep], stack[:, keep], count[keep]
    with warnings.catch_warnings():  # the runs without data are NaN rows, left out quietly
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



def plot_series_panels(groups: dict[str, list[RunCurves]], series: str, out_path: Path | str,
                       converged: set[str], reference: float | None = None,
                       reference_label: str = "fixed-weight planner", title: str = "") -> Path:
    """One series ("reward" or "length") in the paper's Figs. 7/8 layout: (a) every group, (b) the groups in
    ``converged``, (c) the others; each group's mean over seeds with the ±1 std band, and ``reference`` (the
    fixed-weight planner's level on the same validation episodes) as a dashed line in every panel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(groups)
    colours = {name: f"C{k % 10}" for k, name in enumerate(names)}
    panels = (("(a) all", names), ("(b) converged", [n for n in names if n in converged]),
              ("(c) not converged", [n for n in names if n not in converged]))
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.5), constrained_layout=True, sharey=True)
    for ax, (label, chosen) in zip(axes, panels):
        for name in chosen:
            runs = groups[name]
            x, mean, std, _ = mean_band(runs, series)
            ax.plot(x, mean, lw=1.6, color=colours[name], label=f"{name}, {len(runs)} seed{'s' if len(runs) > 1 else ''}")
            if len(runs) > 1:
                ax.fill_between(x, mean - std, mean + std, color=colours[name], alpha=0.2, lw=0)
        if reference is not None and np.isfinite(reference):
            ax.axhline(reference, color="black", ls="--", lw=1.0, label=reference_label)
        if not chosen:
            ax.text(0.5, 0.5, "none", transform=ax.transAxes, ha="center", va="center", color="gray")
        ax.set_title(label, fontsize=10)
        ax.set_xlabel("training steps")
        ax.grid(alpha=0.3)
        ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 3))
        ax.legend(fontsize=7)
    axes[0].set_ylabel("mean reward" if series == "reward" else "mean episode length")
    fig.suptitle(title or f"mean {'reward' if series == 'reward' else 'episode length'} on the validation scenarios "
                 f"(smoothed over {SMOOTH_WINDOW} evaluations, mean ± std over seeds)", fontsize=10)
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


__all__ = ["plot_curves", "plot_series_panels", "mean_band"]
