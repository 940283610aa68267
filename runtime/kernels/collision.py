"""Collision check of a candidate: ego covering circles vs each obstacle's rectangle at the same step (SPEC §5).

Exact circle-OBB distances (``geometry.ego_obstacle_clearance``) behind a cheap bounding-circle test: the
ego circles lie within ``ego_reach`` = max |offset| + r of the ego reference point and the obstacle rectangle
within its half-diagonal of its centre, so centres farther apart than the sum cannot touch. A clearance <= 0
(touching counts) is a collision. Conservative because the circles cover the ego rectangle.

Obstacle arrays as in layout.py; ``obs_bound`` float64 (K,) the half-diagonals sqrt(hl^2 + hw^2); ``obs_cache``
(K, n_steps, N_OBS_CACHE) the per-cycle obstacle cache (its OC_COS, OC_SIN: each obstacle's heading direction).
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.kernels._jit import JIT, njit
from mhhtof.runtime.kernels.geometry import ego_obstacle_clearance
from mhhtof.runtime.kernels.layout import (F_COS_THETA, F_SIN_THETA, F_THETA, F_X, F_Y, G_HALF_LENGTH, G_HALF_WIDTH,
                                           O_THETA, O_X, O_Y, OC_COS, OC_SIN)


@njit(**JIT)
def ego_reach(circle_offsets: np.ndarray, radius: float) -> float:
    """Radius [m] of a circle about the ego reference point that contains every covering circle."""
    reach = 0.0
    for k in range(circle_offsets.shape[0]):
        if abs(circle_offsets[k]) > reach:
            reach = abs(circle_offsets[k])
    return reach + radius


@njit(**JIT)
def candidate_collides(cand: np.ndarray, i: int, n_steps: int, obs_state: np.ndarray, obs_geom: np.ndarray,
                       obs_valid: np.ndarray, obs_bound: np.ndarray, obs_cache: np.ndarray, n_obs: int,
                       circle_offsets: np.ndarray, radius: float, reach: float) -> bool:
    """True when candidate i touches any live obstacle at any step (early exit at the first contact).

    The exact test is geometry.point_obb_signed_distance's box signed distance, written out here so that the
    trigonometry comes precomputed: the ego's heading direction from cand (F_COS_THETA, F_SIN_THETA, filled at
    generation) and the obstacle's from obs_cache (OC_COS, OC_SIN; cost_dcmm.prepare_obstacles, once per
    cycle). A test compares it with geometry.ego_obstacle_clearance. The cycle kernels test collisions with
    cost_dcmm.nearest_clearance (the same exact test without the early exit, vectorised, shared with OPP);
    a test checks that both agree.
    """
    n_c = circle_offsets.shape[0]
    for k in range(n_steps):
        x = cand[i, F_X, k]
        y = cand[i, F_Y, k]
        for j in range(n_obs):
            if obs_valid[j, k] == 0:
                continue
            ox = obs_state[j, k, O_X]
            oy = obs_state[j, k, O_Y]
            dx = x - ox
            dy = y - oy
            lim = reach + obs_bound[j]
            if dx * dx + dy * dy > lim * lim:
                continue
            hc = cand[i, F_COS_THETA, k]
            hs = cand[i, F_SIN_THETA, k]
            c = obs_cache[j, k, OC_COS]
            s = obs_cache[j, k, OC_SIN]
            hl = obs_geom[j, G_HALF_LENGTH]
            hw = obs_geom[j, G_HALF_WIDTH]
            for q in range(n_c):
                off = circle_offsets[q]
                px = dx + off * hc
                py = dy + off * hs
                qx = abs(c * px + s * py) - hl
                qy = abs(-s * px + c * py) - hw
                ex = qx if qx > 0.0 else 0.0
                ey = qy if qy > 0.0 else 0.0
                inside = qx if qx > qy else qy
                if inside > 0.0:
                    inside = 0.0
                if math.sqrt(ex * ex + ey * ey) + inside - radius <= 0.0:
                    return True
    return False


@njit(**JIT)
def candidate_min_clearance(cand: np.ndarray, i: int, n_steps: int, obs_state: np.ndarray, obs_geom: np.ndarray,
                            obs_valid: np.ndarray, n_obs: int, circle_offsets: np.ndarray,
                            radius: float) -> float:
    """Smallest ego-obstacle clearance [m] over all steps and live obstacles (inf when there are none)."""
    best = np.inf
    for k in range(n_steps):
        x = cand[i, F_X, k]
        y = cand[i, F_Y, k]
        th = cand[i, F_THETA, k]
        for j in range(n_obs):
            if obs_valid[j, k] == 0:
                continue
            c = ego_obstacle_clearance(x, y, th, circle_offsets, radius, obs_state[j, k, O_X],
                                       obs_state[j, k, O_Y], obs_state[j, k, O_THETA],
                                       obs_geom[j, G_HALF_LENGTH], obs_geom[j, G_HALF_WIDTH])
            if c < best:
                best = c
    return best


__all__ = ["ego_reach", "candidate_collides", "candidate_min_clearance"]
