"""When an episode ends, and why (SPEC §9), checked with commonroad-drivability-checker.

Per step, at the ego's new state at scenario time step t, in this order:

1. collision with an obstacle — ``cc.time_slice(t).collide(ego)``: one time step only. (``cc.collide(ego)``
   with a plain shape tests every time step of every obstacle and reports a collision at t0 in most files —
   see the scenarios' NOTES.md.)
2. collision with the road boundary — ``create_road_boundary_obstacle(scenario, method='obb_rectangles')``,
   which detects crossing the road edge. Its rectangles also line the gaps between lanelets that do not quite
   touch (slivers and cracks a few centimetres wide inside the road: 4–28 rectangles in 15 of the 33 files
   here, e.g. in the middle of USA_Lanker-1_2's intersection), where a car on its lane would "hit" them. A
   hit is therefore confirmed against the road itself: it counts when the footprint is not inside the union
   of the lanelets with gaps narrower than 2 * ``GAP_CLOSING_M`` closed (a morphological closing);
   ``overruled_boundary_hits`` counts the hits that were not confirmed;
3. off-road — the ego's reference point lies in no lanelet (``find_lanelet_by_position``) nor in a closed gap
   between lanelets, which catches an ego that is already entirely off the road (the boundary check does not).
   A point strictly inside one of the lanelet polygons that ``find_lanelet_by_position`` searches is on a lanelet
   whatever that search's 1e-15 m tolerance: that common case is answered by one vectorised, prepared
   point-in-polygon test on copies of those polygons (``shapely.contains_xy``), every other point by
   ``find_lanelet_by_position`` itself, so the verdict is the same (for speed only);
4. goal reached — the planning problem's own goal check (time included);
5. no feasible trajectory for ``no_feasible_cycles`` consecutive planning cycles;
6. late arrival — within the grace period after the goal's window (``late_grace_steps`` steps after its last
   step, from ``EnvConfig.late_arrival_grace_s``, default 2 s) every goal condition but the time holds
   (``goal_met_except_time``: position, heading, speed): the ego got there, but late;
7. timeout — the grace period is over (t >= last goal step + ``late_grace_steps``) without reaching the goal.

Late arrival needs the grace period: the goal check (4) already tests every condition inside the window, so at
the window's last step "all but the time" is the same test and cannot pass where (4) failed; an ego that
arrives a little late has to be allowed to go on. Without a grace (``late_grace_steps=0``) an episode times
out at the window's last step and late arrival cannot happen. The reference path needs no extension for it:
it runs one horizon at v_max plus 10 m beyond the farthest point reachable by the window's end
(``scenario_adapter``), and past its end the planner continues it straight (``kernels/frenet.py``).

Each sets ``terminated``; the checker never truncates (``EpisodeStatus.truncated`` is always False): the
environment's own step limit is the only truncation (``env.py``, reason "step_limit"), so a value bootstrap
sees the difference gymnasium asks for.

The end of the obstacle data is no reason to stop (SPEC §9 as amended for issue 8; it used to truncate the
episode with reason "end_of_data"): CommonRoad defines an obstacle as absent after its last state, and
commonroad-drivability-checker's time-variant objects collide with nothing after their last step, so past the
data only the static obstacles and the road remain to check against, until the goal, a collision, off-road,
no feasible trajectory or the timeout ends the episode.

The ego footprint: the profile's rectangle (``pycrcc.RectOBB`` at the vehicle centre, CommonRoad's state
convention) or, for a disc profile, a ``pycrcc.Circle``.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Iterable
from typing import NamedTuple

import numpy as np

from mhhtof.runtime.profiles import EgoProfile

GoalCheck = Callable[[float, float, float, float, int], bool]

#: Gaps between lanelets narrower than twice this are closed before confirming a road-boundary hit [m].
GAP_CLOSING_M = 0.25


def closed_road_polygon(scenario: object, closing_m: float = GAP_CLOSING_M) -> object:
    """The union of the lanelet polygons (made valid first: USA_Peach-2_1 has self-touching ones) with gaps
    narrower than 2 * closing_m closed (buffer out, then in, with mitred corners); a prepared shapely geometry."""
    import shapely
    from shapely.ops import unary_union
    from shapely.validation import make_valid

    lanelets = scenario.lanelet_network.lanelets  # type: ignore[attr-defined]
    road = unary_union([make_valid(lanelet.polygon.shapely_object) for lanelet in lanelets])
    closed = road.buffer(closing_m, join_style="mitre").buffer(-closing_m, join_style="mitre")
    shapely.prepare(closed)
    return closed


def goal_bounding_circles(planning_problem: object) -> list[tuple[float, float, float]] | None:
    """(x, y, radius) [m] of circles around every goal region, or None when some goal state has no position.

    Lets the "every goal condition but the time" test skip commonroad's goal check (~20-90 us, shapely)
    while the ego is clearly outside every region; the check itself stays the exact one. The circles are the
    parsed goal's (``goal_parser.parse_goal``, ``GoalRegion.bounding_circles``); a loaded world has them in
    ``world.goal``.
    """
    from mhhtof.trainer.goal_parser import parse_goal
    return parse_goal(planning_problem).bounding_circles()


def create_obstacle_collision_checker(scenario: object, exclude_ids: Iterable[int] = ()) -> object:
    """A ``pycrcc.CollisionChecker`` of the scenario's dynamic and static obstacles, without ``exclude_ids``.

    Same construction as commonroad_dc's ``create_collision_checker(scenario)`` (one time-variant object per
    dynamic obstacle, one shape group of the static ones), with the option of leaving obstacles out — e.g.
    the ego's own duplicate in OSC_PedestrianCollision-1_1.
    """
    import commonroad_dc.pycrcc as pycrcc
    from commonroad_dc.collision.collision_detection.pycrcc_collision_dispatch import (
        create_collision_checker, create_collision_object)

    excluded = {int(i) for i in exclude_ids}
    if not excluded:
        return create_collision_checker(scenario)
    checker = pycrcc.CollisionChecker()
    for obstacle in scenario.dynamic_obstacles:  # type: ignore[attr-defined]
        if obstacle.obstacle_id not in excluded:
            checker.add_collision_object(create_collision_object(obstacle))
    statics = pycrcc.ShapeGroup()
    for obstacle in scenario.static_obstacles:  # type: ignore[attr-defined]
        if obstacle.obstacle_id in excluded:
            continue
        shape = create_collision_object(obstacle)
        for part in (shape.unpack() if isinstance(shape, pycrcc.ShapeGroup) else [shape]):
            statics.add_shape(part)
    checker.add_collision_object(statics)
    return checker


def create_road_boundary(scenario: object) -> object | None:
    """The road boundary as a ``pycrcc.ShapeGroup`` of oriented rectangles, or None when it cannot be built."""
    from commonroad_dc.boundary.boundary import create_road_boundary_obstacle

    try:
        _, boundary = create_road_boundary_obstacle(scenario, method="obb_rectangles")
    except Exception as error:  # commonroad_dc raises assorted errors on odd lanelet networks
        warnings.warn(f"road boundary could not be built ({type(error).__name__}: {error}); "
                      "only the off-road check guards the road edge", RuntimeWarning, stacklevel=2)
        return None
    return boundary


class EpisodeStatus(NamedTuple):
    """The result of one ``EpisodeChecker.check``."""

    terminated: bool
    truncated: bool
    reason: str
    """"" while running; else one of collision, road_boundary, off_road, goal_reached, no_feasible,
    late_arrival, timeout."""
    goal_reached: bool
    collision: bool
    """Obstacle or road-boundary collision."""
    off_road: bool
    timeout: bool
    """The grace period after the goal's window is over without reaching the goal."""
    late_arrival: bool
    """Every goal condition but the time met within the grace period after the window (not a timeout)."""
    no_feasible_limit: bool


class EpisodeChecker:
    """Termination checks for one scenario; build once per scenario (construction costs a few ms)."""

    def __init__(self, scenario: object, profile: EgoProfile, goal_check: GoalCheck,
                 goal_time_steps: tuple[int, int], *, exclude_obstacle_ids: Iterable[int] = (),
                 no_feasible_cycles: int = 5, check_road_boundary: bool = True,
                 goal_circles: list[tuple[float, float, float]] | None = None, late_grace_steps: int = 0) -> None:
        import commonroad_dc.pycrcc as pycrcc

        if not (isinstance(no_feasible_cycles, int) and no_feasible_cycles >= 1):
            raise ValueError(f"no_feasible_cycles must be an int >= 1, got {no_feasible_cycles!r}")
        if not (isinstance(late_grace_steps, int) and not isinstance(late_grace_steps, bool)
                and late_grace_steps >= 0):
            raise ValueError(f"late_grace_steps must be an int >= 0, got {late_grace_steps!r}")
        start, end = (int(goal_time_steps[0]), int(goal_time_steps[1]))
        if end < start:
            raise ValueError(f"goal_time_steps must be (start, end) with end >= start, got {goal_time_steps!r}")
        self._pycrcc = pycrcc
        self.scenario = scenario
        self.profile = profile
        self.goal_check = goal_check
        self.goal_start_step, self.goal_end_step = start, end
        self.no_feasible_cycles = no_feasible_cycles
        #: Steps after the goal's last step during which reaching the goal counts as a late arrival.
        self.late_grace_steps = late_grace_steps
        self.obstacle_checker = create_obstacle_collision_checker(scenario, exclude_obstacle_ids)
        self.road_boundary = create_road_boundary(scenario) if check_road_boundary else None
        self.lanelet_network = scenario.lanelet_network  # type: ignore[attr-defined]
        self._lanelet_interiors = _prepared_lanelet_polygons(self.lanelet_network)
        self.goal_circles = goal_circles
        self._closed_road = None  # built on the first road-boundary hit (tens of ms)
        #: Road-boundary hits not confirmed by the closed road polygon since the last reset.
        self.overruled_boundary_hits = 0
        self.no_feasible_count = 0
        #: Time spent in the commonroad checks since the last reset [ns] (for the benchmark's breakdown).
        self.time_ns_collision = 0

    def reset(self) -> None:
        self.no_feasible_count = 0
        self.time_ns_collision = 0
        self.overruled_boundary_hits = 0

    def footprint(self, x: float, y: float, theta: float) -> object:
        """The ego's collision shape at (x, y, theta)."""
        p = self.profile
        if p.disc:
            return self._pycrcc.Circle(p.circle_radius_m, x, y)
        return self._pycrcc.RectOBB(p.half_length_m, p.half_width_m, theta, x, y)

    def collides_with_obstacle(self, shape: object, time_step: int) -> bool:
        return bool(self.obstacle_checker.time_slice(int(time_step)).collide(shape))

    def footprint_polygon(self, x: float, y: float, theta: float) -> object:
        """The ego's footprint as a shapely geometry (for confirming boundary hits)."""
        import shapely

        p = self.profile
        if p.disc:
            return shapely.Point(x, y).buffer(p.circle_radius_m, quad_segs=8)
        c, s = np.cos(theta), np.sin(theta)
        hl, hw = p.half_length_m, p.half_width_m
        corners = [(x + c * u - s * v, y + s * u + c * v) for u, v in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))]
        return shapely.Polygon(corners)

    def crosses_road_boundary(self, shape: object, x: float, y: float, theta: float) -> bool:
        """commonroad's road-boundary hit, confirmed by the footprint leaving the closed road (module doc)."""
        if self.road_boundary is None or not self.road_boundary.collide(shape):
            return False
        closed = self._closed_road_or_false()
        if closed is False or not closed.contains(self.footprint_polygon(x, y, theta)):
            return True
        self.overruled_boundary_hits += 1
        return False

    def is_off_road(self, x: float, y: float) -> bool:
        """The reference point lies on no lanelet — nor in a gap between lanelets the closing fills."""
        if self.on_lanelet(x, y):
            return False
        closed = self._closed_road_or_false()
        if closed is False:
            return True
        import shapely
        return not closed.contains(shapely.Point(x, y))

    def on_lanelet(self, x: float, y: float) -> bool:
        """commonroad's ``find_lanelet_by_position`` finds a lanelet at (x, y) (the strict-interior shortcut of
        the module docstring first)."""
        interiors = self._lanelet_interiors
        if interiors is not None:
            import shapely
            if shapely.contains_xy(interiors, x, y).any():
                return True
        return bool(self.lanelet_network.find_lanelet_by_position([np.array([x, y])])[0])

    def _closed_road_or_false(self) -> object:
        if self._closed_road is None:
            try:
                self._closed_road = closed_road_polygon(self.scenario)
            except Exception:  # shapely could not build the union: keep commonroad's verdicts
                self._closed_road = False
        return self._closed_road

    def goal_met_except_time(self, x: float, y: float, theta: float, v: float) -> bool:
        """Every goal condition holds when the time is taken to lie inside the goal's window."""
        if self.goal_circles is not None and not any(
                (x - cx) ** 2 + (y - cy) ** 2 <= r * r for cx, cy, r in self.goal_circles):
            return False  # outside every goal region's bounding circle: the exact check would say no
        return bool(self.goal_check(x, y, theta, v, self.goal_end_step))

    def check(self, x: float, y: float, theta: float, v: float, time_step: int,
              plan_feasible: bool = True) -> EpisodeStatus:
        """Check the ego's state at scenario step ``time_step``; ``plan_feasible`` False after a NO_FEASIBLE cycle."""
        self.no_feasible_count = 0 if plan_feasible else self.no_feasible_count + 1
        if not all(np.isfinite((x, y, theta, v))):
            # A broken state cannot be checked against the world: count it as leaving the road.
            return EpisodeStatus(True, False, "off_road", False, False, True, False, False, False)
        t0 = time.perf_counter_ns()
        shape = self.footprint(x, y, theta)
        hit_obstacle = self.collides_with_obstacle(shape, time_step)
        hit_boundary = (not hit_obstacle) and self.crosses_road_boundary(shape, x, y, theta)
        off_road = (not hit_obstacle) and (not hit_boundary) and self.is_off_road(x, y)
        self.time_ns_collision += time.perf_counter_ns() - t0
        if hit_obstacle or hit_boundary:
            reason = "collision" if hit_obstacle else "road_boundary"
            return EpisodeStatus(True, False, reason, False, True, False, False, False, False)
        if off_road:
            return EpisodeStatus(True, False, "off_road", False, False, True, False, False, False)
        # The goal check requires the time inside the goal's window: skip it (it is slow) outside.
        if self.goal_start_step <= time_step <= self.goal_end_step and self.goal_check(x, y, theta, v,
                                                                                       int(time_step)):
            return EpisodeStatus(True, False, "goal_reached", True, False, False, False, False, False)
        if self.no_feasible_count >= self.no_feasible_cycles:
            return EpisodeStatus(True, False, "no_feasible", False, False, False, False, False, True)
        if time_step > self.goal_end_step and self.goal_met_except_time(x, y, theta, v):
            return EpisodeStatus(True, False, "late_arrival", False, False, False, False, True, False)
        if time_step >= self.goal_end_step + self.late_grace_steps:
            return EpisodeStatus(True, False, "timeout", False, False, False, True, False, False)
        return EpisodeStatus(False, False, "", False, False, False, False, False, False)


def _prepared_lanelet_polygons(lanelet_network: object) -> np.ndarray | None:
    """Prepared copies (bit-identical coordinates) of the polygons ``find_lanelet_by_position`` searches: the
    geometries of the lanelet network's spatial index; None when it has none (every point then takes the
    search)."""
    import shapely

    tree = getattr(lanelet_network, "_strtee", None)
    geometries = getattr(tree, "geometries", None)
    if geometries is None or len(geometries) == 0:
        return None
    polygons = np.asarray([g for g in geometries if isinstance(g, shapely.Polygon)], dtype=object)
    if polygons.size == 0:
        return None
    copies = shapely.from_wkb(shapely.to_wkb(polygons))
    shapely.prepare(copies)
    return copies


__all__ = ["EpisodeChecker", "EpisodeStatus", "goal_bounding_circles", "closed_road_polygon", "GAP_CLOSING_M", "create_obstacle_collision_checker", "create_road_boundary"]
