"""Termination (SPEC §9) on tiny constructed scenarios: collision, road boundary, off-road, goal, timeout — each
ends the episode with the right terminated/truncated flag; the end of the obstacle data ends nothing."""

from __future__ import annotations

import numpy as np
import pytest
from commonroad.scenario.state import CustomState

from crafted_scenarios import add_moving_car, add_static_car, planning_problem, straight_scenario
from mhhtof.runtime.profiles import PEDESTRIAN, VEHICLE
from mhhtof.trainer.termination import EpisodeChecker


def _checker(scenario, problems, profile=VEHICLE, exclude=(), late_grace_steps=0):
    problem = next(iter(problems.planning_problem_dict.values()))

    def goal_check(x, y, theta, v, t):
        state = CustomState(position=np.array([x, y]), orientation=theta, velocity=v, time_step=int(t))
        return problem.goal.is_reached(state)

    interval = problem.goal.state_list[0].time_step
    return EpisodeChecker(scenario, profile, goal_check, (interval.start, interval.end), exclude_obstacle_ids=exclude,
                          late_grace_steps=late_grace_steps)


def test_free_road_keeps_running():
    checker = _checker(straight_scenario(), planning_problem(150.0, (40, 50)))
    status = checker.check(12.0, 0.0, 0.0, 5.0, 3)
    assert not status.terminated and not status.truncated and status.reason == ""


def test_static_obstacle_collision_terminates():
    scenario = straight_scenario()
    add_static_car(scenario, 20.0)
    checker = _checker(scenario, planning_problem(150.0, (40, 50)))
    assert not checker.check(12.0, 0.0, 0.0, 5.0, 1).terminated  # 8 m apart, footprints 4.5 m long
    status = checker.check(17.0, 0.0, 0.0, 5.0, 2)
    assert status.terminated and not status.truncated and status.collision and status.reason == "collision"


def test_dynamic_obstacle_is_checked_at_its_own_time_step():
    scenario = straight_scenario()
    add_moving_car(scenario, 30.0, 10.0, 60)  # at x = 30 + k m at step k
    checker = _checker(scenario, planning_problem(150.0, (40, 50)))
    # the car is at x=50 at step 20: the ego at x=50 collides at step 20 but not at step 0 (car at 30)
    assert checker.check(50.0, 0.0, 0.0, 5.0, 20).collision
    assert not checker.check(50.0, 0.0, 0.0, 5.0, 0).terminated


def test_excluded_obstacle_does_not_collide():
    scenario = straight_scenario()
    add_static_car(scenario, 20.0, obstacle_id=201)
    checker = _checker(scenario, planning_problem(150.0, (40, 50)), exclude=[201])
    assert not checker.check(20.0, 0.0, 0.0, 5.0, 1).terminated


def test_road_boundary_and_off_road():
    checker = _checker(straight_scenario(), planning_problem(150.0, (40, 50)))
    crossing = checker.check(30.0, 2.0, 0.0, 5.0, 1)  # half the car over the left edge
    assert crossing.terminated and crossing.collision and crossing.reason == "road_boundary"
    gone = checker.check(30.0, 30.0, 0.0, 5.0, 1)  # entirely off the road
    assert gone.terminated and gone.off_road and not gone.collision


def test_goal_reached_terminates():
    checker = _checker(straight_scenario(), planning_problem(12.0, (0, 50)))  # goal around the start
    status = checker.check(12.0, 0.0, 0.0, 5.0, 1)
    assert status.terminated and not status.truncated and status.goal_reached


def test_goal_position_before_its_window_does_not_count():
    checker = _checker(straight_scenario(), planning_problem(12.0, (20, 50)))
    status = checker.check(12.0, 0.0, 0.0, 5.0, 5)
    assert not status.terminated and not status.goal_reached


def test_timeout_terminates_and_late_arrival_is_told_apart():
    checker = _checker(straight_scenario(), planning_problem(100.0, (0, 5)))
    status = checker.check(20.0, 0.0, 0.0, 5.0, 5)  # last goal step reached far from the goal, no grace period
    assert status.terminated and not status.truncated and status.timeout and not status.late_arrival
    late = _checker(straight_scenario(), planning_problem(22.0, (0, 5)))
    status = late.check(22.0, 0.0, 0.0, 5.0, 6)  # at the goal, one step too late
    assert status.terminated and status.late_arrival and not status.timeout and not status.goal_reached
    assert status.reason == "late_arrival"


def test_late_arrival_grace_period():
    """Issue 9: with a grace period of g steps the episode goes on after the window's last step; reaching the goal
    region within it is a late arrival, after it (or never) a timeout."""
    checker = _checker(straight_scenario(), planning_problem(100.0, (0, 5)), late_grace_steps=20)
    for step in (5, 6, 24):  # at the window's end and in the grace period, short of the goal: running
        status = checker.check(60.0, 0.0, 0.0, 5.0, step)
        assert not status.terminated and not status.truncated and status.reason == "", step
    status = checker.check(100.0, 0.0, 0.0, 5.0, 25)  # the grace period's last step, in the goal region
    assert status.terminated and status.late_arrival and not status.timeout and status.reason == "late_arrival"
    status = checker.check(60.0, 0.0, 0.0, 5.0, 25)  # ... still short of it
    assert status.terminated and status.timeout and not status.late_arrival and status.reason == "timeout"
    # inside the window the goal check wins: a goal, not a late arrival
    assert checker.check(100.0, 0.0, 0.0, 5.0, 5).goal_reached
    with pytest.raises(ValueError, match="late_grace_steps"):
        _checker(straight_scenario(), planning_problem(100.0, (0, 5)), late_grace_steps=-1)


def test_end_of_obstacle_data_ends_nothing():
    """An obstacle is absent after its last state (CommonRoad): past the data only static obstacles collide,
    and the episode runs on until the goal or the timeout (SPEC §9, issue 8)."""
    scenario = straight_scenario()
    add_moving_car(scenario, 30.0, 10.0, 30)  # x = 30 + k m at step k, last state at step 30 (x = 60)
    add_static_car(scenario, 120.0, obstacle_id=201)
    checker = _checker(scenario, planning_problem(150.0, (0, 500)))
    assert checker.check(60.0, 0.0, 0.0, 5.0, 30).collision  # on its last state
    for step in (31, 40, 499):  # past its data: no car there, nothing truncates
        status = checker.check(60.0, 0.0, 0.0, 5.0, step)
        assert not status.terminated and not status.truncated and status.reason == "", step
    assert checker.check(118.0, 0.0, 0.0, 5.0, 200).collision  # the static car stays
    assert checker.check(150.0, 0.0, 0.0, 5.0, 300).goal_reached
    status = checker.check(100.0, 0.0, 0.0, 5.0, 500)
    assert status.terminated and not status.truncated and status.timeout


def test_no_feasible_cycles_terminate():
    checker = _checker(straight_scenario(), planning_problem(150.0, (40, 50)))
    for step in range(1, 5):
        assert not checker.check(20.0, 0.0, 0.0, 5.0, step, plan_feasible=False).terminated
    status = checker.check(20.0, 0.0, 0.0, 5.0, 5, plan_feasible=False)
    assert status.terminated and status.no_feasible_limit
    checker.reset()
    assert not checker.check(20.0, 0.0, 0.0, 5.0, 6, plan_feasible=False).terminated


def test_pedestrian_disc_footprint():
    scenario = straight_scenario()
    add_static_car(scenario, 20.0)
    checker = _checker(scenario, planning_problem(150.0, (40, 50)), profile=PEDESTRIAN)
    assert not checker.check(17.3, 0.0, 0.0, 1.0, 1).terminated  # disc front 17.65, car rear 17.75
    assert not checker.check(17.3, 0.0, 1.5, 1.0, 2).terminated  # a disc has no heading
    assert checker.check(17.5, 0.0, 0.0, 1.0, 3).collision  # disc front 17.85


def test_non_finite_state_ends_the_episode():
    checker = _checker(straight_scenario(), planning_problem(150.0, (40, 50)))
    status = checker.check(float("nan"), 0.0, 0.0, 5.0, 1)
    assert status.terminated and status.off_road


def test_rejects_bad_arguments():
    scenario, problems = straight_scenario(), planning_problem(150.0, (40, 50))
    with pytest.raises(ValueError, match="goal_time_steps"):
        EpisodeChecker(scenario, VEHICLE, lambda *a: False, (10, 5))
    with pytest.raises(ValueError, match="no_feasible_cycles"):
        EpisodeChecker(scenario, VEHICLE, lambda *a: False, (0, 5), no_feasible_cycles=0)
    with pytest.raises(TypeError):  # the former last_obstacle_step argument is gone, not read as exclusions
        EpisodeChecker(scenario, VEHICLE, lambda *a: False, (0, 5), 50)


def test_goal_bounding_circles_cover_the_region():
    from mhhtof.trainer.termination import goal_bounding_circles

    problems = planning_problem(50.0, (0, 5), goal_length_m=10.0)
    problem = next(iter(problems.planning_problem_dict.values()))
    (cx, cy, r), = goal_bounding_circles(problem)
    assert (cx, cy) == pytest.approx((50.0, 0.0)) and r == pytest.approx(np.hypot(5.0, 2.0), abs=1e-5)
    timeless = next(iter(planning_problem(None, (0, 5)).planning_problem_dict.values()))
    assert goal_bounding_circles(timeless) is None
    checker = _checker(straight_scenario(), problems)
    checker.goal_circles = goal_bounding_circles(problem)
    assert checker.goal_met_except_time(52.0, 0.0, 0.0, 5.0)
    assert not checker.goal_met_except_time(70.0, 0.0, 0.0, 5.0)


def test_gap_between_lanelets_is_no_road_edge():
    from crafted_scenarios import two_lanes_with_gap

    checker = _checker(two_lanes_with_gap(0.05), planning_problem(150.0, (40, 50)))
    assert checker.road_boundary.collide(checker.footprint(30.0, 1.9, 0.0))  # commonroad sees the gap's edges
    status = checker.check(30.0, 1.9, 0.0, 5.0, 1)  # straddling the 5 cm gap
    assert not status.terminated and checker.overruled_boundary_hits == 1
    assert not checker.check(30.0, 2.02, 0.0, 5.0, 2).terminated  # centre inside the gap: still on the road
    status = checker.check(30.0, 5.6, 0.0, 5.0, 3)  # over the outer edge at y = 6.05
    assert status.terminated and status.reason == "road_boundary"


def test_circular_goal_is_bounded_by_its_radius():
    """commonroad-io 2024.3's Circle.shapely_object is a disc of half the radius: the bounding circle (and with it
    the late-arrival check) must come from the radius itself."""
    from commonroad.common.util import Interval
    from commonroad.geometry.shape import Circle
    from commonroad.planning.goal import GoalRegion
    from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
    from commonroad.scenario.state import InitialState

    from mhhtof.trainer.termination import goal_bounding_circles

    init = InitialState(time_step=0, position=np.array([10.0, 0.0]), orientation=0.0, velocity=5.0,
                        acceleration=0.0, yaw_rate=0.0, slip_angle=0.0)
    goal = GoalRegion([CustomState(time_step=Interval(0, 5), position=Circle(4.0, np.array([50.0, 0.0])))])
    problems = PlanningProblemSet([PlanningProblem(1, init, goal)])
    problem = next(iter(problems.planning_problem_dict.values()))
    (cx, cy, r), = goal_bounding_circles(problem)
    assert (cx, cy) == pytest.approx((50.0, 0.0)) and r == pytest.approx(4.0 * np.sqrt(2.0), abs=1e-5)
    checker = _checker(straight_scenario(), problems)
    checker.goal_circles = goal_bounding_circles(problem)
    assert checker.goal_met_except_time(53.5, 0.0, 0.0, 5.0)  # 3.5 m from the centre: inside the 4 m circle
    status = checker.check(53.5, 0.0, 0.0, 5.0, 6)
    assert status.late_arrival and not status.timeout


def _on_lanelet_cases(checker, rng, n_random: int) -> list[tuple[float, float]]:
    """Random points over the road's bounding box and beyond, every polygon vertex and edge midpoint (the
    points where a tolerance could matter), and points a hair inside and outside the edges."""
    network = checker.lanelet_network
    polys = [lanelet.polygon.shapely_object for lanelet in network.lanelets]
    bounds = np.array([p.bounds for p in polys])
    lo, hi = bounds[:, :2].min(axis=0) - 5.0, bounds[:, 2:].max(axis=0) + 5.0
    points = [tuple(p) for p in rng.uniform(lo, hi, (n_random, 2))]
    for poly in polys:
        ring = np.asarray(poly.exterior.coords)
        mids = 0.5 * (ring[1:] + ring[:-1])
        points.extend(map(tuple, ring))
        points.extend(map(tuple, mids))
        centre = np.asarray(poly.centroid.coords[0])
        for eps in (1e-15, 1e-12, 1e-9):
            points.extend(map(tuple, mids + eps * (centre - mids)))
            points.extend(map(tuple, mids - eps * (centre - mids)))
    return points


def test_on_lanelet_shortcut_is_find_lanelet_by_position():
    from crafted_scenarios import two_lanes_with_gap

    checker = _checker(two_lanes_with_gap(0.05), planning_problem(150.0, (40, 50)))
    assert checker._lanelet_interiors is not None
    rng = np.random.default_rng(0)
    for x, y in _on_lanelet_cases(checker, rng, 3000):
        assert checker.on_lanelet(x, y) == bool(checker.lanelet_network.find_lanelet_by_position(
            [np.array([x, y])])[0]), (x, y)


@pytest.mark.parametrize("name", ["ZAM_Tjunction-1_119_T-1", "USA_Lanker-1_2_T-1", "DEU_Flensburg-22_1_T-1",
                                  "GRC_NeaSmyrni-98_1_T-1"])
def test_on_lanelet_shortcut_on_real_roads(scenarios_dir, name):
    from mhhtof.trainer.scenario_adapter import load_scenario

    world = load_scenario(scenarios_dir / f"{name}.xml", "vehicle")
    checker = EpisodeChecker(world.scenario, VEHICLE, world.goal_reached, world.goal_time_steps)
    rng = np.random.default_rng(1)
    hits = 0
    for x, y in _on_lanelet_cases(checker, rng, 2000):
        found = bool(checker.lanelet_network.find_lanelet_by_position([np.array([x, y])])[0])
        assert checker.on_lanelet(x, y) == found, (name, x, y)
        hits += found
    assert hits > 100  # the cases include points on the road
