"""Shaping the scenario adapter's reference path within the lanes (trainer side; SPEC §2, §9).

Two steps of ``mhhtof.trainer.scenario_adapter`` (see its module docstring for the measured effect on the
real files), both as lateral shifts of the lane-centre path solved by ``route_geometry``:

* ``limit_path_curvature``: |kappa| <= KAPPA_BOUND_FRACTION * kappa_max where the lanes leave room
  (``route_geometry.limit_curvature``), so a vehicle can follow junction bends its lane centre lines turn
  too sharply for.
* ``fit_goal_pose``: a path that crosses a goal region with a heading the goal accepts, where the centre
  line does not (``route_geometry.fit_pose``).

Both keep the ego's half width plus PATH_EDGE_CLEARANCE_M from the lane edges and check their result on
the final ``ReferencePath`` (``from_points`` resamples and smooths once more).
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.profiles import EgoProfile
from mhhtof.runtime.world_model import ReferencePath
from mhhtof.trainer import route_geometry as rg

#: The reference path's |kappa| is kept below this share of the profile's kappa_max where the lanes allow it
#: (``limit_path_curvature``): a candidate at an offset inside a bend curves sharper than the path.
KAPPA_BOUND_FRACTION = 0.9
#: Room a shifted path leaves between the ego's side and the lane edge [m]: the environment's corridor
#: margin (0.25 m) plus room for the body's corners in a bend and for the candidates' offsets. With 0.35 m
#: the cut bend of ESP_Vigo-63_4 left no feasible candidate; 0.6 m keeps its goal.
PATH_EDGE_CLEARANCE_M = 0.6
#: A path bent to reach a goal pose (``fit_goal_pose``) stays put farther than this behind the ego [m].
START_POSE_BACK_M = 5.0


def limit_path_curvature(ref: ReferencePath, points: np.ndarray, offsets, prof: EgoProfile, ds_m: float,
                          start_xy: tuple[float, float] | None = None, max_passes: int = 4):
    """(reference path, its points, max |kappa| before or None when unchanged): the path with
    |kappa| <= KAPPA_BOUND_FRACTION * kappa_max where the lanes leave room (``route_geometry.limit_curvature``).

    Lane centre lines turn sharper than a car can at some junctions (USA_Peach-2_1: 0.31 1/m against the
    vehicle's 0.2 1/m), and then no candidate through the bend is feasible. ``offsets(ref)`` gives the lane
    edges (d_left (n,), d_right (n,)) [m] around a path; the ego keeps its half width plus
    PATH_EDGE_CLEARANCE_M from them. The shift is linearised (moving to the inside of a bend tightens it by
    1 / (1 - kappa q)), so it is applied in passes, each one re-linearised about the path from the last and
    checked after ``ReferencePath.from_points`` (which resamples and smooths); the best pass is kept. The
    path up to the projection of ``start_xy`` (the ego's start) does not move, so the ego starts on it.
    """
    bound = KAPPA_BOUND_FRACTION * prof.kappa_max_per_m
    k0 = float(np.max(np.abs(ref.kappa)))
    if k0 <= bound:
        return ref, points, None
    keep = prof.half_width_m + PATH_EDGE_CLEARANCE_M
    best = (k0, ref, points)
    current = ref
    for _ in range(max_passes):
        d_left, d_right = offsets(current)
        pinned = None
        if start_xy is not None:
            pinned = current.s <= current.project(*start_xy)[0] + 0.5 * current.ds_m
        q = rg.limit_curvature(current.x, current.y, current.theta, current.kappa, d_right + keep,
                               d_left - keep, bound, current.ds_m, pinned=pinned)
        if not np.any(q):
            break
        new_points = np.column_stack((current.x - q * np.sin(current.theta), current.y + q * np.cos(current.theta)))
        try:
            new_ref = ReferencePath.from_points(new_points, ds_m=ds_m)
        except ValueError:  # a shifted path that overlaps itself: keep the last good one
            break
        k = float(np.max(np.abs(new_ref.kappa)))
        if k >= best[0] - 1e-3:  # the lanes leave no more room
            break
        best = (k, new_ref, new_points)
        current = new_ref
        if k <= bound:
            break
    if best[1] is ref:
        return ref, points, None
    return best[1], best[2], k0


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def fit_goal_pose(ref: ReferencePath, points: np.ndarray, offsets, prof: EgoProfile, ds_m: float,
                  start_xy: tuple[float, float, float], region, center: np.ndarray,
                  orientation: tuple[float, float], kappa_limit: float):
    """(reference path, its points, fitted?): the path bent to cross the goal ``region`` (a commonroad
    shape with centre ``center`` (2,)) with a heading in ``orientation`` (lo, hi) [rad].

    A goal with a position and an orientation interval is reachable along the path only if the path runs
    through the region with its heading inside the interval somewhere. When it does not (USA_Lanker-1_8: the
    recorded car cut a left turn; the goal rectangle lies 1.45 m inside the lane centre line and asks for
    1.915-2.089 rad where the centre line heads 1.82 rad), ``route_geometry.fit_pose`` shifts the path
    within the lanes (the ego's half width plus PATH_EDGE_CLEARANCE_M from the edges) to pass the region's
    centre (clipped to that room) heading at the interval's middle, starting from the ego's pose
    ``start_xy`` (x, y, heading); the result is kept only if it then does cross the region with an accepted heading and its
    curvature stays within ``kappa_limit``.
    """
    lo_th, hi_th = orientation
    if not hi_th - lo_th < 2.0 * math.pi - 1e-6:
        return ref, points, False
    mid = 0.5 * (lo_th + hi_th)
    half = 0.5 * (hi_th - lo_th)

    def accepted(path: ReferencePath) -> bool:
        for i in range(path.s.size):
            if abs(_wrap(float(path.theta[i]) - mid)) <= half and region.contains_point(
                    np.array([path.x[i], path.y[i]])):
                return True
        return False

    if accepted(ref):
        return ref, points, False
    s_g, d_g = ref.project(float(center[0]), float(center[1]))
    # Aim at a quarter into the region along the path, not its centre: the goal's time window is often
    # short (1.1-1.5 s on USA_Lanker-1_8) and the ego should hold an accepted heading over most of it.
    verts = np.asarray(getattr(region, "vertices", [center]), dtype=np.float64).reshape(-1, 2)
    s_in = min(float(ref.project(float(v[0]), float(v[1]))[0]) for v in verts)
    index = int(round((s_in + 0.5 * max(s_g - s_in, 0.0)) / ref.ds_m))
    if not 1 <= index <= ref.s.size - 2:
        return ref, points, False
    d_left, d_right = offsets(ref)
    keep = prof.half_width_m + PATH_EDGE_CLEARANCE_M
    q_min, q_max = d_right + keep, d_left - keep
    target = float(np.clip(d_g, min(q_min[index], 0.0), max(q_max[index], 0.0)))
    # The path runs from the ego's start pose (where it is, heading as it heads) to the goal pose; the path
    # more than START_POSE_BACK_M behind the ego's start stays put.
    s_e, d_e = ref.project(*start_xy[:2])
    i_e = int(round(s_e / ref.ds_m))
    pinned = ref.s <= s_e - START_POSE_BACK_M
    poses = [(index, target, _wrap(mid - float(ref.theta[index])))]
    if 1 <= i_e < index - 2:
        poses.insert(0, (i_e, float(d_e), _wrap(start_xy[2] - float(ref.theta[i_e]))))
    q = rg.fit_pose(ref.x, ref.y, ref.theta, q_min, q_max, ref.ds_m, poses, pinned=pinned)
    if not np.any(np.abs(q) > 1e-6):
        return ref, points, False
    new_points = np.column_stack((ref.x - q * np.sin(ref.theta), ref.y + q * np.cos(ref.theta)))
    try:
        new_ref = ReferencePath.from_points(new_points, ds_m=ds_m)
    except ValueError:
        return ref, points, False
    if not accepted(new_ref) or float(np.max(np.abs(new_ref.kappa))) > kappa_limit + 1e-6:
        return ref, points, False
    return new_ref, new_points, True


__all__ = ["KAPPA_BOUND_FRACTION", "PATH_EDGE_CLEARANCE_M", "START_POSE_BACK_M", "fit_goal_pose",
           "limit_path_curvature"]
