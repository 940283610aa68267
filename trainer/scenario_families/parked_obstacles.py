"""``parked_obstacles``: bins, poles, shop signs and a car parked on the kerb narrow the sidewalk.

A straight or gently curved sidewalk (length 22-28 m) beside a road lane (on the user's left, the kerb
side). Static obstacles stand in it, each reaching in from one edge: wheelie bins (240 l: 0.6 x 0.7 m) and at
level 2 large containers (1100 l: 1.3 x 1.0 m) at the kerb or the house wall, sign and lamp poles (radius
0.05-0.15 m) 0.35-0.6 m from the kerb, A-frame shop signs (0.5 x 0.7 m) at the house wall, and a car (4.3-4.8
x 1.75-1.85 m) parked with two wheels on the kerb, reaching 0.5-1.2 m onto the sidewalk. The free width left
beside each obstacle (the "gap": between it and the other edge, or the obstacle opposite) is at least the
level's minimum; at level 2 one place, the car with a bin or sign opposite, is narrowed to 1.30-1.45 m: the
ego's 0.7 m plus at least 0.3 m on each side, so a user guided through its middle passes everything at 0.3 m.
Walkers (jupedsim, the obstacles are holes in their walkable area) come the other way and pass the
obstacles; they avoid the ego's shadow (``crowd_sim``). At level 2 the first one reaches the narrowest place
about when the user does, so the user has to wait or let it through.

| level | sidewalk width [m] | obstacles | parked car reaching in [m] | min gap [m] | walkers | shadow radius [m] |
|---|---|---|---|---|---|---|
| 0 | 2.8-3.4 | 2-3 (bins, poles, signs) | none | 1.8 | 0-1 | 0.75 |
| 1 | 2.6-3.2 | 3-5, with the car | 0.5-0.9 | 1.5 | 1-2 | 0.7 |
| 2 | 2.4-3.0 | 5-7, with the car and a container | 0.8-1.2 | 1.30-1.45 at one place, else 1.5 | 2-3 | 0.6 |
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.trainer.scenario_families.crowd_sim import Walker, simulate_walkers, trim_to
from mhhtof.trainer.scenario_families.parts import (STATIC_IDS, WALKER_RADIUS_M, FamilyDraw, band_polygon, circle,
                                                    rectangle, static_obstacle, walker_obstacles)
from mhhtof.trainer.scenario_generator import DT_S, _at, _curved, _goal_end_step, _lanelet, _problem

WIDTH_M = ((2.8, 3.4), (2.6, 3.2), (2.4, 3.0))
COUNT = ((2, 3), (3, 5), (5, 7))
CAR_REACH_M = (None, (0.5, 0.9), (0.8, 1.2))
MIN_GAP_M = (1.8, 1.5, 1.5)
NARROWEST_GAP_M = (1.30, 1.45)
WALKERS = ((0, 1), (1, 2), (2, 3))
SHADOW_RADIUS_M = (0.75, 0.7, 0.6)
#: Ego footprint diameter [m] and the clearance a guided user keeps to anything at the narrowest gap [m].
EGO_WIDTH_M = 0.7
GAP_CLEARANCE_M = 0.3


class _Item:
    """One static obstacle: ``kind`` (car, bin, container, pole, sign), its along-path centre ``s`` and length
    [m], the edge it reaches in from (``side`` +1: the kerb, on the user's left; -1: the house wall), how far
    it reaches in from that edge (``depth``) [m] and its size across the sidewalk (``across``) [m]: it stands
    from depth - across to depth off its edge."""

    def __init__(self, kind: str, s: float, length: float, side: float, depth: float, across: float) -> None:
        self.kind, self.s, self.length, self.side, self.depth, self.across = kind, s, length, side, depth, across

    def overlaps(self, other: "_Item", margin: float = 0.0) -> bool:
        return abs(self.s - other.s) < 0.5 * (self.length + other.length) + margin


def _free_width(items: list[_Item], width: float, item: _Item) -> float:
    """Free width beside ``item`` [m]: the sidewalk less its depth and the depth of anything opposite."""
    opposite = max((o.depth for o in items if o is not item and o.side != item.side and o.overlaps(item)), default=0.0)
    return width - item.depth - opposite


def build(seed: int, level: int, rng: np.random.Generator) -> FamilyDraw:
    """One draw of the narrowed sidewalk at ``level`` from ``rng`` (module docstring)."""
    import shapely
    from shapely.ops import unary_union

    length = rng.uniform(22.0, 28.0)
    width = rng.uniform(*WIDTH_M[level])
    road_w = rng.uniform(3.0, 3.5)
    path = _curved(length, rng.uniform(-0.15, 0.15), heading=rng.uniform(-math.pi, math.pi))
    half = 0.5 * width
    lanelets = [_lanelet(_at(path, np.linspace(0.0, 0.5 * length, 9)), width, 100, "SIDEWALK", [], [101]),
                _lanelet(_at(path, np.linspace(0.5 * length, length, 9)), width, 101, "SIDEWALK", [100], []),
                # the road lane on the kerb side (no traffic on it here): where the parked car's other wheels are
                _lanelet(_at(path, np.linspace(-5.0, length + 5.0, 12), half + 0.5 * road_w), road_w, 110, "URBAN")]
    ego_s, goal_s = 1.5, length - 1.5
    end = _goal_end_step(goal_s - ego_s)
    n = end + 1

    items: list[_Item] = []
    lo_s, hi_s = ego_s + 4.0, goal_s - 2.0
    narrow_s = None
    if CAR_REACH_M[level] is not None:
        car_l, car_w = rng.uniform(4.3, 4.8), rng.uniform(1.75, 1.85)
        reach = rng.uniform(*CAR_REACH_M[level])
        s_car = rng.uniform(lo_s + 0.5 * car_l, hi_s - 0.5 * car_l)
        if level == 2:  # the narrowest place: a sign or a container at the house wall opposite the car
            gap = rng.uniform(*NARROWEST_GAP_M)
            depth = max(0.4, width - reach - gap)
            reach = width - gap - depth  # (a little less than drawn where the sidewalk is narrow)
            kind, nominal, item_l = ("sign", 0.7, 0.5) if depth <= 0.75 else ("container", 1.0, 1.3)
            items.append(_Item(kind, s_car + rng.uniform(-0.3, 0.3) * car_l, item_l, -1.0, depth,
                               min(depth, nominal)))
            narrow_s = s_car
        items.insert(0, _Item("car", s_car, car_l, 1.0, reach, car_w))
    n_items = int(rng.integers(COUNT[level][0], COUNT[level][1] + 1))
    tries = 0
    while len(items) < n_items and tries < 60:
        tries += 1
        kind = str(rng.choice(["bin", "pole", "sign"] + (["container"] if level == 2 else [])))
        s = rng.uniform(lo_s, hi_s)
        if kind == "pole":
            r = rng.uniform(0.05, 0.15)
            item = _Item("pole", s, 2 * r, 1.0, rng.uniform(0.35, 0.6) + 2 * r, 2 * r)
        elif kind == "bin":
            item = _Item("bin", s, 0.6, 1.0 if rng.random() < 0.6 else -1.0, 0.7 + rng.uniform(0.0, 0.1), 0.7)
        elif kind == "container":
            item = _Item("container", s, 1.3, 1.0 if rng.random() < 0.5 else -1.0, 1.0 + rng.uniform(0.0, 0.1), 1.0)
        else:
            item = _Item("sign", s, 0.5, -1.0, 0.7, 0.7)
        if any(item.overlaps(o, 1.5) for o in items):  # 1.5 m between obstacles along the sidewalk
            continue
        items.append(item)
        if any(_free_width(items, width, o) < (NARROWEST_GAP_M[0] if narrow_s is not None and o.overlaps(items[1])
                                               else MIN_GAP_M[level]) for o in items):
            items.pop()

    obstacles, holes = [], []
    for k, item in enumerate(sorted(items, key=lambda o: o.s)):
        d = item.side * (half - item.depth + 0.5 * item.across)
        c = _at(path, np.array([item.s, item.s + 0.1]), d)
        heading = math.atan2(c[1, 1] - c[0, 1], c[1, 0] - c[0, 0])
        if item.kind == "pole":
            obstacles.append(static_obstacle(STATIC_IDS + k, "PILLAR", circle(0.5 * item.across), c[0], heading))
            holes.append(shapely.Point(*c[0]).buffer(0.5 * item.across, quad_segs=2))
        else:
            otype = "PARKED_VEHICLE" if item.kind == "car" else "UNKNOWN"
            obstacles.append(static_obstacle(STATIC_IDS + k, otype, rectangle(item.length, item.across), c[0],
                                             heading))
            holes.append(obstacles[-1].obstacle_shape.rotate_translate_local(c[0], heading).shapely_object)

    zone = band_polygon(path, -3.0, length + 3.0, -half, half)
    area = zone.difference(unary_union(holes))
    if not isinstance(area, shapely.Polygon):  # an obstacle closed the sidewalk for walkers: draw again
        area = max(getattr(area, "geoms", [zone]), key=lambda g: g.area)
    near_exit = band_polygon(path, -3.0, -2.0, -half + 0.05, half - 0.05)
    walkers = []
    t_narrow = None if narrow_s is None else (narrow_s - ego_s) / 1.2
    for j in range(int(rng.integers(WALKERS[level][0], WALKERS[level][1] + 1))):
        v = rng.uniform(0.9, 1.4)
        s0 = length + 2.0
        if j == 0 and t_narrow is not None:  # at the narrowest place about when the user gets there
            spawn = max(0, int(round((t_narrow - (s0 - narrow_s) / v + rng.uniform(-2.0, 2.0)) / DT_S)))
        else:
            spawn = int(rng.integers(0, max(1, int(0.5 * end))))
        p = _at(path, np.array([s0]), rng.uniform(0.0, half - 0.4))[0]
        walkers.append(Walker(spawn, (float(p[0]), float(p[1])), (), near_exit, v, rng.uniform(*WALKER_RADIUS_M),
                              rng.uniform(0.8, 1.2)))
    ego_d = rng.uniform(-0.3, 0.3)
    ego_xy = _at(path, np.array([ego_s]), ego_d)[0]
    goal_xy = _at(path, np.array([goal_s]))[0]
    far_exit = band_polygon(path, length + 2.0, length + 3.0, -half + 0.05, half - 0.05)
    shadow = Walker(0, (float(ego_xy[0]), float(ego_xy[1])), ((float(goal_xy[0]), float(goal_xy[1])),), far_exit,
                    1.2, 0.3)
    tracks = trim_to(simulate_walkers(area, walkers, n, courtesy=shadow, courtesy_radius_m=SHADOW_RADIUS_M[level]),
                     band_polygon(path, 0.0, length, -half, half).buffer(1.0))
    obstacles.extend(walker_obstacles(walkers, tracks))
    problem = _problem(path, ego_s, ego_d, rng.uniform(0.6, 1.2), goal_s, 2.0, width, goal_s - ego_s)
    return FamilyDraw(lanelets, obstacles, problem, (100, 101))
