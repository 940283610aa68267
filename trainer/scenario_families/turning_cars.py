"""``turning_cars``: the user crosses a side street at its mouth while cars turn into it across the crosswalk.

A main road (two lanes, 3.0-3.5 m, along x) with a side street (two lanes) going off to the north. The user
walks east along a sidewalk parallel to the main road, set back from it by a verge (1.5-2.5 m, wide enough
that turning cars stay off the sidewalk), and crosses the side street on a crosswalk. Cars come along the
main road and turn into the side street across the crosswalk: right turns from the westbound lane (corner
radius 5-7 m), left turns from the eastbound lane (4.5-6.5 m); they brake from 8-11 m/s to a turning speed
of sqrt(a_lat R) (a_lat 2.0-2.8 m/s^2, 3-5.5 m/s) and leave the side street at 6-8 m/s.

A yielding car brakes to a stop with its front 1.5 m before the crosswalk and waits until the user (at a slow
0.8 m/s, after the non-yielding cars have passed) and every pedestrian on the crosswalk are across, plus
2 s; a non-yielding car turns through. Pedestrians cross the other way (on their right, the user's left)
after the non-yielding cars.

| level | cars | non-yielding | their timing at the crosswalk | oncoming pedestrians |
|---|---|---|---|---|
| 0 | 1-2 | 0-1, passing >= 4 s before the user reaches the kerb | - | 0 |
| 1 | 2-3 | the first, when the user reaches the kerb (+-1.5 s) | the user waits | 0-1 |
| 2 | 3-4 | the first 2-3, 2.5-5 s apart, around the user's arrival | the user waits for a gap | 1-2 |
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.trainer.scenario_families.parts import (CAR_M, PEDESTRIAN_IDS, VEHICLE_IDS, WALKER_RADIUS_M,
                                                    FamilyDraw, circle, drive_profile, rectangle, track_obstacle)
from mhhtof.trainer.scenario_generator import DT_S, _arc, _at, _goal_end_step, _lanelet, _length, _line, _problem

CARS = ((1, 2), (2, 3), (3, 4))
#: Approach on the main road before the turn [m] (the car's track begins at most this far out).
APPROACH_M = 60.0
#: The user's slow crossing speed that yielding cars wait for [m/s], and their extra wait [s].
SLOW_WALK_MPS = 0.8
YIELD_MARGIN_S = 2.0


def _car_path(lane_w: float, right_turn: bool, radius: float, north_end: float) -> tuple[np.ndarray, float, float]:
    """(polyline, arc start s, arc end s) of a car turning into the side street's northbound lane
    (x = lane_w / 2): right from the westbound lane (y = lane_w / 2), left from the eastbound (y = -lane_w / 2)."""
    x_side = 0.5 * lane_w
    if right_turn:
        cx, cy = x_side + radius, 0.5 * lane_w + radius
        approach = _line((cx + APPROACH_M, 0.5 * lane_w), (cx, 0.5 * lane_w))
        arc = _arc((cx, cy), radius, -math.pi / 2, -math.pi)  # from (cx, cy - R) clockwise to (cx - R, cy)
    else:
        cx, cy = x_side - radius, -0.5 * lane_w + radius
        approach = _line((cx - APPROACH_M, -0.5 * lane_w), (cx, -0.5 * lane_w))
        arc = _arc((cx, cy), radius, -math.pi / 2, 0.0)  # from (cx, cy - R) counter-clockwise to (cx + R, cy)
    north = _line((x_side, cy), (x_side, north_end))
    path = np.vstack((approach, arc[1:], north[1:]))
    return path, _length(approach), _length(approach) + _length(arc)


def build(seed: int, level: int, rng: np.random.Generator) -> FamilyDraw:
    """One draw of the side-street crossing at ``level`` from ``rng`` (module docstring)."""
    lane_w = rng.uniform(3.0, 3.5)
    walk_w = rng.uniform(2.4, 3.0)
    r_right, r_left = rng.uniform(5.0, 7.0), rng.uniform(4.5, 6.5)
    # the verge keeps a right-turner's body (half width 0.9 m + 0.3 m) off the sidewalk east of the side street
    dx = r_right - 0.5 * lane_w
    y_arc_at_edge = 0.5 * lane_w + r_right - math.sqrt(max(r_right ** 2 - dx ** 2, 0.0))
    verge = max(rng.uniform(1.5, 2.5), y_arc_at_edge + 1.2 - lane_w)
    y_walk = lane_w + verge + 0.5 * walk_w
    west_len, east_len = rng.uniform(5.0, 8.0), rng.uniform(5.0, 8.0)
    x0, x1 = -lane_w - west_len, lane_w + east_len
    north_end = y_walk + 30.0
    west = _line((x0, y_walk), (-lane_w, y_walk))
    cross = _line((-lane_w, y_walk), (lane_w, y_walk), 0.5)
    east = _line((lane_w, y_walk), (x1, y_walk))
    lanelets = [
        _lanelet(west, walk_w, 100, "SIDEWALK", [], [101]),
        _lanelet(cross, walk_w, 101, "CROSSWALK", [100], [102]),
        _lanelet(east, walk_w, 102, "SIDEWALK", [101], []),
        _lanelet(_line((-50.0, -0.5 * lane_w), (50.0, -0.5 * lane_w), 2.0), lane_w, 110, "URBAN"),
        _lanelet(_line((50.0, 0.5 * lane_w), (-50.0, 0.5 * lane_w), 2.0), lane_w, 111, "URBAN"),
        _lanelet(_line((0.5 * lane_w, lane_w), (0.5 * lane_w, north_end), 2.0), lane_w, 112, "URBAN"),
        _lanelet(_line((-0.5 * lane_w, north_end), (-0.5 * lane_w, lane_w), 2.0), lane_w, 113, "URBAN"),
    ]
    lanelets[3].adj_left, lanelets[3].adj_left_same_direction = 111, False
    lanelets[4].adj_left, lanelets[4].adj_left_same_direction = 110, False
    lanelets[5].adj_left, lanelets[5].adj_left_same_direction = 113, False
    lanelets[6].adj_left, lanelets[6].adj_left_same_direction = 112, False
    ego_path = np.vstack((west, cross[1:], east[1:]))
    ego_s, goal_s = 1.0, _length(ego_path) - 1.5
    end = _goal_end_step(goal_s - ego_s)
    n = end + 1
    t_kerb = (west_len - ego_s) / 1.2  # the user at the crosswalk's edge at its nominal speed [s]

    n_cars = int(rng.integers(CARS[level][0], CARS[level][1] + 1))
    if level == 0:
        n_through = int(rng.integers(0, 2))
        pass_times = [max(1.0, t_kerb - rng.uniform(4.0, 6.0))] if n_through else []
    elif level == 1:
        n_through = 1
        pass_times = [t_kerb + rng.uniform(-1.5, 1.5)]
    else:
        n_through = int(rng.integers(2, 4))
        t = t_kerb + rng.uniform(-2.0, 1.0)
        pass_times = []
        for _ in range(n_through):
            pass_times.append(t)
            t += rng.uniform(2.5, 5.0)
    n_through = min(n_through, n_cars)
    pass_times = pass_times[:n_through]
    t_clear = max([t_kerb * 1.2 / SLOW_WALK_MPS] + [t + 1.5 for t in pass_times])  # the user may start across

    # pedestrians the other way (west), on their right (north of the user's line), after the through cars
    walkers = []
    n_walkers = 0 if level == 0 else int(rng.integers(0, 2)) if level == 1 else int(rng.integers(1, 3))
    t_peds_across = 0.0
    for j in range(n_walkers):
        v = rng.uniform(1.0, 1.4)
        t_at_kerb = max(t_clear, t_kerb) + rng.uniform(-1.0, 3.0)  # reaching the east kerb (x = lane_w)
        spawn_t = t_at_kerb - (x1 + 1.0 - lane_w) / v
        steps = np.arange(n) * DT_S
        x = x1 + 1.0 - v * (steps - spawn_t)
        on = (steps >= spawn_t) & (x > x0 - 1.0)
        d = rng.uniform(0.3, 0.5 * walk_w - 0.35)
        if np.count_nonzero(on) >= 2:
            xy = np.column_stack((x[on], np.full(np.count_nonzero(on), y_walk + d)))
            walkers.append(track_obstacle(PEDESTRIAN_IDS + j, "PEDESTRIAN", circle(rng.uniform(*WALKER_RADIUS_M)),
                                          xy, int(np.flatnonzero(on)[0])))
            t_peds_across = max(t_peds_across, t_at_kerb + 2 * lane_w / v)
    t_release = max(t_clear + (2 * lane_w + 1.0) / SLOW_WALK_MPS, t_peds_across) + YIELD_MARGIN_S

    cars = []
    for j in range(n_cars):
        right = rng.random() < 0.5
        path, arc0, arc1 = _car_path(lane_w, right, r_right if right else r_left, north_end)
        v_app, v_side = rng.uniform(8.0, 11.0), rng.uniform(6.0, 8.0)
        v_turn = float(np.clip(math.sqrt(rng.uniform(2.0, 2.8) * (r_right if right else r_left)), 3.0, 5.5))

        def limit(s, arc0=arc0, arc1=arc1, v_app=v_app, v_turn=v_turn, v_side=v_side):
            s = np.asarray(s)
            return np.where(s < arc0, v_app, np.where(s < arc1 + 3.0, v_turn, v_side))

        grid = np.arange(arc0, _length(path), 0.05)
        s_cross = float(grid[np.argmax(_at(path, grid)[:, 1] >= y_walk - 0.5 * walk_w)])  # centre at its south edge
        through = j < n_through
        long_n = n + 400
        if through:
            s = drive_profile(long_n, 0.0, v_app, limit)
            target = int(round(pass_times[j] / DT_S))
        else:
            # yielding: at the stop line before the user reaches the kerb (after the through cars), the later
            # ones queued 7 m apart and 3 s later; each goes 1.5 s after the one in front of it
            q = j - n_through
            stop = s_cross - 1.5 - 0.5 * CAR_M[0] - 7.0 * q
            s = drive_profile(long_n, 0.0, v_app, limit, stop_at_m=stop, release_step=10 ** 9)
            arrive = int(np.searchsorted(s, stop - 0.05))
            t_arrive = max(t_kerb - rng.uniform(0.0, 3.0), (pass_times[-1] + 2.0) if pass_times else 0.0) + 3.0 * q
            target = int(round(t_arrive / DT_S))
            release = int(round((t_release + 1.5 * q + rng.uniform(0.0, 0.5)) / DT_S)) - (target - arrive)
            s = drive_profile(long_n, 0.0, v_app, limit, stop_at_m=stop, release_step=release)
            pass_idx = arrive
        pass_idx = int(np.searchsorted(s, s_cross)) if through else pass_idx
        offset = target - pass_idx  # scenario step of the profile's step 0
        k0 = max(0, offset)
        i0 = k0 - offset
        track = s[i0:i0 + (n - k0)]
        keep = (track > arc0 - 40.0) & (track < _length(path) - 1.0)
        if np.count_nonzero(keep) < 2:
            continue
        first = int(np.flatnonzero(keep)[0])
        last = int(np.flatnonzero(keep)[-1]) + 1
        xy = _at(path, track[first:last])
        cars.append(track_obstacle(VEHICLE_IDS + j, "CAR", rectangle(*CAR_M), xy, k0 + first))
    problem = _problem(ego_path, ego_s, rng.uniform(-0.3, 0.3), rng.uniform(0.6, 1.2), goal_s, 1.5, walk_w,
                       goal_s - ego_s)
    return FamilyDraw(lanelets, [*cars, *walkers], problem, (100, 101, 102))
