"""A budget that bounds the whole plan (issue 8): what the planner answers when the deadline cuts it short, and
that a budget large enough to finish changes nothing. No test here checks a speed (benchmarks/ours.py budgets
measures the plan times); a budget of a microsecond is smaller than the minimum work on any machine, one of
1e6 ms larger than all of it."""

from __future__ import annotations

import numpy as np
import pytest

from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.planner import Planner, PlanStatus, _running_average
from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ObstacleType, ReferencePath

TINY_MS = 1e-3
AMPLE_MS = 1e6


def _lane(half_width_m: float = 1.75):
    path = ReferencePath.from_points([[0.0, 0.0], [400.0, 0.0]])
    return path, Corridor.constant(path, half_width_m, -half_width_m)


def _boxed_in(n: int, dt: float) -> ObstacleSet:
    """A car closing from behind at 15 m/s and one standing 30 m ahead of an ego at x = 100 m, 3 m/s, on a single
    lane: every candidate is hit (LEAST_HARM, as in test_planner_robustness)."""
    st = np.zeros((2, n, 4))
    st[0, :, 0] = 92.0 + 15.0 * np.arange(n) * dt
    st[0, :, 3] = 15.0
    st[1, :, 0] = 130.0
    return ObstacleSet.from_arrays(st, [4.5, 4.5], [1.8, 1.8], [int(ObstacleType.CAR)] * 2)


def _car_20m_ahead(n: int) -> ObstacleSet:
    """A car standing 20 m ahead of an ego at x = 10 m, 12 m/s: only physical-limit braking avoids it."""
    st = np.zeros((1, n, 4))
    st[0, :, 0] = 10.0 + 2.254 + 20.0 + 2.25
    return ObstacleSet.from_arrays(st, [4.5], [1.8], [int(ObstacleType.CAR)])


SCENES = {
    "least_harm": (EgoState(100.0, 0.0, 0.0, 3.0), _boxed_in, PlanStatus.LEAST_HARM),
    "emergency_brake": (EgoState(10.0, 0.0, 0.0, 12.0), lambda n, dt: _car_20m_ahead(n), PlanStatus.EMERGENCY_BRAKE),
}


@pytest.mark.parametrize("scene", sorted(SCENES))
def test_an_ample_budget_gives_the_emergency_answer_of_no_budget(scene):
    # under a deadline the emergency pass runs in chunks of profiles (the state between them in em); when the
    # budget lets it finish, its answer is the one-call pass's
    ego, obstacles, expected = SCENES[scene]
    path, cor = _lane()
    cfg = PlannerConfig.for_profile("vehicle")
    obs = obstacles(cfg.n_steps, cfg.dt_s)
    planner = Planner(cfg, path, cor)
    free, budgeted = planner.new_result(), planner.new_result()
    assert planner.plan(ego, obs, np.ones(6), free) == expected
    planner.reset()
    assert planner.plan(ego, obs, np.ones(6), budgeted, budget_ms=AMPLE_MS) == expected
    assert not free.deadline_hit and not budgeted.deadline_hit
    np.testing.assert_allclose(budgeted.trajectory, free.trajectory, atol=1e-12)
    assert budgeted.j2 == pytest.approx(free.j2, rel=1e-12)
    assert (budgeted.n_emergency_candidates, budgeted.n_emergency_feasible) == \
        (free.n_emergency_candidates, free.n_emergency_feasible)


@pytest.mark.parametrize("scene", sorted(SCENES))
def test_a_budget_too_small_for_the_emergency_pass_still_answers(scene):
    # the minimum work: one profile of stage 1, one stage-2 chunk, the emergency braking profile; the answer is
    # an emergency one within the physical limits, finite, and says that the deadline cut the plan
    ego, obstacles, _ = SCENES[scene]
    path, cor = _lane()
    cfg = PlannerConfig.for_profile("vehicle", n_t=8, n_v=10, n_d=10)
    obs = obstacles(cfg.n_steps, cfg.dt_s)
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    for _ in range(3):                 # and the cycles after it, with the costs it has measured
        planner.reset()
        status = planner.plan(ego, obs, np.ones(6), res, budget_ms=TINY_MS)
        assert res.has_answer and res.emergency and res.deadline_hit, status
        assert status in (PlanStatus.EMERGENCY_BRAKE, PlanStatus.EMERGENCY_EVASIVE, PlanStatus.LEAST_HARM)
        assert np.isfinite(res.trajectory).all() and np.isfinite(res.j2)
        assert 0 < res.n_emergency_candidates <= cfg.n_d          # the braking profile's offsets only
        assert res.n_candidates < cfg.n_candidates                 # stage 1 was cut to a shrunk cluster
        a = res.trajectory[1:, 5]
        assert a.min() >= -cfg.profile.a_max_phys_mps2 - 1e-9


def test_deadline_hit_follows_the_status_of_comfort_answers():
    path, cor = _lane(3.5)
    cfg = PlannerConfig.for_profile("vehicle", n_t=8, n_v=10, n_d=10)
    planner = Planner(cfg, path, cor)
    res = planner.new_result()
    ego = EgoState(10.0, 0.0, 0.0, 8.0)
    empty = ObstacleSet.empty(cfg.n_steps)
    assert planner.plan(ego, empty, np.ones(6), res) == PlanStatus.OK and not res.deadline_hit
    assert planner.plan(ego, empty, np.ones(6), res, budget_ms=AMPLE_MS) == PlanStatus.OK and not res.deadline_hit
    assert planner.plan(ego, empty, np.ones(6), res, budget_ms=TINY_MS) == PlanStatus.OK_DEADLINE
    assert res.deadline_hit and res.ok and np.isfinite(res.trajectory).all()
    assert planner.plan(EgoState(10.0, 50.0, 0.0, 8.0), empty, np.ones(6), res,
                        budget_ms=TINY_MS) == PlanStatus.ERROR_OFF_PATH and not res.deadline_hit


def test_a_planner_with_a_budget_holds_its_anytime_rows_from_the_start():
    # allocated (and written once) by the constructor, not by a budgeted cycle (Planner._anytime_rows)
    path, cor = _lane()
    with_budget = Planner(PlannerConfig.for_profile("vehicle", n_t=2, n_v=2, n_d=2, budget_ms=5.0), path, cor)
    assert with_budget._cand_full is not None and not with_budget._cand_full.any()
    assert Planner(PlannerConfig.for_profile("vehicle", n_t=2, n_v=2, n_d=2), path, cor)._cand_full is None


def test_one_outlier_raises_the_cost_model_by_30_percent_at_most():
    assert _running_average(0.0, 123.0) == 123.0                           # never measured: taken as it is
    assert _running_average(100.0, 5_000.0) == pytest.approx(130.0)       # a preempted cycle: capped at 2x
    assert _running_average(100.0, 110.0) == pytest.approx(103.0)
    assert _running_average(1e9, 100.0) == 100.0                           # the average held an outlier (a compile)
    est = 100.0
    for _ in range(10):                                                    # a machine that became 3x slower
        est = _running_average(est, 300.0)
    assert est == pytest.approx(300.0, rel=0.05)
