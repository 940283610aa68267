"""Hard feasibility checks of a candidate (SPEC §5), with early exit.

A state k >= 1 is feasible when 0 <= v <= v_max, |a| <= a_max, |jerk| <= j_max, |kappa| <= kappa_max,
|yaw rate| <= omega_max, |v * yaw rate| <= a_lat_max (the lateral acceleration v^2 kappa; issue 8: the
yaw-rate bound alone let a car corner at 7-9 m/s^2), the ego's footprint stays inside the corridor
(each corner of the rectangle, and the middle of each side, inside the edges at its own arc length:
``corner_offsets`` and ``corridor_corners_ok``; the disc by its radius; for dtheta = 0 on a straight path with
constant edges this is SPEC §2's d_right + w/2 <= d <= d_left - w/2; widened to the start footprint when the
ego starts outside) and
1 - kappa_r d > 0 (the Frenet frame is regular). State 0 is the
measured (or continued) start state: it is not the planner's choice, so it is not checked; otherwise an ego
that is momentarily out of bounds (a hard braking, a metre out of its lane) would have no candidate at all.

One checker of the dynamic conditions, ``dynamics_ok_bounds`` (bounds hoisted by the caller); ``dynamics_ok``
reads them from a limits vector and ``low_speed_ok`` adds the low-speed mode's rules in front of it.
Generation (candidates.py) calls these per state while it writes the candidate and stops at the first violation:
the one place where a candidate is checked (the refinement regenerates its trials; tests compare generation's
codes with the NumPy reference).

Limits vector ``limits`` float64 (N_LIMITS,), indices ``LIM_*``. The Planner keeps two: the comfort limits of
the normal cluster and the physical ones of the emergency answers (profiles.py). An ego that starts beyond the
speed or acceleration limit (a scenario's initial speed above v_max, a measured hard braking) may stay as far
beyond it as it starts while it returns: the Planner raises LIM_V_MAX / LIM_A_MAX to the start's values for
that cycle, as the corridor is widened to the start offset.

Low-speed lateral mode (holonomic walker, a documented deviation from SPEC §3/§5, see planner.py): the
lateral quintic is in time and ``low_speed_ok`` replaces ``dynamics_ok`` (kappa and yaw rate unlimited below
LIM_TURN_V_MIN, lateral acceleration |d_ddot| <= a_lat_max added).
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.kernels._jit import JIT, njit

LIM_V_MAX = 0        # [m/s]
LIM_A_MAX = 1        # [m/s^2]
LIM_J_MAX = 2        # [m/s^3]
LIM_KAPPA_MAX = 3    # [1/m]
LIM_YAW_MAX = 4      # [rad/s]
LIM_HALF_WIDTH = 5   # ego half-width [m], subtracted from the corridor edges
LIM_LAT_TIME = 6     # 1.0: low-speed lateral mode this cycle (d(t), holonomic walker; candidates.py), 0.0: d(s)
LIM_TURN_V_MIN = 7   # low-speed lateral mode: below this speed kappa and yaw rate are not limited [m/s]
LIM_HALF_LENGTH = 8  # rectangle footprint half-length for the corridor check [m]; 0 = disc (radius = half-width)
LIM_A_LAT_MAX = 9    # lateral acceleration |v * yaw rate| [m/s^2]
N_LIMITS = 10



def limits_vector(v_max: float, a_max: float, j_max: float, kappa_max: float, yaw_rate_max: float,
                  half_width: float, a_lat_max: float = math.inf, half_length: float = 0.0,
                  turn_v_min: float = 0.0, lat_time: bool = False) -> np.ndarray:
    """A limits vector float64 (N_LIMITS,) (the one constructor: the Planner and the tests use it).

    half_length = 0 makes the corridor check a disc of radius half_width; lat_time switches on the low-speed
    lateral mode's rules (``low_speed_ok``), turn_v_min is that mode's speed below which kappa and yaw rate are
    not limited.
    """
    out = np.zeros(N_LIMITS)
    out[LIM_V_MAX] = v_max
    out[LIM_A_MAX] = a_max
    out[LIM_J_MAX] = j_max
    out[LIM_KAPPA_MAX] = kappa_max
    out[LIM_YAW_MAX] = yaw_rate_max
    out[LIM_HALF_WIDTH] = half_width
    out[LIM_LAT_TIME] = 1.0 if lat_time else 0.0
    out[LIM_TURN_V_MIN] = turn_v_min
    out[LIM_HALF_LENGTH] = half_length
    out[LIM_A_LAT_MAX] = a_lat_max
    return out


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
V_LATERAL = 9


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
def corner_offsets(tan_dtheta: float, cos_dtheta: float, inv_one_minus: float, kappa_r: float, half_length: float,
                   half_width: float):
    """Lateral offsets [m] from the reference point of the footprint's corners and side middles:
    (front left, rear left, middle left, front right, rear right, middle right), left positive, right as
    distances (positive to the right).

    The rectangle, rotated by dtheta (tan dtheta = d' / (1 - kappa_r d)) against the path: a front corner
    hl sin dtheta + hw cos dtheta to the left, a rear corner -hl sin dtheta + hw cos dtheta; the middle of a
    side hw cos dtheta. On the OUTER side of a bend the corners lie farther out as well: the path at offset d
    bends with kappa = kappa_r / (1 - kappa_r d), and the outer corners of a footprint aligned with a bend of
    radius R = 1 / kappa lie at radius sqrt((R + hw)^2 + hl^2) <= R + hw + hl^2 / (2 (R + hw)): the bulge
    hl^2 kappa / (2 (1 + hw kappa)) (0.32 m for the vehicle in a bend of radius 7 m; without it a car turning
    tightly at the lane's outer edge put a corner over the road boundary). The inner side is bounded by the
    middle of its edge, which the side-middle offset covers. A disc (half_length = 0): its radius
    (half_width) for all six. cos_dtheta = 1 / sqrt(1 + tan^2) and inv_one_minus = 1 / (1 - kappa_r d) come
    from the caller (generation has them).
    """
    if half_length <= 0.0:     # a disc: its radius all round
        return half_width, half_width, half_width, half_width, half_width, half_width
    sin_dt = tan_dtheta * cos_dtheta
    along = half_length * sin_dt
    across = half_width * cos_dtheta
    k = abs(kappa_r) * inv_one_minus
    bulge = 0.5 * half_length * half_length * k / (1.0 + half_width * k)
    bl = 0.0
    br = 0.0
    if kappa_r > 0.0:          # a left bend: the right side is the outer one
        br = bulge
    else:
        bl = bulge
    return (across + along + bl, across - along + bl, across,
            across - along + br, across + along + br, across)


@njit(inline="always", **JIT)
def start_excess(d0: float, offset0: float, edge0: float, left: bool) -> float:
    """The bound a point of the start footprint allows on its side: d0 + offset0 (left) or d0 - offset0 (right)
    when the point starts beyond its edge edge0 (the ego may keep it that far out while it returns), else
    -inf (left) / +inf (right), which widens nothing (``corridor_corners_ok``)."""
    if left:
        p = d0 + offset0
        return p if p > edge0 + EPS else -math.inf
    p = d0 - offset0
    return p if p < edge0 - EPS else math.inf


@njit(inline="always", **JIT)
def corridor_corners_ok(d: float, fl: float, rl: float, ml: float, fr: float, rr: float, mr: float,
                        d_left: float, d_left_ahead: float, d_left_behind: float, d_right: float,
                        d_right_ahead: float, d_right_behind: float, half_width: float,
                        fl_out: float, rl_out: float, ml_out: float, fr_out: float, rr_out: float,
                        mr_out: float) -> int:
    """Corridor condition of one state, each corner against the edge at its own arc length.

    (fl .. mr): ``corner_offsets`` of the state; the front corners are checked against the edges half a
    length ahead (rows R_D_*_AHEAD), the rear ones against the edges behind, the side middles against the
    edges at the reference point. A corridor whose edges move in ahead of the car (a road narrowing after a
    turn) then catches the front corner the middle's edge missed (BEL_Leuven-19_1), and a car steering back
    from an edge that converges behind it is not blamed for a rear corner that is still where the corridor
    is wide. With constant edges this is the footprint's largest lateral extent on each side against the
    edges at the reference point, the check before the corners were placed.

    (fl_out .. mr_out): ``start_excess`` of the same points of the start footprint: a point that STARTS beyond
    its edge may stay as far out as it starts while it returns, unless the corridor is narrower than the ego.
    A point that starts inside gets no widening, so an edge that moves in ahead is kept even where it passes
    the ego's start offset (before, every state was widened to the start footprint, which let a car hold its
    offset into a narrowing and graze the road boundary).
    """
    fl_hi = d_left_ahead
    rl_hi = d_left_behind
    ml_hi = d_left
    fr_lo = d_right_ahead
    rr_lo = d_right_behind
    mr_lo = d_right
    if d_left - d_right >= 2.0 * half_width:
        fl_hi = max(fl_hi, fl_out)
        rl_hi = max(rl_hi, rl_out)
        ml_hi = max(ml_hi, ml_out)
        fr_lo = min(fr_lo, fr_out)
        rr_lo = min(rr_lo, rr_out)
        mr_lo = min(mr_lo, mr_out)
    if not (d + fl <= fl_hi + EPS and d + rl <= rl_hi + EPS and d + ml <= ml_hi + EPS   # NaN fails too
            and d - fr >= fr_lo - EPS and d - rr >= rr_lo - EPS and d - mr >= mr_lo - EPS):
        return V_CORRIDOR
    return OK


@njit(inline="always", **JIT)
def dynamics_ok(v: float, a: float, jerk: float, kappa: float, yaw_rate: float, limits: np.ndarray) -> int:
    """Violation code of the dynamic conditions of one state (``dynamics_ok_bounds`` with the bounds of a limits
    vector). NaN fails every comparison: V_NONFINITE."""
    return dynamics_ok_bounds(v, a, jerk, kappa, yaw_rate, limits[LIM_V_MAX] + EPS, limits[LIM_A_MAX] + EPS,
                              limits[LIM_J_MAX] + EPS, limits[LIM_KAPPA_MAX] + EPS, limits[LIM_YAW_MAX] + EPS,
                              limits[LIM_A_LAT_MAX] + EPS)


@njit(inline="always", **JIT)
def dynamics_ok_bounds(v: float, a: float, jerk: float, kappa: float, yaw_rate: float, v_hi: float, a_hi: float,
                       j_hi: float, kappa_hi: float, yaw_hi: float, a_lat_hi: float) -> int:
    """The one checker of the dynamic conditions, with the bounds given (each = limit + EPS): for a loop that
    hoists them (the limits vector is re-read after every store otherwise, since LLVM cannot rule out that it
    aliases the candidate being written). The first violated condition is reported, in this order: speed,
    acceleration, curvature, yaw rate, lateral acceleration, jerk."""
    if not (v >= -EPS and v <= v_hi):
        return V_SPEED if v == v else V_NONFINITE
    if not (abs(a) <= a_hi):
        return V_ACCEL if a == a else V_NONFINITE
    if not (abs(kappa) <= kappa_hi):
        return V_KAPPA if kappa == kappa else V_NONFINITE
    if not (abs(yaw_rate) <= yaw_hi):
        return V_YAW if yaw_rate == yaw_rate else V_NONFINITE
    if not (abs(v * yaw_rate) <= a_lat_hi):
        return V_LATERAL
    if not (abs(jerk) <= j_hi):
        return V_JERK if jerk == jerk else V_NONFINITE
    return OK


@njit(inline="always", **JIT)
def low_speed_ok(v: float, a: float, jerk: float, kappa: float, yaw_rate: float, d_ddot: float,
                 limits: np.ndarray) -> int:
    """Dynamic conditions in the low-speed lateral mode (a holonomic walker, lateral quintic in time).

    First the lateral acceleration in the path frame |d_ddot| <= a_lat_max (a sidestep is an acceleration
    the tangential a does not see when the walker also moves forward), then ``dynamics_ok`` with curvature
    and yaw rate (and so v * yaw rate) limited only at v >= limits[LIM_TURN_V_MIN]: at walking pace and below,
    the direction of motion may turn on the spot (kappa = omega / v is unbounded as v -> 0 and means nothing
    for a walker that steps sideways).
    """
    if not (abs(d_ddot) <= limits[LIM_A_LAT_MAX] + EPS):
        return V_LATERAL if d_ddot == d_ddot else V_NONFINITE
    if v < limits[LIM_TURN_V_MIN]:
        kappa = 0.0
        yaw_rate = 0.0
    return dynamics_ok(v, a, jerk, kappa, yaw_rate, limits)


__all__ = ["corridor_ok", "corner_offsets", "corridor_corners_ok", "start_excess", "limits_vector", "dynamics_ok", "dynamics_ok_bounds", "low_speed_ok",
           "EPS", "N_LIMITS"] + [n for n in dir() if n.startswith(("LIM_", "V_"))] + ["OK"]
