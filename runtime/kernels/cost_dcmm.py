"""DCMM stage 2 (SPEC §7): the six Cartesian terms phi of one candidate (stage 1 lives in cycle.py).

Integrals over the horizon use the trapezoid rule on the n_steps samples (step k at t = k dt), and every phi
is divided by its fixed reference scale (CostConfig; rates are multiplied by H = (n_steps - 1) dt here).

Stage 2, in PHI_* order (layout.py):
  AE   int (a^2 + w a_lat^2) dt         a = tangential (F_A), a_lat = lateral acceleration v^2 kappa (F_A_LAT;
                                        issue 8: the tangential part alone let sharp turns look smooth),
                                        w = (a_max / a_lat_max)^2 so each counts relative to its comfort limit
  JM   int j^2 dt                       j = tangential jerk (F_JERK)
  VO   int |v - v_des| dt + (v_T - v_des)^2      v_T = speed at the last step (constant after T, SPEC §3)
  OPP  int 1 / max(dx, floor)^2 dt      dx = min over obstacles of the exact clearance between the ego's
                                        covering circles and the obstacle rectangle (geometry.py). A step
                                        whose nearest clearance exceeds DCMM_OPP_CUTOFF adds 0 (instead of at
                                        most 1/cutoff^2). Every (obstacle, step) pair is evaluated, in a
                                        branch-free pass that LLVM vectorises (``nearest_clearance``); the
                                        collision test reuses it (clearance <= 0).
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
A zero weight skips its term (phi = 0). Kernels allocate nothing (``stage2_terms``, the one-off convenience
for tests and inspection, is plain Python and allocates its buffers).

Obstacle cache. Each (obstacle, step) pair's principal frame, inverse covariance and heading vector are the
same for every candidate; ``prepare_obstacles`` computes them once per cycle into ``obs_cache`` (layout.py
OC_*; the eigen-decomposition alone is about half of an RFP evaluation) and, for the vectorised clearance
pass, into ``obs_lanes`` (OL_*: one contiguous row per quantity, padded to a whole number of SIMD vectors,
with absent steps marked). ``stage2_terms_cached`` and ``collide_stage2_cached`` read both; ``s2`` is their
scratch (S2_*). Measured on the 10,000-candidate benchmark (one obstacle): OPP 1.5 -> 0.05 ms, the whole
like-for-like cycle 5.8 -> 4.3 ms.
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.kernels._jit import JIT, njit
from mhhtof.runtime.kernels.layout import (
    C_XX, C_XY, C_YY, F_A, F_A_LAT, F_COS_THETA, F_JERK, F_SIN_THETA, F_THETA, F_V, F_YAW_RATE, F_X, F_Y, G_HALF_LENGTH, G_HALF_WIDTH,
    LANE_WIDTH, N_OBS_CACHE, N_OBS_LANES, N_S2, O_THETA, O_V, O_X, O_Y, OC_AX_C, OC_AX_S, OC_COS, OC_ICXX, OC_ICXY,
    OC_ICYY, OC_K1, OC_K2, OC_SIN, OC_TRACE, OL_COS, OL_SIN, OL_VALID, OL_X, OL_Y, PHI_AE, PHI_JM, PHI_OPP,
    PHI_RFP, PHI_SC, PHI_VO, S2_E2, S2_HX, S2_HY, S2_IN, S2_NEAR, S2_X, S2_Y, lanes_for,
)
from mhhtof.runtime.kernels.geometry import box_distance_parts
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
DCMM_AE_LAT_WEIGHT = 17    # weight of a_lat^2 in AE, (a_max / a_lat_max)^2: each acceleration by its comfort limit
N_DCMM_PARAMS = 18


def obstacle_lanes(capacity: int, n_steps: int) -> np.ndarray:
    """A zeroed ``obs_lanes`` buffer (capacity, N_OBS_LANES, lanes_for(n_steps)) for ``prepare_obstacles``."""
    return np.zeros((capacity, N_OBS_LANES, lanes_for(n_steps)))


def stage2_scratch(n_steps: int) -> np.ndarray:
    """The ``s2`` scratch (N_S2, lanes_for(n_steps)) of the cached stage-2 kernels."""
    return np.zeros((N_S2, lanes_for(n_steps)))


@njit(**JIT)
def prepare_obstacles(obs_state: np.ndarray, obs_cov: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray,
                      n_obs: int, out_cache: np.ndarray, out_lanes: np.ndarray) -> None:
    """Per obstacle and step, the quantities every candidate's stage 2 needs, once per cycle.

    out_cache float64 (K, >= n_steps, N_OBS_CACHE) (layout.py OC_*); rows of invalid steps are filled too
    (never read). out_lanes float64 (K, N_OBS_LANES, n_lanes >= lanes_for(n_steps)) (OL_*): position and
    heading direction per step; where the obstacle is absent and in the padding (x, y) = 0, heading (1, 0) and
    OL_VALID = 0.
    obs_geom is part of the common obstacle call and unused here.
    """
    n_steps = min(out_cache.shape[1], obs_cov.shape[1])
    n_lanes = out_lanes.shape[2]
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
        lane = out_lanes[j]
        for k in range(n_lanes):
            live = k < n_steps and obs_valid[j, k] != 0
            lane[OL_VALID, k] = 1.0 if live else 0.0
            lane[OL_X, k] = obs_state[j, k, O_X] if live else 0.0
            lane[OL_Y, k] = obs_state[j, k, O_Y] if live else 0.0
            lane[OL_COS, k] = out_cache[j, k, OC_COS] if live else 1.0   # the heading direction just computed
            lane[OL_SIN, k] = out_cache[j, k, OC_SIN] if live else 0.0


@njit(inline="always", **JIT)
def _lane_count(n_steps: int) -> int:
    """layout.lanes_for inside the kernels: n_steps rounded up to a multiple of LANE_WIDTH."""
    return (n_steps + LANE_WIDTH - 1) // LANE_WIDTH * LANE_WIDTH


@njit(inline="always", **JIT)
def nearest_clearance(cand: np.ndarray, i: int, n_steps: int, obs_lanes: np.ndarray, obs_geom: np.ndarray,
                      n_obs: int, circle_offsets: np.ndarray, radius: float, s2: np.ndarray) -> float:
    """s2[S2_NEAR, k] = the nearest clearance at step k [m]: the minimum over the obstacles present at k of the
    exact clearance between the ego's covering circles and the obstacle rectangle (geometry's
    ``ego_obstacle_clearance_cs``, from the same ``box_distance_parts``); inf where none is present and in the
    padding. Returns its minimum over the steps (<= 0: candidate i touches an obstacle; this is the planner's
    collision test, SPEC §5).

    obs_lanes (``prepare_obstacles``) and s2 (``stage2_scratch``) must hold at least n_l = lanes_for(n_steps)
    lanes (not checked, as every kernel's shapes); lanes beyond n_steps are not used even when the obstacle
    data goes on (they are reset to inf). Every loop runs over the n_l padded steps without a branch, so LLVM
    vectorises it: per
    obstacle and circle the squared outside distance and the inside depth, kept as minima over the circles
    (one square root per step: min over circles of sqrt(e2) + depth = sqrt(min e2) + min depth, because a
    circle's e2 is 0 where its depth is negative and its depth 0 where e2 is positive).
    """
    n_l = _lane_count(n_steps)
    n_c = circle_offsets.shape[0]
    ex = s2[S2_X]
    ey = s2[S2_Y]
    ehx = s2[S2_HX]
    ehy = s2[S2_HY]
    near = s2[S2_NEAR]
    e2 = s2[S2_E2]
    dep = s2[S2_IN]
    cx = cand[i, F_X]
    cy = cand[i, F_Y]
    chx = cand[i, F_COS_THETA]
    chy = cand[i, F_SIN_THETA]
    for k in range(n_steps):
        ex[k] = cx[k]
        ey[k] = cy[k]
        ehx[k] = chx[k]
        ehy[k] = chy[k]
    for k in range(n_steps, n_l):
        ex[k] = cx[n_steps - 1]
        ey[k] = cy[n_steps - 1]
        ehx[k] = chx[n_steps - 1]
        ehy[k] = chy[n_steps - 1]
    for k in range(n_l):
        near[k] = np.inf
    for jo in range(n_obs):
        lane = obs_lanes[jo]
        ox = lane[OL_X]
        oy = lane[OL_Y]
        oc = lane[OL_COS]
        os = lane[OL_SIN]
        ov = lane[OL_VALID]
        hl = obs_geom[jo, G_HALF_LENGTH]
        hw = obs_geom[jo, G_HALF_WIDTH]
        for q in range(n_c):
            off = circle_offsets[q]
            first = q == 0
            for k in range(n_l):
                d2, depth = box_distance_parts(ex[k] + off * ehx[k] - ox[k], ey[k] + off * ehy[k] - oy[k], oc[k],
                                               os[k], hl, hw)
                if first:
                    e2[k] = d2
                    dep[k] = depth
                else:
                    e2[k] = d2 if d2 < e2[k] else e2[k]
                    dep[k] = depth if depth < dep[k] else dep[k]
        for k in range(n_l):
            cl = math.sqrt(e2[k]) + dep[k] - radius
            cl = cl if ov[k] != 0.0 else np.inf
            near[k] = cl if cl < near[k] else near[k]
    for k in range(n_steps, n_l):     # the padding: obstacle data past the horizon must not count
        near[k] = np.inf
    lowest = np.inf
    for k in range(n_l):
        lowest = near[k] if near[k] < lowest else lowest
    return lowest


@njit(inline="always", **JIT)
def _opp_from_nearest(s2: np.ndarray, n_steps: int, dt: float, floor: float, cutoff: float) -> float:
    """OPP's integral (unnormalised) from s2[S2_NEAR]: trapezoid over the steps of 1 / max(near, floor)^2,
    0 where the nearest clearance exceeds the cut-off (and in the padding, where it is inf)."""
    near = s2[S2_NEAR]
    total = 0.0
    for k in range(_lane_count(n_steps)):
        b = near[k]
        cl = b if b > floor else floor
        total += 1.0 / (cl * cl) if b <= cutoff else 0.0
    ends = 0.0
    for k in (0, n_steps - 1):
        b = near[k]
        cl = b if b > floor else floor
        ends += 0.5 / (cl * cl) if b <= cutoff else 0.0
    if n_steps == 1:
        ends = 0.5 * ends
    return dt * (total - ends)


def stage2_terms(cand: np.ndarray, i: int, n_steps: int, dt: float, t_end: float, v_desired: float,
                 obs_state: np.ndarray, obs_cov: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray,
                 n_obs: int, circle_offsets: np.ndarray, radius: float, weights: np.ndarray,
                 dcmm_params: np.ndarray, phi_out: np.ndarray) -> None:
    """The six normalised stage-2 terms of candidate i into phi_out (N_PHI,), PHI_* order (module doc).

    cand (n_cand, N_FIELDS, n_steps), the heading from F_THETA; obstacle arrays as layout.py; circle_offsets
    (n_circles,) sorted; weights (N_PHI,) lambda: a zero weight leaves its phi at 0 without computing it.
    A convenience for one-off evaluations (tests, inspection): it copies the candidate with its heading
    direction, allocates the obstacle cache, lanes and scratch, and calls ``prepare_obstacles`` and
    ``stage2_terms_cached``, which the planner's kernels use with buffers prepared once per cycle.
    """
    if obs_state.shape[1] < n_steps or obs_cov.shape[1] < n_steps or obs_valid.shape[1] < n_steps:
        raise ValueError(f"the obstacle arrays must cover n_steps = {n_steps} steps, got {obs_state.shape[1]}")
    row = np.array(cand[i:i + 1, :, :n_steps], dtype=np.float64)
    row[0, F_COS_THETA] = np.cos(row[0, F_THETA])
    row[0, F_SIN_THETA] = np.sin(row[0, F_THETA])
    row[0, F_A_LAT] = row[0, F_V] * row[0, F_YAW_RATE]
    obs_state = np.ascontiguousarray(obs_state[:, :n_steps], dtype=np.float64)
    obs_cov = np.ascontiguousarray(obs_cov[:, :n_steps], dtype=np.float64)
    obs_valid = np.ascontiguousarray(obs_valid[:, :n_steps])
    cache = np.zeros((obs_state.shape[0], n_steps, N_OBS_CACHE))
    lanes = obstacle_lanes(obs_state.shape[0], n_steps)
    prepare_obstacles(obs_state, obs_cov, obs_geom, obs_valid, n_obs, cache, lanes)
    stage2_terms_cached(row, 0, n_steps, dt, t_end, v_desired, obs_state, cache, lanes, obs_geom, obs_valid,
                        n_obs, circle_offsets, radius, weights, dcmm_params, phi_out, stage2_scratch(n_steps))


@njit(**JIT)
def stage2_terms_cached(cand: np.ndarray, i: int, n_steps: int, dt: float, t_end: float, v_desired: float,
                        obs_state: np.ndarray, obs_cache: np.ndarray, obs_lanes: np.ndarray, obs_geom: np.ndarray,
                        obs_valid: np.ndarray, n_obs: int, circle_offsets: np.ndarray, radius: float,
                        weights: np.ndarray, dcmm_params: np.ndarray, phi_out: np.ndarray, s2: np.ndarray) -> None:
    """The six stage-2 terms of candidate i with the cycle's ``prepare_obstacles`` buffers: obs_cache
    (K, n, N_OBS_CACHE) and obs_lanes (K, N_OBS_LANES, n_lanes); s2 its scratch (``stage2_scratch``).
    The ego heading direction is read from cand's F_COS_THETA / F_SIN_THETA (generation fills them)."""
    _stage2(cand, i, n_steps, dt, t_end, v_desired, obs_state, obs_cache, obs_lanes, obs_geom, obs_valid, n_obs,
            circle_offsets, radius, weights, dcmm_params, phi_out, s2, False)


@njit(inline="always", **JIT)   # called per candidate by the cycle kernels: inlined, no call overhead
def collide_stage2_cached(cand: np.ndarray, i: int, n_steps: int, dt: float, t_end: float, v_desired: float,
                          obs_state: np.ndarray, obs_cache: np.ndarray, obs_lanes: np.ndarray, obs_geom: np.ndarray,
                          obs_valid: np.ndarray, n_obs: int, circle_offsets: np.ndarray, radius: float,
                          weights: np.ndarray, dcmm_params: np.ndarray, phi_out: np.ndarray, s2: np.ndarray) -> bool:
    """The collision test and ``stage2_terms_cached`` in one evaluation; True (phi_out then incomplete) when
    candidate i touches an obstacle at some step. The collision test is the exact circle-box clearance <= 0
    of ``nearest_clearance``, which OPP reuses (no bounding-circle pre-filter: one pass over every pair,
    vectorised, costs less than a branch per pair)."""
    return _stage2(cand, i, n_steps, dt, t_end, v_desired, obs_state, obs_cache, obs_lanes, obs_geom, obs_valid,
                   n_obs, circle_offsets, radius, weights, dcmm_params, phi_out, s2, True)


@njit(inline="always", **JIT)
def _stage2(cand: np.ndarray, i: int, n_steps: int, dt: float, t_end: float, v_desired: float,
            obs_state: np.ndarray, obs_cache: np.ndarray, obs_lanes: np.ndarray, obs_geom: np.ndarray,
            obs_valid: np.ndarray, n_obs: int, circle_offsets: np.ndarray, radius: float, weights: np.ndarray,
            dcmm_params: np.ndarray, phi_out: np.ndarray, s2: np.ndarray, check_collision: bool) -> bool:
    """The stage-2 terms in three passes: the nearest clearance per step (vectorised; OPP and, with
    check_collision, the collision test: True at a contact), the per-step terms AE, JM, VO, and per obstacle
    RFP and SC over the steps (each pair behind a cheap square-distance pre-filter, a superset of its exact
    test)."""
    p = dcmm_params
    do_ae = weights[PHI_AE] != 0.0
    w_lat = p[DCMM_AE_LAT_WEIGHT]
    do_jm = weights[PHI_JM] != 0.0
    do_vo = weights[PHI_VO] != 0.0
    do_opp = weights[PHI_OPP] != 0.0 and n_obs > 0
    do_rfp = weights[PHI_RFP] != 0.0 and n_obs > 0
    do_sc = weights[PHI_SC] != 0.0 and n_obs > 0 and t_end > 0.0
    last = n_steps - 1
    ae = 0.0
    jm = 0.0
    vo = 0.0
    opp = 0.0
    rfp = 0.0
    sc = 0.0
    if n_obs > 0 and (do_opp or check_collision):
        nearest = nearest_clearance(cand, i, n_steps, obs_lanes, obs_geom, n_obs, circle_offsets, radius, s2)
        if check_collision and nearest <= 0.0:
            return True
        if do_opp:
            opp = _opp_from_nearest(s2, n_steps, dt, p[DCMM_OPP_FLOOR], p[DCMM_OPP_CUTOFF])
    for k in range(n_steps):
        w = 0.5 * dt if (k == 0 or k == last) else dt
        if do_ae:
            a = cand[i, F_A, k]
            a_lat = cand[i, F_A_LAT, k]
            ae += w * (a * a + w_lat * a_lat * a_lat)
        if do_jm:
            j = cand[i, F_JERK, k]
            jm += w * j * j
        if do_vo:
            vo += w * abs(cand[i, F_V, k] - v_desired)
    if do_rfp:
        g_cut2 = p[DCMM_GAUSS_CUTOFF] * p[DCMM_GAUSS_CUTOFF]
        e_hl = p[DCMM_EGO_HALF_LENGTH]
        e_hw = p[DCMM_EGO_HALF_WIDTH]
        disc = p[DCMM_EGO_DISC] != 0.0
        rfp_slabs = int(p[DCMM_RFP_SLABS])
        rfp_reach = e_hl if disc else math.sqrt(e_hl * e_hl + e_hw * e_hw)   # farthest footprint point
        rfp_reach2 = rfp_reach * rfp_reach
        for jo in range(n_obs):
            for k in range(n_steps):
                if obs_valid[jo, k] == 0:
                    continue
                x = cand[i, F_X, k]
                y = cand[i, F_Y, k]
                mx = obs_state[jo, k, O_X]
                my = obs_state[jo, k, O_Y]
                dx = x - mx
                dy = y - my
                dist2 = dx * dx + dy * dy
                tr = obs_cache[jo, k, OC_TRACE]
                # (a + b)^2 <= 2 a^2 + 2 b^2: superset of dist <= reach + cut * sqrt(tr) without a sqrt
                if dist2 > 2.0 * (rfp_reach2 + g_cut2 * tr):
                    continue
                gap = math.sqrt(dist2) - rfp_reach
                if gap <= 0.0 or gap * gap <= g_cut2 * tr:
                    w = 0.5 * dt if (k == 0 or k == last) else dt
                    rfp += w * footprint_mass_in_frame(x, y, cand[i, F_COS_THETA, k], cand[i, F_SIN_THETA, k], mx,
                                                       my, obs_cache[jo, k, OC_AX_C], obs_cache[jo, k, OC_AX_S],
                                                       obs_cache[jo, k, OC_K1], obs_cache[jo, k, OC_K2], e_hl,
                                                       e_hw, disc, 0.0, 0.0, rfp_slabs)
    if do_sc:
        sc_cut2 = p[DCMM_SC_CUTOFF] * p[DCMM_SC_CUTOFF]
        inv_sv2 = 1.0 / (p[DCMM_SC_SIGMA_V] * p[DCMM_SC_SIGMA_V])
        sc_floor = p[DCMM_SC_FLOOR]
        for jo in range(n_obs):
            for k in range(n_steps):
                sc_w = 1.0 - k * dt / t_end
                if sc_w <= 0.0 or obs_valid[jo, k] == 0:
                    continue
                dx = cand[i, F_X, k] - obs_state[jo, k, O_X]
                dy = cand[i, F_Y, k] - obs_state[jo, k, O_Y]
                if dx * dx + dy * dy > sc_cut2:
                    continue
                v = cand[i, F_V, k]
                v_j = obs_state[jo, k, O_V]
                # |v_ego - v_j|^2 by the law of cosines, cos(theta - theta_j) from the heading vectors
                cos_rel = cand[i, F_COS_THETA, k] * obs_cache[jo, k, OC_COS] + \
                    cand[i, F_SIN_THETA, k] * obs_cache[jo, k, OC_SIN]
                dv2 = v * v + v_j * v_j - 2.0 * v * v_j * cos_rel
                if dv2 < 0.0:
                    dv2 = 0.0
                dm2 = (obs_cache[jo, k, OC_ICXX] * dx * dx + 2.0 * obs_cache[jo, k, OC_ICXY] * dx * dy
                       + obs_cache[jo, k, OC_ICYY] * dy * dy + dv2 * inv_sv2)
                d_m = math.sqrt(dm2) if dm2 > 0.0 else 0.0
                if d_m < sc_floor:
                    d_m = sc_floor
                w = 0.5 * dt if (k == 0 or k == last) else dt
                sc += w * sc_w / d_m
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
