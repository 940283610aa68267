"""Frenet <-> Cartesian kernels (SPEC §4): analytic straight line and circle, NumPy reference, projection."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from reference import ref_planner as ref  # noqa: E402

from mhhtof.runtime.kernels import frenet as fk  # noqa: E402
from mhhtof.runtime.kernels import layout as L  # noqa: E402
from mhhtof.runtime.kernels.layout import N_REF_FIELDS, R_DKAPPA, R_KAPPA, R_THETA, R_X, R_Y  # noqa: E402


def _circle_ref(radius=20.0, ds=0.05, n=1500):
    s = np.arange(n) * ds
    ref_arr = np.zeros((N_REF_FIELDS, n))
    ref_arr[R_X] = radius * np.sin(s / radius)
    ref_arr[R_Y] = radius * (1 - np.cos(s / radius))
    ref_arr[R_THETA] = s / radius
    ref_arr[R_KAPPA] = 1.0 / radius
    ref_arr[L.R_COS] = np.cos(ref_arr[R_THETA])
    ref_arr[L.R_SIN] = np.sin(ref_arr[R_THETA])
    return ref_arr


def test_straight_line_is_identity():
    out = np.empty(6)
    # reference along +x: Cartesian = Frenet; heading atan(d'), speed s_d sqrt(1 + d'^2)
    fk.frenet_to_cartesian(3.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.5, 1.5, 0.0, 0.0, out)
    np.testing.assert_allclose(out, [3.0, 1.5, 0.0, 0.0, 2.0, 0.5], atol=1e-12)
    fk.frenet_to_cartesian(3.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 1.5, 0.3, 0.0, out)
    assert out[2] == pytest.approx(math.atan(0.3)) and out[4] == pytest.approx(2.0 * math.hypot(1, 0.3))
    assert out[5] == pytest.approx(0.0, abs=1e-12) and out[3] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("d", [-2.0, 0.0, 3.0])
def test_circle_offset_is_concentric_circle(d):
    """On a circle of radius R, constant d is a circle of radius R - d: kappa = 1/(R - d),
    v = s_d (R - d)/R, tangential a = s_dd (R - d)/R, heading = reference heading."""
    R = 20.0
    out = np.empty(6)
    phi = 0.7
    rx, ry = R * math.sin(phi), R * (1 - math.cos(phi))
    fk.frenet_to_cartesian(rx, ry, phi, 1 / R, 0.0, 4.0, 1.2, d, 0.0, 0.0, out)
    assert out[0] == pytest.approx(rx - math.sin(phi) * d)
    assert out[1] == pytest.approx(ry + math.cos(phi) * d)
    assert out[2] == pytest.approx(phi)
    assert out[3] == pytest.approx(1 / (R - d), rel=1e-12)
    assert out[4] == pytest.approx(4.0 * (R - d) / R, rel=1e-12)
    assert out[5] == pytest.approx(1.2 * (R - d) / R, rel=1e-12)


def test_kernel_matches_numpy_reference_and_round_trips():
    rng = np.random.default_rng(11)
    out = np.empty(6)
    back = np.empty(6)
    for _ in range(500):
        rx, ry = rng.normal(0, 50, 2)
        rth = rng.uniform(-np.pi, np.pi)
        rk = rng.uniform(-0.2, 0.2)
        rdk = rng.normal(0, 0.01)
        d = rng.uniform(-2, 2)
        if 1 - rk * d <= 0.05:
            continue
        sd, sdd, dp, dpp = rng.uniform(0.5, 10), rng.normal(0, 2), rng.normal(0, 0.3), rng.normal(0, 0.05)
        fk.frenet_to_cartesian(rx, ry, rth, rk, rdk, sd, sdd, d, dp, dpp, out)
        expect = ref.frenet_to_cartesian(rx, ry, rth, rk, rdk, sd, sdd, d, dp, dpp)
        np.testing.assert_allclose(out, expect, rtol=1e-9, atol=1e-9)
        fk.cartesian_to_frenet(5.0, rx, ry, rth, rk, rdk, out[0], out[1], out[2], out[3], out[4], out[5], back)
        np.testing.assert_allclose(back, [5.0, sd, sdd, d, dp, dpp], rtol=1e-7, atol=1e-7)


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
