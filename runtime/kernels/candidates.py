"""Generation of the candidate cluster (SPEC §3, §4): longitudinal profiles and full candidates.

Sharing. The longitudinal profile s(t) depends only on (T, s_dot_T) (or the stop target), so it is computed
once per profile together with the reference geometry at s(t) (``lon``, one row per profile, fields ``L_*``)
and every candidate of that profile only adds its lateral quintic d(sigma) and the Frenet -> Cartesian
step (SPEC §4; the reference point, its sine and cosine come from ``lon``). No atan2: with 1 - kappa_r d > 0
(checked first) cos(dtheta) = 1 / sqrt(1 + tan^2) and dtheta = atan(tan). The speed keeps the sign of s_dot
(v = s_dot (1 - kappa_r d) / cos(dtheta)), so a profile that reverses along the path has v < 0 and fails
the check 0 <= v (SPEC §5).

Every candidate is extended to the horizon (SPEC §3): for t > T, s_dot = s_dot_T, s_ddot = 0, d = d_T.
Jerk is the backward difference of the tangential acceleration, jerk[k] = (a[k] - a[k-1]) / dt, and
jerk[0] = jerk[1].

``generate_candidate`` writes every field of ``cand[i]`` while checking feasibility state by state
(feasibility.py) and stops at the first violation: the return code is 0 for a feasible candidate. The
heading's atan is taken in a second pass over a finished candidate only (an infeasible one never pays it).
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.kernels._jit import JIT, njit
from mhhtof.runtime.kernels.feasibility import (EPS, LIM_A_LAT_MAX, LIM_A_MAX, LIM_HALF_LENGTH, LIM_HALF_WIDTH, LIM_J_MAX,
                                                LIM_KAPPA_MAX, LIM_LAT_TIME, LIM_V_MAX, LIM_YAW_MAX, OK, V_FRAME,
                                                corner_offsets, corridor_corners_ok, corridor_ok, dynamics_ok_bounds, start_excess,
                                                low_speed_ok)
from mhhtof.runtime.kernels.frenet import corner_edges_at, frame_at
from mhhtof.runtime.kernels.layout import (
    F_A, F_A_LAT, F_COS_THETA, F_D, F_D_D, F_D_DD, F_D_DDD, F_D_LEFT, F_D_P, F_D_PP, F_D_PPP, F_D_RIGHT, F_JERK, F_KAPPA,
    F_S, F_S_D, F_S_DD, F_S_DDD, F_SIN_THETA, F_T, F_THETA, F_V, F_X, F_Y, F_YAW_RATE, FS_D, FS_D_P, FS_D_PP,
    FS_S, FS_S_D, FS_S_DD,
)
from mhhtof.runtime.kernels.polynomials import (jerk_squared_integral_tuple, lateral_tuple, poly_eval_tuple,
                                                quartic_tuple, quintic_tuple)

# --- longitudinal profile fields: lon float64 (n_lon, n_steps, N_LON), one step's fields contiguous --------
L_S = 0
L_S_D = 1
L_S_DD = 2
L_S_DDD = 3
L_RX = 4      # reference point at s(t)
L_RY = 5
L_RTHETA = 6
L_RSIN = 7    # sin / cos of the reference heading
L_RCOS = 8
L_RKAPPA = 9
L_RDKAPPA = 10
L_DLEFT = 11  # corridor edges at s(t)
L_DRIGHT = 12
L_T_END = 13  # the profile's end time T [s] (step 0 only; the low-speed lateral mode's d(t) ends at T)
L_DLEFT_AHEAD = 14    # corridor edges the footprint's front / rear corners see at s(t) (frenet.corner_edges_at)
L_DLEFT_BEHIND = 15
L_DRIGHT_AHEAD = 16
L_DRIGHT_BEHIND = 17
N_LON = 18

# --- per-profile scalars: lon_info float64 (n_lon, N_LON_INFO) -----------------------------------
LI_T = 0        # end time T [s]
LI_V_END = 1    # s_dot_T [m/s]
LI_ARC = 2      # S = s(T) - s0 [m], the lateral quintic's arc length
LI_J_S = 3      # J_s = k_j int s'''^2 dt + k_T T + k_v (s_dot_T - v_desired)^2 (SPEC §7)
LI_KIND = 4     # 0 velocity keeping (quartic), 1 stop at a fixed position (quintic)
LI_S_END = 5    # s(T) [m]
N_LON_INFO = 6

KIND_VELOCITY = 0
KIND_STOP = 1


@njit(**JIT)
def atan_small(x: float) -> float:
    """atan(x): Taylor series for |x| <= 0.25 (12 terms, truncation error < 1e-16), libm otherwise.

    The heading offset from the path, atan(d' / (1 - kappa_r d)), is almost always small; the series is a
    dozen fused multiply-adds where libm's atan costs several times that (measured: the atan pass was ~20 %
    of generating a feasible candidate).
    """
    if abs(x) > 0.25:
        return math.atan(x)
    x2 = x * x
    p = -1.0 / 23.0
    p = 1.0 / 21.0 + x2 * p
    p = -1.0 / 19.0 + x2 * p
    p = 1.0 / 17.0 + x2 * p
    p = -1.0 / 15.0 + x2 * p
    p = 1.0 / 13.0 + x2 * p
    p = -1.0 / 11.0 + x2 * p
    p = 1.0 / 9.0 + x2 * p
    p = -1.0 / 7.0 + x2 * p
    p = 1.0 / 5.0 + x2 * p
    p = -1.0 / 3.0 + x2 * p
    p = 1.0 + x2 * p
    return x * p


@njit(**JIT)
def store_frame(lon: np.ndarray, l: int, k: int, ref: np.ndarray, ds: float, s: float) -> None:
    """The reference frame at s into lon[l, k, L_RX:L_DRIGHT + 1] (frenet.frame_at)."""
    x, y, th, sn, c, kap, dkap, dl, dr = frame_at(ref, ds, s)
    row = lon[l, k]          # a row view: one index computation instead of one per store
    row[L_RX] = x
    row[L_RY] = y
    row[L_RTHETA] = th
    row[L_RSIN] = sn
    row[L_RCOS] = c
    row[L_RKAPPA] = kap
    row[L_RDKAPPA] = dkap
    row[L_DLEFT] = dl
    row[L_DRIGHT] = dr
    row[L_DLEFT_AHEAD], row[L_DLEFT_BEHIND], row[L_DRIGHT_AHEAD], row[L_DRIGHT_BEHIND] = corner_edges_at(ref, ds, s)


@njit(**JIT)
def generate_lon(lon: np.ndarray, lon_info: np.ndarray, l: int, kind: int, T: float, v_end: float,
                 s_stop: float, start: np.ndarray, ref: np.ndarray, ds: float, dt: float, n_steps: int,
                 k_j: float, k_t: float, k_v: float, v_desired: float, rbuf: np.ndarray) -> None:
    """Longitudinal profile l: quartic to (v_end, 0) at T, or (KIND_STOP) quintic to (s_stop, 0, 0) at T.

    start (N_FRENET,) the Frenet start state; rbuf (N_REF_FIELDS,) scratch for the reference look-up.
    """
    s0 = start[FS_S]
    if kind == KIND_STOP:
        v_end = 0.0
        c0, c1, c2, c3, c4, c5 = quintic_tuple(s0, start[FS_S_D], start[FS_S_DD], s_stop, 0.0, 0.0, T)
    else:
        c0, c1, c2, c3, c4, c5 = quartic_tuple(s0, start[FS_S_D], start[FS_S_DD], v_end, 0.0, T)
    s_end = poly_eval_tuple(c0, c1, c2, c3, c4, c5, T)[0]
    for k in range(n_steps):
        t = k * dt
        if t <= T:
            s, sd, sdd, sddd = poly_eval_tuple(c0, c1, c2, c3, c4, c5, t)
        else:
            s = s_end + v_end * (t - T)
            sd = v_end
            sdd = 0.0
            sddd = 0.0
        # the frame at s(t), written here rather than through store_frame (measured: 2.5x faster than a call,
        # and still 3 % of the 800-candidate cycle faster than store_frame inlined)
        x, y, th, sn, c, kap, dkap, dl, dr = frame_at(ref, ds, s)
        row = lon[l, k]
        row[L_S] = s
        row[L_S_D] = sd
        row[L_S_DD] = sdd
        row[L_S_DDD] = sddd
        row[L_RX] = x
        row[L_RY] = y
        row[L_RTHETA] = th
        row[L_RSIN] = sn
        row[L_RCOS] = c
        row[L_RKAPPA] = kap
        row[L_RDKAPPA] = dkap
        row[L_DLEFT] = dl
        row[L_DRIGHT] = dr
        row[L_DLEFT_AHEAD], row[L_DLEFT_BEHIND], row[L_DRIGHT_AHEAD], row[L_DRIGHT_BEHIND] = corner_edges_at(
            ref, ds, s)
    lon[l, 0, L_T_END] = T
    dv = v_end - v_desired
    lon_info[l, LI_T] = T
    lon_info[l, LI_V_END] = v_end
    lon_info[l, LI_ARC] = s_end - s0
    lon_info[l, LI_J_S] = k_j * jerk_squared_integral_tuple(c3, c4, c5, T) + k_t * T + k_v * dv * dv
    lon_info[l, LI_KIND] = kind
    lon_info[l, LI_S_END] = s_end


#: Low-speed lateral mode: below this speed [m/s] the direction of motion is undefined and kept.
_V_HEADING_MIN = 1e-3


@njit(**JIT)
def generate_candidate_time(cand: np.ndarray, i: int, lon: np.ndarray, l: int, d_end: float, start: np.ndarray,
                            dt: float, n_steps: int, limits: np.ndarray, check: bool):
    """Low-speed lateral mode (holonomic walker; Werling et al. 2010, low-speed case): candidate i =
    longitudinal profile l + lateral quintic IN TIME d(t) from (d0, d_dot0, d_ddot0) to (d_end, 0, 0) at the
    profile's T (lon[l, 0, L_T_END]); d = d_end after T. Here start[FS_D_P], start[FS_D_PP] hold the TIME
    derivatives d_dot0, d_ddot0 (the Planner converts). Returns (code, integral of the lateral jerk^2 dt).

    Frenet -> Cartesian from the velocity in the path frame, u = s_dot (1 - kappa_r d) along the tangent and
    d_dot along the normal (the frame turns at kappa_r s_dot): v = |(u, d_dot)|, heading = theta_r +
    atan2(d_dot, u) (kept from the previous state when v < 1e-3 m/s; leading states at rest take the first
    defined heading), tangential a = (u u_dot + d_dot d_ddot) / v with u_dot = s_ddot (1 - kappa_r d) -
    s_dot (kappa_r' s_dot d + kappa_r d_dot) (|acceleration| at v = 0), yaw rate = kappa_r s_dot +
    (u d_ddot - d_dot u_dot) / v^2, kappa = yaw rate / v (both 0 at rest). F_D_P holds the geometric slope
    (1 - kappa_r d) tan(dtheta), F_D_PP and F_D_PPP are 0 (d(s) is not defined at rest). Feasibility:
    feasibility.low_speed_ok.
    """
    d0 = start[FS_D]
    T = lon[l, 0, L_T_END]
    if T < dt:
        T = dt
    b0, b1, b2, b3, b4, b5 = quintic_tuple(d0, start[FS_D_P], start[FS_D_PP], d_end, 0.0, 0.0, T)
    lat_jerk = jerk_squared_integral_tuple(b3, b4, b5, T)
    hw = limits[LIM_HALF_WIDTH]
    a_prev = 0.0
    first_moving = -1
    dth_prev = 0.0
    for k in range(n_steps):
        t = k * dt
        s = lon[l, k, L_S]
        sd = lon[l, k, L_S_D]
        sdd = lon[l, k, L_S_DD]
        sddd = lon[l, k, L_S_DDD]
        if t < T:
            d, dd, ddd, dddd = poly_eval_tuple(b0, b1, b2, b3, b4, b5, t)
        else:
            d = d_end
            dd = 0.0
            ddd = 0.0
            dddd = 0.0
        rk = lon[l, k, L_RKAPPA]
        one_minus = 1.0 - rk * d
        d_left = lon[l, k, L_DLEFT]
        d_right = lon[l, k, L_DRIGHT]
        if check and k > 0:
            code = corridor_ok(d, d_left, d_right, one_minus, hw, d0)
            if code != OK:
                return code, lat_jerk
        u = sd * one_minus
        u_dot = sdd * one_minus - sd * (lon[l, k, L_RDKAPPA] * sd * d + rk * dd)
        v = math.sqrt(u * u + dd * dd)
        if v >= _V_HEADING_MIN:
            a = (u * u_dot + dd * ddd) / v
            yaw = rk * sd + (u * ddd - dd * u_dot) / (v * v)
            kappa = yaw / v
            dth = math.atan2(dd, u)
            if first_moving < 0:
                first_moving = k
        else:
            # at rest: the speed can only grow, at the magnitude of the acceleration
            ax = u_dot - dd * rk * sd
            ay = u * rk * sd + ddd
            a = math.sqrt(ax * ax + ay * ay)
            yaw = 0.0
            kappa = 0.0
            dth = dth_prev
        dth_prev = dth
        if k == 0:
            jerk = 0.0
        else:
            jerk = (a - a_prev) * (1.0 / dt)
        a_prev = a
        if check and k > 0:
            code = low_speed_ok(v, a, jerk, kappa, yaw, ddd, limits)
            if code != OK:
                return code, lat_jerk
        if k == 1:
            cand[i, F_JERK, 0] = jerk
        cand[i, F_S, k] = s
        cand[i, F_S_D, k] = sd
        cand[i, F_S_DD, k] = sdd
        cand[i, F_S_DDD, k] = sddd
        cand[i, F_D, k] = d
        cand[i, F_D_D, k] = dd
        cand[i, F_D_DD, k] = ddd
        cand[i, F_D_DDD, k] = dddd
        cand[i, F_D_P, k] = one_minus * math.tan(dth) if abs(dth) < 1.5 else 0.0
        cand[i, F_D_PP, k] = 0.0
        cand[i, F_D_PPP, k] = 0.0
        cand[i, F_X, k] = lon[l, k, L_RX] - lon[l, k, L_RSIN] * d
        cand[i, F_Y, k] = lon[l, k, L_RY] + lon[l, k, L_RCOS] * d
        cand[i, F_THETA, k] = dth             # heading offset; absolute heading below
        cand[i, F_V, k] = v
        cand[i, F_A, k] = a
        cand[i, F_KAPPA, k] = kappa
        cand[i, F_YAW_RATE, k] = yaw
        cand[i, F_A_LAT, k] = v * yaw
        cand[i, F_JERK, k] = jerk
        cand[i, F_T, k] = t
        cand[i, F_D_LEFT, k] = d_left
        cand[i, F_D_RIGHT, k] = d_right
    if n_steps == 1:
        cand[i, F_JERK, 0] = 0.0
    lead = cand[i, F_THETA, first_moving] if first_moving >= 0 else 0.0
    for k in range(n_steps):
        dth = lead if (first_moving < 0 or k < first_moving) else cand[i, F_THETA, k]
        th = lon[l, k, L_RTHETA] + dth
        cand[i, F_THETA, k] = th
        cand[i, F_COS_THETA, k] = math.cos(th)
        cand[i, F_SIN_THETA, k] = math.sin(th)
    return OK, lat_jerk


@njit(inline="always", **JIT)
def generate_candidate(cand: np.ndarray, i: int, lon: np.ndarray, l: int, arc: float, d_end: float,
                       start: np.ndarray, dt: float, n_steps: int, limits: np.ndarray, check: bool):
    """Candidate i = longitudinal profile l + lateral quintic to (d_end, 0, 0) over arc length ``arc``.

    Writes every field of cand[i] (layout.py). With ``check`` it stops at the first infeasible state
    (k >= 1) and returns its violation code; 0 = feasible (or not checked). Second return value: the
    exact integral of d'''(sigma)^2 over [0, arc] (J_d's jerk term).
    """
    return generate_candidate_fields(cand, i, lon, l, arc, d_end, start, dt, n_steps, limits, check, True)


#: The fields a lean row (``generate_candidate_fields`` with all_fields=False) writes: what stage 2 reads (the
#: clearance, RFP and SC need the position and heading direction; VO, SC the speed; AE the acceleration; JM the
#: jerk) and stage 1 without the MTO cost does not read a row at all. The fused schedule regenerates the chosen
#: candidate with every field.
LEAN_FIELDS = (F_X, F_Y, F_COS_THETA, F_SIN_THETA, F_V, F_A, F_A_LAT, F_JERK)


@njit(inline="always", **JIT)
def copy_lon_fields(out: np.ndarray, lr: np.ndarray, k: int, dt: float) -> None:
    """The fields of state k that copy the longitudinal profile (s and its derivatives, t, the corridor edges)
    into out (N_FIELDS, n_steps) from lr = lon[l, k] (N_LON,)."""
    out[F_S, k] = lr[L_S]
    out[F_S_D, k] = lr[L_S_D]
    out[F_S_DD, k] = lr[L_S_DD]
    out[F_S_DDD, k] = lr[L_S_DDD]
    out[F_T, k] = k * dt
    out[F_D_LEFT, k] = lr[L_DLEFT]
    out[F_D_RIGHT, k] = lr[L_DRIGHT]


@njit(inline="always", **JIT)
def generate_candidate_fields(cand: np.ndarray, i: int, lon: np.ndarray, l: int, arc: float, d_end: float,
                              start: np.ndarray, dt: float, n_steps: int, limits: np.ndarray, check: bool,
                              all_fields: bool):
    """``generate_candidate``; all_fields=False writes only LEAN_FIELDS (a lean row: 8 of the 25 fields, and no
    heading pass; the low-speed lateral mode always writes every field). The feasibility checks are the same.
    """
    if limits[LIM_LAT_TIME] != 0.0:
        return generate_candidate_time(cand, i, lon, l, d_end, start, dt, n_steps, limits, check)
    s0 = start[FS_S]
    d0 = start[FS_D]
    has_lat, b0, b1, b2, b3, b4, b5 = lateral_tuple(d0, start[FS_D_P], start[FS_D_PP], d_end, arc)
    lat_jerk = jerk_squared_integral_tuple(b3, b4, b5, arc) if has_lat else 0.0
    hw = limits[LIM_HALF_WIDTH]
    # rectangle footprint: the corridor check places its corners (feasibility.corner_offsets: heading offset and
    # the bend under the footprint) against the edges at their own arc length; a disc (hl = 0): the radius
    hl = limits[LIM_HALF_LENGTH]
    rk0 = lon[l, 0, L_RKAPPA]
    om0 = 1.0 - rk0 * d0
    if not (om0 > 1e-9):
        om0 = 1e-9
    t0 = start[FS_D_P] / om0
    fl0, rl0, ml0, fr0, rr0, mr0 = corner_offsets(t0, 1.0 / math.sqrt(1.0 + t0 * t0), 1.0 / om0, rk0, hl, hw)
    # the points of the start footprint that are beyond their edges already (feasibility.start_excess)
    l0 = lon[l, 0]
    fl_out = start_excess(d0, fl0, l0[L_DLEFT_AHEAD], True)
    rl_out = start_excess(d0, rl0, l0[L_DLEFT_BEHIND], True)
    ml_out = start_excess(d0, ml0, l0[L_DLEFT], True)
    fr_out = start_excess(d0, fr0, l0[L_DRIGHT_AHEAD], False)
    rr_out = start_excess(d0, rr0, l0[L_DRIGHT_BEHIND], False)
    mr_out = start_excess(d0, mr0, l0[L_DRIGHT], False)
    # the dynamic bounds once per candidate (feasibility.dynamics_ok's limit + EPS)
    v_hi = limits[LIM_V_MAX] + EPS
    a_hi = limits[LIM_A_MAX] + EPS
    j_hi = limits[LIM_J_MAX] + EPS
    kappa_hi = limits[LIM_KAPPA_MAX] + EPS
    yaw_hi = limits[LIM_YAW_MAX] + EPS
    a_lat_hi = limits[LIM_A_LAT_MAX] + EPS
    # row views, and every field of lon's step k read into locals before the first store of the step: LLVM
    # cannot rule out that cand aliases lon, so a lon read after a store to cand is a reload (and an index
    # computation) each time; the values are the same, the results bit for bit too
    out = cand[i]            # (N_FIELDS, n_steps)
    lp = lon[l]              # (n_steps, N_LON)
    a_prev = 0.0
    for k in range(n_steps):
        lr = lp[k]
        s = lr[L_S]
        sd = lr[L_S_D]
        sdd = lr[L_S_DD]
        sddd = lr[L_S_DDD]
        rk = lr[L_RKAPPA]
        rdk = lr[L_RDKAPPA]
        d_left = lr[L_DLEFT]
        d_right = lr[L_DRIGHT]
        rx = lr[L_RX]
        ry = lr[L_RY]
        rsin = lr[L_RSIN]
        rcos = lr[L_RCOS]
        if has_lat:
            sig = s - s0
            if sig >= arc - 1e-9:    # at (or, by rounding, just short of) the end: the end state exactly
                d = d_end
                dp = 0.0
                dpp = 0.0
                dppp = 0.0
            else:
                if sig < 0.0:
                    sig = 0.0
                d, dp, dpp, dppp = poly_eval_tuple(b0, b1, b2, b3, b4, b5, sig)
        else:
            d = d0
            dp = 0.0
            dpp = 0.0
            dppp = 0.0
        one_minus = 1.0 - rk * d
        if check and k > 0 and not (one_minus > 0.0):
            return V_FRAME, lat_jerk
        if abs(one_minus) < 1e-9:
            one_minus = 1e-9
        # Frenet -> Cartesian (SPEC §4, Werling / Apollo), dtheta = atan(d' / (1 - kappa_r d))
        inv = 1.0 / one_minus
        tan_dt = dp * inv
        if dp == 0.0:
            # after the lateral manoeuvre (and when d stays constant): dtheta = 0, the same values as below
            # without the square root and the division
            sec = 1.0
            cos_dt = 1.0
        else:
            sec = math.sqrt(1.0 + tan_dt * tan_dt)
            cos_dt = 1.0 / sec
        if check and k > 0:
            fl, rl, ml, fr, rr, mr = corner_offsets(tan_dt, cos_dt, inv, rk, hl, hw)
            code = corridor_corners_ok(d, fl, rl, ml, fr, rr, mr, d_left, lr[L_DLEFT_AHEAD], lr[L_DLEFT_BEHIND],
                                       d_right, lr[L_DRIGHT_AHEAD], lr[L_DRIGHT_BEHIND], hw,
                                       fl_out, rl_out, ml_out, fr_out, rr_out, mr_out)
            if code != OK:
                return code, lat_jerk
        cos2 = cos_dt * cos_dt
        krdp = rdk * d + rk * dp
        kappa = (((dpp + krdp * tan_dt) * cos2) * inv + rk) * cos_dt * inv
        v = sd * one_minus * sec
        dtheta_p = one_minus * sec * kappa - rk
        a = sdd * one_minus * sec + sd * sd * sec * (dp * dtheta_p - krdp)
        yaw = kappa * v
        if k == 0:
            jerk = 0.0
        else:
            jerk = (a - a_prev) * (1.0 / dt)
        a_prev = a
        if check and k > 0:
            code = dynamics_ok_bounds(v, a, jerk, kappa, yaw, v_hi, a_hi, j_hi, kappa_hi, yaw_hi, a_lat_hi)
            if code != OK:
                return code, lat_jerk
        if k == 1:
            out[F_JERK, 0] = jerk
        out[F_X, k] = rx - rsin * d
        out[F_Y, k] = ry + rcos * d
        # heading direction = reference direction rotated by dtheta: cos(dtheta) = cos_dt, sin = tan cos
        sin_dt = tan_dt * cos_dt
        out[F_COS_THETA, k] = rcos * cos_dt - rsin * sin_dt
        out[F_SIN_THETA, k] = rsin * cos_dt + rcos * sin_dt
        out[F_V, k] = v
        out[F_A, k] = a
        out[F_A_LAT, k] = yaw * v
        out[F_JERK, k] = jerk
        if all_fields:
            out[F_D_D, k] = dp * sd
            out[F_D_DD, k] = dpp * sd * sd + dp * sdd
            out[F_D_DDD, k] = dppp * sd * sd * sd + 3.0 * dpp * sd * sdd + dp * sddd
            out[F_THETA, k] = tan_dt          # heading below, once the candidate is known to be feasible
            out[F_D, k] = d
            out[F_D_P, k] = dp
            out[F_D_PP, k] = dpp
            out[F_D_PPP, k] = dppp
            out[F_KAPPA, k] = kappa
            out[F_YAW_RATE, k] = yaw
            copy_lon_fields(out, lr, k, dt)
    if n_steps == 1:
        out[F_JERK, 0] = 0.0
    if not all_fields:
        return OK, lat_jerk
    for k in range(n_steps):
        tan_k = out[F_THETA, k]
        # d' = 0 (after the lateral manoeuvre, or none): dtheta = atan(0) = 0, the heading is the path's
        # exactly; skipping the series there is bit-for-bit the same and saves most steps of short-T profiles
        if tan_k == 0.0:
            out[F_THETA, k] = lp[k, L_RTHETA]
        else:
            out[F_THETA, k] = lp[k, L_RTHETA] + atan_small(tan_k)
    return OK, lat_jerk



__all__ = ["atan_small", "generate_candidate_time", "store_frame", "generate_lon", "generate_candidate",
           "generate_candidate_fields", "LEAN_FIELDS", "copy_lon_fields", "N_LON",
           "N_LON_INFO", "KIND_VELOCITY", "KIND_STOP"] + [n for n in dir() if n.startswith(("L_", "LI_"))]
