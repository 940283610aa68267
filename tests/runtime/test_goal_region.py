"""GoalRegion (runtime/goal_region.py): the numpy goal description and its checks, on hand-made goals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mhhtof.runtime.goal_region import GoalRegion, angle_in_interval, point_in_polygon

NAN2 = (math.nan, math.nan)


def _goal(**overrides) -> GoalRegion:
    """Two goal states: 0 = a 2 x 3 m rectangle at x 27..29 during steps 10-20 with a speed interval; 1 = a
    circle of radius 2 at (50, 0) during steps 30-40 heading in [-0.5, 0.5] rad."""
    fields = dict(
        time_steps=np.array([[10, 20], [30, 40]], dtype=np.int64),
        velocity_mps=np.array([[1.0, 3.0], NAN2]),
        orientation_rad=np.array([NAN2, [-0.5, 0.5]]),
        polygon_vertices=np.array([[27.0, -1.5], [29.0, -1.5], [29.0, 1.5], [27.0, 1.5]]),
        polygon_offsets=np.array([0, 4], dtype=np.int64), polygon_state=np.array([0], dtype=np.int64),
        circles=np.array([[50.0, 0.0, 2.0, 1.0]]), center_xy=np.array([28.0, 0.0]))
    fields.update(overrides)
    return GoalRegion(**fields)


def test_derived_values():
    goal = _goal()
    assert goal.n_states == 2 and goal.has_position and goal.time_window == (10, 40)
    assert goal.center == (28.0, 0.0) and goal.velocity_interval == (1.0, 3.0)
    assert goal.pose_state() == 1 and goal.state_has_position(0) and goal.state_has_position(1)
    circles = goal.bounding_circles()
    assert circles[0] == pytest.approx((28.0, 0.0, math.hypot(2.0, 3.0) / 2 + 1e-6))
    assert circles[1] == pytest.approx((50.0, 0.0, 2.0 * math.sqrt(2.0) + 1e-6))
    pts = goal.outline_points()
    assert pts.shape == (4 + 32, 2)
    assert np.allclose(np.hypot(pts[4:, 0] - 50.0, pts[4:, 1]), 2.0)


def test_reached_checks_time_speed_heading_and_region():
    goal = _goal()
    assert goal.reached(28.0, 0.0, 3.0, 2.0, 15)          # rectangle, any heading
    assert goal.reached(27.0, 1.5, 0.0, 2.0, 10)          # its corner counts (commonroad: intersects)
    assert not goal.reached(28.0, 0.0, 0.0, 0.5, 15)      # too slow
    assert not goal.reached(28.0, 0.0, 0.0, 2.0, 21)      # too late for state 0, outside state 1's circle
    assert goal.reached(51.0, 0.5, 2 * math.pi + 0.2, 9.0, 35)  # circle, heading wrapped, any speed
    assert not goal.reached(51.0, 0.5, 1.0, 9.0, 35)      # heading outside
    assert not goal.reached(52.5, 0.0, 0.0, 9.0, 35)      # outside the circle


def test_met_except_time_uses_the_last_step_and_the_prefilter():
    goal = _goal()
    assert goal.met_except_time(51.0, 0.0, 0.0, 9.0)      # state 1 at step 40
    assert not goal.met_except_time(28.0, 0.0, 0.0, 2.0)  # state 0's window has closed by step 40
    only_rect = _goal(time_steps=np.array([[10, 40], [30, 40]], dtype=np.int64))
    assert only_rect.met_except_time(28.0, 0.0, 0.0, 2.0, only_rect.bounding_circles())
    assert not only_rect.met_except_time(100.0, 0.0, 0.0, 2.0)


def test_a_state_without_position_has_no_bounding_circles():
    goal = _goal(polygon_vertices=np.zeros((0, 2)), polygon_offsets=np.array([0], dtype=np.int64),
                 polygon_state=np.zeros(0, dtype=np.int64), center_xy=np.array([50.0, 0.0]))
    assert goal.bounding_circles() is None and goal.has_position
    assert goal.reached(1e6, 0.0, 0.0, 2.0, 15)  # state 0 constrains no position
    none = _goal(polygon_vertices=np.zeros((0, 2)), polygon_offsets=np.array([0], dtype=np.int64),
                 polygon_state=np.zeros(0, dtype=np.int64), circles=np.zeros((0, 4)), center_xy=np.full(2, math.nan))
    assert not none.has_position and none.center is None and none.outline_points().shape == (0, 2)


@pytest.mark.parametrize("overrides, match", [
    (dict(time_steps=np.array([[10, 5], [30, 40]])), "time_steps"),
    (dict(velocity_mps=np.zeros((3, 2))), "velocity_mps"),
    (dict(polygon_vertices=np.full((4, 2), math.nan)), "finite"),
    (dict(polygon_offsets=np.array([0, 2], dtype=np.int64)), "polygon_offsets"),
    (dict(circles=np.array([[50.0, 0.0, 2.0, 5.0]])), "circles"),
    (dict(circles=np.array([[50.0, 0.0, -2.0, 1.0]])), "radii"),
    (dict(center_xy=np.full(2, math.nan)), "center_xy"),
    (dict(time_steps=[[10, 20], [30, 40]]), "numpy array"),
])
def test_bad_fields_are_named(overrides, match):
    with pytest.raises(ValueError, match=match):
        _goal(**overrides)


def test_arrays_are_read_only():
    goal = _goal()
    with pytest.raises(ValueError):
        goal.polygon_vertices[0, 0] = 1.0


def test_polygon_and_angle_helpers():
    poly = np.array([[0, 0], [4, 0], [4, 4], [2, 1], [0, 4]], dtype=float)
    assert point_in_polygon(1.0, 0.5, poly) and not point_in_polygon(2.0, 3.0, poly)
    assert angle_in_interval(-3.1, 3.0, 3.3) and not angle_in_interval(0.0, 3.0, 3.3)
    assert angle_in_interval(123.0, 0.0, 2 * math.pi)
