"""The goal approach (runtime/goal_approach.py): bend-aware travel time and the per-cycle target speed and stop
point that put the ego inside a goal region while its time window is open (issue 8, goal time windows)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mhhtof.runtime.goal_approach import GoalApproach, GoalWindow, reach_within_limits, travel_time
from mhhtof.runtime.profiles import VEHICLE

S = np.arange(0.0, 400.0, 0.5)
STRAIGHT = np.zeros_like(S)
A_LAT = 0.9 * VEHICLE.a_lat_max_mps2
APPROACH = GoalApproach(v_max_mps=VEHICLE.v_max_mps, v_cruise_mps=VEHICLE.v_desired_mps, a_max_mps2=VEHICLE.a_max_mps2,
                        a_lat_mps2=A_LAT, length_m=VEHICLE.length_m)


def test_travel_time_on_a_straight_at_cruise_speed_is_distance_over_speed():
    assert travel_time(S, STRAIGHT, 10.0, 110.0, 8.0, 8.0, A_LAT, 1.5) == pytest.approx(100.0 / 8.0, rel=1e-3)
    # from rest: accelerating at a to v costs v / (2 a) more than cruising all the way
    assert travel_time(S, STRAIGHT, 10.0, 110.0, 0.0, 8.0, A_LAT, 1.5) == pytest.approx(100.0 / 8.0 + 8.0 / 3.0, rel=2e-2)
    assert travel_time(S, STRAIGHT, 50.0, 40.0, 8.0, 8.0, A_LAT, 1.5) == 0.0
    assert travel_time(S, STRAIGHT, 10.0, 20.0, 0.0, 0.0, A_LAT, 1.5) == math.inf


def test_a_bend_ahead_lengthens_the_travel_time_by_its_slower_speed():
    kappa = np.where((S > 50.0) & (S < 80.0), 0.1, 0.0)          # 30 m of bend at sqrt(3.6 / 0.1) = 6 m/s
    t_bend = travel_time(S, kappa, 10.0, 110.0, 8.0, 8.0, A_LAT, 1.5)
    v_c = math.sqrt(A_LAT / 0.1)
    # at least the 30 m at v_c instead of 8 m/s, plus the braking into and out of it
    assert t_bend > 100.0 / 8.0 + 30.0 / v_c - 30.0 / 8.0
    assert travel_time(S, kappa, 10.0, 110.0, 8.0, 8.0, 0.0, 1.5) == pytest.approx(100.0 / 8.0, rel=1e-3)


def _goal(entry, exit_, t0, t1, v_lo=None, v_hi=None):
    return GoalWindow(entry_m=entry, exit_m=exit_, centre_m=0.5 * (entry + exit_), t_start_s=t0, t_end_s=t1,
                      v_lo_mps=v_lo, v_hi_mps=v_hi)


def test_an_early_ego_drives_to_the_goal_centre_and_stops_there():
    goal = _goal(35.0, 45.0, 20.0, 25.0)
    v, stop, case = APPROACH.command(goal, S, STRAIGHT, 10.0, 5.0, 0.0, 8.0)
    assert case == "stand" and stop == pytest.approx(40.0) and 0.0 < v <= VEHICLE.v_desired_mps
    # close to the centre the target falls with the braking distance
    v_near, stop_near, _ = APPROACH.command(goal, S, STRAIGHT, 38.0, 2.0, 5.0, 8.0)
    assert stop_near == pytest.approx(40.0) and v_near == pytest.approx(math.sqrt(2.0 * 1.5 * 2.0))
    # at or past the centre: stop as soon as comfortable braking allows, a little ahead
    v_past, stop_past, _ = APPROACH.command(goal, S, STRAIGHT, 40.2, 1.5, 6.0, 8.0)
    assert v_past == 0.0 and stop_past == pytest.approx(40.2 + 1.5 ** 2 / 3.0)


def test_a_late_ego_hurries_no_faster_than_needed():
    goal = _goal(95.0, 105.0, 10.0, 10.1)                        # 88 m to the stretch in 10 s: more than cruise
    v, stop, case = APPROACH.command(goal, S, STRAIGHT, 10.0, 5.0, 0.0, 8.0)
    assert case == "late" and stop is None and VEHICLE.v_desired_mps < v < VEHICLE.v_max_mps
    t = travel_time(S, STRAIGHT, 10.0, 97.5, 5.0, v, A_LAT, 1.5)    # entry + the inset (a quarter of 10 m)
    assert t == pytest.approx(10.05, abs=0.05)
    # hopelessly late: v_max
    v_far, _, _ = APPROACH.command(_goal(300.0, 310.0, 5.0, 5.1), S, STRAIGHT, 10.0, 5.0, 0.0, 8.0)
    assert v_far == VEHICLE.v_max_mps


def test_a_moving_goal_is_reached_as_its_window_opens_not_before():
    goal = _goal(60.0, 100.0, 12.0, 13.0, v_lo=3.0, v_hi=12.0)   # 70 m to the centre in 12.5 s
    v, stop, case = APPROACH.command(goal, S, STRAIGHT, 10.0, 8.0, 0.0, 8.0)
    assert case == "timed" and stop is None and v < VEHICLE.v_desired_mps
    assert travel_time(S, STRAIGHT, 10.0, 80.0, 8.0, v, A_LAT, 1.5) == pytest.approx(12.5, abs=0.05)
    # near the aim the speed floor holds
    v_in, _, _ = APPROACH.command(goal, S, STRAIGHT, 76.0, 3.5, 12.0, 8.0)
    assert v_in >= 3.0


def test_a_goal_speed_top_caps_the_approach():
    goal = _goal(200.0, 240.0, 20.0, 21.0, v_lo=0.0, v_hi=5.0)
    v, _, _ = APPROACH.command(goal, S, STRAIGHT, 10.0, 8.0, 0.0, 8.0)
    assert v <= math.sqrt(4.5 ** 2 + 2.0 * 1.5 * 207.0) + 1e-9
    v_near, _, _ = APPROACH.command(goal, S, STRAIGHT, 218.0, 5.0, 19.0, 8.0)
    assert v_near <= 4.5 + 1e-9


def test_without_a_position_goal_the_default_speed_is_kept():
    assert APPROACH.command(None, S, STRAIGHT, 10.0, 3.0, 0.0, 7.0) == (7.0, None, "free")
    assert APPROACH.command(None, S, STRAIGHT, 10.0, 3.0, 0.0, 70.0)[0] == VEHICLE.v_max_mps


def test_a_window_open_already_is_not_late_while_cruising_makes_its_end():
    goal = _goal(100.0, 110.0, 0.0, 20.0)                       # 93 m at 8 m/s: 11.6 s of 20
    v, stop, case = APPROACH.command(goal, S, STRAIGHT, 10.0, 8.0, 1.0, 8.0)
    assert case == "cruise" and v == VEHICLE.v_desired_mps and stop is None
    v_late, _, case_late = APPROACH.command(goal, S, STRAIGHT, 10.0, 8.0, 9.0, 8.0)   # 8 s later: 11 s needed
    assert case_late == "late" and v_late > VEHICLE.v_desired_mps


def test_the_speed_limit_keeps_a_goal_speed_top_with_room_to_brake_before_it():
    goal = _goal(100.0, 120.0, 5.0, 6.0, v_lo=0.0, v_hi=6.0)
    assert APPROACH.speed_limit(goal, 110.0) == pytest.approx(5.8)
    assert APPROACH.speed_limit(goal, 130.0) == pytest.approx(5.8)
    assert APPROACH.speed_limit(goal, 50.0) == pytest.approx(math.sqrt(5.8 ** 2 + 2.0 * 1.5 * 50.0))
    assert APPROACH.speed_limit(_goal(100.0, 120.0, 5.0, 6.0), 50.0) is None
    assert APPROACH.speed_limit(None, 50.0) is None


def test_reach_within_limits_is_the_best_case_along_the_path():
    # straight: 10 -> 13.9 m/s at 3 m/s^2 (1.3 s, 15.5 m), then the rest of 100 m at 13.9 m/s
    t, v_top = reach_within_limits(S, STRAIGHT, 0.0, 100.0, 120.0, 10.0, 13.9, 4.0, 3.0)
    accel_m = (13.9 ** 2 - 10.0 ** 2) / 6.0
    assert t == pytest.approx(1.3 + (100.0 - accel_m) / 13.9, rel=2e-3)
    assert v_top == pytest.approx(13.9)
    # a bend of radius 4 m (kappa 0.25) just before the region caps the speed at its bend speed, from which
    # the region's 20 m allow only sqrt(v_bend^2 + 2 a 20)
    kappa = np.where((S > 90.0) & (S < 100.0), 0.25, 0.0)
    _, v_top_bend = reach_within_limits(S, kappa, 0.0, 100.0, 110.0, 10.0, 13.9, 4.0, 3.0)
    v_bend2 = 4.0 / 0.25
    assert v_top_bend == pytest.approx(math.sqrt(v_bend2 + 2.0 * 3.0 * (110.0 - 99.75)), rel=2e-2)
    assert v_top_bend < 13.9
    # the earliest time is no later than any cruise speed's travel time
    for v in (8.0, 11.0, 13.9):
        assert t <= travel_time(S, STRAIGHT, 0.0, 100.0, 10.0, v, 4.0, 3.0) + 1e-9


def test_a_speed_top_holds_in_the_region_not_on_the_way_there():
    """A 3.14 m/s top 46 m ahead (USA_US101-5_1): the ego keeps its cruise speed until braking at a_max / 2
    brings it to the top by the entry, and only inside the region is the target the top less 0.5 m/s (capped from
    the start it crawled the whole way at 2.6 m/s and missed the window)."""
    goal = _goal(55.8, 58.0, 9.0, 10.0, v_lo=0.0, v_hi=3.14)
    v_far, _, case = APPROACH.command(goal, S, STRAIGHT, 10.0, 8.4, 0.0, 8.0)      # early: drive there and wait
    assert case == "stand" and v_far == pytest.approx(VEHICLE.v_desired_mps)
    v_late, _, case_late = APPROACH.command(goal, S, STRAIGHT, 10.0, 8.4, 4.5, 8.0)
    assert case_late == "late" and v_late > VEHICLE.v_desired_mps
    v_near, _, case_near = APPROACH.command(goal, S, STRAIGHT, 50.0, 4.0, 8.5, 8.0)   # late: the braking cap binds
    assert case_near == "late"
    assert v_near == pytest.approx(math.sqrt((3.14 - 0.5) ** 2 + 2.0 * 1.5 * 5.8), rel=1e-6)
    v_in, _, _ = APPROACH.command(goal, S, STRAIGHT, 56.5, 2.6, 9.2, 8.0)
    assert v_in <= 3.14 - 0.5 + 1e-9
    # the travel time brakes into the top: slower than cruising through
    assert travel_time(S, STRAIGHT, 10.0, 55.8, 8.4, 8.4, A_LAT, 1.5, top=(55.8, 2.64)) > \
        travel_time(S, STRAIGHT, 10.0, 55.8, 8.4, 8.4, A_LAT, 1.5) + 1.0


def test_an_early_ego_brakes_into_the_speed_top_before_the_region_too():
    """Standing is allowed (a bottom of 0), the aim lies 30 m into a long region with a 3 m/s top: 2 m before the
    entry the target is the speed from which braking at a_max / 2 reaches the top by the entry, not the
    approach to the aim (which would enter the region at 8 m/s)."""
    goal = _goal(50.0, 110.0, 20.0, 25.0, v_lo=0.0, v_hi=3.0)
    v, stop, case = APPROACH.command(goal, S, STRAIGHT, 48.0, 6.0, 0.0, 8.0)
    assert case == "stand" and stop == pytest.approx(80.0)
    assert v == pytest.approx(math.sqrt(2.5 ** 2 + 2.0 * 1.5 * 2.0))


def test_the_travel_time_holds_a_speed_top_over_the_whole_region():
    """From 40 m to an aim at 80 m in a region from 50 m with a 2.5 m/s top: the last 30 m take 12 s at the top
    (capping only the end point, the estimate took 6.3 s, and a moving goal chose too low a speed)."""
    t = travel_time(S, STRAIGHT, 40.0, 80.0, 8.0, 8.0, A_LAT, 1.5, top=(50.0, 2.5))
    assert t > 30.0 / 2.5 + 10.0 / 8.0
    assert t < 30.0 / 2.5 + 10.0 / 2.5


def test_one_pass_of_arrival_times_ends_with_the_top_speeds_own_travel_time():
    # command() reads v_need and the hurry speed from one pass over SPEED_GRID cruise speeds; its early "even the
    # top speed is late" answer uses that pass's last row, which must be travel_time at the top speed to the bit
    kappa = np.where((S > 50.0) & (S < 80.0), 0.12, 0.0)
    for v0, s_in, top in ((0.0, 90.0, None), (7.0, 140.0, (100.0, 5.0)), (3.0, 60.0, (20.0, 9.0))):
        speeds, times = APPROACH._arrival_times(0.0, VEHICLE.v_max_mps, S, kappa, 10.0, s_in, v0, 2.0, 1.5, top)
        assert speeds[-1] == VEHICLE.v_max_mps
        assert times[-1] == 2.0 + travel_time(S, kappa, 10.0, s_in, v0, VEHICLE.v_max_mps, A_LAT, 1.5, top)
        assert np.all(np.diff(times[1:]) <= 0.0)          # a faster cruise never arrives later
