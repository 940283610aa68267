"""Circle-OBB geometry kernels (SPEC §5): reference agreement, analytic cases, and conservativeness against
commonroad-drivability-checker on random pose pairs. ``ego_obstacle_clearance`` evaluates the box distance of
``box_distance_parts``, the one the planner's collision pass (cost_dcmm.nearest_clearance) inlines; a single
circle at offset 0 is the plain circle-box distance."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from reference.ref_costs import ref_circle_obb_distance, ref_ego_obstacle_clearance  # noqa: E402

from mhhtof.runtime.kernels.geometry import ego_obstacle_clearance  # noqa: E402
from mhhtof.runtime.profiles import PEDESTRIAN, VEHICLE  # noqa: E402


_CENTRE = np.array([0.0])   # one circle at the ego reference point


def circle_obb_distance(cx, cy, r, ox, oy, otheta, hl, hw):
    """The circle-box signed distance as the kernels compute it: one circle, any ego heading."""
    return ego_obstacle_clearance(cx, cy, 0.7, _CENTRE, r, ox, oy, otheta, hl, hw)


def test_circle_obb_distance_matches_reference_on_random_inputs():
    rng = np.random.default_rng(1)
    for _ in range(2000):
        cx, cy, ox, oy = rng.uniform(-6, 6, 4)
        r = rng.uniform(0, 1.5)
        th = rng.uniform(-4, 4)
        hl, hw = rng.uniform(0.1, 3, 2)
        got = circle_obb_distance(cx, cy, r, ox, oy, th, hl, hw)
        want = ref_circle_obb_distance(cx, cy, r, ox, oy, th, hl, hw)
        assert got == pytest.approx(want, rel=1e-9, abs=1e-12)


def test_circle_obb_distance_analytic_cases():
    # centre on the long axis, 3 m beyond the end face, radius 1 -> 2 m
    assert circle_obb_distance(5.0, 0.0, 1.0, 0.0, 0.0, 0.0, 2.0, 1.0) == pytest.approx(2.0)
    # diagonal from the corner (2, 1): distance sqrt(1 + 4) minus the radius
    assert circle_obb_distance(3.0, 3.0, 0.5, 0.0, 0.0, 0.0, 2.0, 1.0) == pytest.approx(math.sqrt(5) - 0.5)
    # centre inside, 0.25 m from the nearest (long) side: minus the penetration depth minus r
    assert circle_obb_distance(0.0, 0.75, 0.1, 0.0, 0.0, 0.0, 2.0, 1.0) == pytest.approx(-0.35)
    # rotated box: a box along the y axis (theta = pi/2), point at (0, 3) -> 1 m from the end face
    assert circle_obb_distance(0.0, 3.0, 0.0, 0.0, 0.0, math.pi / 2, 2.0, 1.0) == pytest.approx(1.0)
    # touching is distance 0
    assert circle_obb_distance(3.0, 0.0, 1.0, 0.0, 0.0, 0.0, 2.0, 1.0) == pytest.approx(0.0, abs=1e-15)


def test_ego_obstacle_clearance_is_min_over_circles_and_matches_reference():
    rng = np.random.default_rng(2)
    offsets = np.array(VEHICLE.circle_offsets_m)
    r = VEHICLE.circle_radius_m
    for _ in range(500):
        x, y, ox, oy = rng.uniform(-8, 8, 4)
        th, oth = rng.uniform(-4, 4, 2)
        hl, hw = rng.uniform(0.2, 3, 2)
        got = ego_obstacle_clearance(x, y, th, offsets, r, ox, oy, oth, hl, hw)
        want = ref_ego_obstacle_clearance(x, y, th, offsets, r, ox, oy, oth, hl, hw)
        assert got == pytest.approx(want, rel=1e-9, abs=1e-12)
    # front circle decides for an obstacle straight ahead: 10 - hl - (L/3 + r)
    c = ego_obstacle_clearance(0.0, 0.0, 0.0, offsets, r, 10.0, 0.0, 0.0, 2.0, 1.0)
    assert c == pytest.approx(10.0 - 2.0 - offsets[-1] - r)


def _random_pairs(rng, n, half_length, half_width):
    """Ego pose at the origin-ish, obstacle rectangles around it at distances where both answers occur."""
    for _ in range(n):
        x, y = rng.uniform(-1, 1, 2)
        th = rng.uniform(-np.pi, np.pi)
        hl, hw = rng.uniform(0.2, 3.0), rng.uniform(0.2, 1.3)
        reach = half_length + half_width + hl + hw
        rho = rng.uniform(0, reach)
        phi = rng.uniform(-np.pi, np.pi)
        yield x, y, th, x + rho * math.cos(phi), y + rho * math.sin(phi), rng.uniform(-np.pi, np.pi), hl, hw


def test_collision_check_is_conservative_against_drivability_checker():
    pycrcc = pytest.importorskip("commonroad_dc.pycrcc")
    rng = np.random.default_rng(3)
    offsets = np.array(VEHICLE.circle_offsets_m)
    r = VEHICLE.circle_radius_m
    hl_e, hw_e = 0.5 * VEHICLE.length_m, 0.5 * VEHICLE.width_m
    # the profile's circles are the ones the issue names: 3 circles, r = sqrt((L/6)^2 + (W/2)^2), +-L/3, 0
    assert offsets == pytest.approx([-VEHICLE.length_m / 3, 0.0, VEHICLE.length_m / 3])
    assert r == pytest.approx(math.hypot(VEHICLE.length_m / 6, VEHICLE.width_m / 2))
    n = 4000
    both = missed = false_alarm = free = 0
    for x, y, th, ox, oy, oth, hl, hw in _random_pairs(rng, n, hl_e, hw_e):
        theirs = pycrcc.RectOBB(hl_e, hw_e, th, x, y).collide(pycrcc.RectOBB(hl, hw, oth, ox, oy))
        ours = ego_obstacle_clearance(x, y, th, offsets, r, ox, oy, oth, hl, hw) <= 0.0
        if theirs and ours:
            both += 1
        elif theirs:
            missed += 1
        elif ours:
            false_alarm += 1
        else:
            free += 1
    rate = false_alarm / max(false_alarm + free, 1)
    print(f"\nvehicle: {n} pairs, pycrcc collisions {both + missed}, missed by us {missed}, "
          f"false alarms {false_alarm} ({100 * rate:.1f} % of pycrcc-free pairs)")
    assert both + missed > n // 4 and free > n // 4, "sampling must produce both outcomes"
    assert missed == 0
    # the covering circles reach at most r - W/2 = 0.30 m beyond the sides and the corners: few false alarms
    assert rate < 0.25


def test_disc_collision_is_exact_against_drivability_checker():
    pycrcc = pytest.importorskip("commonroad_dc.pycrcc")
    rng = np.random.default_rng(4)
    offsets = np.array(PEDESTRIAN.circle_offsets_m)
    r = PEDESTRIAN.circle_radius_m
    disagree = 0
    n = 2000
    for x, y, th, ox, oy, oth, hl, hw in _random_pairs(rng, n, r, r):
        theirs = pycrcc.Circle(r, x, y).collide(pycrcc.RectOBB(hl, hw, oth, ox, oy))
        clearance = ego_obstacle_clearance(x, y, th, offsets, r, ox, oy, oth, hl, hw)
        if theirs and clearance > 0.0:
            pytest.fail(f"pycrcc collides but clearance {clearance} > 0")
        if (clearance <= 0.0) != theirs and abs(clearance) > 1e-9:
            disagree += 1
    assert disagree == 0   # a disc footprint is covered exactly by its one circle
