"""o_cog observation (SPEC §9): layout, scales, clipping, non-finite inputs, the 15-feature flag."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.observation import (COG_FEATURES, N_COG, OBS_BOUND, ObservationConfig, build_observation,
                                        planner_features)


def _inputs(**overrides):
    base = dict(v_mps=4.0, a_mps2=-1.5, yaw_rate_radps=0.2, heading_error_rad=0.1, goal_distance_m=25.0,
                time_remaining_s=5.0, goal_flag=False, clearance_left_m=1.0, clearance_right_m=0.5,
                obstacle_clearance_m=10.0, n_candidates=800, n_feasible=400, n_collision_free=100,
                j2_mean=3.0, j2_std=1.0, ego_risk=1e-3, weights=np.ones(6))
    base.update(overrides)
    return base


@pytest.fixture()
def config() -> ObservationConfig:
    return ObservationConfig.for_planner(PlannerConfig.for_profile("vehicle"))


def test_layout_and_scales(config):
    out = np.empty(config.obs_dim, dtype=np.float32)
    result = build_observation(config, out, **_inputs())
    assert result is out and out.shape == (21,) and len(config.feature_names) == 21
    assert config.feature_names[:N_COG] == COG_FEATURES
    assert out[0] == pytest.approx(4.0 / 13.9)
    assert out[1] == pytest.approx(-1.5 / 3.0)
    assert out[3] == pytest.approx(0.1 / math.pi)
    assert out[4] == pytest.approx(25.0 / 50.0)
    assert out[5] == pytest.approx(0.5)
    assert out[6] == 0.0
    assert out[7] == pytest.approx(0.5) and out[8] == pytest.approx(0.25)
    assert out[9] == pytest.approx(math.exp(-1.0))
    assert out[10] == pytest.approx(0.5) and out[11] == pytest.approx(0.25)
    assert out[12] == pytest.approx(math.log1p(3.0)) and out[13] == pytest.approx(math.log1p(1.0))
    assert out[14] == pytest.approx(math.log1p(1.0))
    # default weights 1 in [0, 5] -> 2 * 0.2 - 1
    np.testing.assert_allclose(out[N_COG:], -0.6, rtol=1e-6)


def test_paper_flag_gives_15(config):
    paper = ObservationConfig.for_planner(PlannerConfig.for_profile("vehicle"), include_weights=False)
    assert paper.obs_dim == 15
    out = np.empty(15)
    build_observation(paper, out, **_inputs())
    assert np.isfinite(out).all()


def test_clipped_and_finite_for_extreme_and_broken_inputs(config):
    out = np.empty(config.obs_dim)
    build_observation(config, out, **_inputs(v_mps=1e9, goal_distance_m=-1e9, heading_error_rad=7.0,
                                             obstacle_clearance_m=math.inf, j2_mean=1e300, ego_risk=math.nan,
                                             a_mps2=math.inf, yaw_rate_radps=math.nan, n_candidates=0,
                                             n_feasible=0, weights=np.full(6, 100.0)))
    assert np.isfinite(out).all()
    assert (np.abs(out) <= OBS_BOUND).all()
    assert out[0] == OBS_BOUND and out[4] == -OBS_BOUND
    assert out[1] == 0.0 and out[2] == 0.0 and out[14] == 0.0  # non-finite -> 0
    assert out[3] == pytest.approx((7.0 - 2 * math.pi) / math.pi)  # wrapped heading
    assert out[9] == 0.0  # no obstacle
    assert out[10] == 0.0 and out[11] == 0.0
    assert out[12] == OBS_BOUND


def test_planner_features_before_first_plan():
    feats = planner_features(None)
    assert feats["n_candidates"] == 0 and feats["j2_mean"] == 0.0


@pytest.mark.parametrize("field, value", [("v_max_mps", 0.0), ("cost_scale", math.nan), ("risk_scale", -1.0)])
def test_config_rejects_bad_scales(field, value):
    kwargs = dict(v_max_mps=10.0, a_max_mps2=3.0, yaw_rate_max_radps=1.0, lambda_min=(0.0,) * 6,
                  lambda_max=(5.0,) * 6)
    kwargs[field] = value
    with pytest.raises(ValueError, match=field):
        ObservationConfig(**kwargs)


def test_config_rejects_bad_weight_bounds():
    with pytest.raises(ValueError, match="lambda"):
        ObservationConfig(v_max_mps=10.0, a_max_mps2=3.0, yaw_rate_max_radps=1.0, lambda_min=(1.0,) * 6,
                          lambda_max=(1.0,) * 6)


def test_nearest_obstacle_clearance_matches_geometry():
    from mhhtof.runtime.observation import nearest_obstacle_clearance
    from mhhtof.runtime.profiles import VEHICLE

    offsets = np.array(VEHICLE.circle_offsets_m)
    r = VEHICLE.circle_radius_m
    # one car 10 m ahead on the same axis, one far to the side, one invalid right on top of the ego
    states = np.array([[10.0, 0.0, 0.0, 0.0], [0.0, 50.0, 1.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
    hl = np.array([2.25, 2.25, 2.25])
    hw = np.array([0.9, 0.9, 0.9])
    valid = np.array([True, True, False])
    got = nearest_obstacle_clearance(0.0, 0.0, 0.0, offsets, r, states, hl, hw, valid)
    assert got == pytest.approx(10.0 - 2.25 - offsets[-1] - r)
    assert nearest_obstacle_clearance(0.0, 0.0, 0.0, offsets, r, states[:0], hl[:0], hw[:0], valid[:0]) == math.inf
    valid[2] = True
    assert nearest_obstacle_clearance(0.0, 0.0, 0.0, offsets, r, states, hl, hw, valid) < 0.0


def test_wrong_out_or_weights_raise_naming_them():
    # used to raise IndexError (short out / weights) or a numpy casting error (integer out)
    config = ObservationConfig.for_planner(PlannerConfig.for_profile("vehicle"))
    for out in (np.zeros(3), np.zeros(config.obs_dim, dtype=np.int64)):
        with pytest.raises(ValueError, match="out"):
            build_observation(config, out, **_inputs())
    with pytest.raises(ValueError, match="weights"):
        build_observation(config, np.zeros(config.obs_dim), **_inputs(weights=np.ones(3)))
