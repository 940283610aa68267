"""Closed-loop behaviour of the planner on small constructed cases (pedestrian sidestep, emergency braking,
corridor footprint, risk asymmetry, speed tracking)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.planner import Planner, PlanStatus
from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ReferencePath


def _straight(half_width_m: float, length_m: float = 60.0):
    path = ReferencePath.from_points(np.array([[-5.0, 0.0], [length_m, 0.0]]))
    return path, Corridor.constant(path, half_width_m, -half_width_m)


def _oncoming(n: int, x0: float, v: float, length: float, width: float, typ: int, y: float = 0.0) -> ObstacleSet:
    st = np.zeros((1, n, 4))
    st[0, :, 0] = x0 - v * np.arange(n) * 0.1
    st[0, :, 1] = y
    st[0, :, 2] = math.pi
    st[0, :, 3] = v
    return ObstacleSet.from_arrays(st, [length], [width], [typ])


def _walk_to_meet(cfg: PlannerConfig, gap_m: float, cycles: int = 80):
    """Ego pedestrian at rest at the origin, a walker gap_m ahead coming head-on at 1 m/s in the same line.
    Returns (min centre-distance clearance [m], statuses, max |d| of the ego)."""
    path, cor = _straight(1.5)
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    ego = EgoState(0.0, 0.0, 0.0, 0.0)
    w = cfg.lambda_default_array()
    ox = gap_m
    min_gap = math.inf
    max_d = 0.0
    statuses = []
    for _ in range(cycles):
        obs = _oncoming(cfg.n_steps, ox, 1.0, 0.6, 0.6, 6)
        statuses.append(planner.plan(ego, obs, w, res))
        assert np.isfinite(res.trajectory).all()
        tr = res.trajectory[1]
        ego = EgoState(tr[1], tr[2], tr[3], tr[4], tr[5], tr[7])
        ox -= 0.1
        min_gap = min(min_gap, math.hypot(ego.x_m - ox, ego.y_m) - 0.35 - 0.3)
        max_d = max(max_d, abs(ego.y_m))
    return min_gap, statuses, max_d


def test_pedestrian_at_rest_sidesteps_an_oncoming_walker():
    cfg = PlannerConfig.for_profile("pedestrian")
    assert cfg.low_speed_lateral_below_mps > 0
    min_gap, statuses, max_d = _walk_to_meet(cfg, 4.5)
    assert min_gap > 0.1, min_gap                      # never touches the walker
    assert max_d > 0.5                                 # it stepped aside
    assert statuses[0] == PlanStatus.OK and PlanStatus.NO_FEASIBLE not in statuses


def test_pedestrian_without_low_speed_mode_cannot_sidestep():
    # SPEC §3's d(s) alone: at rest a comfort candidate keeps d, so no comfort answer avoids the walker (the
    # motivating bug); only the emergency answers (physical limits) get out of its way. They used to come within
    # 0.3 m (a close pass); since the least-harm answer prefers the largest physical clearance they keep ~0.4 m.
    cfg = PlannerConfig.for_profile("pedestrian", low_speed_lateral_below_mps=0.0)
    min_gap, statuses, _ = _walk_to_meet(cfg, 4.5)
    emergency = {PlanStatus.EMERGENCY_BRAKE, PlanStatus.EMERGENCY_EVASIVE, PlanStatus.LEAST_HARM,
                 PlanStatus.NO_FEASIBLE}
    assert emergency & set(statuses) and min_gap > 0.3, min_gap     # no close pass


def test_low_speed_lateral_mode_needs_a_holonomic_profile():
    with pytest.raises(ValueError, match="low_speed_lateral_below_mps"):
        PlannerConfig.for_profile("vehicle", low_speed_lateral_below_mps=0.5)
    with pytest.raises(ValueError, match="low_speed_lateral_below_mps"):
        PlannerConfig.for_profile("pedestrian", low_speed_lateral_below_mps=-1.0)


def test_pedestrian_crossing_the_low_speed_threshold_stays_smooth():
    # accelerate from rest through 0.5 m/s with a lateral offset to reach: both modes in one run, continuity kept
    cfg = PlannerConfig.for_profile("pedestrian")
    path, cor = _straight(1.5)
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    ego = EgoState(0.0, 0.6, 0.0, 0.0)
    w = cfg.lambda_default_array()
    obs = ObstacleSet.empty(cfg.n_steps)
    prev_a = 0.0
    for c in range(60):
        assert planner.plan(ego, obs, w, res) == PlanStatus.OK
        tr = res.trajectory[1]
        assert np.isfinite(res.trajectory).all()
        if c > 0:
            assert abs(tr[5] - prev_a) / 0.1 <= cfg.profile.j_max_mps3 + 1e-6
        prev_a = tr[5]
        ego = EgoState(tr[1], tr[2], tr[3], tr[4], tr[5], tr[7])
    assert ego.v_mps > 0.9


def test_corridor_check_uses_the_turned_rectangle_footprint():
    # a lane change that ends exactly at the shrunk edge: the centre never crosses d_left - w/2, but while the
    # car is turned its front corner does (extent hl |sin dtheta| + hw cos dtheta), so the footprint check fails
    from mhhtof.runtime.kernels import candidates as ck
    from mhhtof.runtime.kernels import layout as L
    from mhhtof.runtime.kernels.feasibility import LIM_HALF_LENGTH, OK, V_CORRIDOR, limits_vector
    from mhhtof.runtime.profiles import VEHICLE

    path, cor = _straight(1.75, 200.0)
    refa = cor.kernel_array()
    n, dt = 31, 0.1
    lon = np.zeros((1, n, ck.N_LON))
    info = np.zeros((1, ck.N_LON_INFO))
    cand = np.zeros((1, L.N_FIELDS, n))
    start = np.array([10.0, 8.0, 0.0, 0.0, 0.0, 0.0])
    ck.generate_lon(lon, info, 0, ck.KIND_VELOCITY, 3.0, 8.0, 0.0, start, refa, path.ds_m, dt, n, 0.1, 0.1, 1.0,
                    8.0, np.zeros(L.N_REF_FIELDS))
    limits = limits_vector(100.0, 100.0, 1000.0, 100.0, 100.0, VEHICLE.half_width_m)
    d_edge = 1.75 - VEHICLE.half_width_m
    reference_point_only = ck.generate_candidate(cand, 0, lon, 0, info[0, ck.LI_ARC], d_edge, start, dt, n,
                                                 limits, True)[0]
    limits[LIM_HALF_LENGTH] = VEHICLE.half_length_m
    footprint = ck.generate_candidate(cand, 0, lon, 0, info[0, ck.LI_ARC], d_edge, start, dt, n, limits, True)[0]
    assert reference_point_only == OK and footprint == V_CORRIDOR
    # a target 0.15 m inside leaves room for the corners of this manoeuvre
    assert ck.generate_candidate(cand, 0, lon, 0, info[0, ck.LI_ARC], d_edge - 0.15, start, dt, n, limits,
                                 True)[0] == OK


def _corner_case(left_m: np.ndarray, path: ReferencePath, reach_m: float, d0: float, d_end: float,
                 s0: float = 10.0, v: float = 8.0) -> int:
    """Violation code of one vehicle candidate (velocity keeping at v, lateral d0 -> d_end) on a straight path
    whose left edge is left_m per sample (right edge -3 m), with the corridor's rows built for reach_m."""
    from mhhtof.runtime.kernels import candidates as ck
    from mhhtof.runtime.kernels import layout as L
    from mhhtof.runtime.kernels.feasibility import LIM_HALF_LENGTH, limits_vector
    from mhhtof.runtime.profiles import VEHICLE

    cor = Corridor(path, left_m, np.full(path.n_points, -3.0))
    refa = cor.kernel_array(reach_m=reach_m)
    n, dt = 31, 0.1
    lon = np.zeros((1, n, ck.N_LON))
    info = np.zeros((1, ck.N_LON_INFO))
    cand = np.zeros((1, L.N_FIELDS, n))
    start = np.array([s0, v, 0.0, d0, 0.0, 0.0])
    ck.generate_lon(lon, info, 0, ck.KIND_VELOCITY, 3.0, v, 0.0, start, refa, path.ds_m, dt, n, 0.1, 0.1, 1.0,
                    v, np.zeros(L.N_REF_FIELDS))
    limits = limits_vector(100.0, 100.0, 1000.0, 100.0, 100.0, VEHICLE.half_width_m)
    limits[LIM_HALF_LENGTH] = VEHICLE.half_length_m
    return ck.generate_candidate(cand, 0, lon, 0, info[0, ck.LI_ARC], d_end, start, dt, n, limits, True)[0]


def test_front_corners_meet_the_edge_where_they_are():
    # the road narrows ahead (left edge 1.6 m -> 1.2 m at s = 30, BEL_Leuven-19_1's class): a car holding d = 0.6
    # keeps its centre's edge clear (0.6 + 0.805 < 1.6) until its centre reaches s = 30, but its front corners
    # are half a length (2.25 m) ahead and cross the narrowed edge first
    from mhhtof.runtime.kernels.feasibility import OK, V_CORRIDOR
    from mhhtof.runtime.profiles import VEHICLE

    path = ReferencePath.from_points(np.array([[-5.0, 0.0], [200.0, 0.0]]))
    left = np.where(path.s < 30.0, 1.6, 1.2)
    # horizon 3 s at 8 m/s from s = 5: the centre ends at s = 29 (short of the step), the front at 31.25
    assert _corner_case(left, path, 0.0, 0.6, 0.6, s0=5.0) == OK                     # the middle alone: inside
    assert _corner_case(left, path, VEHICLE.half_length_m, 0.6, 0.6, s0=5.0) == V_CORRIDOR
    assert _corner_case(left, path, VEHICLE.half_length_m, 0.3, 0.3, s0=5.0) == OK   # 0.3 + 0.805 < 1.2


def test_an_edge_that_moves_in_past_the_start_offset_is_kept():
    # the start footprint widens the corridor only where it starts beyond an edge: a car well inside at the start
    # (d = 0.6, 1.405 < 1.6) may not hold its offset into a narrowing to 1.2 m ahead (before, every state was
    # widened to the start footprint, so it could)
    from mhhtof.runtime.kernels.feasibility import OK, V_CORRIDOR
    from mhhtof.runtime.profiles import VEHICLE

    path = ReferencePath.from_points(np.array([[-5.0, 0.0], [200.0, 0.0]]))
    left = np.where(path.s < 20.0, 1.6, 1.2)
    assert _corner_case(left, path, 0.0, 0.6, 0.6, s0=5.0) == V_CORRIDOR
    # moving in, it fits (its rear corner swinging out is judged where it is, behind: the corridor's own reach)
    assert _corner_case(left, path, VEHICLE.half_length_m, 0.6, 0.3, s0=5.0) == OK
    # a car that starts over the edge (1.0 + 0.805 > 1.6) may stay as far out as it starts
    assert _corner_case(np.full(path.n_points, 1.6), path, 0.0, 1.0, 1.0, s0=5.0) == OK
    assert _corner_case(np.full(path.n_points, 1.6), path, 0.0, 1.1, 1.1, s0=5.0) == OK


def test_a_car_steering_away_from_a_converging_edge_is_judged_by_its_rear_corner_where_it_is():
    # the left edge converges (2.0 m at s = 15 down to 1.2 m at s = 31, USA_US101-5_1's start widening fading
    # out): a car starting near it steers right; turned right, its rear-left corner swings out by hl sin dtheta,
    # but that corner is 2.25 m behind the centre, where the edge is wider. Checked against the centre's edge
    # (reach 0) the same manoeuvre is rejected, which left the car no comfort candidate at all.
    from mhhtof.runtime.kernels.feasibility import OK, V_CORRIDOR
    from mhhtof.runtime.profiles import VEHICLE

    path = ReferencePath.from_points(np.array([[-5.0, 0.0], [200.0, 0.0]]))
    left = np.interp(path.s, [15.0, 31.0], [2.0, 1.2])
    for v in (4.0, 6.0):
        assert _corner_case(left, path, 0.0, 0.7, -0.3, s0=20.0, v=v) == V_CORRIDOR
        assert _corner_case(left, path, VEHICLE.half_length_m, 0.7, -0.3, s0=20.0, v=v) == OK


def test_corner_offsets_with_constant_edges_are_the_largest_extent():
    # constant edges: the six-point check is the footprint's largest extent per side against the middle's edge
    from mhhtof.runtime.kernels.feasibility import OK, corner_offsets, corridor_corners_ok

    rng = np.random.default_rng(3)
    hl, hw = 2.254, 0.805
    for _ in range(2000):
        tan_dt, kr, d = rng.uniform(-0.5, 0.5), rng.uniform(-0.15, 0.15), rng.uniform(-1.5, 1.5)
        left, right = rng.uniform(0.5, 3.0), -rng.uniform(0.5, 3.0)
        inv = 1.0 / (1.0 - kr * d)
        cos_dt = 1.0 / math.sqrt(1.0 + tan_dt * tan_dt)
        fl, rl, ml, fr, rr, mr = corner_offsets(tan_dt, cos_dt, inv, kr, hl, hw)
        ext = hl * abs(tan_dt) * cos_dt + hw * cos_dt
        k = abs(kr) * inv
        bulge = 0.5 * hl * hl * k / (1.0 + hw * k)
        ext_l, ext_r = (ext, ext + bulge) if kr > 0 else (ext + bulge, ext)
        assert max(fl, rl, ml) == pytest.approx(ext_l, abs=1e-12)
        assert max(fr, rr, mr) == pytest.approx(ext_r, abs=1e-12)
        code = corridor_corners_ok(d, fl, rl, ml, fr, rr, mr, left, left, left, right, right, right, hw,
                                   -math.inf, -math.inf, -math.inf, math.inf, math.inf, math.inf)
        inside = d + ext_l <= left + 1e-9 and d - ext_r >= right - 1e-9
        assert (code == OK) == inside or abs(d + ext_l - left) < 1e-9 or abs(d - ext_r - right) < 1e-9
    # a disc: its radius whatever its heading
    assert corner_offsets(0.4, 1.0 / math.sqrt(1.16), 1.0, 0.1, 0.0, 0.35) == (0.35,) * 6


@pytest.mark.parametrize("ego_profile, obstacle", [("vehicle", "pedestrian"), ("pedestrian", "car")])
def test_risk_is_asymmetric_between_a_car_and_a_pedestrian(ego_profile, obstacle):
    # collision probability is symmetric, harm is not: in a car-pedestrian encounter the pedestrian's harm
    # (lighter, vulnerable: larger velocity change on the VRU harm curve) dominates, whoever is the ego
    cfg = PlannerConfig.for_profile(ego_profile)
    v_ego = 8.0 if ego_profile == "vehicle" else 1.2
    half = 1.75 if ego_profile == "vehicle" else 1.2
    path, cor = _straight(half)
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    n = cfg.n_steps
    st = np.zeros((1, n, 4))
    if obstacle == "pedestrian":      # a walker standing just beside the lane, 12 m ahead
        st[0, :, :2] = [12.0, half + 0.6]
        dims, typ = (0.6, 0.6), 6
    else:                             # a car creeping along just beside the sidewalk, 4 m ahead
        st[0, :, 0] = 4.0 + 2.0 * np.arange(n) * 0.1
        st[0, :, 1] = half + 1.0
        st[0, :, 3] = 2.0
        dims, typ = (4.5, 1.8), 1
    obs = ObstacleSet.from_arrays(st, [dims[0]], [dims[1]], [typ])
    assert planner.plan(EgoState(0.0, 0.0, 0.0, v_ego), obs, cfg.lambda_default_array(), res) >= 0
    assert res.ego_risk > 0.0 and res.obstacle_risk > 0.0
    if ego_profile == "vehicle":
        assert res.obstacle_risk > 2.0 * res.ego_risk
    else:
        assert res.ego_risk > 2.0 * res.obstacle_risk
