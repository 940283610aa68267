"""DCMM stage 2 (SPEC §7): the six Cartesian terms phi of one candidate (stage 1 lives in cycle.py).

Integrals over the horizon use the trapezoid rule on the n_steps samples (step k at t = k dt), and every phi
is divided by its fixed reference scale (CostConfig; rates are multiplied by H = (n_steps - 1) dt here).

Stage 2, in PHI_* order (layout.py):
  AE   int a^2 dt                       a = tangential acceleration (F_A)
  JM   int j^2 dt                       j = tangential jerk (F_JERK)
  VO   int |v - v_des| dt + (v_T - v_des)^2      v_T = speed at the last step (constant after T, SPEC §3)
  OPP  int 1 / max(dx, floor)^2 dt      dx = min over obstacles of the exact clearance between the ego's
                                        covering circles and the obstacle rectangle (geometry.py). A step
                                        whose nearest clearance exceeds DCMM_OPP_CUTOFF adds 0 (instead of at
                                        most 1/cutoff^2); obstacles that cannot be nearer than the current
                                        nearest or the cut-off (centre-distance bound) are not evaluated.
  RFP  int sum_j mass of N(mu_j, Sigma_j) over the ego footprint dt: the footprint rectangle (or disc)
                                        from dcmm_params, integrated by risk.gaussian_region_mass (slab boxes
                                        in Sigma_j's principal frame, DCMM_RFP_SLABS of them: an upper bound,
                                        exact when the ego is aligned with Sigma_j; 4/pi x the disc area for a
                                        wide Sigma with one slab). Obstacles whose mean lies more than
                                        DCMM_GAUSS_CUTOFF sqrt(Tr Sigma) beyond the footprint are skipped
                                        (neglected mass < Phi(-5) = 2.9e-7 each by default).
  SC   int max(0, 1 - t/T) sum_j 1 / max(d_M, floor) dt, with the Mahalanobis distance over position and
                                        velocity  d_M^2 = dp^T Sigma_j^-1 dp + |dv|^2 / sigma_v^2,
                                        dp = ego - obstacle position, dv = ego - obstacle velocity (the
                                        prediction carries no velocity covariance: sigma_v is a config value).
                                        T = t_end (the planner passes the horizon H: every candidate is
                                        extended to H, SPEC §3). Obstacles beyond DCMM_SC_CUTOFF are skipped.
A zero weight skips its term (phi = 0). Kernels allocate nothing.

Obstacle cache. Each (obstacle, step) pair's principal frame, inverse covariance and heading vector are the
same for every candidate; ``prepare_obstacles`` computes them once per cycle into ``obs_cache`` (layout.py
OC_*) and ``stage2_terms_cached`` reads them (same arguments as ``stage2_terms`` with obs_cov replaced by
obs_cache). The eigen-decomposition alone is about half of an RFP evaluation.
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.kernels._jit import JIT, njit
from mhhtof.runtime.kernels.geometry import ego_obstacle_clearance_cs
from mhhtof.runtime.kernels.layout import (
    C_XX, C_XY, C_YY, F_A, F_COS_THETA, F_JERK, F_SIN_THETA, F_THETA, F_V, F_X, F_Y, G_HALF_LENGTH, G_HALF_WIDTH,
    O_THETA, O_V, O_X, O_Y, OC_AX_C, OC_AX_S, OC_COS, OC_ICXX, OC_ICXY, OC_ICYY, OC_K1, OC_K2, OC_SIN, OC_TRACE,
    PHI_AE, PHI_JM, PHI_OPP, PHI_RFP, PHI_SC, PHI_VO,
)
from mhhtof.runtime.kernels.risk import footprint_mass_in_frame, principal_axes

# --- dcmm_params vector (CostConfig.dcmm_params) ------------------------------------------------------
DCMM_REF_AE = 0           # AE reference rate [m^2/s^4]; scale = rate * H
DCMM_REF_JM = 1           # JM reference rate [m^2/s^6]; scale = rate * H
DCMM_REF_VO_SPEED = 2     # VO reference speed v_ref [m/s]
DCMM_REF_VO_FRACTION = 3  # VO scale = fraction * (v_ref H + v_ref^2)
DCMM_REF_OPP = 4          # OPP reference rate [1/m^2]; scale = rate * H
DCMM_REF_RFP = 5          # RFP reference mass [-]; scale = mass * H
DCMM_REF_SC = 6           # SC reference inverse distance [-]; scale = value * H
DCMM_OPP_FLOOR = 7        # clearance floor of OPP [m] (0.1, SPEC §7)
DCMM_OPP_CUTOFF = 8       # OPP footprint cut-off [m]
DCMM_SC_CUTOFF = 9        # SC centre-distance cut-off [m]
DCMM_SC_SIGMA_V = 10      # velocity std of SC's Mahalanobis distance [m/s]
DCMM_SC_FLOOR = 11        # floor of d_M [-]
DCMM_GAUSS_CUTOFF = 12    # RFP Gaussian cut-off in sqrt(Tr Sigma) [-]
DCMM_EGO_HALF_LENGTH = 13  # RFP footprint half length [m] (disc: radius)
DCMM_EGO_HALF_WIDTH = 14   # RFP footprint half width [m] (disc: radius)
DCMM_EGO_DISC = 15         # 1.0: disc footprint (pedestrian profile), 0.0: rectangle
DCMM_RFP_SLABS = 16        # slabs of RFP's footprint-mass bound (risk.gaussian_region_mass), integer-valued
N_DCMM_PARAMS = 17


@njit(**JIT)
def prepare_obstacles(obs_state: np.ndarray, obs_cov: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray,
                      n_obs: int, out_cache: np.ndarray) -> None:
    """Per obstacle and step, the quantities every candidate's stage 2 needs (layout.py OC_*), once per cycle.

    out_cache float64 (K, >= n_steps, N_OBS_CACHE); rows of invalid steps are filled too (never read).
    obs_geom is part of the common obstacle call and unused here.
    """
    n_steps = min(out_cache.shape[1], obs_cov.shape[1])
    for j in range(n_obs):
        for k in range(n_steps):
            sxx = obs_cov[j, k, C_XX]
            sxy = obs_cov[j, k, C_XY]
            syy = obs_cov[j, k, C_YY]
            c, s, k1, k2 = principal_axes(sxx, sxy, syy)
            out_cache[j, k, OC_AX_C] = c
            out_cache[j, k, OC_AX_S] = s
            out_cache[j, k, OC_K1] = k1
            out_cache[j, k, OC_K2] = k2
            out_cache[j, k, OC_TRACE] = sxx + syy
            det = sxx * syy - sxy * sxy
            if det < 1e-24:
                det = 1e-24
            out_cache[j, k, OC_ICXX] = syy / det
            out_cache[j, k, OC_ICXY] = -sxy / det
            out_cache[j, k, OC_ICYY] = sxx / det
            th = obs_state[j, k, O_THETA]
            out_cache[j, k, OC_COS] = math.cos(th)
            out_cache[j, k, OC_SIN] = math.sin(th)


@njit(**JIT)
def stage2_terms(cand: np.ndarray, i: int, n_steps: int, dt: float, t_end: float, v_desired: float,
                 obs_state: np.ndarray, obs_cov: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray,
                 n_obs: int, circle_offsets: np.ndarray, radius: float, weights: np.ndarray,
                 dcmm_params: np.ndarray, phi_out: np.ndarray) -> None:
    """The six normalised stage-2 terms of candidate i into phi_out (N_PHI,), PHI_* order (module doc).

    cand (n_cand, N_FIELDS, n_steps); obstacle arrays as layout.py; circle_offsets (n_circles,) sorted;
    weights (N_PHI,) lambda: a zero weight leaves its phi at 0 without computing it.
    """
    _stage2(cand, i, n_steps, dt, t_end, v_desired, obs_state, obs_cov, obs_cov, False, obs_geom, obs_valid,
            n_obs, circle_offsets, radius, weights, dcmm_params, phi_out, circle_offsets, 0.0, False)


@njit(inline="always", **JIT)   # called per candidate by the cycle kernels: inlined, no call overhead
def stage2_terms_cached(cand: np.ndarray, i: int, n_steps: int, dt: float, t_end: float, v_desired: float,
                        obs_state: np.ndarray, obs_cache: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray,
                        n_obs: int, circle_offsets: np.ndarray, radius: float, weights: np.ndarray,
                        dcmm_params: np.ndarray, phi_out: np.ndarray) -> None:
    """``stage2_terms`` with obs_cov replaced by the cycle's ``prepare_obstacles`` cache (K, n, N_OBS_CACHE):
    the same numbers (to rounding), without the per-pair eigen-decomposition, inverse and trigonometry.
    The ego heading direction is read from cand's F_COS_THETA / F_SIN_THETA (generation fills them), not
    computed from F_THETA: both must describe the same heading."""
    _stage2(cand, i, n_steps, dt, t_end, v_desired, obs_state, obs_cache, obs_cache, True, obs_geom, obs_valid,
            n_obs, circle_offsets, radius, weights, dcmm_params, phi_out, circle_offsets, 0.0, False)


@njit(inline="always", **JIT)
def collide_stage2_cached(cand: np.ndarray, i: int, n_steps: int, dt: float, t_end: float, v_desired: float,
                          obs_state: np.ndarray, obs_cache: np.ndarray, obs_geom: np.ndarray,
                          obs_valid: np.ndarray, obs_bound: np.ndarray, n_obs: int, circle_offsets: np.ndarray,
                          radius: float, reach: float, weights: np.ndarray, dcmm_params: np.ndarray,
                          phi_out: np.ndarray) -> bool:
    """``collision.candidate_collides`` and ``stage2_terms_cached`` in one pass over the (obstacle, step)
    pairs, sharing each pair's offsets and square distance; True (phi_out then incomplete) when candidate i
    touches an obstacle. The same collision test (bounding circles reach + obs_bound, then the exact
    circle-box distance <= 0) and the same terms as the two kernels called one after the other."""
    return _stage2(cand, i, n_steps, dt, t_end, v_desired, obs_state, obs_cache, obs_cache, True, obs_geom,
                   obs_valid, n_obs, circle_offsets, radius, weights, dcmm_params, phi_out, obs_bound, reach, True)


@njit(inline="always", **JIT)
def _stage2(cand: np.ndarray, i: int, n_steps: int, dt: float, t_end: float, v_desired: float,
            obs_state: np.ndarray, obs_cov: np.ndarray, obs_cache: np.ndarray, use_cache: bool,
            obs_geom: np.ndarray, obs_valid: np.ndarray, n_obs: int, circle_offsets: np.ndarray, radius: float,
            weights: np.ndarray, dcmm_params: np.ndarray, phi_out: np.ndarray, obs_bound: np.ndarray,
            coll_reach: float, check_collision: bool) -> bool:
    """The stage-2 loop; per-pair Gaussian quantities from obs_cache (use_cache) or computed from obs_cov.
    With check_collision (use_cache only) it also runs candidate_collides' test on each pair and returns True
    at the first contact (obs_bound (K,) half-diagonals, coll_reach the ego's bounding radius)."""
    p = dcmm_params
    do_ae = weights[PHI_AE] != 0.0
    do_jm = weights[PHI_JM] != 0.0
    do_vo = weights[PHI_VO] != 0.0
    do_opp = weights[PHI_OPP] != 0.0 and n_obs > 0
    do_rfp = weights[PHI_RFP] != 0.0 and n_obs > 0
    do_sc = weights[PHI_SC] != 0.0 and n_obs > 0 and t_end > 0.0
    do_obs = do_opp or do_rfp or do_sc
    do_pairs = do_obs or (check_collision and n_obs > 0)
    n_c = circle_offsets.shape[0]
    reach = 0.0
    for c in range(circle_offsets.shape[0]):
        if abs(circle_offsets[c]) > reach:
            reach = abs(circle_offsets[c])
    opp_floor = p[DCMM_OPP_FLOOR]
    opp_cut = p[DCMM_OPP_CUTOFF]
    sc_cut2 = p[DCMM_SC_CUTOFF] * p[DCMM_SC_CUTOFF]
    inv_sv2 = 1.0 / (p[DCMM_SC_SIGMA_V] * p[DCMM_SC_SIGMA_V])
    sc_floor = p[DCMM_SC_FLOOR]
    g_cut2 = p[DCMM_GAUSS_CUTOFF] * p[DCMM_GAUSS_CUTOFF]
    e_hl = p[DCMM_EGO_HALF_LENGTH]
    e_hw = p[DCMM_EGO_HALF_WIDTH]
    disc = p[DCMM_EGO_DISC] != 0.0
    rfp_slabs = int(p[DCMM_RFP_SLABS])
    rfp_reach = e_hl if disc else math.sqrt(e_hl * e_hl + e_hw * e_hw)   # farthest footprint point
    rfp_reach2 = rfp_reach * rfp_reach
    ae = 0.0
    jm = 0.0
    vo = 0.0
    opp = 0.0
    rfp = 0.0
    sc = 0.0
    last = n_steps - 1
    for k in range(n_steps):
        w = 0.5 * dt if (k == 0 or k == last) else dt
        if do_ae:
            a = cand[i, F_A, k]
            ae += w * a * a
        if do_jm:
            j = cand[i, F_JERK, k]
            jm += w * j * j
        if do_vo:
            vo += w * abs(cand[i, F_V, k] - v_desired)
        if not do_pairs:
            continue
        x = cand[i, F_X, k]
        y = cand[i, F_Y, k]
        theta = cand[i, F_THETA, k]
        if use_cache:
            # the cycle's candidates carry their heading direction (generation fills it without trigonometry)
            hx = cand[i, F_COS_THETA, k]
            hy = cand[i, F_SIN_THETA, k]
            have_heading = True
        else:
            hx = 0.0   # heading vector, computed on first need (trigonometry is most of the per-step cost)
            hy = 0.0
            have_heading = False
        v = cand[i, F_V, k]
        sc_w = 1.0 - k * dt / t_end if do_sc else 0.0
        best = np.inf   # OPP: nearest clearance at this step
        rfp_k = 0.0
        sc_k = 0.0
        for jo in range(n_obs):
            if obs_valid[jo, k] == 0:
                continue
            mx = obs_state[jo, k, O_X]
            my = obs_state[jo, k, O_Y]
            dx = x - mx
            dy = y - my
            dist2 = dx * dx + dy * dy
            if check_collision:
                # collision.candidate_collides' test, term for term (heading vectors from cand and the cache)
                lim_c = coll_reach + obs_bound[jo]
                if dist2 <= lim_c * lim_c:
                    c_o = obs_cache[jo, k, OC_COS]
                    s_o = obs_cache[jo, k, OC_SIN]
                    hl_o = obs_geom[jo, G_HALF_LENGTH]
                    hw_o = obs_geom[jo, G_HALF_WIDTH]
                    for q in range(n_c):
                        off = circle_offsets[q]
                        px = dx + off * hx
                        py = dy + off * hy
                        qx = abs(c_o * px + s_o * py) - hl_o
                        qy = abs(-s_o * px + c_o * py) - hw_o
                        ex = qx if qx > 0.0 else 0.0
                        ey = qy if qy > 0.0 else 0.0
                        inside = qx if qx > qy else qy
                        if inside > 0.0:
                            inside = 0.0
                        if math.sqrt(ex * ex + ey * ey) + inside - radius <= 0.0:
                            return True
            # cheap square-distance pre-filters first; every one is a superset of its exact test below
            if do_opp:
                hl = obs_geom[jo, G_HALF_LENGTH]
                hw = obs_geom[jo, G_HALF_WIDTH]
                # clearance >= dist - (reach + r + hl + hw): evaluate only if it can beat min(best, cut-off)
                lim = (best if best < opp_cut else opp_cut) + reach + radius + hl + hw
                if lim > 0.0 and dist2 <= lim * lim:
                    if not have_heading:
                        hx = math.cos(theta)
                        hy = math.sin(theta)
                        have_heading = True
                    if use_cache:
                        oc = obs_cache[jo, k, OC_COS]
                        os = obs_cache[jo, k, OC_SIN]
                    else:
                        th_o = obs_state[jo, k, O_THETA]
                        oc = math.cos(th_o)
                        os = math.sin(th_o)
                    cl = ego_obstacle_clearance_cs(x, y, hx, hy, circle_offsets, radius, mx, my, oc, os, hl, hw)
                    if cl < best:
                        best = cl
            if do_rfp:
                tr = obs_cache[jo, k, OC_TRACE] if use_cache else obs_cov[jo, k, C_XX] + obs_cov[jo, k, C_YY]
                # (a + b)^2 <= 2 a^2 + 2 b^2: superset of dist <= reach + cut * sqrt(tr) without a sqrt
                if dist2 <= 2.0 * (rfp_reach2 + g_cut2 * tr):
                    gap = math.sqrt(dist2) - rfp_reach
                    if gap <= 0.0 or gap * gap <= g_cut2 * tr:
                        if not have_heading:
                            hx = math.cos(theta)
                            hy = math.sin(theta)
                            have_heading = True
                        if use_cache:
                            c = obs_cache[jo, k, OC_AX_C]
                            s = obs_cache[jo, k, OC_AX_S]
                            k1 = obs_cache[jo, k, OC_K1]
                            k2 = obs_cache[jo, k, OC_K2]
                        else:
                            c, s, k1, k2 = principal_axes(obs_cov[jo, k, C_XX], obs_cov[jo, k, C_XY],
                                                          obs_cov[jo, k, C_YY])
                        rfp_k += footprint_mass_in_frame(x, y, hx, hy, mx, my, c, s, k1, k2, e_hl, e_hw, disc,
                                                         0.0, 0.0, rfp_slabs)
            if sc_w > 0.0 and dist2 <= sc_cut2:
                if use_cache:
                    ixx = obs_cache[jo, k, OC_ICXX]
                    ixy = obs_cache[jo, k, OC_ICXY]
                    iyy = obs_cache[jo, k, OC_ICYY]
                else:
                    sxx = obs_cov[jo, k, C_XX]
                    sxy = obs_cov[jo, k, C_XY]
                    syy = obs_cov[jo, k, C_YY]
                    det = sxx * syy - sxy * sxy
                    if det < 1e-24:
                        det = 1e-24
                    ixx = syy / det
                    ixy = -sxy / det
                    iyy = sxx / det
                v_j = obs_state[jo, k, O_V]
                # |v_ego - v_j|^2 by the law of cosines; cos(theta - theta_j) from the heading vectors when cached
                if use_cache:
                    cos_rel = hx * obs_cache[jo, k, OC_COS] + hy * obs_cache[jo, k, OC_SIN]
                else:
                    cos_rel = math.cos(theta - obs_state[jo, k, O_THETA])
                dv2 = v * v + v_j * v_j - 2.0 * v * v_j * cos_rel
                if dv2 < 0.0:
                    dv2 = 0.0
                dm2 = ixx * dx * dx + 2.0 * ixy * dx * dy + iyy * dy * dy + dv2 * inv_sv2
                d_m = math.sqrt(dm2) if dm2 > 0.0 else 0.0
                if d_m < sc_floor:
                    d_m = sc_floor
                sc_k += 1.0 / d_m
        if do_opp and best <= opp_cut:   # a step whose nearest obstacle is beyond the cut-off adds 0
            cl = best if best > opp_floor else opp_floor
            opp += w / (cl * cl)
        rfp += w * rfp_k
        sc += w * sc_w * sc_k
    horizon = last * dt
    phi_out[PHI_AE] = ae / (p[DCMM_REF_AE] * horizon) if do_ae else 0.0
    phi_out[PHI_JM] = jm / (p[DCMM_REF_JM] * horizon) if do_jm else 0.0
    if do_vo:
        dv_t = cand[i, F_V, last] - v_desired
        v_ref = p[DCMM_REF_VO_SPEED]
        phi_out[PHI_VO] = (vo + dv_t * dv_t) / (p[DCMM_REF_VO_FRACTION] * (v_ref * horizon + v_ref * v_ref))
    else:
        phi_out[PHI_VO] = 0.0
    phi_out[PHI_OPP] = opp / (p[DCMM_REF_OPP] * horizon) if do_opp else 0.0
    phi_out[PHI_RFP] = rfp / (p[DCMM_REF_RFP] * horizon) if do_rfp else 0.0
    phi_out[PHI_SC] = sc / (p[DCMM_REF_SC] * horizon) if do_sc else 0.0
    return False


__all__ = ["stage2_terms", "stage2_terms_cached", "collide_stage2_cached", "prepare_obstacles",
           "N_DCMM_PARAMS"] + [
    n for n in dir() if n.startswith("DCMM_")]
