"""The plots of ``mhhtof run`` (matplotlib: the ``plots`` or ``train`` extra; the base install skips them, one line).

- ``trajectory.png``: the reference path, the lane edges, the goal region, the other road users' recorded tracks
  and the ego's path, with the cue of every cycle whose cue changed drawn where the ego was: an arrow in the
  belt tactor's direction (relative to the ego's heading; a dot for no tactor), coloured by the speed cue, larger
  with the hazard level.
- ``cues.png``: the cue timeline: tactor and intensity, speed cue, hazard and earcons, and the cycle time.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

SPEED_COLOURS = ("tab:green", "tab:blue", "tab:orange", "tab:red")
SPEED_NAMES = ("GO", "KEEP", "SLOW", "STOP")


def write_plots(out: Path, source, cues: np.ndarray, recording) -> str | None:
    """Write both plots into ``out``; returns None, or a one-line note when they were skipped."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return "plots skipped: matplotlib is not installed (pip install 'mhhtof[plots]')"
    from mhhtof.cli.run_job import CUE_COLUMNS

    col = {name: i for i, name in enumerate(CUE_COLUMNS)}
    _trajectory_plot(plt, out / "trajectory.png", source, cues, col, recording)
    _timeline_plot(plt, out / "cues.png", cues, col, recording.name)
    return None


def _trajectory_plot(plt, path: Path, source, cues: np.ndarray, col: dict, rec) -> None:
    fig, ax = plt.subplots(figsize=(9, 7))
    ctx = source.context
    ref = ctx.reference_path
    lane = ctx.lane_corridor
    ax.plot(ref.x, ref.y, color="0.6", lw=1, ls="--", label="reference path")
    for edge in (lane.d_left_m, lane.d_right_m):
        ex = ref.x - edge * np.sin(ref.theta)
        ey = ref.y + edge * np.cos(ref.theta)
        ax.plot(ex, ey, color="0.75", lw=0.8)
    goal = ctx.goal
    for q, verts in enumerate(goal.polygons()):
        ax.fill(verts[:, 0], verts[:, 1], color="tab:green", alpha=0.15, label="goal" if q == 0 else None)
    for cx, cy, r, _ in goal.circles:
        ax.add_patch(plt.Circle((cx, cy), r, color="tab:green", alpha=0.15))
    tracks = ctx.tracks
    for j in range(tracks.states.shape[0]):
        valid = tracks.valid[j]
        xy = tracks.states[j, valid, :2]
        if xy.shape[0]:
            ax.plot(xy[:, 0], xy[:, 1], color="tab:purple", lw=0.7, alpha=0.5,
                    label="other road users" if j == 0 else None)
    track = np.array(source.path_xy)
    ax.plot(track[:, 1], track[:, 2], color="k", lw=1.0, label="ego")
    if cues.shape[0] >= 2:   # the path coloured by the speed cue in force on each stretch
        from matplotlib.collections import LineCollection

        xy = cues[:, [col["x"], col["y"]]]
        speed = np.where(np.isfinite(cues[:, col["speed_cue"]]), cues[:, col["speed_cue"]], 3).astype(int)
        ok = np.all(np.isfinite(xy[:-1]), axis=1) & np.all(np.isfinite(xy[1:]), axis=1)
        segments = np.stack((xy[:-1], xy[1:]), axis=1)[ok]
        colours = [SPEED_COLOURS[min(max(v, 0), 3)] for v in speed[:-1][ok]]
        ax.add_collection(LineCollection(segments, colors=colours, linewidths=3.5, alpha=0.8, zorder=2))
    if cues.shape[0]:
        keys = cues[:, [col["tactor"], col["intensity"], col["speed_cue"], col["hazard"]]]
        changed = np.ones(cues.shape[0], dtype=bool)
        changed[1:] = np.any(keys[1:] != keys[:-1], axis=1)
        for r in cues[changed]:
            x, y, th = r[col["x"]], r[col["y"]], r[col["theta"]]
            if not (math.isfinite(x) and math.isfinite(y)):
                continue
            speed = int(r[col["speed_cue"]]) if math.isfinite(r[col["speed_cue"]]) else 3
            colour = SPEED_COLOURS[min(max(speed, 0), 3)]
            size = 0.25 + 0.15 * (r[col["hazard"]] if math.isfinite(r[col["hazard"]]) else 0)
            tactor = int(r[col["tactor"]]) if math.isfinite(r[col["tactor"]]) else 255
            if tactor == 255 or not math.isfinite(th):
                ax.plot(x, y, "o", color=colour, mec="k", ms=6 + 3 * size, zorder=3)
            else:
                bearing = th + tactor * 2.0 * math.pi / 8.0
                ax.arrow(x, y, size * math.cos(bearing), size * math.sin(bearing), color=colour, ec="k",
                         width=0.02 + 0.01 * r[col["intensity"]], head_width=0.12, length_includes_head=True,
                         zorder=3)
        for i, name in enumerate(SPEED_NAMES):
            ax.plot([], [], color=SPEED_COLOURS[i], lw=3, label=f"cue {name}")
    # the ego's surroundings: its path and the goal, with room around them (the recorded tracks run far beyond)
    box = [track[:, 1:3]]
    outline = goal.outline_points()
    if outline.size:
        box.append(outline)
    pts = np.vstack(box)
    lo, hi = pts.min(axis=0) - 6.0, pts.max(axis=0) + 6.0
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{rec.name}: the ego's path coloured by the speed cue, a marker where a cue changed")
    ax.legend(loc="best", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _timeline_plot(plt, path: Path, cues: np.ndarray, col: dict, name: str) -> None:
    fig, axes = plt.subplots(5, 1, figsize=(10, 8), sharex=True)
    t = cues[:, col["t_s"]] if cues.shape[0] else np.zeros(0)
    if cues.shape[0]:
        tactor = np.where(cues[:, col["tactor"]] == 255, np.nan, cues[:, col["tactor"]])
        axes[0].scatter(t, tactor, s=4 + 8 * np.nan_to_num(cues[:, col["intensity"]]), c="k")
        axes[0].set_ylim(-0.5, 7.5)
        axes[0].set_ylabel("tactor\n(size: intensity)")
        axes[1].step(t, cues[:, col["speed_cue"]], where="post")
        axes[1].set_yticks(range(4), SPEED_NAMES)
        axes[1].set_ylabel("speed cue")
        axes[2].step(t, cues[:, col["hazard"]], where="post", color="tab:red")
        axes[2].set_ylim(-0.2, 3.2)
        axes[2].set_ylabel("hazard")
        earcon = cues[:, col["earcon"]]
        onset = np.zeros(earcon.shape[0], dtype=bool)
        onset[1:] = (earcon[1:] != earcon[:-1]) & (earcon[1:] > 0)
        onset[0] = earcon[0] > 0
        axes[3].vlines(t[onset], 0.0, earcon[onset], color="tab:purple")
        axes[3].plot(t[onset], earcon[onset], "o", color="tab:purple")
        axes[3].set_ylim(0.0, 4.5)
        axes[3].set_ylabel("earcon id")
        axes[4].plot(t, cues[:, col["cycle_ms"]], lw=0.8, label="cycle")
        axes[4].plot(t, cues[:, col["plan_ms"]], lw=0.8, label="plan")
        axes[4].set_ylabel("time [ms]")
        axes[4].legend(fontsize=7)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(f"{name}: cue timeline")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


__all__ = ["write_plots"]
