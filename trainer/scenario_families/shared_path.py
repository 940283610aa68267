"""``shared_path``: cyclists and e-scooters on a shared foot and cycle path.

A gently curved path (length 24-30 m, width 3.0-4.0 m, lanelets of type SIDEWALK + BICYCLE_LANE). Riders at
4-7 m/s come the other way on their right (the user's left half) or from behind; the ones from behind keep to
the middle of the path and pass the user on its left, so a user keeping right has room. At the harder levels
the passes get closer, an oncoming rider overtakes a slower one by swinging towards the user's side, and
walkers share the path: a slow one ahead on the right (the user follows or passes it), others oncoming.

E-scooters are written as CommonRoad BICYCLE obstacles (the type set has no e-scooter): a rider standing on a
scooter moves like a cyclist (4-7 m/s, the same lines, the same physical speed bound in the tracks reader, the
same mass class in the planner's costs), not like a pedestrian (a PEDESTRIAN at 6 m/s would also break the
walkers' 7 m/s plausibility bound). Its footprint is 1.2 x 0.6 m (deck and wheels 1.1-1.2 m, handlebar and
rider's shoulders about 0.5-0.6 m) against a bicycle's 1.8 x 0.6 m.

| level | riders | rider speeds [m/s] | lateral room to a user keeping right [m] | walkers | oncoming overtake |
|---|---|---|---|---|---|
| 0 | 1-2 bicycles | 4-5 | >= 1.0 | none | no |
| 1 | 2-4, e-scooters among them | 4-6 | >= 0.7 | 0-1 oncoming | no |
| 2 | 4-6, e-scooters among them | 5-7 | >= 0.55 | a slow one ahead + 1-2 oncoming | yes |

("Lateral room": the gap between the rider's side and a user walking 0.45 m from the path's right edge.)
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.trainer.scenario_families.parts import (BICYCLE_M, ESCOOTER_M, PEDESTRIAN_IDS, RIDER_IDS,
                                                    WALKER_RADIUS_M, FamilyDraw, circle, lanelet_of_types,
                                                    rectangle, track_obstacle)
from mhhtof.trainer.scenario_generator import DT_S, _at, _curved, _goal_end_step, _problem

RIDERS = ((1, 2), (2, 4), (4, 6))
SPEED_MPS = ((4.0, 5.0), (4.0, 6.0), (5.0, 7.0))
ROOM_M = (1.0, 0.7, 0.55)
ESCOOTER_SHARE = (0.0, 0.4, 0.5)
#: The user's keep-right line: its centre this far from the path's right edge [m].
USER_EDGE_M = 0.45
#: Riders appear this far before the path and vanish this far after it [m].
MARGIN_M = 6.0


def build(seed: int, level: int, rng: np.random.Generator) -> FamilyDraw:
    """One draw of the shared path at ``level`` from ``rng`` (module docstring)."""
    length = rng.uniform(24.0, 30.0)
    width = rng.uniform(3.0, 4.0)
    path = _curved(length, rng.uniform(-0.3, 0.3), heading=rng.uniform(-math.pi, math.pi))
    cuts = np.linspace(0.0, length, 4)
    kinds = ("SIDEWALK", "BICYCLE_LANE")
    lanelets = [lanelet_of_types(_at(path, np.linspace(cuts[i], cuts[i + 1], 9)), width, 100 + i, kinds,
                                 [99 + i] if i else [], [101 + i] if i < 2 else []) for i in range(3)]
    half = 0.5 * width
    ego_s, goal_s = 1.5, length - 1.5
    end = _goal_end_step(goal_s - ego_s)
    n = end + 1
    t_walk = (goal_s - ego_s) / 1.2  # the user's nominal walk [s]
    user_d = -half + USER_EDGE_M     # a user keeping right
    user_side = user_d + 0.35        # its left side
    obstacles = []
    steps = np.arange(n) * DT_S

    def rider(j: int, s_t: np.ndarray, d_t: np.ndarray) -> None:
        on = (s_t > -MARGIN_M) & (s_t < length + MARGIN_M)
        idx = np.flatnonzero(on)
        if idx.size < 2:
            return
        a, b = int(idx[0]), int(idx[-1]) + 1
        scooter = rng.random() < ESCOOTER_SHARE[level]
        size = ESCOOTER_M if scooter else BICYCLE_M
        xy = _at(path, s_t[a:b], d_t[a:b])
        obstacles.append(track_obstacle(RIDER_IDS + j, "BICYCLE", rectangle(*size), xy, a))

    n_riders = int(rng.integers(RIDERS[level][0], RIDERS[level][1] + 1))
    for j in range(n_riders):
        v = rng.uniform(*SPEED_MPS[level])
        t_meet = rng.uniform(0.1, 0.9) * t_walk  # when it passes the user's nominal position
        s_meet = ego_s + 1.2 * t_meet
        room = ROOM_M[level] + rng.uniform(0.0, 0.4)
        sway = 0.05 * np.sin(2.0 * math.pi * rng.uniform(0.3, 0.6) * steps + rng.uniform(0.0, 6.3))
        if rng.random() < 0.5:  # oncoming, on its right (the user's left half)
            d = float(np.clip(user_side + room + 0.3, 0.2, half - 0.4))
            s_t = s_meet - v * (steps - t_meet)
            d_t = np.full(n, d) + sway
            if level == 2 and j == 0:
                # it overtakes a slower oncoming rider right where it meets the user: abreast of it at t_meet,
                # swung out towards the user's side (still ROOM_M from a user keeping right) while near it
                d_pass = user_side + ROOM_M[level] + 0.3
                d = min(d_pass + 0.9, half - 0.4)  # both ride here; 0.9 m = their half widths + 0.3 m
                v_slow = v - rng.uniform(1.5, 2.5)
                s_slow = s_meet - v_slow * (steps - t_meet)
                rider(40 + j, s_slow, np.full(n, d) + sway[::-1])
                swing = np.clip(1.0 - np.abs(s_t - s_slow) / 6.0, 0.0, 1.0)
                d_t = np.full(n, d) + sway + swing * (d_pass - d)
        else:  # from behind, in the middle of the path: passes the user on its left
            d = float(np.clip(user_side + room + 0.3, -0.3, half - 0.4))
            s_t = s_meet + v * (steps - t_meet)
            d_t = np.full(n, d) + sway
        rider(j, s_t, d_t)

    if level >= 1:  # walkers: oncoming on their right; at level 2 also a slow one ahead on the right
        n_on = int(rng.integers(0, 2)) if level == 1 else int(rng.integers(1, 3))
        for j in range(n_on):
            v = rng.uniform(0.9, 1.4)
            start = int(rng.integers(0, max(1, int(0.4 * end))))
            s_t = length + 1.0 - v * (steps[: n - start])
            d_t = np.full(n - start, rng.uniform(0.1, half - 0.5))
            keep = s_t > -2.0
            obstacles.append(track_obstacle(PEDESTRIAN_IDS + j, "PEDESTRIAN", circle(rng.uniform(*WALKER_RADIUS_M)),
                                            _at(path, s_t[keep], d_t[keep]), start))
        if level == 2:
            v = rng.uniform(0.7, 0.9)
            s_t = rng.uniform(6.0, 9.0) + v * steps
            d_t = np.full(n, -half + rng.uniform(0.45, 0.6))
            keep = s_t < length + 2.0
            obstacles.append(track_obstacle(PEDESTRIAN_IDS + 10, "PEDESTRIAN", circle(rng.uniform(*WALKER_RADIUS_M)),
                                            _at(path, s_t[keep], d_t[keep]), 0))
    problem = _problem(path, ego_s, rng.uniform(-0.3, 0.3), rng.uniform(0.6, 1.2), goal_s, 2.0, width,
                       goal_s - ego_s)
    return FamilyDraw(lanelets, obstacles, problem, (100, 101, 102))
