"""Ego reach and the chosen candidate's clearance (SPEC §5): ego covering circles vs obstacle rectangles.

The collision test of the planner is ``cost_dcmm.nearest_clearance`` (exact circle-box clearance <= 0 at the
same step, vectorised, shared with OPP); both it and ``candidate_min_clearance`` here evaluate the one box
distance of ``geometry.box_distance_parts``. ``ego_reach`` = max |offset| + r bounds the ego circles about the
ego reference point (the obstacle filter's ego radius). Conservative because the circles cover the ego
rectangle.

Obstacle arrays as in layout.py.
"""

from __future__ import annotations

import numpy as np

from mhhtof.runtime.kernels._jit import JIT, njit
from mhhtof.runtime.kernels.geometry import ego_obstacle_clearance
from mhhtof.runtime.kernels.layout import F_THETA, F_X, F_Y, G_HALF_LENGTH, G_HALF_WIDTH, O_THETA, O_X, O_Y


@njit(**JIT)
def ego_reach(circle_offsets: np.ndarray, radius: float) -> float:
    """Radius [m] of a circle about the ego reference point that contains every covering circle."""
    reach = 0.0
    for k in range(circle_offsets.shape[0]):
        if abs(circle_offsets[k]) > reach:
            reach = abs(circle_offsets[k])
    return reach + radius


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


__all__ = ["ego_reach", "candidate_min_clearance"]
