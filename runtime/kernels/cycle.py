"""One planning cycle (SPEC §3, §5, §7): start state, cluster, feasibility, stage 1, stage 2, result.

Two schedules give the same choice (argmin J2 over feasible, collision-free candidates; ties: smaller J1,
then smaller index):
- ``fused_cycle`` (no deadline): each candidate is generated, checked and evaluated (collision, stage-2 terms)
  in one pass while its states are in L1, and ranked (J1) only when it is collision-free (``_visit_then_rank``:
  J1 only breaks ties of J2 there); only two candidate rows are used (the one being
  written and the best so far, swapped by index), so 10,000 candidates never leave the cache.
- anytime (a deadline): ``stage1_profiles`` writes the candidates of a chunk of profiles into their own rows,
  ``heap_build`` makes a min-heap of the feasible ones by J1; ``stage2_chunk`` pops up to ``max_visits`` in J1
  order and evaluates them; Python checks the clock between the chunks of both stages (cache=True kernels
  cannot read a clock), so the budget bounds the whole plan (planner.py).
``finalize`` fills the outputs from the best candidate, or from the emergency braking trajectory (jerk-limited
from the current acceleration, ``brake_lon``). The set-up
(start state, complexity, profiles) is ``prepare.prepare``; the index constants live in ``cycle_state``.

Arrays (all preallocated by the Planner): cand (n_rows, N_FIELDS, n_steps); lon (n_lon_cap, n_steps, N_LON);
lon_info (n_lon_cap, N_LON_INFO); cand_info (n_cap, N_CI); order int64 (n_cap,) the heap; ist int64 (N_IST,)
and acc float64 (N_ACC,) the cycle's counters; prm float64 (N_PRM,) the parameters; limits (N_LIMITS,).
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.kernels._jit import JIT, JIT_NO_NRT, njit
from mhhtof.runtime.kernels.candidates import (L_S, L_S_D, L_S_DD, L_S_DDD, L_T_END, LI_ARC, LI_J_S, LI_S_END, LI_T,
                                               generate_candidate, generate_candidate_fields,
                                               store_frame)
from mhhtof.runtime.kernels.collision import candidate_min_clearance
from mhhtof.runtime.kernels.cost_dcmm import collide_stage2_cached, stage2_terms_cached
from mhhtof.runtime.kernels.cost_mto import mto_cost_cs
from mhhtof.runtime.kernels.cycle_state import *  # noqa: F401,F403  (re-exported: P_*, CI_*, FLAG_*, I_*, A_*)
from mhhtof.runtime.kernels.cycle_state import (
    A_ALPHA, A_BEST_J1, A_BEST_J2, A_BEST_S_MTO, A_PHI, A_SUM_J2, A_SUM_J2SQ, CI_D_END, CI_FLAG, CI_J1, CI_J2,
    CI_LON, CI_S_MTO, FLAG_COLLISION, FLAG_DUPLICATE, FLAG_EVALUATED, FLAG_FEASIBLE, FLAG_INFEASIBLE, I_BEST,
    I_BEST_ROW, I_HEAP_N, I_N_CAND, I_N_EVAL, I_N_FEAS, I_N_FREE, I_N_LON, I_N_TOTAL, P_BRAKE_DECEL, P_DELTA0,
    P_DT, P_HALF_WIDTH, P_HORIZON, P_J_MAX, P_K_D, P_K_J, P_K_S, P_K_T, P_LAT_TIME, P_N_D, P_RADIUS,
    P_USE_MTO, P_V_DESIRED, P_W_MTO,
)
from mhhtof.runtime.kernels.frenet import ref_lookup
from mhhtof.runtime.kernels.layout import (F_A, F_D, F_D_D, F_D_DD, F_D_P, F_D_PP, F_JERK, F_KAPPA, F_S, F_S_D,
                                           F_S_DD, F_THETA, F_V, F_X, F_Y, F_YAW_RATE, FS_D, FS_D_P, FS_S, FS_S_D,
                                           FS_S_DD, N_PHI,
                                           R_D_LEFT, R_D_RIGHT)
from mhhtof.runtime.kernels.polynomials import MIN_LATERAL_ARC_M, end_offsets
from mhhtof.runtime.kernels.risk import trajectory_risk

# Helpers called once per candidate are inlined at the Numba IR level (inline="always"): a call passes every
# array as an exploded struct, and with ~15 array arguments that costs ~100 ns, more than their work.


@njit(**JIT)
def _d_grid(ref: np.ndarray, ds: float, lon_info: np.ndarray, l: int, prm: np.ndarray, alpha: float,
            d0: float, rbuf: np.ndarray, dbuf: np.ndarray) -> None:
    """End offsets of profile l around the corridor centre at s(T), clipped to the shrunk corridor.

    A profile that travels less than MIN_LATERAL_ARC_M keeps d = d0 (SPEC §3): all its offsets are d0, so
    it yields one candidate (the others are duplicates) whose end offset is the real one.
    """
    n_d = int(prm[P_N_D])
    if lon_info[l, LI_ARC] < MIN_LATERAL_ARC_M and prm[P_LAT_TIME] == 0.0:   # (d(t) mode: the full grid)
        for j in range(n_d):
            dbuf[j] = d0
        return
    ref_lookup(ref, ds, lon_info[l, LI_S_END], rbuf)
    hw = prm[P_HALF_WIDTH]
    lo = rbuf[R_D_RIGHT] + hw
    hi = rbuf[R_D_LEFT] - hw
    end_offsets(0.5 * (lo + hi), alpha * prm[P_DELTA0], n_d, lo, hi, dbuf)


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
                  obs_state: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray,
                  obs_cache: np.ndarray, obs_lanes: np.ndarray, s2: np.ndarray, n_obs: int,
                  circle_offsets: np.ndarray, weights: np.ndarray, dcmm_params: np.ndarray, phi: np.ndarray,
                  ist: np.ndarray, acc: np.ndarray) -> bool:
    """Collision check and stage-2 terms of candidate i (in cand[row]) in one evaluation
    (cost_dcmm.collide_stage2_cached); True when it is the new best."""
    if _visit_collides(cand, row, i, cand_info, n_steps, prm, obs_state, obs_geom, obs_valid, obs_cache, obs_lanes,
                       s2, n_obs, circle_offsets, weights, dcmm_params, phi, ist):
        return False
    return _record_free(row, i, cand_info, weights, phi, ist, acc)


@njit(inline="always", **JIT)
def _visit_collides(cand: np.ndarray, row: int, i: int, cand_info: np.ndarray, n_steps: int, prm: np.ndarray,
                    obs_state: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray, obs_cache: np.ndarray,
                    obs_lanes: np.ndarray, s2: np.ndarray, n_obs: int, circle_offsets: np.ndarray,
                    weights: np.ndarray, dcmm_params: np.ndarray, phi: np.ndarray, ist: np.ndarray) -> bool:
    """One stage-2 visit of candidate i (counted in ist[I_N_EVAL]): the collision test and, when it is clear, the
    stage-2 terms into phi (cost_dcmm.collide_stage2_cached); True, and the slot flagged FLAG_COLLISION, at a
    contact."""
    ist[I_N_EVAL] += 1
    if collide_stage2_cached(cand, row, n_steps, prm[P_DT], prm[P_HORIZON], prm[P_V_DESIRED], obs_state,
                             obs_cache, obs_lanes, obs_geom, obs_valid, n_obs, circle_offsets, prm[P_RADIUS],
                             weights, dcmm_params, phi, s2):
        cand_info[i, CI_FLAG] = FLAG_COLLISION
        return True
    return False


@njit(inline="always", **JIT)
def _record_free(row: int, i: int, cand_info: np.ndarray, weights: np.ndarray, phi: np.ndarray, ist: np.ndarray,
                 acc: np.ndarray) -> bool:
    """Book a collision-free candidate i (in cand[row]) with its stage-2 terms phi: J2, the counters and the
    best so far; True when it is the new best (a non-finite J2 counts as a collision)."""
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
        s_mto = mto_cost_cs(cand, row, n_steps, prm[P_DT], obs_state, obs_cov, obs_geom, obs_valid, n_obs,
                            mto_params)
    T = lon_info[l, LI_T]
    j_d = prm[P_K_J] * lat_jerk + prm[P_K_T] * T + prm[P_K_D] * d_end * d_end
    cand_info[i, CI_J1] = j_d + prm[P_K_S] * lon_info[l, LI_J_S] + prm[P_W_MTO] * s_mto
    cand_info[i, CI_S_MTO] = s_mto


@njit(inline="always", **JIT)
def _generate_feasible(cand: np.ndarray, row: int, l: int, j: int, dbuf: np.ndarray, arc: float, lon: np.ndarray,
                       lon_info: np.ndarray, cand_info: np.ndarray, start: np.ndarray, dt: float, n_steps: int,
                       limits: np.ndarray, all_fields: bool, prm: np.ndarray, ist: np.ndarray) -> tuple[bool, float]:
    """Candidate slot i = l * n_d + j (profile l, end offset dbuf[j]) into cand[row]: its cand_info entries, the
    duplicate test, generation with the feasibility checks; (feasible, the lateral jerk integral for ``_rank``).
    The one per-candidate front end of every schedule; ``_generate_ranked`` adds stage 1."""
    i = l * int(prm[P_N_D]) + j
    d_end = dbuf[j]
    cand_info[i, CI_LON] = l
    cand_info[i, CI_D_END] = d_end
    cand_info[i, CI_J2] = np.nan
    if j > 0 and d_end == dbuf[j - 1]:
        cand_info[i, CI_FLAG] = FLAG_DUPLICATE
        return False, 0.0
    ist[I_N_CAND] += 1
    code, lat_jerk = generate_candidate_fields(cand, row, lon, l, arc, d_end, start, dt, n_steps, limits, True,
                                               all_fields)
    if code != 0:
        cand_info[i, CI_FLAG] = FLAG_INFEASIBLE
        return False, 0.0
    ist[I_N_FEAS] += 1
    cand_info[i, CI_FLAG] = FLAG_FEASIBLE
    return True, lat_jerk


@njit(inline="always", **JIT)
def _generate_ranked(cand: np.ndarray, row: int, l: int, j: int, dbuf: np.ndarray, arc: float, lon: np.ndarray,
                     lon_info: np.ndarray, cand_info: np.ndarray, start: np.ndarray, dt: float, n_steps: int,
                     limits: np.ndarray, all_fields: bool, prm: np.ndarray, obs_state: np.ndarray,
                     obs_cov: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray, n_obs: int,
                     mto_params: np.ndarray, ist: np.ndarray) -> bool:
    """``_generate_feasible`` and stage 1 (J1) of a feasible candidate; True when it is feasible (the anytime
    stage 1, which orders stage 2 by J1, needs every candidate's J1)."""
    ok, lat_jerk = _generate_feasible(cand, row, l, j, dbuf, arc, lon, lon_info, cand_info, start, dt, n_steps,
                                      limits, all_fields, prm, ist)
    if ok:
        _rank(cand, row, l * int(prm[P_N_D]) + j, l, dbuf[j], lat_jerk, lon_info, cand_info, n_steps, prm,
              obs_state, obs_cov, obs_geom, obs_valid, n_obs, mto_params)
    return ok


@njit(inline="always", **JIT)
def _visit_then_rank(cand: np.ndarray, row: int, i: int, l: int, d_end: float, lat_jerk: float,
                     lon_info: np.ndarray, cand_info: np.ndarray, n_steps: int, prm: np.ndarray,
                     obs_state: np.ndarray, obs_cov: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray,
                     obs_cache: np.ndarray, obs_lanes: np.ndarray, s2: np.ndarray, n_obs: int,
                     circle_offsets: np.ndarray, weights: np.ndarray, mto_params: np.ndarray,
                     dcmm_params: np.ndarray, phi: np.ndarray, ist: np.ndarray, acc: np.ndarray) -> tuple[bool, bool]:
    """``_stage2_visit`` of a generated, feasible candidate i that stage 1 has not ranked yet, for the schedules
    that visit each candidate right after generating it (fused, emergency): the collision test first, stage 1
    (J1, with its MTO cost) only for a collision-free one, whose J1 breaks a tie of J2. A colliding candidate's
    J1 is never read by the fused choice; the emergency pass ranks it itself when it needs it. The choice is
    the same as ranking every candidate first. Returns (new best, ranked); an unranked one's J1 is NaN."""
    if _visit_collides(cand, row, i, cand_info, n_steps, prm, obs_state, obs_geom, obs_valid, obs_cache, obs_lanes,
                       s2, n_obs, circle_offsets, weights, dcmm_params, phi, ist):
        cand_info[i, CI_J1] = np.nan          # not ranked (no stale J1 of an earlier cycle)
        cand_info[i, CI_S_MTO] = np.nan
        return False, False
    _rank(cand, row, i, l, d_end, lat_jerk, lon_info, cand_info, n_steps, prm, obs_state, obs_cov, obs_geom,
          obs_valid, n_obs, mto_params)
    return _record_free(row, i, cand_info, weights, phi, ist, acc), True


@njit(**JIT_NO_NRT)
def fused_cycle(ref: np.ndarray, ds: float, start: np.ndarray, prm: np.ndarray, limits: np.ndarray,
                lon: np.ndarray, lon_info: np.ndarray, cand: np.ndarray, cand_info: np.ndarray,
                obs_state: np.ndarray, obs_cov: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray,
                obs_cache: np.ndarray, obs_lanes: np.ndarray, s2: np.ndarray, n_obs: int,
                circle_offsets: np.ndarray, weights: np.ndarray, mto_params: np.ndarray, dcmm_params: np.ndarray,
                dbuf: np.ndarray, rbuf: np.ndarray, phi: np.ndarray, ist: np.ndarray, acc: np.ndarray) -> None:
    """Every candidate generated and evaluated in one pass (no deadline); rows 0 and 1 of cand. Stage 1's J1
    is computed for the collision-free candidates only (``_visit_then_rank``): the same choice."""
    n_steps = cand.shape[2]
    n_d = int(prm[P_N_D])
    dt = prm[P_DT]
    work = 0
    i = 0
    # without the MTO cost stages 1 and 2 read only candidates.LEAN_FIELDS: lean rows, and the chosen one is
    # regenerated with every field at the end
    all_fields = prm[P_USE_MTO] != 0.0
    for l in range(ist[I_N_LON]):
        _d_grid(ref, ds, lon_info, l, prm, acc[A_ALPHA], start[FS_D], rbuf, dbuf)
        arc = lon_info[l, LI_ARC]
        for j in range(n_d):
            ok, lat_jerk = _generate_feasible(cand, work, l, j, dbuf, arc, lon, lon_info, cand_info, start, dt,
                                              n_steps, limits, all_fields, prm, ist)
            if ok:
                best, _ = _visit_then_rank(cand, work, i, l, dbuf[j], lat_jerk, lon_info, cand_info, n_steps, prm,
                                           obs_state, obs_cov, obs_geom, obs_valid, obs_cache, obs_lanes, s2,
                                           n_obs, circle_offsets, weights, mto_params, dcmm_params, phi, ist, acc)
                if best:
                    work = 1 - work
            i += 1
    ist[I_N_TOTAL] = i
    best = ist[I_BEST]
    if not all_fields and best >= 0:
        l = int(cand_info[best, CI_LON])
        generate_candidate(cand, ist[I_BEST_ROW], lon, l, lon_info[l, LI_ARC], cand_info[best, CI_D_END], start, dt,
                           n_steps, limits, False)


@njit(**JIT_NO_NRT)
def stage1_profiles(profile_order: np.ndarray, q_begin: int, q_end: int, ref: np.ndarray, ds: float,
                    start: np.ndarray, prm: np.ndarray, limits: np.ndarray, lon: np.ndarray, lon_info: np.ndarray,
                    cand: np.ndarray, cand_info: np.ndarray, heap: np.ndarray, obs_state: np.ndarray,
                    obs_cov: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray, n_obs: int,
                    mto_params: np.ndarray, dbuf: np.ndarray, rbuf: np.ndarray, ist: np.ndarray,
                    acc: np.ndarray) -> None:
    """Anytime schedule, part 1, for the profiles profile_order[q_begin:q_end]: every candidate of them into its
    own row (slot l * n_d + j, the fused schedule's numbering, so ties break the same way), feasibility, J1,
    and the feasible ones appended to ``heap`` (a min-heap only after ``heap_build``).

    The Planner calls it in chunks and reads the clock between them, so stage 1 stops when its share of the
    budget is spent; profile_order spreads the profiles (``spread_order``) so that a cut cluster still covers
    every end time and speed. ist[I_N_TOTAL] = the number of slots (n_lon * n_d).
    """
    n_steps = cand.shape[2]
    n_d = int(prm[P_N_D])
    dt = prm[P_DT]
    n_heap = ist[I_HEAP_N]
    for q in range(q_begin, q_end):
        l = profile_order[q]
        _d_grid(ref, ds, lon_info, l, prm, acc[A_ALPHA], start[FS_D], rbuf, dbuf)
        arc = lon_info[l, LI_ARC]
        for j in range(n_d):
            i = l * n_d + j
            if _generate_ranked(cand, i, l, j, dbuf, arc, lon, lon_info, cand_info, start, dt, n_steps, limits,
                                True, prm, obs_state, obs_cov, obs_geom, obs_valid, n_obs, mto_params, ist):
                heap[n_heap] = i
                n_heap += 1
    ist[I_HEAP_N] = n_heap
    ist[I_N_TOTAL] = ist[I_N_LON] * n_d


@njit(**JIT_NO_NRT)
def heap_build(heap: np.ndarray, cand_info: np.ndarray, ist: np.ndarray) -> None:
    """Turn the feasible candidates ``stage1_profiles`` appended into the J1 min-heap (ties: smaller slot)."""
    n_heap = ist[I_HEAP_N]
    for pos in range(n_heap // 2 - 1, -1, -1):
        _heap_sift_down(heap, cand_info, n_heap, pos)


def spread_order(n: int) -> np.ndarray:
    """0 .. n-1 in van der Corput (bit-reversed) order: every prefix is spread over the whole range, so the
    profiles of a stage 1 cut short by the budget still cover every end time and end speed. int64 (n,)."""
    bits = max(1, (max(n, 1) - 1).bit_length())
    out = [r for r in (int(format(i, f"0{bits}b")[::-1], 2) for i in range(1 << bits)) if r < n]
    return np.array(out, dtype=np.int64)


@njit(**JIT_NO_NRT)
def stage2_chunk(max_visits: int, cand: np.ndarray, cand_info: np.ndarray, order: np.ndarray, prm: np.ndarray,
                 obs_state: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray,
                 obs_cache: np.ndarray, obs_lanes: np.ndarray, s2: np.ndarray, n_obs: int,
                 circle_offsets: np.ndarray, weights: np.ndarray, dcmm_params: np.ndarray, phi: np.ndarray,
                 ist: np.ndarray, acc: np.ndarray) -> int:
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
        _stage2_visit(cand, i, i, cand_info, n_steps, prm, obs_state, obs_geom, obs_valid,
                      obs_cache, obs_lanes, s2, n_obs, circle_offsets, weights, dcmm_params, phi, ist, acc)
    return ist[I_HEAP_N]


@njit(**JIT)
def brake_lon(lon: np.ndarray, lon_info: np.ndarray, l: int, start: np.ndarray, ref: np.ndarray, ds: float,
              dt: float, decel: float, j_max: float, rbuf: np.ndarray) -> None:
    """Emergency longitudinal profile (SPEC §7 "comfortable braking"), jerk-limited from the current state.

    From the start acceleration a0 = s_ddot(0) the deceleration ramps at j_max to -decel, is held, and ramps
    back to 0 so that the acceleration reaches 0 as the speed reaches 0 (release when s_dot is about
    a^2 / (2 j_max), the speed lost while ramping a to 0, with the jerk a^2 / (2 s_dot) <= j_max); then the
    ego stands. Integrated exactly per
    piecewise-constant-jerk substep (20 per dt), so every sampled jerk is within j_max. A start speed too low
    for the full ramp gives a triangular profile. lon[l, 0, L_T_END] = the stop time (the d(t) mode's T).
    """
    n_steps = lon.shape[1]
    n_sub = 20
    h = dt / n_sub
    s = start[FS_S]
    v = start[FS_S_D]
    a = start[FS_S_DD]
    if v <= 0.0:
        v = 0.0
        a = 0.0
    t_stop = 0.0
    stopped = v <= 0.0 and a <= 0.0
    releasing = False
    j_rel = j_max
    jerk = 0.0
    for k in range(n_steps):
        if k > 0:
            for _ in range(n_sub):
                if stopped:
                    break
                if releasing:
                    jerk = j_rel
                elif a < 0.0 and v + a * h <= a * a / (2.0 * j_max):
                    # release (checked one substep ahead): the constant jerk a^2 / (2 v) <= j_max brings a and
                    # v to 0 together, latched
                    releasing = True
                    j_rel = min(a * a / (2.0 * v), j_max)
                    jerk = j_rel
                elif a > -decel:
                    jerk = -j_max                     # ramp the deceleration in
                    if a - j_max * h < -decel:
                        jerk = (-decel - a) / h
                else:
                    jerk = 0.0
                v_next = v + a * h + 0.5 * jerk * h * h
                if v_next <= 0.0:
                    # stops within this substep: advance to v = 0 (a quadratic in the substep's time)
                    s += max(v * h * 0.5, 0.0)
                    v = 0.0
                    a = 0.0
                    jerk = 0.0
                    stopped = True
                    t_stop = (k - 1) * dt + (_ + 1) * h
                    break
                s += v * h + 0.5 * a * h * h + jerk * h * h * h / 6.0
                v = v_next
                a += jerk * h
                if jerk > 0.0 and (a >= -1e-9 or v <= 1e-9):     # the release has brought both to 0
                    v = 0.0
                    a = 0.0
                    jerk = 0.0
                    stopped = True
                    t_stop = (k - 1) * dt + (_ + 1) * h
                    break
        lon[l, k, L_S] = s
        lon[l, k, L_S_D] = v
        lon[l, k, L_S_DD] = a
        lon[l, k, L_S_DDD] = 0.0 if stopped else jerk
        store_frame(lon, l, k, ref, ds, s)
    if not stopped:
        t_stop = (n_steps - 1) * dt
    lon[l, 0, L_T_END] = min(max(t_stop, 1.0), (n_steps - 1) * dt)
    lon_info[l, LI_T] = min(max(t_stop, dt), (n_steps - 1) * dt)
    lon_info[l, LI_ARC] = 0.0
    lon_info[l, LI_J_S] = 0.0
    lon_info[l, LI_S_END] = lon[l, n_steps - 1, L_S]


@njit(**JIT)
def finalize(ref: np.ndarray, ds: float, start: np.ndarray, prm: np.ndarray, limits: np.ndarray,
             lon: np.ndarray, lon_info: np.ndarray, cand: np.ndarray, emergency_row: int,
             obs_state: np.ndarray, obs_cov: np.ndarray, obs_cache: np.ndarray, obs_lanes: np.ndarray,
             s2: np.ndarray, obs_geom: np.ndarray,
             obs_valid: np.ndarray, obs_type: np.ndarray, n_obs: int, circle_offsets: np.ndarray,
             weights: np.ndarray, dcmm_params: np.ndarray, risk_params: np.ndarray, rbuf: np.ndarray, phi: np.ndarray,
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
        brake_lon(lon, lon_info, l, start, ref, ds, dt, prm[P_BRAKE_DECEL], prm[P_J_MAX], rbuf)
        d_em = start[FS_D]
        if prm[P_LAT_TIME] != 0.0:   # d(t) mode: start[FS_D_P] = d_dot0; come to rest laterally as well
            d_em += 0.5 * start[FS_D_P] * lon[l, 0, L_T_END]
        generate_candidate(cand, row, lon, l, 0.0, d_em, start, dt, n_steps, limits, False)
        stage2_terms_cached(cand, row, n_steps, dt, prm[P_HORIZON], prm[P_V_DESIRED], obs_state, obs_cache,
                            obs_lanes, obs_geom, obs_valid, n_obs, circle_offsets, prm[P_RADIUS], weights,
                            dcmm_params, phi, s2)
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


__all__ = ["fused_cycle", "stage1_profiles", "heap_build", "spread_order", "stage2_chunk", "finalize", "brake_lon"]
