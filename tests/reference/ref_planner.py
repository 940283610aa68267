"""Slow, obviously-correct NumPy references for the planner-core kernels (STUMPY's naive.py style).

Each function restates the formula of SPEC §3-5 directly (np.linalg.solve for the boundary-value systems,
atan2 and hypot for the conversion, brute force for projection and collision) so the kernels can be
compared against it on seeded random inputs.
"""

from __future__ import annotations

import math

import numpy as np


# ---- polynomials (SPEC §3, paper A1/B1) ------------------------------------------------------------------
def quintic(x0, v0, a0, x1, v1, a1, T):
    """Coefficients (6,) by solving the paper's A1 a[3:6] = B1 with np.linalg.solve."""
    A = np.array([[T ** 3, T ** 4, T ** 5], [3 * T ** 2, 4 * T ** 3, 5 * T ** 4], [6 * T, 12 * T ** 2, 20 * T ** 3]])
    c0, c1, c2 = x0, v0, a0 / 2.0
    B = np.array([x1 - c0 - c1 * T - c2 * T ** 2, v1 - c1 - 2 * c2 * T, a1 - 2 * c2])
    return np.concatenate(([c0, c1, c2], np.linalg.solve(A, B)))


def quartic(x0, v0, a0, v1, a1, T):
    A = np.array([[3 * T ** 2, 4 * T ** 3], [6 * T, 12 * T ** 2]])
    c0, c1, c2 = x0, v0, a0 / 2.0
    B = np.array([v1 - c1 - 2 * c2 * T, a1 - 2 * c2])
    return np.concatenate(([c0, c1, c2], np.linalg.solve(A, B), [0.0]))


def poly_derivs(c, t):
    """Value and derivatives 1..3 of polynomial c (ascending powers) at t (array)."""
    p = np.polynomial.Polynomial(c)
    return p(t), p.deriv(1)(t), p.deriv(2)(t), p.deriv(3)(t)


def jerk_integral(c, T, n=20001):
    """Integral of the squared third derivative over [0, T] by Simpson's rule on a fine grid."""
    t = np.linspace(0.0, T, n)
    j = np.polynomial.Polynomial(c).deriv(3)(t)
    h = T / (n - 1)
    w = np.ones(n)
    w[1:-1:2] = 4
    w[2:-1:2] = 2
    return float(h / 3 * np.sum(w * j * j))


# ---- reference path look-up and conversion (SPEC §4) -----------------------------------------------------
def ref_lookup(ref, ds, s):
    """Rows of ref (F, n) at arc lengths s (array), linear inside, straight extension outside."""
    n = ref.shape[1]
    s_grid = np.arange(n) * ds
    out = np.empty((ref.shape[0], np.size(s)))
    s = np.atleast_1d(s).astype(float)
    for f in range(ref.shape[0]):
        out[f] = np.interp(s, s_grid, ref[f])
    for mask, idx, e in ((s < 0, 0, s), (s > s_grid[-1], n - 1, s - s_grid[-1])):
        if mask.any():
            th = ref[2, idx]
            out[0, mask] = ref[0, idx] + e[mask] * math.cos(th)
            out[1, mask] = ref[1, idx] + e[mask] * math.sin(th)
            out[2, mask] = th
            out[3, mask] = 0.0
            out[4, mask] = 0.0
    return out


def frenet_to_cartesian(rx, ry, rtheta, rkappa, rdkappa, s_d, s_dd, d, d_p, d_pp):
    """Apollo's CartesianFrenetConverter::frenet_to_cartesian, vectorised: x, y, theta, kappa, v, a."""
    x = rx - np.sin(rtheta) * d
    y = ry + np.cos(rtheta) * d
    om = 1 - rkappa * d
    dth = np.arctan2(d_p, om)
    c = np.cos(dth)
    theta = rtheta + dth
    krdp = rdkappa * d + rkappa * d_p
    kappa = ((d_pp + krdp * np.tan(dth)) * c * c / om + rkappa) * c / om
    # signed like the kernel: negative when s_d < 0 (driving backwards along the path, rejected by SPEC §5)
    v = np.sign(s_d) * np.hypot(om * s_d, d_p * s_d)
    dthp = om / c * kappa - rkappa
    a = s_dd * om / c + s_d ** 2 / c * (d_p * dthp - krdp)
    return x, y, theta, kappa, v, a


def project(ref, ds, px, py):
    """Brute-force projection onto the polyline (ends extended): (s, d)."""
    xs, ys = ref[0], ref[1]
    best = (np.inf, 0.0, 0.0)
    n = xs.shape[0]
    for i in range(n - 1):
        a = np.array([xs[i], ys[i]])
        e = np.array([xs[i + 1] - xs[i], ys[i + 1] - ys[i]])
        L2 = e @ e
        t = ((np.array([px, py]) - a) @ e) / L2
        lo = -np.inf if i == 0 else 0.0
        hi = np.inf if i == n - 2 else 1.0
        t = min(max(t, lo), hi)
        q = a + t * e
        dist = math.hypot(q[0] - px, q[1] - py)
        if dist < best[0]:
            d = (e[0] * (py - a[1]) - e[1] * (px - a[0])) / math.sqrt(L2)
            best = (dist, (i + t) * ds, d)
    return best[1], best[2]


# ---- candidate generation (SPEC §3) -----------------------------------------------------------------------
def candidate(ref, ds, start, T, v_end, d_end, dt, n_steps, stop_s=None):
    """Full candidate as a dict of (n_steps,) arrays, straight from the SPEC's definitions."""
    s0, sd0, sdd0, d0, dp0, dpp0 = start
    if stop_s is None:
        c = quartic(s0, sd0, sdd0, v_end, 0.0, T)
    else:
        c = quintic(s0, sd0, sdd0, stop_s, 0.0, 0.0, T)
        v_end = 0.0
    t = np.arange(n_steps) * dt
    s, sd, sdd, sddd = poly_derivs(c, np.minimum(t, T))
    s_T = poly_derivs(c, np.array([T]))[0][0]
    after = t > T
    s = np.where(after, s_T + v_end * (t - T), s)
    sd = np.where(after, v_end, sd)
    sdd = np.where(after, 0.0, sdd)
    sddd = np.where(after, 0.0, sddd)
    arc = s_T - s0
    if arc >= 0.05:
        b = quintic(d0, dp0, dpp0, d_end, 0.0, 0.0, arc)
        sig = np.clip(s - s0, 0.0, arc)
        d, dp, dpp, dppp = poly_derivs(b, sig)
        beyond = (s - s0) >= arc - 1e-9
        d = np.where(beyond, d_end, d)
        dp = np.where(beyond, 0.0, dp)
        dpp = np.where(beyond, 0.0, dpp)
        dppp = np.where(beyond, 0.0, dppp)
    else:
        d = np.full(n_steps, d0)
        dp = dpp = dppp = np.zeros(n_steps)
    r = ref_lookup(ref, ds, s)
    x, y, theta, kappa, v, a = frenet_to_cartesian(r[0], r[1], r[2], r[3], r[4], sd, sdd, d, dp, dpp)
    jerk = np.empty(n_steps)
    jerk[1:] = np.diff(a) / dt
    jerk[0] = jerk[1]
    return dict(s=s, s_d=sd, s_dd=sdd, s_ddd=sddd, d=d, d_p=dp, d_pp=dpp, d_ppp=dppp, d_d=dp * sd,
                d_dd=dpp * sd ** 2 + dp * sdd, x=x, y=y, theta=theta, kappa=kappa, v=v, a=a, jerk=jerk,
                yaw_rate=kappa * v, d_left=r[5], d_right=r[6], one_minus=1 - r[3] * d, arc=arc)


def violations(c, limits_dict, tol=1e-6):
    """Names of the SPEC §5 conditions candidate c (dict of arrays, states 1..) breaks."""
    k = slice(1, None)
    out = []
    L = limits_dict
    if (c["v"][k] < -tol).any() or (c["v"][k] > L["v_max"] + tol).any():
        out.append("speed")
    if (np.abs(c["a"][k]) > L["a_max"] + tol).any():
        out.append("accel")
    if (np.abs(c["jerk"][k]) > L["j_max"] + tol).any():
        out.append("jerk")
    if (np.abs(c["kappa"][k]) > L["kappa_max"] + tol).any():
        out.append("kappa")
    if (np.abs(c["yaw_rate"][k]) > L["yaw_max"] + tol).any():
        out.append("yaw")
    if (np.abs(c["v"][k] * c["yaw_rate"][k]) > L["a_lat_max"] + tol).any():
        out.append("lateral")
    hw = L["half_width"]
    d0 = c["d"][0]                      # a start outside the shrunk corridor widens it to the start offset
    hi0, lo0 = c["d_left"][k] - hw, c["d_right"][k] + hw
    room = hi0 >= lo0                   # ... unless the corridor is narrower than the ego
    hi = np.where(room, np.maximum(hi0, d0), hi0)
    lo = np.where(room, np.minimum(lo0, d0), lo0)
    if (c["d"][k] > hi + tol).any() or (c["d"][k] < lo - tol).any():
        out.append("corridor")
    if (c["one_minus"][k] <= 0).any():
        out.append("frame")
    return out


# ---- collision (SPEC §5) ----------------------------------------------------------------------------------
def circle_obb_distance(cx, cy, r, ox, oy, oth, hl, hw):
    """Distance from the circle to the rectangle (negative = overlap), by the box frame clamp."""
    c, s = math.cos(oth), math.sin(oth)
    lx = c * (cx - ox) + s * (cy - oy)
    ly = -s * (cx - ox) + c * (cy - oy)
    qx, qy = min(max(lx, -hl), hl), min(max(ly, -hw), hw)
    if abs(lx) <= hl and abs(ly) <= hw:
        return -min(hl - abs(lx), hw - abs(ly)) - r
    return math.hypot(lx - qx, ly - qy) - r


def trajectory_collides(traj, obs_states, obs_half, obs_valid, offsets, radius):
    """traj (n, 8) [t, x, y, theta, ...]; True if any circle touches any valid obstacle at the same step."""
    for k in range(traj.shape[0]):
        x, y, th = traj[k, 1], traj[k, 2], traj[k, 3]
        for j in range(obs_states.shape[0]):
            if not obs_valid[j, k]:
                continue
            ox, oy, oth = obs_states[j, k, :3]
            for off in offsets:
                if circle_obb_distance(x + off * math.cos(th), y + off * math.sin(th), radius, ox, oy, oth,
                                       obs_half[j, 0], obs_half[j, 1]) <= 0.0:
                    return True
    return False


def trajectory_feasible(traj, limits_dict, dt, tol=1e-6, turn_free_below_mps=0.0):
    """SPEC §5 dynamic limits on a result trajectory (n, 8): list of the conditions broken (k >= 1).

    turn_free_below_mps: kappa and yaw rate are not limited below this speed (the planner's low-speed lateral
    mode of a holonomic walker, feasibility.low_speed_ok)."""
    v, a, kappa, yaw = traj[1:, 4], traj[1:, 5], traj[1:, 6], traj[1:, 7]
    turning = v >= turn_free_below_mps
    kappa = np.where(turning, kappa, 0.0)
    yaw = np.where(turning, yaw, 0.0)
    jerk = np.diff(traj[:, 5]) / dt
    L = limits_dict
    out = []
    if (v < -tol).any() or (v > L["v_max"] + tol).any():
        out.append("speed")
    if (np.abs(a) > L["a_max"] + tol).any():
        out.append("accel")
    if (np.abs(jerk) > L["j_max"] + tol).any():
        out.append("jerk")
    if (np.abs(kappa) > L["kappa_max"] + tol).any():
        out.append("kappa")
    if (np.abs(yaw) > L["yaw_max"] + tol).any():
        out.append("yaw")
    if (np.abs(v * yaw) > L["a_lat_max"] + tol).any():
        out.append("lateral")
    return out


def limits_of(profile, physical: bool = False) -> dict:
    """The comfort limits of a profile (SPEC §5), or with physical=True those of its emergency answers."""
    if physical:
        return dict(v_max=profile.v_max_mps, a_max=profile.a_max_phys_mps2, j_max=profile.j_max_phys_mps3,
                    kappa_max=profile.kappa_max_per_m, yaw_max=profile.yaw_rate_max_phys_radps,
                    half_width=profile.half_width_m, a_lat_max=profile.a_lat_max_phys_mps2)
    return dict(v_max=profile.v_max_mps, a_max=profile.a_max_mps2, j_max=profile.j_max_mps3,
                kappa_max=profile.kappa_max_per_m, yaw_max=profile.yaw_rate_max_radps,
                half_width=profile.half_width_m, a_lat_max=profile.a_lat_max_mps2)


def trajectory_collides_vec(traj, obs_states, obs_half, obs_valid, offsets, radius):
    """Vectorised ``trajectory_collides``: every circle of every step against every valid obstacle."""
    n = traj.shape[0]
    if obs_states.shape[0] == 0:
        return False
    th = traj[:, 3][:, None]
    offs = np.asarray(offsets)[None, :]
    cx = (traj[:, 1][:, None] + offs * np.cos(th))[:, None, :]          # (n, 1, C)
    cy = (traj[:, 2][:, None] + offs * np.sin(th))[:, None, :]
    ox = obs_states[:, :n, 0].T[:, :, None]                              # (n, K, 1)
    oy = obs_states[:, :n, 1].T[:, :, None]
    ot = obs_states[:, :n, 2].T[:, :, None]
    c, s = np.cos(ot), np.sin(ot)
    lx = c * (cx - ox) + s * (cy - oy)
    ly = -s * (cx - ox) + c * (cy - oy)
    hl = obs_half[:, 0][None, :, None]
    hw = obs_half[:, 1][None, :, None]
    qx = np.clip(lx, -hl, hl)
    qy = np.clip(ly, -hw, hw)
    inside = (np.abs(lx) <= hl) & (np.abs(ly) <= hw)
    dist = np.where(inside, -np.minimum(hl - np.abs(lx), hw - np.abs(ly)), np.hypot(lx - qx, ly - qy)) - radius
    hit = (dist <= 0.0) & obs_valid[:, :n].T[:, :, None].astype(bool)
    return bool(hit.any())
