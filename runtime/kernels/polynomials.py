"""Closed-form polynomial boundary-value solves of the candidate cluster (SPEC §3, paper eqs. A1/B1, A2/B2).

Longitudinal s(t) = a0 + a1 t + ... + a5 t^5 over [0, T] (t measured from the cycle start t0):
  a[0:3] = [s(t0), s_dot(t0), s_ddot(t0) / 2] and a[3:6] = Solve(A1, B1), the paper's 3x3 system
      A1 = [[T^3, T^4, T^5], [3T^2, 4T^3, 5T^4], [6T, 12T^2, 20T^3]],
      B1 = [s_T - a0 - a1 T - a2 T^2, s_dot_T - a1 - 2 a2 T, s_ddot_T - 2 a2],
  whose inverse is written out below (no np.linalg per candidate). Velocity keeping fixes no end position:
  the quartic (a5 = 0) solves the lower 2x2 block of A1 for (s_dot_T, s_ddot_T = 0).
Lateral d(sigma), sigma = s - s(t0) the arc length travelled, over [0, S], S = s(T) - s(t0) (the paper's
  S_tau0): b[0:3] = [d0, d'0, d''0 / 2], b[3:6] = Solve(A2, B2) with A2 = A1(T -> S), end (d_T, 0, 0).
  When S < ``MIN_LATERAL_ARC_M`` the candidate keeps d constant (SPEC §3).
Terminal manifold Z (paper eq. terminal_constraint): every candidate ends with s_ddot = d_dot = d_ddot = 0
  (satisfied by the end conditions above) and adjacent end offsets alpha_p * Delta_0 apart (``end_offsets``).
Squared-jerk integrals for stage 1 (SPEC §7) are exact: the jerk of a quintic is a quadratic.
"""

from __future__ import annotations

import numpy as np

from mhhtof.runtime.kernels._jit import JIT, njit

#: Below this arc length over the lateral segment the lateral quintic is ill-posed: keep d constant [m].
MIN_LATERAL_ARC_M = 0.05


@njit(**JIT)
def quintic_tuple(x0: float, v0: float, acc0: float, x1: float, v1: float, acc1: float, T: float):
    """Quintic through (x0, v0, acc0) at 0 and (x1, v1, acc1) at T: (a0, ..., a5) (paper A1/B1, A2/B2).

    Inverse of A1 applied to B1: with h = B1,
    a3 = (10 h0 - 4 h1 T + h2 T^2 / 2) / T^3, a4 = (-15 h0 + 7 h1 T - h2 T^2) / T^4,
    a5 = (6 h0 - 3 h1 T + h2 T^2 / 2) / T^5.
    """
    a0 = x0
    a1 = v0
    a2 = 0.5 * acc0
    h0 = x1 - a0 - a1 * T - a2 * T * T
    h1 = v1 - a1 - 2.0 * a2 * T
    h2 = acc1 - 2.0 * a2
    it = 1.0 / T
    it2 = it * it
    it3 = it2 * it
    a3 = (10.0 * h0 - 4.0 * h1 * T + 0.5 * h2 * T * T) * it3
    a4 = (-15.0 * h0 + 7.0 * h1 * T - h2 * T * T) * it3 * it
    a5 = (6.0 * h0 - 3.0 * h1 * T + 0.5 * h2 * T * T) * it3 * it2
    return a0, a1, a2, a3, a4, a5


@njit(**JIT)
def quartic_tuple(x0: float, v0: float, acc0: float, v1: float, acc1: float, T: float):
    """Quartic with start (x0, v0, acc0) and end velocity/acceleration (v1, acc1) at T: (a0, ..., a4, 0).

    The lower 2x2 block of A1 without the t^5 column: [[3T^2, 4T^3], [6T, 12T^2]] [a3, a4] = [h1, h2],
    determinant 12 T^4: a3 = (3 h1 - h2 T) / (3 T^2), a4 = (h2 T - 2 h1) / (4 T^3).
    """
    a1 = v0
    a2 = 0.5 * acc0
    h1 = v1 - a1 - 2.0 * a2 * T
    h2 = acc1 - 2.0 * a2
    a3 = (3.0 * h1 - h2 * T) / (3.0 * T * T)
    a4 = (h2 * T - 2.0 * h1) / (4.0 * T * T * T)
    return x0, a1, a2, a3, a4, 0.0


@njit(**JIT)
def jerk_squared_integral_tuple(c3: float, c4: float, c5: float, T: float) -> float:
    """Exact integral over [0, T] of the squared third derivative of a quintic with coefficients c3..c5.

    x''' = q0 + q1 t + q2 t^2 with q0 = 6 c3, q1 = 24 c4, q2 = 60 c5, so the integral is
    q0^2 T + q0 q1 T^2 + (q1^2 + 2 q0 q2) T^3 / 3 + q1 q2 T^4 / 2 + q2^2 T^5 / 5.
    """
    q0 = 6.0 * c3
    q1 = 24.0 * c4
    q2 = 60.0 * c5
    T2 = T * T
    T3 = T2 * T
    return (q0 * q0 * T + q0 * q1 * T2 + (q1 * q1 + 2.0 * q0 * q2) * T3 / 3.0
            + q1 * q2 * T2 * T2 / 2.0 + q2 * q2 * T3 * T2 / 5.0)


@njit(inline="always", **JIT)
def poly_eval_tuple(c0: float, c1: float, c2: float, c3: float, c4: float, c5: float, t: float):
    """Value and first three derivatives of the quintic (c0, ..., c5) at t (Horner): (x, x', x'', x''').

    The one evaluation of the profile polynomials (candidates.py: s(t), d(sigma), d(t)); inlined."""
    x = c0 + t * (c1 + t * (c2 + t * (c3 + t * (c4 + t * c5))))
    xd = c1 + t * (2.0 * c2 + t * (3.0 * c3 + t * (4.0 * c4 + t * 5.0 * c5)))
    xdd = 2.0 * c2 + t * (6.0 * c3 + t * (12.0 * c4 + t * 20.0 * c5))
    xddd = 6.0 * c3 + t * (24.0 * c4 + t * 60.0 * c5)
    return x, xd, xdd, xddd


@njit(inline="always", **JIT)
def lateral_tuple(d0: float, dp0: float, dpp0: float, d_end: float, arc: float):
    """Lateral quintic d(sigma) over arc length [0, arc] from (d0, d'0, d''0) to (d_end, 0, 0) (paper A2/B2):
    (has_lateral, b0, ..., b5).

    has_lateral False, with the constant d = d0, when arc < MIN_LATERAL_ARC_M (SPEC §3: keep d constant).
    The lateral boundary-value solve of generation (candidates.generate_candidate_fields); inlined."""
    if arc >= MIN_LATERAL_ARC_M:
        b0, b1, b2, b3, b4, b5 = quintic_tuple(d0, dp0, dpp0, d_end, 0.0, 0.0, arc)
        return True, b0, b1, b2, b3, b4, b5
    return False, d0, 0.0, 0.0, 0.0, 0.0, 0.0


@njit(**JIT)
def end_offsets(center: float, spacing: float, n_d: int, d_lo: float, d_hi: float, out: np.ndarray) -> None:
    """End offsets d_T (n_d,) spaced ``spacing`` (= alpha_p * Delta_0) symmetrically around ``center``,
    clipped to [d_lo, d_hi] (SPEC §3, the terminal manifold's spacing row). d_lo > d_hi (no room) gives the
    midpoint of the two for every entry; the feasibility check then rejects them."""
    if d_lo > d_hi:
        mid = 0.5 * (d_lo + d_hi)
        for j in range(n_d):
            out[j] = mid
        return
    half = 0.5 * (n_d - 1)
    for j in range(n_d):
        v = center + (j - half) * spacing
        if v < d_lo:
            v = d_lo
        elif v > d_hi:
            v = d_hi
        out[j] = v


@njit(**JIT)
def speed_grid(v0: float, a_max: float, v_max: float, T: float, n_v: int, v_desired: float,
               out: np.ndarray) -> None:
    """End speeds s_dot_T (n_v,) in linspace(max(0, v0 - a_max T), min(v_max, v0 + a_max T)) (SPEC §3).

    n_v = 1 takes v_desired clipped to that interval.
    """
    lo = v0 - a_max * T
    if lo < 0.0:
        lo = 0.0
    hi = v0 + a_max * T
    if hi > v_max:
        hi = v_max
    if hi < lo:
        hi = lo
    if n_v == 1:
        v = v_desired
        if v < lo:
            v = lo
        elif v > hi:
            v = hi
        out[0] = v
        return
    step = (hi - lo) / (n_v - 1)
    for j in range(n_v):
        out[j] = lo + j * step


__all__ = ["quintic_tuple", "quartic_tuple", "jerk_squared_integral_tuple", "poly_eval_tuple", "lateral_tuple",
           "end_offsets", "speed_grid", "MIN_LATERAL_ARC_M"]
