"""MTO cost kernel (SPEC §6): agreement with the NumPy reference and analytic cases."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from reference.ref_costs import random_scene, ref_mto_cost  # noqa: E402

from mhhtof.runtime.cost_config import CostConfig  # noqa: E402
from mhhtof.runtime.kernels import layout as L  # noqa: E402
from mhhtof.runtime.kernels.cost_mto import N_MTO_PARAMS, mto_cost, mto_cost_cs, obstacle_force  # noqa: E402
from mhhtof.runtime.profiles import PEDESTRIAN, VEHICLE  # noqa: E402

DT = 0.1
N = 31


def _straight(v: float, d: float = 0.0, n: int = N) -> np.ndarray:
    """One candidate (1, N_FIELDS, n) driving along +x at speed v and constant offset d (path = x axis)."""
    t = np.arange(n) * DT
    cand = np.zeros((1, L.N_FIELDS, n))
    cand[0, L.F_T] = t
    cand[0, L.F_S] = v * t
    cand[0, L.F_S_D] = v
    cand[0, L.F_V] = v
    cand[0, L.F_X] = v * t
    cand[0, L.F_Y] = d
    cand[0, L.F_D] = d
    cand[0, L.F_D_LEFT] = 1.75
    cand[0, L.F_D_RIGHT] = -1.75
    return cand


def _no_obstacles(n: int = N):
    return np.zeros((0, n, 4)), np.zeros((0, n, 3)), np.zeros((0, 3)), np.zeros((0, n), np.uint8)


@pytest.mark.parametrize("profile", [VEHICLE, PEDESTRIAN], ids=["vehicle", "pedestrian"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_mto_cost_matches_reference(profile, seed):
    rng = np.random.default_rng(seed)
    cfg = CostConfig(b_bump=0.3 * seed, cross_slope_sin=0.02 * seed, lane_force_sign=1.0 if seed != 1 else -1.0)
    sc = random_scene(rng, n_obs=8, spread_m=10.0, general_cov=seed == 2)
    p = cfg.mto_params(profile)
    for i in range(sc["cand"].shape[0]):
        got = mto_cost(sc["cand"], i, N, DT, sc["obs_state"], sc["obs_cov"], sc["obs_geom"], sc["obs_valid"],
                       sc["obs_state"].shape[0], p)
        want = ref_mto_cost(sc["cand"][i], DT, sc["obs_state"], sc["obs_cov"], sc["obs_geom"], sc["obs_valid"],
                            cfg, profile)
        assert got == pytest.approx(want, rel=1e-9, abs=1e-12)
        # the cycle's variant reads the heading direction from F_COS_THETA / F_SIN_THETA (random_scene fills them)
        got_cs = mto_cost_cs(sc["cand"], i, N, DT, sc["obs_state"], sc["obs_cov"], sc["obs_geom"], sc["obs_valid"],
                             sc["obs_state"].shape[0], p)
        assert got_cs == pytest.approx(got, rel=1e-12, abs=1e-15)
        alone = mto_cost(sc["cand"], i, N, DT, sc["obs_state"], sc["obs_cov"], sc["obs_geom"], sc["obs_valid"], 0, p)
        assert alone != got   # the obstacles (force, Tr Sigma) take part in the comparison


def test_cruising_at_desired_speed_on_the_centre_line_is_one():
    # no forces, no acceleration, no obstacles: L = 1/2 m v^2 and the reference energy is 1/2 m v_des^2
    cfg = CostConfig()
    cand = _straight(VEHICLE.v_desired_mps)
    s = mto_cost(cand, 0, N, DT, *_no_obstacles(), 0, cfg.mto_params(VEHICLE))
    assert s == pytest.approx(1.0, rel=1e-12)
    half = mto_cost(_straight(VEHICLE.v_desired_mps / 2), 0, N, DT, *_no_obstacles(), 0, cfg.mto_params(VEHICLE))
    assert half == pytest.approx(0.25, rel=1e-12)


def test_terrain_force_enters_through_the_longitudinal_speed():
    cfg = CostConfig(b_bump=0.5, lambda_ter=1.0, v_law_mps=10.0)
    v = VEHICLE.v_desired_mps
    s = mto_cost(_straight(v), 0, N, DT, *_no_obstacles(), 0, cfg.mto_params(VEHICLE))
    sin_phi = 0.5 * v / 10.0
    m = VEHICLE.mass_kg
    want = (0.5 * m * v * v - m * 9.81 * sin_phi * v) / (0.5 * m * v * v)
    assert s == pytest.approx(want, rel=1e-12)


def _single_obstacle(x, y, theta, v, n=N, mass=1500.0):
    st = np.zeros((1, n, 4))
    st[0, :, :] = [x, y, theta, v]
    cov = np.zeros((1, n, 3))
    cov[0, :, 0] = 0.5
    cov[0, :, 2] = 0.25
    return st, cov, np.array([[2.0, 0.9, mass]]), np.ones((1, n), np.uint8)


def test_obstacle_force_repels_and_is_clamped():
    p = CostConfig().mto_params(VEHICLE)
    # obstacle beside and slightly ahead of the ego (path = x axis, ego at the origin moving at 5 m/s)
    st, cov, geom, valid = _single_obstacle(1.0, 4.0, 0.0, 6.0)
    fs, fd, nearest = obstacle_force(0.0, 0.0, 0.0, 5.0, 0.0, 0.0, 5.0, 0, st, geom, valid, 1, p)
    assert nearest == 0
    f = np.array([fs, fd])
    away = np.array([0.0 - 1.0, 0.0 - 4.0]) / math.hypot(1.0, 4.0)   # from obstacle to ego
    assert np.linalg.norm(f) > 0
    assert f @ away == pytest.approx(np.linalg.norm(f), rel=1e-12)   # parallel to n_ij: repels
    # straight ahead: r_ij,d = 0 makes the paper's bracket negative; the magnitude is clamped at 0
    st, cov, geom, valid = _single_obstacle(15.0, 0.0, 0.0, 6.0)
    fs, fd, nearest = obstacle_force(0.0, 0.0, 0.0, 5.0, 0.0, 0.0, 5.0, 0, st, geom, valid, 1, p)
    assert (fs, fd, nearest) == (0.0, 0.0, 0)
    # beyond the influence radius nothing counts
    st, cov, geom, valid = _single_obstacle(1.0, 31.0, 0.0, 6.0)
    assert obstacle_force(0.0, 0.0, 0.0, 5.0, 0.0, 0.0, 5.0, 0, st, geom, valid, 1, p) == (0.0, 0.0, -1)
    # a standing obstacle has no kinetic energy: no force
    st, cov, geom, valid = _single_obstacle(1.0, 4.0, 0.0, 0.0)
    assert obstacle_force(0.0, 0.0, 0.0, 5.0, 0.0, 0.0, 5.0, 0, st, geom, valid, 1, p)[:2] == (0.0, 0.0)


def test_moving_towards_a_neighbour_costs_more_than_moving_away():
    cfg = CostConfig()
    p = cfg.mto_params(VEHICLE)
    obs = _single_obstacle(0.0, 4.0, 0.0, 6.0)

    def lateral(vd):
        cand = _straight(0.0)
        cand[0, L.F_D_D] = vd
        cand[0, L.F_V] = abs(vd)
        cand[0, L.F_THETA] = math.copysign(math.pi / 2, vd)
        return mto_cost(cand, 0, N, DT, *obs, 1, p)

    assert lateral(+1.0) > lateral(-1.0)


def test_trace_of_the_nearest_obstacle_within_range():
    cfg = CostConfig()
    p = cfg.mto_params(VEHICLE)
    cand = _straight(0.0)
    near = _single_obstacle(10.0, 5.0, 0.0, 0.0)
    s = mto_cost(cand, 0, N, DT, *near, 1, p)
    lam_u = cfg.lambda_u_per_s2 * VEHICLE.mass_kg
    e_ref = 0.5 * VEHICLE.mass_kg * VEHICLE.v_desired_mps ** 2
    assert s == pytest.approx(2 * lam_u * 0.75 / e_ref, rel=1e-12)   # Tr = 0.5 + 0.25, in L_s and L_d
    far = _single_obstacle(40.0, 5.0, 0.0, 0.0)
    assert mto_cost(cand, 0, N, DT, *far, 1, p) == 0.0
    invalid = list(near)
    invalid[3] = np.zeros((1, N), np.uint8)
    assert mto_cost(cand, 0, N, DT, *invalid, 1, p) == 0.0


def test_lane_force_follows_the_paper_sign_and_is_zero_on_the_centre():
    v = 2.0
    for sign in (1.0, -1.0):
        p = CostConfig(lane_force_sign=sign).mto_params(VEHICLE)
        cand = _straight(v, d=0.5)
        cand[0, L.F_D_D] = 0.5
        cand[0, L.F_S_D] = math.sqrt(v * v - 0.25)
        base = cand.copy()
        base[0, L.F_D] = 0.0   # centre: F_lane = 0
        diff = mto_cost(cand, 0, N, DT, *_no_obstacles(), 0, p) - mto_cost(base, 0, N, DT, *_no_obstacles(), 0, p)
        m = VEHICLE.mass_kg
        f_lane = sign * m * 1.0 * (1.75 - 0.5) * 0.5 / math.hypot(0.5, 0.05)
        assert diff == pytest.approx(-f_lane * 0.5 / (0.5 * m * 64.0), rel=1e-9)


def test_params_vector_length():
    assert CostConfig().mto_params(VEHICLE).shape == (N_MTO_PARAMS,)
