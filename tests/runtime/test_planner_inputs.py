"""Planner.plan on defined and bad inputs (SPEC §3, §7): statuses, continuity, deadline, emergency braking,
no allocation in steady state."""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest

from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.planner import Planner, PlanStatus
from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ObstacleType, ReferencePath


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
    assert res.n_candidates == 800 - 0 or res.n_candidates <= 800
    assert 0 < res.n_feasible <= res.n_candidates and res.n_collision_free == res.n_evaluated == res.n_feasible
    assert np.allclose(np.diff(res.trajectory[:, 0]), cfg.dt_s)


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
    cfg, path, cor = straight
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    short = _obstacle_at(30.0, 0.0, n=5)
    assert planner.plan(EgoState(0, 0, 0, 5), short, np.ones(6), res) == PlanStatus.OK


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


@pytest.mark.parametrize("budget", [None, 50.0])
def test_refinement_never_raises_cost_and_stays_valid(budget):
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from reference import ref_planner as ref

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
