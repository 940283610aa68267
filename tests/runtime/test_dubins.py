"""Dubins paths (runtime/dubins.py): every word lands on its goal pose, the known distances, and the goal-pose
reach check that evaluation reports as out_of_reach = "pose"."""

import math

import numpy as np
import pytest

from mhhtof.runtime.dubins import WORDS, farthest_drive_m, follow, goal_pose_reach, shortest_lengths, word_segments
from mhhtof.runtime.goal_region import GoalRegion


def test_every_existing_word_ends_on_the_goal_pose():
    rng = np.random.default_rng(7)
    checked = {w: 0 for w in WORDS}
    for _ in range(500):
        x0, y0, t0 = rng.uniform(-5, 5, 3)
        x1, y1 = rng.uniform(-10, 10, 2)
        t1 = rng.uniform(-math.pi, math.pi)
        radius = rng.uniform(0.5, 6.0)
        seg = word_segments(x0, y0, t0, [x1], [y1], [t1], radius)[:, :, 0]
        for i, word in enumerate(WORDS):
            if np.isnan(seg[i]).any():
                continue
            assert (seg[i] >= 0).all()
            x, y, t = follow(x0, y0, t0, word, seg[i], radius)
            assert math.hypot(x - x1, y - y1) < 1e-9 and abs(math.remainder(t - t1, 2 * math.pi)) < 1e-9, word
            checked[word] += 1
    assert min(checked.values()) > 50      # each word was exercised


@pytest.mark.parametrize("goal, expected", [
    ((7.0, 0.0, 0.0), 7.0),                        # straight ahead
    ((0.0, 4.0, math.pi), 2.0 * math.pi),          # a U-turn on the circle of radius 2: half its circumference
    ((2.0, 2.0, math.pi / 2), math.pi),            # a quarter circle to the left
    ((2.0, -2.0, -math.pi / 2), math.pi),          # and to the right
])
def test_known_distances(goal, expected):
    assert shortest_lengths(0.0, 0.0, 0.0, [goal[0]], [goal[1]], [goal[2]], 2.0)[0] == pytest.approx(expected)


def test_the_distance_never_overstates_a_path_that_exists():
    """Drive random words of random segment lengths, then ask for the distance to where they end: it must be at
    most that path's length (an overstatement would call a reachable goal out of reach). Pure arcs, where the
    straight of LSL / RSR has length 0 and its direction is rounding noise, are a third of the cases."""
    rng = np.random.default_rng(11)
    for _ in range(3000):
        word = WORDS[rng.integers(len(WORDS))]
        seg = rng.uniform(0.0, 2.0 * math.pi, 3)
        if word[1] == "S":
            seg[1] = rng.uniform(0.0, 4.0) if rng.random() > 0.33 else 0.0
        else:
            seg[1] = rng.uniform(math.pi, 2.0 * math.pi)
        radius = rng.uniform(0.5, 6.0)
        x0, y0, t0 = rng.uniform(-5, 5, 3)
        x, y, t = follow(x0, y0, t0, word, seg, radius)
        assert shortest_lengths(x0, y0, t0, [x], [y], [t], radius)[0] <= seg.sum() * radius + 1e-6, (word, seg)


def test_the_distance_is_never_below_the_straight_line_nor_the_turn():
    rng = np.random.default_rng(3)
    x1, y1 = rng.uniform(-8, 8, (2, 400))
    t1 = rng.uniform(-math.pi, math.pi, 400)
    length = shortest_lengths(0.0, 0.0, 0.0, x1, y1, t1, 3.0)
    assert np.all(length >= np.hypot(x1, y1) - 1e-9)
    assert np.all(length >= 3.0 * np.abs(t1) - 1e-9)      # |heading change| <= L / R


def test_farthest_drive():
    assert farthest_drive_m(2.0, 1.0, 10.0, 3.0) == pytest.approx(1.0 * 2 + 0.5 * 3 * 4)
    assert farthest_drive_m(10.0, 0.0, 6.0, 3.0) == pytest.approx(6.0 + 6.0 * 8.0)   # 2 s to v_max, then cruise
    assert farthest_drive_m(-1.0, 5.0, 6.0, 3.0) == 0.0
    assert farthest_drive_m(2.0, 8.0, 6.0, 3.0) == pytest.approx(16.0)               # faster than v_max: keeps it


def _rect_goal(cx, cy, half, heading, end_step, dt_steps=(0,)):
    verts = np.array([[cx - half, cy - half], [cx + half, cy - half], [cx + half, cy + half], [cx - half, cy + half]])
    return GoalRegion(time_steps=np.array([[0, end_step]]), velocity_mps=np.full((1, 2), np.nan),
                      orientation_rad=np.array([heading]), polygon_vertices=verts,
                      polygon_offsets=np.array([0, 4]), polygon_state=np.array([0]), circles=np.zeros((0, 4)),
                      center_xy=np.array([cx, cy]))


def test_a_goal_pose_that_needs_a_loop_is_out_of_reach():
    """3 m straight ahead but turned by 0.9 rad: with kappa <= 0.2 (R = 5 m) no short forward path gets there
    (a real case: USA_Lanker-1_4), while the same region with the start's heading is reached at once."""
    turned = _rect_goal(3.0, 0.0, 0.5, (0.85, 0.95), end_step=15)
    length, drive = goal_pose_reach(turned, 0.0, 0.0, 0.0, 1.0, 0.0, 0.1, 0.2, 13.9, 3.0)
    assert drive == pytest.approx(1.0 * 1.5 + 0.5 * 3.0 * 1.5 ** 2)
    assert length > drive + 10.0
    straight = _rect_goal(3.0, 0.0, 0.5, (-0.1, 0.1), end_step=15)
    length, drive = goal_pose_reach(straight, 0.0, 0.0, 0.0, 1.0, 0.0, 0.1, 0.2, 13.9, 3.0)
    assert length == pytest.approx(2.5, abs=0.06) and length < drive   # the refinement may step 5 cm outside


def test_no_heading_interval_means_no_pose_check():
    goal = _rect_goal(3.0, 0.0, 0.5, (np.nan, np.nan), end_step=15)
    assert goal_pose_reach(goal, 0.0, 0.0, 0.0, 1.0, 0.0, 0.1, 0.2, 13.9, 3.0) is None


def test_a_bad_radius_is_a_clear_error():
    with pytest.raises(ValueError, match="radius"):
        word_segments(0.0, 0.0, 0.0, [1.0], [0.0], [0.0], 0.0)
