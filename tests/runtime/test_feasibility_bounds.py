"""dynamics_ok_bounds (hoisted bounds, used by generation) gives dynamics_ok's violation code state for state."""

from __future__ import annotations

import numpy as np

from mhhtof.runtime.kernels.feasibility import (EPS, LIM_A_LAT_MAX, LIM_A_MAX, LIM_J_MAX, LIM_KAPPA_MAX, LIM_V_MAX,
                                                LIM_YAW_MAX, OK, dynamics_ok, dynamics_ok_bounds, limits_vector)


def test_dynamics_ok_bounds_matches_dynamics_ok() -> None:
    rng = np.random.default_rng(7)
    limits = limits_vector(15.0, 4.0, 8.0, 0.2, 0.6, 0.8, a_lat_max=3.0)
    bounds = [limits[n] + EPS for n in (LIM_V_MAX, LIM_A_MAX, LIM_J_MAX, LIM_KAPPA_MAX, LIM_YAW_MAX, LIM_A_LAT_MAX)]
    codes = set()
    for _ in range(3000):
        v, a, j, kap, yaw = rng.normal(0.0, 1.0, 5) * np.array([12.0, 4.0, 8.0, 0.2, 0.6])
        v, a, j, kap, yaw = [x if rng.random() > 0.02 else np.nan for x in (v, a, j, kap, yaw)]
        want = dynamics_ok(v, a, j, kap, yaw, limits)
        assert dynamics_ok_bounds(v, a, j, kap, yaw, *bounds) == want
        codes.add(want)
    assert OK in codes and len(codes) >= 7     # every violation kind (and NaN) was exercised
