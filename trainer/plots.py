"""Per-scenario plots of an evaluated episode, like the paper's Figs. 10–14 (matplotlib, Agg backend).

* ``trajectory.png`` — the scenario drawn by commonroad-io's ``MPRenderer`` at the episode's last step, the
  planning problem (start and goal), every 5th chosen trajectory (thin) and the ego's driven path (Fig. 10);
* ``speed_acceleration.png`` — speed and acceleration against the arc length s along the path (Figs. 11a/b,
  13a/b);
* ``cumulative_cost.png`` — cumulative J2 of the chosen trajectories against s (Figs. 11c, 13c);
* ``cumulative_action.png`` — cumulative change of the policy's action, sum_k |a_k - a_{k-1}| per weight and
  in total, against s (Figs. 12, 14). The fixed-weight policy's is flat at zero by construction.

Several policies on one scenario (the reproduction report, issue 12): ``plot_driven_paths`` (Fig. 10),
``plot_profiles`` (speed, acceleration and cumulative cost, Figs. 11/13), ``plot_action_panels`` (Figs. 12/14).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

WEIGHT_LABELS = ("AE", "JM", "VO", "OPP", "RFP", "SC")


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_episode(log, world, out_dir: Path, trajectory_every: int = 5) -> list[Path]:
    """Write the four figures for ``log`` (an EpisodeLog) on ``world`` (its ScenarioWorld) into ``out_dir``."""
    plt = _pyplot()
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [_trajectory(plt, log, world, out_dir / "trajectory.png", trajectory_every)]
    s = np.asarray(log.s)
    s_cycles = s[1:]  # a cycle's values belong to the state it led to
    title = f"{log.name} — {log.reason or 'running'}"

    fig, (ax_v, ax_a) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    ax_v.plot(s, log.v, color="tab:blue")
    ax_v.set_ylabel("speed [m/s]")
    ax_a.plot(s, log.a, color="tab:red")
    ax_a.set_ylabel("acceleration [m/s²]")
    ax_a.set_xlabel("s along the reference path [m]")
    for ax in (ax_v, ax_a):
        ax.grid(alpha=0.3)
    ax_v.set_title(title)
    written.append(_save(plt, fig, out_dir / "speed_acceleration.png"))

    fig, ax = plt.subplots(figsize=(7, 3.5))
    j2 = np.nan_to_num(np.asarray(log.j2, dtype=np.float64), nan=0.0, posinf=0.0)
    ax.plot(s_cycles, np.cumsum(j2), color="tab:purple")
    ax.set_xlabel("s along the reference path [m]")
    ax.set_ylabel("cumulative weighted cost ΣJ2")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    written.append(_save(plt, fig, out_dir / "cumulative_cost.png"))

    fig, ax = plt.subplots(figsize=(7, 3.5))
    cumulative = cumulative_action(log.action)
    for k in range(6):
        ax.plot(s_cycles, cumulative[:, k], lw=1.0, label=WEIGHT_LABELS[k])
    ax.plot(s_cycles, cumulative.sum(axis=1), color="black", lw=1.8, label="total")
    ax.set_xlabel("s along the reference path [m]")
    ax.set_ylabel("cumulative Σ|Δa|")
    ax.set_title(title)
    ax.legend(ncol=4, fontsize=7)
    ax.grid(alpha=0.3)
    written.append(_save(plt, fig, out_dir / "cumulative_action.png"))
    return written


def cumulative_action(actions) -> np.ndarray:
    """(n, 6) cumulative change of the action, sum_k |a_k - a_{k-1}| with a_{-1} = 0 (Figs. 12, 14)."""
    a = np.asarray(actions, dtype=np.float64).reshape(-1, 6)
    return np.cumsum(np.abs(np.diff(np.vstack((np.zeros((1, 6)), a)), axis=0)), axis=0)


def _scenario_axes(plt, world, paths_xy, time_step: int):
    """A figure with ``world`` drawn by commonroad-io's MPRenderer at ``time_step``, framed around the
    (n, 2) arrays of ``paths_xy`` and the goal with a 25 m margin."""
    from commonroad.visualization.mp_renderer import MPRenderer

    margin = 25.0
    points = [np.asarray(p).reshape(-1, 2) for p in paths_xy]
    if world.goal_center_xy is not None:
        points.append(np.asarray(world.goal_center_xy).reshape(1, 2))
    allp = np.vstack(points)
    lo, hi = allp.min(axis=0) - margin, allp.max(axis=0) + margin
    fig, ax = plt.subplots(figsize=(9, 7))
    renderer = MPRenderer(ax=ax, plot_limits=[float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])])
    params = renderer.draw_params
    params.time_begin = int(time_step)
    # Traffic lights and signs are drawn with text boxes that fail under current matplotlib (commonroad-io
    # 2024.3 traffic_sign.get_bbox); they carry nothing these plots need.
    for group in (params, params.lanelet_network):
        group.traffic_light.draw_traffic_lights = False
        group.traffic_sign.draw_traffic_signs = False
    with warnings.catch_warnings():
        # "Plotting signal states only implemented for obstacle_shapes Rectangle." once per obstacle
        warnings.simplefilter("ignore", UserWarning)
        world.scenario.draw(renderer)
        world.planning_problem.draw(renderer)
        renderer.render()
    return fig, ax


def _trajectory(plt, log, world, path: Path, every: int) -> Path:
    xs, ys = np.asarray(log.x), np.asarray(log.y)
    fig, ax = _scenario_axes(plt, world, [np.column_stack((xs, ys))], log.time_step[-1] if log.time_step else 0)
    for k, xy in enumerate(log.chosen_xy):
        if k % every == 0:
            ax.plot(xy[:, 0], xy[:, 1], color="tab:red", lw=0.7, alpha=0.5, zorder=60)
    ax.plot(xs, ys, color="tab:green", lw=2.0, zorder=61, label="ego (driven)")
    ax.plot(xs[:1], ys[:1], "o", color="tab:green", zorder=62)
    if log.theta:  # the ego's footprint where the episode ended
        from matplotlib.patches import Circle, Polygon
        prof = _profile_of(world)
        if prof.disc:
            ax.add_patch(Circle((xs[-1], ys[-1]), prof.circle_radius_m, color="tab:green", zorder=63))
        else:
            c, s_ = np.cos(log.theta[-1]), np.sin(log.theta[-1])
            hl, hw = prof.half_length_m, prof.half_width_m
            corners = [(xs[-1] + c * u - s_ * v, ys[-1] + s_ * u + c * v)
                       for u, v in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))]
            ax.add_patch(Polygon(corners, closed=True, color="tab:green", zorder=63))
    if log.chosen_xy:
        ax.plot([], [], color="tab:red", lw=0.8, label=f"chosen trajectories (every {every}th)")
    ax.legend(loc="upper right", fontsize=8).set_zorder(100)
    ax.set_title(f"{log.name}: step {log.time_step[-1] if log.time_step else 0}, {log.reason}")
    return _save(plt, fig, path)


def _policy_style(k: int) -> dict:
    """Line style of the k-th policy of a comparison: the first (the reference, e.g. the fixed-weight planner)
    black, dashed and on top, the others in the colour cycle."""
    if k == 0:
        return {"color": "black", "ls": "--", "zorder": 90}
    return {"color": f"C{(k - 1) % 10}", "ls": "-", "zorder": 61 + k}


def plot_driven_paths(world, logs: dict[str, list], path: Path) -> Path:
    """The paths driven by several policies on one scenario (Fig. 10): ``logs`` maps a label to its episode
    logs (one per seed), drawn in one colour per label over the scenario at its first step (the first label
    black and dashed, on top)."""
    plt = _pyplot()
    every = [np.column_stack((np.asarray(lg.x), np.asarray(lg.y))) for group in logs.values() for lg in group]
    fig, ax = _scenario_axes(plt, world, every or [np.zeros((1, 2))], 0)
    for k, (label, group) in enumerate(logs.items()):
        style = _policy_style(k)
        for j, lg in enumerate(group):
            ax.plot(lg.x, lg.y, lw=1.8, alpha=0.85, label=f"{label} ({len(group)})" if j == 0 else None, **style)
            ax.plot(lg.x[-1:], lg.y[-1:], "o", color=style["color"], ms=4, zorder=style["zorder"])
    ax.legend(loc="upper right", fontsize=8).set_zorder(100)
    ax.set_title(f"{world.name}: driven paths (the number of episodes per policy in brackets)")
    return _save(plt, fig, path)


def plot_profiles(logs: dict[str, list], path: Path, title: str = "") -> Path:
    """Speed, acceleration and the cumulative weighted cost ΣJ2 against s for several policies on one scenario
    (Figs. 11, 13): one colour per label (the first black and dashed, on top), one line per episode."""
    plt = _pyplot()
    fig, (ax_v, ax_a, ax_c) = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for k, (label, group) in enumerate(logs.items()):
        for j, lg in enumerate(group):
            style = dict(lw=1.3, alpha=0.85, label=label if j == 0 else None, **_policy_style(k))
            s = np.asarray(lg.s)
            ax_v.plot(s, lg.v, **style)
            ax_a.plot(s, lg.a, **style)
            j2 = np.nan_to_num(np.asarray(lg.j2, dtype=np.float64), nan=0.0, posinf=0.0)
            ax_c.plot(s[1:], np.cumsum(j2), **style)
    ax_v.set_ylabel("speed [m/s]")
    ax_a.set_ylabel("acceleration [m/s²]")
    ax_c.set_ylabel("cumulative weighted cost ΣJ2")
    ax_c.set_xlabel("s along the reference path [m]")
    for ax in (ax_v, ax_a, ax_c):
        ax.grid(alpha=0.3)
    ax_v.legend(fontsize=8)
    ax_v.set_title(title)
    return _save(plt, fig, path)


def plot_action_panels(logs: dict[str, list], path: Path, title: str = "") -> Path:
    """The cumulative change of the predicted action against s, one panel per label, the total of each episode
    (Figs. 12, 14); the fixed-weight planner's stays at zero."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, max(len(logs), 1), figsize=(5 * max(len(logs), 1), 3.8), squeeze=False,
                             sharey=True)
    for ax, (label, group) in zip(axes[0], logs.items()):
        for lg in group:
            if lg.action:
                ax.plot(np.asarray(lg.s)[1:], cumulative_action(lg.action).sum(axis=1), lw=1.3)
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("s along the reference path [m]")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("cumulative Σ|Δa| (all six weights)")
    fig.suptitle(title, fontsize=10)
    return _save(plt, fig, path)


def _profile_of(world):
    from mhhtof.runtime.profiles import get_profile
    return get_profile(world.profile)


def _save(plt, fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


__all__ = ["plot_episode", "plot_driven_paths", "plot_profiles", "plot_action_panels", "cumulative_action"]
