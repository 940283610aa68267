"""Emergency answers (issue 8): what the planner tries when no comfort candidate is collision-free.

The normal cluster (cycle.py) must satisfy the comfort limits of SPEC §5. When none of its candidates is
feasible and collision-free, ``emergency_cycle`` rebuilds the cluster within the PHYSICAL limits of the profile
(profiles.py: harder braking and acceleration, sharper turns, higher jerk) and adds one braking profile at
the physical deceleration, whose lateral offset may still change (a swerve while braking). In this order:

1. the J2-minimum of its feasible, collision-free candidates (the same stage-2 choice as the normal cycle);
   the Planner calls it EMERGENCY_BRAKE when it neither speeds up nor leaves its lateral offset by more than
   ``EVASIVE_OFFSET_M``, else EMERGENCY_EVASIVE;
2. when every one of them touches an obstacle: the least-bad one (LEAST_HARM) - the latest first contact,
   then the lowest harm (SPEC §8: at each step in contact, the ego's and the obstacle's harm probabilities
   from the impact speed of a plastic collision, summed over the obstacles touched; the worst step from the
   first contact on), then the lower J1.
   This is the answer to traffic that closes from behind, or to a contact that nothing within the physical
   limits avoids: the later the contact, the more time the other road user has to react.

Only when not even a physical-limit candidate is feasible does the Planner answer NO_FEASIBLE (the braking
trajectory of ``cycle.brake_lon``).

Arrays as cycle.py; ``cand`` needs 3 rows (0/1 working and best, swapped by index; row 2 spare). ``lon`` must
hold the grid's profiles plus one (the braking profile) plus the finalize row. Returns the kind of answer
(``KIND_*``); ist[I_BEST], ist[I_BEST_ROW] and acc's best fields point at it as after a normal cycle.
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.kernels._jit import JIT_NO_NRT, njit
from mhhtof.runtime.kernels.candidates import LI_ARC, LI_S_END, generate_candidate
from mhhtof.runtime.kernels.cost_dcmm import stage2_terms_cached
from mhhtof.runtime.kernels.cycle import _d_grid, _generate_ranked, _stage2_visit, brake_lon
from mhhtof.runtime.kernels.cycle_state import (A_ALPHA, A_BEST_J1, A_BEST_J2, A_BEST_S_MTO, A_PHI, A_STOP_S,
                                                CI_D_END, CI_FLAG, CI_J1, CI_LON, CI_S_MTO, FLAG_COLLISION,
                                                I_BEST, I_BEST_ROW,
                                                I_N_CAND, I_N_FEAS, I_N_LON, I_N_TOTAL, P_BRAKE_DECEL,
                                                P_DT, P_HORIZON, P_J_MAX, P_N_D, P_RADIUS, P_USE_MTO,
                                                P_V_DESIRED)
from mhhtof.runtime.kernels.geometry import ego_obstacle_clearance_cs
from mhhtof.runtime.kernels.layout import (F_COS_THETA, F_SIN_THETA, F_V, F_X, F_Y, FS_D, FS_S, G_HALF_LENGTH,
                                           G_HALF_WIDTH, G_MASS, N_PHI, O_V, OL_COS, OL_SIN, OL_VALID, OL_X, OL_Y,
                                           S2_NEAR)
from mhhtof.runtime.kernels.prepare import build_profiles
from mhhtof.runtime.kernels.risk import RISK_M_EGO, pair_harm

KIND_NONE = 0        # not even a physical-limit candidate is feasible
KIND_FREE = 1        # a collision-free candidate within the physical limits
KIND_LEAST_HARM = 2  # every one touches an obstacle: the latest, least harmful contact

#: A collision-free emergency candidate that ends farther than this from the start's lateral offset, or
#: faster than it started, is an evasive answer rather than a braking one [m].
EVASIVE_OFFSET_M = 0.5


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
def emergency_cycle(ref: np.ndarray, ds: float, start: np.ndarray, prm: np.ndarray, limits: np.ndarray,
                    lon: np.ndarray, lon_info: np.ndarray, cand: np.ndarray, cand_info: np.ndarray,
                    obs_state: np.ndarray, obs_cov: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray,
                    obs_type: np.ndarray, obs_cache: np.ndarray, obs_lanes: np.ndarray, s2: np.ndarray, n_obs: int,
                    circle_offsets: np.ndarray, weights: np.ndarray, mto_params: np.ndarray,
                    dcmm_params: np.ndarray, risk_params: np.ndarray, vbuf: np.ndarray, dbuf: np.ndarray,
                    rbuf: np.ndarray, phi: np.ndarray, ist: np.ndarray, acc: np.ndarray, profile_order: np.ndarray,
                    max_profiles: int) -> int:
    """The emergency cluster within the physical limits (module docstring); returns KIND_*.

    prm / limits: the cycle's parameters and limits with the physical acceleration, jerk and lateral bounds
    (the Planner keeps a second pair). The counters in ist / acc restart; the caller keeps the normal cycle's.
    max_profiles bounds the work (the Planner's budget): the braking profile first, then the grid's profiles in
    profile_order (the anytime schedule's spread order, ``cycle.spread_order``; entries beyond this grid are
    skipped) until max_profiles of them were generated.
    Candidate slots are numbered l * n_d + j as in the normal cycle.
    """
    n_steps = cand.shape[2]
    n_d = int(prm[P_N_D])
    dt = prm[P_DT]
    radius = prm[P_RADIUS]
    ist[I_BEST] = -1
    ist[I_BEST_ROW] = -1
    ist[I_N_CAND] = 0
    ist[I_N_FEAS] = 0
    acc[A_BEST_J2] = np.inf
    acc[A_BEST_J1] = np.inf
    n_grid = build_profiles(ref, ds, start, prm, lon, lon_info, vbuf, rbuf, n_steps, acc[A_STOP_S])
    # the braking profile at the physical deceleration; its offset may change on the way (a swerve)
    brake_lon(lon, lon_info, n_grid, start, ref, ds, dt, prm[P_BRAKE_DECEL], prm[P_J_MAX], rbuf)
    lon_info[n_grid, LI_ARC] = lon_info[n_grid, LI_S_END] - start[FS_S]
    ist[I_N_LON] = n_grid + 1
    all_fields = prm[P_USE_MTO] != 0.0
    work = 0
    harm_best = -1
    harm_k = -1
    harm_val = np.inf
    harm_j1 = np.inf
    done = 0
    for q in range(-1, profile_order.shape[0]):
        if done >= max_profiles:
            break
        l = n_grid if q < 0 else profile_order[q]
        if l >= n_grid and q >= 0:
            continue
        done += 1
        _d_grid(ref, ds, lon_info, l, prm, acc[A_ALPHA], start[FS_D], rbuf, dbuf)
        if l == n_grid:
            dbuf[0] = start[FS_D]          # the braking profile keeps the current offset first (straight braking)
        arc = lon_info[l, LI_ARC]
        for j in range(n_d):
            i = l * n_d + j
            if not _generate_ranked(cand, work, l, j, dbuf, arc, lon, lon_info, cand_info, start, dt, n_steps,
                                    limits, all_fields, prm, obs_state, obs_cov, obs_geom, obs_valid, n_obs,
                                    mto_params, ist):
                continue
            if _stage2_visit(cand, work, i, cand_info, n_steps, prm, obs_state, obs_geom, obs_valid,
                             obs_cache, obs_lanes, s2, n_obs, circle_offsets, weights, dcmm_params,
                             phi, ist, acc):
                work = 1 - work
            elif ist[I_BEST] < 0 and cand_info[i, CI_FLAG] == FLAG_COLLISION:
                # first contact from the clearance pass the collision test just ran (s2[S2_NEAR], every step)
                kc = 0
                while kc < n_steps and s2[S2_NEAR, kc] > 0.0:
                    kc += 1
                if kc >= harm_k:
                    # the harm of the worst contact from the first one on (a braking candidate that already
                    # touches at step 0 still lowers the impact speed of the steps after it)
                    h = 0.0
                    for k in range(kc, n_steps):
                        if s2[S2_NEAR, k] <= 0.0:
                            hk = contact_harm(cand, work, k, obs_state, obs_lanes, obs_geom, obs_type, n_obs,
                                              circle_offsets, radius, risk_params)
                            h = hk if hk > h else h
                    j1 = cand_info[i, CI_J1]
                    if kc > harm_k or h < harm_val or (h == harm_val and j1 < harm_j1):
                        harm_best = i
                        harm_k = kc
                        harm_val = h
                        harm_j1 = j1
    ist[I_N_TOTAL] = (n_grid + 1) * n_d
    best = ist[I_BEST]
    if best >= 0:
        if not all_fields:
            l = int(cand_info[best, CI_LON])
            generate_candidate(cand, ist[I_BEST_ROW], lon, l, lon_info[l, LI_ARC], cand_info[best, CI_D_END],
                               start, dt, n_steps, limits, False)
        return KIND_FREE
    if harm_best < 0:
        return KIND_NONE
    # the least-bad candidate: regenerated with every field into row 0, its stage-2 terms without the test
    l = int(cand_info[harm_best, CI_LON])
    generate_candidate(cand, 0, lon, l, lon_info[l, LI_ARC], cand_info[harm_best, CI_D_END], start, dt, n_steps,
                       limits, False)
    stage2_terms_cached(cand, 0, n_steps, dt, prm[P_HORIZON], prm[P_V_DESIRED], obs_state, obs_cache, obs_lanes,
                        obs_geom, obs_valid, n_obs, circle_offsets, radius, weights, dcmm_params, phi, s2)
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


__all__ = ["emergency_cycle", "contact_harm", "KIND_NONE", "KIND_FREE", "KIND_LEAST_HARM", "EVASIVE_OFFSET_M"]
