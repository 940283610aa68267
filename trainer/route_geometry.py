"""Geometry between a CommonRoad lanelet network and the planner's world model (numpy + commonroad objects).

Three steps of the scenario adapter (``mhhtof.trainer.scenario_adapter``) live here:

* ``successor_route``: the fallback route when commonroad-route-planner finds none: follow the successors of
  the initial lanelet (the one best aligned with the current heading) until a length is reached.
* ``fit_path_window``: the route's centre line spans whole lanelets and can start far behind the ego (up to
  160 m on the real files). We cut it to [s_ego - behind, s_end] and extend it by straight lines along the end
  tangents when the route is shorter than that window (documented: beyond the map the corridor copies the
  last mapped edges and the environment's off-road check decides).
* ``corridor_offsets``: lane-edge offsets d_left > 0 > d_right at each reference sample, by casting the
  sample's normal against the OUTER boundaries of the route's lanelets together with their same-direction
  neighbours (so lane changes along the route stay inside the corridor, oncoming lanes stay outside). A bound
  is outer when no lanelet of that set lies beside it. Samples whose rays hit nothing within ``max_offset_m``
  (the straight extensions, gaps at junctions) take the offsets of the nearest sample that hit.
"""

from __future__ import annotations

import math

import numpy as np


def route_lanelet_set(network, lanelet_ids: list[int], oncoming_for: set[int] | frozenset[int] = frozenset()
                      ) -> list[int]:
    """The route's lanelets plus every adjacent same-direction lanelet (transitively), in a stable order.

    ``oncoming_for``: route lanelets that also take their opposite-direction neighbour on the left, where
    they have no same-direction neighbour (a road with one lane each way, where passing a lane-blocking
    obstacle needs the oncoming lane; on multi-lane roads the ego passes in its own direction's lanes).
    """
    seen: dict[int, None] = {}
    stack = list(lanelet_ids)
    while stack:
        lid = stack.pop(0)
        if lid in seen:
            continue
        lanelet = network.find_lanelet_by_id(lid)
        if lanelet is None:
            continue
        seen[lid] = None
        if lanelet.adj_left is not None and lanelet.adj_left_same_direction:
            stack.append(lanelet.adj_left)
        if lanelet.adj_right is not None and lanelet.adj_right_same_direction:
            stack.append(lanelet.adj_right)
    if oncoming_for:
        for lid in lanelet_ids:
            if lid not in oncoming_for:
                continue
            lanelet = network.find_lanelet_by_id(lid)
            if lanelet is None:
                continue
            single = not ((lanelet.adj_left is not None and lanelet.adj_left_same_direction)
                          or (lanelet.adj_right is not None and lanelet.adj_right_same_direction))
            if single and lanelet.adj_left is not None and lanelet.adj_left_same_direction is False \
                    and network.find_lanelet_by_id(lanelet.adj_left) is not None:
                seen.setdefault(lanelet.adj_left, None)
    return list(seen)


def outer_boundary_segments(network, lanelet_ids: list[int]) -> np.ndarray:
    """Segments (M, 4) [ax, ay, bx, by] of the bounds of ``lanelet_ids`` with no member lanelet beside them."""
    members = set(lanelet_ids)
    segs = []
    for lid in lanelet_ids:
        lanelet = network.find_lanelet_by_id(lid)
        for vertices, adj, same in ((lanelet.left_vertices, lanelet.adj_left, lanelet.adj_left_same_direction),
                                    (lanelet.right_vertices, lanelet.adj_right, lanelet.adj_right_same_direction)):
            if adj is not None and adj in members:
                continue  # an inner bound between two lanes of the corridor (either direction)
            v = np.asarray(vertices, dtype=np.float64)
            if v.shape[0] >= 2:
                segs.append(np.column_stack((v[:-1], v[1:])))
    if not segs:
        return np.zeros((0, 4))
    return np.concatenate(segs)


def _ray_hits(origins: np.ndarray, dirs: np.ndarray, segs: np.ndarray, max_range: float) -> np.ndarray:
    """Smallest t in (0, max_range] with origin + t dir on a segment, per ray; inf where none. (N,)."""
    n = origins.shape[0]
    out = np.full(n, np.inf)
    if segs.shape[0] == 0:
        return out
    a = segs[:, 0:2]
    e = segs[:, 2:4] - a  # (M, 2)
    block = max(1, 2_000_000 // segs.shape[0])
    for start in range(0, n, block):
        o = origins[start:start + block, None, :]  # (B, 1, 2)
        d = dirs[start:start + block, None, :]
        # Solve o + t d = a + u e  ->  t = cross(a - o, e) / cross(d, e), u = cross(a - o, d) / cross(d, e).
        w = a[None, :, :] - o
        denom = d[..., 0] * e[None, :, 1] - d[..., 1] * e[None, :, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (w[..., 0] * e[None, :, 1] - w[..., 1] * e[None, :, 0]) / denom
            u = (w[..., 0] * d[..., 1] - w[..., 1] * d[..., 0]) / denom
        ok = (np.abs(denom) > 1e-12) & (u >= -1e-9) & (u <= 1 + 1e-9) & (t > 1e-6) & (t <= max_range)
        t = np.where(ok, t, np.inf)
        out[start:start + block] = t.min(axis=1)
    return out


def corridor_offsets(x: np.ndarray, y: np.ndarray, theta: np.ndarray, segs: np.ndarray,
                     max_offset_m: float, default_half_width_m: float,
                     min_offset_m: float = 0.05) -> tuple[np.ndarray, np.ndarray, float]:
    """(d_left (n,), d_right (n,), share of samples filled from neighbours) for the reference samples.

    d_left >= min_offset_m and d_right <= -min_offset_m always, so the corridor is never empty.
    """
    origins = np.column_stack((x, y))
    normals = np.column_stack((-np.sin(theta), np.cos(theta)))
    left = _ray_hits(origins, normals, segs, max_offset_m)
    right = _ray_hits(origins, -normals, segs, max_offset_m)
    hit = np.isfinite(left) & np.isfinite(right)
    n = x.shape[0]
    if hit.any():
        idx = np.flatnonzero(hit)
        # nearest sample that hit on both sides (ties to the lower index)
        pos = np.searchsorted(idx, np.arange(n))
        lo = idx[np.clip(pos - 1, 0, idx.size - 1)]
        hi = idx[np.clip(pos, 0, idx.size - 1)]
        nearest = np.where(np.abs(np.arange(n) - lo) <= np.abs(hi - np.arange(n)), lo, hi)
        left = np.where(hit, left, left[nearest])
        right = np.where(hit, right, right[nearest])
    else:
        left = np.full(n, default_half_width_m)
        right = np.full(n, default_half_width_m)
    d_left = np.maximum(left, min_offset_m)
    d_right = -np.maximum(right, min_offset_m)
    return d_left, d_right, float(1.0 - hit.mean()) if n else 0.0


def cumulative_length(points: np.ndarray) -> np.ndarray:
    """Arc length (n,) [m] along a polyline (n, 2)."""
    seg = np.hypot(np.diff(points[:, 0]), np.diff(points[:, 1]))
    return np.concatenate(([0.0], np.cumsum(seg)))


def project_on_polyline(points: np.ndarray, px: float, py: float) -> tuple[float, float]:
    """(s, distance) [m] of the point's nearest projection on the polyline (n, 2), n >= 2."""
    a = points[:-1]
    e = points[1:] - a
    len2 = np.einsum("ij,ij->i", e, e)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.clip(((px - a[:, 0]) * e[:, 0] + (py - a[:, 1]) * e[:, 1]) / len2, 0.0, 1.0)
    u = np.where(len2 > 0, u, 0.0)
    q = a + u[:, None] * e
    dist = np.hypot(q[:, 0] - px, q[:, 1] - py)
    i = int(np.argmin(dist))
    s = cumulative_length(points)
    return float(s[i] + u[i] * math.sqrt(len2[i])), float(dist[i])


def _point_at(points: np.ndarray, s_all: np.ndarray, s: float) -> np.ndarray:
    return np.array([np.interp(s, s_all, points[:, 0]), np.interp(s, s_all, points[:, 1])])


def fit_path_window(points: np.ndarray, s_start: float, s_end: float, step_m: float = 1.0) -> np.ndarray:
    """The polyline (n, 2) cut to arc lengths [s_start, s_end] and extended straight beyond its ends.

    Extension uses the direction of the last (first) 2 m of the polyline, sampled every ``step_m``.
    """
    s_all = cumulative_length(points)
    length = s_all[-1]
    inner_lo, inner_hi = max(s_start, 0.0), min(s_end, length)
    keep = (s_all > inner_lo) & (s_all < inner_hi)
    core = np.vstack((_point_at(points, s_all, inner_lo), points[keep], _point_at(points, s_all, inner_hi)))
    parts = []
    if s_start < 0.0:
        p0 = points[0]
        ref = _point_at(points, s_all, min(2.0, length))
        u = (p0 - ref) / max(np.linalg.norm(p0 - ref), 1e-9)
        n_ext = int(math.ceil(-s_start / step_m))
        parts.append(p0 + u * np.linspace(-s_start, 0.0, n_ext, endpoint=False)[:, None])
    parts.append(core)
    if s_end > length:
        p1 = points[-1]
        ref = _point_at(points, s_all, max(length - 2.0, 0.0))
        u = (p1 - ref) / max(np.linalg.norm(p1 - ref), 1e-9)
        n_ext = int(math.ceil((s_end - length) / step_m))
        parts.append(p1 + u * np.linspace(s_end - length, 0.0, n_ext, endpoint=False)[::-1][:, None])
    return np.vstack(parts)


def successor_route(network, start_ids: list[int], heading_rad: float | None, min_length_m: float,
                    max_lanelets: int = 50) -> list[int]:
    """Lanelet ids from the best-aligned start lanelet along first successors until ``min_length_m`` [m].

    Stops at the end of the network or when it would revisit a lanelet. Among several successors it takes
    the one whose direction at its start changes the heading least (straight on, where there is one).
    """
    def direction(lanelet, at_start: bool) -> float:
        c = np.asarray(lanelet.center_vertices)
        p, q = (c[0], c[min(1, len(c) - 1)]) if at_start else (c[max(len(c) - 2, 0)], c[-1])
        return math.atan2(q[1] - p[1], q[0] - p[0])

    def turn(a: float, b: float) -> float:
        return abs((b - a + math.pi) % (2 * math.pi) - math.pi)

    if not start_ids:
        return []
    lanelets = [network.find_lanelet_by_id(i) for i in start_ids]
    if heading_rad is not None:
        lanelets.sort(key=lambda ll: turn(heading_rad, direction(ll, True)))
    route = [lanelets[0].lanelet_id]
    length = float(cumulative_length(np.asarray(lanelets[0].center_vertices))[-1])
    current = lanelets[0]
    while length < min_length_m and len(route) < max_lanelets and current.successor:
        end_dir = direction(current, False)
        nxt = sorted((network.find_lanelet_by_id(i) for i in current.successor),
                     key=lambda ll: turn(end_dir, direction(ll, True)))[0]
        if nxt.lanelet_id in route:
            break
        route.append(nxt.lanelet_id)
        length += float(cumulative_length(np.asarray(nxt.center_vertices))[-1])
        current = nxt
    return route


def concatenated_centerline(network, lanelet_ids: list[int]) -> np.ndarray:
    """Centre vertices of consecutive lanelets joined into one polyline (n, 2), shared end points once."""
    pts = []
    for lid in lanelet_ids:
        c = np.asarray(network.find_lanelet_by_id(lid).center_vertices, dtype=np.float64)
        if pts and np.linalg.norm(pts[-1][-1] - c[0]) < 1e-6:
            c = c[1:]
        pts.append(c)
    return np.vstack(pts)


def polyline_curvature(points: np.ndarray) -> np.ndarray:
    """Signed discrete curvature (n,) [1/m] of a polyline (n, 2): turning angle over the mean neighbour gap
    (Menger-style, exact on a uniformly sampled circle to O(ds^2)); 0 at both ends."""
    k = np.zeros(points.shape[0])
    if points.shape[0] < 3:
        return k
    a = points[1:-1] - points[:-2]
    b = points[2:] - points[1:-1]
    turn = np.arctan2(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0], np.einsum("ij,ij->i", a, b))
    gap = 0.5 * (np.hypot(a[:, 0], a[:, 1]) + np.hypot(b[:, 0], b[:, 1]))
    k[1:-1] = turn / np.maximum(gap, 1e-9)
    return k


def limit_curvature(x: np.ndarray, y: np.ndarray, theta: np.ndarray, kappa: np.ndarray,
                    q_min: np.ndarray, q_max: np.ndarray, kappa_bound: float, ds_m: float,
                    window_m: float = 20.0, keep_weight: float = 1e-3, max_rounds: int = 12,
                    pinned: np.ndarray | None = None) -> np.ndarray:
    """Lateral shifts q (n,) [m] along the path's left normals that bring |kappa| <= ``kappa_bound`` [1/m].

    Curvature-limited smoothing within the corridor, as a bounded linear least-squares problem (the
    "minimum-curvature line" of racing-line planners, restricted to where it is needed). The shifted path
    is p_i = c_i + q_i n_i (c: the uniformly spaced samples (x, y), ds_m apart; n: their left normals); its
    curvature, linearised in q, is kappa_i(q) = [(c_{i-1} - 2 c_i + c_{i+1}) . n_i + q_{i-1} n_{i-1} . n_i
    - 2 q_i + q_{i+1} n_{i+1} . n_i] / ds^2. Only the samples within ``window_m`` of a place where
    |kappa| > bound move; we minimise sum_i w_i kappa_i(q)^2 + keep_weight sum_i q_i^2 subject to
    q_min <= q <= q_max (the room the lanes leave the ego, from the caller) and re-solve with w_i tripled
    where the bound is still exceeded (iteratively reweighted, at most ``max_rounds`` solves), so the bend
    widens into the room on either side only as far as needed and the path stays on the lane centre
    elsewhere. Where the lanes are too narrow the bound stays exceeded (the caller checks). The inside of
    each bend is capped at half its radius (1 - kappa q > 0.5, the shifted normals never cross).
    Arrays (n,); q_min <= 0 <= q_max is enforced. ``pinned`` (n,) bool marks samples that must not move
    (the adapter pins the path up to the ego's start, so the ego starts on it, aligned).
    """
    from scipy.optimize import lsq_linear  # scipy comes with commonroad-io (trainer side only)
    from scipy.sparse import diags, vstack

    n = x.shape[0]
    q = np.zeros(n)
    over = np.abs(kappa) > kappa_bound
    if n < 5 or not over.any():
        return q
    c = np.column_stack((x, y))
    nrm = np.column_stack((-np.sin(theta), np.cos(theta)))
    with np.errstate(divide="ignore"):
        inside = np.where(np.abs(kappa) > 1e-9, 0.5 / np.abs(kappa), np.inf)
    lo = np.minimum(np.where(kappa < 0, np.maximum(q_min, -inside), q_min), 0.0)  # right bend: centre on the right
    hi = np.maximum(np.where(kappa > 0, np.minimum(q_max, inside), q_max), 0.0)
    half = max(1, int(round(window_m / ds_m)))
    region = np.convolve(over, np.ones(2 * half + 1), mode="same") > 0
    region[[0, -1]] = False  # the path's ends stay where they are
    if pinned is not None:
        region &= ~np.asarray(pinned, dtype=bool)
    if not region.any():
        return q
    var, a_k, kap0 = _curvature_system(c, nrm, region, ds_m)
    keep = math.sqrt(keep_weight) * diags(np.ones(var.size))
    lb, ub = lo[var], np.maximum(hi[var], lo[var] + 1e-9)
    w = np.ones(kap0.size)
    best, best_k = q, math.inf
    for _ in range(max_rounds):
        a = vstack((diags(w) @ a_k, keep)).tocsr()
        b = np.concatenate((-w * kap0, np.zeros(var.size)))
        sol = lsq_linear(a.toarray(), b, bounds=(lb, ub), method="bvls").x  # a few hundred unknowns: dense
        k_new = kap0 + a_k @ sol
        worst = float(np.max(np.abs(k_new)))
        if worst > best_k - 1e-3:  # no longer improving: the lanes leave no more room
            break
        best_k = worst
        best = np.zeros(n)
        best[var] = sol
        bad = np.abs(k_new) > 0.98 * kappa_bound
        if not bad.any():
            break
        w[bad] *= 3.0
    return best


def _curvature_system(c: np.ndarray, nrm: np.ndarray, region: np.ndarray, ds_m: float):
    """(variable sample indices (m,), A (r, m) sparse, kappa0 (r,)): the linearised curvature
    kappa(q) = kappa0 + A q of the path c + q n at every interior sample touching a variable (see
    ``limit_curvature``); ``region`` (n,) bool marks the samples that may move."""
    from scipy.sparse import csr_matrix

    n = c.shape[0]
    var = np.flatnonzero(region)
    col = np.full(n, -1)
    col[var] = np.arange(var.size)
    rows = np.array([i for i in range(1, n - 1) if region[i - 1] or region[i] or region[i + 1]], dtype=np.int64)
    inv = 1.0 / (ds_m * ds_m)
    kap0 = np.einsum("ij,ij->i", c[rows - 1] - 2.0 * c[rows] + c[rows + 1], nrm[rows]) * inv
    r_idx, c_idx, vals = [], [], []
    for r, i in enumerate(rows):
        for j, coef in ((i - 1, float(nrm[i - 1] @ nrm[i])), (i, -2.0), (i + 1, float(nrm[i + 1] @ nrm[i]))):
            if col[j] >= 0:
                r_idx.append(r)
                c_idx.append(col[j])
                vals.append(coef * inv)
    return var, csr_matrix((vals, (r_idx, c_idx)), shape=(rows.size, var.size)), kap0


def fit_pose(x: np.ndarray, y: np.ndarray, theta: np.ndarray, q_min: np.ndarray, q_max: np.ndarray,
             ds_m: float, poses: list[tuple[int, float, float]], window_m: float = 15.0,
             keep_weight: float = 1e-3, pose_weight: float = 1e3,
             pinned: np.ndarray | None = None) -> np.ndarray:
    """Lateral shifts q (n,) [m] that make the path pass each pose (sample index, lateral offset [m], heading
    change [rad]) of ``poses``, bending smoothly within [q_min, q_max].

    For a goal that also fixes the heading (USA_Lanker-1_8: the recorded car cut a left turn, so its goal
    rectangle sits on the inside of the lane centre line and asks for a heading the centre line reaches
    only later); the adapter passes the ego's start pose and the goal pose. Same linearised model as
    ``limit_curvature``: minimise sum_i kappa_i(q)^2 + keep_weight sum_i q_i^2 + pose_weight sum_poses
    [(q_index - offset)^2 + ((q_{index+1} - q_{index-1}) / (2 ds) - tan(heading change))^2] over the samples
    from ``window_m`` before the first pose to ``window_m`` after the last (not ``pinned``), within the
    bounds (q_min <= 0 <= q_max enforced, except where a pose's own offset lies outside them). The pose
    terms are soft: where the lanes do not allow them the path gets as close as they do.
    """
    from scipy.optimize import lsq_linear
    from scipy.sparse import csr_matrix, diags, vstack

    n = x.shape[0]
    q = np.zeros(n)
    poses = [p for p in poses if 1 <= p[0] <= n - 2]
    if n < 5 or not poses:
        return q
    c = np.column_stack((x, y))
    nrm = np.column_stack((-np.sin(theta), np.cos(theta)))
    lo, hi = np.minimum(q_min, 0.0), np.maximum(q_max, 0.0)
    half = max(2, int(round(window_m / ds_m)))
    first, last = min(p[0] for p in poses), max(p[0] for p in poses)
    region = np.zeros(n, dtype=bool)
    region[max(1, first - half):min(n - 1, last + half + 1)] = True
    if pinned is not None:
        region &= ~np.asarray(pinned, dtype=bool)
    poses = [p for p in poses if region[p[0] - 1] and region[p[0]] and region[p[0] + 1]]
    if not poses:
        return q
    var, a_k, kap0 = _curvature_system(c, nrm, region, ds_m)
    col = np.full(n, -1)
    col[var] = np.arange(var.size)
    wp = math.sqrt(pose_weight)
    r_idx, c_idx, vals, rhs = [], [], [], []
    for k, (index, offset, dheading) in enumerate(poses):
        r_idx += [2 * k, 2 * k + 1, 2 * k + 1]
        c_idx += [col[index], col[index - 1], col[index + 1]]
        vals += [wp, -wp / (2 * ds_m), wp / (2 * ds_m)]
        rhs += [wp * offset, wp * math.tan(dheading)]
        lo[index], hi[index] = min(lo[index], offset), max(hi[index], offset)
    pose = csr_matrix((vals, (r_idx, c_idx)), shape=(2 * len(poses), var.size))
    a = vstack((a_k, math.sqrt(keep_weight) * diags(np.ones(var.size)), pose)).toarray()
    b = np.concatenate((-kap0, np.zeros(var.size), rhs))
    lb, ub = lo[var], np.maximum(hi[var], lo[var] + 1e-9)
    q[var] = lsq_linear(a, b, bounds=(lb, ub), method="bvls").x
    return q


def blocked_lanelets(network, lanelet_ids: list[int], states: np.ndarray, valid: np.ndarray,
                     static: np.ndarray, eligible: np.ndarray, sizes_m: np.ndarray, dt_s: float, ref,
                     d_left: np.ndarray,
                     d_right: np.ndarray, s_ego_m: float, pass_width_m: float, min_stand_s: float = 2.0,
                     stand_speed_mps: float = 0.3) -> set[int]:
    """Route lanelets (of ``lanelet_ids``) that a lane-blocking obstacle stands on, ahead of the ego.

    Lane-blocking: a static obstacle, or an ``eligible`` (K,) bool dynamic one (the adapter: pedestrians)
    that comes to a stop (speed <= ``stand_speed_mps``) and stays stopped until its data end, for at least
    ``min_stand_s`` [s] (a pedestrian standing in the lane; stopped cars are traffic to queue behind, not to
    overtake through the oncoming lane), standing ahead of ``s_ego_m`` on
    ``ref`` (a ReferencePath) such that neither side of it leaves ``pass_width_m`` [m] of the ego's lanes
    (lane edges d_left, d_right (n,) along ref) — its footprint taken as a disc of radius
    ``sizes_m`` (K,) / 2. states (K, T, 4) [x, y, theta, v], valid (K, T), static (K,).
    """
    route = set(lanelet_ids)
    out: set[int] = set()
    need = max(1, int(round(min_stand_s / dt_s)))
    for k in range(states.shape[0]):
        steps = np.flatnonzero(valid[k])
        if steps.size == 0:
            continue
        if not static[k]:
            if not eligible[k]:
                continue
            moving = np.flatnonzero(np.abs(states[k, steps, 3]) > stand_speed_mps)
            stood = steps.size - (moving[-1] + 1 if moving.size else 0)
            if stood < need:
                continue
        x, y = (float(v) for v in states[k, steps[-1], 0:2])
        s_o, d_o = ref.project(x, y)
        if s_o <= s_ego_m or s_o >= ref.length_m:
            continue
        left, right = float(np.interp(s_o, ref.s, d_left)), float(np.interp(s_o, ref.s, d_right))
        r = 0.5 * float(sizes_m[k])
        if d_o - r >= left or d_o + r <= right:
            continue  # beside the lanes, not in them
        if max(left - (d_o + r), (d_o - r) - right) >= pass_width_m:
            continue  # the ego passes it within its own lanes
        for lid in network.find_lanelet_by_position([np.array([x, y])])[0]:
            if lid in route:
                out.add(int(lid))
    return out
