"""Is a generated scenario solvable in principle? A space-time search for a free walk to the goal.

``check_free_path(lanelets, route_ids, obstacles, problem)`` answers whether the ego (the pedestrian profile's
disc) can walk from its start to the goal region within the goal's time window, on its own route's lanelets,
never faster than the profile's comfort speed (v_desired, 1.2 m/s), keeping at every moment

* ``person_clearance_m`` (the planner's personal space, 0.35 m, at least the 0.3 m no guided user may be
  forced under) to every pedestrian and rider (PEDESTRIAN, BICYCLE),
* ``VEHICLE_CLEARANCE_M`` (0.3 m) to every other moving road user (cars, buses),
* ``STATIC_CLEARANCE_M`` (0.1 m, the environment's corridor margin) to static obstacles,

and at least the ego's radius plus the environment's corridor margin inside the route's lanelets. The
other road users follow their tracks (non-reactive), as in the environment.

Method (a reachability sweep over a grid, exact up to the margins below, which only make it stricter):

* A grid of ``CELL_M`` (6 cm) cells aligned with the start-to-goal direction covers the route's lanelets;
  the ego stands on cell centres. Per scenario step it moves to any cell within v dt = 0.12 m (13 moves:
  1.2 m/s along the grid's axes, 0.85 m/s diagonally) or stays.
* Every footprint is a box (a CommonRoad Rectangle; a Circle is a box of size zero, anything else its
  bounding box) grown by a radius: a road user's box is swept over each step interval at sample spacing
  ``SWEEP_SPACING_M`` (positions and headings interpolated), the radius grown by half that spacing.
* A cell is blocked for the interval [k, k+1] when its centre lies within ego radius + clearance + half a
  move (the ego between two cell centres is that close to one of them) of a swept box: exactly, row by row
  (a grown box is convex, so each grid row meets it in one interval: the union of its rows' meetings with
  the box stretched by the radius along each axis and with the four corner discs).
* Reachable cells: R_0 = the start cell; R_{k+1} = (R_k minus the cells blocked in [k, k+1]) grown by one
  move, inside the route, minus the cells blocked in [k, k+1]. The scenario is solvable when some R_k with k
  at most the goal's last step meets the goal region.

Cost: about 0.05-0.3 s for a generated scenario (one numpy pass per step over the boxes of that step, only
over the columns the reachable set can have reached).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

#: Grid cell size [m].
CELL_M = 0.06
#: Sample spacing of a road user's motion within one step [m].
SWEEP_SPACING_M = 0.1
#: Clearance to moving road users that are neither pedestrians nor riders [m].
VEHICLE_CLEARANCE_M = 0.3
#: Clearance to static obstacles [m] (the environment's corridor margin: a kerb or a wall is kept as far).
STATIC_CLEARANCE_M = 0.1
#: Clearance that no guided user may be forced under, to any person [m] (issue 9).
MIN_PERSON_CLEARANCE_M = 0.3

_PERSONS = {"PEDESTRIAN", "BICYCLE"}
#: Cracks between consecutive lanelets narrower than twice this are closed (termination.GAP_CLOSING_M) [m].
GAP_CLOSING_M = 0.25


class FreePath(NamedTuple):
    """The answer of :func:`check_free_path`."""

    ok: bool
    arrival_step: int | None
    """Earliest scenario step at which the goal region can be reached (None when it cannot)."""
    reason: str
    """Why not ("" when ok)."""


class _Limits(NamedTuple):
    ego_radius_m: float
    speed_mps: float
    edge_margin_m: float
    person_clearance_m: float


def _pedestrian_limits() -> _Limits:
    from mhhtof.runtime.config import PlannerConfig
    from mhhtof.trainer.env_config import EnvConfig
    config = PlannerConfig.for_profile("pedestrian")
    prof = config.profile
    return _Limits(prof.circle_radius_m, prof.v_desired_mps, EnvConfig().corridor_margin_for(prof),
                   max(MIN_PERSON_CLEARANCE_M, config.person_clearance_m))


def shape_box(shape) -> tuple[float, float, float, float, float, float]:
    """(x, y, theta, half length, half width, radius) [m, rad] of a commonroad shape in its obstacle's frame:
    a Rectangle is its box (radius 0), a Circle a point with its radius, anything else its bounding box."""
    from commonroad.geometry.shape import Circle, Rectangle
    if isinstance(shape, Circle):
        c = np.asarray(shape.center, dtype=np.float64)
        return float(c[0]), float(c[1]), 0.0, 0.0, 0.0, float(shape.radius)
    if isinstance(shape, Rectangle):
        c = np.asarray(shape.center, dtype=np.float64)
        return float(c[0]), float(c[1]), float(shape.orientation), 0.5 * float(shape.length), 0.5 * float(shape.width), 0.0
    verts = np.asarray(shape.shapely_object.exterior.coords, dtype=np.float64)
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    c = 0.5 * (lo + hi)
    return float(c[0]), float(c[1]), 0.0, 0.5 * float(hi[0] - lo[0]), 0.5 * float(hi[1] - lo[1]), 0.0


def _poses(obstacle) -> tuple[np.ndarray, np.ndarray]:
    """(steps (m,), poses (m, 3) [x, y, theta]) of an obstacle: its initial state and its trajectory."""
    states = [obstacle.initial_state]
    prediction = getattr(obstacle, "prediction", None)
    if prediction is not None:
        states += list(prediction.trajectory.state_list)
    steps = np.array([int(s.time_step) for s in states], dtype=np.int64)
    poses = np.array([[float(s.position[0]), float(s.position[1]), float(getattr(s, "orientation", 0.0) or 0.0)]
                      for s in states])
    return steps, poses


def _placed(box, poses: np.ndarray) -> np.ndarray:
    """(m, 6) boxes [x, y, theta, half length, half width, radius] of ``box`` (shape frame) at ``poses``."""
    bx, by, bth, hl, hw, r = box
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    m = len(poses)
    return np.column_stack((poses[:, 0] + c * bx - s * by, poses[:, 1] + s * bx + c * by, poses[:, 2] + bth,
                            np.full(m, hl), np.full(m, hw), np.full(m, r)))


def _swept_boxes(obstacle, grow_m: float, last_step: int) -> np.ndarray:
    """(q, 7) [interval k, box (6)] covering a dynamic obstacle over each step interval [k, k+1] it exists at
    (radius grown by ``grow_m``); after its last state it is absent, the interval that starts there is covered
    by that state."""
    box = shape_box(obstacle.obstacle_shape)
    steps, poses = _poses(obstacle)
    keep = steps <= last_step + 1
    steps, poses = steps[keep], poses[keep]
    if steps.size == 0:
        return np.zeros((0, 7))
    first = np.arange(steps.size)
    nxt = np.minimum(first + 1, steps.size - 1)
    nxt[np.append(np.diff(steps) != 1, True)] = first[np.append(np.diff(steps) != 1, True)]
    a, b = poses[first], poses[nxt]
    dth = np.arctan2(np.sin(b[:, 2] - a[:, 2]), np.cos(b[:, 2] - a[:, 2]))
    reach = math.hypot(abs(box[0]) + box[3], abs(box[1]) + box[4])  # farthest point of the box from the pose
    travel = np.hypot(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]) + np.abs(dth) * reach
    n = np.maximum(1, np.ceil(travel / SWEEP_SPACING_M).astype(np.int64))  # sub-intervals per step interval
    count = np.where(travel > 0.0, n + 1, 1)  # samples per interval (one where it stands still)
    idx = np.repeat(np.arange(len(first)), count)
    u = (np.arange(idx.size) - np.repeat(np.cumsum(count) - count, count)) / n[idx]
    sub = np.column_stack((a[idx, 0] + u * (b[idx, 0] - a[idx, 0]), a[idx, 1] + u * (b[idx, 1] - a[idx, 1]),
                           a[idx, 2] + u * dth[idx]))
    boxes = _placed(box, sub)
    boxes[:, 5] += 0.5 * travel[idx] / n[idx] + grow_m
    return np.column_stack((steps[first][idx].astype(np.float64), boxes))


class _Grid:
    """Cells aligned with ``axis`` (unit (2,)) covering ``bounds`` in the rotated frame."""

    def __init__(self, polygon, axis: np.ndarray, cell_m: float) -> None:
        self.axis = axis
        self.normal = np.array([-axis[1], axis[0]])
        pts = np.asarray(polygon.exterior.coords, dtype=np.float64)
        u, w = pts @ axis, pts @ self.normal
        self.u0, self.w0, self.h = float(u.min()) - cell_m, float(w.min()) - cell_m, cell_m
        self.nu = int(math.ceil((u.max() - self.u0) / cell_m)) + 2
        self.nw = int(math.ceil((w.max() - self.w0) / cell_m)) + 2
        uu = self.u0 + (np.arange(self.nu) + 0.5) * cell_m
        ww = self.w0 + (np.arange(self.nw) + 0.5) * cell_m
        U, W = np.meshgrid(uu, ww)  # (nw, nu): rows along w, columns along u
        self.x = U * axis[0] + W * self.normal[0]
        self.y = U * axis[1] + W * self.normal[1]

    def cells_in(self, geometry) -> np.ndarray:
        import shapely
        return shapely.contains_xy(geometry, self.x, self.y)

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        p = np.array([x, y])
        return (int(math.floor((p @ self.normal - self.w0) / self.h)),
                int(math.floor((p @ self.axis - self.u0) / self.h)))

    def rasterise(self, boxes: np.ndarray, c0: int = 0, c1: int | None = None) -> np.ndarray:
        """(nw, c1 - c0) bool: which cells of columns c0 .. c1 - 1 have their centres within some grown box of
        ``boxes`` (q, 6) [x, y, theta, half length, half width, radius] (module docstring)."""
        c1 = self.nu if c1 is None else c1
        width = c1 - c0 + 1
        if boxes.size == 0:
            return np.zeros((self.nw, c1 - c0), dtype=bool)
        # to grid units: u along the columns (from column c0), w along the rows
        u = (boxes[:, 0] * self.axis[0] + boxes[:, 1] * self.axis[1] - self.u0) / self.h - 0.5 - c0
        w = (boxes[:, 0] * self.normal[0] + boxes[:, 1] * self.normal[1] - self.w0) / self.h - 0.5
        phi = boxes[:, 2] - math.atan2(self.axis[1], self.axis[0])
        hl, hw, r = boxes[:, 3] / self.h, boxes[:, 4] / self.h, boxes[:, 5] / self.h
        ext = np.hypot(hl, hw) + r
        near = (u + ext >= 0) & (u - ext <= c1 - c0 - 1) & (w + ext >= 0) & (w - ext <= self.nw - 1)
        u, w, phi, hl, hw, r, ext = (x[near] for x in (u, w, phi, hl, hw, r, ext))
        j0 = np.maximum(np.ceil(w - ext).astype(np.int64), 0)
        j1 = np.minimum(np.floor(w + ext).astype(np.int64), self.nw - 1)
        rows = np.maximum(j1 - j0 + 1, 0)
        total = int(rows.sum())
        if not total:
            return np.zeros((self.nw, c1 - c0), dtype=bool)
        idx = np.repeat(np.arange(len(u)), rows)
        j = j0[idx] + (np.arange(total) - np.repeat(np.cumsum(rows) - rows, rows))
        lo, hi = _row_intervals(j - w[idx], u[idx], phi[idx], hl[idx], hw[idx], r[idx])
        lo = np.maximum(np.ceil(lo).astype(np.int64), 0)
        hi = np.minimum(np.floor(hi).astype(np.int64), c1 - c0 - 1)
        ok = hi >= lo
        row = j[ok] * width
        size = self.nw * width
        diff = np.bincount(row + lo[ok], minlength=size) - np.bincount(row + hi[ok] + 1, minlength=size)
        return np.cumsum(diff.reshape(self.nw, width), axis=1)[:, :c1 - c0] > 0


def _line_box(dw, cu, c, s, ha, hb):
    """(lo, hi) of u where the row point (u, cw + dw) lies in the box of half sizes (ha, hb) centred at
    (cu, cw) with axis (c, s) in grid units (lo > hi: none). Local a = (u - cu) c + dw s, b = -(u - cu) s + dw c."""
    big = 1e18
    lo, hi = np.full(dw.shape, -big), np.full(dw.shape, big)
    for coef, off, half in ((c, dw * s, ha), (-s, dw * c, hb)):
        # |coef (u - cu) + off| <= half
        safe = np.abs(coef) > 1e-12
        q = np.where(safe, coef, 1.0)
        e1, e2 = (-half - off) / q, (half - off) / q
        lo = np.where(safe, np.maximum(lo, cu + np.minimum(e1, e2)), np.where(np.abs(off) <= half, lo, big))
        hi = np.where(safe, np.minimum(hi, cu + np.maximum(e1, e2)), np.where(np.abs(off) <= half, hi, -big))
    return lo, hi


def _row_intervals(dw, cu, phi, hl, hw, r):
    """Per row (offset dw from the box centre's row): the u interval of the box (half sizes hl, hw, angle phi,
    centre column cu) grown by r, as the union of the box stretched by r along each axis and its four corner
    discs (all in grid units)."""
    half = np.sqrt(np.maximum(r ** 2 - dw ** 2, 0.0))  # a disc (hl = hw = 0, the walkers): its chord
    lo, hi = cu - half, cu + half
    box = (hl > 0) | (hw > 0)
    if box.any():
        lo[box], hi[box] = _row_intervals_box(dw[box], cu[box], phi[box], hl[box], hw[box], r[box])
    return lo, hi


def _row_intervals_box(dw, cu, phi, hl, hw, r):
    c, s = np.cos(phi), np.sin(phi)
    parts = [_line_box(dw, cu, c, s, hl + r, hw), _line_box(dw, cu, c, s, hl, hw + r)]
    for sa, sb in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
        pu = cu + c * sa * hl - s * sb * hw
        pw = s * sa * hl + c * sb * hw
        half = np.sqrt(np.maximum(r ** 2 - (dw - pw) ** 2, 0.0))
        inside = np.abs(dw - pw) <= r
        parts.append((np.where(inside, pu - half, 1e18), np.where(inside, pu + half, -1e18)))
    lo = np.min([np.where(a <= b, a, 1e18) for a, b in parts], axis=0)
    hi = np.max([np.where(a <= b, b, -1e18) for a, b in parts], axis=0)
    return lo, hi


def _moves(max_cells: float) -> list[tuple[int, int]]:
    m = int(math.floor(max_cells))
    return [(a, b) for a in range(-m, m + 1) for b in range(-m, m + 1) if math.hypot(a, b) <= max_cells + 1e-9]


def _grow(mask: np.ndarray, moves: list[tuple[int, int]]) -> np.ndarray:
    out = np.zeros_like(mask)
    nw, nu = mask.shape
    for a, b in moves:
        out[max(a, 0):nw + min(a, 0), max(b, 0):nu + min(b, 0)] |= mask[max(-a, 0):nw - max(a, 0),
                                                                        max(-b, 0):nu - max(b, 0)]
    return out


def check_free_path(lanelets: Sequence, route_ids: Sequence[int], obstacles: Sequence, problem,
                    dt_s: float = 0.1, cell_m: float = CELL_M) -> FreePath:
    """Whether the ego of ``problem`` (a commonroad PlanningProblem) can reach its goal on the lanelets
    ``route_ids`` of ``lanelets`` past ``obstacles`` (commonroad obstacles) in time (module docstring)."""
    import shapely
    from shapely.ops import unary_union

    from commonroad.scenario.obstacle import StaticObstacle

    limits = _pedestrian_limits()
    by_id = {int(ll.lanelet_id): ll for ll in lanelets}
    missing = [i for i in route_ids if int(i) not in by_id]
    if missing:
        return FreePath(False, None, f"route lanelets {missing} are not in the scenario")
    # consecutive lanelets' polygons need not quite touch (their end normals differ a little): close the cracks
    # as the environment's off-road check does (termination.GAP_CLOSING_M)
    route = unary_union([by_id[int(i)].polygon.shapely_object for i in route_ids])
    route = route.buffer(GAP_CLOSING_M, join_style="mitre").buffer(-GAP_CLOSING_M, join_style="mitre")
    inner = route.buffer(-(limits.ego_radius_m + limits.edge_margin_m))
    if inner.is_empty:
        return FreePath(False, None, "the route is narrower than the ego")
    goal_state = problem.goal.state_list[0]
    goal_shape = goal_state.position.shapely_object
    last_step = int(goal_state.time_step.end)
    start = np.asarray(problem.initial_state.position, dtype=np.float64)
    goal_centre = np.array(goal_shape.centroid.coords[0])
    axis = goal_centre - start
    if float(np.hypot(*axis)) < 1e-6:
        return FreePath(True, 0, "")
    axis = axis / np.hypot(*axis)
    hull = route.convex_hull if not isinstance(route, shapely.Polygon) else route
    grid = _Grid(hull, axis, cell_m)
    walkable = grid.cells_in(inner)
    goal = walkable & grid.cells_in(goal_shape)
    if not goal.any():
        return FreePath(False, None, "the goal region has no room for the ego inside the route")
    moves = _moves(limits.speed_mps * dt_s / cell_m)
    half_move = 0.5 * max(math.hypot(a, b) for a, b in moves) * cell_m

    dynamic, static = [], []
    for obstacle in obstacles:
        if isinstance(obstacle, StaticObstacle):
            s0 = obstacle.initial_state
            pose = np.array([[s0.position[0], s0.position[1], float(getattr(s0, "orientation", 0.0) or 0.0)]])
            box = _placed(shape_box(obstacle.obstacle_shape), pose)
            box[:, 5] += limits.ego_radius_m + STATIC_CLEARANCE_M + half_move
            static.append(box)
        else:
            clearance = (limits.person_clearance_m if obstacle.obstacle_type.name in _PERSONS
                         else VEHICLE_CLEARANCE_M)
            dynamic.append(_swept_boxes(obstacle, limits.ego_radius_m + clearance + half_move, last_step))
    if static:
        walkable &= ~grid.rasterise(np.vstack(static))
        goal &= walkable
    boxes = np.vstack(dynamic) if dynamic else np.zeros((0, 7))
    boxes = boxes[np.argsort(boxes[:, 0], kind="stable")]
    bounds = np.searchsorted(boxes[:, 0], np.arange(last_step + 2) - 0.5)

    w0, u0 = grid.cell_of(*start)
    if not (0 <= w0 < grid.nw and 0 <= u0 < grid.nu and walkable[w0, u0]):
        return FreePath(False, None, "the ego starts outside its route (or on a static obstacle)")
    reach = np.zeros_like(walkable)
    reach[w0, u0] = True
    span = int(math.ceil(max(math.hypot(a, b) for a, b in moves)))
    c0, c1 = u0, u0 + 1  # the columns the reachable set spans (it grows by one move per step)
    for k in range(last_step + 1):
        if (reach[:, c0:c1] & goal[:, c0:c1]).any():
            return FreePath(True, k, "")
        if k == last_step:
            break
        lo, hi = max(c0 - span, 0), min(c1 + span, grid.nu)
        blocked = grid.rasterise(boxes[bounds[k]:bounds[k + 1], 1:], lo, hi)
        window = reach[:, lo:hi] & ~blocked
        if not window.any():
            why = "at the start" if k == 0 else f"at step {k}"
            return FreePath(False, None, f"every way is blocked {why} (no room with the clearances)")
        reach[:, lo:hi] = _grow(window, moves) & walkable[:, lo:hi] & ~blocked
        cols = np.flatnonzero(reach[:, lo:hi].any(axis=0))
        c0, c1 = lo + int(cols[0]), lo + int(cols[-1]) + 1
    return FreePath(False, None, f"the goal cannot be reached by its last step {last_step}")


__all__ = ["FreePath", "check_free_path", "shape_box", "CELL_M", "VEHICLE_CLEARANCE_M", "STATIC_CLEARANCE_M",
           "MIN_PERSON_CLEARANCE_M"]
