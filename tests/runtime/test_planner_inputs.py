"""Planner.plan on defined and bad inputs (SPEC §3, §7): statuses, the candidate count, continuity, deadline,
emergency braking, obstacle data that ends before the horizon, the refinement, no allocation in steady state."""

from __future__ import annotations

import math
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from reference import ref_planner as ref  # noqa: E402

from mhhtof.runtime.config import PlannerConfig  # noqa: E402
from mhhtof.runtime.planner import Planner, PlanStatus  # noqa: E402
from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ObstacleType, ReferencePath  # noqa: E402


@pytest.fixture(scope="module")
def straight():
    cfg = PlannerConfig.for_profile("vehicle")
    path = ReferencePath.from_points([[0.0, 0.0], [200.0, 0.0]])
    return cfg, path, Corridor.constant(path, 3.5, -3.5)


def _obstacle_at(x, y, v=0.0, n=31, length=4.5, width=1.8, kind=ObstacleType.CAR):
    st = np.zeros((1, n, 4))
    st[0, :, 0] = x + v * 0.1 * np.arange(n)
    st[0, :, 1] = y
    st[0, :, 3] = v
    return ObstacleSet.from_arrays(st, [length], [width], [kind])


def test_open_road_plan_is_ok_and_starts_at_the_ego(straight):
    cfg, path, cor = straight
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    status = planner.plan(EgoState(5.0, 0.5, 0.02, 6.0), ObstacleSet.empty(31), np.ones(6), res)
    assert status == PlanStatus.OK == res.status and res.ok
    assert res.trajectory[0, 1:3] == pytest.approx([5.0, 0.5], abs=1e-9)
    assert res.trajectory[0, 4] == pytest.approx(6.0, abs=1e-6)
    assert np.isfinite(res.trajectory).all() and res.replanned
    assert res.n_candidates == cfg.n_candidates == 800      # 7 m wide: every offset fits, no duplicates
    assert 0 < res.n_feasible <= res.n_candidates and res.n_collision_free == res.n_evaluated == res.n_feasible
    assert np.allclose(np.diff(res.trajectory[:, 0]), cfg.dt_s)


def _expected_candidate_count(cfg, v0, half_width_m, stop=False):
    """The grid formula n_T x (n_v [+ 1 stop]) x n_d less the duplicates, restated from SPEC §3 for an ego at
    s = 0, d = 0, a = 0 on a straight path with a constant corridor +-half_width_m and no obstacles (complexity
    0: alpha_p = alpha_p_max): T in linspace(t_min, H, n_T); s_dot_T in linspace(max(0, v0 - a_max T),
    min(v_max, v0 + a_max T), n_v); d_T spaced alpha_p Delta_0 about the centre, clipped to the shrunk corridor, so
    offsets clipped onto the same edge are one candidate; a profile that travels less than 0.05 m keeps d
    constant: one candidate."""
    prof = cfg.profile
    horizon = (cfg.n_steps - 1) * cfg.dt_s
    ends = [horizon] if cfg.n_t == 1 else np.linspace(cfg.t_min_s, horizon, cfg.n_t)
    edge = half_width_m - prof.half_width_m
    offsets = np.clip((np.arange(cfg.n_d) - (cfg.n_d - 1) / 2) * cfg.alpha_p_max * cfg.lateral_spacing_m, -edge, edge)
    n_lateral = np.unique(offsets).size
    total = 0
    for T in ends:
        speeds = np.linspace(max(0.0, v0 - prof.a_max_mps2 * T), min(prof.v_max_mps, v0 + prof.a_max_mps2 * T), cfg.n_v)
        for v in speeds:
            arc = ref.poly_derivs(ref.quartic(0.0, v0, 0.0, v, 0.0, T), np.array([T]))[0][0]
            total += 1 if arc < 0.05 else n_lateral
        total += n_lateral if stop else 0
    return total


@pytest.mark.parametrize("half_width_m, v0, stop_s", [
    (3.5, 6.0, None),     # every offset fits: the full 8 x 10 x 10
    (2.0, 6.0, None),     # 2 x 2 offsets clipped onto each shrunk edge: 6 distinct per profile
    (2.0, 0.0, None),     # at rest: the profiles that end at 0 m/s do not move, one candidate each
    (2.0, 3.0, 12.0),     # a stop position: n_T stopping profiles more
    (1.75, 0.0, 12.0),
])
def test_candidate_count_is_the_grid_less_duplicates(half_width_m, v0, stop_s):
    cfg = PlannerConfig.for_profile("vehicle", follow_speed_cap=False)   # the grid's speeds as SPEC §3 gives them
    path = ReferencePath.from_points([[0.0, 0.0], [200.0, 0.0]])
    planner = Planner(cfg, path, Corridor.constant(path, half_width_m, -half_width_m))
    res = planner.new_result()
    kwargs = {} if stop_s is None else {"stop_s_m": stop_s}
    assert planner.plan(EgoState(0.0, 0.0, 0.0, v0), ObstacleSet.empty(31), np.ones(6), res, **kwargs) == PlanStatus.OK
    assert res.alpha_p == cfg.alpha_p_max and (stop_s is None) == math.isnan(res.stop_s_m)
    expected = _expected_candidate_count(cfg, v0, half_width_m, stop=stop_s is not None)
    assert res.n_candidates == expected
    assert (expected == cfg.n_candidates) == (half_width_m == 3.5)     # the cases do exercise the duplicates


def test_continuity_uses_previous_trajectory(straight):
    cfg, path, cor = straight
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    planner.plan(EgoState(0.0, 0.0, 0.0, 5.0), ObstacleSet.empty(31), np.ones(6), res, t_s=0.0)
    x, y, th, v, a, k = res.trajectory[1, 1:7]
    nxt = res.trajectory[1].copy()
    planner.plan(EgoState(x, y, th, v, a, k * v), ObstacleSet.empty(31), np.ones(6), res, t_s=0.1)
    assert not res.replanned
    # C2: the new plan starts exactly at the previous plan's state one step later
    assert res.trajectory[0, 1:6] == pytest.approx(nxt[1:6], abs=1e-9)
    planner.plan(EgoState(x + 1.0, y, th, v), ObstacleSet.empty(31), np.ones(6), res, t_s=0.2)
    assert res.replanned                                   # 1 m off: > 0.3 m, replans from the measurement
    planner.reset()
    planner.plan(EgoState(x, y, th, v), ObstacleSet.empty(31), np.ones(6), res, t_s=0.3)
    assert res.replanned


def test_obstacle_overlapping_ego_gives_least_harm(straight):
    # the ego already touches an obstacle: every candidate, comfort or physical, collides at step 0; the
    # emergency pass returns the least harmful one (contact at the same step: the lowest impact speed)
    cfg, path, cor = straight
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    status = planner.plan(EgoState(10.0, 0.0, 0.0, 6.0), _obstacle_at(11.0, 0.0), np.ones(6), res)
    assert status == PlanStatus.LEAST_HARM and res.emergency and res.has_answer and not res.ok
    assert res.n_collision_free == 0 and res.n_feasible > 0 and res.n_emergency_feasible > 0
    assert np.isfinite(res.trajectory).all() and res.min_clearance_m <= 0.0
    v = res.trajectory[:, 4]
    assert v[1] < v[0]                                  # the least harmful contact brakes: lower impact speed
    assert np.abs(res.trajectory[1:, 5]).max() <= cfg.profile.a_max_phys_mps2 + 1e-9


@pytest.mark.parametrize("ego_x, obstacle_x, want", [(0.0, 25.0, PlanStatus.OK), (10.0, 11.0, PlanStatus.LEAST_HARM)],
                         ids=["some-collide", "all-touch"])
def test_fused_schedule_ranks_only_where_j1_is_read(straight, ego_x, obstacle_x, want):
    """The fused schedule (no budget) computes a candidate's J1 (with its MTO cost) only when it is collision-free,
    where J1 breaks a tie of J2; the anytime schedule (a budget every candidate fits in) ranks every candidate
    first, for its J1 order. Both give the same answer and the same J1 for every collision-free candidate; the
    fused one leaves a colliding candidate's J1 NaN. A car ahead that part of the cluster hits, and one the ego
    already touches (LEAST_HARM: the emergency pass ranks every touching candidate while none is free, for the
    ties of the least-harm rule)."""
    from mhhtof.runtime.kernels import cycle as cy

    cfg, path, cor = straight
    out = {}
    for name, budget in (("fused", None), ("anytime", 1000.0)):
        planner = Planner(cfg, path, cor)
        res = planner.new_result()
        obstacles = _obstacle_at(obstacle_x, 0.0)
        if budget is not None:
            # the first budgeted call allocates the anytime rows, and a first call that loads or compiles a kernel
            # leaves its cost estimates at seconds until the next calls measure them again; then a fresh start
            for _ in range(3):
                planner.plan(EgoState(ego_x, 0.0, 0.0, 8.0), obstacles, np.ones(6), res, budget_ms=budget)
            planner.reset()
        status = planner.plan(EgoState(ego_x, 0.0, 0.0, 8.0), obstacles, np.ones(6), res, t_s=0.0,
                              budget_ms=budget)
        n = int(planner._ist[cy.I_N_TOTAL])
        out[name] = (status, res, planner._cand_info[:n].copy())
    (fs, fres, finfo), (as_, ares, ainfo) = out["fused"], out["anytime"]
    assert fs == as_ == want and not ares.deadline_hit
    assert fres.j1 == pytest.approx(ares.j1, rel=1e-12) and fres.j2 == pytest.approx(ares.j2, rel=1e-12)
    np.testing.assert_allclose(fres.trajectory, ares.trajectory, rtol=1e-12, atol=1e-12)
    if want == PlanStatus.OK:
        flags = finfo[:, cy.CI_FLAG]
        np.testing.assert_array_equal(flags, ainfo[:, cy.CI_FLAG])
        free = flags == cy.FLAG_EVALUATED
        hit = flags == cy.FLAG_COLLISION
        assert free.sum() > 10 and hit.sum() > 10                     # the scene has both kinds
        np.testing.assert_allclose(finfo[free, cy.CI_J1], ainfo[free, cy.CI_J1], rtol=1e-12)
        assert np.isnan(finfo[hit, cy.CI_J1]).all() and np.isfinite(ainfo[hit, cy.CI_J1]).all()
    else:
        # the emergency pass's slots: nothing was free, so every touching candidate was ranked
        for info in (finfo, ainfo):
            hit = info[:, cy.CI_FLAG] == cy.FLAG_COLLISION
            assert hit.sum() > 10 and np.isfinite(info[hit, cy.CI_J1]).all()
        assert math.isfinite(fres.j1)


def test_without_emergency_answers_an_overlap_gives_comfort_braking(straight):
    cfg, path, cor = straight
    planner = Planner(cfg.with_overrides(emergency_answers=False), path, cor)
    res = planner.new_result()
    status = planner.plan(EgoState(10.0, 0.0, 0.0, 6.0), _obstacle_at(11.0, 0.0), np.ones(6), res)
    assert status == PlanStatus.NO_FEASIBLE and res.emergency
    assert res.n_collision_free == 0 and res.n_feasible > 0
    v = res.trajectory[:, 4]
    assert np.isfinite(res.trajectory).all()
    assert (np.diff(v) <= 1e-12).all() and v[-1] == pytest.approx(0.0)          # comfortable braking to a stop
    assert np.allclose(res.trajectory[:, 2], 0.0, atol=1e-9)                     # along the current d
    assert np.abs(res.trajectory[1:, 5]).max() <= cfg.profile.a_max_mps2 + 1e-9


def test_corridor_narrower_than_ego_gives_no_feasible():
    cfg = PlannerConfig.for_profile("vehicle")
    path = ReferencePath.from_points([[0.0, 0.0], [100.0, 0.0]])
    planner = Planner(cfg, path, Corridor.constant(path, 0.5, -0.5))             # 1 m wide, ego 1.61 m
    res = planner.new_result()
    status = planner.plan(EgoState(0.0, 0.0, 0.0, 3.0), ObstacleSet.empty(31), np.ones(6), res)
    assert status == PlanStatus.NO_FEASIBLE and res.n_feasible == 0
    assert np.isfinite(res.trajectory).all()


@pytest.mark.parametrize("ego", [EgoState(math.nan, 0, 0, 1), EgoState(0, 0, 0, math.inf),
                                 EgoState(0, 0, math.nan, 1), EgoState(0, 0, 0, 1, a_mps2=math.nan),
                                 EgoState(0, 0, 0, 1, yaw_rate_radps=-math.inf)])
def test_non_finite_state_is_error_input(straight, ego):
    cfg, path, cor = straight
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    assert planner.plan(ego, ObstacleSet.empty(31), np.ones(6), res) == PlanStatus.ERROR_INPUT
    assert not res.ok and np.isfinite(res.trajectory).all()


def test_off_path_and_budget_errors(straight):
    cfg, path, cor = straight
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    empty = ObstacleSet.empty(31)
    assert planner.plan(EgoState(50.0, 30.0, 0, 5), empty, np.ones(6), res) == PlanStatus.ERROR_OFF_PATH
    assert planner.plan(EgoState(500.0, 0.0, 0, 5), empty, np.ones(6), res) == PlanStatus.ERROR_OFF_PATH
    for budget in (0.0, -1.0, math.nan):
        assert planner.plan(EgoState(0, 0, 0, 5), empty, np.ones(6), res, budget_ms=budget) == PlanStatus.ERROR_BUDGET
    assert planner.plan(EgoState(0, 0, 0, 5), empty, np.ones(6), res) == PlanStatus.OK


def test_bad_weights(straight):
    cfg, path, cor = straight
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    ego, empty = EgoState(0, 0, 0, 5), ObstacleSet.empty(31)
    with pytest.raises(ValueError, match="weights"):
        planner.plan(ego, empty, np.ones(5), res)
    with pytest.raises(ValueError, match="weights"):
        planner.plan(ego, empty, "abc", res)
    assert planner.plan(ego, empty, np.array([1, 1, math.nan, 1, 1, 1]), res) == PlanStatus.ERROR_INPUT
    assert planner.plan(ego, empty, np.array([1, 1, -1, 1, 1, 1.0]), res) == PlanStatus.ERROR_INPUT
    assert planner.plan(ego, empty, np.zeros(6), res) == PlanStatus.OK           # all-zero: J1 decides ties


def test_tiny_budget_returns_best_so_far(straight):
    cfg, path, cor = straight
    planner = Planner(cfg.with_overrides(stage2_chunk=8), path, cor)
    res = planner.new_result()
    status = planner.plan(EgoState(0, 0, 0, 5), _obstacle_at(40.0, 0.0, 2.0), np.ones(6), res, budget_ms=1e-6)
    # the budget bounds the whole plan: stage 1 stopped after its first chunk of profiles (a shrunk cluster) and
    # stage 2 after its first chunk; the best visited candidate comes back
    assert status == PlanStatus.OK_DEADLINE
    assert 0 < res.n_evaluated <= res.n_feasible and res.n_candidates < cfg.n_candidates
    assert np.isfinite(res.trajectory).all() and not res.emergency


def test_stop_target_adds_stopping_candidates(straight):
    cfg, path, cor = straight
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    planner.plan(EgoState(0, 0, 0, 3.0), ObstacleSet.empty(31), np.ones(6), res)
    n_plain = res.n_candidates
    planner.reset()
    planner.plan(EgoState(0, 0, 0, 3.0), ObstacleSet.empty(31), np.array([0, 0, 0, 0, 0, 0.0]), res,
                 stop_s_m=6.0, v_desired_mps=0.0)
    assert res.n_candidates > n_plain
    from mhhtof.runtime.kernels.candidates import KIND_STOP, LI_KIND, LI_S_END
    stops = planner._lon_info[planner._lon_info[:, LI_KIND] == KIND_STOP]
    assert stops.shape[0] == cfg.n_t and np.allclose(stops[:, LI_S_END], 6.0)   # quintic to the fixed stop (A1/B1)
    assert res.status == PlanStatus.OK and res.trajectory[-1, 4] == pytest.approx(0.0, abs=1e-9)


def test_wrong_types_raise(straight):
    cfg, path, cor = straight
    with pytest.raises(ValueError, match="config"):
        Planner("vehicle", path, cor)
    with pytest.raises(ValueError, match="corridor"):
        Planner(cfg, path, Corridor.constant(ReferencePath.from_points([[0, 0], [5, 5]]), 1, -1))
    planner = Planner(cfg, path, cor)
    with pytest.raises(ValueError, match="ego"):
        planner.plan((0, 0, 0, 1), ObstacleSet.empty(31), np.ones(6), planner.new_result())
    with pytest.raises(ValueError, match="obstacles"):
        planner.plan(EgoState(0, 0, 0, 1), None, np.ones(6), planner.new_result())
    other_dt = ObstacleSet.from_arrays(np.zeros((1, 76, 4)), [1.0], [1.0], [1], dt_s=0.04)
    with pytest.raises(ValueError, match="dt_s"):
        planner.plan(EgoState(0, 0, 0, 1), other_dt, np.ones(6), planner.new_result())


def test_short_obstacle_predictions_are_absent_beyond_their_end(straight):
    """An obstacle whose data ends before the horizon is absent after its last state (CommonRoad): a car that
    crosses the road 20 m ahead, its data ending after m = 8 steps while it is still beside the lane. Compared
    with the same car whose data goes on across the ego's path, and with the same data moved 1 km away after
    step m: the short one gives every candidate the collision flag, J1 and J2 of the one moved away (after its
    end it adds nothing), but not those of no obstacle at all (before its end it counts), while the car that
    goes on collides with most candidates."""
    from mhhtof.runtime.kernels import cycle as cy

    cfg, path, cor = straight
    n, m = cfg.n_steps, 8
    k = np.arange(n)
    st = np.zeros((1, n, 4))
    st[0, :, 0] = 20.0
    st[0, :, 1] = 4.0 - 0.2 * k                        # 2 m/s across the road, at y = 0 by step 20
    st[0, :, 2] = -math.pi / 2
    st[0, :, 3] = 2.0
    away = st.copy()
    away[0, m:, 1] = 1000.0
    cases = {"goes on": ObstacleSet.from_arrays(st, [4.5], [1.8], [ObstacleType.CAR]),
             "ends": ObstacleSet.from_arrays(st[:, :m], [4.5], [1.8], [ObstacleType.CAR]),
             "moved away": ObstacleSet.from_arrays(away, [4.5], [1.8], [ObstacleType.CAR]),
             "none": ObstacleSet.empty(n)}
    seen = {}
    for name, obs in cases.items():
        planner = Planner(cfg, path, cor)
        res = planner.new_result()
        assert planner.plan(EgoState(0.0, 0.0, 0.0, 8.0), obs, np.ones(6), res) == PlanStatus.OK
        info = planner._cand_info[:int(planner._ist[cy.I_N_TOTAL])].copy()
        seen[name] = (info, res, planner._obs_valid[:res.n_obstacles].copy())
    ends, ends_res, ends_valid = seen["ends"]
    # loaded as present for its m steps, absent after
    assert ends_res.n_obstacles == 1 and ends_valid[0, :m].all() and not ends_valid[0, m:].any()
    # after its end it adds nothing: flags, J1 and J2 of every candidate as with the data moved 1 km away
    away_info, away_res, _ = seen["moved away"]
    np.testing.assert_array_equal(ends[:, cy.CI_FLAG], away_info[:, cy.CI_FLAG])
    np.testing.assert_allclose(ends[:, [cy.CI_J1, cy.CI_J2]], away_info[:, [cy.CI_J1, cy.CI_J2]], rtol=1e-12)
    np.testing.assert_array_equal(ends_res.trajectory, away_res.trajectory)
    assert ends_res.ego_risk == away_res.ego_risk and ends_res.min_clearance_m == away_res.min_clearance_m
    # no candidate collides with it, as without it; but while it exists it counts in the costs
    none_info, none_res, _ = seen["none"]
    np.testing.assert_array_equal(ends[:, cy.CI_FLAG], none_info[:, cy.CI_FLAG])
    assert ends_res.n_collision_free == ends_res.n_feasible == none_res.n_feasible
    free = ends[:, cy.CI_FLAG] == cy.FLAG_EVALUATED
    assert (np.abs(ends[free, cy.CI_J2] - none_info[free, cy.CI_J2]) > 1e-6).any()
    assert math.isfinite(ends_res.min_clearance_m) and math.isinf(none_res.min_clearance_m)
    # the same data continued crosses the ego's path: most candidates collide
    on_info, on_res, _ = seen["goes on"]
    assert on_res.n_feasible == ends_res.n_feasible and on_res.n_collision_free < 0.5 * on_res.n_feasible
    assert (on_info[:, cy.CI_FLAG] == cy.FLAG_COLLISION).sum() == on_res.n_feasible - on_res.n_collision_free


@pytest.mark.parametrize("budget", [None, 50.0])
def test_steady_state_cycles_allocate_no_arrays(straight, budget):
    cfg, path, cor = straight
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    obs = _obstacle_at(40.0, 1.0, 3.0)
    w = np.ones(6)
    for i in range(3):
        planner.plan(EgoState(0.5 * i, 0, 0, 5), obs, w, res, budget_ms=budget)
    tracemalloc.start()
    try:
        snap0 = tracemalloc.take_snapshot()
        for i in range(200):
            planner.reset()
            planner.plan(EgoState(0.01 * i, 0.1, 0, 5), obs, w, res, budget_ms=budget)
        snap1 = tracemalloc.take_snapshot()
    finally:
        tracemalloc.stop()
    grown = sum(st.size_diff for st in snap1.compare_to(snap0, "filename") if st.size_diff > 0)
    numpy_blocks = [st for st in snap1.compare_to(snap0, "lineno")
                    if st.size_diff > 0 and st.count_diff >= 50]                 # grows with the cycle count
    assert not numpy_blocks, numpy_blocks[:5]
    assert grown < 20_000                                                         # a few caches, not 200 x arrays


@pytest.mark.parametrize("budget", [None, 1000.0])
def test_refinement_never_raises_cost_and_stays_valid(budget):
    """Both schedules (fused; anytime under a budget that a plan does not reach even on a loaded machine: a
    deadline would cut the two plans at different places and make their costs incomparable)."""
    from mhhtof.runtime.plan_input import demo_input, parse_input

    inp = parse_input(demo_input("vehicle"))
    results = []
    for steps in (0, 3):
        planner = Planner(inp.config.with_overrides(refine_steps=steps), inp.reference_path, inp.corridor)
        res = planner.new_result()
        assert planner.plan(inp.ego, inp.obstacles, inp.weights, res, budget_ms=budget) == PlanStatus.OK
        results.append(res)
    plain, refined = results
    assert refined.j2 <= plain.j2 + 1e-12
    assert refined.refine_gain == pytest.approx(plain.j2 - refined.j2, abs=1e-12) and refined.refine_gain >= 0
    prof = inp.config.profile
    assert not ref.trajectory_feasible(refined.trajectory, ref.limits_of(prof), inp.config.dt_s)
    assert not ref.trajectory_collides_vec(refined.trajectory, inp.obstacles.states, inp.obstacles.geom[:, :2],
                                           inp.obstacles.valid, prof.circle_offsets_m, prof.circle_radius_m)


@pytest.mark.parametrize("budget", [None, 1000.0])
def test_refinement_lowers_the_cost_where_the_grid_misses_the_optimum(budget):
    """The Euler-Lagrange refinement (refine.py, PlannerConfig.refine_steps, off by default) on a case built for
    it: an open straight road, the ego at its desired 8 m/s, no obstacles, and a grid of four end speeds per end
    time none of which is 8 m/s (T = 1.1 s: 4.7, 6.9, 9.1, 11.3; T = 3 s: 0, 4.6, 9.3, 13.9 m/s). The grid's
    best candidate changes speed needlessly; the continuous optimum, keep 8 m/s (J2 = 0: no acceleration, no
    jerk, no speed offset), lies between two grid speeds. The refined J2 must fall well below the grid's best,
    the refined trajectory stay feasible and in the corridor, and the reported J2 be that of the trajectory
    returned."""
    from reference.ref_costs import ref_stage2_terms

    from mhhtof.runtime.cost_config import CostConfig
    from mhhtof.runtime.kernels import cycle as cy
    from mhhtof.runtime.kernels import layout as L
    from mhhtof.runtime.kernels.candidates import LI_V_END

    assert PlannerConfig.for_profile("vehicle").refine_steps == 0                # off by default
    path = ReferencePath.from_points([[0.0, 0.0], [300.0, 0.0]])
    cor = Corridor.constant(path, 3.5, -3.5)
    v_des = 8.0
    ego = EgoState(0.0, 0.0, 0.0, v_des)
    w = np.ones(6)
    results = []
    for steps in (0, 20):
        cfg = PlannerConfig.for_profile("vehicle", n_t=2, n_v=4, n_d=3, refine_steps=steps)
        planner = Planner(cfg, path, cor)
        res = planner.new_result()
        assert planner.plan(ego, ObstacleSet.empty(cfg.n_steps), w, res, budget_ms=budget,
                            v_desired_mps=v_des) == PlanStatus.OK
        results.append(res)
        if steps == 0:
            grid_speeds = planner._lon_info[:cfg.n_t * cfg.n_v, LI_V_END]
            info = planner._cand_info[:int(planner._ist[cy.I_N_TOTAL])]
            grid_best = np.nanmin(np.where(info[:, cy.CI_FLAG] == cy.FLAG_EVALUATED, info[:, cy.CI_J2], np.nan))
    plain, refined = results
    # the case: v_des is no grid speed, and the grid's best (the plain plan) is clearly off the optimum
    assert np.abs(grid_speeds - v_des).min() > 0.5
    assert plain.refine_gain == 0.0 and plain.j2 == pytest.approx(grid_best, rel=1e-12) and plain.j2 > 0.1
    # the refinement: a much lower J2, and an end speed nearer v_des than any grid speed
    assert refined.j2 < 0.1 * plain.j2
    assert refined.refine_gain == pytest.approx(plain.j2 - refined.j2, abs=1e-12)
    assert abs(refined.trajectory[-1, 4] - v_des) < 0.5 * np.abs(grid_speeds - v_des).min()
    # feasible (SPEC §5 limits) and inside the corridor
    prof = cfg.profile
    assert not ref.trajectory_feasible(refined.trajectory, ref.limits_of(prof), cfg.dt_s)
    assert np.abs(refined.frenet[:, 3]).max() + prof.half_width_m <= 3.5 + 1e-9
    # the J2 reported is that of the trajectory returned (NumPy reference of stage 2 on its states)
    cost = CostConfig.for_profile("vehicle")
    for res in (plain, refined):
        row = np.zeros((L.N_FIELDS, cfg.n_steps))
        row[L.F_X], row[L.F_Y], row[L.F_THETA], row[L.F_V], row[L.F_A] = res.trajectory[:, 1:6].T
        row[L.F_JERK, 1:] = np.diff(res.trajectory[:, 5]) / cfg.dt_s
        row[L.F_JERK, 0] = row[L.F_JERK, 1]
        none = np.zeros((0, cfg.n_steps, 4))
        phi = ref_stage2_terms(row, cfg.dt_s, (cfg.n_steps - 1) * cfg.dt_s, v_des, none, np.zeros((0, cfg.n_steps, 3)),
                               np.zeros((0, 3)), np.zeros((0, cfg.n_steps), np.uint8), prof.circle_offsets_m,
                               prof.circle_radius_m, w, cost, prof)
        assert float(w @ phi) == pytest.approx(res.j2, rel=1e-9, abs=1e-12)


def test_more_obstacles_than_capacity_and_far_ones_dropped(straight):
    cfg, path, cor = straight
    planner = Planner(cfg.with_overrides(max_obstacles=4), path, cor)
    res = planner.new_result()
    n, k = 31, 40
    st = np.zeros((k, n, 4))
    xs = np.linspace(20.0, 180.0, k)
    st[:, :, 0] = xs[:, None]                               # a row of parked cars beside the lane
    st[:, :, 1] = 5.0
    obs = ObstacleSet.from_arrays(st, np.full(k, 4.0), np.full(k, 1.8), np.full(k, int(ObstacleType.STATIC)))
    assert planner.plan(EgoState(0, 0, 0, 5), obs, np.ones(6), res) == PlanStatus.OK
    # the buffers grew; only the obstacles within obstacle_interaction_m of where the ego can be by the horizon
    # are kept: travel min(v0 H + a_phys H^2 / 2, v_max H), plus the ego's and the obstacle's radii
    assert planner._obs_state.shape[0] >= k
    prof = cfg.profile
    horizon = (cfg.n_steps - 1) * cfg.dt_s
    travel = min(5.0 * horizon + 0.5 * prof.a_max_phys_mps2 * horizon ** 2, prof.v_max_mps * horizon)
    ego_reach = max(abs(o) for o in prof.circle_offsets_m) + prof.circle_radius_m
    reach = travel + ego_reach + cfg.obstacle_interaction_m + float(np.hypot(2.0, 0.9))
    expected = int((np.hypot(xs, 5.0) <= reach).sum())
    assert 0 < expected < k and res.n_obstacles == expected


def test_standing_obstacle_ahead_gets_stopping_candidates():
    cfg = PlannerConfig.for_profile("vehicle")
    path = ReferencePath.from_points([[0.0, 0.0], [200.0, 0.0]])
    planner = Planner(cfg, path, Corridor.constant(path, 1.75, -1.75))       # one lane: no way around
    res = planner.new_result()
    parked = _obstacle_at(14.0, 0.0, 0.0, kind=ObstacleType.STATIC)    # stop target ~7 m ahead
    status = planner.plan(EgoState(0.0, 0.0, 0.0, 5.0), parked, np.ones(6), res)
    expect = 14.0 - 4.5 / 2 - cfg.profile.half_length_m - cfg.stop_margin_m      # aligned: half-length 2.25
    assert res.stop_s_m == pytest.approx(expect, abs=0.05)
    assert status == PlanStatus.OK
    from mhhtof.runtime.kernels import cycle as cy
    from mhhtof.runtime.kernels.candidates import KIND_STOP, LI_KIND, LI_S_END
    info, lon_info = planner._cand_info, planner._lon_info
    stop_rows = np.nonzero(lon_info[:, LI_KIND] == KIND_STOP)[0]
    assert stop_rows.size == cfg.n_t and np.allclose(lon_info[stop_rows, LI_S_END], expect)
    # some stopping candidate is feasible and collision-free (the quintic of A1/B1 to (s_stop, 0, 0))
    of_stop = np.isin(info[:res.n_candidates * 2, cy.CI_LON], stop_rows)
    assert (info[:res.n_candidates * 2][of_stop, cy.CI_FLAG] == cy.FLAG_EVALUATED).any()
    # a moving car ahead, or a parked one beside the lane, adds none
    planner.plan(EgoState(0.0, 0.0, 0.0, 5.0), _obstacle_at(25.0, 0.0, 5.0), np.ones(6), res)
    assert math.isnan(res.stop_s_m)
    planner.plan(EgoState(0.0, 0.0, 0.0, 5.0), _obstacle_at(25.0, 3.0, 0.0), np.ones(6), res)
    assert math.isnan(res.stop_s_m)                                     # 3 m left: 0.9 + 0.8 + 0.1 < 3


def test_standing_profiles_give_one_candidate(straight):
    """A profile that does not move (s(T) - s0 < 0.05 m) keeps d constant (SPEC §3): one candidate, not n_d."""
    from mhhtof.runtime.kernels import cycle as cy
    from mhhtof.runtime.kernels.candidates import LI_ARC

    cfg, path, cor = straight
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    assert planner.plan(EgoState(5.0, 0.3, 0.0, 0.0), ObstacleSet.empty(31), np.ones(6), res) == PlanStatus.OK
    info, lon_info = planner._cand_info, planner._lon_info
    n_total = int(planner._ist[cy.I_N_TOTAL])
    still = lon_info[info[:n_total, cy.CI_LON].astype(int), LI_ARC] < 0.05
    assert still.any()
    kept = still & (info[:n_total, cy.CI_FLAG] != cy.FLAG_DUPLICATE)
    assert kept.sum() == np.unique(info[:n_total][still, cy.CI_LON]).size
    assert np.allclose(info[:n_total][kept, cy.CI_D_END], 0.3)


def test_wrong_result_and_scalar_types_raise_naming_the_field(straight):
    cfg, path, cor = straight
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    ego, obs = EgoState(5.0, 0.0, 0.0, 6.0), ObstacleSet.empty(31)
    with pytest.raises(ValueError, match="result"):
        planner.plan(ego, obs, np.ones(6), None)
    other = Planner(PlannerConfig.for_profile("pedestrian"), path, cor).new_result()
    assert other.trajectory.shape[0] != planner.n_steps
    with pytest.raises(ValueError, match="n_steps"):        # the kernels would overrun a smaller result
        planner.plan(ego, obs, np.ones(6), other)
    for name in ("t_s", "budget_ms", "v_desired_mps", "stop_s_m"):
        with pytest.raises(ValueError, match=name):
            planner.plan(ego, obs, np.ones(6), res, **{name: "1"})
    with pytest.raises(ValueError, match="budget_ms"):
        planner.plan(ego, obs, np.ones(6), res, budget_ms=True)


def test_numpy_scalar_budget_is_a_budget(straight):
    cfg, path, cor = straight
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    for budget in (np.float32(50.0), np.int64(50)):       # used to give ERROR_BUDGET
        status = planner.plan(EgoState(5.0, 0.0, 0.0, 6.0), ObstacleSet.empty(31), np.ones(6), res,
                              budget_ms=budget)
        assert status in (PlanStatus.OK, PlanStatus.OK_DEADLINE) and np.isfinite(res.trajectory).all()


@pytest.mark.parametrize("change, match", [
    (lambda d: d["ego"].update(x_m=10 ** 400), "ego.x_m"),                   # was OverflowError
    (lambda d: d.update(weights={"a": 1}), "weights"),                       # was TypeError
    (lambda d: d.update(weights=["a"] * 6), "weights"),
    (lambda d: d["corridor"].update(d_left_m=["a"] * len(d["reference_path"])), "corridor.d_left_m"),
    (lambda d: d["reference_path"].__setitem__(3, [10 ** 400, 0.0]), "reference_path"),
])
def test_json_input_bad_values_name_the_field(change, match):
    from mhhtof.runtime.plan_input import demo_input, parse_input
    data = demo_input()
    change(data)
    with pytest.raises(ValueError, match=match):
        parse_input(data)


def test_json_input_file_not_utf8_is_a_value_error(tmp_path):
    from mhhtof.runtime.plan_input import load_input
    path = tmp_path / "input.json"
    path.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ValueError, match="input.json"):
        load_input(path)
