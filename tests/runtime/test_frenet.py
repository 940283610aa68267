"""Frenet <-> Cartesian (SPEC §4): the analytic straight line and circle checks on the candidates the planner's
generation writes (candidates.generate_lon + generate_candidate, both lateral modes, and Planner.plan on a
circular road), the start-state conversion (cartesian_to_frenet) as the inverse of generation, look-up and
projection against the NumPy reference."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from reference import ref_planner as ref  # noqa: E402

from mhhtof.runtime.kernels import candidates as ck  # noqa: E402
from mhhtof.runtime.kernels import frenet as fk  # noqa: E402
from mhhtof.runtime.kernels import layout as L  # noqa: E402
from mhhtof.runtime.kernels.feasibility import OK, limits_vector  # noqa: E402
from mhhtof.runtime.kernels.layout import N_REF_FIELDS, R_DKAPPA, R_KAPPA, R_THETA, R_X, R_Y  # noqa: E402

N, DT = 31, 0.1


def _circle_ref(radius=20.0, ds=0.05, n=1500, half_width=6.0):
    """Exact kernel array of a circle of the given radius about (0, radius), counter-clockwise from the origin."""
    s = np.arange(n) * ds
    ref_arr = np.zeros((N_REF_FIELDS, n))
    ref_arr[R_X] = radius * np.sin(s / radius)
    ref_arr[R_Y] = radius * (1 - np.cos(s / radius))
    ref_arr[R_THETA] = s / radius
    ref_arr[R_KAPPA] = 1.0 / radius
    ref_arr[L.R_COS] = np.cos(ref_arr[R_THETA])
    ref_arr[L.R_SIN] = np.sin(ref_arr[R_THETA])
    ref_arr[[L.R_D_LEFT, L.R_D_LEFT_AHEAD, L.R_D_LEFT_BEHIND]] = half_width
    ref_arr[[L.R_D_RIGHT, L.R_D_RIGHT_AHEAD, L.R_D_RIGHT_BEHIND]] = -half_width
    return ref_arr


def _straight_ref(ds=0.5, n=400, half_width=6.0):
    """Exact kernel array of the x axis from the origin."""
    ref_arr = np.zeros((N_REF_FIELDS, n))
    ref_arr[R_X] = np.arange(n) * ds
    ref_arr[L.R_COS] = 1.0
    ref_arr[[L.R_D_LEFT, L.R_D_LEFT_AHEAD, L.R_D_LEFT_BEHIND]] = half_width
    ref_arr[[L.R_D_RIGHT, L.R_D_RIGHT_AHEAD, L.R_D_RIGHT_BEHIND]] = -half_width
    return ref_arr


def _generate(refa, ds, start, T, v_end, d_end, lat_time=False):
    """One candidate by the planner's own generation (profile, then lateral quintic and the conversion), with
    the feasibility checks on under limits wide enough to pass: the row (N_FIELDS, N) and the profile's arc."""
    lon = np.zeros((1, N, ck.N_LON))
    info = np.zeros((1, ck.N_LON_INFO))
    cand = np.full((1, L.N_FIELDS, N), np.nan)
    start = np.asarray(start, dtype=float)
    ck.generate_lon(lon, info, 0, ck.KIND_VELOCITY, T, v_end, 0.0, start, refa, ds, DT, N, 0.1, 0.1, 1.0, 8.0,
                    np.zeros(N_REF_FIELDS))
    limits = limits_vector(100.0, 100.0, 1e4, 100.0, 100.0, 0.5, lat_time=lat_time)
    code, _ = ck.generate_candidate(cand, 0, lon, 0, info[0, ck.LI_ARC], d_end, start, DT, N, limits, True)
    assert code == OK
    return cand[0], info[0, ck.LI_ARC]


def _longitudinal(start, T, v_end):
    """s(t) and its derivatives of a velocity-keeping profile, from the NumPy reference (extended past T)."""
    c = ref.quartic(start[0], start[1], start[2], v_end, 0.0, T)
    t = np.arange(N) * DT
    s, sd, sdd, _ = ref.poly_derivs(c, np.minimum(t, T))
    s_T = ref.poly_derivs(c, np.array([T]))[0][0]
    after = t > T
    return np.where(after, s_T + v_end * (t - T), s), np.where(after, v_end, sd), np.where(after, 0.0, sdd)


@pytest.mark.parametrize("lat_time", [False, True], ids=["d(s)", "d(t)"])
@pytest.mark.parametrize("d", [-1.5, 0.0, 2.0])
def test_straight_line_constant_offset_is_a_parallel_line(d, lat_time):
    """On the x axis a candidate with constant d is the line y = d: x = s, heading 0, kappa = yaw rate = 0,
    v = s_dot, a = s_ddot."""
    start = [3.0, 6.0, 0.5, d, 0.0, 0.0]
    T, v_end = 2.0, 9.0
    c, _ = _generate(_straight_ref(), 0.5, start, T, v_end, d, lat_time)
    s, sd, sdd = _longitudinal(start, T, v_end)
    np.testing.assert_allclose(c[L.F_X], s, atol=1e-9)
    np.testing.assert_allclose(c[L.F_Y], d, atol=1e-12)
    np.testing.assert_allclose(c[L.F_THETA], 0.0, atol=1e-12)
    np.testing.assert_allclose(c[L.F_KAPPA], 0.0, atol=1e-12)
    np.testing.assert_allclose(c[L.F_YAW_RATE], 0.0, atol=1e-12)
    np.testing.assert_allclose(c[L.F_V], sd, atol=1e-9)
    np.testing.assert_allclose(c[L.F_A], sdd, atol=1e-9)
    np.testing.assert_allclose(c[L.F_COS_THETA], 1.0, atol=1e-12)
    np.testing.assert_allclose(c[L.F_SIN_THETA], 0.0, atol=1e-12)


def test_straight_line_lane_change_is_the_graph_of_d():
    """On the x axis the candidate is the graph y = d(x - s0) of its lateral quintic: heading atan(d'),
    v = s_dot sqrt(1 + d'^2), kappa = d'' / (1 + d'^2)^(3/2), a = dv/dt = s_ddot sqrt(1 + d'^2)
    + s_dot^2 d' d'' / sqrt(1 + d'^2)."""
    start = [3.0, 6.0, 0.5, -1.0, 0.05, 0.01]
    T, v_end, d_end = 1.5, 6.0, 1.5
    c, arc = _generate(_straight_ref(), 0.5, start, T, v_end, d_end)
    s, sd, sdd = _longitudinal(start, T, v_end)
    b = ref.quintic(start[3], start[4], start[5], d_end, 0.0, 0.0, arc)
    d, dp, dpp, _ = ref.poly_derivs(b, np.clip(s - start[0], 0.0, arc))
    assert np.abs(dp).max() > 0.3                       # a real lane change, not a near-constant d
    root = np.sqrt(1.0 + dp * dp)
    np.testing.assert_allclose(c[L.F_X], s, atol=1e-9)
    np.testing.assert_allclose(c[L.F_Y], d, atol=1e-9)
    np.testing.assert_allclose(c[L.F_THETA], np.arctan(dp), atol=1e-9)
    np.testing.assert_allclose(c[L.F_V], sd * root, rtol=1e-9)
    np.testing.assert_allclose(c[L.F_KAPPA], dpp / root ** 3, atol=1e-9)
    np.testing.assert_allclose(c[L.F_A], sdd * root + sd * sd * dp * dpp / root, atol=1e-8)
    np.testing.assert_allclose(c[L.F_YAW_RATE], c[L.F_KAPPA] * c[L.F_V], atol=1e-12)


@pytest.mark.parametrize("lat_time", [False, True], ids=["d(s)", "d(t)"])
@pytest.mark.parametrize("d", [-3.0, 0.0, 2.5])
def test_circle_constant_offset_is_a_concentric_circle(d, lat_time):
    """On a circle of radius R a constant offset d is the circle of radius R - d about the same centre:
    position centre + (R - d)(sin phi, -cos phi) at phi = s / R, heading phi (tangent), kappa = 1 / (R - d),
    v = s_dot (R - d) / R, tangential a = s_ddot (R - d) / R, yaw rate = s_dot / R."""
    R, ds = 20.0, 0.01
    start = [2.0, 7.0, -0.4, d, 0.0, 0.0]
    T, v_end = 2.2, 10.0
    c, _ = _generate(_circle_ref(R, ds, 6000), ds, start, T, v_end, d, lat_time)
    s, sd, sdd = _longitudinal(start, T, v_end)
    phi = s / R
    scale = (R - d) / R
    # the kernel array is sampled every 1 cm: between samples the circle is a chord, ds^2 / (8 R) = 6e-7 m inside
    np.testing.assert_allclose(np.hypot(c[L.F_X], c[L.F_Y] - R), R - d, atol=1e-6)
    np.testing.assert_allclose(c[L.F_X], (R - d) * np.sin(phi), atol=1e-6)
    np.testing.assert_allclose(c[L.F_Y], R - (R - d) * np.cos(phi), atol=1e-6)
    np.testing.assert_allclose(c[L.F_THETA], phi, atol=1e-9)
    np.testing.assert_allclose(c[L.F_KAPPA], 1.0 / (R - d), rtol=1e-12)
    np.testing.assert_allclose(c[L.F_V], sd * scale, rtol=1e-9)
    np.testing.assert_allclose(c[L.F_A], sdd * scale, atol=1e-9)
    np.testing.assert_allclose(c[L.F_YAW_RATE], sd / R, rtol=1e-9)
    np.testing.assert_allclose(c[L.F_D], d, atol=1e-12)


def test_planner_on_a_circular_road_drives_a_concentric_circle():
    """The same check end to end: Planner.plan on a ring road of radius R with the ego on the circle R - d,
    tangent, at the matching yaw rate, and one end offset (n_d = 1, the corridor's centre d): the chosen
    trajectory keeps radius R - d and curvature 1 / (R - d), its heading stays tangent."""
    from mhhtof.runtime.config import PlannerConfig
    from mhhtof.runtime.planner import Planner, PlanStatus
    from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ReferencePath

    R, d, v0 = 30.0, 1.0, 6.0
    phi = np.linspace(0.0, 2.5, 2000)
    path = ReferencePath.from_points(np.column_stack((R * np.sin(phi), R * (1 - np.cos(phi)))), ds_m=0.25,
                                     smoothing_m=0.0)
    cfg = PlannerConfig.for_profile("vehicle", n_t=4, n_v=5, n_d=1)
    planner = Planner(cfg, path, Corridor.constant(path, d + 2.5, d - 2.5))
    res = planner.new_result()
    phi0 = 0.3
    ego = EgoState((R - d) * math.sin(phi0), R - (R - d) * math.cos(phi0), phi0, v0, 0.0, v0 / (R - d))
    assert planner.plan(ego, ObstacleSet.empty(cfg.n_steps), np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]),
                        res) == PlanStatus.OK
    tr = res.trajectory                                   # [t, x, y, theta, v, a, kappa, yaw rate]
    # the path is a polyline resampled every 0.25 m, its curvature from finite differences: to ~1e-3
    np.testing.assert_allclose(res.frenet[:, 3], d, atol=1e-3)
    np.testing.assert_allclose(np.hypot(tr[:, 1], tr[:, 2] - R), R - d, atol=1e-3)
    np.testing.assert_allclose(tr[:, 3], np.arctan2(tr[:, 1], R - tr[:, 2]), atol=1e-3)   # tangent: heading = phi
    np.testing.assert_allclose(tr[:, 6], 1.0 / (R - d), rtol=5e-3)
    np.testing.assert_allclose(tr[:, 4], res.frenet[:, 1] * (R - d) / R, rtol=1e-3)
    assert tr[-1, 4] > v0                                 # it moved along the ring, at the chosen speed


def test_start_state_conversion_inverts_generation():
    """cartesian_to_frenet (how the planner reads the measured state, prepare.start_state) recovers the Frenet
    state of every state the generation wrote, on random curved paths: the two conversions are one pair."""
    from mhhtof.runtime.world_model import Corridor, ReferencePath

    rng = np.random.default_rng(11)
    buf = np.empty(N_REF_FIELDS)
    back = np.empty(6)
    checked = 0
    for _ in range(6):
        heading = np.cumsum(rng.normal(0, 0.05, 60)) + rng.uniform(-np.pi, np.pi)
        path = ReferencePath.from_points(np.column_stack((np.cumsum(2.0 * np.cos(heading)),
                                                          np.cumsum(2.0 * np.sin(heading)))))
        refa = Corridor.constant(path, 4.0, -4.0).kernel_array()
        for _ in range(10):
            start = [rng.uniform(5, 20), rng.uniform(2, 10), rng.normal(0, 1), rng.uniform(-1.5, 1.5),
                     rng.normal(0, 0.1), rng.normal(0, 0.01)]
            c, _ = _generate(refa, path.ds_m, start, rng.uniform(1.1, 3.0), rng.uniform(2, 12),
                             rng.uniform(-2, 2))
            for k in range(N):
                fk.ref_lookup(refa, path.ds_m, c[L.F_S, k], buf)
                if 1.0 - buf[R_KAPPA] * c[L.F_D, k] < 0.05 or c[L.F_V, k] < 0.5:
                    continue
                fk.cartesian_to_frenet(c[L.F_S, k], buf[R_X], buf[R_Y], buf[R_THETA], buf[R_KAPPA], buf[R_DKAPPA],
                                       c[L.F_X, k], c[L.F_Y, k], c[L.F_THETA, k], c[L.F_KAPPA, k], c[L.F_V, k],
                                       c[L.F_A, k], back)
                want = c[[L.F_S, L.F_S_D, L.F_S_DD, L.F_D, L.F_D_P, L.F_D_PP], k]
                np.testing.assert_allclose(back, want, rtol=1e-7, atol=1e-7)
                checked += 1
    assert checked > 1000


def test_lookup_and_projection_match_reference():
    rng = np.random.default_rng(5)
    r = _circle_ref()
    ds = 0.05
    buf = np.empty(N_REF_FIELDS)
    sd = np.empty(2)
    for s in rng.uniform(-5, 80, 200):
        fk.ref_lookup(r, ds, s, buf)
        np.testing.assert_allclose(buf, ref.ref_lookup(r, ds, s)[:, 0], atol=1e-12)
    for _ in range(50):
        px, py = rng.uniform(-5, 25, 2)
        fk.project_point(r, ds, px, py, sd)
        np.testing.assert_allclose(sd, ref.project(r, ds, px, py), atol=1e-9)


def test_projection_on_circle_is_analytic():
    R = 20.0
    r = _circle_ref(R, 0.05)
    sd = np.empty(2)
    phi, d = 1.1, 1.5
    fk.project_point(r, 0.05, R * math.sin(phi) - math.sin(phi) * d, R * (1 - math.cos(phi)) + math.cos(phi) * d, sd)
    assert sd[0] == pytest.approx(R * phi, abs=2e-3) and sd[1] == pytest.approx(d, abs=1e-4)


def test_frame_at_matches_lookup_and_trig():
    rng = np.random.default_rng(9)
    for radius, ds in ((20.0, 0.05), (0.6, 0.5), (5.0, 0.5)):          # small and large heading steps
        r = _circle_ref(radius, ds, 400)
        buf = np.empty(N_REF_FIELDS)
        for s in rng.uniform(-3, 400 * ds + 3, 200):
            x, y, th, sn, c, k, dk, dl, dr = fk.frame_at(r, ds, s)
            fk.ref_lookup(r, ds, s, buf)
            np.testing.assert_allclose([x, y, th, k, dk, dl, dr],
                                       buf[[R_X, R_Y, R_THETA, R_KAPPA, R_DKAPPA, L.R_D_LEFT, L.R_D_RIGHT]],
                                       atol=1e-12)
            assert sn == pytest.approx(math.sin(th), abs=1e-12) and c == pytest.approx(math.cos(th), abs=1e-12)


def test_projection_window_ignores_the_other_leg_of_a_hairpin():
    # out along y = 0, a tight U-turn, back along y = 3: a point at y = 1.6 is nearer the return leg
    t = np.linspace(-np.pi / 2, np.pi / 2, 40)
    xy = np.concatenate((np.column_stack((np.linspace(0, 30, 31), np.zeros(31))),
                         np.column_stack((30 + 1.5 * np.cos(t[1:-1]), 1.5 + 1.5 * np.sin(t[1:-1]))),
                         np.column_stack((np.linspace(30, 0, 31), np.full(31, 3.0)))))
    from mhhtof.runtime.world_model import ReferencePath

    path = ReferencePath.from_points(xy, smoothing_m=0.2)
    r = path.kernel_array()
    out = np.empty(2)
    fk.project_point(r, path.ds_m, 10.0, 1.6, out)
    assert out[0] > 35.0                                  # global: the return leg
    fk.project_point_window(r, path.ds_m, 10.0, 1.6, 0.0, 20.0, out)
    assert out[0] == pytest.approx(10.0, abs=0.1) and out[1] == pytest.approx(1.6, abs=0.05)
