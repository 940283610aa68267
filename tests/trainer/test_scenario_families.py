"""The everyday scenario families: every level of every family loads, runs in the environment, starts free,
is solvable, is deterministic, and has the road users its level promises."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from mhhtof.trainer.scenario_families import FAMILIES, level_of
from mhhtof.trainer.scenario_families.free_path import check_free_path
from mhhtof.trainer.scenario_generator import scenario_name, write_scenario

#: Two seeds of each level (level = seed % 3).
SEEDS = (0, 1, 2, 3, 4, 5)
ROUTE = {"crowd": (100, 101, 102), "shared_path": (100, 101, 102), "parked_obstacles": (100, 101),
         "turning_cars": (100, 101, 102), "bus_stop": (100, 101)}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    out = tmp_path_factory.mktemp("families")
    return {(f, s): write_scenario(f, s, out) for f in FAMILIES for s in SEEDS}


@pytest.fixture(scope="module")
def read(files):
    from commonroad.common.file_reader import CommonRoadFileReader
    return {key: CommonRoadFileReader(str(path)).open() for key, path in files.items()}


def _states(obstacle) -> tuple[np.ndarray, np.ndarray]:
    """(steps, [x, y, theta, v]) of a dynamic obstacle as written."""
    st = [obstacle.initial_state, *obstacle.prediction.trajectory.state_list]
    return (np.array([s.time_step for s in st]),
            np.array([[*s.position, s.orientation, s.velocity] for s in st], dtype=np.float64))


def _ego_frame(problem, xy: np.ndarray) -> np.ndarray:
    """Positions (m, 2) in the frame of the ego's start (x along its heading)."""
    e = problem.initial_state
    c, s = math.cos(e.orientation), math.sin(e.orientation)
    d = np.atleast_2d(xy) - e.position
    return np.column_stack((c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]))


def test_every_level_of_every_family_loads_with_commonroad_io(files, read):
    from mhhtof.trainer.scenario_adapter import load_scenario
    for (family, seed), path in files.items():
        scenario, problems = read[(family, seed)]
        assert str(scenario.scenario_id) == scenario_name(family, seed) == path.stem
        assert len(problems.planning_problem_dict) == 1
        world = load_scenario(path, "pedestrian")
        assert world.route_source == "route-planner", (family, seed)
        assert tuple(world.route_lanelet_ids[:len(ROUTE[family])]) == ROUTE[family], (family, seed)
        assert world.dropped_obstacles == [] and world.has_position_goal


def test_the_environment_resets_and_steps_and_the_ego_starts_free(files):
    from mhhtof.trainer.env import MhhtofEnv
    paths = [files[(f, s)] for f in FAMILIES for s in (0, 1, 2)]  # every level of every family
    env = MhhtofEnv(paths, profile="pedestrian", split="all")
    assert not env.load_errors
    for index, world in enumerate(env.worlds):
        obs, info = env.reset(options={"scenario": index})
        assert np.isfinite(obs).all() and info["scenario"] == world.name
        e = world.initial_state
        start = env.checker.check(e.x_m, e.y_m, e.theta_rad, e.v_mps, 0)
        assert start.reason == "", (world.name, start)  # not in collision, on its sidewalk
        for _ in range(3):
            obs, reward, terminated, truncated, info = env.step(np.zeros(6, dtype=np.float32))
            assert np.isfinite(obs).all() and math.isfinite(reward), world.name
            assert not info["collision"] and not info["off_road"], (world.name, info["reason"])
            if terminated or truncated:
                break


def test_every_generated_scenario_has_a_free_walk_to_its_goal_in_time(read):
    """Re-checked on the files as written (the generator checked its draw before writing it)."""
    for (family, seed), (scenario, problems) in read.items():
        result = check_free_path(scenario.lanelet_network.lanelets, ROUTE[family], scenario.obstacles,
                                 problems.planning_problem_dict[1])
        assert result.ok, (family, seed, result.reason)


def test_nobody_is_on_the_ego_at_the_start(read):
    for (family, seed), (scenario, problems) in read.items():
        start = problems.planning_problem_dict[1].initial_state.position
        for obstacle in scenario.obstacles:
            state = obstacle.state_at_time(0)
            if state is not None:
                assert np.hypot(*(state.position - start)) > 2.0, (family, seed, obstacle.obstacle_id)


@pytest.mark.parametrize("family", FAMILIES)
def test_generation_is_deterministic(family, tmp_path):
    for seed in (0, 1, 2):  # every level
        a = write_scenario(family, seed, tmp_path / "a").read_bytes()
        b = write_scenario(family, seed, tmp_path / "b").read_bytes()
        undated = [re.sub(rb'date="[^"]*"', b"", x) for x in (a, b)]
        assert undated[0] == undated[1], (family, seed)
    assert write_scenario(family, 3, tmp_path / "a").read_bytes() != a  # another seed, another scenario


def test_speeds_are_plausible(read):
    bound = {"PEDESTRIAN": 2.5, "BICYCLE": 7.5, "CAR": 11.5, "BUS": 10.5}
    for (family, seed), (scenario, _) in read.items():
        for obstacle in scenario.dynamic_obstacles:
            _, st = _states(obstacle)
            step_speed = np.hypot(*np.diff(st[:, :2], axis=0).T) / scenario.dt
            assert step_speed.max(initial=0.0) <= bound[obstacle.obstacle_type.name], (family, seed, obstacle.obstacle_id)


def test_crowds_have_their_levels_walkers_against_with_and_across_the_user(read):
    from mhhtof.trainer.scenario_families.crowd import COUNT
    for seed in SEEDS:
        scenario, problems = read[("crowd", seed)]
        problem = problems.planning_problem_dict[1]
        level = level_of(seed)
        walkers = scenario.dynamic_obstacles
        assert {o.obstacle_type.name for o in walkers} == {"PEDESTRIAN"}
        assert COUNT[level][0] <= len(walkers) <= COUNT[level][1], (seed, len(walkers))
        kinds = set()
        for o in walkers:
            _, st = _states(o)
            local = _ego_frame(problem, st[:, :2])
            move = local[-1] - local[0]
            if abs(move[1]) > 2.0 * abs(move[0]) and abs(move[1]) > 2.0:
                kinds.add("across")
            elif move[0] < -2.0:
                kinds.add("against")
            elif move[0] > 2.0:
                kinds.add("with")
        assert {"against", "with"} <= kinds, (seed, kinds)
        if level == 2:
            assert "across" in kinds, seed


def test_shared_path_riders_are_fast_and_pass_both_ways(read):
    directions, scooters = set(), 0
    for seed in SEEDS:
        scenario, problems = read[("shared_path", seed)]
        problem = problems.planning_problem_dict[1]
        riders = [o for o in scenario.dynamic_obstacles if o.obstacle_type.name == "BICYCLE"]
        assert len(riders) >= 1
        for o in riders:
            _, st = _states(o)
            v = np.median(st[:, 3])
            assert 3.5 <= v <= 7.2, (seed, o.obstacle_id, v)
            directions.add(np.sign((_ego_frame(problem, st[-1:, :2]) - _ego_frame(problem, st[:1, :2]))[0, 0]))
            shape = (o.obstacle_shape.length, o.obstacle_shape.width)
            assert shape in ((1.8, 0.6), (1.2, 0.6)), shape
            scooters += shape == (1.2, 0.6)
    assert directions == {-1.0, 1.0} and scooters >= 1


def _narrowest_gap(scenario, problem, route) -> float:
    """The smallest, over cross-sections of the sidewalk every 5 cm, of the widest free stretch across it [m]."""
    import shapely
    from shapely.ops import unary_union
    lanelets = {ll.lanelet_id: ll for ll in scenario.lanelet_network.lanelets}
    centre = np.vstack([lanelets[i].center_vertices for i in route])
    side = unary_union([lanelets[i].polygon.shapely_object for i in route]).buffer(0.01)
    blocked = unary_union([o.occupancy_at_time(0).shape.shapely_object for o in scenario.static_obstacles])
    line = shapely.LineString(centre)
    narrowest = np.inf
    for s in np.arange(2.0, line.length - 2.0, 0.05):
        p, q = np.array(line.interpolate(s).coords[0]), np.array(line.interpolate(s + 0.01).coords[0])
        n = np.array([-(q - p)[1], (q - p)[0]]) / np.hypot(*(q - p))
        cut = shapely.LineString([p - 5 * n, p + 5 * n]).intersection(side).difference(blocked)
        pieces = getattr(cut, "geoms", [cut])
        narrowest = min(narrowest, max((g.length for g in pieces if not g.is_empty), default=0.0))
    return narrowest


def test_parked_obstacles_narrow_the_sidewalk_but_leave_a_gap_for_0_3_m_clearance(read):
    from mhhtof.trainer.scenario_families.parked_obstacles import MIN_GAP_M, NARROWEST_GAP_M
    for seed in SEEDS:
        scenario, problems = read[("parked_obstacles", seed)]
        level = level_of(seed)
        kinds = {o.obstacle_type.name for o in scenario.static_obstacles}
        assert kinds <= {"PARKED_VEHICLE", "PILLAR", "UNKNOWN"} and len(scenario.static_obstacles) >= 2
        gap = _narrowest_gap(scenario, problems.planning_problem_dict[1], ROUTE["parked_obstacles"])
        # the ego's 0.7 m plus 0.3 m on each side, everywhere (2 cm for the cross-sections' slant)
        assert gap >= 0.7 + 2 * 0.3 - 0.02, (seed, gap)
        if level == 2:
            assert "PARKED_VEHICLE" in kinds and gap <= NARROWEST_GAP_M[1] + 0.02, (seed, gap)
        else:
            assert gap >= MIN_GAP_M[level] - 0.02, (seed, gap)
        if level >= 1:
            assert "PARKED_VEHICLE" in kinds


def test_turning_cars_yield_or_not_by_level(read):
    import shapely
    for seed in SEEDS:
        scenario, problems = read[("turning_cars", seed)]
        level = level_of(seed)
        crosswalk = scenario.lanelet_network.find_lanelet_by_id(101).polygon.shapely_object
        cars = [o for o in scenario.dynamic_obstacles if o.obstacle_type.name == "CAR"]
        assert len(cars) >= 1
        through = 0
        for o in cars:
            steps, st = _states(o)
            on = shapely.contains_xy(crosswalk.buffer(2.5), st[:, 0], st[:, 1])
            # every car turns across the crosswalk, or is still on its way to it (queued) when the scenario ends
            end = problems.planning_problem_dict[1].goal.state_list[0].time_step.end
            assert on.any() or steps[-1] >= end, (seed, o.obstacle_id)
            before = st[:int(np.argmax(on)) + 1, 3]
            if not (before < 0.05).any():  # it did not stop before it got there
                through += 1
        assert through <= {0: 1, 1: 1, 2: 3}[level], (seed, through)
        if level == 2:
            assert through >= 2, seed


def test_the_bus_stands_at_the_kerb_while_people_alight_and_board(read):
    for seed in SEEDS:
        scenario, problems = read[("bus_stop", seed)]
        buses = [o for o in scenario.dynamic_obstacles if o.obstacle_type.name == "BUS"]
        assert len(buses) == 1 and (buses[0].obstacle_shape.length, buses[0].obstacle_shape.width) == (12.0, 2.55)
        steps, st = _states(buses[0])
        standing = st[:, 3] < 0.05
        assert standing.sum() * scenario.dt >= 3.0, seed
        where = st[standing][0, :2]
        people = [o for o in scenario.dynamic_obstacles if o.obstacle_type.name == "PEDESTRIAN"]
        ends = [(_states(o)[1][0, :2], _states(o)[1][-1, :2]) for o in people]
        near_bus = [(np.hypot(*(a - where)) < 7.5, np.hypot(*(b - where)) < 7.5) for a, b in ends]
        assert any(a for a, _ in near_bus), seed  # someone alights
        if level_of(seed) >= 1:
            assert any(b for _, b in near_bus), seed  # someone boards
