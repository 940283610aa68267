"""Shortest forward paths of bounded curvature (Dubins paths), for the goal-pose reach check (numpy only).

A car that drives forward with curvature |kappa| <= 1 / R covers at least the Dubins distance between two
poses: the shortest of the six words LSL, RSR, LSR, RSL, RLR, LRL (L / R: an arc of radius R turning left /
right, S: a straight). Speed and acceleration limits only lengthen the path, so the Dubins distance is a lower
bound on the path length of every trajectory within the profile's steering limit (kappa_max_per_m, the same
for the comfort and the physical set). ``mhhtof evaluate`` uses it as evidence that a goal pose cannot be
reached in its window (``goal_pose_reach``): when even the shortest such path to every pose of the goal is
longer than the ego can drive before the window closes.

Conventions as in Shkel and Lumelsky (2001): the problem is scaled to R = 1 and rotated so that the goal lies
on the x axis at distance d; alpha, beta are the start and goal headings in that frame. Each word gives its
three segment lengths (t, p, q) in units of R (arcs: the angle turned; the straight: its length), or NaN when
the word does not exist for the pair. Vectorised over goal poses.
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.goal_region import point_in_polygon, polygon_edges

#: The six words, in the order of ``word_lengths``'s rows; each letter's turn direction (+1 left, -1 right, 0
#: straight).
WORDS = ("LSL", "RSR", "LSR", "RSL", "RLR", "LRL")
_TURN = {"L": 1.0, "R": -1.0, "S": 0.0}
_TWO_PI = 2.0 * math.pi
#: Grid points per goal state at most (``goal_pose_reach``'s position step grows for a large region).
MAX_POSITION_SAMPLES = 4000
#: Rounding tolerance of the words' square roots and angles (in units of R).
_EPS = 1e-9
#: Below this squared straight length LSL / RSR are one arc: the straight's direction atan2(~0, ~0) is noise and
#: could add a full circle to the turns.
_EPS_P2 = 1e-12
#: Poses evaluated at once (memory: a few arrays of this many float64).
_CHUNK = 200_000
#: The best coarse samples around which ``goal_pose_reach`` samples again, finer.
_REFINE_BEST = 50


def _mod2pi(a: np.ndarray) -> np.ndarray:
    """a in [0, 2 pi), rounding within _EPS below 2 pi gives 0: a turn that is zero but for rounding must not
    become a full circle (that would overstate the distance, and the reach check relies on it as a bound)."""
    r = np.mod(a, _TWO_PI)
    return np.where(r > _TWO_PI - _EPS, 0.0, r)


def word_segments(x0: float, y0: float, th0: float, x1: np.ndarray, y1: np.ndarray, th1: np.ndarray,
                  radius: float) -> np.ndarray:
    """(6, 3, n) segment lengths (t, p, q) in units of ``radius`` of each word (WORDS) from the start pose (x0,
    y0 [m], th0 [rad]) to the n goal poses (x1, y1, th1); NaN where a word does not exist."""
    if not (radius > 0.0 and math.isfinite(radius)):
        raise ValueError(f"radius must be > 0 and finite, got {radius!r}")
    x1, y1, th1 = (np.atleast_1d(np.asarray(v, dtype=np.float64)) for v in (x1, y1, th1))
    dx, dy = x1 - x0, y1 - y0
    d = np.hypot(dx, dy) / radius
    theta = np.where(d > 0.0, np.arctan2(dy, dx), 0.0)
    a = _mod2pi(th0 - theta)
    b = _mod2pi(th1 - theta)
    sa, sb, ca, cb = np.sin(a), np.sin(b), np.cos(a), np.cos(b)
    cab = np.cos(a - b)
    out = np.full((6, 3) + d.shape, np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        # LSL
        p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sa - sb)
        tmp = np.where(p2 < _EPS_P2, a, np.arctan2(cb - ca, d + sa - sb))   # no straight: one arc (t = 0)
        ok = p2 >= -_EPS
        out[0] = np.where(ok, [_mod2pi(-a + tmp), np.sqrt(np.maximum(p2, 0.0)), _mod2pi(b - tmp)], np.nan)
        # RSR
        p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sb - sa)
        tmp = np.where(p2 < _EPS_P2, a, np.arctan2(ca - cb, d - sa + sb))
        ok = p2 >= -_EPS
        out[1] = np.where(ok, [_mod2pi(a - tmp), np.sqrt(np.maximum(p2, 0.0)), _mod2pi(-b + tmp)], np.nan)
        # LSR
        p2 = -2.0 + d * d + 2.0 * cab + 2.0 * d * (sa + sb)
        p = np.sqrt(np.maximum(p2, 0.0))
        tmp = np.arctan2(-ca - cb, d + sa + sb) - np.arctan2(-2.0, p)
        ok = p2 >= -_EPS
        out[2] = np.where(ok, [_mod2pi(-a + tmp), p, _mod2pi(-b + tmp)], np.nan)
        # RSL
        p2 = -2.0 + d * d + 2.0 * cab - 2.0 * d * (sa + sb)
        p = np.sqrt(np.maximum(p2, 0.0))
        tmp = np.arctan2(ca + cb, d - sa - sb) - np.arctan2(2.0, p)
        ok = p2 >= -_EPS
        out[3] = np.where(ok, [_mod2pi(a - tmp), p, _mod2pi(b - tmp)], np.nan)
        # RLR
        c = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sa - sb)) / 8.0
        ok = np.abs(c) <= 1.0
        p = _mod2pi(_TWO_PI - np.arccos(np.clip(c, -1.0, 1.0)))
        t = _mod2pi(a - np.arctan2(ca - cb, d - sa + sb) + 0.5 * p)
        out[4] = np.where(ok, [t, p, _mod2pi(a - b - t + p)], np.nan)
        # LRL
        c = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sb - sa)) / 8.0
        ok = np.abs(c) <= 1.0
        p = _mod2pi(_TWO_PI - np.arccos(np.clip(c, -1.0, 1.0)))
        t = _mod2pi(-a - np.arctan2(ca - cb, d + sa - sb) + 0.5 * p)
        out[5] = np.where(ok, [t, p, _mod2pi(b - a - t + p)], np.nan)
    return out


def shortest_lengths(x0: float, y0: float, th0: float, x1, y1, th1, radius: float) -> np.ndarray:
    """(n,) the Dubins distance [m] from the start pose to each goal pose at turning radius ``radius`` [m]."""
    seg = word_segments(x0, y0, th0, x1, y1, th1, radius)
    return np.nanmin(seg.sum(axis=1), axis=0) * radius


def follow(x0: float, y0: float, th0: float, word: str, segments, radius: float) -> tuple[float, float, float]:
    """The end pose (x, y [m], theta [rad]) of driving ``word`` (e.g. "LSR") with its segment lengths (t, p, q)
    in units of ``radius`` from (x0, y0, th0): the closed-form arcs and straight (what the tests check the
    words against)."""
    x, y, th = float(x0), float(y0), float(th0)
    for letter, length in zip(word, segments):
        k = _TURN[letter]
        u = float(length) * radius
        if k == 0.0:
            x += u * math.cos(th)
            y += u * math.sin(th)
        else:
            dth = k * float(length)
            x += radius * k * (math.sin(th + dth) - math.sin(th))
            y += radius * k * (math.cos(th) - math.cos(th + dth))
            th += dth
    return x, y, math.remainder(th, _TWO_PI)


def _lengths_chunked(x0: float, y0: float, th0: float, px: np.ndarray, py: np.ndarray, ph: np.ndarray,
                     radius: float) -> np.ndarray:
    """``shortest_lengths`` over many poses, _CHUNK at a time."""
    out = np.empty(px.shape[0])
    for i in range(0, px.shape[0], _CHUNK):
        out[i:i + _CHUNK] = shortest_lengths(x0, y0, th0, px[i:i + _CHUNK], py[i:i + _CHUNK], ph[i:i + _CHUNK],
                                             radius)
    return out


def farthest_drive_m(horizon_s: float, v0_mps: float, v_max_mps: float, a_max_mps2: float) -> float:
    """The longest distance [m] driven in ``horizon_s`` from v0 accelerating at a_max up to v_max (an ego
    already faster than v_max keeps its speed); 0 for a horizon <= 0."""
    if not horizon_s > 0.0:
        return 0.0
    v0 = max(float(v0_mps), 0.0)
    if v0 >= v_max_mps or a_max_mps2 <= 0.0:
        return v0 * horizon_s
    t_acc = (v_max_mps - v0) / a_max_mps2
    if horizon_s <= t_acc:
        return v0 * horizon_s + 0.5 * a_max_mps2 * horizon_s * horizon_s
    return v0 * t_acc + 0.5 * a_max_mps2 * t_acc * t_acc + v_max_mps * (horizon_s - t_acc)


def _points_in(vertices: np.ndarray, step_m: float) -> np.ndarray:
    """(m, 2) sample points of a polygon: a grid of spacing step_m over its bounding box (the points inside, by
    the goal check's own ``goal_region.point_in_polygon``) plus points every step_m along its edges."""
    v = np.asarray(vertices, dtype=np.float64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    gx = np.arange(lo[0], hi[0] + 0.5 * step_m, step_m)
    gy = np.arange(lo[1], hi[1] + 0.5 * step_m, step_m)
    px, py = (a.ravel() for a in np.meshgrid(gx, gy))
    prepared = polygon_edges(v)
    inside = np.fromiter((point_in_polygon(x, y, prepared) for x, y in zip(px.tolist(), py.tolist())), bool,
                         px.shape[0])
    edges = [np.linspace(p, q, max(int(np.ceil(np.hypot(*(q - p)) / step_m)), 1), endpoint=False)
             for p, q in zip(v, np.roll(v, -1, axis=0))]
    return np.vstack([np.column_stack((px[inside], py[inside]))] + edges)


def goal_pose_reach(goal, x0: float, y0: float, th0: float, v0: float, t0_s: float, dt_s: float,
                    kappa_max_per_m: float, v_max_mps: float, a_max_mps2: float, step_m: float = 0.05,
                    step_rad: float = 0.01) -> tuple[float, float] | None:
    """(the shortest forward path [m] of curvature <= kappa_max from the start pose to a pose of the goal, the
    farthest [m] the ego can drive from t0 by the end of that pose's window), for the goal state that comes
    closest to being reachable (the smallest shortfall); None unless every goal state has a position and an
    orientation interval (a goal pose: ``runtime/goal_region.GoalRegion``).

    The goal's poses are sampled: positions every ``step_m`` (coarser where a state's shapes would give more than
    MAX_POSITION_SAMPLES grid points) over each shape (polygons and circles) and along its outline, headings
    every ``step_rad`` over the interval (its ends included; an interval of a full turn or more is no pose
    constraint: None), then again around the _REFINE_BEST best samples, a fifth of the steps apart. The path is
    longer than the drive when no trajectory within the steering limit and the comfort (or given) speed and acceleration
    reaches the pose in time: the goal is out of reach (``mhhtof evaluate``'s ``out_of_reach`` = "pose").
    Sampling can miss a shorter path between samples by a little, so callers keep a margin."""
    if goal is None or not goal.has_position or not kappa_max_per_m > 0.0:
        return None
    radius = 1.0 / kappa_max_per_m
    best: tuple[float, float] | None = None
    for state in range(goal.n_states):
        lo, hi = goal.orientation_rad[state]
        if math.isnan(lo) or not goal.state_has_position(state):
            return None
        if hi - lo >= _TWO_PI - 1e-9:
            return None                      # every heading: no pose constraint
        polys = goal.polygons(state)
        area = sum(float(np.prod(v.max(axis=0) - v.min(axis=0))) for v in polys) + sum(
            4.0 * r * r for _, _, r, gi in goal.circles if int(gi) == state)
        step = max(step_m, math.sqrt(area / MAX_POSITION_SAMPLES))   # a large region: a coarser grid
        shapes = [_points_in(poly, step) for poly in polys]
        for cx, cy, r, gi in goal.circles:
            if int(gi) == state:
                ring = np.linspace(0.0, _TWO_PI, max(int(_TWO_PI * r / step), 8), endpoint=False)
                square = np.array([[cx - r, cy - r], [cx + r, cy - r], [cx + r, cy + r], [cx - r, cy + r]])
                pts = _points_in(square, step)
                pts = pts[np.hypot(pts[:, 0] - cx, pts[:, 1] - cy) <= r]
                shapes.append(np.vstack((pts, np.column_stack((cx + r * np.cos(ring), cy + r * np.sin(ring))))))
        points = np.vstack(shapes)
        span = float(hi - lo) % _TWO_PI      # lo > hi wraps round (only adds poses: the safe direction)
        headings = lo + np.linspace(0.0, span, max(int(np.ceil(span / step_rad)), 1) + 1)
        px = np.repeat(points[:, 0], headings.shape[0])
        py = np.repeat(points[:, 1], headings.shape[0])
        ph = np.tile(headings, points.shape[0])
        lengths = _lengths_chunked(x0, y0, th0, px, py, ph, radius)
        # the distance is not smooth in the pose: sample again around the best samples, a fifth of the steps apart
        # over one step each way (points just outside the region and headings just outside the interval only add
        # poses, so this can only lower the minimum)
        best_i = np.argsort(lengths)[:_REFINE_BEST]
        off = np.linspace(-step, step, 11)
        dh = np.linspace(-step_rad, step_rad, 5)
        ox, oy, oh = (a.ravel() for a in np.meshgrid(off, off, dh, indexing="ij"))
        rx = (px[best_i][:, None] + ox[None, :]).ravel()
        ry = (py[best_i][:, None] + oy[None, :]).ravel()
        rh = (ph[best_i][:, None] + oh[None, :]).ravel()
        length = float(min(lengths.min(), _lengths_chunked(x0, y0, th0, rx, ry, rh, radius).min()))
        drive = farthest_drive_m(float(goal.time_steps[state, 1]) * dt_s - t0_s, v0, v_max_mps, a_max_mps2)
        if best is None or length - drive < best[0] - best[1]:
            best = (length, drive)
    return best


__all__ = ["WORDS", "word_segments", "shortest_lengths", "follow", "farthest_drive_m", "goal_pose_reach"]
