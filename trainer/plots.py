"""Per-scenario plots of an evaluated episode, like the paper's Figs. 10–14 (matplotlib, Agg backend).

* ``trajectory.png`` — the scenario drawn by commonroad-io's ``MPRenderer`` at the episode's last step, the
  planning problem (start and goal), every 5th chosen trajectory (thin) and the ego's driven path (Fig. 10);
* ``speed_acceleration.png`` — speed and acceleration against the arc length s along the path (Figs. 11a/b,
  13a/b);
* ``cumulative_cost.png`` — cumulative J2 of the chosen trajectories against s (Figs. 11c, 13c);
* ``cumulative_action.png`` — cumulative change of the policy's action, sum_k |a_k - a_{k-1}| per weight and
  in total, against s (Figs. 12, 14). The fixed-weight policy's is flat at zero by construction.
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
    actions = np.asarray(log.action, dtype=np.float64).reshape(-1, 6)
    change = np.abs(np.diff(np.vstack((np.zeros((1, 6)), actions)), axis=0))  # |a_k - a_{k-1}|, a_{-1} = 0
    cumulative = np.cumsum(change, axis=0)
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


def _trajectory(plt, log, world, path: Path, every: int) -> Path:
    from commonroad.visualization.mp_renderer import MPRenderer

    xs, ys = np.asarray(log.x), np.asarray(log.y)
    margin = 25.0
    points = [np.column_stack((xs, ys))]
    if world.goal_center_xy is not None:
        points.append(np.asarray(world.goal_center_xy).reshape(1, 2))
    allp = np.vstack(points)
    lo, hi = allp.min(axis=0) - margin, allp.max(axis=0) + margin
    fig, ax = plt.subplots(figsize=(9, 7))
    renderer = MPRenderer(ax=ax, plot_limits=[float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])])
    params = renderer.draw_params
    params.time_begin = int(log.time_step[-1]) if log.time_step else 0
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


def _profile_of(world):
    from mhhtof.runtime.profiles import get_profile
    return get_profile(world.profile)


def _save(plt, fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


__all__ = ["plot_episode"]
