"""The one goal parser (trainer/goal_parser.py): commonroad-io goals -> GoalRegion, and the parsed goal's checks
against commonroad's own ``GoalRegion.is_reached`` on crafted goals of every shape kind."""

from __future__ import annotations

import math

import numpy as np
import pytest
from commonroad.common.util import AngleInterval, Interval
from commonroad.geometry.shape import Circle, Polygon, Rectangle, ShapeGroup
from commonroad.planning.goal import GoalRegion as CrGoalRegion
from commonroad.planning.planning_problem import PlanningProblem
from commonroad.scenario.state import CustomState, InitialState

from mhhtof.trainer.goal_parser import parse_goal
from mhhtof.trainer.termination import goal_bounding_circles


def _problem(*goal_states) -> PlanningProblem:
    init = InitialState(time_step=0, position=np.array([0.0, 0.0]), orientation=0.0, velocity=5.0,
                        acceleration=0.0, yaw_rate=0.0, slip_angle=0.0)
    return PlanningProblem(1, init, CrGoalRegion(list(goal_states)))


def _mixed() -> PlanningProblem:
    group = ShapeGroup([Rectangle(4.0, 2.0, np.array([20.0, 0.0]), 0.3),
                        Polygon(np.array([[30.0, -1.0], [34.0, -1.0], [33.0, 2.0]]))])
    return _problem(
        CustomState(time_step=Interval(10, 20), position=group, velocity=Interval(2.0, 6.0)),
        CustomState(time_step=Interval(15, 31), position=Circle(3.0, np.array([50.0, 1.0])),
                    orientation=AngleInterval(-0.4, 0.6)),
        CustomState(time_step=Interval(40, 41)))


def test_fields_of_a_mixed_goal():
    goal = parse_goal(_mixed())
    assert goal.n_states == 3 and goal.time_steps.tolist() == [[10, 20], [15, 31], [40, 41]]
    assert goal.time_window == (10, 41) and goal.velocity_interval == (2.0, 6.0)
    assert goal.pose_state() == 1 and goal.has_position
    assert goal.polygon_state.tolist() == [0, 0] and np.diff(goal.polygon_offsets).tolist() == [4, 3]
    assert goal.circles.tolist() == [[50.0, 1.0, 3.0, 1.0]]
    # a group's centre: the mean of its parts' centres (commonroad's)
    poly_centre = np.asarray(Polygon(np.array([[30.0, -1.0], [34.0, -1.0], [33.0, 2.0]])).center)
    assert goal.center == pytest.approx(tuple(0.5 * (np.array([20.0, 0.0]) + poly_centre)))
    assert goal_bounding_circles(_mixed()) is None  # state 2 has no position


def test_the_parsed_goal_agrees_with_commonroad():
    problem = _mixed()
    goal = parse_goal(problem)
    rng = np.random.default_rng(7)
    hits = 0
    for _ in range(600):
        x, y = np.array([(20.0, 0.0), (32.0, 0.0), (50.0, 1.0)][rng.integers(3)]) + rng.normal(0.0, 2.0, 2)
        theta, v, t = rng.uniform(-math.pi, math.pi), rng.uniform(0.0, 8.0), int(rng.integers(8, 34))
        state = CustomState(position=np.array([x, y]), velocity=v, orientation=theta, time_step=t)
        expected = bool(problem.goal.is_reached(state))
        assert goal.reached(x, y, theta, v, t) == expected, (x, y, theta, v, t)
        hits += expected
    assert hits > 20


def test_a_fractional_time_interval_is_widened_to_whole_steps():
    goal = parse_goal(_problem(CustomState(time_step=Interval(15.4, 30.2), position=Circle(3.0, np.array([50.0, 1.0])))))
    assert goal.time_steps.tolist() == [[15, 31]] and goal.reached(50.0, 1.0, 0.0, 1.0, 15)
