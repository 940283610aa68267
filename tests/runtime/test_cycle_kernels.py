"""Smaller cycle kernels against NumPy references: collision and clearance, the J1 heap, complexity and
alpha_p, obstacle loading, emergency braking profile."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from reference import ref_planner as ref  # noqa: E402

from mhhtof.runtime.config import PlannerConfig  # noqa: E402
from mhhtof.runtime.kernels import candidates as ck  # noqa: E402
from mhhtof.runtime.kernels import collision as col  # noqa: E402
from mhhtof.runtime.kernels import cycle as cy  # noqa: E402
from mhhtof.runtime.kernels import layout as L  # noqa: E402
from mhhtof.runtime.kernels import prepare as pp  # noqa: E402
from mhhtof.runtime.profiles import PEDESTRIAN, VEHICLE  # noqa: E402
from mhhtof.runtime.world_model import Corridor, ObstacleSet, ReferencePath  # noqa: E402


@pytest.mark.parametrize("profile", [VEHICLE, PEDESTRIAN])
def test_collision_and_clearance_match_reference(profile):
    """The cycle's collision verdict (cost_dcmm.collide_stage2_cached, as _stage2_visit calls it) and the
    reported clearance (collision.candidate_min_clearance) against the NumPy reference."""
    from mhhtof.runtime.cost_config import CostConfig
    from mhhtof.runtime.kernels.cost_dcmm import (collide_stage2_cached, obstacle_lanes, prepare_obstacles,
                                                 stage2_scratch)
    rng = np.random.default_rng(17)
    n = 31
    offsets = np.array(profile.circle_offsets_m)
    radius = profile.circle_radius_m
    dcmm = CostConfig.for_profile(profile.name).dcmm_params(profile)
    phi = np.zeros(L.N_PHI)
    s2 = stage2_scratch(n)
    cand = np.zeros((1, L.N_FIELDS, n))
    hits = 0
    for _ in range(300):
        cand[0, L.F_X] = np.cumsum(rng.normal(0.5, 0.2, n))
        cand[0, L.F_Y] = np.cumsum(rng.normal(0, 0.1, n))
        cand[0, L.F_THETA] = rng.uniform(-np.pi, np.pi) + np.cumsum(rng.normal(0, 0.05, n))
        cand[0, L.F_COS_THETA] = np.cos(cand[0, L.F_THETA])
        cand[0, L.F_SIN_THETA] = np.sin(cand[0, L.F_THETA])
        k = int(rng.integers(1, 4))
        st = np.zeros((k, n, 4))
        st[:, :, 0] = rng.uniform(-5, 20, (k, 1)) + np.cumsum(rng.normal(0, 0.3, (k, n)), axis=1)
        st[:, :, 1] = rng.uniform(-5, 5, (k, 1))
        st[:, :, 2] = rng.uniform(-np.pi, np.pi, (k, 1))
        geom = np.column_stack((rng.uniform(0.2, 3, k), rng.uniform(0.2, 1.5, k), np.ones(k)))
        valid = (rng.random((k, n)) > 0.1).astype(np.uint8)
        cov = np.zeros((k, n, 3))
        cov[:, :, 0] = cov[:, :, 2] = 0.04
        cache = np.zeros((k, n, L.N_OBS_CACHE))
        lanes = obstacle_lanes(k, n)
        prepare_obstacles(st, cov, geom, valid, k, cache, lanes)
        traj = np.zeros((n, 8))
        traj[:, 1], traj[:, 2], traj[:, 3] = cand[0, L.F_X], cand[0, L.F_Y], cand[0, L.F_THETA]
        expect = ref.trajectory_collides(traj, st, geom[:, :2], valid, offsets, radius)
        got = collide_stage2_cached(cand, 0, n, 0.1, 3.0, 8.0, st, cache, lanes, geom, valid, k, offsets, radius,
                                    np.ones(L.N_PHI), dcmm, phi, s2)
        assert got == expect
        hits += got
        clear = col.candidate_min_clearance(cand, 0, n, st, geom, valid, k, offsets, radius)
        best = min((ref.circle_obb_distance(traj[t, 1] + o * np.cos(traj[t, 3]), traj[t, 2] + o * np.sin(traj[t, 3]),
                                            radius, *st[j, t, :3], *geom[j, :2])
                    for t in range(n) for j in range(k) if valid[j, t] for o in offsets), default=np.inf)
        assert clear == pytest.approx(best, abs=1e-9)
    assert 20 < hits < 280                      # both outcomes are exercised


def test_heap_pops_in_j1_order():
    rng = np.random.default_rng(3)
    n = 500
    info = np.zeros((n, cy.N_CI))
    info[:, cy.CI_J1] = rng.normal(size=n).round(1)             # many ties
    order = rng.permutation(n).astype(np.int64)
    for pos in range(n // 2 - 1, -1, -1):
        cy._heap_sift_down(order, info, n, pos)
    popped = []
    m = n
    while m:
        popped.append(order[0])
        m -= 1
        order[0] = order[m]
        if m > 1:
            cy._heap_sift_down(order, info, m, 0)
    expect = sorted(range(n), key=lambda i: (info[i, cy.CI_J1], i))
    assert popped == expect


def test_complexity_and_alpha():
    cfg = PlannerConfig.for_profile("vehicle")
    t = np.linspace(0, 3.0, 200)
    path = ReferencePath.from_points(np.column_stack((20 * np.sin(t), 20 * (1 - np.cos(t)))))   # kappa 0.05
    refa = Corridor.constant(path, 3, -3).kernel_array()
    prm = np.zeros(cy.N_PRM)
    prm[cy.P_CPLX_RADIUS] = 20.0
    prm[cy.P_CPLX_OBS_NORM] = 10.0
    prm[cy.P_CPLX_KAPPA_NORM] = 0.1
    prm[cy.P_CPLX_LOOKAHEAD] = 30.0
    st = np.zeros((20, 31, 4))
    st[:, :, 0] = np.linspace(-30, 30, 20)[:, None]
    valid = np.ones((20, 31), np.uint8)
    c = pp.complexity(refa, path.ds_m, 10.0, 0.0, 0.0, st, valid, 20, prm)
    near = int((np.abs(np.linspace(-30, 30, 20)) <= 20).sum())
    assert near >= 10 and c == 1.0                              # crowded: the density part saturates
    kappa_ahead = np.abs(path.kappa[(path.s >= 10.0 - path.ds_m) & (path.s <= 40.0 + path.ds_m)]).max()
    c_path = pp.complexity(refa, path.ds_m, 10.0, 0.0, 0.0, st, valid, 0, prm)
    assert c_path == pytest.approx(kappa_ahead / 0.1, rel=1e-3) and 0.4 < c_path < 0.6
    c_few = pp.complexity(refa, path.ds_m, 10.0, 0.0, 0.0, st[8:12], valid[8:12], 4, prm)  # 4 near, < kappa part
    assert c_few == pytest.approx(max(0.4, c_path))
    assert cfg.alpha_p_max - cfg.alpha_p_slope * 1.0 == pytest.approx(0.8)


def _filter_prm(v_max=13.9, a_phys=8.0, reach=2.7, interaction=30.0, dt=0.1):
    prm = np.zeros(cy.N_PRM)
    prm[cy.P_V_MAX], prm[cy.P_A_PHYS], prm[cy.P_REACH], prm[cy.P_OBS_INTERACTION], prm[cy.P_DT] = \
        v_max, a_phys, reach, interaction, dt
    return prm


def test_load_obstacles_copies_and_pads():
    n = 31
    src = ObstacleSet.from_arrays(np.ones((3, 10, 4)) * [[[1.0]], [[100.0]], [[2.0]]], [2, 2, 2], [1, 1, 1], [1, 2, 6])
    dst = [np.full((4, n, 4), 7.0), np.full((4, n, 3), 7.0), np.zeros((4, 3)), np.ones((4, n), np.uint8),
           np.zeros(4, np.int64)]
    meas = np.zeros(6)                                          # the ego at the origin, standing
    k = pp.load_obstacles(src.states, src.cov, src.geom, src.valid, src.types, meas, _filter_prm(), n, *dst)
    assert k == 2                                               # the one at (100, 100) is out of reach
    assert dst[4][:2].tolist() == [1, 6] and dst[3][:2, :10].all() and not dst[3][:2, 10:].any()
    assert (dst[0][:2, 10:] == 0).all() and dst[0][1, 0, 0] == 2.0


@pytest.mark.parametrize("v0, kept", [(0.0, False), (13.9, True)])
def test_load_obstacles_keeps_what_the_ego_can_reach(v0, kept):
    # an obstacle standing 45 m ahead: out of reach of a standing ego within 1 s (travel 4 m at 8 m/s^2, + 2.7 m
    # + 30 m + its radius 2.2 m = 38.9 m), within reach of one at 13.9 m/s (13.9 m by step 10: 48.8 m) - the
    # reach, not a fixed range
    n = 11
    states = np.zeros((1, n, 4))
    states[0, :, 0] = 45.0
    src = ObstacleSet.from_arrays(states, [4.0], [2.0], [1])
    dst = [np.zeros((1, n, 4)), np.zeros((1, n, 3)), np.zeros((1, 3)), np.zeros((1, n), np.uint8),
           np.zeros(1, np.int64)]
    meas = np.array([0.0, 0.0, 0.0, v0, 0.0, 0.0])
    k = pp.load_obstacles(src.states, src.cov, src.geom, src.valid, src.types, meas, _filter_prm(), n, *dst)
    assert k == (1 if kept else 0)


def _brake(start, decel=3.0, j_max=6.0):
    path = ReferencePath.from_points([[0, 0], [100, 0]])
    refa = Corridor.constant(path, 3, -3).kernel_array()
    lon = np.zeros((1, 31, ck.N_LON))
    info = np.zeros((1, ck.N_LON_INFO))
    cy.brake_lon(lon, info, 0, np.asarray(start, dtype=float), refa, path.ds_m, 0.1, decel, j_max,
                 np.zeros(L.N_REF_FIELDS))
    return lon[0]


def test_emergency_profile_brakes_to_a_stop():
    # from a = 0 at 6 m/s: ramp at 6 m/s^3 to -3, hold, ramp back to 0 exactly as v reaches 0
    lon = _brake([5.0, 6.0, 0.0, 0.5, 0.0, 0.0])
    v, a, s = lon[:, ck.L_S_D], lon[:, ck.L_S_DD], lon[:, ck.L_S]
    # trapezoid: v lost in the two ramps = 2 * 3^2 / (2 * 6) = 1.5 m/s, hold 4.5 / 3 = 1.5 s: stop at 2.5 s
    assert v[24] > 0.0 and v[26] == 0.0 and v[-1] == 0.0
    assert (np.diff(v) <= 1e-12).all() and (v >= 0).all()
    assert a.min() == pytest.approx(-3.0, abs=1e-9)
    assert np.abs(np.diff(a)).max() / 0.1 <= 6.0 + 1e-6          # sampled jerk within j_max
    # distance: v0^2 / (2 A) + v0 * A / (2 j) for the symmetric trapezoid
    np.testing.assert_allclose(s[-1], 5.0 + 36.0 / 6.0 + 6.0 * 3.0 / 12.0, atol=2e-3)


def test_emergency_profile_starts_from_the_measured_acceleration():
    # accelerating at +2 m/s^2: the deceleration ramps in at j_max, no step to -a_max
    lon = _brake([0.0, 5.0, 2.0, 0.0, 0.0, 0.0])
    a = lon[:, ck.L_S_DD]
    assert a[0] == 2.0 and a[1] == pytest.approx(2.0 - 0.6, abs=1e-9)
    assert np.abs(np.diff(a)).max() / 0.1 <= 6.0 + 1e-6
    assert lon[-1, ck.L_S_D] == 0.0
    # at rest it stays
    lon = _brake([3.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert (lon[:, ck.L_S] == 3.0).all() and (lon[:, ck.L_S_D] == 0.0).all()


def test_series_atan_matches_libm():
    import math

    xs = np.concatenate((np.linspace(-0.25, 0.25, 20001), np.linspace(-20, 20, 2001)))
    err = max(abs(ck.atan_small(x) - math.atan(x)) for x in xs)
    assert err < 1e-15
