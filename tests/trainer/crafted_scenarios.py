"""Tiny CommonRoad scenarios built in code for the trainer's tests (no files from outside the repository).

One straight lanelet along +x (4 m wide, 200 m long), the ego at x = 10 m heading +x, optional obstacles and a
goal chosen by the test. ``write_scenario`` saves one as CommonRoad XML, so the environment's loader is
exercised end to end.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile
from commonroad.common.util import AngleInterval, Interval
from commonroad.geometry.shape import Rectangle
from commonroad.planning.goal import GoalRegion
from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
from commonroad.geometry.shape import Circle
from commonroad.prediction.prediction import Occupancy, SetBasedPrediction, TrajectoryPrediction
from commonroad.scenario.lanelet import Lanelet, LaneletNetwork, LaneletType
from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType, StaticObstacle
from commonroad.scenario.scenario import Scenario, ScenarioID
from commonroad.scenario.state import CustomState, InitialState, KSState
from commonroad.scenario.traffic_sign import TrafficSign, TrafficSignElement, TrafficSignIDZamunda
from commonroad.scenario.trajectory import Trajectory

LANE_LENGTH_M = 200.0
LANE_HALF_WIDTH_M = 2.0
EGO_X_M = 10.0


def straight_scenario(name: str = "ZAM_Crafted-1_1_T-1", dt_s: float = 0.1) -> Scenario:
    """A scenario with one straight lanelet from x=0 to x=200 m, y in [-2, 2] m; an empty obstacle list; time
    step ``dt_s`` [s]."""
    scenario = Scenario(dt=dt_s, scenario_id=ScenarioID.from_benchmark_id(name, "2020a"))
    xs = np.linspace(0.0, LANE_LENGTH_M, 41)
    lanelet = Lanelet(left_vertices=np.column_stack((xs, np.full_like(xs, LANE_HALF_WIDTH_M))),
                      center_vertices=np.column_stack((xs, np.zeros_like(xs))),
                      right_vertices=np.column_stack((xs, np.full_like(xs, -LANE_HALF_WIDTH_M))),
                      lanelet_id=100, lanelet_type={LaneletType.URBAN})
    scenario.add_objects(LaneletNetwork.create_from_lanelet_list([lanelet]))
    return scenario


def split_straight_scenario(name: str = "ZAM_Split-1_1_T-1", split_x_m: float = 100.0) -> Scenario:
    """The straight lane of ``straight_scenario`` as two lanelets joined at x = split_x: 100 (x in [0, split])
    and its successor 101 (x in [split, 200])."""
    scenario = Scenario(dt=0.1, scenario_id=ScenarioID.from_benchmark_id(name, "2020a"))
    lanelets = []
    for k, (x0, x1) in enumerate(((0.0, split_x_m), (split_x_m, LANE_LENGTH_M))):
        xs = np.linspace(x0, x1, 21)
        lanelets.append(Lanelet(left_vertices=np.column_stack((xs, np.full_like(xs, LANE_HALF_WIDTH_M))),
                                center_vertices=np.column_stack((xs, np.zeros_like(xs))),
                                right_vertices=np.column_stack((xs, np.full_like(xs, -LANE_HALF_WIDTH_M))),
                                lanelet_id=100 + k, lanelet_type={LaneletType.URBAN},
                                successor=[101] if k == 0 else None, predecessor=[100] if k == 1 else None))
    scenario.add_objects(LaneletNetwork.create_from_lanelet_list(lanelets))
    return scenario


def add_speed_limit_sign(scenario: Scenario, v_mps: float, lanelet_ids=(100,), sign_id: int = 900,
                         x_m: float | None = None) -> TrafficSign:
    """A MAX_SPEED traffic sign of ``v_mps`` [m/s] (CommonRoad stores m/s) referenced by ``lanelet_ids``, placed
    beside the first of them (at x = x_m, default its start)."""
    first = scenario.lanelet_network.find_lanelet_by_id(int(lanelet_ids[0]))
    x = float(first.center_vertices[0, 0]) if x_m is None else x_m
    sign = TrafficSign(sign_id, [TrafficSignElement(TrafficSignIDZamunda.MAX_SPEED, [str(float(v_mps))])],
                       {int(lanelet_ids[0])}, np.array([x, -LANE_HALF_WIDTH_M - 0.5]))
    scenario.lanelet_network.add_traffic_sign(sign, {int(i) for i in lanelet_ids})
    return sign


def add_static_car(scenario: Scenario, x_m: float, y_m: float = 0.0, obstacle_id: int = 200) -> None:
    """A parked car (4.5 x 1.8 m) centred at (x, y)."""
    state = InitialState(time_step=0, position=np.array([x_m, y_m]), orientation=0.0, velocity=0.0,
                         acceleration=0.0, yaw_rate=0.0, slip_angle=0.0)
    scenario.add_objects(StaticObstacle(obstacle_id, ObstacleType.PARKED_VEHICLE, Rectangle(4.5, 1.8), state))


def add_moving_car(scenario: Scenario, x0_m: float, v_mps: float, n_steps: int, obstacle_id: int = 300,
                   y_m: float = 0.0) -> None:
    """A car driving along +x at constant speed for ``n_steps`` steps of the scenario's dt (its data ends there)."""
    states = [KSState(time_step=k, position=np.array([x0_m + v_mps * scenario.dt * k, y_m]), orientation=0.0,
                      velocity=v_mps, steering_angle=0.0) for k in range(1, n_steps + 1)]
    init = InitialState(time_step=0, position=np.array([x0_m, y_m]), orientation=0.0, velocity=v_mps,
                        acceleration=0.0, yaw_rate=0.0, slip_angle=0.0)
    shape = Rectangle(4.5, 1.8)
    prediction = TrajectoryPrediction(Trajectory(1, states), shape)
    scenario.add_objects(DynamicObstacle(obstacle_id, ObstacleType.CAR, shape, init, prediction))


def planning_problem(goal_x_m: float | None, goal_steps: tuple[int, int], v0_mps: float = 5.0,
                     goal_length_m: float = 10.0,
                     goal_heading_rad: tuple[float, float] | None = None) -> PlanningProblemSet:
    """The ego at (10, 0) heading +x at v0; the goal a rectangle centred at goal_x (None: time-only goal), with
    an orientation interval when goal_heading_rad is given."""
    init = InitialState(time_step=0, position=np.array([EGO_X_M, 0.0]), orientation=0.0, velocity=v0_mps,
                        acceleration=0.0, yaw_rate=0.0, slip_angle=0.0)
    interval = Interval(goal_steps[0], goal_steps[1])
    if goal_x_m is None:
        goal_state = CustomState(time_step=interval)
    else:
        extra = {} if goal_heading_rad is None else {"orientation": AngleInterval(*goal_heading_rad)}
        goal_state = CustomState(time_step=interval,
                                 position=Rectangle(goal_length_m, 2 * LANE_HALF_WIDTH_M,
                                                    center=np.array([goal_x_m, 0.0])), **extra)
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


def add_pedestrian_track(scenario: Scenario, steps, positions, obstacle_id: int = 400, v_mps: float | None = 1.2,
                         orientation_rad: float | None = None) -> DynamicObstacle:
    """A pedestrian (0.5 x 1.0 m) with states at the given time steps (gaps allowed: the Pedestrian Simulator
    files give steps 0, 1 and 20); the first is the initial state. ``v_mps`` / ``orientation_rad`` None: the
    states carry no velocity / heading (the initial state's heading is the first leg's direction; without a
    velocity the scenario can be used in memory only: the XML format requires the initial velocity)."""
    positions = np.asarray(positions, dtype=np.float64)
    leg = positions[1] - positions[0]
    heading = float(np.arctan2(leg[1], leg[0])) if orientation_rad is None else orientation_rad
    init = (InitialState(time_step=int(steps[0]), position=positions[0].copy(), orientation=heading)
            if v_mps is None else
            InitialState(time_step=int(steps[0]), position=positions[0].copy(), orientation=heading, velocity=v_mps,
                         acceleration=0.0, yaw_rate=0.0, slip_angle=0.0))
    states = []
    for k, p in zip(steps[1:], positions[1:]):
        attrs = {"time_step": int(k), "position": p.copy()}
        if v_mps is not None:
            attrs["velocity"] = v_mps
        if orientation_rad is not None:
            attrs["orientation"] = orientation_rad
        states.append(CustomState(**attrs))
    shape = Rectangle(0.5, 1.0)
    obstacle = DynamicObstacle(obstacle_id, ObstacleType.PEDESTRIAN, shape, init,
                               TrajectoryPrediction(Trajectory(int(steps[1]), states), shape))
    scenario.add_objects(obstacle)
    return obstacle


def add_set_based_pedestrian(scenario: Scenario, x0_m: float, y0_m: float, vy_mps: float, n_steps: int,
                             obstacle_id: int = 500, radius_m: float = 0.35,
                             growth_mps: float = 0.2) -> DynamicObstacle:
    """A pedestrian walking along +y at ``vy_mps``, given as a set-based prediction: at step k a circle about
    (x0, y0 + vy k dt) whose radius grows by ``growth_mps`` per second (like ZAM_Urban-4_1_S-1's)."""
    dt = scenario.dt
    init = InitialState(time_step=0, position=np.array([x0_m, y0_m]), orientation=np.pi / 2, velocity=vy_mps,
                        acceleration=0.0, yaw_rate=0.0, slip_angle=0.0)
    occupancies = [Occupancy(k, Circle(radius_m + growth_mps * k * dt, np.array([x0_m, y0_m + vy_mps * k * dt])))
                   for k in range(1, n_steps + 1)]
    obstacle = DynamicObstacle(obstacle_id, ObstacleType.PEDESTRIAN, Circle(radius_m), init,
                               SetBasedPrediction(1, occupancies))
    scenario.add_objects(obstacle)
    return obstacle
