"""CommonRoad scenario (commonroad-io XML) -> the planner's world model (SPEC §2, §9).

``load_scenario(path, profile)`` reads the file and builds a :class:`ScenarioWorld`:

* Reference path: commonroad-route-planner's ``RoutePlanner(...).plan_routes()`` and
  ``ReferencePathPlanner(...).plan_shortest_reference_path(retrieve_shortest=True,
  consider_least_lance_changes=True)``. For time-only goals the route planner itself returns a "survival"
  route (no goal lanelet); when it finds no route at all we follow the initial lanelet's successors
  (``route_source`` says which was used). The centre line is cut to [s_ego - 10 m, far enough], continued
  along successor lanelets and then straight when it is too short (``route_geometry.fit_path_window``): "far
  enough" is the farther of the goal and the distance reachable at v_max until the episode must end (the
  goal window's end; the end of the obstacle data is no end, SPEC §9), plus one planning horizon at v_max
  and 10 m. Where the goal window is long that is a long path (DEU_AachenBendplatz-1's window of 460 s gives
  6.5 km, mostly a straight extension; it loads in 0.2 s).
* Curvature limit: where the lane centre line bends sharper than KAPPA_BOUND_FRACTION (0.9) of the
  profile's kappa_max (USA_Peach-2_1: 0.31 1/m against the vehicle's 0.2 1/m, so no candidate through the
  bend was feasible), the path is shifted sideways within the lanes (``route_geometry.limit_curvature``:
  a bounded least-squares minimum-curvature line around the bend, keeping the ego's half width plus
  PATH_EDGE_CLEARANCE_M from the lane edges, in passes re-linearised about the last path). Measured on
  the 32 usable files (vehicle): max |kappa| before -> after: BEL_Leuven-19_1 0.214 -> 0.177,
  CHN_Qingdao-12_1 0.203 -> 0.179, ESP_Vigo-63_4 0.211 -> 0.178, FRA_Dijon-28_4 0.183 -> 0.165,
  USA_Peach-2_1 0.309 -> 0.209 (its second bend lies in a 2.5 m lane with little room; its first, 0.28,
  drops to 0.18); the other 27 files stay below the bound (max 0.175) and are unchanged (USA_Lanker-1_8
  is then bent for its goal pose: 0.097 -> 0.156). The path up to the ego's start does not move.
  ``centre_line_kappa_max_per_m`` keeps the value before.
* Goal pose: a goal with a position and an orientation interval is reachable along the path only if the
  path crosses the region with an accepted heading. USA_Lanker-1_8's does not (the recorded car cut a left
  turn: its goal rectangle lies 1.45 m inside the centre line and asks for 1.915-2.089 rad where the centre
  line heads 1.82 rad), so the path is bent within the lanes from the ego's start pose to pass the region
  heading at the interval's middle (``path_shaping.fit_goal_pose``, ``route_geometry.fit_pose``; ``goal_pose_fitted``).
  It is the only one of the 32 files where this applies.
* Corridor: lane-edge offsets from the lanelet bounds of the route and its same-direction neighbours
  (``route_geometry.corridor_offsets``), measured from the final (possibly shifted) reference path. With
  ``corridor_include_oncoming`` (default on) a route lanelet of a road with one lane each way also takes
  the oncoming lane on its left into the corridor when a lane-blocking obstacle stands on it ahead of the
  ego — a static obstacle or a pedestrian that stops for good (>= 2 s until its data end), leaving neither
  side of it the ego's width plus 2 x PATH_EDGE_CLEARANCE_M of the ego's own lanes
  (``route_geometry.blocked_lanelets``). Stopped cars do not count (they are a queue to wait behind): a
  blanket "oncoming lane on every two-lane road" rule cost 4 goals (DEU_Arnstadt-46_1, DEU_Memmingen-138_1,
  DEU_Salzwedel-80_1, DEU_Schwetzingen-112_1). On the 32 files the rule widens only
  OSC_PedestrianCollision-1_1 (a pedestrian stands in the lane from t = 5.6 s). The planner's collision
  check, not this rule, keeps the ego clear of oncoming traffic.
* Obstacles (``obstacle_tracks``): each dynamic obstacle's trajectory (initial state +
  ``prediction.trajectory.state_list``), or the centres of its set-based prediction's occupancies, as arrays
  per scenario time step; static obstacles stand at every step. An obstacle is absent after its last state.
  Trajectories whose time steps have gaps are interpolated across a plausible gap or, past an implausible one,
  extrapolated at constant velocity to the scenario's end (the Pedestrian Simulator files); what was done is
  reported per obstacle in ``track_repairs``, and the repaired trajectory replaces the file's in ``scenario``,
  so the collision checker and the plots see what the planner sees. A dynamic obstacle whose first state is
  the ego's initial state (within 0.5 m, 0.2 rad, 1 m/s) is the ego recorded twice and is dropped (reported in
  ``dropped_obstacles``): OSC_PedestrianCollision-1_1 (obstacle 34), DEU_AAH1-2_76900 (obstacle 10066) and
  the inD files DEU_AAH1-2_7900, DEU_AachenAseag-1, DEU_AachenBendplatz-1, DEU_AachenFrankenburg-1.
* Speed limit (``speed_limit_mps`` along the path, for the reward's over-speed term): the MAX_SPEED traffic
  signs of the route lanelet each path sample lies on (``speed_limits``), else the profile's comfort speed
  (``v_desired_mps``: 8 m/s for the vehicle, 1.2 m/s for the pedestrian); ``speed_limit_from_sign`` says which.
* Goal: its time interval, whether it has a position, the region's centre and its projection on the path; the
  desired speed is the middle of the goal's velocity interval clipped to [0, v_max] when there is one, else
  the profile's default. ``goal_reached`` asks commonroad's own ``GoalRegion.is_reached``.

Unusable files raise :class:`ScenarioError` (a ValueError) with a message naming the file and the problem.
Loaded worlds are cached per (file, modification time, profile, horizon); arrays are read-only, so a cached
world can be shared by several environments.
"""

from __future__ import annotations

import functools
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mhhtof.runtime.goal_region import GoalRegion
from mhhtof.runtime.planning_context import piecewise_constant_at
from mhhtof.runtime.profiles import EgoProfile, get_profile
from mhhtof.runtime.scenario_tracks import sample_tracks
from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ObstacleType, ReferencePath
from mhhtof.trainer import route_geometry as rg
from mhhtof.trainer.goal_parser import parse_goal, shape_center
from mhhtof.trainer.obstacle_tracks import SELF_MATCH_TOLERANCE, obstacle_tracks
from mhhtof.trainer.path_shaping import (KAPPA_BOUND_FRACTION, PATH_EDGE_CLEARANCE_M, fit_goal_pose,
                                         limit_path_curvature)
from mhhtof.trainer.speed_limits import path_sign_speed_limits

#: Path kept behind the ego's projection [m] (brief: the planner may project slightly behind it).
BEHIND_EGO_M = 10.0
#: Extra path beyond what the horizon needs [m].
AHEAD_MARGIN_M = 10.0
#: Rays from the reference path farther than this find no lane edge [m].
MAX_EDGE_OFFSET_M = 15.0
#: Default of ``load_scenario(corridor_include_oncoming=...)``: the corridor spans the oncoming lane of a
#: route lanelet with one lane each way that a lane-blocking obstacle stands on
#: (``route_geometry.blocked_lanelets``; module docstring for the measured effect).
CORRIDOR_INCLUDE_ONCOMING = True
class ScenarioError(ValueError):
    """A scenario file the environment cannot use (the message names the file and why)."""


@dataclass(frozen=True, eq=False)
class ScenarioWorld:
    """A CommonRoad scenario as the planner's world model (see the module docstring). Arrays are read-only."""

    name: str
    """Scenario id, e.g. ``"ZAM_Tjunction-1_119_T-1"``."""
    path: Path
    """The XML file."""
    profile: str
    """Ego profile the world was built for."""
    dt_s: float
    """Scenario time step [s] (mostly 0.1; 0.04 in DEU_AAH1-2, 0.2 in the inD files, 0.25 in ZAM_Urban-4_1)."""
    scenario: Any
    """The commonroad-io ``Scenario`` (for collision checks and rendering), as read except that the obstacles in
    ``track_repairs`` whose gaps were repaired carry the repaired trajectory."""
    planning_problem: Any
    """The commonroad-io ``PlanningProblem``."""
    reference_path: ReferencePath
    """The planner's reference path."""
    reference_points: np.ndarray
    """(N, 2) [m] points ``reference_path`` was built from (``ReferencePath.from_points``)."""
    reference_ds_m: float
    """Resampling step [m] used for ``reference_path``."""
    corridor: Corridor
    """Lane-edge offsets along ``reference_path.s``."""
    corridor_filled_share: float
    """Share of reference samples whose edges were copied from a neighbour (no lane bound hit) [0..1]."""
    route_source: str
    """``"route-planner"``, ``"route-planner-survival"`` (no goal lanelet) or ``"successor-fallback"``."""
    route_lanelet_ids: tuple[int, ...]
    """Lanelets of the route, start to end."""
    initial_state: EgoState
    """Ego at time step 0 (the planning problem's initial state)."""
    v_desired_mps: float
    """Desired speed [m/s]."""
    obstacle_ids: list[int]
    """Kept obstacles, in array order (dynamic first, then static)."""
    obstacle_states: np.ndarray
    """(K, n_total_steps, 4) [x, y, theta, v] per scenario time step (zeros where invalid)."""
    obstacle_valid: np.ndarray
    """(K, n_total_steps) bool."""
    obstacle_static: np.ndarray
    """(K,) bool: a static obstacle, present at every step (also beyond the arrays' last step)."""
    obstacle_length_m: np.ndarray
    """(K,) footprint length [m] (circles: the diameter)."""
    obstacle_width_m: np.ndarray
    """(K,) footprint width [m]."""
    obstacle_types: np.ndarray
    """(K,) int64 ``ObstacleType`` values (static obstacles: STATIC)."""
    dropped_obstacles: list[tuple[int, str]]
    """(id, reason) of obstacles left out."""
    goal_time_steps: tuple[int, int]
    """The goal's time interval [start, end] in scenario steps (union over goal states)."""
    has_position_goal: bool
    """True when the goal constrains the position."""
    goal_center_xy: np.ndarray | None
    """(2,) centre of the goal region [m], or None."""
    goal_s_m: float | None
    """Goal centre projected on ``reference_path`` [m], or None."""
    last_obstacle_step: int
    """Last scenario time step of the obstacle arrays (recorded or extrapolated; 0 when there are no dynamic
    obstacles). Past it only the static obstacles remain; the episode goes on."""
    goal: GoalRegion
    """The planning problem's goal as arrays, parsed once (``goal_parser.parse_goal``): ``goal_time_steps``,
    ``has_position_goal`` and ``goal_center_xy`` are read from it, and so are the environment's goal span and
    goal flag, the termination's bounding circles and the recording's goal."""
    centre_line_kappa_max_per_m: float = 0.0
    """max |kappa| [1/m] of the path along the lane centre lines, before the curvature limit (equal to the
    reference path's when it did not have to move)."""
    goal_pose_fitted: bool = False
    """True when the path was bent to pass the goal region with a heading the goal accepts
    (``path_shaping.fit_goal_pose``)."""
    track_repairs: list[tuple[int, str]] = field(default_factory=list)
    """(id, what was done) of obstacles whose track is not a plain reading of the file: gaps in its time steps
    interpolated or cut and extrapolated, a set-based prediction as the track of its occupancies
    (``obstacle_tracks``)."""
    speed_limit_mps: np.ndarray | None = None
    """(n,) [m/s] speed limit at each sample of ``reference_path.s``: the smallest MAX_SPEED traffic sign of the
    route lanelet the sample lies on, else the profile's comfort speed (``speed_limits``; module docstring).
    None: built without one (``speed_limit_at`` then answers ``v_desired_mps``)."""
    speed_limit_from_sign: np.ndarray | None = None
    """(n,) bool: ``speed_limit_mps`` comes from a traffic sign there (False: the comfort-speed fallback)."""

    @property
    def n_total_steps(self) -> int:
        """Scenario time steps covered by the obstacle arrays."""
        return int(self.obstacle_states.shape[1])

    def obstacle_arrays(self, time_step: float, n_steps: int, dt_s: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
        """(states (K, n_steps, 4), valid (K, n_steps)) at planner times time_step * self.dt_s + k * dt_s."""
        return sample_tracks(self.obstacle_states, self.obstacle_valid, self.obstacle_static, self.dt_s,
                             float(time_step) * self.dt_s, n_steps, dt_s)

    def obstacles_at(self, time_step: float, n_steps: int, dt_s: float = 0.1, **obstacle_set_kwargs) -> ObstacleSet:
        """Predictions for the planner at scenario step ``time_step`` (fractional allowed), resampled to the
        planner's ``dt_s`` when it differs from the scenario's; a dynamic obstacle is invalid (absent) beyond its
        last state, a static one present at every time."""
        states, valid = self.obstacle_arrays(time_step, n_steps, dt_s)
        return ObstacleSet.from_arrays(states, self.obstacle_length_m, self.obstacle_width_m, self.obstacle_types,
                                       valid, dt_s=dt_s, **obstacle_set_kwargs)

    def speed_limit_at(self, s_m: float) -> float:
        """The speed limit [m/s] at arc length ``s_m``: the value of the sample at or before it (a limit is
        piecewise constant: no interpolation across a sign), the end values beyond the path's ends."""
        limits = self.speed_limit_mps
        if limits is None:
            return float(self.v_desired_mps)
        return piecewise_constant_at(self.reference_path.s, limits, s_m)

    def goal_reached(self, x: float, y: float, theta: float, v: float, time_step: int) -> bool:
        """commonroad's ``planning_problem.goal.is_reached`` for the ego at (x, y, theta, v, time_step)."""
        from commonroad.scenario.state import CustomState
        state = CustomState(position=np.array([float(x), float(y)]), velocity=float(v),
                            orientation=float(theta), time_step=int(time_step))
        return bool(self.planning_problem.goal.is_reached(state))


def load_scenario(path: str | Path, profile: str | EgoProfile = "vehicle", config=None, *,
                  reference_ds_m: float = 0.5, use_cache: bool = True,
                  corridor_include_oncoming: bool = CORRIDOR_INCLUDE_ONCOMING) -> ScenarioWorld:
    """Read a CommonRoad XML file into a :class:`ScenarioWorld` for ``profile``; ScenarioError if unusable.

    ``config`` (a ``PlannerConfig``) supplies the profile and horizon; without it the profile's defaults
    and a 3 s horizon are used. ``corridor_include_oncoming``: the corridor also spans the oncoming lane
    of route lanelets with one lane each way that a lane-blocking obstacle stands on
    (``route_geometry.blocked_lanelets``, ``route_lanelet_set``).
    """
    path = Path(path)
    if config is not None:
        prof, horizon_s = config.profile, float(config.horizon_s)
    else:
        prof, horizon_s = (get_profile(profile) if isinstance(profile, str) else profile), 3.0
    if not path.is_file():
        raise ScenarioError(f"{path}: scenario file does not exist")
    stat = path.stat()
    if not isinstance(corridor_include_oncoming, bool):
        raise ValueError(f"corridor_include_oncoming must be a bool, got {corridor_include_oncoming!r}")
    key = (str(path.resolve()), stat.st_mtime_ns, stat.st_size, prof, horizon_s, float(reference_ds_m),
           corridor_include_oncoming)
    if use_cache:
        return _load_cached(*key)
    return _load(path, prof, horizon_s, float(reference_ds_m), corridor_include_oncoming)


@functools.lru_cache(maxsize=64)
def _load_cached(path: str, _mtime: int, _size: int, prof: EgoProfile, horizon_s: float,
                 ds_m: float, oncoming: bool) -> ScenarioWorld:
    return _load(Path(path), prof, horizon_s, ds_m, oncoming)


def _read(path: Path):
    from commonroad.common.file_reader import CommonRoadFileReader
    try:
        scenario, problems = CommonRoadFileReader(str(path)).open()
    except Exception as exc:  # lxml / ElementTree / commonroad parse errors all mean the same to us
        raise ScenarioError(f"{path.name}: unreadable CommonRoad XML ({type(exc).__name__}: {exc})") from exc
    if problems is None or not problems.planning_problem_dict:
        raise ScenarioError(f"{path.name}: the file has no planning problem")
    problem = problems.planning_problem_dict[sorted(problems.planning_problem_dict)[0]]
    if not hasattr(problem.initial_state, "position"):
        raise ScenarioError(f"{path.name}: the planning problem's initial state has no position")
    return scenario, problem


def _load(path: Path, prof: EgoProfile, horizon_s: float, ds_m: float, oncoming: bool = False) -> ScenarioWorld:
    scenario, problem = _read(path)
    name = path.stem  # the file's name: some files carry another id inside (OSC_PedestrianCollision: ZAM_OpenDrive-1)
    dt = float(scenario.dt)
    init = problem.initial_state
    ego = EgoState(float(init.position[0]), float(init.position[1]), float(getattr(init, "orientation", 0.0)),
                   float(getattr(init, "velocity", 0.0)), float(getattr(init, "acceleration", 0.0) or 0.0),
                   float(getattr(init, "yaw_rate", 0.0) or 0.0))
    if not ego.is_finite():
        raise ScenarioError(f"{path.name}: the ego's initial state is not finite: {ego}")

    try:
        goal_region = parse_goal(problem)
    except ValueError as exc:
        raise ScenarioError(f"{path.name}: unusable goal: {exc}") from exc
    goal = {"time": goal_region.time_window, "center": goal_region.center,
            "velocity": goal_region.velocity_interval}
    tracks = obstacle_tracks(scenario, ego, goal["time"][1])
    ids, states, valid, static = tracks.ids, tracks.states, tracks.valid, tracks.static
    lengths, widths, types = tracks.length_m, tracks.width_m, tracks.types
    for oid, prediction in tracks.corrected_predictions.items():
        # the collision checker and the plots read the scenario: give them the repaired trajectory
        scenario.obstacle_by_id(oid).prediction = prediction
    last_obstacle_step = max(0, states.shape[1] - 1) if np.any(~static) else 0

    # How far the ego can get before the episode must end: at the goal window's end (an ego that misses a
    # position goal's region, speed or heading goes on until then; the end of the obstacle data is no end).
    reach_m = prof.v_max_mps * max(goal["time"][1], 0) * dt
    horizon_m = prof.v_max_mps * horizon_s

    lanelets, centre, source = _route(path.name, scenario, problem, ego, reach_m + horizon_m)
    s_ego, _ = rg.project_on_polyline(centre, ego.x_m, ego.y_m)
    s_goal_raw = None
    if goal["center"] is not None:
        s_goal_raw, _ = rg.project_on_polyline(centre, *goal["center"])
    s_end = max(s_ego + reach_m, s_goal_raw if s_goal_raw is not None else -math.inf) + horizon_m + AHEAD_MARGIN_M
    lanelets, centre = _extend_along_successors(scenario.lanelet_network, list(lanelets), centre, s_end)
    points = rg.fit_path_window(centre, s_ego - BEHIND_EGO_M, s_end)
    try:
        ref = ReferencePath.from_points(points, ds_m=ds_m)
    except ValueError as exc:  # a straight extension may cross the route where it curves back
        points = rg.fit_path_window(centre, s_ego - BEHIND_EGO_M, min(s_end, rg.cumulative_length(centre)[-1]))
        try:
            ref = ReferencePath.from_points(points, ds_m=ds_m)
        except ValueError:
            raise ScenarioError(f"{path.name}: no usable reference path along the route: {exc}") from exc

    network = scenario.lanelet_network
    # The curvature limit and goal pose keep to the ego's own lanes; the corridor handed on may also span
    # the oncoming lane (``corridor_include_oncoming``).
    segs = rg.outer_boundary_segments(network, rg.route_lanelet_set(network, list(lanelets)))
    d_left, d_right, filled = rg.corridor_offsets(ref.x, ref.y, ref.theta, segs, MAX_EDGE_OFFSET_M,
                                                  max(1.5, prof.width_m))
    ref0, edges0 = ref, (d_left, d_right)

    def offsets(path: ReferencePath) -> tuple[np.ndarray, np.ndarray]:
        """Lane-edge offsets (d_left, d_right) (n,) [m] measured from ``path``."""
        if path is ref0:
            return edges0
        return rg.corridor_offsets(path.x, path.y, path.theta, segs, MAX_EDGE_OFFSET_M, max(1.5, prof.width_m))[:2]

    ref, points, _ = limit_path_curvature(ref, points, offsets, prof, ds_m, (ego.x_m, ego.y_m))
    goal_fitted = False
    pose_state = goal_region.pose_state()
    if pose_state is not None:
        # fit_goal_pose tests path points against the commonroad shape itself (contains_point)
        region = problem.goal.state_list[pose_state].position
        ref, points, goal_fitted = fit_goal_pose(
            ref, points, offsets, prof, ds_m, (ego.x_m, ego.y_m, ego.theta_rad), region, shape_center(region),
            tuple(float(v) for v in goal_region.orientation_rad[pose_state]),
            kappa_limit=max(float(np.max(np.abs(ref.kappa))), KAPPA_BOUND_FRACTION * prof.kappa_max_per_m))
    blocked: set[int] = set()
    if oncoming:
        own_left, own_right = offsets(ref)
        blocked = rg.blocked_lanelets(network, list(lanelets), states, valid, static,
                                      types == int(ObstacleType.PEDESTRIAN), np.maximum(lengths, widths),
                                      dt, ref, own_left, own_right, ref.project(ego.x_m, ego.y_m)[0],
                                      prof.width_m + 2.0 * PATH_EDGE_CLEARANCE_M)
    if blocked:
        segs = rg.outer_boundary_segments(network, rg.route_lanelet_set(network, list(lanelets), blocked))
    if ref is not ref0 or blocked:  # lane edges measured from the final path
        d_left, d_right, filled = rg.corridor_offsets(ref.x, ref.y, ref.theta, segs, MAX_EDGE_OFFSET_M,
                                                      max(1.5, prof.width_m))
    corridor = Corridor(ref, d_left, d_right)

    goal_s = None
    if goal["center"] is not None:
        goal_s = float(ref.project(*goal["center"])[0])
    v_desired = _desired_speed(goal["velocity"], prof)
    sign_limits = path_sign_speed_limits(network, lanelets, ref.x, ref.y)
    from_sign = np.isfinite(sign_limits)
    speed_limits = np.where(from_sign, sign_limits, float(prof.v_desired_mps))

    for arr in (points, states, valid, static, lengths, widths, types, speed_limits, from_sign):
        arr.setflags(write=False)
    center = None if goal["center"] is None else np.array(goal["center"], dtype=np.float64)
    if center is not None:
        center.setflags(write=False)
    return ScenarioWorld(
        name=name, path=path, profile=prof.name, dt_s=dt, scenario=scenario, planning_problem=problem,
        reference_path=ref, reference_points=points, reference_ds_m=ds_m, corridor=corridor,
        corridor_filled_share=filled, route_source=source, route_lanelet_ids=tuple(int(i) for i in lanelets),
        initial_state=ego, v_desired_mps=v_desired, obstacle_ids=ids, obstacle_states=states,
        obstacle_valid=valid, obstacle_static=static, obstacle_length_m=lengths, obstacle_width_m=widths,
        obstacle_types=types, dropped_obstacles=tracks.dropped, track_repairs=tracks.repairs,
        goal_time_steps=goal["time"],
        has_position_goal=goal["center"] is not None, goal_center_xy=center, goal_s_m=goal_s,
        last_obstacle_step=last_obstacle_step, goal=goal_region,
        centre_line_kappa_max_per_m=float(np.max(np.abs(ref0.kappa))), goal_pose_fitted=goal_fitted,
        speed_limit_mps=speed_limits, speed_limit_from_sign=from_sign,
    )


def _route(fname: str, scenario, problem, ego: EgoState, min_length_m: float):
    """(route lanelet ids, centre polyline (n, 2), source) — see the module docstring."""
    from commonroad_route_planner.reference_path_planner import ReferencePathPlanner
    from commonroad_route_planner.route_planner import RoutePlanner

    network = scenario.lanelet_network
    start_ids = network.find_lanelet_by_position([np.array([ego.x_m, ego.y_m])])[0]
    if not start_ids:
        dist = min((lanelet.polygon.shapely_object.distance(_shapely_point(ego.x_m, ego.y_m))
                    for lanelet in network.lanelets), default=math.inf)
        raise ScenarioError(f"{fname}: the ego starts off the map: its initial position ({ego.x_m:.1f}, "
                            f"{ego.y_m:.1f}) lies on no lanelet (nearest lanelet {dist:.1f} m away)")
    try:
        planner = RoutePlanner(lanelet_network=network, planning_problem=problem, logging_level=logging.CRITICAL)
        routes = planner.plan_routes()
        path_planner = ReferencePathPlanner(lanelet_network=network, planning_problem=problem, routes=routes,
                                            logging_level=logging.CRITICAL)
        route = path_planner.plan_shortest_reference_path(retrieve_shortest=True,
                                                          consider_least_lance_changes=True)
        centre = np.asarray(route.reference_path, dtype=np.float64)
        kind = getattr(getattr(route, "type_of_route", None), "value", None)
        has_goal_lanelets = bool(getattr(planner, "_ids_lanelets_goal", []))
        source = "route-planner" if (kind != "survival" and has_goal_lanelets) else "route-planner-survival"
        if centre.ndim == 2 and centre.shape[0] >= 2 and np.isfinite(centre).all():
            return list(route.lanelet_ids), centre, source
    except Exception:  # the route planner raises bare ValueErrors/KeyErrors on unroutable maps
        pass
    lanelets = rg.successor_route(network, list(start_ids), ego.theta_rad, min_length_m)
    if not lanelets:
        raise ScenarioError(f"{fname}: no route from the ego's lanelet")
    centre = rg.concatenated_centerline(network, lanelets)
    if rg.cumulative_length(centre)[-1] < 1.0:
        raise ScenarioError(f"{fname}: no route: the lanelets ahead of the ego are shorter than 1 m")
    return lanelets, centre, "successor-fallback"


def _extend_along_successors(network, lanelets: list[int], centre: np.ndarray, s_end: float):
    """Route and centre line continued along the last lanelet's successors when shorter than ``s_end``.

    The route planner stops at the goal lanelet; the road usually goes on, and following it beats a straight
    extension (which ``fit_path_window`` still adds where the network ends).
    """
    deficit = s_end - rg.cumulative_length(centre)[-1]
    last = network.find_lanelet_by_id(lanelets[-1]) if lanelets else None
    if deficit <= 0 or last is None or not last.successor:
        return lanelets, centre
    heading = math.atan2(centre[-1, 1] - centre[-2, 1], centre[-1, 0] - centre[-2, 0])
    extra = [i for i in rg.successor_route(network, list(last.successor), heading, deficit) if i not in lanelets]
    if not extra:
        return lanelets, centre
    tail = rg.concatenated_centerline(network, extra)
    if np.linalg.norm(tail[0] - centre[-1]) > 1.0:  # the route's end is not where its successor starts
        return lanelets, centre
    if np.linalg.norm(tail[0] - centre[-1]) < 1e-6:
        tail = tail[1:]
    return lanelets + extra, np.vstack((centre, tail))


def _shapely_point(x: float, y: float):
    import shapely.geometry
    return shapely.geometry.Point(x, y)


def _desired_speed(velocity: tuple[float, float] | None, prof: EgoProfile) -> float:
    """Middle of the goal's velocity interval clipped to [0, v_max]; the profile default without one."""
    if velocity is None:
        return float(prof.v_desired_mps)
    lo = min(max(velocity[0], 0.0), prof.v_max_mps)
    hi = min(max(velocity[1], 0.0), prof.v_max_mps)
    return float(0.5 * (lo + hi))


__all__ = ["ScenarioError", "ScenarioWorld", "load_scenario", "BEHIND_EGO_M", "SELF_MATCH_TOLERANCE",
           "CORRIDOR_INCLUDE_ONCOMING", "KAPPA_BOUND_FRACTION", "PATH_EDGE_CLEARANCE_M"]
