"""Plain NumPy references for the cost, risk and geometry kernels (geometry.py, cost_mto.py, cost_dcmm.py,
risk.py), written from SPEC §5-8 without looking at the kernels' tricks:

- geometry: point-in-polygon by edge cross products and point-segment distances to the four edges;
- MTO: vectorised over steps, path heading by arcsin, constants read from CostConfig + profile directly
  (so the packing of ``mto_params`` is checked too);
- Gaussian masses: eigh of Sigma, the Minkowski octagon as a convex hull of corner sums, each slab's extent
  by clipping it, scipy's ndtr;
- integrals with ``np.trapezoid``; inverse covariance with ``np.linalg.inv``.
They take one candidate as ``c`` = cand[i] (N_FIELDS, n_steps).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import ndtr

from mhhtof.runtime.kernels import layout as L

VRU_TYPES = (4, 5, 6)   # ObstacleType.MOTORCYCLE, BICYCLE, PEDESTRIAN


# ----------------------------------------------------------------------------------------------------- geometry
def box_corners(ox: float, oy: float, theta: float, hl: float, hw: float) -> np.ndarray:
    """(4, 2) corners of the rectangle, counter-clockwise."""
    rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    local = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
    return local @ rot.T + np.array([ox, oy])


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0) if np.dot(ab, ab) > 0 else 0.0
    return float(np.linalg.norm(p - (a + t * ab)))


def ref_point_box_signed_distance(px, py, ox, oy, theta, hl, hw) -> float:
    corners = box_corners(ox, oy, theta, hl, hw)
    p = np.array([px, py])
    dists = [_segment_distance(p, corners[k], corners[(k + 1) % 4]) for k in range(4)]
    inside = all(np.cross(corners[(k + 1) % 4] - corners[k], p - corners[k]) >= 0 for k in range(4))
    return -min(dists) if inside else min(dists)


def ref_circle_obb_distance(cx, cy, r, ox, oy, theta, hl, hw) -> float:
    return ref_point_box_signed_distance(cx, cy, ox, oy, theta, hl, hw) - r


def circle_centres(x, y, theta, offsets) -> np.ndarray:
    offsets = np.asarray(offsets, dtype=float)
    return np.stack([x + offsets * math.cos(theta), y + offsets * math.sin(theta)], axis=1)


def ref_ego_obstacle_clearance(x, y, theta, offsets, radius, ox, oy, otheta, hl, hw) -> float:
    return min(ref_circle_obb_distance(cx, cy, radius, ox, oy, otheta, hl, hw)
               for cx, cy in circle_centres(x, y, theta, offsets))


# ----------------------------------------------------------------------------------------------------- MTO
def ref_obstacle_force(x, y, e_s, e_d, v_s, k, obs_state, obs_geom, obs_valid, cfg):
    """(F_s, F_d, nearest index or -1) per paper eq. 21-23 with the magnitude clamped at 0 (SPEC §6)."""
    f = np.zeros(2)
    nearest, nearest_r = -1, np.inf
    ego = np.array([x, y])
    for j in range(obs_state.shape[0]):
        if not obs_valid[j, k]:
            continue
        delta = ego - obs_state[j, k, :2]
        r = float(np.linalg.norm(delta))
        if r > cfg.influence_radius_m:
            continue
        if r < nearest_r:
            nearest, nearest_r = j, r
        if r < 1e-9:
            continue
        n = delta / r
        n_s, n_d = float(n @ e_s), float(n @ e_d)
        cos_t = v_s / (abs(v_s) + cfg.eps_theta_mps) * n_s
        r_s = abs(delta @ e_s) + cfg.b_safe_s_m * (1 + cfg.eta_s * (1 - cos_t))
        r_d = abs(delta @ e_d) + cfg.b_safe_d_m * (1 + cfg.eta_d * (1 - cos_t ** 2))
        mag = 0.5 * obs_geom[j, L.G_MASS] * obs_state[j, k, L.O_V] ** 2 * r * (r_s ** -2 - r_d ** -2)
        f += max(mag, 0.0) * np.array([n_s, n_d])
    return f[0], f[1], nearest


def ref_path_axes(c: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit tangent e_s and normal e_d of the reference path at the ego's s, step k."""
    v = c[L.F_V, k]
    if v > 1e-6:
        dtheta = math.asin(float(np.clip(c[L.F_D_D, k] / v, -1, 1)))
    else:
        dtheta = math.atan(c[L.F_D_P, k])
    th = c[L.F_THETA, k] - dtheta
    return np.array([math.cos(th), math.sin(th)]), np.array([-math.sin(th), math.cos(th)])


def ref_mto_cost(c, dt, obs_state, obs_cov, obs_geom, obs_valid, cfg, profile, v_desired=None) -> float:
    """Normalised S_mto = H mean(L_s + L_d) / (E_ref H) of one candidate c (N_FIELDS, n)."""
    n = c.shape[1]
    m = profile.mass_kg
    v_des = profile.v_desired_mps if v_desired is None else v_desired
    sin_phi = float(np.clip(cfg.lambda_ter * cfg.b_bump * v_des / cfg.v_law_mps, -1, 1))
    f_ter_s = m * cfg.g_mps2 * sin_phi
    f_ter_d = m * cfg.g_mps2 * cfg.cross_slope_sin
    lam_s, lam_u = cfg.lambda_s_s2 * m, cfg.lambda_u_per_s2 * m
    lsum = np.zeros(n)
    for k in range(n):
        e_s, e_d = ref_path_axes(c, k)
        fs, fd, nearest = ref_obstacle_force(c[L.F_X, k], c[L.F_Y, k], e_s, e_d, c[L.F_S_D, k], k,
                                             obs_state, obs_geom, obs_valid, cfg)
        trace = 0.0 if nearest < 0 else obs_cov[nearest, k, L.C_XX] + obs_cov[nearest, k, L.C_YY]
        centre = 0.5 * (c[L.F_D_LEFT, k] + c[L.F_D_RIGHT, k])
        w = c[L.F_D_LEFT, k] - c[L.F_D_RIGHT, k]
        d = c[L.F_D, k] - centre
        f_lane = cfg.lane_force_sign * m * cfg.b_type_per_s2 * (w / 2 - abs(d)) * d / math.hypot(d, cfg.eps_lane_m)
        vs, vd = c[L.F_S_D, k], c[L.F_D_D, k]
        l_s = 0.5 * m * vs ** 2 - (f_ter_s + fs) * vs + lam_s * c[L.F_S_DD, k] ** 2 + lam_u * trace
        l_d = 0.5 * m * vd ** 2 - (f_lane - f_ter_d + fd) * vd + lam_s * c[L.F_D_DD, k] ** 2 + lam_u * trace
        lsum[k] = l_s + l_d
    horizon = (n - 1) * dt
    s_mto = horizon * lsum.mean()
    e_ref = cfg.mto_reference_fraction * 0.5 * m * max(profile.v_desired_mps, 0.1) ** 2
    return s_mto / (e_ref * horizon)


# ----------------------------------------------------------------------------------------------------- Gaussians
N_SLABS = 6   # must equal risk.N_SLABS (test_risk checks): the bound is defined by its slab count


def _principal(cov):
    """(axes (2, 2) columns u then w, sigma (2,)): u = eigenvector of the larger eigenvalue."""
    evals, vecs = np.linalg.eigh(np.asarray(cov, dtype=float))
    if abs(evals[1] - evals[0]) <= 1e-15 * abs(evals.sum()):
        vecs = np.eye(2)[:, ::-1]
        evals = evals[::-1] * 0 + evals.mean()
    axes = vecs[:, ::-1]
    return axes, np.sqrt(np.maximum(evals[::-1], 1e-12))


def _convex_hull(points: np.ndarray) -> np.ndarray:
    """Monotone-chain convex hull, counter-clockwise."""
    pts = sorted(map(tuple, np.round(points, 15)))
    def half(seq):
        out = []
        for p in seq:
            while len(out) >= 2 and np.cross(np.subtract(out[-1], out[-2]), np.subtract(p, out[-2])) <= 0:
                out.pop()
            out.append(p)
        return out
    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _polygon_w_range(poly: np.ndarray, u0: float, u1: float) -> tuple[float, float]:
    """min and max of w over the convex polygon (n, 2) restricted to u in [u0, u1]."""
    ws = [w for u, w in poly if u0 <= u <= u1]
    for k in range(len(poly)):
        (ua, wa), (ub, wb) = poly[k], poly[(k + 1) % len(poly)]
        for uc in (u0, u1):
            if min(ua, ub) <= uc <= max(ua, ub) and ua != ub:
                ws.append(wa + (uc - ua) * (wb - wa) / (ub - ua))
    return min(ws), max(ws)


def ref_region_mass(mean, cov, x, y, theta, hl, hw, disc, box_theta=0.0, box_hl=0.0, box_hw=0.0,
                    n_slabs=6) -> float:
    """Slab bound of the Gaussian mass over  footprint (+) obstacle box  (see risk.py), built independently:
    the octagon as the convex hull of corner sums, slabs clipped from it; disc via the rounded box."""
    axes, sig = _principal(cov)
    rel = np.array([x, y]) - np.asarray(mean, dtype=float)
    centre = rel @ axes
    ob = np.abs(box_corners(0.0, 0.0, box_theta, box_hl, box_hw) @ axes).max(axis=0)   # principal-frame box
    if disc:
        r = hl
        u_lo, u_hi = centre[0] - r - ob[0], centre[0] + r + ob[0]
    else:
        ego = box_corners(rel[0], rel[1], theta, hl, hw) @ axes
        box = np.array([[ob[0], ob[1]], [-ob[0], ob[1]], [-ob[0], -ob[1]], [ob[0], -ob[1]]])
        poly = _convex_hull((ego[:, None, :] + box[None, :, :]).reshape(-1, 2))
        u_lo, u_hi = poly[:, 0].min(), poly[:, 0].max()
    edges = np.linspace(u_lo, u_hi, n_slabs + 1)
    total = 0.0
    for u0, u1 in zip(edges[:-1], edges[1:]):
        if disc:
            uc = min(max(centre[0], u0), u1)               # slab point nearest the rounded box's axis
            gap = max(0.0, abs(uc - centre[0]) - ob[0])
            half = ob[1] + math.sqrt(max(r * r - gap * gap, 0.0))
            w0, w1 = centre[1] - half, centre[1] + half
        else:
            w0, w1 = _polygon_w_range(poly, u0, u1)
        total += (ndtr(u1 / sig[0]) - ndtr(u0 / sig[0])) * (ndtr(w1 / sig[1]) - ndtr(w0 / sig[1]))
    return float(min(max(total, 0.0), 1.0))


def _footprint(profile):
    if getattr(profile, "disc", False):
        return profile.width_m / 2, profile.width_m / 2, True
    return profile.length_m / 2, profile.width_m / 2, False


def _cov(obs_cov, j, k):
    return np.array([[obs_cov[j, k, L.C_XX], obs_cov[j, k, L.C_XY]], [obs_cov[j, k, L.C_XY], obs_cov[j, k, L.C_YY]]])


# ----------------------------------------------------------------------------------------------------- DCMM
def ref_stage2_terms(c, dt, t_end, v_desired, obs_state, obs_cov, obs_geom, obs_valid, offsets, radius,
                     weights, cfg, profile) -> np.ndarray:
    """The six normalised stage-2 terms (SPEC §7), PHI order, no early exits."""
    n = c.shape[1]
    horizon = (n - 1) * dt
    t = np.arange(n) * dt
    K = obs_state.shape[0]
    v_ref = max(profile.v_desired_mps, 0.1)
    phi = np.zeros(L.N_PHI)
    phi[L.PHI_AE] = np.trapezoid(c[L.F_A] ** 2, dx=dt) / (cfg.ae_reference_fraction * profile.a_max_mps2 ** 2 * horizon)
    phi[L.PHI_JM] = np.trapezoid(c[L.F_JERK] ** 2, dx=dt) / (cfg.jm_reference_fraction * profile.j_max_mps3 ** 2
                                                              * horizon)
    vo = np.trapezoid(np.abs(c[L.F_V] - v_desired), dx=dt) + (c[L.F_V, -1] - v_desired) ** 2
    phi[L.PHI_VO] = vo / (cfg.vo_reference_fraction * (v_ref * horizon + v_ref ** 2))
    opp, rfp, sc = np.zeros(n), np.zeros(n), np.zeros(n)
    for k in range(n):
        x, y, th, v = c[L.F_X, k], c[L.F_Y, k], c[L.F_THETA, k], c[L.F_V, k]
        clear = [ref_ego_obstacle_clearance(x, y, th, offsets, radius, *obs_state[j, k, :3],
                                            obs_geom[j, L.G_HALF_LENGTH], obs_geom[j, L.G_HALF_WIDTH])
                 for j in range(K) if obs_valid[j, k]]
        if clear and min(clear) <= cfg.opp_cutoff_m:
            opp[k] = 1.0 / max(min(clear), cfg.opp_clearance_floor_m) ** 2
        wsc = max(0.0, 1.0 - t[k] / t_end) if t_end > 0 else 0.0
        for j in range(K):
            if not obs_valid[j, k]:
                continue
            cov = _cov(obs_cov, j, k)
            mean = obs_state[j, k, :2]
            rfp[k] += ref_region_mass(mean, cov, x, y, th, *_footprint(profile), n_slabs=cfg.rfp_slabs)
            dp = np.array([x, y]) - mean
            if np.linalg.norm(dp) <= cfg.sc_cutoff_m and wsc > 0:
                vj, thj = obs_state[j, k, L.O_V], obs_state[j, k, L.O_THETA]
                dv = v * np.array([math.cos(th), math.sin(th)]) - vj * np.array([math.cos(thj), math.sin(thj)])
                d_m = math.sqrt(dp @ np.linalg.inv(cov) @ dp + dv @ dv / cfg.sc_sigma_v_mps ** 2)
                sc[k] += wsc / max(d_m, cfg.sc_distance_floor)
    phi[L.PHI_OPP] = np.trapezoid(opp, dx=dt) * (cfg.opp_reference_clearance_widths * profile.width_m) ** 2 / horizon
    phi[L.PHI_RFP] = np.trapezoid(rfp, dx=dt) / (cfg.rfp_reference_mass * horizon)
    phi[L.PHI_SC] = np.trapezoid(sc, dx=dt) / (cfg.sc_reference_inverse_distance * horizon)
    if K == 0:
        phi[[L.PHI_OPP, L.PHI_RFP, L.PHI_SC]] = 0.0
    phi[np.asarray(weights) == 0.0] = 0.0
    return phi


# ----------------------------------------------------------------------------------------------------- risk
def ref_harm(dv, v50, width) -> float:
    return float(1.0 / (1.0 + np.exp(-(dv - v50) / width)))


def ref_trajectory_risk(c, obs_state, obs_cov, obs_geom, obs_valid, obs_type, offsets, radius, cfg,
                        profile) -> tuple[float, float]:
    """(ego risk, obstacle risk) = max over steps of sum over obstacles of P_collision * harm (SPEC §8)."""
    ego_vru = getattr(profile, "disc", False) or profile.name == "pedestrian"
    ego_v50, ego_w = ((cfg.harm_v50_vru_mps, cfg.harm_width_vru_mps) if ego_vru
                      else (cfg.harm_v50_occupant_mps, cfg.harm_width_occupant_mps))
    m_e = profile.mass_kg
    n = c.shape[1]
    ego_sum, obs_sum = np.zeros(n), np.zeros(n)
    for k in range(n):
        x, y, th, v = c[L.F_X, k], c[L.F_Y, k], c[L.F_THETA, k], c[L.F_V, k]
        for j in range(obs_state.shape[0]):
            if not obs_valid[j, k]:
                continue
            xj, yj, thj, vj = obs_state[j, k]
            p = ref_region_mass(np.array([xj, yj]), _cov(obs_cov, j, k), x, y, th, *_footprint(profile), thj,
                                obs_geom[j, L.G_HALF_LENGTH], obs_geom[j, L.G_HALF_WIDTH], n_slabs=cfg.risk_slabs)
            v_rel = np.hypot(v * math.cos(th) - vj * math.cos(thj), v * math.sin(th) - vj * math.sin(thj))
            m_j = obs_geom[j, L.G_MASS]
            ego_sum[k] += p * ref_harm(m_j / (m_e + m_j) * v_rel, ego_v50, ego_w)
            if int(obs_type[j]) in VRU_TYPES:
                obs_sum[k] += p * ref_harm(m_e / (m_e + m_j) * v_rel, cfg.harm_v50_vru_mps, cfg.harm_width_vru_mps)
            else:
                obs_sum[k] += p * ref_harm(m_e / (m_e + m_j) * v_rel, cfg.harm_v50_occupant_mps,
                                           cfg.harm_width_occupant_mps)
    return float(ego_sum.max(initial=0.0)), float(obs_sum.max(initial=0.0))


# ----------------------------------------------------------------------------------------------------- scenes
MASS_BY_TYPE = np.array([1500.0, 1500.0, 10000.0, 12000.0, 250.0, 90.0, 75.0, 1500.0])


def random_scene(rng: np.random.Generator, n_cand: int = 3, n_steps: int = 31, n_obs: int = 6,
                 dt: float = 0.1, spread_m: float = 12.0, general_cov: bool = False):
    """Seeded random candidates and obstacles (shapes as layout.py). Not physically consistent beyond what
    the kernels assume (|d_dot| <= v). Returns dict with cand, obs_state, obs_cov, obs_geom, obs_valid,
    obs_type."""
    t = np.arange(n_steps) * dt
    cand = np.zeros((n_cand, L.N_FIELDS, n_steps))
    for i in range(n_cand):
        v = np.clip(rng.uniform(0, 9) + rng.normal(0, 1.5) * t, 0, 14)
        if i == 0:
            v[:5] = 0.0   # some states at rest (path-axis fallback)
        theta = rng.uniform(-np.pi, np.pi) + np.cumsum(rng.normal(0, 0.05, n_steps))
        x = rng.normal(0, 3) + np.cumsum(v * np.cos(theta)) * dt
        y = rng.normal(0, 3) + np.cumsum(v * np.sin(theta)) * dt
        u = rng.uniform(0.7, 1.0, n_steps)
        cand[i, L.F_S_D] = v * u
        cand[i, L.F_D_D] = v * np.sqrt(1 - u ** 2) * rng.choice([-1, 1], n_steps)
        for f in (L.F_S_DD, L.F_D_DD, L.F_A):
            cand[i, f] = rng.normal(0, 1.0, n_steps)
        for f in (L.F_S_DDD, L.F_D_DDD, L.F_JERK):
            cand[i, f] = rng.normal(0, 2.0, n_steps)
        cand[i, L.F_D] = rng.uniform(-2.0, 2.0, n_steps)
        cand[i, L.F_D_P] = rng.normal(0, 0.2, n_steps)
        cand[i, L.F_D_PP] = rng.normal(0, 0.1, n_steps)
        cand[i, L.F_D_PPP] = rng.normal(0, 0.1, n_steps)
        cand[i, L.F_X], cand[i, L.F_Y], cand[i, L.F_THETA], cand[i, L.F_V] = x, y, theta, v
        cand[i, L.F_COS_THETA], cand[i, L.F_SIN_THETA] = np.cos(theta), np.sin(theta)
        cand[i, L.F_T] = t
        cand[i, L.F_S] = np.cumsum(cand[i, L.F_S_D]) * dt
        cand[i, L.F_D_LEFT] = rng.uniform(1.5, 3.0)
        cand[i, L.F_D_RIGHT] = -rng.uniform(1.5, 3.0)
    ref = cand[0]
    obs_state = np.zeros((n_obs, n_steps, 4))
    obs_cov = np.zeros((n_obs, n_steps, 3))
    types = rng.integers(0, 8, n_obs)
    geom = np.zeros((n_obs, 3))
    for j in range(n_obs):
        k0 = rng.integers(0, n_steps)
        start = np.array([ref[L.F_X, k0], ref[L.F_Y, k0]]) + rng.normal(0, spread_m, 2)
        th = rng.uniform(-np.pi, np.pi)
        vj = 0.0 if types[j] == 7 else rng.uniform(0, 8)
        obs_state[j, :, 0] = start[0] + vj * math.cos(th) * (t - t[k0])
        obs_state[j, :, 1] = start[1] + vj * math.sin(th) * (t - t[k0])
        obs_state[j, :, 2] = th
        obs_state[j, :, 3] = vj
        lon = (0.2 + 0.3 * t) ** 2
        lat = (0.2 + 0.1 * t) ** 2
        ang = th if not general_cov else th + rng.uniform(-1, 1)
        c, s = math.cos(ang), math.sin(ang)
        obs_cov[j, :, 0] = c * c * lon + s * s * lat
        obs_cov[j, :, 1] = c * s * (lon - lat)
        obs_cov[j, :, 2] = s * s * lon + c * c * lat
        geom[j] = [rng.uniform(0.2, 3.0), rng.uniform(0.2, 1.2), MASS_BY_TYPE[types[j]]]
    valid = (rng.random((n_obs, n_steps)) > 0.1).astype(np.uint8)
    return dict(cand=cand, obs_state=obs_state, obs_cov=obs_cov, obs_geom=geom, obs_valid=valid,
                obs_type=types.astype(np.int64))
