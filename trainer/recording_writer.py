"""ScenarioWorld (commonroad) -> Recording (numpy only), for ``mhhtof record`` and the runtime's demo."""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.recording import Recording
from mhhtof.trainer.scenario_adapter import ScenarioWorld

#: Circles are stored exactly; polygons of other shapes are their vertices.
_NAN2 = (math.nan, math.nan)


def _interval(value) -> tuple[float, float]:
    if value is None:
        return _NAN2
    return float(getattr(value, "start", value)), float(getattr(value, "end", value))


def _goal_arrays(planning_problem) -> dict[str, np.ndarray]:
    """Goal states as arrays (see ``Recording``): time, velocity, orientation intervals and shapes."""
    from commonroad.geometry.shape import Circle, Polygon, Rectangle, ShapeGroup
    times, vels, orients, polys, poly_state, circles = [], [], [], [], [], []
    for gi, gs in enumerate(planning_problem.goal.state_list):
        ts = getattr(gs, "time_step", None)
        lo, hi = _interval(ts)
        times.append((int(math.floor(lo)), int(math.ceil(hi))))
        vels.append(_interval(getattr(gs, "velocity", None)))
        orients.append(_interval(getattr(gs, "orientation", None)))
        position = getattr(gs, "position", None)
        if position is None:
            continue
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
                raise ValueError(f"goal shape {type(shape).__name__} cannot be recorded")
    offsets = np.concatenate(([0], np.cumsum([p.shape[0] for p in polys]))).astype(np.int64)
    return {
        "goal_time_steps": np.array(times, dtype=np.int64).reshape(-1, 2),
        "goal_velocity_mps": np.array(vels, dtype=np.float64).reshape(-1, 2),
        "goal_orientation_rad": np.array(orients, dtype=np.float64).reshape(-1, 2),
        "goal_polygon_vertices": np.vstack(polys) if polys else np.zeros((0, 2)),
        "goal_polygon_offsets": offsets,
        "goal_polygon_state": np.array(poly_state, dtype=np.int64),
        "goal_circles": np.array(circles, dtype=np.float64).reshape(-1, 4),
    }


def recording_from_world(world: ScenarioWorld) -> Recording:
    """The world's reference path, corridor, obstacle tracks and goal as a :class:`Recording`."""
    ref = world.reference_path
    dropped = world.dropped_obstacles
    return Recording(
        name=world.name, profile=world.profile, dt_s=float(world.dt_s),
        reference_points=np.array(world.reference_points, dtype=np.float64),
        reference_ds_m=float(world.reference_ds_m),
        corridor_s_m=np.array(ref.s), corridor_d_left_m=np.array(world.corridor.d_left_m),
        corridor_d_right_m=np.array(world.corridor.d_right_m),
        obstacle_ids=np.array(world.obstacle_ids, dtype=np.int64),
        obstacle_states=np.array(world.obstacle_states, dtype=np.float64),
        obstacle_valid=np.array(world.obstacle_valid, dtype=bool),
        obstacle_static=np.array(world.obstacle_static, dtype=bool),
        obstacle_length_m=np.array(world.obstacle_length_m, dtype=np.float64),
        obstacle_width_m=np.array(world.obstacle_width_m, dtype=np.float64),
        obstacle_types=np.array(world.obstacle_types, dtype=np.int64),
        initial_state=world.initial_state.as_array(),
        has_position_goal=bool(world.has_position_goal),
        goal_center_xy=(np.array(world.goal_center_xy, dtype=np.float64) if world.goal_center_xy is not None
                        else np.full(2, math.nan)),
        goal_s_m=float(world.goal_s_m) if world.goal_s_m is not None else math.nan,
        v_desired_mps=float(world.v_desired_mps),
        dropped_ids=np.array([d[0] for d in dropped], dtype=np.int64),
        dropped_reasons=np.array([d[1] for d in dropped], dtype=str),
        **_goal_arrays(world.planning_problem),
    )


__all__ = ["recording_from_world"]
