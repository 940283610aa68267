"""Emergency answers (issue 8): what the planner tries when no comfort candidate is collision-free.

The normal cluster (cycle.py) must satisfy the comfort limits of SPEC §5. When none of its candidates is
feasible and collision-free, the emergency pass rebuilds the cluster within the PHYSICAL limits of the profile
(profiles.py: harder braking and acceleration, sharper turns, higher jerk) and adds one braking profile at
the physical deceleration, whose lateral offset may still change (a swerve while braking). In this order:

1. the J2-minimum of its feasible, collision-free candidates (the same stage-2 choice as the normal cycle;
   a candidate whose covering circles touch an obstacle is re-checked with the exact rectangles,
   ``footprint_free``, so a stop that ends just short of an obstacle counts as collision-free);
   the Planner calls it EMERGENCY_BRAKE when it neither speeds up nor leaves its lateral offset by more than
   ``EVASIVE_OFFSET_M``, else EMERGENCY_EVASIVE;
2. when every one of them touches an obstacle: the least-bad one (LEAST_HARM) - the latest first contact,
   then the lowest harm (SPEC §8: at each step in contact, the ego's and the obstacle's harm probabilities
   from the impact speed of a plastic collision, summed over the obstacles touched; the worst step from the
   first contact on), then the lower J1.
   This is the answer to traffic that closes from behind, or to a contact that nothing within the physical
   limits avoids: the later the contact, the more time the other road user has to react.
   With a personal space around persons (config.person_clearance_m > 0; both profiles keep 0.35 m), "touching"
   a person means coming inside the personal space, which on a sidewalk narrower than a walker's personal-
   space band, or in a crowd, no candidate can avoid. There the latest-contact rule chose to stand or creep
   where the walker's path runs (a standing ego has the lowest impact speed), and a walker who does not yield
   walked into it (6 of 81 generated training scenes). So candidates that keep clear of every obstacle's own
   footprint (``physical_clearance`` > 0: they enter only the personal space) come first, and among them the
   one with the largest smallest clearance over the horizon (``PHYSICAL_TIE_M`` apart; within it the later
   first entry, then the lower J1): step to the edge and let the walker pass, as a person would. Only when
   every candidate makes physical contact does the latest-contact rule above decide, with the first physical
   contact as "the contact" (else a candidate that hit a parked box at 0.4 s outranked one that would enter a
   walker's personal space at 0.3 s).

A walker in the low-speed lateral mode (config.back_step_mps > 0, the pedestrian) has one more profile, tried
last and only while no candidate of the grid or the braking profile is collision-free: walking back, a quartic in s
to the speed -back_step_mps within ``BACK_STEP_T_S`` and on at that speed to the horizon, with every end offset of
the grid (a quintic to a point 1 m behind, replanned every cycle, kept receding and crept back at 0.05 m/s). A
walker who came to a stop at the mouth of a passage, with an obstacle beside it and a person walking out of
the passage towards it, has no forward candidate that keeps clear (the Frenet grid never moves back), so it
stood in the way and was walked into (ZAM_PedNarrowPassage training scenes); stepping back and aside is what a
person would do. The Planner calls a collision-free back-step EMERGENCY_EVASIVE.

Only when not even a physical-limit candidate is feasible does the Planner answer NO_FEASIBLE (the braking
trajectory of ``cycle.brake_lon``).

Cost of the pass: each candidate's collision test runs before its stage-1 cost (J1 with the MTO term,
``cycle._visit_then_rank``), and J1 is computed only where it is read: for a collision-free candidate (a tie of
J2) and, while none is free, for a touching one (a tie of the least-harm rule). The exact rectangle test runs on
the steps where the covering circles touch. Both leave every answer as it was (on the loop benchmark's scene
the pass costs about half of what it did).

The pass runs in three kernels so that a budget can bound it (issue 8): ``emergency_begin`` (the physical grid's
profiles, the braking and the back-step profile), ``emergency_profiles`` for a chunk of positions (the braking
profile first, then the grid in the anytime schedule's spread order, the back-step last; the Planner reads the
clock between chunks, the state between them lives in ``em``), ``emergency_finish`` (the answer);
``emergency_cycle`` runs all three without a deadline. Arrays as cycle.py; ``cand`` needs 3 rows (0/1 working and
best, swapped by index; row 2 spare). ``lon`` must hold the grid's profiles plus two (the braking and the
back-step profile) plus the finalize row, ``cand_info`` their slots. The answer's kind is a ``KIND_*``;
ist[I_BEST], ist[I_BEST_ROW] and acc's best fields point at it as after a normal cycle.
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.kernels._jit import JIT_NO_NRT, njit
from mhhtof.runtime.kernels.candidates import KIND_VELOCITY, LI_ARC, LI_S_END, generate_candidate, generate_lon
from mhhtof.runtime.kernels.cost_dcmm import stage2_terms_cached
from mhhtof.runtime.kernels.cycle import _d_grid, _generate_feasible, _rank, _record_free, _visit_then_rank, brake_lon
from mhhtof.runtime.kernels.cycle_state import (A_ALPHA, A_BEST_J1, A_BEST_J2, A_BEST_S_MTO, A_PHI, A_STOP_S,
                                                CI_D_END, CI_FLAG, CI_J1, CI_LON, CI_S_MTO, FLAG_COLLISION,
                                                I_BEST, I_BEST_ROW,
                                                I_N_CAND, I_N_FEAS, I_N_LON, I_N_TOTAL, P_BRAKE_DECEL,
                                                P_DT, P_HALF_LENGTH, P_HALF_WIDTH, P_HORIZON, P_J_MAX, P_N_D,
                                                P_BACK_STEP, P_K_J, P_K_T, P_K_V,
                                                P_LAT_TIME, P_PERSON_MARGIN, P_RADIUS, P_USE_MTO, P_V_DESIRED)
from mhhtof.runtime.kernels.geometry import boxes_overlap, ego_obstacle_clearance_cs
from mhhtof.runtime.kernels.layout import (F_COS_THETA, F_SIN_THETA, F_V, F_X, F_Y, FS_D, FS_S, FS_S_D,
                                           G_HALF_LENGTH, R_KAPPA,
                                           G_HALF_WIDTH, G_MASS, N_PHI, O_THETA, O_V, O_X, O_Y, OL_COS, OL_SIN, OL_VALID, OL_X, OL_Y,
                                           S2_NEAR)
from mhhtof.runtime.kernels.prepare import build_profiles
from mhhtof.runtime.kernels.risk import RISK_M_EGO, TYPE_BICYCLE, TYPE_PEDESTRIAN, pair_harm

#: Time the back-step profile takes to reach its speed [s].
BACK_STEP_T_S = 1.0
#: The back-step profile ends at least this far from the start of the path [m] (else it is not tried).
BACK_STEP_S_MIN_M = 0.5

#: Two least-harm candidates whose smallest physical clearance is within this of each other tie on it [m].
PHYSICAL_TIE_M = 0.02

KIND_NONE = 0        # not even a physical-limit candidate is feasible
KIND_FREE = 1        # a collision-free candidate within the physical limits
KIND_LEAST_HARM = 2  # every one touches an obstacle: the latest, least harmful contact

#: A collision-free emergency candidate that ends farther than this from the start's lateral offset, or
#: faster than it started, is an evasive answer rather than a braking one [m].
EVASIVE_OFFSET_M = 0.5


@njit(**JIT_NO_NRT)
def footprint_free(cand: np.ndarray, row: int, n_steps: int, obs_state: np.ndarray, obs_geom: np.ndarray,
                   obs_valid: np.ndarray, n_obs: int, hl: float, hw: float, near: np.ndarray) -> bool:
    """Whether the ego's rectangle (half sizes hl, hw) along candidate cand[row] stays clear of every obstacle
    rectangle at every step (geometry.boxes_overlap). The emergency pass re-checks the candidates the covering
    circles flag: they overstate a car by ~0.35 m at each end, and an emergency stop that ends 0.4 m short of
    a standing obstacle was taken for a contact (C-DEU_B471-1_3: 17 m/s, 26 m to a parked truck).

    near: the circles' nearest clearance per step of this candidate (s2[S2_NEAR] of the collision test just
    run). Only the steps where it is <= 0 are tested: where the covering circles clear every obstacle, the
    rectangle inside them does too (geometry's module docstring), so the answer is the same as testing every
    step, at the cost of the few steps in contact."""
    for k in range(n_steps):
        if near[k] > 0.0:
            continue
        x = cand[row, F_X, k]
        y = cand[row, F_Y, k]
        c = cand[row, F_COS_THETA, k]
        s = cand[row, F_SIN_THETA, k]
        for j in range(n_obs):
            if obs_valid[j, k] == 0:
                continue
            th = obs_state[j, k, O_THETA]
            if boxes_overlap(obs_state[j, k, O_X] - x, obs_state[j, k, O_Y] - y, c, s, hl, hw, math.cos(th),
                             math.sin(th), obs_geom[j, G_HALF_LENGTH], obs_geom[j, G_HALF_WIDTH]):
                return False
    return True


@njit(**JIT_NO_NRT)
def contact_harm(cand: np.ndarray, row: int, k: int, obs_state: np.ndarray, obs_lanes: np.ndarray,
                 obs_geom: np.ndarray, obs_type: np.ndarray, n_obs: int, circle_offsets: np.ndarray, radius: float,
                 risk_params: np.ndarray) -> float:
    """Harm of the contact at step k (SPEC §8): over the obstacles the ego touches at k, the sum of the ego's
    and the obstacle's harm probability from their velocity changes in a plastic collision (risk.py)."""
    x = cand[row, F_X, k]
    y = cand[row, F_Y, k]
    hx = cand[row, F_COS_THETA, k]
    hy = cand[row, F_SIN_THETA, k]
    v = cand[row, F_V, k]
    m_e = risk_params[RISK_M_EGO]
    harm = 0.0
    for j in range(n_obs):
        lane = obs_lanes[j]
        if lane[OL_VALID, k] == 0.0:
            continue
        oc = lane[OL_COS, k]
        os = lane[OL_SIN, k]
        if ego_obstacle_clearance_cs(x, y, hx, hy, circle_offsets, radius, lane[OL_X, k], lane[OL_Y, k], oc, os,
                                     obs_geom[j, G_HALF_LENGTH], obs_geom[j, G_HALF_WIDTH]) > 0.0:
            continue
        v_j = obs_state[j, k, O_V]
        dvx = v * hx - v_j * oc
        dvy = v * hy - v_j * os
        h_e, h_o = pair_harm(math.sqrt(dvx * dvx + dvy * dvy), m_e, obs_geom[j, G_MASS], obs_type[j], risk_params)
        harm += h_e + h_o
    return harm


@njit(**JIT_NO_NRT)
def physical_clearance(cand: np.ndarray, row: int, n_steps: int, obs_geom: np.ndarray, obs_type: np.ndarray,
                       obs_lanes: np.ndarray, n_obs: int, circle_offsets: np.ndarray, radius: float, margin: float,
                       floor: float) -> tuple[float, int]:
    """(the smallest clearance [m] over steps 1 .. n_steps - 1 of candidate cand[row] to the persons' own
    footprints, without the personal space ``margin`` that prepare.load_obstacles added (obs_geom holds the
    grown sizes), and to every other obstacle as it is; the step where it first fell to ``floor`` or below,
    n_steps if never).
    Step 0, the start, is the same for every candidate. Stops at that step (the caller only needs to know the
    candidate cannot win, or, with floor 0, when its first physical contact is)."""
    best = np.inf
    for k in range(1, n_steps):
        x = cand[row, F_X, k]
        y = cand[row, F_Y, k]
        hx = cand[row, F_COS_THETA, k]
        hy = cand[row, F_SIN_THETA, k]
        for j in range(n_obs):
            lane = obs_lanes[j]
            if lane[OL_VALID, k] == 0.0:
                continue
            hl = obs_geom[j, G_HALF_LENGTH]
            hw = obs_geom[j, G_HALF_WIDTH]
            if obs_type[j] == TYPE_PEDESTRIAN or obs_type[j] == TYPE_BICYCLE:
                hl -= margin
                hw -= margin
            c = ego_obstacle_clearance_cs(x, y, hx, hy, circle_offsets, radius, lane[OL_X, k], lane[OL_Y, k],
                                          lane[OL_COS, k], lane[OL_SIN, k], hl, hw)
            if c < best:
                best = c
                if best <= floor:
                    return best, k
    return best, n_steps


#: The emergency pass's state between two of its chunks (float64 (N_EM,), owned by the caller): the working row
#: (0/1, the other holds the best so far), the least-harm candidate so far (slot, -1 none), its first contact
#: step, harm and J1, the number of profiles of the physical grid, the least-harm candidate's smallest
#: physical clearance (``physical_clearance``; -inf while it makes physical contact or none is chosen), and
#: whether this cycle has a back-step profile (1) or not (0).
EM_WORK = 0
EM_HARM_BEST = 1
EM_HARM_K = 2
EM_HARM_VAL = 3
EM_HARM_J1 = 4
EM_N_GRID = 5
EM_HARM_PHYS = 6
EM_BACK = 7
N_EM = 8


@njit(**JIT_NO_NRT)
def emergency_begin(ref: np.ndarray, ds: float, start: np.ndarray, prm: np.ndarray, lon: np.ndarray,
                    lon_info: np.ndarray, vbuf: np.ndarray, rbuf: np.ndarray, ist: np.ndarray, acc: np.ndarray,
                    em: np.ndarray) -> int:
    """Set-up of the emergency pass: the counters restart (the caller keeps the normal cycle's), the physical
    grid's profiles and the braking profile at the physical deceleration (its offset may change on the way: a
    swerve while braking) into lon; em is initialised. Returns the number of grid profiles.

    prm: the cycle's parameters with the physical acceleration, jerk and braking deceleration (the Planner keeps
    a second set)."""
    n_steps = lon.shape[1]
    ist[I_BEST] = -1
    ist[I_BEST_ROW] = -1
    ist[I_N_CAND] = 0
    ist[I_N_FEAS] = 0
    acc[A_BEST_J2] = np.inf
    acc[A_BEST_J1] = np.inf
    n_grid = build_profiles(ref, ds, start, prm, lon, lon_info, vbuf, rbuf, n_steps, acc[A_STOP_S])
    # The profile is in s; on an offset d the Cartesian acceleration and jerk are about (1 - kappa d) times
    # the path's, and the lateral motion adds a little: a profile at exactly the physical limits failed their
    # check by a hair (jerk 25.08 > 25 m/s^3 at d = -0.16 m, C-DEU_B471-1_3), so it is scaled down by the
    # largest 1 + |kappa d0| on its way and 1 % more.
    decel = prm[P_BRAKE_DECEL]
    scale = 1.0
    reach = start[FS_S_D] * start[FS_S_D] / (2.0 * decel) + start[FS_S_D] * decel / prm[P_J_MAX] + 5.0
    i0 = int(max(start[FS_S], 0.0) / ds)
    i1 = min(int((max(start[FS_S], 0.0) + reach) / ds) + 1, ref.shape[1] - 1)
    for i in range(i0, i1 + 1):
        f = 1.0 + abs(ref[R_KAPPA, i] * start[FS_D])
        if f > scale:
            scale = f
    scale *= 1.01
    brake_lon(lon, lon_info, n_grid, start, ref, ds, prm[P_DT], decel / scale, prm[P_J_MAX] / scale, rbuf)
    lon_info[n_grid, LI_ARC] = lon_info[n_grid, LI_S_END] - start[FS_S]
    ist[I_N_LON] = n_grid + 1
    ist[I_N_TOTAL] = (n_grid + 1) * int(prm[P_N_D])
    em[EM_WORK] = 0.0
    em[EM_HARM_BEST] = -1.0
    em[EM_HARM_K] = -1.0
    em[EM_HARM_VAL] = np.inf
    em[EM_HARM_J1] = np.inf
    em[EM_N_GRID] = n_grid
    em[EM_HARM_PHYS] = -np.inf
    em[EM_BACK] = 0.0
    back = prm[P_BACK_STEP]
    if back > 0.0 and prm[P_LAT_TIME] != 0.0 and start[FS_S] - back * prm[P_HORIZON] >= BACK_STEP_S_MIN_M:
        l = n_grid + 1
        T = min(BACK_STEP_T_S, prm[P_HORIZON])
        generate_lon(lon, lon_info, l, KIND_VELOCITY, T, -back, 0.0, start, ref, ds, prm[P_DT], n_steps,
                     prm[P_K_J], prm[P_K_T], prm[P_K_V], prm[P_V_DESIRED], rbuf)
        em[EM_BACK] = 1.0
    return n_grid


@njit(**JIT_NO_NRT)
def emergency_profiles(p_begin: int, p_end: int, ref: np.ndarray, ds: float, start: np.ndarray, prm: np.ndarray,
                       limits: np.ndarray, lon: np.ndarray, lon_info: np.ndarray, cand: np.ndarray,
                       cand_info: np.ndarray, obs_state: np.ndarray, obs_cov: np.ndarray, obs_geom: np.ndarray,
                       obs_valid: np.ndarray, obs_type: np.ndarray, obs_cache: np.ndarray, obs_lanes: np.ndarray,
                       s2: np.ndarray, n_obs: int, circle_offsets: np.ndarray, weights: np.ndarray,
                       mto_params: np.ndarray, dcmm_params: np.ndarray, risk_params: np.ndarray, dbuf: np.ndarray,
                       rbuf: np.ndarray, phi: np.ndarray, ist: np.ndarray, acc: np.ndarray,
                       profile_order: np.ndarray, em: np.ndarray) -> int:
    """Positions p_begin .. p_end - 1 of the emergency pass (after ``emergency_begin``): position 0 is the braking
    profile, position p >= 1 the grid profile profile_order[p - 1] (the anytime schedule's spread order,
    ``cycle.spread_order``; entries beyond this grid are skipped), position profile_order.shape[0] + 1 the
    back-step profile (only when the cycle has one and nothing so far is collision-free). Every candidate of a profile is generated
    within the physical limits, collision-checked and evaluated, and ranked (J1) where its J1 is read (module
    docstring); while none is collision-free, the least-harm one so far is tracked in em. Returns how many profiles it generated.

    The Planner calls it in chunks and reads the clock between them (the budget bounds the pass); the choice
    after the last position is the same as in one call. Candidate slots are numbered l * n_d + j as in the
    normal cycle; cand rows 0/1 (working and best, swapped by index).
    """
    n_steps = cand.shape[2]
    n_d = int(prm[P_N_D])
    dt = prm[P_DT]
    radius = prm[P_RADIUS]
    n_grid = int(em[EM_N_GRID])
    all_fields = prm[P_USE_MTO] != 0.0
    work = int(em[EM_WORK])
    harm_best = int(em[EM_HARM_BEST])
    harm_k = int(em[EM_HARM_K])
    harm_val = em[EM_HARM_VAL]
    harm_j1 = em[EM_HARM_J1]
    harm_phys = em[EM_HARM_PHYS]
    margin = prm[P_PERSON_MARGIN]
    hl = prm[P_HALF_LENGTH]
    hw = prm[P_HALF_WIDTH]
    exact = circle_offsets.shape[0] > 1        # a disc's circle test is exact already
    done = 0
    p_back = profile_order.shape[0] + 1
    p_stop = min(p_end, p_back + 1)
    for p in range(p_begin, p_stop):
        if p == p_back:
            if em[EM_BACK] == 0.0 or ist[I_BEST] >= 0:
                continue
            l = n_grid + 1
        else:
            l = n_grid if p == 0 else profile_order[p - 1]
            if l >= n_grid and p > 0:
                continue
        done += 1
        _d_grid(ref, ds, lon_info, l, prm, acc[A_ALPHA], start[FS_D], rbuf, dbuf)
        if l >= n_grid:
            dbuf[0] = start[FS_D]          # braking and back-step keep the current offset first (straight)
        arc = lon_info[l, LI_ARC]
        for j in range(n_d):
            i = l * n_d + j
            ok, lat_jerk = _generate_feasible(cand, work, l, j, dbuf, arc, lon, lon_info, cand_info, start, dt,
                                              n_steps, limits, all_fields, prm, ist)
            if not ok:
                continue
            best, ranked = _visit_then_rank(cand, work, i, l, dbuf[j], lat_jerk, lon_info, cand_info, n_steps,
                                            prm, obs_state, obs_cov, obs_geom, obs_valid, obs_cache, obs_lanes,
                                            s2, n_obs, circle_offsets, weights, mto_params, dcmm_params, phi,
                                            ist, acc)
            if best:
                work = 1 - work
            elif (exact and cand_info[i, CI_FLAG] == FLAG_COLLISION
                  and footprint_free(cand, work, n_steps, obs_state, obs_geom, obs_valid, n_obs, hl, hw,
                                     s2[S2_NEAR])):
                # the covering circles touch, the footprint itself does not: collision-free after all
                if not ranked:
                    _rank(cand, work, i, l, dbuf[j], lat_jerk, lon_info, cand_info, n_steps, prm, obs_state,
                          obs_cov, obs_geom, obs_valid, n_obs, mto_params)
                stage2_terms_cached(cand, work, n_steps, dt, prm[P_HORIZON], prm[P_V_DESIRED], obs_state,
                                    obs_cache, obs_lanes, obs_geom, obs_valid, n_obs, circle_offsets, radius,
                                    weights, dcmm_params, phi, s2)
                if _record_free(work, i, cand_info, weights, phi, ist, acc):
                    work = 1 - work
            elif ist[I_BEST] < 0 and cand_info[i, CI_FLAG] == FLAG_COLLISION:
                if not ranked:      # its J1 breaks the least-harm ties
                    _rank(cand, work, i, l, dbuf[j], lat_jerk, lon_info, cand_info, n_steps, prm, obs_state,
                          obs_cov, obs_geom, obs_valid, n_obs, mto_params)
                # first contact from the clearance pass the collision test just ran (s2[S2_NEAR], every step)
                kc = 0
                while kc < n_steps and s2[S2_NEAR, kc] > 0.0:
                    kc += 1
                j1 = cand_info[i, CI_J1]
                if margin > 0.0:
                    # persons have a personal space: a candidate that only enters it beats any that touches
                    # something, the larger smallest clearance first (module docstring)
                    floor = harm_phys - PHYSICAL_TIE_M if harm_phys > 0.0 else 0.0
                    ph, k_hit = physical_clearance(cand, work, n_steps, obs_geom, obs_type, obs_lanes, n_obs,
                                                   circle_offsets, radius, margin, floor)
                    if ph > floor:
                        if (harm_phys <= 0.0 or ph > harm_phys + PHYSICAL_TIE_M or kc > harm_k
                                or (kc == harm_k and j1 < harm_j1)):
                            harm_best = i
                            harm_k = kc
                            harm_val = 0.0
                            harm_j1 = j1
                            harm_phys = ph
                        continue
                    if harm_phys > 0.0:
                        continue
                    # every candidate so far touches something: the latest PHYSICAL contact decides (entering a
                    # person's personal space early must not outrank running into a parked box a little later)
                    kc = k_hit
                if kc >= harm_k:
                    # the harm of the worst contact from the first one on (a braking candidate that already
                    # touches at step 0 still lowers the impact speed of the steps after it)
                    h = 0.0
                    for k in range(kc, n_steps):
                        if s2[S2_NEAR, k] <= 0.0:
                            hk = contact_harm(cand, work, k, obs_state, obs_lanes, obs_geom, obs_type, n_obs,
                                              circle_offsets, radius, risk_params)
                            h = hk if hk > h else h
                    if kc > harm_k or h < harm_val or (h == harm_val and j1 < harm_j1):
                        harm_best = i
                        harm_k = kc
                        harm_val = h
                        harm_j1 = j1
    em[EM_WORK] = work
    em[EM_HARM_BEST] = harm_best
    em[EM_HARM_K] = harm_k
    em[EM_HARM_VAL] = harm_val
    em[EM_HARM_J1] = harm_j1
    em[EM_HARM_PHYS] = harm_phys
    return done


@njit(**JIT_NO_NRT)
def emergency_finish(start: np.ndarray, prm: np.ndarray, limits: np.ndarray, lon: np.ndarray, lon_info: np.ndarray,
                     cand: np.ndarray, cand_info: np.ndarray, obs_state: np.ndarray, obs_geom: np.ndarray,
                     obs_valid: np.ndarray, obs_cache: np.ndarray, obs_lanes: np.ndarray, s2: np.ndarray,
                     n_obs: int, circle_offsets: np.ndarray, weights: np.ndarray, dcmm_params: np.ndarray,
                     phi: np.ndarray, ist: np.ndarray, acc: np.ndarray, em: np.ndarray) -> int:
    """The answer of the positions visited (module docstring); returns KIND_*. ist[I_BEST], ist[I_BEST_ROW] and
    acc's best fields point at it as after a normal cycle (the least-harm one is regenerated into row 0)."""
    n_steps = cand.shape[2]
    dt = prm[P_DT]
    best = ist[I_BEST]
    if best >= 0:
        if prm[P_USE_MTO] == 0.0:          # lean rows: the chosen one with every field
            l = int(cand_info[best, CI_LON])
            generate_candidate(cand, ist[I_BEST_ROW], lon, l, lon_info[l, LI_ARC], cand_info[best, CI_D_END],
                               start, dt, n_steps, limits, False)
        return KIND_FREE
    harm_best = int(em[EM_HARM_BEST])
    if harm_best < 0:
        return KIND_NONE
    # the least-bad candidate: regenerated with every field into row 0, its stage-2 terms without the test
    l = int(cand_info[harm_best, CI_LON])
    generate_candidate(cand, 0, lon, l, lon_info[l, LI_ARC], cand_info[harm_best, CI_D_END], start, dt, n_steps,
                       limits, False)
    stage2_terms_cached(cand, 0, n_steps, dt, prm[P_HORIZON], prm[P_V_DESIRED], obs_state, obs_cache, obs_lanes,
                        obs_geom, obs_valid, n_obs, circle_offsets, prm[P_RADIUS], weights, dcmm_params, phi, s2)
    j2 = 0.0
    for f in range(N_PHI):
        acc[A_PHI + f] = phi[f]
        if weights[f] != 0.0:
            j2 += weights[f] * phi[f]
    ist[I_BEST] = harm_best
    ist[I_BEST_ROW] = 0
    acc[A_BEST_J2] = j2
    acc[A_BEST_J1] = cand_info[harm_best, CI_J1]
    acc[A_BEST_S_MTO] = cand_info[harm_best, CI_S_MTO]
    return KIND_LEAST_HARM


@njit(**JIT_NO_NRT)
def emergency_cycle(ref: np.ndarray, ds: float, start: np.ndarray, prm: np.ndarray, limits: np.ndarray,
                    lon: np.ndarray, lon_info: np.ndarray, cand: np.ndarray, cand_info: np.ndarray,
                    obs_state: np.ndarray, obs_cov: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray,
                    obs_type: np.ndarray, obs_cache: np.ndarray, obs_lanes: np.ndarray, s2: np.ndarray, n_obs: int,
                    circle_offsets: np.ndarray, weights: np.ndarray, mto_params: np.ndarray,
                    dcmm_params: np.ndarray, risk_params: np.ndarray, vbuf: np.ndarray, dbuf: np.ndarray,
                    rbuf: np.ndarray, phi: np.ndarray, ist: np.ndarray, acc: np.ndarray, profile_order: np.ndarray,
                    em: np.ndarray) -> int:
    """The whole emergency pass in one call (no deadline): ``emergency_begin``, every position of
    ``emergency_profiles``, ``emergency_finish``; returns KIND_*. em: (N_EM,) scratch."""
    emergency_begin(ref, ds, start, prm, lon, lon_info, vbuf, rbuf, ist, acc, em)
    emergency_profiles(0, profile_order.shape[0] + 2, ref, ds, start, prm, limits, lon, lon_info, cand, cand_info,
                       obs_state, obs_cov, obs_geom, obs_valid, obs_type, obs_cache, obs_lanes, s2, n_obs,
                       circle_offsets, weights, mto_params, dcmm_params, risk_params, dbuf, rbuf, phi, ist, acc,
                       profile_order, em)
    return emergency_finish(start, prm, limits, lon, lon_info, cand, cand_info, obs_state, obs_geom, obs_valid,
                            obs_cache, obs_lanes, s2, n_obs, circle_offsets, weights, dcmm_params, phi, ist, acc, em)


__all__ = ["emergency_begin", "emergency_profiles", "emergency_finish", "emergency_cycle", "contact_harm",
           "KIND_NONE", "KIND_FREE", "KIND_LEAST_HARM", "EVASIVE_OFFSET_M", "N_EM", "EM_WORK", "EM_HARM_BEST",
           "EM_HARM_K", "EM_HARM_VAL", "EM_HARM_J1", "EM_N_GRID", "EM_HARM_PHYS", "EM_BACK", "physical_clearance", "PHYSICAL_TIE_M",
           "BACK_STEP_T_S", "BACK_STEP_S_MIN_M"]
