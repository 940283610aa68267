"""Optional refinement of the chosen candidate: "Euler-Lagrange backtracking" (SPEC §6).

The paper names the step but does not define it; we implement it as a few projected gradient steps with
backtracking line search on the continuous end conditions p = (T, s_dot_T, d_T) of the chosen candidate
(velocity-keeping candidates only), minimising J2 = sum lambda phi:
  1. central finite differences of J2 with steps (0.05 s, 0.1 m/s, 0.05 m) give the gradient g;
  2. trial p' = clip(p - alpha * h * g / |g|_h) with alpha = 1, 1/2, 1/4 (h the FD steps, |.|_h the scaled
     norm), clipped to T in [t_min, H], s_dot_T in [0, v_max] and d_T in the shrunk corridor at s(T);
  3. a trial is accepted only if it is feasible, collision-free and lowers J2 (SPEC §6).
Each evaluation regenerates one candidate (profile into the spare lon row, states into a spare cand row).
A failed finite-difference probe (infeasible or colliding) stops the refinement: the chosen candidate is then
already at a constraint. Off by default (``PlannerConfig.refine_steps = 0``).
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.kernels._jit import JIT, njit
from mhhtof.runtime.kernels.candidates import (KIND_VELOCITY, LI_ARC, LI_J_S, LI_KIND, LI_T, LI_V_END,
                                               generate_candidate, generate_lon)
from mhhtof.runtime.kernels.cost_dcmm import collide_stage2_cached
from mhhtof.runtime.kernels.cost_mto import mto_cost
from mhhtof.runtime.kernels.cycle import (A_BEST_J1, A_BEST_J2, A_BEST_S_MTO, A_PHI, CI_D_END, CI_LON, I_BEST,
                                          I_BEST_ROW, P_A_MAX, P_DT, P_HALF_WIDTH, P_HORIZON, P_K_D, P_K_J, P_K_S,
                                          P_K_T, P_K_V, P_RADIUS, P_T_MIN, P_USE_MTO, P_V_DESIRED,
                                          P_V_MAX, P_W_MTO)
from mhhtof.runtime.kernels.frenet import frame_at
from mhhtof.runtime.kernels.layout import N_PHI

FD_STEPS = (0.05, 0.1, 0.05)   # T [s], s_dot_T [m/s], d_T [m]


@njit(**JIT)
def _evaluate(T: float, v_end: float, d_end: float, ref: np.ndarray, ds: float, start: np.ndarray,
              prm: np.ndarray, limits: np.ndarray, lon: np.ndarray, lon_info: np.ndarray, cand: np.ndarray,
              row: int, obs_state: np.ndarray, obs_cov: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray,
              obs_cache: np.ndarray, obs_lanes: np.ndarray, s2: np.ndarray, n_obs: int,
              circle_offsets: np.ndarray, weights: np.ndarray,
              mto_params: np.ndarray, dcmm_params: np.ndarray, rbuf: np.ndarray, phi: np.ndarray):
    """J2 (inf when infeasible or colliding) and J1 of the candidate (T, v_end, d_end) written to cand[row]."""
    n_steps = cand.shape[2]
    dt = prm[P_DT]
    l = lon.shape[0] - 1
    generate_lon(lon, lon_info, l, KIND_VELOCITY, T, v_end, 0.0, start, ref, ds, dt, n_steps, prm[P_K_J],
                 prm[P_K_T], prm[P_K_V], prm[P_V_DESIRED], rbuf)
    code, lat_jerk = generate_candidate(cand, row, lon, l, lon_info[l, LI_ARC], d_end, start, dt, n_steps,
                                        limits, True)
    if code != 0:
        return np.inf, np.inf, 0.0
    if collide_stage2_cached(cand, row, n_steps, dt, prm[P_HORIZON], prm[P_V_DESIRED], obs_state, obs_cache,
                             obs_lanes, obs_geom, obs_valid, n_obs, circle_offsets, prm[P_RADIUS], weights,
                             dcmm_params, phi, s2):
        return np.inf, np.inf, 0.0
    j2 = 0.0
    for f in range(N_PHI):
        if weights[f] != 0.0:
            j2 += weights[f] * phi[f]
    s_mto = 0.0
    if prm[P_USE_MTO] != 0.0:
        s_mto = mto_cost(cand, row, n_steps, dt, obs_state, obs_cov, obs_geom, obs_valid, n_obs, mto_params)
    j1 = (prm[P_K_J] * lat_jerk + prm[P_K_T] * T + prm[P_K_D] * d_end * d_end + prm[P_K_S] * lon_info[l, LI_J_S]
          + prm[P_W_MTO] * s_mto)
    if not math.isfinite(j2):
        return np.inf, np.inf, 0.0
    return j2, j1, s_mto


@njit(**JIT)
def _clip(p0: float, p1: float, p2: float, ref: np.ndarray, ds: float, start: np.ndarray, prm: np.ndarray):
    """Project (T, v, d) onto the admissible box; d onto the shrunk corridor at the ego's s + v_mean T."""
    T = min(max(p0, prm[P_T_MIN]), prm[P_HORIZON])
    v0 = start[1]
    lo = max(0.0, v0 - prm[P_A_MAX] * T)
    hi = min(prm[P_V_MAX], v0 + prm[P_A_MAX] * T)
    v = min(max(p1, lo), hi)
    fr = frame_at(ref, ds, start[0] + 0.5 * (v0 + v) * T)
    hw = prm[P_HALF_WIDTH]
    d = min(max(p2, fr[8] + hw), fr[7] - hw)
    return T, v, d


@njit(**JIT)
def refine(steps: int, ref: np.ndarray, ds: float, start: np.ndarray, prm: np.ndarray, limits: np.ndarray,
           lon: np.ndarray, lon_info: np.ndarray, cand: np.ndarray, cand_info: np.ndarray, spare_a: int,
           spare_b: int, obs_state: np.ndarray, obs_cov: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray,
           obs_cache: np.ndarray, obs_lanes: np.ndarray, s2: np.ndarray, n_obs: int,
           circle_offsets: np.ndarray, weights: np.ndarray,
           mto_params: np.ndarray, dcmm_params: np.ndarray, rbuf: np.ndarray, phi: np.ndarray,
           ist: np.ndarray, acc: np.ndarray, scratch: np.ndarray) -> float:
    """Up to ``steps`` backtracking steps on the best candidate (module docstring); returns the J2 gain >= 0.

    spare_a / spare_b: two cand rows the refinement may use (one of them may be the best row). An accepted
    trial becomes the best (ist[I_BEST_ROW] points at it; ist[I_BEST] = -2 marks a refined candidate).
    scratch (6,) float64: p and the gradient.
    """
    best = ist[I_BEST]
    if best < 0:
        return 0.0
    l0 = int(cand_info[best, CI_LON])
    if lon_info[l0, LI_KIND] != KIND_VELOCITY:
        return 0.0
    p = scratch[0:3]
    g = scratch[3:6]
    p[0] = lon_info[l0, LI_T]
    p[1] = lon_info[l0, LI_V_END]
    p[2] = cand_info[best, CI_D_END]
    j_best = acc[A_BEST_J2]
    j_start = j_best
    trial = spare_a if spare_a != ist[I_BEST_ROW] else spare_b
    for _ in range(steps):
        norm = 0.0
        for q in range(3):
            h = FD_STEPS[q]
            p[q] += h
            a0, a1, a2 = _clip(p[0], p[1], p[2], ref, ds, start, prm)
            jp = _evaluate(a0, a1, a2, ref, ds, start, prm, limits, lon, lon_info, cand, trial, obs_state, obs_cov,
                           obs_geom, obs_valid, obs_cache, obs_lanes, s2, n_obs, circle_offsets, weights,
                           mto_params, dcmm_params, rbuf, phi)[0]
            p[q] -= 2.0 * h
            a0, a1, a2 = _clip(p[0], p[1], p[2], ref, ds, start, prm)
            jm = _evaluate(a0, a1, a2, ref, ds, start, prm, limits, lon, lon_info, cand, trial, obs_state, obs_cov,
                           obs_geom, obs_valid, obs_cache, obs_lanes, s2, n_obs, circle_offsets, weights,
                           mto_params, dcmm_params, rbuf, phi)[0]
            p[q] += h
            if not (math.isfinite(jp) and math.isfinite(jm)):
                return j_start - j_best
            g[q] = (jp - jm) / 2.0          # derivative times h: a change of J2 per FD step
            norm += g[q] * g[q]
        norm = math.sqrt(norm)
        if norm <= 1e-12:
            break
        accepted = False
        alpha = 1.0
        for _ls in range(3):
            t0 = p[0] - alpha * FD_STEPS[0] * g[0] / norm
            t1 = p[1] - alpha * FD_STEPS[1] * g[1] / norm
            t2 = p[2] - alpha * FD_STEPS[2] * g[2] / norm
            t0, t1, t2 = _clip(t0, t1, t2, ref, ds, start, prm)
            j2, j1, s_mto = _evaluate(t0, t1, t2, ref, ds, start, prm, limits, lon, lon_info, cand, trial,
                                      obs_state, obs_cov, obs_geom, obs_valid, obs_cache, obs_lanes, s2,
                                      n_obs, circle_offsets, weights, mto_params, dcmm_params, rbuf, phi)
            if j2 < j_best:
                old = ist[I_BEST_ROW]
                ist[I_BEST_ROW] = trial
                ist[I_BEST] = -2
                trial = old if old == spare_a or old == spare_b else (spare_a if trial != spare_a else spare_b)
                acc[A_BEST_J2] = j2
                acc[A_BEST_J1] = j1
                acc[A_BEST_S_MTO] = s_mto
                for f in range(N_PHI):
                    acc[A_PHI + f] = phi[f]
                j_best = j2
                p[0] = t0
                p[1] = t1
                p[2] = t2
                accepted = True
                break
            alpha *= 0.5
        if not accepted:
            break
    return j_start - j_best


__all__ = ["refine", "FD_STEPS"]
