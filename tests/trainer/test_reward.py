"""Hierarchical reward (SPEC §9): each term on a tiny constructed case."""

from __future__ import annotations

import math

import pytest

from mhhtof.trainer.reward import TERMS, RewardConfig, StepOutcome, compute_reward, time_left_share


def _outcome(**overrides) -> StepOutcome:
    """A quiet step: on the path centre, at the target speed, no progress, no cost gap, no risk."""
    base = dict(goal_reached=False, collision=False, off_road=False, timeout=False, late_arrival=False,
                no_feasible_limit=False, time_left_share=0.0, lateral_offset_m=0.0, half_corridor_width_m=2.0,
                speed_mps=5.0, target_speed_mps=5.0, speed_limit_mps=10.0, progress_m=0.0, cost_ego=1.0,
                cost_min=1.0, ego_risk=0.0, obstacle_risk=0.0)
    base.update(overrides)
    return StepOutcome(**base)


CFG = RewardConfig()


def test_quiet_step_is_zero():
    total, terms = compute_reward(CFG, _outcome())
    assert total == 0.0 and set(terms) == set(TERMS) and all(v == 0.0 for v in terms.values())


def test_success_with_early_bonus():
    total, terms = compute_reward(CFG, _outcome(goal_reached=True, time_left_share=0.5))
    assert terms["task/success"] == 1000.0 and terms["task/early_bonus"] == 150.0 and total == 1150.0


def test_early_bonus_share_is_clamped():
    _, terms = compute_reward(CFG, _outcome(goal_reached=True, time_left_share=3.0))
    assert terms["task/early_bonus"] == 300.0


def test_time_left_share_is_of_the_goal_window():
    """Issue 9: the share of the goal's time window left, (t_end - t) / (t_end - t_start), not of the episode
    (t_end - t) / t_end: a window at the scenario's end (steps 146-147) gives the full bonus at its opening."""
    assert time_left_share(146, 146, 147) == 1.0 and time_left_share(147, 146, 147) == 0.0
    assert time_left_share(60, 60, 70) == 1.0 and time_left_share(65, 60, 70) == 0.5
    assert time_left_share(25, 0, 100) == 0.75  # a window from step 0: the same as the episode's share
    assert time_left_share(33, 33, 33) == 1.0  # one admissible step: the earliest arrival
    assert time_left_share(10, 60, 70) == 1.0 and time_left_share(90, 60, 70) == 0.0  # clipped


def test_collision_wins_over_goal():
    total, terms = compute_reward(CFG, _outcome(collision=True, goal_reached=True))
    assert terms["task/collision"] == -10000.0 and terms["task/success"] == 0.0 and total == -10000.0


@pytest.mark.parametrize("flag", ["off_road", "timeout", "no_feasible_limit"])
def test_failures(flag):
    total, terms = compute_reward(CFG, _outcome(**{flag: True}))
    assert terms["task/failure"] == -8000.0 and total == -8000.0


def test_late_arrival_replaces_timeout_penalty():
    total, terms = compute_reward(CFG, _outcome(late_arrival=True))
    assert terms["task/late_arrival"] == -300.0 and terms["task/failure"] == 0.0 and total == -300.0
    total, terms = compute_reward(CFG, _outcome(timeout=True, late_arrival=True))  # either way: the late arrival
    assert terms["task/late_arrival"] == -300.0 and terms["task/failure"] == 0.0 and total == -300.0


def test_lateral_deviation():
    _, terms = compute_reward(CFG, _outcome(lateral_offset_m=-1.0))
    assert terms["behaviour/lateral"] == pytest.approx(-0.25)
    _, terms = compute_reward(CFG, _outcome(lateral_offset_m=50.0))
    assert terms["behaviour/lateral"] == pytest.approx(-1.0)  # capped at 2 d_max
    _, terms = compute_reward(CFG, _outcome(half_corridor_width_m=0.0))
    assert terms["behaviour/lateral"] == pytest.approx(-1.0)


def test_speed_deviation():
    _, terms = compute_reward(CFG, _outcome(speed_mps=3.0))
    assert terms["behaviour/speed"] == pytest.approx(-0.24)


def test_progress_both_ways():
    _, terms = compute_reward(CFG, _outcome(progress_m=0.5))
    assert terms["behaviour/progress"] == pytest.approx(0.5)
    _, terms = compute_reward(CFG, _outcome(progress_m=-0.5))
    assert terms["behaviour/progress"] == pytest.approx(-0.5)


def test_cost_gap():
    _, terms = compute_reward(CFG, _outcome(cost_ego=3.0, cost_min=1.0))
    assert terms["behaviour/cost"] == pytest.approx(-0.2)
    _, terms = compute_reward(CFG, _outcome(cost_ego=1.0, cost_min=3.0))
    assert terms["behaviour/cost"] == 0.0  # the gap is never a bonus


def test_risks_and_overspeed():
    _, terms = compute_reward(CFG, _outcome(ego_risk=1e-3, obstacle_risk=2e-3, speed_mps=12.0,
                                            target_speed_mps=12.0))
    assert terms["risk/ego"] == pytest.approx(-3.0)
    assert terms["risk/obstacle"] == pytest.approx(-6.0)
    assert terms["risk/overspeed"] == pytest.approx(-2.0)


def test_layer_weights_scale_each_layer():
    cfg = RewardConfig(layer_task=0.5, layer_behaviour=2.0, layer_risk=0.0)
    total, _ = compute_reward(cfg, _outcome(goal_reached=True, progress_m=1.0, ego_risk=1.0))
    assert total == pytest.approx(0.5 * 1000.0 + 2.0 * 1.0)


def test_non_finite_inputs_give_finite_reward():
    total, terms = compute_reward(CFG, _outcome(progress_m=math.nan, ego_risk=math.inf, cost_ego=math.nan,
                                                speed_mps=math.nan))
    assert math.isfinite(total) and all(math.isfinite(v) for v in terms.values())


@pytest.mark.parametrize("field, value", [("success", math.nan), ("cost_scale", 0.0), ("layer_risk", -1.0),
                                          ("no_feasible_cycles", 0)])
def test_config_validation(field, value):
    with pytest.raises(ValueError, match=field):
        RewardConfig(**{field: value})


def test_close_pass_terms_only_with_a_threshold():
    """The pedestrian's close-pass terms: once -3000 on the first step below close_pass_m, and on every step
    below it -20 (1 - c / close_pass_m); a config without the threshold (the vehicle's) has neither."""
    cfg = RewardConfig.for_profile("pedestrian")
    assert cfg.close_pass_m == 0.3 and RewardConfig.for_profile("vehicle").close_pass_m == 0.0
    total, terms = compute_reward(cfg, _outcome(person_clearance_m=0.15, first_close_pass=True))
    assert terms["task/close_pass"] == -3000.0
    assert terms["behaviour/personal_space"] == pytest.approx(-10.0)
    assert total == pytest.approx(-3010.0)
    _, later = compute_reward(cfg, _outcome(person_clearance_m=0.0, first_close_pass=False))
    assert later["task/close_pass"] == 0.0 and later["behaviour/personal_space"] == pytest.approx(-20.0)
    _, inside = compute_reward(cfg, _outcome(person_clearance_m=-0.2))   # overlapping: as at contact
    assert inside["behaviour/personal_space"] == pytest.approx(-20.0)
    _, clear = compute_reward(cfg, _outcome(person_clearance_m=0.31))
    assert clear["behaviour/personal_space"] == 0.0 and clear["task/close_pass"] == 0.0
    _, vehicle = compute_reward(RewardConfig.for_profile("vehicle"), _outcome(person_clearance_m=0.0,
                                                                              first_close_pass=True))
    assert vehicle["task/close_pass"] == 0.0 and vehicle["behaviour/personal_space"] == 0.0


def test_close_pass_after_reaching_the_goal_is_worse_than_a_late_arrival():
    cfg = RewardConfig.for_profile("pedestrian")
    reached_close, _ = compute_reward(cfg, _outcome(goal_reached=True, person_clearance_m=0.1, first_close_pass=True))
    late, _ = compute_reward(cfg, _outcome(late_arrival=True))
    timeout, _ = compute_reward(cfg, _outcome(timeout=True))
    assert timeout < reached_close < late


def test_evaluation_and_reward_share_the_close_pass_threshold():
    from mhhtof.trainer.evaluation import CLOSE_PASS_M
    from mhhtof.trainer.reward import CLOSE_PASS_M_BY_PROFILE
    assert CLOSE_PASS_M is CLOSE_PASS_M_BY_PROFILE
