"""One planning cycle (SPEC §3, §5, §7): start state, cluster, feasibility, stage 1, stage 2, result.

Two schedules give the same choice (argmin J2 over feasible, collision-free candidates; ties: smaller J1,
then smaller index):
- ``fused_cycle`` (no deadline): each candidate is generated, checked, ranked (J1) and evaluated (collision,
  stage-2 terms) in one pass while its states are in L1; only two candidate rows are used (the one being
  written and the best so far, swapped by index), so 10,000 candidates never leave the cache.
- anytime (a deadline): ``stage1_all`` writes every candidate into its own row and builds a min-heap of the
  feasible ones by J1; ``stage2_chunk`` pops up to ``max_visits`` in J1 order and evaluates them; Python
  checks the clock between chunks (cache=True kernels cannot read a clock).
``finalize`` fills the outputs from the best candidate, or from the emergency braking trajectory.

Arrays (all preallocated by the Planner): cand (n_rows, N_FIELDS, n_steps); lon (n_lon_cap, n_steps, N_LON);
lon_info (n_lon_cap, N_LON_INFO); cand_info (n_cap, N_CI); order int64 (n_cap,) the heap; ist int64 (N_IST,)
and acc float64 (N_ACC,) the cycle's counters; prm float64 (N_PRM,) the parameters; limits (N_LIMITS,).
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.kernels._jit import JIT, njit
from mhhtof.runtime.kernels.candidates import (KIND_STOP, KIND_VELOCITY, L_S, L_S_D, L_S_DD, L_S_DDD, LI_ARC,
                                               LI_J_S, LI_S_END, LI_T, generate_candidate, generate_lon,
                                               store_frame)
from mhhtof.runtime.kernels.collision import candidate_collides, candidate_min_clearance
from mhhtof.runtime.kernels.cost_dcmm import stage2_terms
from mhhtof.runtime.kernels.cost_mto import mto_cost
from mhhtof.runtime.kernels.frenet import cartesian_to_frenet, project_point, ref_lookup
from mhhtof.runtime.kernels.layout import (
    F_A, F_D, F_D_D, F_D_DD, F_D_P, F_D_PP, F_JERK, F_KAPPA, F_S, F_S_D, F_S_DD, F_THETA, F_V, F_X, F_Y,
    F_YAW_RATE, FS_D, FS_D_P, FS_D_PP, FS_S, FS_S_D, FS_S_DD, N_PHI, O_X, O_Y, R_D_LEFT, R_D_RIGHT, R_DKAPPA,
    R_KAPPA, R_THETA, R_X, R_Y,
)
from mhhtof.runtime.kernels.polynomials import end_offsets, speed_grid
from mhhtof.runtime.kernels.risk import trajectory_risk

# Helpers called once per candidate are inlined at the Numba IR level (inline="always"): a call passes every
# array as an exploded struct, and with ~15 array arguments that costs ~100 ns, more than their work.

# --- prm: cycle parameters ---------------------------------------------------------------------------
P_DT = 0
P_HORIZON = 1
P_T_MIN = 2
P_N_T = 3
P_N_V = 4
P_N_D = 5
P_V_MAX = 6
P_A_MAX = 7
P_DELTA0 = 8           # Delta_0 [m]
P_ALPHA_MAX = 9
P_ALPHA_SLOPE = 10
P_CPLX_RADIUS = 11
P_CPLX_OBS_NORM = 12
P_CPLX_KAPPA_NORM = 13
P_CPLX_LOOKAHEAD = 14
P_V_DESIRED = 15
P_USE_MTO = 16
P_K_J = 17
P_K_T = 18
P_K_D = 19
P_K_V = 20
P_K_S = 21
P_W_MTO = 22
P_BRAKE_DECEL = 23
P_STOP_S = 24          # fixed stop position s [m] (goal end); NaN = none
P_CONT_POS = 25
P_CONT_VEL = 26
P_OFF_PATH = 27
P_HALF_WIDTH = 28
P_RADIUS = 29          # covering-circle radius [m]
P_REACH = 30           # ego_reach [m]
P_HALF_LENGTH = 31
N_PRM = 32

# --- cand_info columns ----------------------------------------------------------------------------------
CI_LON = 0
CI_D_END = 1
CI_J1 = 2
CI_J2 = 3
CI_S_MTO = 4
CI_FLAG = 5
N_CI = 6
FLAG_INFEASIBLE = 0
FLAG_FEASIBLE = 1
FLAG_COLLISION = 2
FLAG_EVALUATED = 3
FLAG_DUPLICATE = 4

# --- ist: integer counters -----------------------------------------------------------------------------
I_N_CAND = 0
I_N_FEAS = 1
I_N_FREE = 2
I_N_EVAL = 3
I_BEST = 4        # candidate index of the best, -1 = none
I_BEST_ROW = 5    # its row in cand
I_HEAP_N = 6
I_REPLANNED = 7
I_N_LON = 8
I_N_TOTAL = 9     # candidate slots generated (incl. duplicates)
N_IST = 10

# --- acc: float accumulators ---------------------------------------------------------------------------
A_BEST_J2 = 0
A_BEST_J1 = 1
A_SUM_J2 = 2
A_SUM_J2SQ = 3
A_COMPLEXITY = 4
A_ALPHA = 5
A_BEST_S_MTO = 6
A_PHI = 7          # 6 entries: the best candidate's phi
N_ACC = A_PHI + N_PHI

STATUS_OK = 0
STATUS_OFF_PATH = -3


@njit(**JIT)
def load_obstacles(src_state: np.ndarray, src_cov: np.ndarray, src_geom: np.ndarray, src_valid: np.ndarray,
                   src_types: np.ndarray, ex: float, ey: float, range_m: float, n_steps: int,
                   obs_state: np.ndarray, obs_cov: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray,
                   obs_type: np.ndarray, obs_bound: np.ndarray) -> int:
    """Copy the obstacles that come within range_m of the ego start (x, y) at some valid step into the
    planner's buffers; steps beyond the source's are invalid. Returns the number copied (n_obs)."""
    n_src = src_state.shape[0]
    m_src = src_state.shape[1]
    cap = obs_state.shape[0]
    n = 0
    r2 = range_m * range_m
    for j in range(n_src):
        if n >= cap:
            break
        near = False
        for k in range(min(n_steps, m_src)):
            if src_valid[j, k]:
                dx = src_state[j, k, 0] - ex
                dy = src_state[j, k, 1] - ey
                if dx * dx + dy * dy <= r2:
                    near = True
                    break
        if not near:
            continue
        for k in range(n_steps):
            if k < m_src and src_valid[j, k]:
                obs_valid[n, k] = 1
                for f in range(4):
                    obs_state[n, k, f] = src_state[j, k, f]
                for f in range(3):
                    obs_cov[n, k, f] = src_cov[j, k, f]
            else:
                obs_valid[n, k] = 0
                for f in range(4):
                    obs_state[n, k, f] = 0.0
                for f in range(3):
                    obs_cov[n, k, f] = 0.0
        for f in range(3):
            obs_geom[n, f] = src_geom[j, f]
        obs_type[n] = src_types[j]
        obs_bound[n] = math.sqrt(src_geom[j, 0] ** 2 + src_geom[j, 1] ** 2)
        n += 1
    return n


@njit(**JIT)
def start_state(ref: np.ndarray, ds: float, meas: np.ndarray, prev_fren: np.ndarray, prev_xyv: np.ndarray,
                prev_ok: bool, elapsed_steps: float, prm: np.ndarray, start: np.ndarray, rbuf: np.ndarray,
                ist: np.ndarray) -> int:
    """Frenet start state into start (N_FRENET,) (SPEC §3 start-state continuity); returns a status code.

    meas (6,) [x, y, theta, v, a, yaw_rate]; prev_fren (n_steps, 6) [s, s_d, s_dd, d, d', d''] and
    prev_xyv (n_steps, 3) [x, y, v] of the previous chosen trajectory, valid when prev_ok; elapsed_steps the
    time since its start in steps. The previous trajectory at that time is used when it is within
    P_CONT_POS of the measured position and P_CONT_VEL of the measured speed; otherwise the measured state is
    converted (Apollo cartesian_to_frenet) and ist[I_REPLANNED] = 1.
    """
    n_steps = prev_fren.shape[0]
    x = meas[0]
    y = meas[1]
    ist[I_REPLANNED] = 1
    used_prev = False
    if prev_ok and elapsed_steps >= 0.0 and elapsed_steps <= n_steps - 1:
        k0 = int(elapsed_steps)
        if k0 > n_steps - 2:
            k0 = n_steps - 2
        w = elapsed_steps - k0
        px = prev_xyv[k0, 0] + w * (prev_xyv[k0 + 1, 0] - prev_xyv[k0, 0])
        py = prev_xyv[k0, 1] + w * (prev_xyv[k0 + 1, 1] - prev_xyv[k0, 1])
        pv = prev_xyv[k0, 2] + w * (prev_xyv[k0 + 1, 2] - prev_xyv[k0, 2])
        if math.hypot(px - x, py - y) <= prm[P_CONT_POS] and abs(pv - meas[3]) <= prm[P_CONT_VEL]:
            for f in range(6):
                start[f] = prev_fren[k0, f] + w * (prev_fren[k0 + 1, f] - prev_fren[k0, f])
            used_prev = True
            ist[I_REPLANNED] = 0
    if not used_prev:
        project_point(ref, ds, x, y, rbuf)
        s = rbuf[0]
        ref_lookup(ref, ds, s, rbuf)
        v = meas[3]
        kappa = meas[5] / v if abs(v) > 0.1 else 0.0
        cartesian_to_frenet(s, rbuf[R_X], rbuf[R_Y], rbuf[R_THETA], rbuf[R_KAPPA], rbuf[R_DKAPPA],
                            x, y, meas[2], kappa, v, meas[4], start)
    if start[FS_S_D] < 0.0:
        start[FS_S_D] = 0.0
    s_end = (ref.shape[1] - 1) * ds
    off = prm[P_OFF_PATH]
    if not (abs(start[FS_D]) <= off and start[FS_S] >= -off and start[FS_S] <= s_end + off):
        return STATUS_OFF_PATH
    for f in range(6):
        if not math.isfinite(start[f]):
            return STATUS_OFF_PATH
    return STATUS_OK


@njit(**JIT)
def complexity(ref: np.ndarray, ds: float, s0: float, ex: float, ey: float, obs_state: np.ndarray,
               obs_valid: np.ndarray, n_obs: int, prm: np.ndarray) -> float:
    """Local complexity c in [0, 1] (SPEC §3): max of obstacle density within P_CPLX_RADIUS (count / norm)
    and max |kappa| on the path ahead over P_CPLX_LOOKAHEAD (/ norm), each clipped to 1."""
    r2 = prm[P_CPLX_RADIUS] * prm[P_CPLX_RADIUS]
    count = 0
    for j in range(n_obs):
        if obs_valid[j, 0] != 0:
            dx = obs_state[j, 0, O_X] - ex
            dy = obs_state[j, 0, O_Y] - ey
            if dx * dx + dy * dy <= r2:
                count += 1
    c_obs = count / prm[P_CPLX_OBS_NORM]
    n = ref.shape[1]
    i0 = int(max(s0, 0.0) / ds)
    i1 = int((max(s0, 0.0) + prm[P_CPLX_LOOKAHEAD]) / ds) + 1
    kmax = 0.0
    for i in range(min(i0, n - 1), min(i1, n - 1) + 1):
        a = abs(ref[R_KAPPA, i])
        if a > kmax:
            kmax = a
    c_kappa = kmax / prm[P_CPLX_KAPPA_NORM]
    c = c_obs if c_obs > c_kappa else c_kappa
    if c > 1.0:
        c = 1.0
    return c


@njit(**JIT)
def build_profiles(ref: np.ndarray, ds: float, start: np.ndarray, prm: np.ndarray, lon: np.ndarray,
                   lon_info: np.ndarray, vbuf: np.ndarray, rbuf: np.ndarray, n_steps: int) -> int:
    """All longitudinal profiles of the grid (n_T x (n_v [+ 1 stop])); returns their number."""
    n_t = int(prm[P_N_T])
    n_v = int(prm[P_N_V])
    horizon = prm[P_HORIZON]
    t_min = prm[P_T_MIN]
    stop_s = prm[P_STOP_S]
    has_stop = stop_s == stop_s and stop_s > start[FS_S] + 0.05
    n = 0
    for a in range(n_t):
        T = horizon if n_t == 1 else t_min + a * (horizon - t_min) / (n_t - 1)
        speed_grid(start[FS_S_D], prm[P_A_MAX], prm[P_V_MAX], T, n_v, prm[P_V_DESIRED], vbuf)
        for b in range(n_v):
            generate_lon(lon, lon_info, n, KIND_VELOCITY, T, vbuf[b], 0.0, start, ref, ds, prm[P_DT], n_steps,
                         prm[P_K_J], prm[P_K_T], prm[P_K_V], prm[P_V_DESIRED], rbuf)
            n += 1
        if has_stop:
            generate_lon(lon, lon_info, n, KIND_STOP, T, 0.0, stop_s, start, ref, ds, prm[P_DT], n_steps,
                         prm[P_K_J], prm[P_K_T], prm[P_K_V], prm[P_V_DESIRED], rbuf)
            n += 1
    return n


@njit(**JIT)
def prepare(ref: np.ndarray, ds: float, meas: np.ndarray, prev_fren: np.ndarray, prev_xyv: np.ndarray,
            prev_ok: bool, elapsed_steps: float, obs_state: np.ndarray, obs_valid: np.ndarray, n_obs: int,
            prm: np.ndarray, start: np.ndarray, lon: np.ndarray, lon_info: np.ndarray, vbuf: np.ndarray,
            rbuf: np.ndarray, ist: np.ndarray, acc: np.ndarray) -> int:
    """Start state, complexity -> alpha_p, longitudinal profiles. Resets the counters. Returns a status."""
    for f in range(ist.shape[0]):
        ist[f] = 0
    for f in range(acc.shape[0]):
        acc[f] = 0.0
    ist[I_BEST] = -1
    ist[I_BEST_ROW] = -1
    acc[A_BEST_J2] = np.inf
    acc[A_BEST_J1] = np.inf
    n_steps = lon.shape[1]
    status = start_state(ref, ds, meas, prev_fren, prev_xyv, prev_ok, elapsed_steps, prm, start, rbuf, ist)
    if status != STATUS_OK:
        return status
    c = complexity(ref, ds, start[FS_S], meas[0], meas[1], obs_state, obs_valid, n_obs, prm)
    acc[A_COMPLEXITY] = c
    acc[A_ALPHA] = prm[P_ALPHA_MAX] - prm[P_ALPHA_SLOPE] * c
    ist[I_N_LON] = build_profiles(ref, ds, start, prm, lon, lon_info, vbuf, rbuf, n_steps)
    return STATUS_OK


@njit(**JIT)
def _d_grid(ref: np.ndarray, ds: float, lon_info: np.ndarray, l: int, prm: np.ndarray, alpha: float,
            rbuf: np.ndarray, dbuf: np.ndarray) -> None:
    """End offsets of profile l around the corridor centre at s(T), clipped to the shrunk corridor."""
    ref_lookup(ref, ds, lon_info[l, LI_S_END], rbuf)
    hw = prm[P_HALF_WIDTH]
    lo = rbuf[R_D_RIGHT] + hw
    hi = rbuf[R_D_LEFT] - hw
    end_offsets(0.5 * (lo + hi), alpha * prm[P_DELTA0], int(prm[P_N_D]), lo, hi, dbuf)


@njit(**JIT)
def _heap_sift_down(order: np.ndarray, key: np.ndarray, n: int, pos: int) -> None:
    """Min-heap on key[order[.], CI_J1] (ties: smaller index first)."""
    item = order[pos]
    kv = key[item, CI_J1]
    while True:
        child = 2 * pos + 1
        if child >= n:
            break
        right = child + 1
        if right < n:
            cl = order[child]
            cr = order[right]
            if key[cr, CI_J1] < key[cl, CI_J1] or (key[cr, CI_J1] == key[cl, CI_J1] and cr < cl):
                child = right
        ch = order[child]
        if key[ch, CI_J1] < kv or (key[ch, CI_J1] == kv and ch < item):
            order[pos] = ch
            pos = child
        else:
            break
    order[pos] = item


@njit(inline="always", **JIT)
def _better(j2: float, j1: float, i: int, acc: np.ndarray, ist: np.ndarray) -> bool:
    if j2 < acc[A_BEST_J2]:
        return True
    if j2 == acc[A_BEST_J2]:
        if j1 < acc[A_BEST_J1]:
            return True
        if j1 == acc[A_BEST_J1] and i < ist[I_BEST]:
            return True
    return False


@njit(inline="always", **JIT)
def _stage2_visit(cand: np.ndarray, row: int, i: int, cand_info: np.ndarray, n_steps: int, prm: np.ndarray,
                  obs_state: np.ndarray, obs_cov: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray,
                  obs_bound: np.ndarray, n_obs: int, circle_offsets: np.ndarray, weights: np.ndarray,
                  dcmm_params: np.ndarray, phi: np.ndarray, ist: np.ndarray, acc: np.ndarray) -> bool:
    """Collision check then stage-2 terms of candidate i (in cand[row]); True when it is the new best."""
    ist[I_N_EVAL] += 1
    if candidate_collides(cand, row, n_steps, obs_state, obs_geom, obs_valid, obs_bound, n_obs, circle_offsets,
                          prm[P_RADIUS], prm[P_REACH]):
        cand_info[i, CI_FLAG] = FLAG_COLLISION
        return False
    stage2_terms(cand, row, n_steps, prm[P_DT], prm[P_HORIZON], prm[P_V_DESIRED], obs_state, obs_cov, obs_geom,
                 obs_valid, n_obs, circle_offsets, prm[P_RADIUS], weights, dcmm_params, phi)
    j2 = 0.0
    for f in range(N_PHI):
        if weights[f] != 0.0:
            j2 += weights[f] * phi[f]
    if not math.isfinite(j2):
        cand_info[i, CI_FLAG] = FLAG_COLLISION
        return False
    cand_info[i, CI_FLAG] = FLAG_EVALUATED
    cand_info[i, CI_J2] = j2
    ist[I_N_FREE] += 1
    acc[A_SUM_J2] += j2
    acc[A_SUM_J2SQ] += j2 * j2
    j1 = cand_info[i, CI_J1]
    if _better(j2, j1, i, acc, ist):
        acc[A_BEST_J2] = j2
        acc[A_BEST_J1] = j1
        acc[A_BEST_S_MTO] = cand_info[i, CI_S_MTO]
        for f in range(N_PHI):
            acc[A_PHI + f] = phi[f]
        ist[I_BEST] = i
        ist[I_BEST_ROW] = row
        return True
    return False


@njit(inline="always", **JIT)
def _rank(cand: np.ndarray, row: int, i: int, l: int, d_end: float, lat_jerk: float, lon_info: np.ndarray,
          cand_info: np.ndarray, n_steps: int, prm: np.ndarray, obs_state: np.ndarray, obs_cov: np.ndarray,
          obs_geom: np.ndarray, obs_valid: np.ndarray, n_obs: int, mto_params: np.ndarray) -> None:
    """Stage 1 (SPEC §7): J1 = J_d + k_s J_s + w_mto S_mto with the exact jerk integrals."""
    s_mto = 0.0
    if prm[P_USE_MTO] != 0.0:
        s_mto = mto_cost(cand, row, n_steps, prm[P_DT], obs_state, obs_cov, obs_geom, obs_valid, n_obs,
                         mto_params)
    T = lon_info[l, LI_T]
    j_d = prm[P_K_J] * lat_jerk + prm[P_K_T] * T + prm[P_K_D] * d_end * d_end
    cand_info[i, CI_J1] = j_d + prm[P_K_S] * lon_info[l, LI_J_S] + prm[P_W_MTO] * s_mto
    cand_info[i, CI_S_MTO] = s_mto


@njit(**JIT)
def fused_cycle(ref: np.ndarray, ds: float, start: np.ndarray, prm: np.ndarray, limits: np.ndarray,
                lon: np.ndarray, lon_info: np.ndarray, cand: np.ndarray, cand_info: np.ndarray,
                obs_state: np.ndarray, obs_cov: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray,
                obs_bound: np.ndarray, n_obs: int, circle_offsets: np.ndarray, weights: np.ndarray,
                mto_params: np.ndarray, dcmm_params: np.ndarray, dbuf: np.ndarray, rbuf: np.ndarray,
                phi: np.ndarray, ist: np.ndarray, acc: np.ndarray) -> None:
    """Every candidate generated, ranked and evaluated in one pass (no deadline); rows 0 and 1 of cand."""
    n_steps = cand.shape[2]
    n_d = int(prm[P_N_D])
    dt = prm[P_DT]
    work = 0
    i = 0
    for l in range(ist[I_N_LON]):
        _d_grid(ref, ds, lon_info, l, prm, acc[A_ALPHA], rbuf, dbuf)
        arc = lon_info[l, LI_ARC]
        for j in range(n_d):
            d_end = dbuf[j]
            cand_info[i, CI_LON] = l
            cand_info[i, CI_D_END] = d_end
            cand_info[i, CI_J2] = np.nan
            if j > 0 and d_end == dbuf[j - 1]:
                cand_info[i, CI_FLAG] = FLAG_DUPLICATE
                i += 1
                continue
            ist[I_N_CAND] += 1
            code, lat_jerk = generate_candidate(cand, work, lon, l, arc, d_end, start, dt, n_steps, limits, True)
            if code != 0:
                cand_info[i, CI_FLAG] = FLAG_INFEASIBLE
                i += 1
                continue
            ist[I_N_FEAS] += 1
            cand_info[i, CI_FLAG] = FLAG_FEASIBLE
            _rank(cand, work, i, l, d_end, lat_jerk, lon_info, cand_info, n_steps, prm, obs_state, obs_cov,
                  obs_geom, obs_valid, n_obs, mto_params)
            if _stage2_visit(cand, work, i, cand_info, n_steps, prm, obs_state, obs_cov, obs_geom, obs_valid,
                             obs_bound, n_obs, circle_offsets, weights, dcmm_params, phi, ist, acc):
                work = 1 - work
            i += 1
    ist[I_N_TOTAL] = i


@njit(**JIT)
def stage1_all(ref: np.ndarray, ds: float, start: np.ndarray, prm: np.ndarray, limits: np.ndarray,
               lon: np.ndarray, lon_info: np.ndarray, cand: np.ndarray, cand_info: np.ndarray, order: np.ndarray,
               obs_state: np.ndarray, obs_cov: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray,
               n_obs: int, mto_params: np.ndarray, dbuf: np.ndarray, rbuf: np.ndarray, ist: np.ndarray,
               acc: np.ndarray, check: bool) -> None:
    """Anytime schedule, part 1: every candidate into its row, feasibility, J1, and the J1 min-heap.

    check=False generates the whole cluster without feasibility checks (every candidate counts as feasible;
    for inspection). Note: this kernel deliberately does not take exactly 20 arguments: numba 0.68's
    dispatcher leaks two small objects per call of a 20-argument function.
    """
    n_steps = cand.shape[2]
    n_d = int(prm[P_N_D])
    dt = prm[P_DT]
    i = 0
    n_heap = 0
    for l in range(ist[I_N_LON]):
        _d_grid(ref, ds, lon_info, l, prm, acc[A_ALPHA], rbuf, dbuf)
        arc = lon_info[l, LI_ARC]
        for j in range(n_d):
            d_end = dbuf[j]
            cand_info[i, CI_LON] = l
            cand_info[i, CI_D_END] = d_end
            cand_info[i, CI_J2] = np.nan
            if j > 0 and d_end == dbuf[j - 1]:
                cand_info[i, CI_FLAG] = FLAG_DUPLICATE
                i += 1
                continue
            ist[I_N_CAND] += 1
            code, lat_jerk = generate_candidate(cand, i, lon, l, arc, d_end, start, dt, n_steps, limits, check)
            if code != 0:
                cand_info[i, CI_FLAG] = FLAG_INFEASIBLE
                i += 1
                continue
            ist[I_N_FEAS] += 1
            cand_info[i, CI_FLAG] = FLAG_FEASIBLE
            _rank(cand, i, i, l, d_end, lat_jerk, lon_info, cand_info, n_steps, prm, obs_state, obs_cov,
                  obs_geom, obs_valid, n_obs, mto_params)
            order[n_heap] = i
            n_heap += 1
            i += 1
    ist[I_N_TOTAL] = i
    for pos in range(n_heap // 2 - 1, -1, -1):
        _heap_sift_down(order, cand_info, n_heap, pos)
    ist[I_HEAP_N] = n_heap


@njit(**JIT)
def stage2_chunk(max_visits: int, cand: np.ndarray, cand_info: np.ndarray, order: np.ndarray, prm: np.ndarray,
                 obs_state: np.ndarray, obs_cov: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray,
                 obs_bound: np.ndarray, n_obs: int, circle_offsets: np.ndarray, weights: np.ndarray,
                 dcmm_params: np.ndarray, phi: np.ndarray, ist: np.ndarray, acc: np.ndarray) -> int:
    """Anytime schedule, part 2: visit up to max_visits candidates in J1 order; returns how many are left."""
    n_steps = cand.shape[2]
    for _ in range(max_visits):
        n_heap = ist[I_HEAP_N]
        if n_heap == 0:
            break
        i = order[0]
        n_heap -= 1
        order[0] = order[n_heap]
        ist[I_HEAP_N] = n_heap
        if n_heap > 1:
            _heap_sift_down(order, cand_info, n_heap, 0)
        _stage2_visit(cand, i, i, cand_info, n_steps, prm, obs_state, obs_cov, obs_geom, obs_valid, obs_bound,
                      n_obs, circle_offsets, weights, dcmm_params, phi, ist, acc)
    return ist[I_HEAP_N]


@njit(**JIT)
def brake_lon(lon: np.ndarray, lon_info: np.ndarray, l: int, start: np.ndarray, ref: np.ndarray, ds: float,
              dt: float, decel: float, rbuf: np.ndarray) -> None:
    """Emergency longitudinal profile (SPEC §7): constant deceleration ``decel`` to a stop, then standing."""
    n_steps = lon.shape[1]
    s0 = start[FS_S]
    v0 = start[FS_S_D]
    t_stop = v0 / decel
    for k in range(n_steps):
        t = k * dt
        if t < t_stop:
            s = s0 + v0 * t - 0.5 * decel * t * t
            sd = v0 - decel * t
            sdd = -decel
        else:
            s = s0 + 0.5 * v0 * t_stop
            sd = 0.0
            sdd = 0.0
        lon[l, k, L_S] = s
        lon[l, k, L_S_D] = sd
        lon[l, k, L_S_DD] = sdd
        lon[l, k, L_S_DDD] = 0.0
        store_frame(lon, l, k, ref, ds, s)
    lon_info[l, LI_T] = min(max(t_stop, dt), (n_steps - 1) * dt)
    lon_info[l, LI_ARC] = 0.0
    lon_info[l, LI_J_S] = 0.0
    lon_info[l, LI_S_END] = lon[l, n_steps - 1, L_S]


@njit(**JIT)
def finalize(ref: np.ndarray, ds: float, start: np.ndarray, prm: np.ndarray, limits: np.ndarray,
             lon: np.ndarray, lon_info: np.ndarray, cand: np.ndarray, emergency_row: int,
             obs_state: np.ndarray, obs_cov: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray,
             obs_type: np.ndarray, n_obs: int, circle_offsets: np.ndarray, weights: np.ndarray,
             dcmm_params: np.ndarray, risk_params: np.ndarray, rbuf: np.ndarray, phi: np.ndarray,
             ist: np.ndarray, acc: np.ndarray, traj: np.ndarray, fren: np.ndarray, prev_fren: np.ndarray,
             prev_xyv: np.ndarray, out_scalars: np.ndarray) -> bool:
    """Fill the outputs from the best candidate, or (none) from the emergency braking trajectory.

    traj (n_steps, 8) [t, x, y, theta, v, a, kappa, yaw_rate]; fren (n_steps, 6) [s, s_d, s_dd, d, d_d, d_dd];
    prev_fren / prev_xyv: the continuity record (start_state). out_scalars (8,) = [j1, j2, s_mto, ego_risk,
    obstacle_risk, min_clearance, max_abs_jerk, emergency (0/1)]. Returns False if the output is not finite.
    """
    n_steps = cand.shape[2]
    dt = prm[P_DT]
    row = ist[I_BEST_ROW]
    emergency = row < 0
    if emergency:
        row = emergency_row
        l = lon.shape[0] - 1
        brake_lon(lon, lon_info, l, start, ref, ds, dt, prm[P_BRAKE_DECEL], rbuf)
        generate_candidate(cand, row, lon, l, 0.0, start[FS_D], start, dt, n_steps, limits, False)
        stage2_terms(cand, row, n_steps, dt, prm[P_HORIZON], prm[P_V_DESIRED], obs_state, obs_cov, obs_geom,
                     obs_valid, n_obs, circle_offsets, prm[P_RADIUS], weights, dcmm_params, phi)
        j2 = 0.0
        for f in range(N_PHI):
            acc[A_PHI + f] = phi[f]
            if weights[f] != 0.0:
                j2 += weights[f] * phi[f]
        out_scalars[0] = np.nan
        out_scalars[1] = j2
        out_scalars[2] = np.nan
    else:
        out_scalars[0] = acc[A_BEST_J1]
        out_scalars[1] = acc[A_BEST_J2]
        out_scalars[2] = acc[A_BEST_S_MTO]
    trajectory_risk(cand, row, n_steps, obs_state, obs_cov, obs_geom, obs_valid, obs_type, n_obs, circle_offsets,
                    prm[P_RADIUS], risk_params, rbuf)
    out_scalars[3] = rbuf[0]
    out_scalars[4] = rbuf[1]
    out_scalars[5] = candidate_min_clearance(cand, row, n_steps, obs_state, obs_geom, obs_valid, n_obs,
                                             circle_offsets, prm[P_RADIUS])
    max_jerk = 0.0
    finite = True
    for k in range(n_steps):
        traj[k, 0] = k * dt
        traj[k, 1] = cand[row, F_X, k]
        traj[k, 2] = cand[row, F_Y, k]
        traj[k, 3] = cand[row, F_THETA, k]
        traj[k, 4] = cand[row, F_V, k]
        traj[k, 5] = cand[row, F_A, k]
        traj[k, 6] = cand[row, F_KAPPA, k]
        traj[k, 7] = cand[row, F_YAW_RATE, k]
        fren[k, 0] = cand[row, F_S, k]
        fren[k, 1] = cand[row, F_S_D, k]
        fren[k, 2] = cand[row, F_S_DD, k]
        fren[k, 3] = cand[row, F_D, k]
        fren[k, 4] = cand[row, F_D_D, k]
        fren[k, 5] = cand[row, F_D_DD, k]
        prev_fren[k, 0] = cand[row, F_S, k]
        prev_fren[k, 1] = cand[row, F_S_D, k]
        prev_fren[k, 2] = cand[row, F_S_DD, k]
        prev_fren[k, 3] = cand[row, F_D, k]
        prev_fren[k, 4] = cand[row, F_D_P, k]
        prev_fren[k, 5] = cand[row, F_D_PP, k]
        prev_xyv[k, 0] = cand[row, F_X, k]
        prev_xyv[k, 1] = cand[row, F_Y, k]
        prev_xyv[k, 2] = cand[row, F_V, k]
        jk = abs(cand[row, F_JERK, k])
        if jk > max_jerk:
            max_jerk = jk
        for f in range(8):
            if not math.isfinite(traj[k, f]):
                finite = False
    out_scalars[6] = max_jerk
    out_scalars[7] = 1.0 if emergency else 0.0
    return finite


__all__ = ["prepare", "fused_cycle", "stage1_all", "stage2_chunk", "finalize", "load_obstacles", "start_state",
           "complexity", "build_profiles", "brake_lon", "N_PRM", "N_CI", "N_IST", "N_ACC"]
