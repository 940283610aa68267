"""Hard feasibility checks of a candidate (SPEC §5), with early exit.

A state k >= 1 is feasible when 0 <= v <= v_max, |a| <= a_max, |jerk| <= j_max, |kappa| <= kappa_max,
|yaw rate| <= omega_max, the ego's footprint stays inside the corridor (d_right <= d - ext, d + ext <= d_left
with ext = half_length |sin dtheta| + half_width cos dtheta for the rectangle, the radius for the disc;
for dtheta = 0 this is SPEC §2's d_right + w/2 <= d <= d_left - w/2; widened to the start footprint when the
ego starts outside; ``corridor_footprint_ok``, used by generation and ``candidate_violation``) and
1 - kappa_r d > 0 (the Frenet frame is regular). State 0 is the
measured (or continued) start state: it is not the planner's choice, so it is not checked; otherwise an ego
that is momentarily out of bounds (a hard braking, a metre out of its lane) would have no candidate at all.

Generation calls ``corridor_ok`` and ``dynamics_ok`` per state while it writes the candidate and stops at the
first violation; ``candidate_violation`` re-checks a finished candidate (tests, refinement).

Limits vector ``limits`` float64 (N_LIMITS,), indices ``LIM_*`` (a vector of only the first N_LIMITS_BASE
entries is accepted: low-speed lateral mode off).

Low-speed lateral mode (holonomic walker, a documented deviation from SPEC §3/§5, see planner.py): the
lateral quintic is in time and ``low_speed_ok`` replaces ``dynamics_ok`` (kappa and yaw rate unlimited below
LIM_TURN_V_MIN, lateral acceleration |d_ddot| <= a_max added).
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.kernels._jit import JIT, njit
from mhhtof.runtime.kernels.layout import (F_A, F_D, F_D_DD, F_D_LEFT, F_D_P, F_D_RIGHT, F_JERK, F_KAPPA, F_V,
                                           F_YAW_RATE)

LIM_V_MAX = 0        # [m/s]
LIM_A_MAX = 1        # [m/s^2]
LIM_J_MAX = 2        # [m/s^3]
LIM_KAPPA_MAX = 3    # [1/m]
LIM_YAW_MAX = 4      # [rad/s]
LIM_HALF_WIDTH = 5   # ego half-width [m], subtracted from the corridor edges
LIM_LAT_TIME = 6     # 1.0: low-speed lateral mode this cycle (d(t), holonomic walker; candidates.py), 0.0: d(s)
LIM_TURN_V_MIN = 7   # low-speed lateral mode: below this speed kappa and yaw rate are not limited [m/s]
LIM_HALF_LENGTH = 8  # rectangle footprint half-length for the corridor check [m]; 0 = disc (radius = half-width)
N_LIMITS = 9
#: Entries a limits vector must have; shorter ones (the first six) mean the low-speed mode is off.
N_LIMITS_BASE = 6

#: Rounding slack of the checks (a quartic ending at v = 0 may dip to -1e-15 m/s).
EPS = 1e-9

# Violation codes (0 = feasible); the first violated condition is reported.
OK = 0
V_SPEED = 1
V_ACCEL = 2
V_JERK = 3
V_KAPPA = 4
V_YAW = 5
V_CORRIDOR = 6
V_FRAME = 7
V_NONFINITE = 8


@njit(inline="always", **JIT)   # called per state in generation: inlined, no call overhead
def corridor_ok(d: float, d_left: float, d_right: float, one_minus_kappa_d: float, half_width: float,
                d_start: float) -> int:
    """Violation code of the lateral conditions of one state (corridor, 1 - kappa_r d > 0).

    An ego that starts outside the shrunk corridor (d_start beyond an edge) may stay as far out as it starts
    while it returns: the bound on that side is widened to d_start. Without this an ego a few centimetres
    over the edge would have no candidate at all and could never recover. A corridor narrower than the ego
    (shrunk edges crossed) is not widened.
    """
    if not (one_minus_kappa_d > 0.0):
        return V_FRAME
    hi = d_left - half_width
    lo = d_right + half_width
    if hi >= lo:                  # a corridor narrower than the ego stays empty (no candidate fits)
        if d_start > hi:
            hi = d_start
        if d_start < lo:
            lo = d_start
    if not (d <= hi + EPS and d >= lo - EPS):   # NaN fails too
        return V_CORRIDOR
    return OK


@njit(inline="always", **JIT)
def _lateral_extent(d_prime: float, one_minus_kappa_d: float, half_length: float, half_width: float) -> float:
    """hl |sin dtheta| + hw cos dtheta with tan dtheta = d' / (1 - kappa_r d); hw when hl = 0 (disc)."""
    if half_length <= 0.0 or not (one_minus_kappa_d > 1e-9):
        return half_width
    t = d_prime / one_minus_kappa_d
    c = 1.0 / math.sqrt(1.0 + t * t)
    return half_length * abs(t) * c + half_width * c


@njit(inline="always", **JIT)
def corridor_footprint_ok(d: float, ext: float, d_left: float, d_right: float, half_width: float,
                          d_start: float, ext_start: float) -> int:
    """Corridor condition of one state with the footprint's lateral extent (the frame check is separate).

    ext: half the footprint's extent along the path normal at this state; for the rectangle profile
    ext = half_length |sin dtheta| + half_width cos dtheta (dtheta = heading relative to the path), for the
    disc the radius. The footprint [d - ext, d + ext] must lie within [d_right, d_left]: for dtheta = 0 this is
    SPEC §2's "edges minus the ego half-width" exactly (d_right + w/2 <= d <= d_left - w/2). An ego whose
    footprint starts beyond an edge (d_start +- ext_start) may stay as far out as it starts while it returns
    (as ``corridor_ok``); a corridor narrower than the ego (d_left - d_right < 2 half_width) is not widened.
    """
    hi = d_left
    lo = d_right
    if d_left - d_right >= 2.0 * half_width:
        if d_start + ext_start > hi:
            hi = d_start + ext_start
        if d_start - ext_start < lo:
            lo = d_start - ext_start
    if not (d + ext <= hi + EPS and d - ext >= lo - EPS):   # NaN fails too
        return V_CORRIDOR
    return OK


@njit(inline="always", **JIT)
def dynamics_ok(v: float, a: float, jerk: float, kappa: float, yaw_rate: float, limits: np.ndarray) -> int:
    """Violation code of the dynamic conditions of one state. NaN fails every comparison: V_NONFINITE."""
    return dynamics_ok_bounds(v, a, jerk, kappa, yaw_rate, limits[LIM_V_MAX] + EPS, limits[LIM_A_MAX] + EPS,
                              limits[LIM_J_MAX] + EPS, limits[LIM_KAPPA_MAX] + EPS, limits[LIM_YAW_MAX] + EPS)


@njit(inline="always", **JIT)
def dynamics_ok_bounds(v: float, a: float, jerk: float, kappa: float, yaw_rate: float, v_hi: float, a_hi: float,
                       j_hi: float, kappa_hi: float, yaw_hi: float) -> int:
    """``dynamics_ok`` with the bounds given (each = limit + EPS), in ``turn_jerk_ok``'s order for the last
    three: for a loop that hoists them (the limits vector is re-read after every store otherwise, since
    LLVM cannot rule out that it aliases the candidate being written)."""
    if not (v >= -EPS and v <= v_hi):
        return V_SPEED if v == v else V_NONFINITE
    if not (abs(a) <= a_hi):
        return V_ACCEL if a == a else V_NONFINITE
    if not (abs(kappa) <= kappa_hi):
        return V_KAPPA if kappa == kappa else V_NONFINITE
    if not (abs(yaw_rate) <= yaw_hi):
        return V_YAW if yaw_rate == yaw_rate else V_NONFINITE
    if not (abs(jerk) <= j_hi):
        return V_JERK if jerk == jerk else V_NONFINITE
    return OK


@njit(inline="always", **JIT)
def turn_jerk_ok(jerk: float, kappa: float, yaw_rate: float, limits: np.ndarray) -> int:
    """Violation code of the curvature, yaw-rate and jerk conditions of one state."""
    if not (abs(kappa) <= limits[LIM_KAPPA_MAX] + EPS):
        return V_KAPPA if kappa == kappa else V_NONFINITE
    if not (abs(yaw_rate) <= limits[LIM_YAW_MAX] + EPS):
        return V_YAW if yaw_rate == yaw_rate else V_NONFINITE
    if not (abs(jerk) <= limits[LIM_J_MAX] + EPS):
        return V_JERK if jerk == jerk else V_NONFINITE
    return OK


@njit(**JIT)
def candidate_violation(cand: np.ndarray, i: int, n_steps: int, one_minus: np.ndarray, limits: np.ndarray) -> int:
    """First violation code over states 1..n_steps-1 of a finished candidate i (0 = feasible); the corridor is
    widened to the candidate's start offset (corridor_ok). In the low-speed lateral mode (limits[LIM_LAT_TIME])
    the rules of ``low_speed_ok`` apply.

    one_minus (n_steps,): 1 - kappa_r(s(t)) d(t) for that candidate (the caller knows kappa_r).
    """
    hw = limits[LIM_HALF_WIDTH]
    lat_time = limits.shape[0] > LIM_LAT_TIME and limits[LIM_LAT_TIME] != 0.0
    hl = limits[LIM_HALF_LENGTH] if limits.shape[0] > LIM_HALF_LENGTH else 0.0
    ext0 = _lateral_extent(cand[i, F_D_P, 0], one_minus[0], hl, hw)
    for k in range(1, n_steps):
        if not (one_minus[k] > 0.0):
            return V_FRAME
        code = corridor_footprint_ok(cand[i, F_D, k], _lateral_extent(cand[i, F_D_P, k], one_minus[k], hl, hw),
                                     cand[i, F_D_LEFT, k], cand[i, F_D_RIGHT, k], hw, cand[i, F_D, 0], ext0)
        if code != OK:
            return code
        if lat_time:
            code = low_speed_ok(cand[i, F_V, k], cand[i, F_A, k], cand[i, F_JERK, k], cand[i, F_KAPPA, k],
                                cand[i, F_YAW_RATE, k], cand[i, F_D_DD, k], limits)
        else:
            code = dynamics_ok(cand[i, F_V, k], cand[i, F_A, k], cand[i, F_JERK, k], cand[i, F_KAPPA, k],
                               cand[i, F_YAW_RATE, k], limits)
        if code != OK:
            return code
    return OK


@njit(inline="always", **JIT)
def low_speed_ok(v: float, a: float, jerk: float, kappa: float, yaw_rate: float, d_ddot: float,
                 limits: np.ndarray) -> int:
    """Dynamic conditions in the low-speed lateral mode (a holonomic walker, lateral quintic in time).

    Speed, tangential acceleration and jerk as ``dynamics_ok``; in addition the lateral acceleration
    |d_ddot| <= a_max (a sidestep is an acceleration the tangential a does not see when the walker also moves
    forward). Curvature and yaw rate are limited only at v >= limits[LIM_TURN_V_MIN]: at walking pace and
    below, the direction of motion may turn on the spot (kappa = omega / v is unbounded as v -> 0 and means
    nothing for a walker that steps sideways).
    """
    if not (v >= -EPS and v <= limits[LIM_V_MAX] + EPS):
        return V_SPEED if v == v else V_NONFINITE
    if not (abs(a) <= limits[LIM_A_MAX] + EPS):
        return V_ACCEL if a == a else V_NONFINITE
    if not (abs(d_ddot) <= limits[LIM_A_MAX] + EPS):
        return V_ACCEL if d_ddot == d_ddot else V_NONFINITE
    if v < limits[LIM_TURN_V_MIN]:
        kappa = 0.0
        yaw_rate = 0.0
    return turn_jerk_ok(jerk, kappa, yaw_rate, limits)


__all__ = ["corridor_ok", "corridor_footprint_ok", "LIM_HALF_LENGTH", "dynamics_ok", "dynamics_ok_bounds", "turn_jerk_ok", "low_speed_ok", "candidate_violation", "LIM_LAT_TIME",
           "LIM_TURN_V_MIN", "N_LIMITS_BASE", "LIM_V_MAX", "LIM_A_MAX", "LIM_J_MAX",
           "LIM_KAPPA_MAX", "LIM_YAW_MAX", "LIM_HALF_WIDTH", "N_LIMITS", "EPS"]
