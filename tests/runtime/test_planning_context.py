"""PlanningContext (runtime/planning_context.py): the planner corridor's shaping, the goal's span and window, and
the context's checks, on a straight lane whose answers are known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mhhtof.runtime.goal_region import GoalRegion
from mhhtof.runtime.planning_context import (CorridorShaping, GoalSpan, PlanningContext, goal_span_on_path,
                                             goal_window_for, piecewise_constant_at, shape_planner_corridor)
from mhhtof.runtime.profiles import get_profile
from mhhtof.runtime.scenario_tracks import ObstacleTracks
from mhhtof.runtime.world_model import Corridor, EgoState, ReferencePath

PED = get_profile("pedestrian")  # a disc: half width 0.35 m
NAN2 = (math.nan, math.nan)


@pytest.fixture(scope="module")
def ref() -> ReferencePath:
    return ReferencePath.from_points(np.array([[0.0, 0.0], [100.0, 0.0]]), ds_m=0.5)


def _rect_goal(x0: float, x1: float, y0: float, y1: float, steps=(50, 60), velocity=NAN2) -> GoalRegion:
    return GoalRegion(time_steps=np.array([steps], dtype=np.int64), velocity_mps=np.array([velocity]),
                      orientation_rad=np.array([NAN2]),
                      polygon_vertices=np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]),
                      polygon_offsets=np.array([0, 4], dtype=np.int64), polygon_state=np.array([0], dtype=np.int64),
                      circles=np.zeros((0, 4)), center_xy=np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1)]))


def _at(corridor: Corridor, s: float) -> tuple[float, float]:
    return corridor.bounds_at(s)


def test_margin_only_on_a_wide_lane(ref):
    lane = Corridor.constant(ref, 2.0, -2.0)
    shaped = shape_planner_corridor(ref, lane, None, (5.0, 0.0), PED, CorridorShaping(margin_m=0.1))
    assert np.allclose(shaped.d_left_m, 1.9) and np.allclose(shaped.d_right_m, -1.9)
    assert shaped.reference_path is ref


def test_margin_keeps_the_ego_width_plus_a_tenth_on_a_narrow_lane(ref):
    lane = Corridor.constant(ref, 0.42, -0.42)  # 0.84 m: 0.04 m spare per side beyond 0.7 + 0.1
    shaped = shape_planner_corridor(ref, lane, None, (5.0, 0.0), PED, CorridorShaping(margin_m=0.1))
    assert np.allclose(shaped.d_left_m, 0.40) and np.allclose(shaped.d_right_m, -0.40)


def test_goal_narrowing_tapers_in_inside_the_goal(ref):
    lane = Corridor.constant(ref, 2.0, -2.0)
    span = GoalSpan(60.0, 80.0, -0.5, 0.5)
    shaped = shape_planner_corridor(ref, lane, span, (5.0, 0.0), PED, CorridorShaping(margin_m=0.1, goal_taper_m=4.0))
    # from entry + taper on: the goal's 0.5 m plus half width and margin, less the margin
    assert _at(shaped, 70.0) == pytest.approx((0.5 + 0.35, -0.5 - 0.35))
    assert _at(shaped, 64.0) == pytest.approx((0.5 + 0.35, -0.5 - 0.35))
    assert _at(shaped, 62.0)[0] == pytest.approx(0.5 * 1.9 + 0.5 * 0.85)  # halfway through the taper
    assert _at(shaped, 90.0) == pytest.approx((1.9, -1.9))      # after the goal


def test_goal_narrowing_leaves_the_road_before_the_goal_open(ref):
    """Nothing is narrowed before the goal's stretch: the way around a parked truck or a crossing person just
    before it stays open (C-DEU_B471-1_3, OSC_PedestrianCollision-1_1 stopped or slowed in the old taper)."""
    lane = Corridor.constant(ref, 2.0, -2.0)
    span = GoalSpan(60.0, 70.0, -0.5, 0.5)
    shaped = shape_planner_corridor(ref, lane, span, (5.0, 0.0), PED, CorridorShaping(margin_m=0.1, goal_taper_m=20.0))
    for s in (30.0, 45.0, 59.9):
        assert _at(shaped, s) == pytest.approx((1.9, -1.9))
    # a 10 m stretch with a 20 m taper: it tapers in over half the stretch, so its far half is narrowed
    assert _at(shaped, 62.5)[0] == pytest.approx(0.5 * 1.9 + 0.5 * 0.85)
    assert _at(shaped, 67.0) == pytest.approx((0.5 + 0.35, -0.5 - 0.35))


def test_start_widening_contains_an_ego_across_the_edge(ref):
    lane = Corridor.constant(ref, 2.0, -2.0)
    shaping = CorridorShaping(margin_m=0.1, start_hold_m=10.0, start_fade_m=30.0)
    shaped = shape_planner_corridor(ref, lane, None, (20.0, 1.9), PED, shaping)
    reach = 0.35 + 0.1 + 0.05
    assert _at(shaped, 20.0)[0] == pytest.approx(1.9 + reach - 0.1)   # the bulge, less the margin
    assert _at(shaped, 20.0)[1] == pytest.approx(-1.9)                # the other side is not widened
    assert _at(shaped, 45.0)[0] == pytest.approx(0.5 * (1.9 + reach) + 0.5 * 2.0 - 0.1)  # fading
    assert _at(shaped, 70.0)[0] == pytest.approx(1.9)


def test_goal_span_and_window(ref):
    goal = _rect_goal(27.0, 29.0, -1.5, 1.5, steps=(50, 60), velocity=(0.5, 1.5))
    span = goal_span_on_path(ref, goal, 28.0)
    assert span == pytest.approx((27.0, 29.0, -1.5, 1.5), abs=1e-9)
    window = goal_window_for(goal, span, 28.0, 0.1)
    assert (window.entry_m, window.exit_m, window.centre_m) == pytest.approx((27.0, 29.0, 28.0), abs=1e-9)
    assert (window.t_start_s, window.t_end_s) == pytest.approx((5.0, 6.0))
    assert (window.v_lo_mps, window.v_hi_mps) == (0.5, 1.5)
    # a goal centre off the projected stretch widens it; vertices far from the path are left out
    assert goal_span_on_path(ref, goal, 35.0)[:2] == pytest.approx((27.0, 35.0), abs=1e-9)
    wide = _rect_goal(27.0, 29.0, -1.5, 30.0)
    assert goal_span_on_path(ref, wide, None) == pytest.approx((27.0, 29.0, -1.5, -1.5), abs=1e-9)


def test_no_position_goal_has_no_span_or_window(ref):
    goal = GoalRegion(time_steps=np.array([[33, 33]], dtype=np.int64), velocity_mps=np.array([NAN2]),
                      orientation_rad=np.array([NAN2]), polygon_vertices=np.zeros((0, 2)),
                      polygon_offsets=np.array([0], dtype=np.int64), polygon_state=np.zeros(0, dtype=np.int64),
                      circles=np.zeros((0, 4)), center_xy=np.full(2, math.nan))
    assert goal_span_on_path(ref, goal, None) is None and goal_window_for(goal, None, None, 0.1) is None
    ctx = PlanningContext.build(name="t", profile=PED, dt_s=0.1, reference_path=ref,
                                lane_corridor=Corridor.constant(ref, 2.0, -2.0), goal=goal, goal_s_m=None,
                                v_desired_mps=1.2, tracks=ObstacleTracks.empty(0.1),
                                initial_state=EgoState(5.0, 0.0, 0.0, 1.0), shaping=CorridorShaping())
    assert ctx.goal_span is None and ctx.goal_window is None and ctx.goal_circles is None
    assert ctx.v_default_mps == 1.2 and ctx.speed_limit_at(50.0) == 1.2 and not ctx.speed_limit_from_sign.any()


def test_build_and_checks(ref):
    goal = _rect_goal(60.0, 70.0, -1.0, 1.0, velocity=(0.2, 1.0))
    lane = Corridor.constant(ref, 2.0, -2.0)
    limits = np.where(ref.s < 50.0, 1.5, 1.0)
    kwargs = dict(name="t", profile=PED, dt_s=0.1, reference_path=ref, lane_corridor=lane, goal=goal,
                  goal_s_m=65.0, v_desired_mps=1.2, tracks=ObstacleTracks.empty(0.1),
                  initial_state=EgoState(5.0, 0.0, 0.0, 1.0), shaping=CorridorShaping(),
                  speed_limit_mps=limits, speed_limit_from_sign=ref.s < 50.0)
    ctx = PlanningContext.build(**kwargs)
    assert ctx.v_default_mps == 1.0                    # capped by the goal's speed top
    assert ctx.speed_limit_at(49.9) == 1.5 and ctx.speed_limit_at(50.0) == 1.0 and ctx.speed_limit_at(-5.0) == 1.5
    assert ctx.goal_time_steps == (50, 60) and ctx.has_position_goal
    with pytest.raises(ValueError, match="speed_limit_mps"):
        PlanningContext.build(**{**kwargs, "speed_limit_mps": limits[:-1]})
    other = ReferencePath.from_points(np.array([[0.0, 0.0], [100.0, 0.0]]), ds_m=0.5)
    with pytest.raises(ValueError, match="lane_corridor"):
        PlanningContext.build(**{**kwargs, "lane_corridor": Corridor.constant(other, 2.0, -2.0)})
    fields = {name: getattr(ctx, name) for name in ctx.__dataclass_fields__}
    with pytest.raises(ValueError, match="goal_window"):
        PlanningContext(**{**fields, "goal_window": None})
    with pytest.raises(ValueError, match="tracks.dt_s"):
        PlanningContext(**{**fields, "tracks": ObstacleTracks.empty(0.2)})
    with pytest.raises(ValueError, match="margin_m"):
        CorridorShaping(margin_m=-0.1)


def test_piecewise_constant_at():
    s = np.array([0.0, 1.0, 2.0])
    v = np.array([5.0, 6.0, 7.0])
    assert [piecewise_constant_at(s, v, x) for x in (-1.0, 0.0, 0.99, 1.0, 2.5)] == [5.0, 5.0, 5.0, 6.0, 7.0]
