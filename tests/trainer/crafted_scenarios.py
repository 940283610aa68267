"""Tiny CommonRoad scenarios built in code for the trainer's tests (no files from outside the repository).

One straight lanelet along +x (4 m wide, 200 m long), the ego at x = 10 m heading +x, optional obstacles and a
goal chosen by the test. ``write_scenario`` saves one as CommonRoad XML, so the environment's loader is
exercised end to end.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile
from commonroad.common.util import Interval
from commonroad.geometry.shape import Rectangle
from commonroad.planning.goal import GoalRegion
from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
from commonroad.prediction.prediction import TrajectoryPrediction
from commonroad.scenario.lanelet import Lanelet, LaneletNetwork, LaneletType
from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType, StaticObstacle
from commonroad.scenario.scenario import Scenario, ScenarioID
from commonroad.scenario.state import CustomState, InitialState, KSState
from commonroad.scenario.trajectory import Trajectory

LANE_LENGTH_M = 200.0
LANE_HALF_WIDTH_M = 2.0
EGO_X_M = 10.0


def straight_scenario(name: str = "ZAM_Crafted-1_1_T-1") -> Scenario:
    """A scenario with one straight lanelet from x=0 to x=200 m, y in [-2, 2] m; an empty obstacle list."""
    scenario = Scenario(dt=0.1, scenario_id=ScenarioID.from_benchmark_id(name, "2020a"))
    xs = np.linspace(0.0, LANE_LENGTH_M, 41)
    lanelet = Lanelet(left_vertices=np.column_stack((xs, np.full_like(xs, LANE_HALF_WIDTH_M))),
                      center_vertices=np.column_stack((xs, np.zeros_like(xs))),
                      right_vertices=np.column_stack((xs, np.full_like(xs, -LANE_HALF_WIDTH_M))),
                      lanelet_id=100, lanelet_type={LaneletType.URBAN})
    scenario.add_objects(LaneletNetwork.create_from_lanelet_list([lanelet]))
    return scenario


def add_static_car(scenario: Scenario, x_m: float, y_m: float = 0.0, obstacle_id: int = 200) -> None:
    """A parked car (4.5 x 1.8 m) centred at (x, y)."""
    state = InitialState(time_step=0, position=np.array([x_m, y_m]), orientation=0.0, velocity=0.0,
                         acceleration=0.0, yaw_rate=0.0, slip_angle=0.0)
    scenario.add_objects(StaticObstacle(obstacle_id, ObstacleType.PARKED_VEHICLE, Rectangle(4.5, 1.8), state))


def add_moving_car(scenario: Scenario, x0_m: float, v_mps: float, n_steps: int, obstacle_id: int = 300,
                   y_m: float = 0.0) -> None:
    """A car driving along +x at constant speed for ``n_steps`` steps (its data ends there)."""
    states = [KSState(time_step=k, position=np.array([x0_m + v_mps * 0.1 * k, y_m]), orientation=0.0,
                      velocity=v_mps, steering_angle=0.0) for k in range(1, n_steps + 1)]
    init = InitialState(time_step=0, position=np.array([x0_m, y_m]), orientation=0.0, velocity=v_mps,
                        acceleration=0.0, yaw_rate=0.0, slip_angle=0.0)
    shape = Rectangle(4.5, 1.8)
    prediction = TrajectoryPrediction(Trajectory(1, states), shape)
    scenario.add_objects(DynamicObstacle(obstacle_id, ObstacleType.CAR, shape, init, prediction))


def planning_problem(goal_x_m: float | None, goal_steps: tuple[int, int], v0_mps: float = 5.0,
                     goal_length_m: float = 10.0) -> PlanningProblemSet:
    """The ego at (10, 0) heading +x at v0; the goal a rectangle centred at goal_x (None: time-only goal)."""
    init = InitialState(time_step=0, position=np.array([EGO_X_M, 0.0]), orientation=0.0, velocity=v0_mps,
                        acceleration=0.0, yaw_rate=0.0, slip_angle=0.0)
    interval = Interval(goal_steps[0], goal_steps[1])
    if goal_x_m is None:
        goal_state = CustomState(time_step=interval)
    else:
        goal_state = CustomState(time_step=interval,
                                 position=Rectangle(goal_length_m, 2 * LANE_HALF_WIDTH_M,
                                                    center=np.array([goal_x_m, 0.0])))
    problem = PlanningProblem(1, init, GoalRegion([goal_state]))
    return PlanningProblemSet([problem])


def write_scenario(path: Path, scenario: Scenario, problems: PlanningProblemSet) -> Path:
    """Save as CommonRoad XML (2020a format)."""
    CommonRoadFileWriter(scenario, problems, author="mhhtof tests", affiliation="", source="crafted",
                         tags=set()).write_to_file(str(path), OverwriteExistingFile.ALWAYS)
    return path


def two_lanes_with_gap(gap_m: float = 0.05, name: str = "ZAM_Gap-1_1_T-1") -> Scenario:
    """Two parallel lanelets along +x, y in [-2, 2] and [2 + gap, 6 + gap]: a modelling gap between them."""
    scenario = Scenario(dt=0.1, scenario_id=ScenarioID.from_benchmark_id(name, "2020a"))
    xs = np.linspace(0.0, LANE_LENGTH_M, 41)
    lanelets = []
    for k, (lo, hi) in enumerate(((-2.0, 2.0), (2.0 + gap_m, 6.0 + gap_m))):
        lanelets.append(Lanelet(left_vertices=np.column_stack((xs, np.full_like(xs, hi))),
                                center_vertices=np.column_stack((xs, np.full_like(xs, 0.5 * (lo + hi)))),
                                right_vertices=np.column_stack((xs, np.full_like(xs, lo))),
                                lanelet_id=100 + k, lanelet_type={LaneletType.URBAN}))
    scenario.add_objects(LaneletNetwork.create_from_lanelet_list(lanelets))
    return scenario
