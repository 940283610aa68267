"""Frenet <-> Cartesian conversion and reference-path look-up kernels (SPEC §2, §4).

Reference array ``ref``: float64 (N_REF_FIELDS, n_ref), rows ``R_*`` of ``layout``, sampled at a uniform
spacing ds, sample i at s = i * ds, so the look-up of s is O(1): i = floor(s / ds). Between samples every
row is interpolated linearly. Beyond the ends the path continues straight along its end tangent (kappa = 0)
so that candidates running past the end of the path still have a defined geometry.

Conversion formulas: Werling et al. 2010 ("Optimal trajectory generation for dynamic street scenarios in a
Frenet frame"), in the form of Apollo's CartesianFrenetConverter, with lateral derivatives taken with respect
to arc length: d' = dd/ds, d'' = d^2 d/ds^2. Here: Cartesian -> Frenet of the measured start state
(``cartesian_to_frenet``, prepare.start_state) and positions r(s) + d n(s). The forward conversion of a
candidate's states, Frenet -> Cartesian (SPEC §4), has one implementation, fused with the feasibility checks
in ``candidates.generate_candidate_fields`` (and the low-speed lateral mode's ``generate_candidate_time``); the
tests check it there, on the candidates the planner generates.
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.kernels._jit import JIT, njit
from mhhtof.runtime.kernels.layout import (R_COS, R_D_LEFT, R_D_LEFT_AHEAD, R_D_LEFT_BEHIND, R_D_RIGHT,
                                           R_D_RIGHT_AHEAD, R_D_RIGHT_BEHIND, R_DKAPPA, R_KAPPA, R_SIN, R_THETA, R_X,
                                           R_Y)


@njit(**JIT)
def ref_lookup(ref: np.ndarray, ds: float, s: float, out: np.ndarray) -> None:
    """Reference state at arc length s into out (N_REF_FIELDS,): every row of ref (R_* order).

    O(1): uniform sampling. Outside [0, s_end] the path is extended straight (kappa = dkappa = 0), the
    corridor keeps its end values.
    """
    n = ref.shape[1]
    s_end = (n - 1) * ds
    if s <= 0.0:
        th = ref[R_THETA, 0]
        out[R_X] = ref[R_X, 0] + s * math.cos(th)
        out[R_Y] = ref[R_Y, 0] + s * math.sin(th)
        out[R_THETA] = th
        out[R_KAPPA] = 0.0 if s < 0.0 else ref[R_KAPPA, 0]
        out[R_DKAPPA] = 0.0 if s < 0.0 else ref[R_DKAPPA, 0]
        out[R_D_LEFT] = ref[R_D_LEFT, 0]
        out[R_D_RIGHT] = ref[R_D_RIGHT, 0]
        out[R_D_LEFT_AHEAD] = ref[R_D_LEFT_AHEAD, 0]
        out[R_D_LEFT_BEHIND] = ref[R_D_LEFT_BEHIND, 0]
        out[R_D_RIGHT_AHEAD] = ref[R_D_RIGHT_AHEAD, 0]
        out[R_D_RIGHT_BEHIND] = ref[R_D_RIGHT_BEHIND, 0]
        out[R_COS] = ref[R_COS, 0]
        out[R_SIN] = ref[R_SIN, 0]
        return
    if s >= s_end:
        th = ref[R_THETA, n - 1]
        e = s - s_end
        out[R_X] = ref[R_X, n - 1] + e * math.cos(th)
        out[R_Y] = ref[R_Y, n - 1] + e * math.sin(th)
        out[R_THETA] = th
        out[R_KAPPA] = 0.0 if e > 0.0 else ref[R_KAPPA, n - 1]
        out[R_DKAPPA] = 0.0 if e > 0.0 else ref[R_DKAPPA, n - 1]
        out[R_D_LEFT] = ref[R_D_LEFT, n - 1]
        out[R_D_RIGHT] = ref[R_D_RIGHT, n - 1]
        out[R_D_LEFT_AHEAD] = ref[R_D_LEFT_AHEAD, n - 1]
        out[R_D_LEFT_BEHIND] = ref[R_D_LEFT_BEHIND, n - 1]
        out[R_D_RIGHT_AHEAD] = ref[R_D_RIGHT_AHEAD, n - 1]
        out[R_D_RIGHT_BEHIND] = ref[R_D_RIGHT_BEHIND, n - 1]
        out[R_COS] = ref[R_COS, n - 1]
        out[R_SIN] = ref[R_SIN, n - 1]
        return
    u = s / ds
    i = int(u)
    if i > n - 2:
        i = n - 2
    w = u - i
    for f in range(ref.shape[0]):
        out[f] = ref[f, i] + w * (ref[f, i + 1] - ref[f, i])


@njit(**JIT)
def frame_at(ref: np.ndarray, ds: float, s: float):
    """Reference frame at arc length s: (x, y, theta, sin theta, cos theta, kappa, dkappa, d_left, d_right).

    Like ``ref_lookup`` (linear interpolation, straight extension), but the heading's sine and cosine come
    from rotating the sample's (R_COS, R_SIN) by the interpolated angle delta = w (theta[i+1] - theta[i]),
    with Taylor series for |delta| < 0.1 (truncation error < 3e-15) and libm otherwise: exact to rounding
    (~1e-13), and no
    trigonometric call per look-up on smooth paths.
    """
    n = ref.shape[1]
    s_end = (n - 1) * ds
    if s <= 0.0 or s >= s_end:
        j = 0 if s <= 0.0 else n - 1
        e = s if s <= 0.0 else s - s_end
        c = ref[R_COS, j]
        sn = ref[R_SIN, j]
        k = ref[R_KAPPA, j] if e == 0.0 else 0.0
        dk = ref[R_DKAPPA, j] if e == 0.0 else 0.0
        return (ref[R_X, j] + e * c, ref[R_Y, j] + e * sn, ref[R_THETA, j], sn, c, k, dk,
                ref[R_D_LEFT, j], ref[R_D_RIGHT, j])
    u = s / ds
    i = int(u)
    if i > n - 2:
        i = n - 2
    w = u - i
    th0 = ref[R_THETA, i]
    delta = w * (ref[R_THETA, i + 1] - th0)
    if abs(delta) < 0.1:
        d2 = delta * delta
        sd = delta * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0)))
        cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0)))
    else:
        sd = math.sin(delta)
        cd = math.cos(delta)
    c0 = ref[R_COS, i]
    s0 = ref[R_SIN, i]
    x = ref[R_X, i] + w * (ref[R_X, i + 1] - ref[R_X, i])
    y = ref[R_Y, i] + w * (ref[R_Y, i + 1] - ref[R_Y, i])
    k = ref[R_KAPPA, i] + w * (ref[R_KAPPA, i + 1] - ref[R_KAPPA, i])
    dk = ref[R_DKAPPA, i] + w * (ref[R_DKAPPA, i + 1] - ref[R_DKAPPA, i])
    dl = ref[R_D_LEFT, i] + w * (ref[R_D_LEFT, i + 1] - ref[R_D_LEFT, i])
    dr = ref[R_D_RIGHT, i] + w * (ref[R_D_RIGHT, i + 1] - ref[R_D_RIGHT, i])
    return x, y, th0 + delta, s0 * cd + c0 * sd, c0 * cd - s0 * sd, k, dk, dl, dr


@njit(inline="always", **JIT)
def corner_edges_at(ref: np.ndarray, ds: float, s: float):
    """The corridor edges the footprint's corners see at arc length s: (left ahead, left behind, right ahead,
    right behind) [m] (rows R_D_*_AHEAD / R_D_*_BEHIND, linear interpolation, end values beyond the ends)."""
    n = ref.shape[1]
    if s <= 0.0 or s >= (n - 1) * ds:
        j = 0 if s <= 0.0 else n - 1
        return (ref[R_D_LEFT_AHEAD, j], ref[R_D_LEFT_BEHIND, j], ref[R_D_RIGHT_AHEAD, j],
                ref[R_D_RIGHT_BEHIND, j])
    u = s / ds
    i = int(u)
    if i > n - 2:
        i = n - 2
    w = u - i
    return (ref[R_D_LEFT_AHEAD, i] + w * (ref[R_D_LEFT_AHEAD, i + 1] - ref[R_D_LEFT_AHEAD, i]),
            ref[R_D_LEFT_BEHIND, i] + w * (ref[R_D_LEFT_BEHIND, i + 1] - ref[R_D_LEFT_BEHIND, i]),
            ref[R_D_RIGHT_AHEAD, i] + w * (ref[R_D_RIGHT_AHEAD, i + 1] - ref[R_D_RIGHT_AHEAD, i]),
            ref[R_D_RIGHT_BEHIND, i] + w * (ref[R_D_RIGHT_BEHIND, i + 1] - ref[R_D_RIGHT_BEHIND, i]))


@njit(**JIT)
def cartesian_to_frenet(rs: float, rx: float, ry: float, rtheta: float, rkappa: float, rdkappa: float,
                        x: float, y: float, theta: float, kappa: float, v: float, a: float,
                        out: np.ndarray) -> None:
    """Frenet state [s, s_d, s_dd, d, d', d''] into out (6,) of a Cartesian state (inverse of SPEC §4's
    conversion, candidates.generate_candidate_fields).

    (rs, rx, ry, ...) is the reference point the state projects onto. kappa is the ego's path curvature
    (yaw rate / v; the caller passes 0 at very low speed where that quotient is meaningless).
    """
    dx = x - rx
    dy = y - ry
    cos_r = math.cos(rtheta)
    sin_r = math.sin(rtheta)
    d = cos_r * dy - sin_r * dx
    one_minus = 1.0 - rkappa * d
    if abs(one_minus) < 1e-9:
        one_minus = 1e-9
    delta_theta = theta - rtheta
    delta_theta = math.atan2(math.sin(delta_theta), math.cos(delta_theta))
    cos_dt = math.cos(delta_theta)
    if abs(cos_dt) < 1e-6:
        cos_dt = 1e-6 if cos_dt >= 0.0 else -1e-6
    tan_dt = math.sin(delta_theta) / cos_dt
    d_p = one_minus * tan_dt
    kappa_r_d_prime = rdkappa * d + rkappa * d_p
    d_pp = -kappa_r_d_prime * tan_dt + one_minus / (cos_dt * cos_dt) * (kappa * one_minus / cos_dt - rkappa)
    s_d = v * cos_dt / one_minus
    delta_theta_prime = one_minus / cos_dt * kappa - rkappa
    s_dd = (a * cos_dt - s_d * s_d * (d_p * delta_theta_prime - kappa_r_d_prime)) / one_minus
    out[0] = rs
    out[1] = s_d
    out[2] = s_dd
    out[3] = d
    out[4] = d_p
    out[5] = d_pp


@njit(**JIT)
def project_point_window(ref: np.ndarray, ds: float, px: float, py: float, s_lo: float, s_hi: float,
                         out: np.ndarray) -> None:
    """Nearest-segment projection of (px, py) onto the part of the polyline with s in [s_lo, s_hi]:
    out (2,) = [s, d]. No allocation.

    The path's first segment is not clamped before its start and the last not after its end, so points
    before/after the path get s < 0 / s > s_end (straight extension). d is the signed distance to the
    segment, positive to the left. A window keeps a path that comes back near itself (a hairpin) from
    capturing the projection on its other leg.
    """
    n = ref.shape[1]
    i0 = int(s_lo / ds) if s_lo > 0.0 else 0
    i1 = int(s_hi / ds) + 1 if s_hi < (n - 1) * ds else n - 1
    if i0 > n - 2:
        i0 = n - 2
    if i1 > n - 1:
        i1 = n - 1
    if i1 <= i0:
        i1 = i0 + 1
    best = np.inf
    best_s = 0.0
    best_d = 0.0
    for i in range(i0, i1):
        ax = ref[R_X, i]
        ay = ref[R_Y, i]
        ex = ref[R_X, i + 1] - ax
        ey = ref[R_Y, i + 1] - ay
        len2 = ex * ex + ey * ey
        if len2 <= 0.0:
            continue
        t = ((px - ax) * ex + (py - ay) * ey) / len2
        if t < 0.0 and i > 0:
            t = 0.0
        if t > 1.0 and i < n - 2:
            t = 1.0
        qx = ax + t * ex - px
        qy = ay + t * ey - py
        dist2 = qx * qx + qy * qy
        if dist2 < best:
            best = dist2
            seg_len = math.sqrt(len2)
            best_s = (i + t) * ds
            best_d = (ex * (py - ay) - ey * (px - ax)) / seg_len
    out[0] = best_s
    out[1] = best_d


@njit(**JIT)
def project_point(ref: np.ndarray, ds: float, px: float, py: float, out: np.ndarray) -> None:
    """Nearest-segment projection onto the whole polyline (every segment, O(n_ref)): out (2,) = [s, d]."""
    project_point_window(ref, ds, px, py, -np.inf, np.inf, out)


@njit(**JIT)
def project_points(ref: np.ndarray, ds: float, pts: np.ndarray, out: np.ndarray) -> None:
    """project_point for each row of pts (m, 2) into out (m, 2)."""
    tmp = np.empty(2)
    for k in range(pts.shape[0]):
        project_point(ref, ds, pts[k, 0], pts[k, 1], tmp)
        out[k, 0] = tmp[0]
        out[k, 1] = tmp[1]


@njit(**JIT)
def to_cartesian_points(ref: np.ndarray, ds: float, sd: np.ndarray, out: np.ndarray) -> None:
    """(s, d) rows of sd (m, 2) to (x, y) rows of out (m, 2): r(s) + d n(s)."""
    r = np.empty(ref.shape[0])
    for k in range(sd.shape[0]):
        ref_lookup(ref, ds, sd[k, 0], r)
        out[k, 0] = r[R_X] - math.sin(r[R_THETA]) * sd[k, 1]
        out[k, 1] = r[R_Y] + math.cos(r[R_THETA]) * sd[k, 1]


__all__ = ["frame_at", "corner_edges_at", "ref_lookup", "cartesian_to_frenet", "project_point_window",
           "project_point", "project_points", "to_cartesian_points"]
