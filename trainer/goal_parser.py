"""commonroad-io's goal -> the runtime's :class:`~mhhtof.runtime.goal_region.GoalRegion`, the ONE goal parser.

The scenario adapter (the goal's time window, centre and speed interval), the termination checks (the
bounding circles of the late-arrival test), the environment (the goal's stretch of path, the goal flag) and
the recording all read the ``GoalRegion`` this module makes (issue 11: the goal used to be parsed in four
places). Only the exact goal check of an episode (``ScenarioWorld.goal_reached``, commonroad's own
``GoalRegion.is_reached``, SPEC §9) and the path's bend towards a goal pose (``path_shaping.fit_goal_pose``,
which tests points with the commonroad shape) still ask commonroad.

Per goal state: its time-step interval (floor of the start, ceil of the end; a state without one is refused),
its velocity and orientation intervals (NaN without), and its position: a ``Rectangle`` or ``Polygon`` as its
vertices (commonroad closes them; the closing vertex is dropped), a ``Circle`` as centre and radius, a
``ShapeGroup`` as its parts. The centre of the first state with a position is commonroad's ``shape.center``
(a group's: the mean of its parts' centres).
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.goal_region import GoalRegion

_NAN2 = (math.nan, math.nan)


def _interval(value) -> tuple[float, float]:
    if value is None:
        return _NAN2
    return float(getattr(value, "start", value)), float(getattr(value, "end", value))


def shape_center(shape) -> np.ndarray:
    """(2,) [m] centre of a commonroad shape: its ``center``; a ``ShapeGroup``'s: the mean of its parts'."""
    from commonroad.geometry.shape import ShapeGroup
    if isinstance(shape, ShapeGroup):
        return np.mean([np.asarray(s.center, dtype=np.float64) for s in shape.shapes], axis=0)
    return np.asarray(shape.center, dtype=np.float64)


def parse_goal(planning_problem) -> GoalRegion:
    """The planning problem's goal as a ``GoalRegion`` (module docstring); ValueError for a goal state without
    a time step or with a shape other than rectangle, polygon, circle or a group of them."""
    from commonroad.geometry.shape import Circle, Polygon, Rectangle, ShapeGroup
    times, vels, orients, polys, poly_state, circles = [], [], [], [], [], []
    center = None
    for gi, gs in enumerate(planning_problem.goal.state_list):
        ts = getattr(gs, "time_step", None)
        if ts is None:
            raise ValueError(f"goal state {gi} has no time step")
        lo, hi = _interval(ts)
        times.append((int(math.floor(lo)), int(math.ceil(hi))))
        vels.append(_interval(getattr(gs, "velocity", None)))
        orients.append(_interval(getattr(gs, "orientation", None)))
        position = getattr(gs, "position", None)
        if position is None:
            continue
        if center is None:
            center = np.asarray(shape_center(position), dtype=np.float64)
        shapes = position.shapes if isinstance(position, ShapeGroup) else [position]
        for shape in shapes:
            if isinstance(shape, Circle):
                circles.append((float(shape.center[0]), float(shape.center[1]), float(shape.radius), gi))
            elif isinstance(shape, (Rectangle, Polygon)):
                v = np.asarray(shape.vertices, dtype=np.float64)
                if v.shape[0] >= 2 and np.allclose(v[0], v[-1]):
                    v = v[:-1]  # commonroad closes its polygons
                polys.append(v)
                poly_state.append(gi)
            else:
                raise ValueError(f"goal state {gi}: shape {type(shape).__name__} is not supported")
    if not times:
        raise ValueError("the goal has no goal state")
    offsets = np.concatenate(([0], np.cumsum([p.shape[0] for p in polys]))).astype(np.int64)
    return GoalRegion(
        time_steps=np.array(times, dtype=np.int64).reshape(-1, 2),
        velocity_mps=np.array(vels, dtype=np.float64).reshape(-1, 2),
        orientation_rad=np.array(orients, dtype=np.float64).reshape(-1, 2),
        polygon_vertices=np.vstack(polys) if polys else np.zeros((0, 2)),
        polygon_offsets=offsets,
        polygon_state=np.array(poly_state, dtype=np.int64),
        circles=np.array(circles, dtype=np.float64).reshape(-1, 4),
        center_xy=center if center is not None else np.full(2, math.nan),
    )


__all__ = ["parse_goal", "shape_center"]
