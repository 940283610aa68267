"""MTO, the momentum-constrained cost S_mto of one candidate (SPEC §6; paper eq. 19-23 and L_s / L_d).

Per step k of candidate i (all fields from ``cand``, layout.py):
  L_s = 1/2 m v_s^2 - (F_ter,s + F_obs,s) v_s + lambda_s v_s_dot^2 + lambda_u Tr Sigma
  L_d = 1/2 m v_d^2 - (F_lane - F_ter,d + F_obs,d) v_d + lambda_s v_d_dot^2 + lambda_u Tr Sigma
with v_s = s_dot, v_d = d_dot, v_s_dot = s_ddot, v_d_dot = d_ddot (Frenet rates), and
  S_mto = H * mean_k (L_s + L_d),  returned normalised:  S_mto / (E_ref * H) = mean_k (L_s + L_d) / E_ref
where H = (n_steps - 1) dt and E_ref = MTO_E_REF (1/2 m v_desired^2 by default, CostConfig).

Choices where the paper is loose (documented here, the reference implementation follows them):
- Path frame at the ego. The force is projected on the path's tangent e_s and normal e_d at the ego's s.
  The path heading there is theta_r = theta_ego - dtheta with dtheta = atan2(d', 1 - kappa_r d) (SPEC §4).
  kappa_r is not a candidate field, so dtheta is recovered exactly from the speeds: the Cartesian velocity
  is s_dot (1 - kappa_r d) e_s + d_dot e_d, hence sin(dtheta) = d_dot / v and cos(dtheta) = +sqrt(v^2 -
  d_dot^2) / v (1 - kappa_r d > 0 is a feasibility condition). At v < 1e-6 m/s we fall back to
  dtheta = atan(d') (drops kappa_r d, exact on straight paths).
- r_ij,s, r_ij,d (eq. rs_rd_def) are |Delta . e_s| and |Delta . e_d|, the longitudinal and lateral distances
  in that frame; n_ij = Delta / |Delta| with Delta = ego - obstacle (obstacle to ego: the force repels).
- cos theta_ij = v_s / (|v_s| + eps) * n_ij,s (eq. theta_def), sin^2 = 1 - cos^2.
- The bracket (1/r_s^2 - 1/r_d^2) of eq. 21 can be negative (an attraction, e.g. for an obstacle straight
  ahead, where r_ij,d = 0 makes r_d the smallest); SPEC §6: the magnitude is clamped at >= 0.
- |v_j| is the obstacle's predicted speed (obs_state O_V), m_j its mass (obs_geom G_MASS): a standing
  obstacle has no kinetic energy and exerts no MTO force (collision and the stage-2 terms still see it).
- F_lane uses w = d_left - d_right and d measured from the corridor centre (d_left + d_right) / 2, which is
  the reference path for a symmetric corridor. ``MTO_LANE_SIGN`` = +1 is the paper's sign.
- F_ter,s = m g sin(phi), sin(phi) = clip(MTO_TER_GAIN * v_desired, -1, 1) with MTO_TER_GAIN = lambda B_bump /
  v_law; F_ter,d = m g MTO_SIN_CROSS. Both are 0 on flat ground (the default).
- Tr Sigma(t): trace of the covariance of the obstacle nearest (centre distance) to the ego at step k among
  those within the influence radius; 0 when none.
Invalid obstacle steps (obs_valid == 0) are absent. The kernel allocates nothing.
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.kernels._jit import JIT, njit
from mhhtof.runtime.kernels.layout import (
    C_XX, C_YY, F_COS_THETA, F_D, F_D_D, F_D_DD, F_D_LEFT, F_D_P, F_D_RIGHT, F_S_D, F_S_DD, F_SIN_THETA,
    F_THETA, F_V, F_X, F_Y, G_MASS, O_V, O_X, O_Y,
)

# --- mto_params vector (CostConfig.mto_params) -------------------------------------------------------
MTO_M_EGO = 0        # ego mass m_i [kg]
MTO_B_SAFE_S = 1     # B_safe,s [m]
MTO_B_SAFE_D = 2     # B_safe,d [m]
MTO_ETA_S = 3        # eta_s [-]
MTO_ETA_D = 4        # eta_d [-]
MTO_EPS_THETA = 5    # eps of eq. theta_def [m/s]
MTO_RADIUS = 6       # influence radius [m]
MTO_B_TYPE = 7       # B_type [1/s^2]
MTO_EPS_LANE = 8     # eps of F_lane's smoothed sign [m]
MTO_LANE_SIGN = 9    # +1 paper sign of F_lane, -1 restoring
MTO_G = 10           # g [m/s^2]
MTO_TER_GAIN = 11    # lambda B_bump / v_law [s/m]; sin(phi) = gain * v_desired
MTO_V_DESIRED = 12   # v_desired [m/s] (terrain force only)
MTO_SIN_CROSS = 13   # sin of the cross slope (lateral terrain force) [-]
MTO_LAMBDA_S = 14    # lambda_s [kg s^2]
MTO_LAMBDA_U = 15    # lambda_u [J/m^2]
MTO_E_REF = 16       # reference energy E_ref [J]; normalised S_mto = S_mto / (E_ref H)
N_MTO_PARAMS = 17


@njit(**JIT)
def path_axis(theta: float, v: float, v_d: float, d_p: float) -> tuple[float, float]:
    """Unit tangent e_s = (cos, sin)(theta_r) of the reference path at the ego (module docstring):
    theta_r = theta - dtheta, sin(dtheta) = v_d / v, cos(dtheta) = sqrt(1 - sin^2); atan(d') at v ~ 0."""
    return path_axis_cs(math.cos(theta), math.sin(theta), v, v_d, d_p)


@njit(inline="always", **JIT)
def path_axis_cs(ct: float, st: float, v: float, v_d: float, d_p: float) -> tuple[float, float]:
    """``path_axis`` given the heading direction (ct, st) = (cos, sin)(theta)."""
    if v > 1e-6:
        sin_dt = v_d / v
        if sin_dt > 1.0:
            sin_dt = 1.0
        elif sin_dt < -1.0:
            sin_dt = -1.0
        cos_dt = math.sqrt(1.0 - sin_dt * sin_dt)
    else:
        cos_dt = 1.0 / math.sqrt(1.0 + d_p * d_p)
        sin_dt = d_p * cos_dt
    return ct * cos_dt + st * sin_dt, st * cos_dt - ct * sin_dt   # cos, sin of (theta - dtheta)


@njit(**JIT)
def obstacle_force(x: float, y: float, theta: float, v: float, v_d: float, d_p: float, v_s: float, k: int,
                   obs_state: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray, n_obs: int,
                   p: np.ndarray) -> tuple[float, float, int]:
    """``_obstacle_force`` of the ego heading theta (its cosine and sine computed on first need)."""
    return _obstacle_force(x, y, theta, 0.0, 0.0, False, v, v_d, d_p, v_s, k, obs_state, obs_geom, obs_valid,
                           n_obs, p)


@njit(inline="always", **JIT)
def _obstacle_force(x: float, y: float, theta: float, ct: float, st: float, use_cs: bool, v: float, v_d: float,
                    d_p: float, v_s: float, k: int, obs_state: np.ndarray, obs_geom: np.ndarray,
                    obs_valid: np.ndarray, n_obs: int, p: np.ndarray) -> tuple[float, float, int]:
    """F_obs (paper eq. 21-23) at ego position (x, y), step k, on the path axes e_s, e_d = (-e_s,y, e_s,x)
    at the ego (``path_axis`` of the ego heading theta, speed v, lateral rate v_d and slope d_p; computed
    only when an obstacle needs it). v_s: longitudinal rate s_dot.
    Returns (F_obs,s [N], F_obs,d [N], index of the nearest obstacle within the radius or -1).

    With Delta = ego - obstacle and r = |Delta|: F = 1/2 m_j v_j^2 r (1/r_s^2 - 1/r_d^2) Delta / r
                                                   = 1/2 m_j v_j^2 (r_d^2 - r_s^2) / (r_s^2 r_d^2) Delta.
    """
    b_s = p[MTO_B_SAFE_S]
    b_d = p[MTO_B_SAFE_D]
    eta_s = p[MTO_ETA_S]
    eta_d = p[MTO_ETA_D]
    rd_span = b_d * (1.0 + eta_d)   # largest angle term of r_d
    radius2 = p[MTO_RADIUS] * p[MTO_RADIUS]
    v_unit = v_s / (abs(v_s) + p[MTO_EPS_THETA])
    fs = 0.0
    fd = 0.0
    nearest = -1
    nearest_r2 = np.inf
    es_x = 0.0
    es_y = 0.0
    have_axis = False
    for j in range(n_obs):
        if obs_valid[j, k] == 0:
            continue
        dx = x - obs_state[j, k, O_X]   # Delta: obstacle -> ego
        dy = y - obs_state[j, k, O_Y]
        r2 = dx * dx + dy * dy
        if r2 > radius2:
            continue
        if r2 < nearest_r2:
            nearest_r2 = r2
            nearest = j
        v_j = obs_state[j, k, O_V]
        if r2 < 1e-18 or v_j == 0.0:
            continue   # n_ij undefined / no kinetic energy: no force
        if not have_axis:
            if use_cs:      # the heading direction given (the cycle's candidates carry it)
                es_x, es_y = path_axis_cs(ct, st, v, v_d, d_p)
            else:
                es_x, es_y = path_axis(theta, v, v_d, d_p)
            have_axis = True
        delta_s = dx * es_x + dy * es_y
        delta_d = -dx * es_y + dy * es_x
        abs_s = abs(delta_s)
        abs_d = abs(delta_d)
        # r_s >= |Delta_s| + B_s and r_d <= |Delta_d| + B_d (1 + eta_d): no repulsion possible -> clamped 0
        if abs_s + b_s >= abs_d + rd_span:
            continue
        cos_t = v_unit * delta_s / math.sqrt(r2)   # eq. theta_def, |cos_t| < 1
        r_s = abs_s + b_s * (1.0 + eta_s * (1.0 - cos_t))   # eq. rs_rd_def
        r_d = abs_d + b_d * (1.0 + eta_d * (1.0 - cos_t * cos_t))
        rs2 = r_s * r_s
        rd2 = r_d * r_d
        if rd2 > rs2:   # SPEC §6: the paper's bracket clamped at >= 0 (repulsion only)
            gain = 0.5 * obs_geom[j, G_MASS] * v_j * v_j * (rd2 - rs2) / (rs2 * rd2)
            fs += gain * delta_s
            fd += gain * delta_d
    return fs, fd, nearest


@njit(**JIT)
def mto_cost(cand: np.ndarray, i: int, n_steps: int, dt: float, obs_state: np.ndarray, obs_cov: np.ndarray,
             obs_geom: np.ndarray, obs_valid: np.ndarray, n_obs: int, mto_params: np.ndarray) -> float:
    """Normalised S_mto of candidate i (module docstring): mean over the n_steps states of (L_s + L_d) / E_ref.

    cand (n_cand, N_FIELDS, n_steps); obs_state (K, >= n_steps, 4); obs_cov (K, >= n_steps, 3);
    obs_geom (K, 3); obs_valid (K, >= n_steps) uint8; n_obs <= K obstacles used.
    """
    return _mto_cost(cand, i, n_steps, dt, obs_state, obs_cov, obs_geom, obs_valid, n_obs, mto_params, False)


@njit(inline="always", **JIT)
def mto_cost_cs(cand: np.ndarray, i: int, n_steps: int, dt: float, obs_state: np.ndarray, obs_cov: np.ndarray,
                obs_geom: np.ndarray, obs_valid: np.ndarray, n_obs: int, mto_params: np.ndarray) -> float:
    """``mto_cost`` with the ego heading direction read from cand's F_COS_THETA / F_SIN_THETA (generation
    fills them) instead of the cosine and sine of F_THETA; inlined into the cycle kernels."""
    return _mto_cost(cand, i, n_steps, dt, obs_state, obs_cov, obs_geom, obs_valid, n_obs, mto_params, True)


@njit(inline="always", **JIT)
def _mto_cost(cand: np.ndarray, i: int, n_steps: int, dt: float, obs_state: np.ndarray, obs_cov: np.ndarray,
              obs_geom: np.ndarray, obs_valid: np.ndarray, n_obs: int, mto_params: np.ndarray,
              use_cs: bool) -> float:
    p = mto_params
    m = p[MTO_M_EGO]
    lam_s = p[MTO_LAMBDA_S]
    lam_u = p[MTO_LAMBDA_U]
    b_type = p[MTO_B_TYPE]
    eps2 = p[MTO_EPS_LANE] * p[MTO_EPS_LANE]
    sin_phi = p[MTO_TER_GAIN] * p[MTO_V_DESIRED]
    if sin_phi > 1.0:
        sin_phi = 1.0
    elif sin_phi < -1.0:
        sin_phi = -1.0
    f_ter_s = m * p[MTO_G] * sin_phi
    f_ter_d = m * p[MTO_G] * p[MTO_SIN_CROSS]
    lane_gain = p[MTO_LANE_SIGN] * m * b_type
    total = 0.0
    for k in range(n_steps):
        v_s = cand[i, F_S_D, k]
        v_d = cand[i, F_D_D, k]
        a_s = cand[i, F_S_DD, k]
        a_d = cand[i, F_D_DD, k]
        f_obs_s = 0.0
        f_obs_d = 0.0
        trace = 0.0
        if n_obs > 0:
            f_obs_s, f_obs_d, nearest = _obstacle_force(cand[i, F_X, k], cand[i, F_Y, k], cand[i, F_THETA, k],
                                                        cand[i, F_COS_THETA, k] if use_cs else 0.0,
                                                        cand[i, F_SIN_THETA, k] if use_cs else 0.0, use_cs,
                                                        cand[i, F_V, k], v_d, cand[i, F_D_P, k], v_s, k,
                                                        obs_state, obs_geom, obs_valid, n_obs, p)
            if nearest >= 0:
                trace = obs_cov[nearest, k, C_XX] + obs_cov[nearest, k, C_YY]
        # lateral lane feedback F_lane = m B_type (w/2 - |d|) d / sqrt(d^2 + eps^2), d from the corridor centre
        d_left = cand[i, F_D_LEFT, k]
        d_right = cand[i, F_D_RIGHT, k]
        d_c = cand[i, F_D, k] - 0.5 * (d_left + d_right)
        w_half = 0.5 * (d_left - d_right)
        f_lane = lane_gain * (w_half - abs(d_c)) * d_c / math.sqrt(d_c * d_c + eps2)
        l_s = 0.5 * m * v_s * v_s - (f_ter_s + f_obs_s) * v_s + lam_s * a_s * a_s + lam_u * trace
        l_d = 0.5 * m * v_d * v_d - (f_lane - f_ter_d + f_obs_d) * v_d + lam_s * a_d * a_d + lam_u * trace
        total += l_s + l_d
    return total / (n_steps * p[MTO_E_REF])


__all__ = ["mto_cost", "mto_cost_cs", "obstacle_force", "path_axis", "path_axis_cs", "N_MTO_PARAMS"] + [n for n in dir() if n.startswith("MTO_")]
