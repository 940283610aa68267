"""Assistive scenario generator: every family yields a valid scenario that loads and that the planner runs."""

from __future__ import annotations

import numpy as np
import pytest

from mhhtof.trainer.scenario_adapter import load_scenario
from mhhtof.trainer.scenario_generator import (FAMILIES, ORIGINAL_FAMILIES, generate_scenario, scenario_name,
                                               write_scenario)

SEEDS = (0, 5)


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """Every family for SEEDS, written to XML and loaded for the pedestrian profile."""
    out = tmp_path_factory.mktemp("generated")
    return {(f, s): load_scenario(write_scenario(f, s, out), "pedestrian") for f in FAMILIES for s in SEEDS}


def test_every_family_yields_a_valid_scenario(generated):
    for (family, seed), w in generated.items():
        assert w.name == scenario_name(family, seed)
        assert w.route_source == "route-planner", (family, seed)
        assert w.has_position_goal and w.goal_s_m is not None
        e = w.initial_state
        s, d = w.reference_path.project(e.x_m, e.y_m)
        lo, hi = w.corridor.bounds_at(s)
        assert hi + 0.35 < d < lo - 0.35, (family, seed)  # the 0.7 m wide ego starts inside the sidewalk
        assert w.goal_s_m - s > 10.0, (family, seed)      # the goal lies ahead
        # the sidewalk is at least 2.2 m wide along the route up to the goal
        on_route = (w.reference_path.s > s) & (w.reference_path.s < w.goal_s_m)
        assert np.all(w.corridor.d_left_m[on_route] - w.corridor.d_right_m[on_route] > 1.1), (family, seed)
        # the original families' obstacle data covers the goal's whole window (every agent walks on beyond the
        # map; the everyday families' walkers leave through exits and end there, CommonRoad's absence); nobody
        # stands on the ego at the start
        if family in ORIGINAL_FAMILIES:
            assert w.last_obstacle_step >= w.goal_time_steps[1]
        states, valid = w.obstacle_arrays(0, 1, w.dt_s)
        dist = np.hypot(states[:, 0, 0] - e.x_m, states[:, 0, 1] - e.y_m)
        assert np.all(dist[valid[:, 0]] > 2.0), (family, seed)
        assert w.dropped_obstacles == []
        assert not w.goal_reached(e.x_m, e.y_m, e.theta_rad, e.v_mps, 0)
        gx, gy = w.goal_center_xy
        assert w.goal_reached(gx, gy, e.theta_rad, 1.0, w.goal_time_steps[1])


def test_families_have_their_agents(generated):
    from mhhtof.runtime.world_model import ObstacleType as T
    for (family, seed), w in generated.items():
        types = set(int(t) for t in w.obstacle_types)
        if family == "sidewalk":
            assert T.PEDESTRIAN in types and T.BICYCLE in types
        elif family == "crosswalk":
            assert types == {T.CAR} and len(w.obstacle_ids) >= 2
            assert any(t == {"CROSSWALK"} for t in
                       ({lt.name for lt in ll.lanelet_type} for ll in w.scenario.lanelet_network.lanelets))
        elif family == "narrow_passage":
            assert T.STATIC in types and T.PEDESTRIAN in types
            k = int(np.flatnonzero(w.obstacle_static)[0])
            assert w.obstacle_valid[k].all()
        elif family == "t_junction":
            assert T.BICYCLE in types and T.PEDESTRIAN in types
            assert len(w.route_lanelet_ids) >= 3  # around the corner
        elif family == "crowd":
            assert types == {T.PEDESTRIAN} and len(w.obstacle_ids) >= 10
        elif family == "shared_path":
            assert T.BICYCLE in types
        elif family == "parked_obstacles":
            assert T.STATIC in types
        elif family == "turning_cars":
            assert T.CAR in types
        else:
            assert family == "bus_stop" and T.BUS in types and T.PEDESTRIAN in types


def test_narrow_passage_has_a_free_waiting_spot(generated):
    """Non-reactive walkers come through the gap, so the family must leave a way out: the spot tucked in
    behind the obstacle (0.6 m before it, on its line) stays clear of every walker at every step."""
    for (family, seed), w in generated.items():
        if family != "narrow_passage":
            continue
        k = int(np.flatnonzero(w.obstacle_static)[0])
        s_obs, d_obs = w.reference_path.project(*w.obstacle_states[k, 0, :2])
        x, y = w.reference_path.to_cartesian(s_obs - 0.5 * w.obstacle_length_m[k] - 0.6, d_obs)
        dyn = ~w.obstacle_static
        st, ok = w.obstacle_states[dyn], w.obstacle_valid[dyn]
        c, s = np.cos(st[..., 2]), np.sin(st[..., 2])
        dx, dy = x - st[..., 0], y - st[..., 1]
        half_l, half_w = 0.5 * w.obstacle_length_m[dyn, None], 0.5 * w.obstacle_width_m[dyn, None]
        ex = np.maximum(np.abs(c * dx + s * dy) - half_l, 0.0)
        ey = np.maximum(np.abs(-s * dx + c * dy) - half_w, 0.0)
        clearance = np.hypot(ex, ey) - 0.35  # the ego's radius
        assert clearance[ok].min() > 0.3, seed


def test_seeds_are_deterministic_and_distinct():
    a, _ = generate_scenario("sidewalk", 3)
    b, _ = generate_scenario("sidewalk", 3)
    c, _ = generate_scenario("sidewalk", 4)
    va = np.vstack([ll.left_vertices for ll in a.lanelet_network.lanelets])
    vb = np.vstack([ll.left_vertices for ll in b.lanelet_network.lanelets])
    vc = np.vstack([ll.left_vertices for ll in c.lanelet_network.lanelets])
    assert np.array_equal(va, vb) and not np.allclose(va, vc)
    with pytest.raises(ValueError, match="family"):
        generate_scenario("roundabout", 0)
    with pytest.raises(ValueError, match="seed"):
        generate_scenario("sidewalk", -1)


def test_fixed_weight_planner_runs_every_family(generated):
    from mhhtof.runtime import planner as planner_mod
    from mhhtof.runtime.config import PlannerConfig
    from mhhtof.runtime.world_model import EgoState
    cfg = PlannerConfig.for_profile("pedestrian")
    weights = np.array(cfg.lambda_default, dtype=np.float64)
    errors = {planner_mod.PlanStatus.ERROR_INPUT, planner_mod.PlanStatus.ERROR_OFF_PATH,
              planner_mod.PlanStatus.ERROR_BUDGET}
    for (family, seed), w in generated.items():
        planner = planner_mod.Planner(cfg, w.reference_path, w.corridor)
        result = planner.new_result()
        ego = w.initial_state
        s0, _ = w.reference_path.project(ego.x_m, ego.y_m)
        for k in range(20):
            status = planner.plan(ego, w.obstacles_at(k, cfg.n_steps, cfg.dt_s), weights, result,
                                  t_s=k * cfg.dt_s, v_desired_mps=w.v_desired_mps)
            assert status not in errors, (family, seed, k, status)
            x, y, th, v, a, yaw = (float(result.trajectory[1, i]) for i in (1, 2, 3, 4, 5, 7))
            ego = EgoState(x, y, th, v, a, yaw)
        s1, _ = w.reference_path.project(ego.x_m, ego.y_m)
        assert s1 > s0 + 0.5, (family, seed)  # it walks towards the goal
