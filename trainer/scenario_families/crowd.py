"""``crowd``: a pedestrian zone with 10-40 walkers, simulated with jupedsim.

A gently curved pedestrian zone (length 22-28 m, bend up to +-0.3 rad), with one or two side streets crossing
it. The walkers come in three streams: against the user (from the zone's far end, mostly keeping to their
right, the user's left), with the user (faster walkers from behind that overtake, and walkers of any speed
already ahead of it), and across (from one side street to the other). About a third are in the zone at the
start; the others enter over the first 70 % of the goal window. jupedsim moves them (``crowd_sim``): they keep
their lanes through waypoints, avoid each other and the ego's shadow, and leave through the zone's ends or
the side streets (their track ends there). The ego walks the zone's length.

| level | walkers | zone width [m] | crossing share | desired speeds [m/s] | lanes | shadow radius [m] |
|---|---|---|---|---|---|---|
| 0 | 10-16 | 5.0-6.0 | 10 % | 1.0-1.5 | keep right, +-0.15 m | 0.85 |
| 1 | 17-28 | 4.5-5.5 | 20 % | 0.8-1.7 | keep right, +-0.3 m | 0.75 |
| 2 | 29-40 | 4.0-5.0 | 25 % | 0.6-1.9 | 30 % on the wrong side, weaving +-0.5 m | 0.65 |
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.trainer.scenario_families.crowd_sim import Walker, simulate_walkers, trim_to
from mhhtof.trainer.scenario_families.parts import (WALKER_RADIUS_M, FamilyDraw, band_polygon, walker_obstacles)
from mhhtof.trainer.scenario_generator import DT_S, _at, _curved, _goal_end_step, _lanelet, _problem

COUNT = ((10, 16), (17, 28), (29, 40))
WIDTH_M = ((5.0, 6.0), (4.5, 5.5), (4.0, 5.0))
CROSSING_SHARE = (0.10, 0.20, 0.25)
SPEED_MPS = ((1.0, 1.5), (0.8, 1.7), (0.6, 1.9))
LANE_JITTER_M = (0.15, 0.3, 0.5)
WRONG_SIDE_SHARE = (0.0, 0.0, 0.3)
SHADOW_RADIUS_M = (0.85, 0.75, 0.65)
#: Zone extension beyond both ends where walkers enter and leave [m]; side streets' depth [m] and width [m].
EXTENSION_M = 4.0
SIDE_DEPTH_M = 4.0
SIDE_WIDTH_M = 3.0


def build(seed: int, level: int, rng: np.random.Generator) -> FamilyDraw | None:
    """One draw of the crowd at ``level`` from ``rng`` (module docstring); None when fewer walkers than the
    level's minimum found room to enter (the caller draws again)."""
    import shapely
    from shapely.ops import unary_union

    length = rng.uniform(22.0, 28.0)
    width = rng.uniform(*WIDTH_M[level])
    path = _curved(length, rng.uniform(-0.3, 0.3), heading=rng.uniform(-math.pi, math.pi))
    cuts = np.linspace(0.0, length, 4)
    lanelets = [_lanelet(_at(path, np.linspace(cuts[i], cuts[i + 1], 9)), width, 100 + i, "SIDEWALK",
                         [99 + i] if i else [], [101 + i] if i < 2 else []) for i in range(3)]
    half = 0.5 * width
    lane_max = half - 0.4
    n_side = 1 if level == 0 else 2
    side_s = np.sort(rng.uniform(0.3, 0.8, n_side) * length)
    zone = band_polygon(path, -EXTENSION_M, length + EXTENSION_M, -half, half)
    sides = [band_polygon(path, s - 0.5 * SIDE_WIDTH_M, s + 0.5 * SIDE_WIDTH_M, *sorted((sign * (half - 0.05),
                          sign * (half + SIDE_DEPTH_M)))) for s in side_s for sign in (1.0, -1.0)]
    area = unary_union([zone, *sides]).buffer(0)
    if not isinstance(area, shapely.Polygon):
        raise RuntimeError("crowd: the zone and its side streets do not form one polygon")
    near_exit = band_polygon(path, -EXTENSION_M, -EXTENSION_M + 1.0, -half + 0.05, half - 0.05)
    far_exit = band_polygon(path, length + EXTENSION_M - 1.0, length + EXTENSION_M, -half + 0.05, half - 0.05)

    ego_s, goal_s = 1.5, length - 1.5
    end = _goal_end_step(goal_s - ego_s)
    n = end + 1
    ego_d = rng.uniform(-0.3, 0.3)
    ego_xy = _at(path, np.array([ego_s]), ego_d)[0]

    def point(s: float, d: float) -> tuple[float, float]:
        p = _at(path, np.array([s]), d)[0]
        return float(p[0]), float(p[1])

    n_walkers = int(rng.integers(COUNT[level][0], COUNT[level][1] + 1))
    jitter, speeds = LANE_JITTER_M[level], SPEED_MPS[level]
    walkers: list[Walker] = []
    inside: list[np.ndarray] = []  # positions of the walkers placed in the zone at the start
    for j in range(n_walkers):
        radius = rng.uniform(*WALKER_RADIUS_M)
        speed = rng.uniform(*speeds)
        gap = rng.uniform(0.8, 1.2)
        kind = rng.random()
        if kind < CROSSING_SHARE[level]:  # across: about when the user passes that side street
            k = int(rng.integers(0, n_side))
            t_pass = (side_s[k] - ego_s) / 1.2 / DT_S
            spawn = int(np.clip(t_pass + rng.uniform(-60.0, 30.0), 0, end))
            sign = 1.0 if rng.random() < 0.5 else -1.0
            s_c = side_s[k] + rng.uniform(-0.8, 0.8)
            start = point(s_c, sign * (half + SIDE_DEPTH_M - 0.6))
            mid = point(side_s[k] + rng.uniform(-1.0, 1.0), rng.uniform(-0.5, 0.5))
            exit_poly = band_polygon(path, side_s[k] - 0.5 * SIDE_WIDTH_M + 0.05, side_s[k] + 0.5 * SIDE_WIDTH_M - 0.05,
                                     *sorted((-sign * (half + SIDE_DEPTH_M - 0.05), -sign * (half + SIDE_DEPTH_M - 1.0))))
            walkers.append(Walker(spawn, start, (mid,), exit_poly, speed, radius, gap))
            continue
        oncoming = kind < CROSSING_SHARE[level] + 0.6 * (1.0 - CROSSING_SHARE[level])
        lane = rng.uniform(0.15, lane_max)
        if rng.random() < WRONG_SIDE_SHARE[level]:
            lane = -lane
        if not oncoming:  # with the user: any lane (the user keeps right and follows or passes)
            lane = rng.uniform(-lane_max, lane_max)
        # against the user: entering over the first 45 % of the window (later ones meet it past its goal);
        # from behind: over the first 20 % (later ones do not catch up)
        spawn = int(rng.integers(0, int((0.45 if oncoming else 0.2) * end)))
        placed_inside = rng.random() < 0.35
        if placed_inside:
            s0 = rng.uniform(ego_s + 3.5, length - 1.0)
            pos = np.array(point(s0, lane))
            if np.hypot(*(pos - ego_xy)) < 3.5 or any(np.hypot(*(pos - q)) < 0.7 for q in inside):
                placed_inside = False
            else:
                inside.append(pos)
                spawn = 0
        if not placed_inside:
            s0 = length + EXTENSION_M - 1.5 if oncoming else -EXTENSION_M + 1.5
            if not oncoming:
                speed = rng.uniform(max(1.3, speeds[0]), max(1.5, speeds[1]))  # from behind: they overtake
        sign = -1.0 if oncoming else 1.0
        marks = [s for s in np.linspace(0.0, length, 5) if (s < s0 - 1.0 if oncoming else s > s0 + 1.0)]
        marks = sorted(marks, reverse=oncoming)
        waypoints = tuple(point(s, float(np.clip(lane + rng.uniform(-jitter, jitter), -lane_max, lane_max)))
                          for s in marks)
        start = point(s0, lane)
        walkers.append(Walker(spawn, start, waypoints, near_exit if sign < 0 else far_exit, speed, radius, gap))

    shadow = Walker(0, (float(ego_xy[0]), float(ego_xy[1])), (point(goal_s, 0.0),), far_exit, 1.2, 0.3, 1.0)
    tracks = simulate_walkers(area, walkers, n, courtesy=shadow, courtesy_radius_m=SHADOW_RADIUS_M[level])
    on_map = unary_union([band_polygon(path, 0.0, length, -half, half), *sides]).buffer(1.0)
    tracks = trim_to(tracks, on_map)
    obstacles = walker_obstacles(walkers, tracks)
    problem = _problem(path, ego_s, ego_d, rng.uniform(0.6, 1.2), goal_s, 2.0, width, goal_s - ego_s)
    if len(obstacles) < COUNT[level][0]:  # some walkers never found room to enter: not this level's crowd
        return None
    return FamilyDraw(lanelets, obstacles, problem, (100, 101, 102))
