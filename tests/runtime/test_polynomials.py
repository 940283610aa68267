"""Closed-form polynomial kernels (SPEC §3): boundary conditions to 1e-9, agreement with np.linalg.solve of the
paper's A1/B1 system, exact jerk integrals, grids of the terminal manifold."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from reference import ref_planner as ref  # noqa: E402

from mhhtof.runtime.kernels import polynomials as poly  # noqa: E402


def _bc_values(c, t):
    """(x, x', x'', x''') of the quintic c (6,) at t, by generation's own evaluation (poly_eval_tuple)."""
    return np.array(poly.poly_eval_tuple(*c, t))


@pytest.mark.parametrize("seed", range(5))
def test_quintic_boundary_conditions_hold(seed):
    rng = np.random.default_rng(seed)
    for _ in range(200):
        x0, v0, a0, x1, v1, a1 = rng.normal(0, 5, 6)
        T = rng.uniform(0.05, 6.0)
        c = np.array(poly.quintic_tuple(x0, v0, a0, x1, v1, a1, T))
        start = _bc_values(c, 0.0)
        end = _bc_values(c, T)
        scale = 1 + np.abs([x0, v0, a0, x1, v1, a1]).max()
        np.testing.assert_allclose(start[:3], [x0, v0, a0], atol=1e-9 * scale)
        np.testing.assert_allclose(end[:3], [x1, v1, a1], atol=1e-9 * scale)
        np.testing.assert_allclose(c, ref.quintic(x0, v0, a0, x1, v1, a1, T), rtol=1e-8, atol=1e-9 * scale / T ** 5)


def test_quartic_boundary_conditions_hold():
    rng = np.random.default_rng(7)
    for _ in range(500):
        x0, v0, a0, v1, a1 = rng.normal(0, 5, 5)
        T = rng.uniform(0.1, 6.0)
        c = np.array(poly.quartic_tuple(x0, v0, a0, v1, a1, T))
        end = _bc_values(c, T)
        assert c[0] == x0 and c[1] == v0 and c[2] == 0.5 * a0 and c[5] == 0.0
        assert abs(end[1] - v1) < 1e-9 * (1 + abs(v1) + abs(v0)) and abs(end[2] - a1) < 1e-9 * (1 + abs(a0) + abs(a1))
        np.testing.assert_allclose(c, ref.quartic(x0, v0, a0, v1, a1, T), rtol=1e-8, atol=1e-9)


def test_evaluation_matches_numpy_polynomial():
    rng = np.random.default_rng(4)
    for _ in range(200):
        c = rng.normal(0, 3, 6)
        t = rng.uniform(-1.0, 6.0)
        want = [float(v) for v in ref.poly_derivs(c, t)]
        np.testing.assert_allclose(_bc_values(c, t), want, rtol=1e-12, atol=1e-9)


def test_jerk_integral_is_exact():
    rng = np.random.default_rng(3)
    for _ in range(50):
        T = rng.uniform(0.5, 5.0)
        c = np.array(poly.quintic_tuple(*rng.normal(0, 3, 6), T))
        np.testing.assert_allclose(poly.jerk_squared_integral_tuple(c[3], c[4], c[5], T), ref.jerk_integral(c, T),
                                   rtol=1e-9)


def test_lateral_keeps_d_constant_below_min_arc():
    has_lat, *c = poly.lateral_tuple(0.3, 0.2, 0.1, 1.0, 0.04)
    assert not has_lat and c[0] == 0.3 and not any(c[1:])
    has_lat, *c = poly.lateral_tuple(0.3, 0.2, 0.1, 1.0, 0.06)
    assert has_lat
    np.testing.assert_allclose(_bc_values(c, 0.0)[:3], [0.3, 0.2, 0.1], atol=1e-12)
    np.testing.assert_allclose(_bc_values(c, 0.06)[:3], [1.0, 0.0, 0.0], atol=1e-9)


def test_end_offsets_spacing_and_clipping():
    out = np.empty(5)
    poly.end_offsets(0.0, 0.5, 5, -10, 10, out)
    np.testing.assert_allclose(out, [-1.0, -0.5, 0.0, 0.5, 1.0])          # alpha_p * Delta0 apart (manifold Z)
    poly.end_offsets(0.0, 0.5, 5, -0.6, 0.6, out)
    np.testing.assert_allclose(out, [-0.6, -0.5, 0.0, 0.5, 0.6])
    poly.end_offsets(0.0, 0.5, 5, 0.4, -0.4, out)                           # no room: all the midpoint
    np.testing.assert_allclose(out, 0.0)


def test_speed_grid_bounds():
    out = np.empty(10)
    poly.speed_grid(5.0, 3.0, 13.9, 2.0, 10, 8.0, out)
    np.testing.assert_allclose(out, np.linspace(0.0, 11.0, 10))
    poly.speed_grid(13.0, 3.0, 13.9, 2.0, 10, 8.0, out)
    assert out[0] == pytest.approx(7.0) and out[-1] == pytest.approx(13.9)
    one = np.empty(1)
    poly.speed_grid(5.0, 1.0, 13.9, 1.0, 1, 8.0, one)
    assert one[0] == pytest.approx(6.0)
