"""Risk kernel (SPEC §8): agreement with the NumPy reference, conservativeness of the collision probability
against Monte Carlo with exact rectangle overlap, and the harm model's ordering."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from reference.ref_costs import box_corners, random_scene, ref_trajectory_risk  # noqa: E402

from mhhtof.runtime.cost_config import CostConfig  # noqa: E402
from mhhtof.runtime.kernels import layout as L  # noqa: E402
from mhhtof.runtime.kernels.risk import (  # noqa: E402
    N_RISK_PARAMS, RISK_EGO_V50, erfc_nonneg, harm_logistic, trajectory_risk,
)  # noqa: E402
from mhhtof.runtime.profiles import PEDESTRIAN, VEHICLE  # noqa: E402

N = 31


def _risk(sc, i, profile, cfg, n_obs=None, params=None):
    out = np.full(2, np.nan)
    n_obs = sc["obs_state"].shape[0] if n_obs is None else n_obs
    params = cfg.risk_params(profile) if params is None else params
    trajectory_risk(sc["cand"], i, N, sc["obs_state"], sc["obs_cov"], sc["obs_geom"], sc["obs_valid"],
                    sc["obs_type"], n_obs, np.array(profile.circle_offsets_m), profile.circle_radius_m,
                    params, out)
    return out


@pytest.mark.parametrize("profile", [VEHICLE, PEDESTRIAN], ids=["vehicle", "pedestrian"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_trajectory_risk_matches_reference(profile, seed):
    sc = random_scene(np.random.default_rng(30 + seed), n_obs=6, spread_m=5.0, general_cov=seed == 2)
    cfg = CostConfig()
    nonzero = 0
    for i in range(3):
        got = _risk(sc, i, profile, cfg)
        want = ref_trajectory_risk(sc["cand"][i], sc["obs_state"], sc["obs_cov"], sc["obs_geom"], sc["obs_valid"],
                                   sc["obs_type"], np.array(profile.circle_offsets_m), profile.circle_radius_m,
                                   cfg, profile)
        # 1e-6: the kernel's erfc approximation (relative error 1.2e-7) against scipy's exact ndtr
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-9)
        nonzero += got[0] > 1e-6
    assert nonzero > 0, "the scene must put some risk on the ego"


def _rects_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Separating-axis test of rectangle a (4, 2) against many rectangles b (M, 4, 2)."""
    axes = [a[1] - a[0], a[3] - a[0]]
    sep = np.zeros(b.shape[0], bool)
    for j in range(2):
        edge = b[:, 1] - b[:, 0] if j == 0 else b[:, 3] - b[:, 0]
        axes.append(edge)
    for ax in axes:
        ax = np.broadcast_to(ax, (b.shape[0], 2))
        pa = np.einsum("kd,md->mk", a, ax)
        pb = np.einsum("mkd,md->mk", b, ax)
        sep |= (pa.max(1) < pb.min(1)) | (pb.max(1) < pa.min(1))
    return ~sep


def test_collision_probability_is_conservative_against_monte_carlo():
    rng = np.random.default_rng(40)
    cfg = CostConfig()
    params = cfg.risk_params(VEHICLE)
    params[RISK_EGO_V50] = -1e3   # harm = 1 whatever the impact speed: the ego risk is the probability
    hl_e, hw_e = 0.5 * VEHICLE.length_m, 0.5 * VEHICLE.width_m
    n_mc = 40000
    ratios = []
    for case in range(16):
        th = rng.uniform(-np.pi, np.pi)
        ego_th = 0.0 if case < 3 else rng.uniform(-np.pi, np.pi)   # aligned cases: the bound is exact
        ego = box_corners(0.0, 0.0, ego_th if case >= 3 else th, hl_e, hw_e)
        hl, hw = rng.uniform(0.3, 2.5), rng.uniform(0.3, 1.0)
        mean = rng.normal(0, 3.0, 2)
        sl, sd = rng.uniform(0.2, 1.5), rng.uniform(0.1, 0.8)
        c, s = math.cos(th), math.sin(th)
        cov = np.array([[c * c * sl ** 2 + s * s * sd ** 2, c * s * (sl ** 2 - sd ** 2)],
                        [c * s * (sl ** 2 - sd ** 2), s * s * sl ** 2 + c * c * sd ** 2]])
        cand = np.zeros((1, L.N_FIELDS, N))
        cand[0, L.F_THETA] = ego_th if case >= 3 else th
        st = np.zeros((1, N, 4))
        st[0, :] = [mean[0], mean[1], th, 0.0]
        oc = np.zeros((1, N, 3))
        oc[0, :] = [cov[0, 0], cov[0, 1], cov[1, 1]]
        sc = dict(cand=cand, obs_state=st, obs_cov=oc, obs_geom=np.array([[hl, hw, 1500.0]]),
                  obs_valid=np.ones((1, N), np.uint8), obs_type=np.array([1], np.int64))
        p = _risk(sc, 0, VEHICLE, cfg, params=params)[0]
        centres = rng.multivariate_normal(mean, cov, n_mc)
        local = box_corners(0.0, 0.0, th, hl, hw)
        p_mc = _rects_overlap(ego, centres[:, None, :] + local[None]).mean()
        tol = 4 * math.sqrt(max(p_mc * (1 - p_mc), 1e-4) / n_mc)
        assert p >= p_mc - tol, (case, p, p_mc)
        if case < 3:
            assert p == pytest.approx(p_mc, abs=tol)   # ego aligned with Sigma: exact
        if p_mc > 0.01:
            ratios.append(p / p_mc)
    assert len(ratios) >= 5
    assert np.median(ratios) < 1.3   # an upper bound, but a tight one for typical cases


def test_erfc_approximation_is_accurate_relative_to_erfc():
    from scipy.special import erfc

    z = np.linspace(0.0, 9.0, 2001)
    got = np.array([erfc_nonneg(v) for v in z])
    assert np.max(np.abs(got / erfc(z) - 1.0)) < 1.3e-7


def test_harm_is_monotone_and_heavier_for_vulnerable_road_users():
    cfg = CostConfig()
    dv = np.linspace(0, 20, 41)
    occ = [harm_logistic(v, cfg.harm_v50_occupant_mps, cfg.harm_width_occupant_mps) for v in dv]
    vru = [harm_logistic(v, cfg.harm_v50_vru_mps, cfg.harm_width_vru_mps) for v in dv]
    assert np.all(np.diff(occ) > 0) and np.all(np.diff(vru) > 0)
    assert np.all(np.array(vru) > np.array(occ))
    assert harm_logistic(cfg.harm_v50_vru_mps, cfg.harm_v50_vru_mps, 2.0) == pytest.approx(0.5)


def _head_on(obstacle_type, mass, sigma=1e-3, gap=0.0):
    cand = np.zeros((1, L.N_FIELDS, N))
    cand[0, L.F_V] = 5.0          # ego at the origin, heading +x at 5 m/s, obstacle on top of it
    st = np.zeros((1, N, 4))
    st[0, :] = [gap, 0.0, 0.0, 0.0]
    oc = np.zeros((1, N, 3))
    oc[0, :] = [sigma ** 2, 0.0, sigma ** 2]
    return dict(cand=cand, obs_state=st, obs_cov=oc, obs_geom=np.array([[0.3, 0.3, mass]]),
                obs_valid=np.ones((1, N), np.uint8), obs_type=np.array([obstacle_type], np.int64))


def test_certain_collision_gives_the_harm_and_vulnerable_obstacles_carry_more_risk():
    cfg = CostConfig()
    m_e = VEHICLE.mass_kg
    ped = _risk(_head_on(6, 75.0), 0, VEHICLE, cfg)
    car_like = _risk(_head_on(1, 75.0), 0, VEHICLE, cfg)   # same mass, occupant harm curve
    dv_obs = m_e / (m_e + 75.0) * 5.0
    dv_ego = 75.0 / (m_e + 75.0) * 5.0
    assert ped[1] == pytest.approx(harm_logistic(dv_obs, cfg.harm_v50_vru_mps, cfg.harm_width_vru_mps), rel=1e-9)
    assert ped[0] == pytest.approx(harm_logistic(dv_ego, cfg.harm_v50_occupant_mps, cfg.harm_width_occupant_mps),
                                   rel=1e-9)
    assert ped[1] > car_like[1]
    # the pedestrian ego is itself vulnerable: the same impact hurts it more than a vehicle occupant
    assert _risk(_head_on(1, 1500.0), 0, PEDESTRIAN, cfg)[0] > _risk(_head_on(1, 1500.0), 0, VEHICLE, cfg)[0]
    # far away: nothing; no obstacles: nothing
    assert np.all(_risk(_head_on(1, 1500.0, gap=50.0), 0, VEHICLE, cfg) == 0.0)
    assert np.all(_risk(_head_on(1, 1500.0), 0, VEHICLE, cfg, n_obs=0) == 0.0)


def test_params_vector_length():
    assert CostConfig().risk_params(VEHICLE).shape == (N_RISK_PARAMS,)
