"""``bus_stop``: a bus pulls in at the kerb; people alight and board across the user's path.

A straight sidewalk (length 26-32 m, width 3.5-4.5 m) with the road lane on the user's left (the kerb side).
A city bus (12.0 x 2.55 m, CommonRoad BUS) comes along the lane at 8-10 m/s, brakes at 1.2-1.5 m/s^2 to stop
0.2 m from the kerb with its centre at the stop (45-60 % along the sidewalk), opens its doors (front and
middle, 1.2 m wide) 1.5 s later, and leaves 2 s after the last passenger got in, at 1.0 m/s^2. People
(jupedsim) alight one after the other through each door (1.0-1.5 s apart) and walk off: towards either end of
the sidewalk or into a house door on the far side, so most of them cross the user's path. People waiting
at the stop (standing until the doors have let the alighting out) then walk to the nearer door; the ones
waiting at the house side cross the user's path. Everyone avoids the ego's shadow (``crowd_sim``).

| level | bus | doors open | alighting | boarding (waiting at) | shelter | shadow radius [m] |
|---|---|---|---|---|---|---|
| 0 | standing at the stop from the start | 6-10 s before the user gets there | 2-4 | 0-2 (kerb side) | no | 0.85 |
| 1 | pulls in | 1.5-4.5 s before the user gets there | 2-5 | 2-4 (anywhere) | no | 0.75 |
| 2 | pulls in | 0.5 s before to 2.5 s after the user gets there | 4-8 | 4-7 (anywhere) | 3-4 x 1.2-1.5 m at the house wall | 0.65 |
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.trainer.scenario_families.crowd_sim import Walker, simulate_walkers, trim_to
from mhhtof.trainer.scenario_families.parts import (BUS_M, STATIC_IDS, VEHICLE_IDS, WALKER_RADIUS_M, FamilyDraw,
                                                    band_polygon, rectangle, static_obstacle, track_obstacle,
                                                    walker_obstacles)
from mhhtof.trainer.scenario_generator import DT_S, _at, _curved, _goal_end_step, _lanelet, _problem

ALIGHT = ((2, 4), (2, 5), (4, 8))
BOARD = ((0, 2), (2, 4), (4, 7))
#: When the doors open relative to the user's nominal arrival at the stop [s] (level 0: the bus stands there).
DOORS_OPEN_S = ((-10.0, -6.0), (-4.5, -1.5), (-0.5, 2.5))
SHADOW_RADIUS_M = (0.85, 0.75, 0.65)
#: The bus's gap to the kerb [m], its doors' centres from its centre [m] (front, middle) and their width [m].
KERB_GAP_M = 0.2
DOORS_M = (4.5, -1.0)
DOOR_WIDTH_M = 1.2
DOOR_DELAY_S = 1.5
DEPART_DELAY_S = 2.0


def _bus_track(n: int, s_stop: float, t_stop: float | None, t_leave: float, v_app: float, decel: float):
    """(start step, arc lengths) of the bus's centre along its lane: arriving at ``s_stop`` at ``t_stop``
    (None: standing there from the start), leaving at ``t_leave`` at 1.0 m/s^2 up to 10 m/s."""
    t = np.arange(n) * DT_S
    s = np.full(n, s_stop)
    if t_stop is not None:  # braking from v_app at constant deceleration before t_stop
        t_brake = v_app / decel
        before = t < t_stop
        tau = np.clip(t_stop - t, 0.0, None)
        s = np.where(before, s_stop - np.where(tau < t_brake, 0.5 * decel * tau ** 2,
                                               0.5 * decel * t_brake ** 2 + v_app * (tau - t_brake)), s)
    after = np.clip(t - t_leave, 0.0, None)
    t_full = 10.0 / 1.0
    s = s + np.where(after < t_full, 0.5 * after ** 2, 0.5 * t_full ** 2 + 10.0 * (after - t_full))
    return s


def build(seed: int, level: int, rng: np.random.Generator) -> FamilyDraw:
    """One draw of the bus stop at ``level`` from ``rng`` (module docstring)."""
    import shapely
    from shapely.ops import unary_union

    length = rng.uniform(26.0, 32.0)
    width = rng.uniform(3.5, 4.5)
    road_w = rng.uniform(3.0, 3.5)
    path = _curved(length, 0.0, heading=rng.uniform(-math.pi, math.pi))
    half = 0.5 * width
    lanelets = [_lanelet(_at(path, np.linspace(0.0, 0.5 * length, 9)), width, 100, "SIDEWALK", [], [101]),
                _lanelet(_at(path, np.linspace(0.5 * length, length, 9)), width, 101, "SIDEWALK", [100], []),
                _lanelet(_at(path, np.linspace(-60.0, length + 60.0, 20), half + 0.5 * road_w), road_w, 110,
                         "URBAN")]
    ego_s, goal_s = 1.5, length - 1.5
    end = _goal_end_step(goal_s - ego_s)
    n = end + 1
    s_stop = rng.uniform(0.45, 0.6) * length
    t_user = (s_stop - ego_s) / 1.2
    t_open = max(0.5, t_user + rng.uniform(*DOORS_OPEN_S[level]))
    t_stop = None if level == 0 else t_open - DOOR_DELAY_S

    def point(s: float, d: float) -> tuple[float, float]:
        p = _at(path, np.array([s]), d)[0]
        return float(p[0]), float(p[1])

    doors = [s_stop + off for off in DOORS_M]
    door_areas = [band_polygon(path, s - 0.5 * DOOR_WIDTH_M, s + 0.5 * DOOR_WIDTH_M, half - 0.05, half + 0.7)
                  for s in doors]
    door_exits = [band_polygon(path, s - 0.5 * DOOR_WIDTH_M + 0.05, s + 0.5 * DOOR_WIDTH_M - 0.05, half + 0.15,
                               half + 0.65) for s in doors]
    house_s = s_stop + rng.uniform(-8.0, 8.0)
    house = band_polygon(path, house_s - 0.6, house_s + 0.6, -half - 1.5, -half + 0.05)
    house_exit = band_polygon(path, house_s - 0.55, house_s + 0.55, -half - 1.45, -half - 0.8)
    near_exit = band_polygon(path, -3.0, -2.0, -half + 0.05, half - 0.05)
    far_exit = band_polygon(path, length + 2.0, length + 3.0, -half + 0.05, half - 0.05)
    obstacles, holes = [], []
    if level == 2:  # a shelter at the house wall near the stop
        sh_len, sh_depth = rng.uniform(3.0, 4.0), rng.uniform(1.2, 1.5)
        sh_s = s_stop + rng.uniform(-4.0, 4.0)
        if abs(sh_s - house_s) < 0.5 * sh_len + 1.0:  # keep the house door free
            house_s = sh_s + (0.5 * sh_len + 1.5) * (1.0 if house_s >= sh_s else -1.0)
            house = band_polygon(path, house_s - 0.6, house_s + 0.6, -half - 1.5, -half + 0.05)
            house_exit = band_polygon(path, house_s - 0.55, house_s + 0.55, -half - 1.45, -half - 0.8)
        c = _at(path, np.array([sh_s, sh_s + 0.1]), -half + 0.5 * sh_depth)
        heading = math.atan2(c[1, 1] - c[0, 1], c[1, 0] - c[0, 0])
        obstacles.append(static_obstacle(STATIC_IDS, "BUILDING", rectangle(sh_len, sh_depth), c[0], heading))
        holes.append(obstacles[-1].obstacle_shape.rotate_translate_local(c[0], heading).shapely_object)
    area = unary_union([band_polygon(path, -3.0, length + 3.0, -half, half), *door_areas, house])
    if holes:
        area = area.difference(unary_union(holes))
    area = area.buffer(0)
    if not isinstance(area, shapely.Polygon):
        raise RuntimeError("bus_stop: the walkable area is not one polygon")

    walkers: list[Walker] = []
    gap_s = rng.uniform(1.0, 1.5)
    step_open = int(round(t_open / DT_S))
    n_alight = int(rng.integers(ALIGHT[level][0], ALIGHT[level][1] + 1))
    per_door = [0, 0]
    for j in range(n_alight):
        k = j % 2
        spawn = step_open + int(round(per_door[k] * gap_s / DT_S))
        per_door[k] += 1
        where = rng.random()
        exit_poly = house_exit if where < 0.45 else near_exit if where < 0.75 else far_exit
        start = point(doors[k] + rng.uniform(-0.2, 0.2), half + 0.35)
        first_wp = point(doors[k] + rng.uniform(-1.0, 1.0), half - 1.0)  # step away from the kerb first
        walkers.append(Walker(spawn, start, (first_wp,), exit_poly, rng.uniform(1.0, 1.4),
                              rng.uniform(*WALKER_RADIUS_M), rng.uniform(0.8, 1.2)))
    release = step_open + int(round((max(per_door) * gap_s + 0.5) / DT_S))
    n_board = int(rng.integers(BOARD[level][0], BOARD[level][1] + 1))
    spots: list[tuple[float, float]] = []
    tries = 0
    while len(spots) < n_board and tries < 50:
        tries += 1
        d = rng.uniform(0.3, half - 0.45) if level == 0 else rng.uniform(-half + 0.45, half - 0.45)
        spot = point(s_stop + rng.uniform(-6.0, 6.0), d)
        clear_of_shelter = all(shapely.Point(spot).distance(h) > 0.6 for h in holes)
        if clear_of_shelter and all(math.hypot(spot[0] - q[0], spot[1] - q[1]) > 0.8 for q in spots):
            spots.append(spot)
    for spot in spots:
        p = np.array(spot)
        k = int(np.argmin([np.hypot(*(p - np.array(point(s, half))) ) for s in doors]))
        walkers.append(Walker(0, spot, (), door_exits[k], rng.uniform(1.0, 1.3), rng.uniform(*WALKER_RADIUS_M),
                              rng.uniform(0.8, 1.2), release_step=release))
    ego_d = rng.uniform(-0.3, 0.3)
    ego_xy = _at(path, np.array([ego_s]), ego_d)[0]
    shadow = Walker(0, (float(ego_xy[0]), float(ego_xy[1])), (point(goal_s, 0.0),), far_exit, 1.2, 0.3)
    tracks = simulate_walkers(area, walkers, n, courtesy=shadow, courtesy_radius_m=SHADOW_RADIUS_M[level])
    # the bus leaves 2 s after the last boarding passenger got in (or after the last one stepped out)
    boarded = [tr.start_step + len(tr.xy) for w, tr in zip(walkers, tracks) if w.release_step and tr.xy is not None]
    alighted = [w.spawn_step for w in walkers if not w.release_step]
    t_leave = (max(boarded + alighted + [step_open]) * DT_S) + DEPART_DELAY_S
    s_bus = _bus_track(n, s_stop, t_stop, t_leave, rng.uniform(8.0, 10.0), rng.uniform(1.2, 1.5))
    on = (s_bus > -40.0) & (s_bus < length + 40.0)
    idx = np.flatnonzero(on)
    d_bus = half + KERB_GAP_M + 0.5 * BUS_M[1]
    along = np.diff(_at(path, np.array([0.0, 1.0])), axis=0)[0]
    obstacles.append(track_obstacle(VEHICLE_IDS, "BUS", rectangle(*BUS_M), _at(path, s_bus[idx], d_bus),
                                    int(idx[0]), initial_heading=math.atan2(along[1], along[0])))
    tracks = trim_to(tracks, unary_union([band_polygon(path, 0.0, length, -half, half), *door_areas]).buffer(1.0))
    obstacles.extend(walker_obstacles(walkers, tracks))
    problem = _problem(path, ego_s, ego_d, rng.uniform(0.6, 1.2), goal_s, 2.0, width, goal_s - ego_s)
    return FamilyDraw(lanelets, obstacles, problem, (100, 101))
