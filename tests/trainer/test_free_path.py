"""The free-path check of the everyday families on crafted sidewalks whose answer is known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mhhtof.trainer.scenario_families.free_path import check_free_path
from mhhtof.trainer.scenario_families.parts import circle, rectangle, static_obstacle, track_obstacle
from mhhtof.trainer.scenario_generator import _at, _lanelet, _line, _problem

LENGTH, WIDTH = 20.0, 3.0
EGO_S, GOAL_S = 1.5, 18.5


def _sidewalk(heading: float = 0.3, window_scale: float = 1.0):
    path = _line((0.0, 0.0), (LENGTH * math.cos(heading), LENGTH * math.sin(heading)))
    lanelets = [_lanelet(_at(path, np.linspace(0, 10, 9)), WIDTH, 100, "SIDEWALK", [], [101]),
                _lanelet(_at(path, np.linspace(10, LENGTH, 9)), WIDTH, 101, "SIDEWALK", [100], [])]
    problem = _problem(path, EGO_S, 0.0, 1.0, GOAL_S, 2.0, WIDTH, (GOAL_S - EGO_S) * window_scale)
    return path, lanelets, problem.planning_problem_dict[1]


def _check(lanelets, obstacles, problem):
    return check_free_path(lanelets, (100, 101), obstacles, problem)


def _heading(path) -> float:
    d = path[-1] - path[0]
    return math.atan2(d[1], d[0])


def test_a_free_sidewalk_is_walked_at_the_comfort_speed():
    path, lanelets, problem = _sidewalk()
    result = _check(lanelets, [], problem)
    assert result.ok and result.reason == ""
    # the goal rectangle's near edge is 1 m before its centre: (18.5 - 1 - 1.5) m at 1.2 m/s = 13.3 s
    assert 130 <= result.arrival_step <= 140


def test_a_window_too_short_for_the_comfort_speed_fails():
    path, lanelets, problem = _sidewalk(window_scale=0.0)  # window (1.6 * 0 + 3 s): 30 steps for 16 m
    result = _check(lanelets, [], problem)
    assert not result.ok and "last step" in result.reason


def test_a_wall_across_the_sidewalk_blocks_it():
    path, lanelets, problem = _sidewalk()
    c = _at(path, np.array([10.0]))[0]
    wall = static_obstacle(400, "UNKNOWN", rectangle(0.5, WIDTH + 1.0), c, _heading(path))
    assert not _check(lanelets, [wall], problem).ok


@pytest.mark.parametrize("gap_m, passable", [(1.05, True), (0.9, False)])
def test_a_gap_beside_a_static_obstacle_needs_the_ego_width_and_static_clearance(gap_m, passable):
    """0.7 m ego + 0.1 m corridor margin at the edge + 0.1 m static clearance + 0.06 m half move: 0.96 m."""
    path, lanelets, problem = _sidewalk()
    depth = WIDTH - gap_m
    c = _at(path, np.array([10.0]), 0.5 * WIDTH - 0.5 * depth)[0]
    block = static_obstacle(400, "UNKNOWN", rectangle(1.0, depth), c, _heading(path))
    assert _check(lanelets, [block], problem).ok is passable


def test_someone_standing_on_the_start_fails_at_the_start():
    path, lanelets, problem = _sidewalk()
    xy = np.repeat(_at(path, np.array([EGO_S + 0.5]))[None, 0], 50, axis=0)
    walker = track_obstacle(200, "PEDESTRIAN", circle(0.25), xy, 0)
    result = _check(lanelets, [walker], problem)
    assert not result.ok and "at the start" in result.reason


def test_a_walker_passing_close_must_be_waited_for_or_avoided():
    """A walker coming head-on along the middle of a 1.6 m path leaves no room: blocked. On the 3 m path the
    ego steps aside; the person clearance (0.35 m) counts, not contact."""
    path = _line((0.0, 0.0), (LENGTH, 0.0))
    narrow = [_lanelet(_at(path, np.linspace(0, 10, 9)), 1.6, 100, "SIDEWALK", [], [101]),
              _lanelet(_at(path, np.linspace(10, LENGTH, 9)), 1.6, 101, "SIDEWALK", [100], [])]
    problem = _problem(path, EGO_S, 0.0, 1.0, GOAL_S, 2.0, 1.6, GOAL_S - EGO_S).planning_problem_dict[1]
    s = LENGTH + 1.0 - 1.2 * 0.1 * np.arange(300)
    walker = track_obstacle(200, "PEDESTRIAN", circle(0.25), _at(path, s, 0.0), 0)
    assert not _check(narrow, [walker], problem).ok
    _, wide, wide_problem = _sidewalk(heading=0.0)
    assert _check(wide, [walker], wide_problem).ok


def test_a_car_crossing_the_path_is_waited_for():
    """A car crosses the sidewalk at s = 8 m when the ego would be there; the ego waits and is in time."""
    path, lanelets, problem = _sidewalk(heading=0.0)
    t_cross = (8.0 - EGO_S) / 1.2
    ts = np.arange(300) * 0.1
    y = -20.0 + 8.0 * (ts - t_cross) + 20.0
    xy = np.column_stack((np.full(300, 8.0), y))
    car = track_obstacle(500, "CAR", rectangle(4.5, 1.8), xy, 0)
    free = _check(lanelets, [], problem)
    waited = _check(lanelets, [car], problem)
    assert waited.ok and waited.arrival_step > free.arrival_step


def test_blocked_cells_are_exactly_those_near_a_grown_box():
    """The row-interval rasterisation against the brute-force distance of every cell centre to the box."""
    import shapely

    from mhhtof.trainer.scenario_families.free_path import _Grid
    rng = np.random.default_rng(3)
    grid = _Grid(shapely.box(-5.0, -4.0, 6.0, 5.0), np.array([math.cos(0.4), math.sin(0.4)]), 0.06)
    boxes = np.column_stack((rng.uniform(-3, 4, 12), rng.uniform(-2, 3, 12), rng.uniform(-3.2, 3.2, 12),
                             rng.uniform(0.0, 2.5, 12), rng.uniform(0.0, 1.0, 12), rng.uniform(0.05, 0.8, 12)))
    boxes[:3, 3:5] = 0.0  # circles
    got = grid.rasterise(boxes)
    want = np.zeros_like(got)
    pts = shapely.points(grid.x.ravel(), grid.y.ravel())
    for x, y, th, hl, hw, r in boxes:
        corners = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
        rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
        shape = shapely.Polygon(corners @ rot.T + [x, y]) if hl > 0 else shapely.Point(x, y)
        want |= (shapely.distance(shape, pts) <= r).reshape(got.shape)
    band = np.zeros_like(got)  # cells within 1 mm of a boundary may go either way (floating point)
    for x, y, th, hl, hw, r in boxes:
        corners = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
        rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
        shape = shapely.Polygon(corners @ rot.T + [x, y]) if hl > 0 else shapely.Point(x, y)
        band |= (np.abs(shapely.distance(shape, pts) - r) < 1e-3).reshape(got.shape)
    assert want.sum() > 1000
    assert np.array_equal(got[~band], want[~band])
