"""Building blocks of the everyday families: difficulty levels, road users as CommonRoad obstacles, lanelets.

The geometry helpers of the original four families (``scenario_generator._at``, ``_curved``, ``_line``,
``_problem`` ...) are reused as they are; what the new families need beyond them lives here:

* ``level_of(seed)``: the difficulty level of a seed (``seed % N_LEVELS``: 0 easy, 1 medium, 2 hard), so every
  level appears in the validation seeds 0-4 and evenly in the training seeds.
* ``FamilyDraw``: what a family builder returns (lanelets, obstacles, planning problem, the ego's route).
* ``track_obstacle``: a DynamicObstacle from positions per scenario step (heading and speed from the motion,
  kept while standing), the way the simulated walkers and the scripted riders, cars and buses are written.
* ``static_obstacle``: a StaticObstacle (bins, poles, a parked car, a bus shelter).
* ``drive_profile``: arc lengths per step of a vehicle that follows a speed limit along its path with
  comfortable acceleration and braking, optionally stopping at a line until a release step (yielding).
* Realistic footprints [m]: ``WALKER_RADIUS_M`` (0.20-0.27: shoulder half-width), bicycle 1.8 x 0.6, e-scooter
  with its standing rider 1.2 x 0.6, car 4.5 x 1.8, city bus 12.0 x 2.55, wheelie bin 0.6 x 0.7 (240 l),
  large container 1.3 x 1.0 (1100 l), sign or lamp pole radius 0.05-0.15, bus shelter 3-4 x 1.2-1.5.

Obstacle ids: pedestrians 200-299, riders 300-399, static obstacles 400-499, vehicles 500-599 (lanelets
100-199, as in the original families).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from mhhtof.trainer.scenario_generator import DT_S

#: Difficulty levels per family; the level of a seed is ``seed % N_LEVELS``.
N_LEVELS = 3
#: Body radius range of a walker [m] (half the shoulder width of adults; also the jupedsim agent radius).
WALKER_RADIUS_M = (0.20, 0.27)
#: Footprints (length, width) [m] of the scripted road users.
BICYCLE_M = (1.8, 0.6)
ESCOOTER_M = (1.2, 0.6)
CAR_M = (4.5, 1.8)
BUS_M = (12.0, 2.55)

PEDESTRIAN_IDS = 200
RIDER_IDS = 300
STATIC_IDS = 400
VEHICLE_IDS = 500


def level_of(seed: int) -> int:
    """Difficulty level of ``seed``: 0 (easy), 1 (medium) or 2 (hard)."""
    return int(seed) % N_LEVELS


class FamilyDraw(NamedTuple):
    """One draw of a family: the scenario's parts before they become a CommonRoad file."""

    lanelets: list
    obstacles: list
    problem: object
    """commonroad PlanningProblemSet (one problem, id 1)."""
    route_ids: tuple[int, ...]
    """The lanelets the ego walks along, start to goal (its walkable area for the free-path check)."""


def lanelet_of_types(centre: np.ndarray, width_m: float, lanelet_id: int, kinds: tuple[str, ...],
                     predecessor=(), successor=()):
    """A lanelet of constant width around ``centre`` (n, 2) with one or more LaneletType names (a shared
    foot and cycle path is SIDEWALK + BICYCLE_LANE)."""
    from commonroad.scenario.lanelet import LaneletType

    from mhhtof.trainer.scenario_generator import _lanelet
    lanelet = _lanelet(centre, width_m, lanelet_id, kinds[0], predecessor, successor)
    lanelet.lanelet_type = {LaneletType[k] for k in kinds}
    return lanelet


def headings_and_speeds(xy: np.ndarray, initial_heading: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(heading (m,), speed (m,)) of positions (m, 2) one scenario step apart: central differences; where the
    road user stands (< 1 cm/s) it keeps its last heading (or ``initial_heading`` before it first moves)."""
    vel = np.gradient(xy, DT_S, axis=0) if len(xy) > 1 else np.zeros_like(xy)
    speed = np.hypot(vel[:, 0], vel[:, 1])
    raw = np.arctan2(vel[:, 1], vel[:, 0])
    moving = speed >= 0.01
    heading = np.empty(len(xy))
    last = initial_heading
    if last is None:
        first = np.flatnonzero(moving)
        last = float(raw[first[0]]) if first.size else 0.0
    for k in range(len(xy)):
        if moving[k]:
            last = float(raw[k])
        heading[k] = last
    return np.unwrap(heading), speed


def track_obstacle(obstacle_id: int, kind: str, shape, xy: np.ndarray, start_step: int,
                   initial_heading: float | None = None):
    """A DynamicObstacle at positions ``xy`` (m, 2) [m] from scenario step ``start_step`` on, one per step.

    ``kind``: a commonroad ObstacleType name (PEDESTRIAN, BICYCLE, CAR, BUS); ``shape`` its commonroad shape
    (centred on the state's position). Absent after its last state (CommonRoad's semantics).
    """
    from commonroad.prediction.prediction import TrajectoryPrediction
    from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType
    from commonroad.scenario.state import CustomState, InitialState
    from commonroad.scenario.trajectory import Trajectory
    xy = np.asarray(xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[0] < 2 or not np.isfinite(xy).all():
        raise ValueError(f"obstacle {obstacle_id}: needs at least two finite positions, got shape {xy.shape}")
    heading, speed = headings_and_speeds(xy, initial_heading)
    states = [CustomState(time_step=start_step + k, position=xy[k].copy(), orientation=float(heading[k]),
                          velocity=float(speed[k])) for k in range(1, len(xy))]
    init = InitialState(time_step=start_step, position=xy[0].copy(), orientation=float(heading[0]),
                        velocity=float(speed[0]), acceleration=0.0, yaw_rate=0.0, slip_angle=0.0)
    return DynamicObstacle(obstacle_id, ObstacleType[kind], shape, init,
                           TrajectoryPrediction(Trajectory(start_step + 1, states), shape))


def static_obstacle(obstacle_id: int, kind: str, shape, xy, heading: float):
    """A StaticObstacle of commonroad ObstacleType ``kind`` (PARKED_VEHICLE, PILLAR, BUILDING, UNKNOWN) at
    ``xy`` [m] with orientation ``heading`` [rad]."""
    from commonroad.scenario.obstacle import ObstacleType, StaticObstacle
    from commonroad.scenario.state import InitialState
    return StaticObstacle(obstacle_id, ObstacleType[kind], shape,
                          InitialState(time_step=0, position=np.asarray(xy, dtype=np.float64).copy(),
                                       orientation=float(heading), velocity=0.0, acceleration=0.0, yaw_rate=0.0,
                                       slip_angle=0.0))


def rectangle(length_m: float, width_m: float):
    from commonroad.geometry.shape import Rectangle
    return Rectangle(float(length_m), float(width_m))


def walker_obstacles(walkers, tracks) -> list:
    """The simulated walkers that are on the map, as CommonRoad pedestrians (ids PEDESTRIAN_IDS + index, a
    circle of each walker's radius); a walker whose trimmed track is empty (``xy`` None) is left out."""
    return [track_obstacle(PEDESTRIAN_IDS + j, "PEDESTRIAN", circle(walker.radius_m), track.xy, track.start_step)
            for j, (walker, track) in enumerate(zip(walkers, tracks)) if track.xy is not None]


def circle(radius_m: float):
    from commonroad.geometry.shape import Circle
    return Circle(float(radius_m))


def drive_profile(n_steps: int, s0_m: float, v0_mps: float, limit_mps, *, stop_at_m: float | None = None,
                  release_step: int = 0, accel_mps2: float = 1.5, decel_mps2: float = 2.0,
                  lookahead_m: float = 60.0) -> np.ndarray:
    """Arc lengths (n_steps,) [m] of a vehicle along its path, one per scenario step.

    It starts at ``s0_m`` with ``v0_mps`` and drives at the speed limit ``limit_mps(s)`` [m/s] (a callable of
    arc length, vectorised), accelerating at ``accel_mps2`` and braking at up to ``decel_mps2`` early enough
    to meet every lower limit within ``lookahead_m`` ahead. With ``stop_at_m`` it also brakes to a stop there
    and waits until ``release_step`` (a car yielding at a crosswalk), then goes on.
    """
    ahead = np.linspace(0.0, lookahead_m, int(lookahead_m / 0.25) + 1)
    s = np.empty(n_steps)
    pos, v = float(s0_m), float(v0_mps)
    for k in range(n_steps):
        s[k] = pos
        # braking envelope: v^2 <= v_lim(s')^2 + 2 b (s' - s) for every s' ahead
        cap = float(np.min(np.sqrt(np.asarray(limit_mps(pos + ahead)) ** 2 + 2.0 * decel_mps2 * ahead)))
        if stop_at_m is not None and k < release_step:
            gap = stop_at_m - pos
            cap = min(cap, math.sqrt(2.0 * decel_mps2 * gap) if gap > 0.0 else 0.0)
        if v < cap:
            v = min(v + accel_mps2 * DT_S, cap)
        else:
            v = max(cap, 0.0)
        if stop_at_m is not None and k < release_step and pos + v * DT_S > stop_at_m:
            v = max(0.0, (stop_at_m - pos) / DT_S)
        pos += v * DT_S
    return s


def band_polygon(path: np.ndarray, s0_m: float, s1_m: float, d_right_m: float, d_left_m: float,
                 step_m: float = 0.5):
    """shapely Polygon of the band between left offsets ``d_right_m`` < ``d_left_m`` [m] along ``path`` from arc
    length ``s0_m`` to ``s1_m`` (straight beyond the path's ends)."""
    import shapely
    n = max(2, int(math.ceil((s1_m - s0_m) / step_m)) + 1)
    s = np.linspace(s0_m, s1_m, n)
    from mhhtof.trainer.scenario_generator import _at
    left, right = _at(path, s, d_left_m), _at(path, s, d_right_m)
    return shapely.Polygon(np.vstack((right, left[::-1])))


__all__ = ["N_LEVELS", "level_of", "FamilyDraw", "track_obstacle", "static_obstacle", "drive_profile",
           "lanelet_of_types", "headings_and_speeds", "rectangle", "circle", "band_polygon"]
