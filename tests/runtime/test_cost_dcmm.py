"""DCMM stage-2 kernel (SPEC §7): terms against the NumPy reference, analytic cases, and a
run of every cost kernel with NUMBA_DISABLE_JIT=1 (coverage of the kernel bodies)."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from reference.ref_costs import random_scene, ref_stage2_terms  # noqa: E402

from mhhtof.runtime.cost_config import CostConfig  # noqa: E402
from mhhtof.runtime.kernels import layout as L  # noqa: E402
from mhhtof.runtime.kernels.cost_dcmm import (  # noqa: E402
    N_DCMM_PARAMS, prepare_obstacles, stage2_terms,
)
from mhhtof.runtime.kernels.risk import footprint_gaussian_mass  # noqa: E402
from mhhtof.runtime.profiles import PEDESTRIAN, VEHICLE  # noqa: E402

DT = 0.1
N = 31
H = (N - 1) * DT


def _phi(sc, i, profile, cfg, weights=None, t_end=H, v_des=None, n_obs=None):
    phi = np.full(L.N_PHI, np.nan)
    weights = np.ones(L.N_PHI) if weights is None else weights
    v_des = profile.v_desired_mps if v_des is None else v_des
    n_obs = sc["obs_state"].shape[0] if n_obs is None else n_obs
    stage2_terms(sc["cand"], i, N, DT, t_end, v_des, sc["obs_state"], sc["obs_cov"], sc["obs_geom"],
                 sc["obs_valid"], n_obs, np.array(profile.circle_offsets_m), profile.circle_radius_m, weights,
                 cfg.dcmm_params(profile), phi)
    return phi


def _assert_terms_close(got, want, near=False):
    """Kernel terms vs ref_stage2_terms: AE, JM, VO, OPP, SC to rounding; RFP within the kernel's erfc
    approximation (relative error 1.2e-7) against scipy's exact ndtr. near: obstacles within a few metres, where
    the kernel's 5-sigma cut-off (neglected mass < 2.9e-7 per pair; the reference has none) shows too."""
    exact = [L.PHI_AE, L.PHI_JM, L.PHI_VO, L.PHI_OPP, L.PHI_SC]
    np.testing.assert_allclose(got[exact], want[exact], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(got[L.PHI_RFP], want[L.PHI_RFP], rtol=1e-5 if near else 1e-6,
                               atol=1e-7 if near else 1e-9)


@pytest.mark.parametrize("profile", [VEHICLE, PEDESTRIAN], ids=["vehicle", "pedestrian"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_stage2_terms_match_reference(profile, seed):
    rng = np.random.default_rng(10 + seed)
    sc = random_scene(rng, n_obs=6, spread_m=6.0 if profile is VEHICLE else 3.0, general_cov=seed == 2)
    cfg = CostConfig(opp_cutoff_m=8.0 if seed == 1 else 30.0, sc_cutoff_m=10.0 if seed == 1 else 30.0)
    t_end = [H, 2.0, 1.3][seed]
    for i in range(sc["cand"].shape[0]):
        got = _phi(sc, i, profile, cfg, t_end=t_end)
        want = ref_stage2_terms(sc["cand"][i], DT, t_end, profile.v_desired_mps, sc["obs_state"], sc["obs_cov"],
                                sc["obs_geom"], sc["obs_valid"], np.array(profile.circle_offsets_m),
                                profile.circle_radius_m, np.ones(6), cfg, profile)
        _assert_terms_close(got, want)
    # the scenes exercise every obstacle term
    assert all(np.any([_phi(sc, i, profile, cfg)[t] > 0 for i in range(3)]) for t in (L.PHI_OPP, L.PHI_RFP, L.PHI_SC))


def test_prepare_obstacles_matches_numpy():
    sc = random_scene(np.random.default_rng(15), n_obs=7, spread_m=5.0, general_cov=True)
    k_obs, n = sc["obs_state"].shape[:2]
    sc["obs_valid"][2, 20:] = 0          # an obstacle whose prediction ends early
    cache = np.full((k_obs, n, L.N_OBS_CACHE), np.nan)
    lanes = np.full((k_obs, L.N_OBS_LANES, L.lanes_for(n)), np.nan)
    prepare_obstacles(sc["obs_state"], sc["obs_cov"], sc["obs_geom"], sc["obs_valid"], k_obs, cache, lanes)
    for j in range(k_obs):
        for k in (0, 13, n - 1):
            cov = np.array([[sc["obs_cov"][j, k, 0], sc["obs_cov"][j, k, 1]],
                            [sc["obs_cov"][j, k, 1], sc["obs_cov"][j, k, 2]]])
            evals, vecs = np.linalg.eigh(cov)
            axis = np.array([cache[j, k, L.OC_AX_C], cache[j, k, L.OC_AX_S]])
            if evals[1] - evals[0] > 1e-6 * evals.sum():   # (isotropic at k = 0: any axis is principal)
                assert abs(axis @ vecs[:, 1]) == pytest.approx(1.0, abs=1e-9)   # the larger-variance axis
            assert cache[j, k, L.OC_K1] == pytest.approx(1 / math.sqrt(2 * evals[1]), rel=1e-9)
            assert cache[j, k, L.OC_K2] == pytest.approx(1 / math.sqrt(2 * evals[0]), rel=1e-9)
            assert cache[j, k, L.OC_TRACE] == pytest.approx(np.trace(cov), rel=1e-12)
            inv = np.linalg.inv(cov)
            np.testing.assert_allclose(cache[j, k, [L.OC_ICXX, L.OC_ICXY, L.OC_ICYY]],
                                       [inv[0, 0], inv[0, 1], inv[1, 1]], rtol=1e-9)
            th = sc["obs_state"][j, k, L.O_THETA]
            assert (cache[j, k, L.OC_COS], cache[j, k, L.OC_SIN]) == pytest.approx((math.cos(th), math.sin(th)))
    # lanes: the live steps' position and heading direction; zero, invalid, in absent steps and the padding
    live = sc["obs_valid"][:k_obs].astype(bool)
    st = sc["obs_state"]
    np.testing.assert_array_equal(lanes[:, L.OL_VALID, :n], live.astype(float))
    np.testing.assert_array_equal(lanes[:, L.OL_X, :n][live], st[:, :, L.O_X][live])
    np.testing.assert_array_equal(lanes[:, L.OL_Y, :n][live], st[:, :, L.O_Y][live])
    np.testing.assert_allclose(lanes[:, L.OL_COS, :n][live], np.cos(st[:, :, L.O_THETA][live]), rtol=1e-15)
    np.testing.assert_allclose(lanes[:, L.OL_SIN, :n][live], np.sin(st[:, :, L.O_THETA][live]), atol=1e-15)
    assert not lanes[:, L.OL_VALID, n:].any() and not lanes[2, L.OL_VALID, 20:].any()
    assert np.isfinite(lanes).all()


def test_nearest_clearance_matches_the_reference_per_step():
    """nearest_clearance's vectorised pass = min over live obstacles of the exact circle-box clearance."""
    from reference.ref_costs import ref_ego_obstacle_clearance
    from mhhtof.runtime.kernels.cost_dcmm import nearest_clearance, obstacle_lanes, stage2_scratch
    for seed in range(4):
        sc = random_scene(np.random.default_rng(70 + seed), n_obs=5, spread_m=1.5 + 2.0 * seed)
        k_obs, n = sc["obs_state"].shape[:2]
        sc["obs_valid"][1, 25:] = 0
        sc["obs_valid"][3, :4] = 0
        cache = np.zeros((k_obs, n, L.N_OBS_CACHE))
        lanes = obstacle_lanes(k_obs, n)
        prepare_obstacles(sc["obs_state"], sc["obs_cov"], sc["obs_geom"], sc["obs_valid"], k_obs, cache, lanes)
        for profile in (VEHICLE, PEDESTRIAN):
            off = np.array(profile.circle_offsets_m)
            r = profile.circle_radius_m
            for i in range(sc["cand"].shape[0]):
                s2 = stage2_scratch(n)
                lowest = nearest_clearance(sc["cand"], i, n, lanes, sc["obs_geom"], k_obs, off, r, s2)
                c = sc["cand"][i]
                want = np.full(n, np.inf)
                for k in range(n):
                    for j in range(k_obs):
                        if sc["obs_valid"][j, k]:
                            o = sc["obs_state"][j, k]
                            want[k] = min(want[k], ref_ego_obstacle_clearance(
                                c[L.F_X, k], c[L.F_Y, k], c[L.F_THETA, k], off, r, o[L.O_X], o[L.O_Y],
                                o[L.O_THETA], sc["obs_geom"][j, L.G_HALF_LENGTH], sc["obs_geom"][j, L.G_HALF_WIDTH]))
                np.testing.assert_allclose(s2[L.S2_NEAR, :n], want, rtol=1e-12, atol=1e-12)
                assert np.isinf(s2[L.S2_NEAR, n:]).all()
                assert lowest == s2[L.S2_NEAR].min()


def test_footprint_free_on_the_contact_steps_equals_the_test_of_every_step():
    """The emergency pass's exact rectangle test (emergency.footprint_free) tests only the steps where the
    covering circles touch (s2[S2_NEAR] <= 0 of the collision test): the same answer as the rectangle test of
    every step, because the circles contain the rectangle. Scenes from clear to crowded, so that both answers
    occur."""
    from mhhtof.runtime.kernels.cost_dcmm import nearest_clearance, obstacle_lanes, stage2_scratch
    from mhhtof.runtime.kernels.emergency import footprint_free
    from mhhtof.runtime.kernels.geometry import boxes_overlap
    hl, hw = VEHICLE.length_m / 2.0, VEHICLE.width_m / 2.0
    off = np.array(VEHICLE.circle_offsets_m)
    r = VEHICLE.circle_radius_m
    answers = set()
    for seed in range(24):
        sc = random_scene(np.random.default_rng(900 + seed), n_cand=6, n_obs=4, spread_m=1.0 + 0.5 * seed)
        k_obs, n = sc["obs_state"].shape[:2]
        sc["obs_valid"][0, 20:] = 0
        cache = np.zeros((k_obs, n, L.N_OBS_CACHE))
        lanes = obstacle_lanes(k_obs, n)
        prepare_obstacles(sc["obs_state"], sc["obs_cov"], sc["obs_geom"], sc["obs_valid"], k_obs, cache, lanes)
        st, geom = sc["obs_state"], sc["obs_geom"]
        for i in range(sc["cand"].shape[0]):
            c = sc["cand"][i]
            s2 = stage2_scratch(n)
            nearest_clearance(sc["cand"], i, n, lanes, geom, k_obs, off, r, s2)
            every = not any(
                sc["obs_valid"][j, k] and boxes_overlap(
                    st[j, k, L.O_X] - c[L.F_X, k], st[j, k, L.O_Y] - c[L.F_Y, k], c[L.F_COS_THETA, k],
                    c[L.F_SIN_THETA, k], hl, hw, math.cos(st[j, k, L.O_THETA]), math.sin(st[j, k, L.O_THETA]),
                    geom[j, L.G_HALF_LENGTH], geom[j, L.G_HALF_WIDTH])
                for k in range(n) for j in range(k_obs))
            got = footprint_free(sc["cand"], i, n, st, geom, sc["obs_valid"], k_obs, hl, hw, s2[L.S2_NEAR])
            assert got == every, (seed, i)
            answers.add((bool(got), bool(s2[L.S2_NEAR].min() <= 0.0)))
    # clear (circles and rectangle), circles touching but the rectangle clear, and a real contact all occur
    assert answers == {(True, False), (True, True), (False, True)}


def _collides_reference(c, sc, n_use, off, r):
    """The NumPy reference's collision verdict (every circle, step and live obstacle) for candidate row c."""
    from reference.ref_planner import trajectory_collides_vec
    traj = np.zeros((c.shape[1], 8))
    traj[:, 1], traj[:, 2], traj[:, 3] = c[L.F_X], c[L.F_Y], c[L.F_THETA]
    return trajectory_collides_vec(traj, sc["obs_state"][:n_use], sc["obs_geom"][:n_use, :2],
                                   sc["obs_valid"][:n_use], off, r)


def test_fused_collision_and_terms_match_the_reference():
    """collide_stage2_cached (the cycle's one pass): the collision verdict of the NumPy reference (exact
    circle-box test of every pair) and, when free, the NumPy reference's terms."""
    from mhhtof.runtime.kernels.cost_dcmm import collide_stage2_cached, obstacle_lanes, stage2_scratch
    n_hits = n_free = 0
    for seed in range(6):
        sc = random_scene(np.random.default_rng(40 + seed), n_obs=6, spread_m=2.0 + 3.0 * seed,
                          general_cov=seed % 2 == 1)
        k_obs, n = sc["obs_state"].shape[:2]
        cache = np.zeros((k_obs, n, L.N_OBS_CACHE))
        lanes = obstacle_lanes(k_obs, n)
        s2 = stage2_scratch(n)
        prepare_obstacles(sc["obs_state"], sc["obs_cov"], sc["obs_geom"], sc["obs_valid"], k_obs, cache, lanes)
        for profile in (VEHICLE, PEDESTRIAN):
            cfg = CostConfig.for_profile(profile.name)
            off = np.array(profile.circle_offsets_m)
            r = profile.circle_radius_m
            for i in range(sc["cand"].shape[0]):
                for n_use in (k_obs, 0):
                    want_hit = _collides_reference(sc["cand"][i], sc, n_use, off, r)
                    got = np.full(L.N_PHI, np.nan)
                    hit = collide_stage2_cached(sc["cand"], i, N, DT, H, profile.v_desired_mps, sc["obs_state"],
                                                cache, lanes, sc["obs_geom"], sc["obs_valid"], n_use, off, r,
                                                np.ones(L.N_PHI), cfg.dcmm_params(profile), got, s2)
                    assert hit == want_hit
                    if hit:
                        n_hits += 1
                        continue
                    n_free += 1
                    want = ref_stage2_terms(sc["cand"][i], DT, H, profile.v_desired_mps, sc["obs_state"][:n_use],
                                            sc["obs_cov"][:n_use], sc["obs_geom"][:n_use], sc["obs_valid"][:n_use],
                                            off, r, np.ones(6), cfg, profile)
                    _assert_terms_close(got, want, near=True)
    assert n_hits > 0 and n_free > 0   # both outcomes took part


def test_obstacle_data_past_the_horizon_does_not_count():
    """Obstacle arrays longer than n_steps (lanes padded past the horizon): nearest_clearance and the terms see
    only the first n_steps steps."""
    from mhhtof.runtime.kernels.cost_dcmm import nearest_clearance, obstacle_lanes, stage2_scratch
    n_short = 20
    cfg = CostConfig()
    off = np.array(VEHICLE.circle_offsets_m)
    r = VEHICLE.circle_radius_m
    checked = 0
    for seed in range(20):
        sc = random_scene(np.random.default_rng(300 + seed), n_obs=4, spread_m=4.0)
        k_obs, n = sc["obs_state"].shape[:2]
        assert n > L.lanes_for(n_short)      # real obstacle data in the padded lanes 20..23
        got = np.full(L.N_PHI, np.nan)
        stage2_terms(sc["cand"], 0, n_short, DT, 1.9, 8.0, sc["obs_state"], sc["obs_cov"], sc["obs_geom"],
                     sc["obs_valid"], k_obs, off, r, np.ones(6), cfg.dcmm_params(VEHICLE), got)
        want = ref_stage2_terms(sc["cand"][0, :, :n_short], DT, 1.9, 8.0, sc["obs_state"][:, :n_short],
                                sc["obs_cov"][:, :n_short], sc["obs_geom"], sc["obs_valid"][:, :n_short], off, r,
                                np.ones(6), cfg, VEHICLE)
        _assert_terms_close(got, want, near=True)
        # the kernel itself with lanes of the full length: padding inf, the minimum over the first 20 steps
        cache = np.zeros((k_obs, n, L.N_OBS_CACHE))
        lanes = obstacle_lanes(k_obs, n)
        prepare_obstacles(sc["obs_state"], sc["obs_cov"], sc["obs_geom"], sc["obs_valid"], k_obs, cache, lanes)
        s2 = stage2_scratch(n)
        lowest = nearest_clearance(sc["cand"], 0, n_short, lanes, sc["obs_geom"], k_obs, off, r, s2)
        assert np.isinf(s2[L.S2_NEAR, n_short:L.lanes_for(n_short)]).all()
        assert lowest == s2[L.S2_NEAR, :n_short].min()
        checked += 1
    assert checked == 20
    with pytest.raises(ValueError, match="n_steps"):
        stage2_terms(sc["cand"], 0, n + 1, DT, 1.9, 8.0, sc["obs_state"], sc["obs_cov"], sc["obs_geom"],
                     sc["obs_valid"], k_obs, off, r, np.ones(6), cfg.dcmm_params(VEHICLE), got)


def test_zero_weight_skips_its_term():
    sc = random_scene(np.random.default_rng(5), n_obs=5, spread_m=5.0)
    cfg = CostConfig()
    full = _phi(sc, 1, VEHICLE, cfg)
    for k in range(L.N_PHI):
        w = np.ones(L.N_PHI)
        w[k] = 0.0
        got = _phi(sc, 1, VEHICLE, cfg, weights=w)
        assert got[k] == 0.0
        others = [m for m in range(L.N_PHI) if m != k]
        np.testing.assert_allclose(got[others], full[others], rtol=1e-12)
    assert np.all(_phi(sc, 1, VEHICLE, cfg, weights=np.zeros(6)) == 0.0)


def _straight(v, n=N, a=0.0):
    t = np.arange(n) * DT
    cand = np.zeros((1, L.N_FIELDS, n))
    cand[0, L.F_T] = t
    cand[0, L.F_V] = v + a * t
    cand[0, L.F_S_D] = v + a * t
    cand[0, L.F_A] = a
    cand[0, L.F_X] = v * t + 0.5 * a * t * t
    return cand


def _scene(cand, obstacles=()):
    """obstacles: tuples (x, y, theta, v, hl, hw, sigma_lon, sigma_lat), constant over time."""
    k = len(obstacles)
    st = np.zeros((k, N, 4))
    cov = np.zeros((k, N, 3))
    geom = np.zeros((k, 3))
    for j, (x, y, th, v, hl, hw, sl, sd) in enumerate(obstacles):
        st[j, :] = [x, y, th, v]
        c, s = math.cos(th), math.sin(th)
        cov[j, :] = [c * c * sl ** 2 + s * s * sd ** 2, c * s * (sl ** 2 - sd ** 2), s * s * sl ** 2 + c * c * sd ** 2]
        geom[j] = [hl, hw, 1500.0]
    return dict(cand=cand, obs_state=st, obs_cov=cov, obs_geom=geom, obs_valid=np.ones((k, N), np.uint8))


def test_ego_at_rest_has_no_acceleration_or_jerk_and_desired_speed_has_no_velocity_cost():
    cfg = CostConfig()
    rest = _phi(_scene(_straight(0.0)), 0, VEHICLE, cfg)
    assert rest[L.PHI_AE] == 0.0 and rest[L.PHI_JM] == 0.0
    cruise = _phi(_scene(_straight(VEHICLE.v_desired_mps)), 0, VEHICLE, cfg)
    assert cruise[L.PHI_VO] == 0.0 and cruise[L.PHI_AE] == 0.0
    assert np.all(cruise[[L.PHI_OPP, L.PHI_RFP, L.PHI_SC]] == 0.0)   # no obstacles
    # constant acceleration a for H: AE = a^2 H / (0.25 a_max^2 H)
    acc = _phi(_scene(_straight(2.0, a=1.5)), 0, VEHICLE, cfg)
    assert acc[L.PHI_AE] == pytest.approx(1.5 ** 2 / (0.25 * 9.0), rel=1e-12)
    # VO at speed v_des - 2 held: (2 H + 4) / (0.25 (8 H + 64))
    slow = _phi(_scene(_straight(6.0)), 0, VEHICLE, cfg)
    assert slow[L.PHI_VO] == pytest.approx((2 * H + 4) / (0.25 * (8 * H + 64)), rel=1e-12)


def test_opp_of_a_standing_obstacle_at_known_clearance():
    cfg = CostConfig()
    # ego at rest at the origin heading +x; obstacle box beside it, its near side 3 m from the ego axis
    sc = _scene(_straight(0.0), [(0.0, 4.0, 0.0, 0.0, 2.0, 1.0, 0.2, 0.2)])
    phi = _phi(sc, 0, VEHICLE, cfg)
    clearance = 3.0 - VEHICLE.circle_radius_m
    assert phi[L.PHI_OPP] == pytest.approx(VEHICLE.width_m ** 2 / clearance ** 2, rel=1e-12)
    # overlapping: the clearance floor 0.1 m caps the penalty
    sc = _scene(_straight(0.0), [(0.5, 0.0, 0.0, 0.0, 2.0, 1.0, 0.2, 0.2)])
    assert _phi(sc, 0, VEHICLE, cfg)[L.PHI_OPP] == pytest.approx(VEHICLE.width_m ** 2 / 0.01, rel=1e-12)


def test_rfp_footprint_mass_bounds_the_disc_mass_and_is_tight_for_a_narrow_gaussian():
    # pedestrian disc r = 0.35 m: mass of N over the disc by a fine polar grid vs the kernel's slab bound
    r = PEDESTRIAN.circle_radius_m
    rng = np.random.default_rng(7)
    for _ in range(20):
        mean = rng.normal(0, 0.6, 2)
        a = rng.normal(0, 0.4, (2, 2))
        cov = a @ a.T + 0.01 * np.eye(2)
        bound = footprint_gaussian_mass(0.0, 0.0, 1.0, 0.0, mean[0], mean[1], cov[0, 0], cov[0, 1], cov[1, 1],
                                        r, r, True, 0.0, 0.0, 0.0, 6)
        rho, ang = np.meshgrid((np.arange(400) + 0.5) / 400 * r, (np.arange(720) + 0.5) / 720 * 2 * np.pi)
        pts = np.stack([rho * np.cos(ang), rho * np.sin(ang)], -1) - mean
        inv = np.linalg.inv(cov)
        dens = np.exp(-0.5 * np.einsum("...i,ij,...j", pts, inv, pts)) / (2 * np.pi * math.sqrt(np.linalg.det(cov)))
        disc = float((dens * rho).sum() * (r / 400) * (2 * np.pi / 720))
        assert disc - 1e-6 <= bound <= 2.0 * disc + 1e-6   # conservative; in the tails at most 2x
    # a wide isotropic Gaussian: closed-form disc mass (Rayleigh); the slab bound over-counts by the area ratio
    bound = footprint_gaussian_mass(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 25.0, 0.0, 25.0, r, r, True, 0.0, 0.0, 0.0, 6)
    disc = 1.0 - math.exp(-0.5 * r * r / 25.0)
    assert 1.0 <= bound / disc < 1.2   # the slab boxes cover 1.14 x the disc area
    # a narrow Gaussian at the ego centre: all its mass is inside the footprint
    sc = _scene(_straight(0.0), [(0.0, 0.0, 0.0, 0.0, 0.3, 0.3, 1e-3, 1e-3)])
    phi = _phi(sc, 0, VEHICLE, CostConfig())
    assert phi[L.PHI_RFP] == pytest.approx(1.0 / CostConfig().rfp_reference_mass, rel=1e-9)


def test_sc_weight_decays_to_zero_at_t_end():
    cfg = CostConfig()
    sc = _scene(_straight(0.0), [(6.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.5, 0.5)])
    # d_M = 6 / 0.5 = 12 at every step (both at rest): int_0^T (1 - t/T) dt / 12 by the trapezoid rule
    for t_end in (H, 1.5):
        t = np.arange(N) * DT
        want = np.trapezoid(np.maximum(0, 1 - t / t_end), dx=DT) / 12.0 / (cfg.sc_reference_inverse_distance * H)
        assert _phi(sc, 0, VEHICLE, cfg, t_end=t_end)[L.PHI_SC] == pytest.approx(want, rel=1e-12)


def test_params_vector_length():
    assert CostConfig().dcmm_params(VEHICLE).shape == (N_DCMM_PARAMS,)


_NOJIT_SCRIPT = r"""
import sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from reference.ref_costs import (random_scene, ref_ego_obstacle_clearance, ref_mto_cost, ref_stage2_terms,
                                 ref_trajectory_risk)
from reference.ref_planner import trajectory_collides_vec
from mhhtof.runtime.cost_config import CostConfig
from mhhtof.runtime.kernels import layout as L
from mhhtof.runtime.kernels.cost_dcmm import (collide_stage2_cached, obstacle_lanes, prepare_obstacles,
                                             stage2_scratch, stage2_terms, stage2_terms_cached)
from mhhtof.runtime.kernels.cost_mto import mto_cost
from mhhtof.runtime.kernels.geometry import ego_obstacle_clearance
from mhhtof.runtime.kernels.risk import trajectory_risk
from mhhtof.runtime.profiles import VEHICLE
assert not hasattr(mto_cost, "py_func"), "NUMBA_DISABLE_JIT must leave plain functions"
cfg = CostConfig()
sc = random_scene(np.random.default_rng(0), n_cand=1, n_obs=4, spread_m=5.0)
off = np.array(VEHICLE.circle_offsets_m); r = VEHICLE.circle_radius_m
args = (sc["obs_state"], sc["obs_cov"], sc["obs_geom"], sc["obs_valid"])
phi = np.zeros(6); out = np.zeros(2)
stage2_terms(sc["cand"], 0, 31, 0.1, 3.0, 8.0, *args, 4, off, r, np.ones(6), cfg.dcmm_params(VEHICLE), phi)
np.testing.assert_allclose(phi, ref_stage2_terms(sc["cand"][0], 0.1, 3.0, 8.0, *args, off, r, np.ones(6), cfg,
                                                 VEHICLE), rtol=1e-6, atol=1e-9)
cache = np.zeros((4, 31, 10))
lanes = obstacle_lanes(4, 31)
prepare_obstacles(*args, 4, cache, lanes)
phi2 = np.zeros(6)
hit = collide_stage2_cached(sc["cand"], 0, 31, 0.1, 3.0, 8.0, sc["obs_state"], cache, lanes, sc["obs_geom"],
                            sc["obs_valid"], 4, off, r, np.ones(6), cfg.dcmm_params(VEHICLE), phi2,
                            stage2_scratch(31))
traj = np.zeros((31, 8))
traj[:, 1:4] = sc["cand"][0, [L.F_X, L.F_Y, L.F_THETA]].T
assert hit == trajectory_collides_vec(traj, sc["obs_state"], sc["obs_geom"][:, :2], sc["obs_valid"], off, r)
stage2_terms_cached(sc["cand"], 0, 31, 0.1, 3.0, 8.0, sc["obs_state"], cache, lanes, sc["obs_geom"],
                    sc["obs_valid"], 4, off, r, np.ones(6), cfg.dcmm_params(VEHICLE), phi2, stage2_scratch(31))
np.testing.assert_allclose(phi2, ref_stage2_terms(sc["cand"][0], 0.1, 3.0, 8.0, *args, off, r, np.ones(6), cfg,
                                                  VEHICLE), rtol=1e-6, atol=1e-9)
s = mto_cost(sc["cand"], 0, 31, 0.1, *args, 4, cfg.mto_params(VEHICLE))
np.testing.assert_allclose(s, ref_mto_cost(sc["cand"][0], 0.1, *args, cfg, VEHICLE), rtol=1e-9)
trajectory_risk(sc["cand"], 0, 31, *args, sc["obs_type"], 4, off, r, cfg.risk_params(VEHICLE), out)
np.testing.assert_allclose(out, ref_trajectory_risk(sc["cand"][0], *args, sc["obs_type"], off, r, cfg, VEHICLE),
                           rtol=1e-6, atol=1e-9)
c = ego_obstacle_clearance(0.0, 0.0, 0.3, off, r, 4.0, 1.0, 0.2, 2.0, 1.0)
assert abs(c - ref_ego_obstacle_clearance(0.0, 0.0, 0.3, off, r, 4.0, 1.0, 0.2, 2.0, 1.0)) < 1e-12
print("NOJIT-OK")
"""


def test_cost_kernels_run_without_jit():
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    tests_dir = str(Path(__file__).resolve().parents[1])
    proc = subprocess.run([sys.executable, "-c", _NOJIT_SCRIPT, tests_dir], env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "NOJIT-OK" in proc.stdout
