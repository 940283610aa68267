"""Per-state feasibility checks (SPEC §5): each limit, NaN, corridor shrunk by the half-width, frame."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mhhtof.runtime.kernels import feasibility as fz

LIMITS = fz.limits_vector(10.0, 3.0, 6.0, 0.2, 1.0, 0.8, a_lat_max=8.0)


@pytest.mark.parametrize("state, code", [
    ((5.0, 1.0, 1.0, 0.05, 0.25), fz.OK),
    ((8.0, 3.0, 6.0, 0.2, 1.0), fz.OK),                  # on every limit (v * yaw rate = a_lat_max)
    ((10.0, 3.0, 6.0, 0.1, 1.0), fz.V_LATERAL),          # v and yaw rate within their limits, v * yaw not
    ((-0.1, 0.0, 0.0, 0.0, 0.0), fz.V_SPEED),
    ((10.1, 0.0, 0.0, 0.0, 0.0), fz.V_SPEED),
    ((5.0, -3.1, 0.0, 0.0, 0.0), fz.V_ACCEL),
    ((5.0, 0.0, 6.1, 0.0, 0.0), fz.V_JERK),
    ((5.0, 0.0, 0.0, -0.21, 0.0), fz.V_KAPPA),
    ((5.0, 0.0, 0.0, 0.0, 1.01), fz.V_YAW),
    ((math.nan, 0.0, 0.0, 0.0, 0.0), fz.V_NONFINITE),
    ((5.0, math.nan, 0.0, 0.0, 0.0), fz.V_NONFINITE),
    ((5.0, 0.0, 0.0, 0.0, math.inf), fz.V_YAW),
    ((8.01, 0.0, 0.0, 0.125, 1.0), fz.V_LATERAL),       # just over the lateral limit
])
def test_dynamics(state, code):
    assert fz.dynamics_ok(*state, LIMITS) == code


def test_corridor_is_shrunk_by_half_width_and_frame_checked():
    hw = 0.8
    assert fz.corridor_ok(0.0, 2.0, -2.0, 1.0, hw, 0.0) == fz.OK
    assert fz.corridor_ok(1.2, 2.0, -2.0, 1.0, hw, 0.0) == fz.OK
    assert fz.corridor_ok(1.21, 2.0, -2.0, 1.0, hw, 0.0) == fz.V_CORRIDOR
    assert fz.corridor_ok(-1.21, 2.0, -2.0, 1.0, hw, 0.0) == fz.V_CORRIDOR
    assert fz.corridor_ok(0.0, 2.0, -2.0, 0.0, hw, 0.0) == fz.V_FRAME
    assert fz.corridor_ok(0.0, 2.0, -2.0, math.nan, hw, 0.0) == fz.V_FRAME
    assert fz.corridor_ok(math.nan, 2.0, -2.0, 1.0, hw, 0.0) == fz.V_CORRIDOR


def test_start_outside_the_corridor_may_return():
    hw = 0.8
    # started at d = 1.5 (0.3 m over the shrunk edge 1.2): anything up to 1.5 is allowed, not beyond
    assert fz.corridor_ok(1.4, 2.0, -2.0, 1.0, hw, 1.5) == fz.OK
    assert fz.corridor_ok(1.5, 2.0, -2.0, 1.0, hw, 1.5) == fz.OK
    assert fz.corridor_ok(1.6, 2.0, -2.0, 1.0, hw, 1.5) == fz.V_CORRIDOR
    assert fz.corridor_ok(-1.3, 2.0, -2.0, 1.0, hw, 1.5) == fz.V_CORRIDOR
    assert fz.corridor_ok(-1.5, 2.0, -2.0, 1.0, hw, -1.6) == fz.OK
    assert fz.corridor_ok(0.0, 0.5, -0.5, 1.0, hw, 0.0) == fz.V_CORRIDOR   # narrower than the ego: not widened
