"""Collision probability and harm: the ego and obstacle risk of one trajectory (SPEC §8).

Collision probability. Obstacle j's centre at step k is N(mu_j, Sigma_j) (obs_state x, y; obs_cov), its
footprint a rectangle (half_length, half_width) at the predicted heading, the ego is deterministic. The ego
collides with j when the obstacle centre lies in the Minkowski sum  ego footprint (+) obstacle rectangle.
We integrate the Gaussian over a region that CONTAINS that sum (so the probability is an upper bound,
conservative), in the principal frame of Sigma_j where the Gaussian factorises into two 1-D normals:
  1. the obstacle rectangle is replaced by its bounding box in that frame (no change for SPEC §2
     covariances, which are aligned with the obstacle heading);
  2. the sum  ego rectangle (+) box  (a convex octagon) is cut into slabs along the first axis and
     each slab replaced by the box spanning the octagon's exact extent over the slab; the boxes' masses are
     products of erf differences (3 n + 1 erfc calls for n slabs, RISK_SLABS). Exact when the ego is aligned
     with Sigma_j; otherwise the over-estimate shrinks with n. Measured against Monte Carlo (vehicle, random
     obstacles and covariances, 6 slabs): median ratio 1.09, 90th percentile 1.7, max 2.4.
The ego footprint (half length, half width, disc flag) comes from risk_params (CostConfig.risk_params packs
the profile's); the covering circles are not used here. The same bound with no obstacle box is the
risk-field mass over the ego footprint (RFP, cost_dcmm.py).

Harm. Impact speed from a perfectly plastic collision of the two masses (momentum conservation): with the
relative velocity v_rel = v_ego - v_j, the ego's velocity change is m_j / (m_ego + m_j) |v_rel| and the
obstacle's m_ego / (m_ego + m_j) |v_rel|. Harm = 1 / (1 + exp(-(dv - v50) / width)) (logistic in dv),
with v50/width for vehicle occupants or the lower (heavier harm) vulnerable-road-user pair for pedestrians,
bicycles and motorcycles (ObstacleType 4, 5, 6) and for the ego of the pedestrian profile.
Risk = max over steps of sum over obstacles of P_collision * harm; out2 = [ego risk, obstacle risk].
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.kernels._jit import JIT, njit
from mhhtof.runtime.kernels.layout import (
    C_XX, C_XY, C_YY, F_THETA, F_V, F_X, F_Y, G_HALF_LENGTH, G_HALF_WIDTH, G_MASS, O_THETA, O_V, O_X, O_Y,
)

# --- risk_params vector (CostConfig.risk_params) ------------------------------------------------------
RISK_M_EGO = 0         # ego mass [kg]
RISK_EGO_V50 = 1       # ego harm logistic midpoint [m/s] (occupant or VRU by profile)
RISK_EGO_WIDTH = 2     # ego harm logistic width [m/s]
RISK_OCC_V50 = 3       # occupant harm midpoint [m/s] (obstacle types CAR, TRUCK, BUS, STATIC, UNKNOWN)
RISK_OCC_WIDTH = 4     # occupant harm width [m/s]
RISK_VRU_V50 = 5       # vulnerable road user harm midpoint [m/s] (MOTORCYCLE, BICYCLE, PEDESTRIAN)
RISK_VRU_WIDTH = 6     # VRU harm width [m/s]
RISK_GAUSS_CUTOFF = 7  # skip an obstacle whose mean is this many sqrt(Tr Sigma) beyond the region [-]
RISK_EGO_HALF_LENGTH = 8  # ego footprint half length [m] (disc: radius)
RISK_EGO_HALF_WIDTH = 9   # ego footprint half width [m] (disc: radius)
RISK_EGO_DISC = 10        # 1.0: the ego footprint is a disc (pedestrian profile), 0.0: a rectangle
RISK_SLABS = 11           # slabs of the collision-probability bound (gaussian_region_mass), integer-valued
N_RISK_PARAMS = 12

# ObstacleType values (runtime/world_model.py) that are vulnerable road users
TYPE_MOTORCYCLE = 4
TYPE_BICYCLE = 5
TYPE_PEDESTRIAN = 6

_VARIANCE_FLOOR = 1e-12   # [m^2]: a zero variance would make 1/sigma infinite; 1e-6 m is a point mass


@njit(**JIT)
def principal_axes(sxx: float, sxy: float, syy: float) -> tuple[float, float, float, float]:
    """Principal frame of the 2x2 covariance [[sxx, sxy], [sxy, syy]].

    Returns (c, s, k1, k2): axis 1 = (c, s) (variance l1, the larger), axis 2 = (-s, c) (variance l2), and
    k = 1 / (sqrt(2) sigma), the erf scale of each axis (variances floored at 1e-12 m^2).
    """
    half_tr = 0.5 * (sxx + syy)
    half_diff = 0.5 * (sxx - syy)
    root = math.sqrt(half_diff * half_diff + sxy * sxy)
    l1 = half_tr + root
    l2 = half_tr - root
    if root < 1e-15 * (abs(half_tr) + 1e-300):
        c = 1.0   # isotropic: any frame is principal
        s = 0.0
    elif half_diff >= 0.0:
        # eigenvector (l1 - syy, sxy), well conditioned when sxx >= syy
        ex = l1 - syy
        ey = sxy
        nrm = math.sqrt(ex * ex + ey * ey)
        c = ex / nrm
        s = ey / nrm
    else:
        ex = sxy
        ey = l1 - sxx
        nrm = math.sqrt(ex * ex + ey * ey)
        c = ex / nrm
        s = ey / nrm
    if l1 < _VARIANCE_FLOOR:
        l1 = _VARIANCE_FLOOR
    if l2 < _VARIANCE_FLOOR:
        l2 = _VARIANCE_FLOOR
    return c, s, 1.0 / math.sqrt(2.0 * l1), 1.0 / math.sqrt(2.0 * l2)


@njit(**JIT)
def erfc_nonneg(z: float) -> float:
    """erfc(z) for z >= 0 with fractional error < 1.2e-7 (Chebyshev fit of Press et al., Numerical Recipes,
    "erfcc"). Twice as fast as libm's erf here, and accurate *relative* to erfc, so far-tail masses keep
    their digits (a difference of two erf values near 1 would not)."""
    t = 1.0 / (1.0 + 0.5 * z)
    poly = -1.26551223 + t * (1.00002368 + t * (0.37409196 + t * (0.09678418 + t * (-0.18628806 + t * (
        0.27886807 + t * (-1.13520398 + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277))))))))
    return t * math.exp(-z * z + poly)


@njit(**JIT)
def _erf_diff(a: float, ea: float, b: float, eb: float) -> float:
    """erf(b) - erf(a) for a <= b, given ea = erfc(|a|), eb = erfc(|b|) (no cancellation in the tails)."""
    if a >= 0.0:
        return ea - eb
    if b <= 0.0:
        return eb - ea
    return 2.0 - ea - eb


@njit(**JIT)
def _upper_boundary(x: float, ru: float, rw: float, x_top: float, w_right: float, disc: bool) -> float:
    """Upper boundary w(x) of the ego shape centred at 0 (x in [-ru, ru], the shape's u-extent).

    Rectangle: the chain left vertex (-ru, -w_right) -> top vertex (x_top, rw) -> right vertex (ru, w_right).
    Disc of radius ru: sqrt(ru^2 - x^2).
    """
    if disc:
        h = ru * ru - x * x
        return math.sqrt(h) if h > 0.0 else 0.0
    if x <= x_top:
        span = x_top + ru
        if span <= 1e-12:
            return rw
        return -w_right + (x + ru) * (rw + w_right) / span
    span = ru - x_top
    if span <= 1e-12:
        return rw
    return rw + (x - x_top) * (w_right - rw) / span


@njit(**JIT)
def _sup_upper(a: float, b: float, ru: float, rw: float, x_top: float, w_right: float, disc: bool) -> float:
    """max of the (concave) upper boundary over [a, b] ∩ [-ru, ru]: at the top vertex clamped into it."""
    if a < -ru:
        a = -ru
    if b > ru:
        b = ru
    x = x_top
    if x < a:
        x = a
    elif x > b:
        x = b
    return _upper_boundary(x, ru, rw, x_top, w_right, disc)


@njit(**JIT)
def gaussian_region_mass(eu: float, ew: float, ca: float, sa: float, hl: float, hw: float, disc: bool,
                         a1: float, a2: float, k1: float, k2: float, n_slabs: int) -> float:
    """Upper bound of the mass of a centred Gaussian over  E (+) B  in its principal frame (u, w).

    The Gaussian has independent axes with erf scales k1, k2 (``principal_axes``). E is the ego footprint,
    centred at (eu, ew) relative to the mean, a rectangle of half extents (hl, hw) whose long axis is
    (ca, sa) in (u, w), or a disc of radius hl when ``disc``. B is the box [-a1, a1] x [-a2, a2] (a1 = a2 = 0
    gives the footprint itself). The u-extent of E (+) B is cut into n_slabs equal slabs; each slab is
    replaced by the box spanning the region's exact w-range over the slab, and the boxes' masses (products of
    erf differences) are summed. The boxes are disjoint and contain the region: an upper bound (up to the
    1.2e-7 relative error of ``erfc_nonneg``), exact when E is axis-aligned, converging to the exact mass as
    slabs are added. 3 n_slabs + 1 erfc evaluations.
    """
    if disc:
        ru = hl
        rw = hl
        x_top = 0.0
        w_right = 0.0
    else:
        aca = abs(ca)
        asa = abs(sa)
        ru = hl * aca + hw * asa
        rw = hl * asa + hw * aca
        sg_ca = 1.0 if ca >= 0.0 else -1.0
        sg_sa = 1.0 if sa >= 0.0 else -1.0
        x_top = sg_sa * hl * ca - sg_ca * hw * sa   # top vertex: signs that make both w-components positive
        w_right = sg_ca * hl * sa - sg_sa * hw * ca  # right vertex: signs that make both u-components positive
    u_half = ru + a1
    width = 2.0 * u_half / n_slabs
    x0 = -u_half
    z0 = k1 * (eu + x0)
    e0 = erfc_nonneg(abs(z0))
    total = 0.0
    for q in range(n_slabs):
        x1 = x0 + width if q < n_slabs - 1 else u_half
        z1 = k1 * (eu + x1)
        e1 = erfc_nonneg(abs(z1))
        # E (+) B over the slab: E's boundary over [x0 - a1, x1 + a1], widened by a2
        zw_hi = k2 * (ew + _sup_upper(x0 - a1, x1 + a1, ru, rw, x_top, w_right, disc) + a2)
        zw_lo = k2 * (ew - _sup_upper(-x1 - a1, -x0 + a1, ru, rw, x_top, w_right, disc) - a2)  # symmetry
        total += _erf_diff(z0, e0, z1, e1) * _erf_diff(zw_lo, erfc_nonneg(abs(zw_lo)), zw_hi,
                                                       erfc_nonneg(abs(zw_hi)))
        x0 = x1
        z0 = z1
        e0 = e1
    mass = 0.25 * total
    if mass < 0.0:
        mass = 0.0   # rounding only
    elif mass > 1.0:
        mass = 1.0
    return mass


@njit(**JIT)
def footprint_mass_in_frame(x: float, y: float, hx: float, hy: float, mx: float, my: float, c: float, s: float,
                            k1: float, k2: float, hl: float, hw: float, disc: bool, a1: float, a2: float,
                            n_slabs: int) -> float:
    """``footprint_gaussian_mass`` given Sigma's principal frame (c, s, k1, k2 from ``principal_axes``) and
    the obstacle box's half extents (a1, a2) in that frame (0, 0 for the footprint alone)."""
    rx = x - mx
    ry = y - my
    eu = c * rx + s * ry
    ew = -s * rx + c * ry
    ca = c * hx + s * hy
    sa = -s * hx + c * hy
    return gaussian_region_mass(eu, ew, ca, sa, hl, hw, disc, a1, a2, k1, k2, n_slabs)


@njit(**JIT)
def footprint_gaussian_mass(x: float, y: float, hx: float, hy: float, mx: float, my: float, sxx: float,
                            sxy: float, syy: float, hl: float, hw: float, disc: bool, box_theta: float,
                            box_hl: float, box_hw: float, n_slabs: int) -> float:
    """Upper bound of the mass of N((mx, my), Sigma) over  ego footprint (+) obstacle box.

    Ego footprint: centre (x, y), heading (hx, hy) unit, half extents (hl, hw) or a disc of radius hl.
    Obstacle box: heading box_theta, half extents (box_hl, box_hw); (0, 0) for the footprint mass alone.
    The obstacle box is bounded by its box in Sigma's principal frame (exact when aligned, as SPEC §2's
    covariances are with the obstacle heading).
    """
    c, s, k1, k2 = principal_axes(sxx, sxy, syy)
    a1 = 0.0
    a2 = 0.0
    if box_hl > 0.0 or box_hw > 0.0:
        cb = math.cos(box_theta)
        sb = math.sin(box_theta)
        cd = abs(cb * c + sb * s)   # |cos(box_theta - phi)|
        sd = abs(sb * c - cb * s)   # |sin(box_theta - phi)|
        a1 = cd * box_hl + sd * box_hw
        a2 = sd * box_hl + cd * box_hw
    return footprint_mass_in_frame(x, y, hx, hy, mx, my, c, s, k1, k2, hl, hw, disc, a1, a2, n_slabs)


@njit(**JIT)
def harm_logistic(dv: float, v50: float, width: float) -> float:
    """Harm probability 1 / (1 + exp(-(dv - v50) / width)) for a velocity change dv [m/s]."""
    return 1.0 / (1.0 + math.exp(-(dv - v50) / width))


@njit(inline="always", **JIT)
def pair_harm(v_rel: float, m_e: float, m_j: float, typ: int, risk_params: np.ndarray) -> tuple[float, float]:
    """(ego harm, obstacle harm) of a plastic collision at relative speed v_rel (module docstring): the velocity
    changes m_j / (m_e + m_j) v_rel and m_e / (m_e + m_j) v_rel on the harm logistics; the obstacle's on the VRU
    curve for motorcycles, bicycles and pedestrians."""
    h_ego = harm_logistic(m_j / (m_e + m_j) * v_rel, risk_params[RISK_EGO_V50], risk_params[RISK_EGO_WIDTH])
    dv_obs = m_e / (m_e + m_j) * v_rel
    if typ == TYPE_MOTORCYCLE or typ == TYPE_BICYCLE or typ == TYPE_PEDESTRIAN:
        return h_ego, harm_logistic(dv_obs, risk_params[RISK_VRU_V50], risk_params[RISK_VRU_WIDTH])
    return h_ego, harm_logistic(dv_obs, risk_params[RISK_OCC_V50], risk_params[RISK_OCC_WIDTH])


@njit(**JIT)
def trajectory_risk(cand: np.ndarray, i: int, n_steps: int, obs_state: np.ndarray, obs_cov: np.ndarray,
                    obs_geom: np.ndarray, obs_valid: np.ndarray, obs_type: np.ndarray, n_obs: int,
                    circle_offsets: np.ndarray, radius: float, risk_params: np.ndarray,
                    out2: np.ndarray) -> None:
    """Ego risk and obstacle risk of candidate i (module docstring): out2[0] = ego, out2[1] = obstacle.

    cand (n_cand, N_FIELDS, n_steps); obstacle arrays as layout.py; obs_type int64 (K,). circle_offsets and
    radius are part of the common cost-kernel call but unused: the exact footprint is in risk_params.
    """
    m_e = risk_params[RISK_M_EGO]
    cutoff = risk_params[RISK_GAUSS_CUTOFF]
    e_hl = risk_params[RISK_EGO_HALF_LENGTH]
    e_hw = risk_params[RISK_EGO_HALF_WIDTH]
    disc = risk_params[RISK_EGO_DISC] != 0.0
    n_slabs = int(risk_params[RISK_SLABS])
    e_reach = e_hl if disc else math.sqrt(e_hl * e_hl + e_hw * e_hw)
    ego_risk = 0.0
    obs_risk = 0.0
    for t in range(n_steps):
        x = cand[i, F_X, t]
        y = cand[i, F_Y, t]
        theta = cand[i, F_THETA, t]
        hx = math.cos(theta)
        hy = math.sin(theta)
        sum_ego = 0.0
        sum_obs = 0.0
        for j in range(n_obs):
            if obs_valid[j, t] == 0:
                continue
            mx = obs_state[j, t, O_X]
            my = obs_state[j, t, O_Y]
            sxx = obs_cov[j, t, C_XX]
            syy = obs_cov[j, t, C_YY]
            hl = obs_geom[j, G_HALF_LENGTH]
            hw = obs_geom[j, G_HALF_WIDTH]
            # early exit: mean farther than cutoff * sqrt(Tr Sigma) (>= cutoff * sigma_max) beyond the region;
            # first without a sqrt, with hl + hw >= the circumradius and (a + b)^2 <= 2 a^2 + 2 b^2 (superset)
            dist2 = (x - mx) ** 2 + (y - my) ** 2
            tr = sxx + syy
            reach = e_reach + hl + hw
            if dist2 > 2.0 * (reach * reach + cutoff * cutoff * tr):
                continue
            gap = math.sqrt(dist2) - e_reach - math.sqrt(hl * hl + hw * hw)
            if gap > 0.0 and gap * gap > cutoff * cutoff * tr:
                continue
            th_o = obs_state[j, t, O_THETA]
            p = footprint_gaussian_mass(x, y, hx, hy, mx, my, sxx, obs_cov[j, t, C_XY], syy, e_hl, e_hw, disc,
                                        th_o, hl, hw, n_slabs)
            if p <= 0.0:
                continue
            v_j = obs_state[j, t, O_V]
            v_e = cand[i, F_V, t]
            dv2 = v_e * v_e + v_j * v_j - 2.0 * v_e * v_j * math.cos(theta - th_o)   # law of cosines
            v_rel = math.sqrt(dv2) if dv2 > 0.0 else 0.0
            h_e, h_o = pair_harm(v_rel, m_e, obs_geom[j, G_MASS], obs_type[j], risk_params)
            sum_ego += p * h_e
            sum_obs += p * h_o
        if sum_ego > ego_risk:
            ego_risk = sum_ego
        if sum_obs > obs_risk:
            obs_risk = sum_obs
    out2[0] = ego_risk
    out2[1] = obs_risk


__all__ = ["trajectory_risk", "pair_harm", "principal_axes", "gaussian_region_mass", "footprint_gaussian_mass",
           "footprint_mass_in_frame", "erfc_nonneg", "harm_logistic", "N_RISK_PARAMS"] + [
    n for n in dir() if n.startswith("RISK_")]
