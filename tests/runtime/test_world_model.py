"""World model (SPEC §2): reference-path validation and geometry, corridor, obstacles, covariance model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ObstacleType, ReferencePath


def test_straight_path_is_uniform_and_flat():
    p = ReferencePath.from_points([[0, 0], [10, 0], [30, 0]], ds_m=0.5)
    assert np.allclose(np.diff(p.s), p.ds_m) and p.ds_m <= 0.5
    assert p.length_m == pytest.approx(30.0)
    assert np.allclose(p.kappa, 0.0) and np.allclose(p.theta, 0.0) and np.allclose(p.y, 0.0)
    assert p.project(12.0, -1.5) == pytest.approx((12.0, -1.5))
    assert p.to_cartesian(12.0, -1.5) == pytest.approx((12.0, -1.5))


def test_circle_curvature_is_close_to_analytic():
    R = 25.0
    t = np.linspace(0, 2.0, 200)
    p = ReferencePath.from_points(np.column_stack((R * np.sin(t), R * (1 - np.cos(t)))))
    inner = p.kappa[10:-10]
    # the Gaussian smoothing shrinks R by about smoothing^2 / 2R (module docstring): < 0.2 % here
    assert np.allclose(inner, 1 / R, rtol=5e-3)
    assert np.isfinite(p.kappa).all() and np.isfinite(p.dkappa).all()
    # continuous: the ends ramp to the straight extension over ~smoothing_m, no jumps between samples
    assert np.abs(np.diff(p.kappa)).max() < 0.5 / R


def test_corner_gives_finite_continuous_curvature():
    p = ReferencePath.from_points([[0, 0], [20, 0], [20, 20]], ds_m=0.5)
    assert np.isfinite(p.kappa).all()
    # a 90 degree turn spread over the Gaussian (sigma = 1 m): peak about (pi/2) / (sqrt(2 pi) sigma) = 0.63
    assert 0.4 < p.kappa.max() < 1.0 and np.abs(np.diff(p.kappa)).max() < 0.35
    assert p.theta[-1] - p.theta[0] == pytest.approx(math.pi / 2, abs=0.01)


def test_projection_round_trip_arrays():
    t = np.linspace(0, 1.5, 100)
    p = ReferencePath.from_points(np.column_stack((30 * np.sin(t), 30 * (1 - np.cos(t)))))
    s = np.array([1.0, 10.0, 30.0])
    d = np.array([-1.0, 0.5, 2.0])
    x, y = p.to_cartesian(s, d)
    s2, d2 = p.project(x, y)
    np.testing.assert_allclose(s2, s, atol=0.02)
    np.testing.assert_allclose(d2, d, atol=0.01)


def test_duplicate_points_are_dropped():
    a = ReferencePath.from_points([[0, 0], [0, 0], [10, 0], [10, 0], [20, 0]])
    b = ReferencePath.from_points([[0, 0], [10, 0], [20, 0]])
    np.testing.assert_allclose(a.x, b.x)


@pytest.mark.parametrize("points, match", [
    ([], "shape"),
    ([[0, 0]], "at least 2 distinct"),
    ([[1, 1], [1, 1], [1, 1]], "at least 2 distinct"),
    ([[0, 0], [math.nan, 1]], "NaN or inf"),
    ([[0, 0], [math.inf, 1]], "NaN or inf"),
    ([[0, 0], [10, 0], [10, 10], [5, -5]], "self-overlapping"),
    ([[0, 0], [10, 0], [10, 5], [0, 5], [0, 0]], "self-overlapping"),
    ([[0, 0], [10, 0], [5, 0]], "self-overlapping"),
    ([[0, 0, 0], [1, 1, 1]], "shape"),
    ("abc", "xy"),
])
def test_bad_paths_raise_naming_the_problem(points, match):
    with pytest.raises(ValueError, match=match):
        ReferencePath.from_points(points)


def test_bad_ds_raises():
    with pytest.raises(ValueError, match="ds_m"):
        ReferencePath.from_points([[0, 0], [1, 0]], ds_m=0.0)


def test_corridor_validation():
    p = ReferencePath.from_points([[0, 0], [10, 0]])
    c = Corridor.constant(p, 2.0, -1.0)
    assert c.bounds_at(5.0) == (2.0, -1.0)
    with pytest.raises(ValueError, match="d_left_m must be greater"):
        Corridor.constant(p, -1.0, 2.0)
    with pytest.raises(ValueError, match="shape"):
        Corridor(p, np.ones(3), -np.ones(3))
    with pytest.raises(ValueError, match="NaN"):
        Corridor(p, np.full(p.n_points, np.nan), -np.ones(p.n_points))


def test_obstacle_set_covariance_and_mass():
    n = 31
    st = np.zeros((2, n, 4))
    st[1, :, 2] = math.pi / 2
    valid = np.ones((2, n), bool)
    valid[0, 20:] = False
    st[0, 20:] = np.nan                                   # ignored where invalid
    o = ObstacleSet.from_arrays(st, [4.0, 0.6], [2.0, 0.6], [ObstacleType.CAR, ObstacleType.PEDESTRIAN], valid)
    assert len(o) == 2 and o.n_steps == n
    assert np.isfinite(o.states).all()
    assert o.geom[0, 0] == 2.0 and o.geom[1, 2] == 75.0
    # SPEC §2: sigma(t) = 0.2 + rate t, aligned with the heading
    t = 3.0
    lon, lat = 0.2 + 0.3 * t, 0.2 + 0.1 * t
    np.testing.assert_allclose(o.cov[0, 30], [lon ** 2, 0.0, lat ** 2], atol=1e-12)
    np.testing.assert_allclose(o.cov[1, 30], [lat ** 2, 0.0, lon ** 2], atol=1e-12)
    assert len(ObstacleSet.empty(n)) == 0


@pytest.mark.parametrize("kwargs, match", [
    (dict(states=np.zeros((1, 5, 3))), "shape"),
    (dict(length_m=[-1.0]), "length_m"),
    (dict(types=[99]), "types"),
    (dict(states=np.full((1, 5, 4), np.nan)), "NaN"),
])
def test_obstacle_set_rejects_bad_input(kwargs, match):
    args = dict(states=np.zeros((1, 5, 4)), length_m=[1.0], width_m=[1.0], types=[1])
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        ObstacleSet.from_arrays(**args)


def test_ego_state_reports_finiteness():
    assert EgoState(0, 0, 0, 1).is_finite()
    assert not EgoState(0, math.nan, 0, 1).is_finite()
    assert EgoState(1, 2, 3, 4, 5, 6).as_array().tolist() == [1, 2, 3, 4, 5, 6]


def test_path_size_limits_raise_instead_of_hanging():
    # a tiny ds_m or a huge smoothing_m used to run for minutes (tens of millions of samples / passes)
    with pytest.raises(ValueError, match="ds_m"):
        ReferencePath.from_points([[0.0, 0.0], [10.0, 0.0]], ds_m=1e-6)
    with pytest.raises(ValueError, match="smoothing_m"):
        ReferencePath.from_points([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]], smoothing_m=1e3)
    with pytest.raises(ValueError, match="ds_m"):
        ReferencePath.from_points([[1e300, 0.0], [1.0000001e300, 0.0]])


def test_numpy_scalar_parameters_are_numbers_and_bools_are_not():
    a = ReferencePath.from_points([[0.0, 0.0], [10.0, 0.0]], ds_m=np.float32(0.5), smoothing_m=np.int64(1))
    assert a.ds_m == pytest.approx(0.5)
    with pytest.raises(ValueError, match="ds_m"):
        ReferencePath.from_points([[0.0, 0.0], [10.0, 0.0]], ds_m=True)


def test_projection_of_a_non_finite_point_is_nan():
    path = ReferencePath.from_points([[0.0, 0.0], [10.0, 0.0]])
    s, d = path.project(math.nan, 0.0)
    assert math.isnan(s) and math.isnan(d)
    s, d = path.project(np.array([1.0, np.inf]), np.array([0.5, 0.0]))
    assert s[0] == pytest.approx(1.0) and d[0] == pytest.approx(0.5) and np.isnan(s[1]) and np.isnan(d[1])


def test_projection_of_one_point_is_the_array_projection_bit_for_bit():
    """The scalar shortcut of ReferencePath.project gives what the array path gives for the same points."""
    t = np.linspace(0.0, 3.0, 40)
    path = ReferencePath.from_points(np.column_stack((20.0 * np.cos(t), 15.0 * np.sin(t))))
    rng = np.random.default_rng(3)
    xs, ys = rng.uniform(-30.0, 30.0, 500), rng.uniform(-30.0, 30.0, 500)
    s_arr, d_arr = path.project(xs, ys)
    for x, y, s_ref, d_ref in zip(xs.tolist(), ys.tolist(), s_arr.tolist(), d_arr.tolist()):
        s, d = path.project(x, y)
        assert type(s) is float and (s, d) == (s_ref, d_ref)
    s, d = path.project(np.float64(xs[0]), 3)
    assert (s, d) == tuple(float(v[0]) for v in path.project(xs[:1], np.array([3.0])))
    for bad in ((math.inf, 0.0), (0.0, -math.inf), (math.nan, math.nan)):
        s, d = path.project(*bad)
        assert math.isnan(s) and math.isnan(d)


def test_corridor_needs_a_reference_path():
    with pytest.raises(ValueError, match="reference_path"):
        Corridor("path", 3.0, -3.0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(length_m=None), "length_m"), (dict(width_m=["a"]), "width_m"), (dict(types=None), "types"),
    (dict(types=[1.5]), "types"), (dict(dt_s="0.1"), "dt_s"), (dict(sigma0_m=math.nan), "sigma0_m"),
    (dict(sigma0_m=-1.0), "sigma0_m"), (dict(sigma_rate_lon_mps=math.inf), "sigma_rate_lon_mps"),
    (dict(sigma_rate_lat_mps=-0.1), "sigma_rate_lat_mps"), (dict(v=1e200), "states"),
])
def test_obstacle_set_rejects_more_bad_input(kwargs, match):
    # each of these used to raise TypeError, or build a set whose costs were NaN (NaN covariance, v^2 overflow)
    states = np.zeros((1, 31, 4))
    states[0, :, 0] = 12.0
    states[0, :, 3] = kwargs.pop("v", 0.0)
    args = dict(length_m=[4.5], width_m=[1.8], types=[1])
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        ObstacleSet.from_arrays(states, **args)


def test_obstacle_types_accept_integral_floats():
    obs = ObstacleSet.from_arrays(np.zeros((2, 5, 4)), [4.5, 0.6], [1.8, 0.6], np.array([1.0, 6.0]))
    assert obs.types.tolist() == [ObstacleType.CAR, ObstacleType.PEDESTRIAN]
