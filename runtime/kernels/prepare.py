"""Cycle set-up kernels (SPEC §3): obstacle copy, start state with continuity, complexity and alpha_p, the
stop target, the longitudinal profiles of the grid. ``prepare`` runs them in order once per cycle.
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.kernels._jit import JIT, njit
from mhhtof.runtime.kernels.candidates import KIND_STOP, KIND_VELOCITY, generate_lon
from mhhtof.runtime.kernels.cycle_state import (A_ALPHA, A_BEST_J1, A_BEST_J2, A_COMPLEXITY, A_STOP_S, A_V_CAP,
                                                I_BEST, P_FOLLOW_DECEL, P_FOLLOW_LEAD_DECEL, P_FOLLOW_PASS_ROOM,
                                                P_FOLLOW_REACTION, P_A_PHYS, P_OBS_INTERACTION, P_REACH, P_CURVE_A_LAT, P_V_TOP, P_V_FOLLOW_TOP, P_V_LEAD, P_PERSON_MARGIN, P_V_LIMIT, P_KEEP_BACK,
                                                I_BEST_ROW,
                                                I_N_LON, I_REPLANNED, P_A_MAX, P_ALPHA_MAX, P_ALPHA_SLOPE,
                                                P_CONT_POS, P_CONT_VEL, P_CPLX_KAPPA_NORM, P_CPLX_LOOKAHEAD,
                                                P_CPLX_OBS_NORM, P_CPLX_RADIUS, P_DT, P_HORIZON, P_K_J, P_K_T,
                                                P_K_V, P_N_T, P_N_V, P_OFF_PATH, P_STOP_S, P_T_MIN, P_V_DESIRED,
                                                P_V_MAX, P_HALF_LENGTH, P_HALF_WIDTH, P_STOP_MARGIN, STATUS_OFF_PATH,
                                                STATUS_OK)
from mhhtof.runtime.kernels.frenet import (cartesian_to_frenet, frame_at, project_point, project_point_window,
                                           ref_lookup)
from mhhtof.runtime.kernels.layout import (FS_D, FS_S, FS_S_D, G_HALF_LENGTH, G_HALF_WIDTH, O_THETA, O_V, O_X,
                                           O_Y, R_DKAPPA, R_KAPPA, R_THETA, R_X, R_Y)
from mhhtof.runtime.kernels.polynomials import speed_grid
from mhhtof.runtime.kernels.risk import TYPE_BICYCLE, TYPE_PEDESTRIAN


@njit(**JIT)
def load_obstacles(src_state: np.ndarray, src_cov: np.ndarray, src_geom: np.ndarray, src_valid: np.ndarray,
                   src_types: np.ndarray, meas: np.ndarray, prm: np.ndarray, n_steps: int,
                   obs_state: np.ndarray, obs_cov: np.ndarray, obs_geom: np.ndarray, obs_valid: np.ndarray,
                   obs_type: np.ndarray) -> int:
    """Copy the obstacles that can matter this cycle into the planner's buffers; steps beyond the source's are
    invalid. Returns the number copied (n_obs).

    Obstacle j matters when at some valid step k its footprint comes within P_OBS_INTERACTION of where the ego
    can be at t_k: |p_j(k) - p_ego(0)| - r_j <= travel(t_k) + P_REACH + P_OBS_INTERACTION, with r_j the
    obstacle's bounding radius, travel(t) = min(v0 t + a_phys t^2 / 2, max(v0, v_max) t) the farthest the ego
    can get (physical acceleration, P_A_PHYS) and P_REACH the ego's own radius about its reference point. The
    obstacle's own motion is its prediction, checked at every step. P_OBS_INTERACTION is the largest distance at
    which a cost term still sees an obstacle (CostConfig's cut-offs) or the following speed cap looks ahead.
    """
    n_src = src_state.shape[0]
    m_src = src_state.shape[1]
    cap = obs_state.shape[0]
    ex = meas[0]
    ey = meas[1]
    v0 = meas[3] if meas[3] > 0.0 else 0.0
    v_top = prm[P_V_MAX] if prm[P_V_MAX] > v0 else v0
    a_phys = prm[P_A_PHYS]
    dt = prm[P_DT]
    base = prm[P_REACH] + prm[P_OBS_INTERACTION]
    n = 0
    for j in range(n_src):
        if n >= cap:
            break
        bound = math.sqrt(src_geom[j, 0] ** 2 + src_geom[j, 1] ** 2)
        near = False
        for k in range(min(n_steps, m_src)):
            if src_valid[j, k]:
                t = k * dt
                travel = v0 * t + 0.5 * a_phys * t * t
                if travel > v_top * t:
                    travel = v_top * t
                lim = travel + base + bound
                dx = src_state[j, k, 0] - ex
                dy = src_state[j, k, 1] - ey
                if dx * dx + dy * dy <= lim * lim:
                    near = True
                    break
        if not near:
            continue
        for k in range(n_steps):
            if k < m_src and src_valid[j, k]:
                obs_valid[n, k] = 1
                for f in range(4):
                    obs_state[n, k, f] = src_state[j, k, f]
                for f in range(3):
                    obs_cov[n, k, f] = src_cov[j, k, f]
            else:
                obs_valid[n, k] = 0
                for f in range(4):
                    obs_state[n, k, f] = 0.0
                for f in range(3):
                    obs_cov[n, k, f] = 0.0
        for f in range(3):
            obs_geom[n, f] = src_geom[j, f]
        if src_types[j] == TYPE_PEDESTRIAN or src_types[j] == TYPE_BICYCLE:   # a person's personal space
            obs_geom[n, G_HALF_LENGTH] += prm[P_PERSON_MARGIN]
            obs_geom[n, G_HALF_WIDTH] += prm[P_PERSON_MARGIN]
        obs_type[n] = src_types[j]
        n += 1
    return n


@njit(**JIT)
def start_state(ref: np.ndarray, ds: float, meas: np.ndarray, prev_fren: np.ndarray, prev_xyv: np.ndarray,
                prev_ok: bool, elapsed_steps: float, prm: np.ndarray, start: np.ndarray, rbuf: np.ndarray,
                ist: np.ndarray) -> int:
    """Frenet start state into start (N_FRENET,) (SPEC §3 start-state continuity); returns a status code.

    meas (6,) [x, y, theta, v, a, yaw_rate]; prev_fren (n_steps, 6) [s, s_d, s_dd, d, d', d''] and
    prev_xyv (n_steps, 3) [x, y, v] of the previous chosen trajectory, valid when prev_ok; elapsed_steps the
    time since its start in steps. The previous trajectory at that time is used when it is within
    P_CONT_POS of the measured position and P_CONT_VEL of the measured speed; otherwise the measured state is
    converted (Apollo cartesian_to_frenet) and ist[I_REPLANNED] = 1.
    """
    n_steps = prev_fren.shape[0]
    x = meas[0]
    y = meas[1]
    ist[I_REPLANNED] = 1
    used_prev = False
    if prev_ok and elapsed_steps >= 0.0 and elapsed_steps <= n_steps - 1:
        k0 = int(elapsed_steps)
        if k0 > n_steps - 2:
            k0 = n_steps - 2
        w = elapsed_steps - k0
        px = prev_xyv[k0, 0] + w * (prev_xyv[k0 + 1, 0] - prev_xyv[k0, 0])
        py = prev_xyv[k0, 1] + w * (prev_xyv[k0 + 1, 1] - prev_xyv[k0, 1])
        pv = prev_xyv[k0, 2] + w * (prev_xyv[k0 + 1, 2] - prev_xyv[k0, 2])
        if math.hypot(px - x, py - y) <= prm[P_CONT_POS] and abs(pv - meas[3]) <= prm[P_CONT_VEL]:
            for f in range(6):
                start[f] = prev_fren[k0, f] + w * (prev_fren[k0 + 1, f] - prev_fren[k0, f])
            used_prev = True
            ist[I_REPLANNED] = 0
    if not used_prev:
        s = np.nan
        if prev_ok:
            # search near where the previous plan expected the ego (a hairpin's other leg may be nearer)
            k0 = min(max(int(elapsed_steps), 0), n_steps - 1)
            hint = prev_fren[k0, 0]
            reach = 2.0 * prm[P_OFF_PATH] + 10.0
            project_point_window(ref, ds, x, y, hint - reach, hint + reach, rbuf)
            if abs(rbuf[1]) <= prm[P_OFF_PATH]:
                s = rbuf[0]
        if not (s == s):
            project_point(ref, ds, x, y, rbuf)
            s = rbuf[0]
        ref_lookup(ref, ds, s, rbuf)
        v = meas[3]
        kappa = meas[5] / v if abs(v) > 0.1 else 0.0
        cartesian_to_frenet(s, rbuf[R_X], rbuf[R_Y], rbuf[R_THETA], rbuf[R_KAPPA], rbuf[R_DKAPPA],
                            x, y, meas[2], kappa, v, meas[4], start)
    if start[FS_S_D] < 0.0 and prm[P_KEEP_BACK] == 0.0:
        # the Frenet grid moves forward: a start that drifts back (a stop profile's undershoot, a walker turned
        # on the spot) starts at rest; only a walk back the emergency pass chose goes on (Planner._backing)
        start[FS_S_D] = 0.0
    s_end = (ref.shape[1] - 1) * ds
    off = prm[P_OFF_PATH]
    if not (abs(start[FS_D]) <= off and start[FS_S] >= -off and start[FS_S] <= s_end + off):
        return STATUS_OFF_PATH
    for f in range(6):
        if not math.isfinite(start[f]):
            return STATUS_OFF_PATH
    return STATUS_OK


@njit(**JIT)
def complexity(ref: np.ndarray, ds: float, s0: float, ex: float, ey: float, obs_state: np.ndarray,
               obs_valid: np.ndarray, n_obs: int, prm: np.ndarray) -> float:
    """Local complexity c in [0, 1] (SPEC §3): max of obstacle density within P_CPLX_RADIUS (count / norm)
    and max |kappa| on the path ahead over P_CPLX_LOOKAHEAD (/ norm), each clipped to 1."""
    r2 = prm[P_CPLX_RADIUS] * prm[P_CPLX_RADIUS]
    count = 0
    for j in range(n_obs):
        if obs_valid[j, 0] != 0:
            dx = obs_state[j, 0, O_X] - ex
            dy = obs_state[j, 0, O_Y] - ey
            if dx * dx + dy * dy <= r2:
                count += 1
    c_obs = count / prm[P_CPLX_OBS_NORM]
    n = ref.shape[1]
    i0 = int(max(s0, 0.0) / ds)
    i1 = int((max(s0, 0.0) + prm[P_CPLX_LOOKAHEAD]) / ds) + 1
    kmax = 0.0
    for i in range(min(i0, n - 1), min(i1, n - 1) + 1):
        a = abs(ref[R_KAPPA, i])
        if a > kmax:
            kmax = a
    c_kappa = kmax / prm[P_CPLX_KAPPA_NORM]
    c = c_obs if c_obs > c_kappa else c_kappa
    if c > 1.0:
        c = 1.0
    return c


@njit(inline="always", **JIT)
def _road_user_on_path(ref: np.ndarray, ds: float, obs_state: np.ndarray, obs_geom: np.ndarray, j: int, s0: float,
                       reach: float, rbuf: np.ndarray):
    """Obstacle j at t0 seen from the path: (ahead, s, d, cos of its heading to the path's, its half-extents along
    the path normal and tangent, the corridor edges at s). ahead is False (the rest unset) unless s0 < s <= s0 +
    reach. The rectangle's extents: normal hl |sin rel| + hw |cos rel|, tangent hl |cos rel| + hw |sin rel|."""
    project_point_window(ref, ds, obs_state[j, 0, O_X], obs_state[j, 0, O_Y], s0 - 5.0, s0 + reach, rbuf)
    so = rbuf[0]
    do = rbuf[1]
    if so <= s0 or so > s0 + reach:
        return False, so, do, 0.0, 0.0, 0.0, 0.0, 0.0
    x, y, th, sn, c, kap, dkap, d_left, d_right = frame_at(ref, ds, so)
    rel = obs_state[j, 0, O_THETA] - th
    cr = math.cos(rel)
    ac = abs(cr)
    asn = abs(math.sin(rel))
    hl = obs_geom[j, G_HALF_LENGTH]
    hw = obs_geom[j, G_HALF_WIDTH]
    return True, so, do, cr, hl * asn + hw * ac, hl * ac + hw * asn, d_left, d_right


@njit(**JIT)
def stop_target(ref: np.ndarray, ds: float, start: np.ndarray, obs_state: np.ndarray, obs_valid: np.ndarray,
                obs_geom: np.ndarray, n_obs: int, prm: np.ndarray, rbuf: np.ndarray) -> float:
    """Fixed stop position s [m] for the stopping candidates (SPEC §3), NaN when none.

    The nearer of the caller's stop (P_STOP_S, e.g. the goal's end) and the point P_STOP_MARGIN behind the
    nearest standing obstacle (speed <= 0.3 m/s at t0) ahead that blocks the ego's lateral band: its footprint,
    projected on the path normal, comes within the ego half-width (+ 0.1 m) of the ego's offset d0. Obstacles
    are looked for within v_max * H + 20 m.
    """
    s0 = start[FS_S]
    d0 = start[FS_D]
    best = prm[P_STOP_S]
    reach = prm[P_V_MAX] * prm[P_HORIZON] + 20.0
    for j in range(n_obs):
        if obs_valid[j, 0] == 0 or obs_state[j, 0, O_V] > 0.3:
            continue
        ahead, so, do, cr, lat, lon_ext, d_left, d_right = _road_user_on_path(ref, ds, obs_state, obs_geom, j, s0,
                                                                              reach, rbuf)
        if not ahead:
            continue
        if abs(do - d0) > lat + prm[P_HALF_WIDTH] + 0.1:
            continue
        target = so - lon_ext - prm[P_HALF_LENGTH] - prm[P_STOP_MARGIN]
        if target > s0 + 0.05 and not (target >= best):       # NaN best: any target wins
            best = target
    return best


@njit(inline="always", **JIT)
def _braking_speed(b: float, t_r: float, room: float) -> float:
    """The highest speed [m/s] from which reacting for t_r and braking at b ends within room [m]: the root of
    v t_r + v^2 / (2 b) = room, 0 when room <= 0 (the following, stop and bend caps)."""
    if room <= 0.0:
        return 0.0
    bt = b * t_r
    return -bt + math.sqrt(bt * bt + 2.0 * b * room)


@njit(**JIT)
def follow_speed_cap(ref: np.ndarray, ds: float, start: np.ndarray, obs_state: np.ndarray, obs_valid: np.ndarray,
                     obs_geom: np.ndarray, n_obs: int, prm: np.ndarray, rbuf: np.ndarray) -> tuple[float, float]:
    """Anticipation (issue 8): (cap, u) - the highest speed [m/s] from which the ego can still stop behind the
    road user ahead (inf when none limits it), and that road user's speed along the path [m/s].

    A road user ahead counts when, at t0, it is ahead on the path (s > s0), its footprint projected on the path
    normal overlaps the ego's lateral band at d0 (as ``stop_target``), it stands (<= 0.3 m/s) or moves along the
    path (cos of its heading to the path's > 0.5: oncoming and crossing traffic are the collision test's), and
    the corridor leaves no room of P_FOLLOW_PASS_ROOM beside it to pass. With the gap g to it (bumper to bumper
    less P_STOP_MARGIN) and its speed u along the path, the ego at speed v can stop behind it after reacting for
    t_r and braking at b while it brakes at b_lead when v t_r + v^2 / (2 b) <= g + u^2 / (2 b_lead):
    v_cap = -b t_r + sqrt((b t_r)^2 + 2 b (g + u^2 / (2 b_lead))) (0 when the right side is <= 0). The planner
    lowers its desired speed to the smallest cap, so closing on slower traffic ends in following while a
    comfort braking candidate still exists, not in NO_FEASIBLE. The caller's stop position (P_STOP_S, ahead of
    s0) counts as a standing road user whose gap is stop - s0: the ego brakes for it as for a stopped car, so
    it stops there instead of rolling through while its target speed falls (the goal approach's "stop and
    wait", DEU_Schwetzingen-112_1). P_FOLLOW_DECEL = 0 switches it off.
    """
    b = prm[P_FOLLOW_DECEL]
    if not (b > 0.0):
        return np.inf, 0.0
    b_lead = prm[P_FOLLOW_LEAD_DECEL]
    t_r = prm[P_FOLLOW_REACTION]
    s0 = start[FS_S]
    d0 = start[FS_D]
    reach = prm[P_V_MAX] * prm[P_HORIZON] + 20.0
    cap = np.inf
    cap_u = 0.0
    stop = prm[P_STOP_S]
    if stop == stop and stop > s0:       # the caller's stop position: a standing lead with its rear at stop
        cap = _braking_speed(b, t_r, stop - s0)
    for j in range(n_obs):
        if obs_valid[j, 0] == 0:
            continue
        ahead, so, do, cr, lat, lon_ext, d_left, d_right = _road_user_on_path(ref, ds, obs_state, obs_geom, j, s0,
                                                                              reach, rbuf)
        if not ahead:
            continue
        v_o = obs_state[j, 0, O_V]
        standing = v_o <= 0.3
        if not standing and cr <= 0.5:
            continue
        if abs(do - d0) > lat + prm[P_HALF_WIDTH] + 0.1:
            continue
        room = d_left - (do + lat)
        right = (do - lat) - d_right
        if right > room:
            room = right
        if room >= prm[P_FOLLOW_PASS_ROOM]:
            continue
        gap = so - s0 - lon_ext - prm[P_HALF_LENGTH] - prm[P_STOP_MARGIN]
        u = 0.0 if standing else v_o * cr
        v = _braking_speed(b, t_r, gap + u * u / (2.0 * b_lead))
        if v < cap:
            cap = v
            cap_u = u
    return cap, cap_u


@njit(**JIT)
def curve_speed_cap(ref: np.ndarray, ds: float, start: np.ndarray, prm: np.ndarray) -> float:
    """Anticipation of bends (issue 8): the highest speed [m/s] from which the ego can still slow to every
    bend's speed ahead, inf when no bend limits it.

    A bend of path curvature kappa at s is taken at v_c = sqrt(P_CURVE_A_LAT / |kappa|) (P_CURVE_A_LAT: a share
    of the comfort lateral acceleration, so the lateral feasibility check keeps room for offsets and
    tracking). Reacting for t_r and braking at b (P_FOLLOW_REACTION, P_FOLLOW_DECEL), the ego at v reaches it
    slow enough when v t_r + (v^2 - v_c^2) / (2 b) <= s - s0, i.e. v <= -b t_r + sqrt((b t_r)^2 + v_c^2 +
    2 b (s - s0)), and never below v_c itself (an ego no faster than the bend allows has nothing to react to;
    without that floor the reaction term held it below v_c inside the bend itself). The path samples from s0 to the braking reach at v_max are scanned; P_CURVE_A_LAT = 0 or
    P_FOLLOW_DECEL = 0 switches it off. Without it a car reached a bend too fast for any comfort candidate
    (the horizon sees only ~3 s ahead) and answered NO_FEASIBLE or left its lane.
    """
    a_lat = prm[P_CURVE_A_LAT]
    b = prm[P_FOLLOW_DECEL]
    if not (a_lat > 0.0 and b > 0.0):
        return np.inf
    t_r = prm[P_FOLLOW_REACTION]
    v_max = prm[P_V_MAX]
    s0 = start[FS_S]
    reach = v_max * t_r + v_max * v_max / (2.0 * b) + 5.0
    n = ref.shape[1]
    i0 = int(max(s0, 0.0) / ds)
    i1 = int((max(s0, 0.0) + reach) / ds) + 1
    if i1 > n - 1:
        i1 = n - 1
    kappa_floor = a_lat / (v_max * v_max)        # flatter bends allow more than v_max anyway
    cap = np.inf
    for i in range(i0, i1 + 1):
        k = abs(ref[R_KAPPA, i])
        if k <= kappa_floor:
            continue
        gap = i * ds - s0
        if gap < 0.0:
            gap = 0.0
        v_c2 = a_lat / k
        v = _braking_speed(b, t_r, gap + v_c2 / (2.0 * b))
        v_c = math.sqrt(v_c2)
        if v < v_c:  # already no faster than the bend allows: nothing to react to
            v = v_c
        if v < cap:
            cap = v
    return cap


@njit(**JIT)
def build_profiles(ref: np.ndarray, ds: float, start: np.ndarray, prm: np.ndarray, lon: np.ndarray,
                   lon_info: np.ndarray, vbuf: np.ndarray, rbuf: np.ndarray, n_steps: int, stop_s: float) -> int:
    """All longitudinal profiles of the grid (n_T x (n_v [+ 1 stop at stop_s, unless NaN])); returns their
    number."""
    n_t = int(prm[P_N_T])
    n_v = int(prm[P_N_V])
    horizon = prm[P_HORIZON]
    t_min = prm[P_T_MIN]
    has_stop = stop_s == stop_s and stop_s > start[FS_S] + 0.05
    n = 0
    for a in range(n_t):
        T = horizon if n_t == 1 else t_min + a * (horizon - t_min) / (n_t - 1)
        v_hi = prm[P_V_TOP]
        if prm[P_V_FOLLOW_TOP] < v_hi:
            # the following cap holds at the end of the profile too: by T the ego has come closer and the cap has
            # fallen by about the braking it plans with, b T, but not below the lead's own speed
            v_f = prm[P_V_FOLLOW_TOP] - prm[P_FOLLOW_DECEL] * T
            if v_f < prm[P_V_LEAD]:
                v_f = prm[P_V_LEAD]
            if v_f < v_hi:
                v_hi = v_f
        speed_grid(start[FS_S_D], prm[P_A_MAX], v_hi, T, n_v, prm[P_V_DESIRED], vbuf)
        for b in range(n_v):
            generate_lon(lon, lon_info, n, KIND_VELOCITY, T, vbuf[b], 0.0, start, ref, ds, prm[P_DT], n_steps,
                         prm[P_K_J], prm[P_K_T], prm[P_K_V], prm[P_V_DESIRED], rbuf)
            n += 1
        if has_stop:
            generate_lon(lon, lon_info, n, KIND_STOP, T, 0.0, stop_s, start, ref, ds, prm[P_DT], n_steps,
                         prm[P_K_J], prm[P_K_T], prm[P_K_V], prm[P_V_DESIRED], rbuf)
            n += 1
    return n


@njit(**JIT)
def prepare(ref: np.ndarray, ds: float, meas: np.ndarray, prev_fren: np.ndarray, prev_xyv: np.ndarray,
            prev_ok: bool, elapsed_steps: float, obs_state: np.ndarray, obs_valid: np.ndarray,
            obs_geom: np.ndarray, n_obs: int, prm: np.ndarray, start: np.ndarray, lon: np.ndarray,
            lon_info: np.ndarray, vbuf: np.ndarray, rbuf: np.ndarray, ist: np.ndarray, acc: np.ndarray) -> int:
    """Start state, complexity -> alpha_p, stop target, following and bend speed caps (lower prm[P_V_DESIRED]),
    longitudinal profiles. Resets the counters. Returns a status."""
    for f in range(ist.shape[0]):
        ist[f] = 0
    for f in range(acc.shape[0]):
        acc[f] = 0.0
    ist[I_BEST] = -1
    ist[I_BEST_ROW] = -1
    acc[A_BEST_J2] = np.inf
    acc[A_BEST_J1] = np.inf
    n_steps = lon.shape[1]
    status = start_state(ref, ds, meas, prev_fren, prev_xyv, prev_ok, elapsed_steps, prm, start, rbuf, ist)
    if status != STATUS_OK:
        return status
    c = complexity(ref, ds, start[FS_S], meas[0], meas[1], obs_state, obs_valid, n_obs, prm)
    acc[A_COMPLEXITY] = c
    acc[A_ALPHA] = prm[P_ALPHA_MAX] - prm[P_ALPHA_SLOPE] * c
    stop_s = stop_target(ref, ds, start, obs_state, obs_valid, obs_geom, n_obs, prm, rbuf)
    acc[A_STOP_S] = stop_s
    follow, lead_u = follow_speed_cap(ref, ds, start, obs_state, obs_valid, obs_geom, n_obs, prm, rbuf)
    bend = curve_speed_cap(ref, ds, start, prm)
    cap = follow if follow < bend else bend
    acc[A_V_CAP] = cap
    if cap < prm[P_V_DESIRED]:
        prm[P_V_DESIRED] = cap
    # the caps also bound the grid's end speeds (build_profiles), so the ego does not wait for a collision to
    # brake: the bend cap as it is, the following cap falling by b T towards the lead's speed by the end time
    prm[P_V_TOP] = bend if bend < prm[P_V_MAX] else prm[P_V_MAX]
    if prm[P_V_LIMIT] < prm[P_V_TOP]:                 # the caller's speed limit (a goal's top, a lanelet's)
        prm[P_V_TOP] = prm[P_V_LIMIT]
    prm[P_V_FOLLOW_TOP] = follow
    prm[P_V_LEAD] = lead_u
    ist[I_N_LON] = build_profiles(ref, ds, start, prm, lon, lon_info, vbuf, rbuf, n_steps, stop_s)
    return STATUS_OK


__all__ = ["load_obstacles", "start_state", "complexity", "stop_target", "build_profiles", "prepare"]
