"""Collision probability and harm: the ego and obstacle risk of one trajectory (SPEC §8).

Collision probability. Obstacle j's centre at step k is N(mu_j, Sigma_j) (obs_state x, y; obs_cov), its
footprint a rectangle (half_length, half_width) at the predicted heading, the ego is deterministic. The ego
collides with j when the obstacle centre lies in the Minkowski sum  ego footprint (+) obstacle rectangle.
We integrate the Gaussian exactly over a region that CONTAINS that sum (so the probability is an upper
bound, conservative):
  1. the ego footprint is replaced by its covering circles (profile offsets along the heading, radius r);
  2. each circle (+) obstacle rectangle is replaced by its bounding box in the principal frame of Sigma_j
     (for SPEC §2 covariances the principal frame is the obstacle's heading, so the box is the rectangle
     grown by r on every side: only the four rounded corners, (4 - pi) r^2, are over-counted);
  3. the mass of the union of those equal boxes, whose centres lie on one line (the ego axis), is exact:
     in the principal frame the Gaussian factorises into two 1-D normals, a box's mass is a product of erf
     differences, and for boxes ordered along a line box_a ∩ box_c ⊆ box_b for a < b < c, so
     P(union) = sum_k P(box_k) - sum_k P(box_k ∩ box_k+1) exactly (4 erf calls per circle).
  ``circle_offsets`` must therefore be sorted (EgoProfile.circle_offsets_m is, rear to front).
The same union-of-boxes mass with zero obstacle extent is the risk-field mass over the ego footprint (RFP,
cost_dcmm.py): the discs' bounding boxes, an upper bound of the footprint mass by at most the area ratio
(4/pi for a disc profile) when Sigma is wide, and exact in the limit of a narrow Sigma inside the footprint.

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
N_RISK_PARAMS = 8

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
def gaussian_box_chain_mass(mx: float, my: float, c: float, s: float, k1: float, k2: float,
                            ex: float, ey: float, hx: float, hy: float, circle_offsets: np.ndarray,
                            a1: float, a2: float) -> float:
    """Mass of N((mx, my), Sigma) over the union of boxes centred at (ex, ey) + circle_offsets[k] (hx, hy),
    each with half extents a1 along the principal axis 1 = (c, s) and a2 along axis 2 = (-s, c).

    (c, s, k1, k2) from ``principal_axes``; circle_offsets sorted (see the module docstring). Exact.
    """
    # box centres relative to the mean, in the principal frame: (u0 + off du, w0 + off dw)
    rx = ex - mx
    ry = ey - my
    u0 = c * rx + s * ry
    w0 = -s * rx + c * ry
    du = c * hx + s * hy
    dw = -s * hx + c * hy
    total = 0.0
    pu = 0.0
    pw = 0.0
    p_eu_hi = 0.0
    p_eu_lo = 0.0
    p_ew_hi = 0.0
    p_ew_lo = 0.0
    for k in range(circle_offsets.shape[0]):
        off = circle_offsets[k]
        u = u0 + off * du
        w = w0 + off * dw
        eu_hi = math.erf(k1 * (u + a1))
        eu_lo = math.erf(k1 * (u - a1))
        ew_hi = math.erf(k2 * (w + a2))
        ew_lo = math.erf(k2 * (w - a2))
        total += (eu_hi - eu_lo) * (ew_hi - ew_lo)
        if k > 0:
            # box_k ∩ box_{k-1}: [max centre - a, min centre + a] on each axis (empty if negative)
            if u >= pu:
                xu = p_eu_hi - eu_lo
            else:
                xu = eu_hi - p_eu_lo
            if w >= pw:
                xw = p_ew_hi - ew_lo
            else:
                xw = ew_hi - p_ew_lo
            if xu > 0.0 and xw > 0.0:
                total -= xu * xw
        pu = u
        pw = w
        p_eu_hi = eu_hi
        p_eu_lo = eu_lo
        p_ew_hi = ew_hi
        p_ew_lo = ew_lo
    mass = 0.25 * total
    if mass < 0.0:
        mass = 0.0   # rounding only
    elif mass > 1.0:
        mass = 1.0
    return mass


@njit(**JIT)
def harm_logistic(dv: float, v50: float, width: float) -> float:
    """Harm probability 1 / (1 + exp(-(dv - v50) / width)) for a velocity change dv [m/s]."""
    return 1.0 / (1.0 + math.exp(-(dv - v50) / width))


@njit(**JIT)
def trajectory_risk(cand: np.ndarray, i: int, n_steps: int, obs_state: np.ndarray, obs_cov: np.ndarray,
                    obs_geom: np.ndarray, obs_valid: np.ndarray, obs_type: np.ndarray, n_obs: int,
                    circle_offsets: np.ndarray, radius: float, risk_params: np.ndarray,
                    out2: np.ndarray) -> None:
    """Ego risk and obstacle risk of candidate i (module docstring): out2[0] = ego, out2[1] = obstacle.

    cand (n_cand, N_FIELDS, n_steps); obstacle arrays as layout.py; obs_type int64 (K,);
    circle_offsets float64 (n_circles,) sorted; radius [m].
    """
    m_e = risk_params[RISK_M_EGO]
    cutoff = risk_params[RISK_GAUSS_CUTOFF]
    reach = 0.0
    for k in range(circle_offsets.shape[0]):
        if abs(circle_offsets[k]) > reach:
            reach = abs(circle_offsets[k])
    ego_risk = 0.0
    obs_risk = 0.0
    for t in range(n_steps):
        x = cand[i, F_X, t]
        y = cand[i, F_Y, t]
        theta = cand[i, F_THETA, t]
        hx = math.cos(theta)
        hy = math.sin(theta)
        vx = cand[i, F_V, t] * hx
        vy = cand[i, F_V, t] * hy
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
            # early exit: mean farther than cutoff * sqrt(Tr Sigma) (>= cutoff * sigma_max) beyond the region
            gap = math.sqrt((x - mx) ** 2 + (y - my) ** 2) - reach - radius - math.sqrt(hl * hl + hw * hw)
            if gap > 0.0 and gap * gap > cutoff * cutoff * (sxx + syy):
                continue
            c, s, k1, k2 = principal_axes(sxx, obs_cov[j, t, C_XY], syy)
            # obstacle rectangle (+) disc, bounded in the principal frame (exact for an aligned Sigma)
            th_o = obs_state[j, t, O_THETA]
            ca = abs(math.cos(th_o) * c + math.sin(th_o) * s)   # |cos(theta_o - phi)|
            sa = abs(math.sin(th_o) * c - math.cos(th_o) * s)   # |sin(theta_o - phi)|
            a1 = ca * hl + sa * hw + radius
            a2 = sa * hl + ca * hw + radius
            p = gaussian_box_chain_mass(mx, my, c, s, k1, k2, x, y, hx, hy, circle_offsets, a1, a2)
            if p <= 0.0:
                continue
            v_j = obs_state[j, t, O_V]
            dvx = vx - v_j * math.cos(th_o)
            dvy = vy - v_j * math.sin(th_o)
            v_rel = math.sqrt(dvx * dvx + dvy * dvy)
            m_j = obs_geom[j, G_MASS]
            dv_ego = m_j / (m_e + m_j) * v_rel
            dv_obs = m_e / (m_e + m_j) * v_rel
            sum_ego += p * harm_logistic(dv_ego, risk_params[RISK_EGO_V50], risk_params[RISK_EGO_WIDTH])
            typ = obs_type[j]
            if typ == TYPE_MOTORCYCLE or typ == TYPE_BICYCLE or typ == TYPE_PEDESTRIAN:
                h_o = harm_logistic(dv_obs, risk_params[RISK_VRU_V50], risk_params[RISK_VRU_WIDTH])
            else:
                h_o = harm_logistic(dv_obs, risk_params[RISK_OCC_V50], risk_params[RISK_OCC_WIDTH])
            sum_obs += p * h_o
        if sum_ego > ego_risk:
            ego_risk = sum_ego
        if sum_obs > obs_risk:
            obs_risk = sum_obs
    out2[0] = ego_risk
    out2[1] = obs_risk


__all__ = ["trajectory_risk", "principal_axes", "gaussian_box_chain_mass", "harm_logistic",
           "N_RISK_PARAMS"] + [n for n in dir() if n.startswith("RISK_")]
