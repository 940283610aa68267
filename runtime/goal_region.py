"""A CommonRoad goal as plain arrays, and its goal checks (numpy only; the device and the trainer share it).

A planning problem's goal is a list of goal states; each has a time-step interval and optionally a position
(rectangles, polygons, circles, or a group of them), a velocity interval and an orientation interval. The
trainer turns commonroad-io's ``GoalRegion`` into a :class:`GoalRegion` ONCE
(``mhhtof.trainer.goal_parser.parse_goal``); the scenario adapter, the termination checks, the environment,
the recording and the runtime loop all read this one description.

Goal check. :meth:`GoalRegion.reached` mirrors commonroad-io's ``GoalRegion.is_reached``: the goal is reached
when, for ANY of its goal states, the time step lies in the state's interval and the position (if the state
has one), velocity and orientation (wrapped like commonroad's ``AngleInterval``) do too. Time intervals are
whole steps (CommonRoad files hold integers; the parser widens a fractional bound to the enclosing step, so
there the check is the wider one). Rectangles and polygons are stored as polygons (exact: their vertices),
circles as centre and radius (exact); a point on a polygon's edge counts as inside (commonroad's shapely
``intersects``).

Derived values (each computed the one way the trainer computed it before issue 11):

* ``time_window``: (min start, max end) over the goal states [scenario steps];
* ``center_xy``: the centre of the first goal state with a position (commonroad's ``shape.center``, the mean of
  the centres for a group), NaN without a position;
* ``velocity_interval``: the velocity interval of the first goal state that has one, or None;
* ``bounding_circles``: one circle around each goal state's region (None when a state has no position), a
  cheap prefilter in front of the exact check;
* ``outline_points``: the polygons' vertices and 32 points on each circle, what the goal's stretch of the
  reference path is measured from (``planning_context.goal_span_on_path``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np

_TWO_PI = 2.0 * math.pi
#: Points per circle in ``GoalRegion.outline_points``.
CIRCLE_OUTLINE_POINTS = 32


class PolygonEdges(NamedTuple):
    """A polygon's edges prepared for ``point_in_polygon`` (each (V,); edge k runs from vertex k to k + 1)."""

    px: np.ndarray
    py: np.ndarray
    qx: np.ndarray
    qy: np.ndarray
    ex: np.ndarray
    """qx - px."""
    ey: np.ndarray
    """qy - py."""
    tol: np.ndarray
    """The on-edge tolerance 1e-9 * max(edge length, 1)."""
    x_lo: np.ndarray
    x_hi: np.ndarray
    y_lo: np.ndarray
    y_hi: np.ndarray
    """The edge's box grown by 1e-9."""


def polygon_edges(vertices: np.ndarray) -> PolygonEdges:
    """The edges of a closed polygon (V, 2) for ``point_in_polygon`` (prepare once, test many points)."""
    px, py = vertices[:, 0], vertices[:, 1]
    qx, qy = np.roll(px, -1), np.roll(py, -1)
    ex, ey = qx - px, qy - py
    return PolygonEdges(px, py, qx, qy, ex, ey, 1e-9 * np.maximum(np.hypot(ex, ey), 1.0),
                        np.minimum(px, qx) - 1e-9, np.maximum(px, qx) + 1e-9, np.minimum(py, qy) - 1e-9,
                        np.maximum(py, qy) + 1e-9)


def point_in_polygon(x: float, y: float, vertices: np.ndarray | PolygonEdges) -> bool:
    """Even-odd test of (x, y) against a closed polygon (V, 2) (or its ``polygon_edges``); points on an edge
    count as inside."""
    e = vertices if isinstance(vertices, PolygonEdges) else polygon_edges(vertices)
    # On an edge: collinear and within the segment's box (commonroad's shapely `intersects` counts it).
    cross = e.ex * (y - e.py) - e.ey * (x - e.px)
    on_edge = (np.abs(cross) <= e.tol) & (e.x_lo <= x) & (x <= e.x_hi) & (e.y_lo <= y) & (y <= e.y_hi)
    if np.any(on_edge):
        return True
    crosses = (e.py > y) != (e.qy > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = e.px + (y - e.py) * e.ex / e.ey
    return bool(np.count_nonzero(crosses & (x < x_at)) % 2 == 1)


def angle_in_interval(value: float, lo: float, hi: float) -> bool:
    """commonroad's AngleInterval.contains: (value - lo) wrapped to [0, 2 pi) lies within hi - lo [rad]."""
    if hi - lo >= _TWO_PI:
        return True
    return float(np.remainder(value - lo, _TWO_PI)) <= hi - lo + 1e-12


def _array(name: str, value, kinds: str, ndim: int) -> np.ndarray:
    if not isinstance(value, np.ndarray):
        raise ValueError(f"GoalRegion.{name} must be a numpy array, got {type(value).__name__}")
    if value.ndim != ndim or (value.dtype.kind not in kinds and value.size > 0):
        raise ValueError(f"GoalRegion.{name} must be {ndim}-D of kind {kinds!r}, got shape {value.shape} "
                         f"dtype {value.dtype}")
    return value


@dataclass(frozen=True, eq=False)
class GoalRegion:
    """A planning problem's goal as arrays (module docstring). G goal states, Q polygons, C circles; SI units.

    Arrays are validated on construction (ValueError naming the field) and made read-only.
    """

    time_steps: np.ndarray
    """(G, 2) int64: each goal state's time-step interval [start, end] (inclusive) [scenario steps]."""
    velocity_mps: np.ndarray
    """(G, 2) float64 velocity interval [m/s] per goal state, NaN where the state has none."""
    orientation_rad: np.ndarray
    """(G, 2) float64 orientation interval [rad] per goal state, NaN where the state has none."""
    polygon_vertices: np.ndarray
    """(P, 2) float64 [m]: the vertices of all goal polygons, one polygon after another (not closed)."""
    polygon_offsets: np.ndarray
    """(Q + 1,) int64: start index of each polygon in ``polygon_vertices`` (last = P)."""
    polygon_state: np.ndarray
    """(Q,) int64: the goal state each polygon belongs to."""
    circles: np.ndarray
    """(C, 4) float64 [x m, y m, radius m, goal state index] of the circular goal regions."""
    center_xy: np.ndarray
    """(2,) float64 [m]: centre of the first goal state with a position (commonroad's ``center``), NaN
    without a position goal."""

    def __post_init__(self) -> None:
        _array("time_steps", self.time_steps, "iu", 2)
        _array("velocity_mps", self.velocity_mps, "f", 2)
        _array("orientation_rad", self.orientation_rad, "f", 2)
        _array("polygon_vertices", self.polygon_vertices, "f", 2)
        _array("polygon_offsets", self.polygon_offsets, "iu", 1)
        _array("polygon_state", self.polygon_state, "iu", 1)
        _array("circles", self.circles, "f", 2)
        _array("center_xy", self.center_xy, "f", 1)
        g = self.time_steps.shape[0]
        if g < 1 or self.time_steps.shape != (g, 2) or np.any(self.time_steps[:, 1] < self.time_steps[:, 0]):
            raise ValueError("GoalRegion.time_steps must be (G >= 1, 2) intervals with end >= start")
        for name in ("velocity_mps", "orientation_rad"):
            if getattr(self, name).shape != (g, 2):
                raise ValueError(f"GoalRegion.{name} must have shape ({g}, 2), got {getattr(self, name).shape}")
        q = self.polygon_state.shape[0]
        offs = self.polygon_offsets
        if offs.shape != (q + 1,) or offs[0] != 0 or offs[-1] != self.polygon_vertices.shape[0] \
                or np.any(np.diff(offs) < 3):
            raise ValueError("GoalRegion.polygon_offsets must start at 0, end at the vertex count and give each "
                             "polygon >= 3 vertices")
        if q and (self.polygon_vertices.shape[1] != 2 or np.any(self.polygon_state < 0)
                  or np.any(self.polygon_state >= g)):
            raise ValueError("GoalRegion.polygon_vertices must be (P, 2) and polygon_state in [0, G)")
        if self.circles.size and (self.circles.shape[1] != 4 or np.any(self.circles[:, 3] < 0)
                                  or np.any(self.circles[:, 3] >= g)
                                  or np.any(self.circles[:, 3] != np.round(self.circles[:, 3]))):
            raise ValueError("GoalRegion.circles must be (C, 4) with a goal state index in [0, G)")
        if not (np.isfinite(self.polygon_vertices).all() and np.isfinite(self.circles).all()):
            # NaN vertices / circles would make the goal silently unreachable (every test False)
            raise ValueError("GoalRegion.polygon_vertices and circles must be finite")
        if self.circles.size and np.any(self.circles[:, 2] <= 0):
            raise ValueError("GoalRegion.circles radii must be > 0")
        if self.center_xy.shape != (2,):
            raise ValueError(f"GoalRegion.center_xy must have shape (2,), got {self.center_xy.shape}")
        if self.has_position != bool(np.isfinite(self.center_xy).all()):
            raise ValueError("GoalRegion.center_xy must be finite exactly when the goal has a position")
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                value.flags.writeable = False
        # per goal state: its polygons' prepared edges and its circles (the checks run every cycle)
        edges = [polygon_edges(poly) for poly in self.polygons()]
        object.__setattr__(self, "_state_shapes", tuple(
            ([edges[q] for q in np.flatnonzero(self.polygon_state == gi)],
             self.circles[self.circles[:, 3] == gi] if self.circles.size else self.circles)
            for gi in range(g)))

    # ------------------------------------------------------------------ derived
    @property
    def n_states(self) -> int:
        """Number of goal states (G)."""
        return int(self.time_steps.shape[0])

    @property
    def has_position(self) -> bool:
        """True when some goal state constrains the position."""
        return bool(self.polygon_state.size or self.circles.shape[0])

    @property
    def time_window(self) -> tuple[int, int]:
        """(first, last) scenario step of the goal's time window: the union over its goal states."""
        return int(self.time_steps[:, 0].min()), int(self.time_steps[:, 1].max())

    @property
    def center(self) -> tuple[float, float] | None:
        """``center_xy`` as a tuple [m], None without a position goal."""
        return (float(self.center_xy[0]), float(self.center_xy[1])) if self.has_position else None

    @property
    def velocity_interval(self) -> tuple[float, float] | None:
        """(lo, hi) [m/s] of the first goal state with a velocity interval, or None."""
        for lo, hi in self.velocity_mps:
            if not math.isnan(lo):
                return float(lo), float(hi)
        return None

    def state_has_position(self, state: int) -> bool:
        """True when goal state ``state`` has a position."""
        return bool(np.any(self.polygon_state == state)
                    or (self.circles.size and np.any(self.circles[:, 3] == state)))

    def pose_state(self) -> int | None:
        """The first goal state with a position and an orientation interval (a goal pose), or None."""
        for state in range(self.n_states):
            if self.state_has_position(state) and not math.isnan(self.orientation_rad[state, 0]):
                return state
        return None

    def polygons(self, state: int | None = None) -> list[np.ndarray]:
        """The goal polygons (V, 2) [m] (read-only views), of goal state ``state`` or of all states."""
        offs = self.polygon_offsets
        return [self.polygon_vertices[offs[q]:offs[q + 1]] for q in range(self.polygon_state.shape[0])
                if state is None or self.polygon_state[q] == state]

    def bounding_circles(self) -> list[tuple[float, float, float]] | None:
        """(x, y, radius) [m] of one circle around each goal state's region, or None when some goal state has
        no position. The circle is the one around the axis-aligned bounding box of the state's shapes, grown by
        1e-6 m; a state outside every circle cannot reach the goal, so the exact check can be skipped."""
        circles: list[tuple[float, float, float]] = []
        for state in range(self.n_states):
            bounds = [np.concatenate((v.min(axis=0), v.max(axis=0))) for v in self.polygons(state)]
            if self.circles.size:
                for x, y, r, _ in self.circles[self.circles[:, 3] == state]:
                    bounds.append(np.array([x - r, y - r, x + r, y + r]))
            if not bounds:
                return None
            b = np.array(bounds)  # (n, 4) min_x, min_y, max_x, max_y
            lo_x, lo_y = b[:, 0].min(), b[:, 1].min()
            hi_x, hi_y = b[:, 2].max(), b[:, 3].max()
            cx, cy = 0.5 * (lo_x + hi_x), 0.5 * (lo_y + hi_y)
            circles.append((cx, cy, 0.5 * float(np.hypot(hi_x - lo_x, hi_y - lo_y)) + 1e-6))
        return circles

    def outline_points(self) -> np.ndarray:
        """(N, 2) [m]: every polygon vertex and CIRCLE_OUTLINE_POINTS points on every circle (N = 0 without a
        position goal)."""
        points = [self.polygon_vertices]
        if self.circles.size:
            phi = np.linspace(0.0, _TWO_PI, CIRCLE_OUTLINE_POINTS, endpoint=False)
            ring = np.column_stack((np.cos(phi), np.sin(phi)))
            points.extend(c[:2] + c[2] * ring for c in self.circles)
        return np.vstack(points) if points else np.zeros((0, 2))

    # ------------------------------------------------------------------ checks
    def reached(self, x: float, y: float, theta: float, v: float, time_step: int) -> bool:
        """Whether the state (x, y [m], theta [rad], v [m/s]) at scenario step ``time_step`` satisfies some goal
        state (module docstring)."""
        for gi in range(self.time_steps.shape[0]):
            lo, hi = self.time_steps[gi]
            if not lo <= time_step <= hi:
                continue
            vlo, vhi = self.velocity_mps[gi]
            if not math.isnan(vlo) and not vlo <= v <= vhi:
                continue
            olo, ohi = self.orientation_rad[gi]
            if not math.isnan(olo) and not angle_in_interval(theta, olo, ohi):
                continue
            polys, circles = self._state_shapes[gi]  # type: ignore[attr-defined]
            if not polys and circles.shape[0] == 0:
                return True
            for edges in polys:
                if point_in_polygon(x, y, edges):
                    return True
            for cx, cy, r, _ in circles:
                if math.hypot(x - cx, y - cy) <= r:
                    return True
        return False

    def met_except_time(self, x: float, y: float, theta: float, v: float,
                        circles: list[tuple[float, float, float]] | None = None) -> bool:
        """Every goal condition but the time holds: :meth:`reached` at the window's last step, behind the
        bounding-circle prefilter (``circles``: :meth:`bounding_circles`, passed in to skip recomputing it)."""
        if circles is None:
            circles = self.bounding_circles()
        if circles is not None and not any((x - cx) ** 2 + (y - cy) ** 2 <= r * r for cx, cy, r in circles):
            return False
        return self.reached(x, y, theta, v, self.time_window[1])


__all__ = ["GoalRegion", "PolygonEdges", "polygon_edges", "point_in_polygon", "angle_in_interval",
           "CIRCLE_OUTLINE_POINTS"]
