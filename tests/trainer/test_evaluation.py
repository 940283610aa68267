"""Evaluation metrics (SPEC §12, issue 9): the cost at the default weights as the comparable figure, the cost under
the policy's weights beside it, cycles without a plan counted (not silently dropped), aggregates over scenarios and
mean ± std over runs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crafted_scenarios import add_moving_car, planning_problem, straight_scenario, write_scenario
from mhhtof.trainer.env import MhhtofEnv
from mhhtof.trainer.evaluation import (EpisodeLog, EvaluationReport, ScenarioMetrics, _metrics, over_runs,
                                       run_episode, write_runs_summary)
from mhhtof.trainer.policies import FixedWeightPolicy


class ShrinkingPolicy:
    """Lowers every weight each step (action -1): J2 under its own weights falls, the default-weight cost does not."""

    def reset(self) -> None:
        pass

    def act(self, obs: np.ndarray) -> np.ndarray:
        return -np.ones(6)


@pytest.fixture(scope="module")
def env(tmp_path_factory) -> MhhtofEnv:
    folder = tmp_path_factory.mktemp("evaluation")
    scenario = straight_scenario("ZAM_EvalCost-1_1_T-1")
    add_moving_car(scenario, 120.0, 3.0, 100)
    path = write_scenario(folder / "ZAM_EvalCost-1_1_T-1.xml", scenario, planning_problem(150.0, (80, 90)))
    return MhhtofEnv([path], split="all", seed=0)


def test_cost_at_default_weights_is_what_a_policy_cannot_shrink(env):
    lambda0 = env.config.lambda_default_array()
    log, fixed = run_episode(env, 0, FixedWeightPolicy(), max_steps=30, keep_trajectories=False)
    assert fixed.avg_cost == pytest.approx(fixed.avg_cost_current_weights)  # fixed weights: the same figure
    log, shrunk = run_episode(env, 0, ShrinkingPolicy(), max_steps=30, keep_trajectories=False)
    weights = np.array(log.weights)
    assert np.all(weights[-1] < lambda0)
    # the policy's own J2 falls with its weights; the comparable cost is lambda_0 . phi of the same trajectories
    assert shrunk.avg_cost_current_weights < 0.8 * shrunk.avg_cost
    planned = np.array(log.status) >= 0
    assert shrunk.avg_cost == pytest.approx(np.mean(np.array(log.cost_default)[planned]))
    assert shrunk.avg_cost_current_weights == pytest.approx(np.mean(np.array(log.j2)[planned]))


class _World:
    has_position_goal = True


def _log(status, j2, cost) -> EpisodeLog:
    log = EpisodeLog(name="X", dt_s=0.1, status=list(status), j2=list(j2), cost_default=list(cost),
                     ego_risk=[0.0] * len(status), obstacle_risk=[0.0] * len(status), plan_ms=[1.0] * len(status))
    log.a = [0.0] * (len(status) + 1)
    log.clearance_m = [5.0, 4.0, math.inf, 3.0, 6.0][: len(status) + 1]
    return log


def test_cycles_without_a_plan_are_counted_not_averaged():
    """NO_FEASIBLE (-1) brings the braking fallback's J2 (finite), an error (-2) NaN: both counted in
    no_feasible_cycles and left out of both cost averages."""
    info = {"goal_reached": False, "collision": False, "off_road": False, "timeout": True, "late_arrival": False}
    log = _log(status=[0, -1, 2, -2], j2=[1.0, 50.0, 3.0, math.nan], cost=[2.0, math.nan, 4.0, math.nan])
    row = _metrics(log, info, _World(), -8000.0)
    assert row.clusters == 4 and row.no_feasible_cycles == 2
    assert row.avg_cost == 3.0 and row.var_cost == 1.0 and row.avg_cost_current_weights == 2.0
    assert row.min_clearance_m == 3.0
    nothing = _metrics(_log([-1, -1], [5.0, 5.0], [math.nan, math.nan]), info, _World(), 0.0)
    assert math.isnan(nothing.avg_cost) and math.isnan(nothing.avg_cost_current_weights)
    assert nothing.no_feasible_cycles == 2


def _report(policy: str, goals: list[bool], costs: list[float], clearance: list[float]) -> EvaluationReport:
    rows = [ScenarioMetrics(name=f"S{k}", status="ok", goal_reached=g, avg_cost=c, avg_cost_current_weights=c / 2,
                            avg_ego_risk=0.1 * k, avg_obstacle_risk=0.0, min_clearance_m=m, clusters=10,
                            no_feasible_cycles=k, has_position_goal=True)
            for k, (g, c, m) in enumerate(zip(goals, costs, clearance))]
    rows.append(ScenarioMetrics(name="broken", status="error", error="unreadable"))
    return EvaluationReport(rows, policy=policy, profile="vehicle")


def test_aggregates_over_scenarios():
    report = _report("fixed", [True, False, True], [2.0, 4.0, math.nan], [1.0, math.inf, 3.0])
    agg = report.aggregates()
    assert agg["mean_avg_cost"] == 3.0 and agg["mean_avg_cost_current_weights"] == 1.5  # NaN row left out
    assert agg["mean_min_clearance_m"] == 2.0  # no obstacle (inf) left out
    assert agg["mean_avg_ego_risk"] == pytest.approx(0.1)
    assert (agg["n_ok"], agg["n_cycles"], agg["n_no_feasible_cycles"]) == (3, 30, 3)
    summary = report.as_json()
    assert summary["aggregates"]["mean_avg_cost"] == 3.0 and summary["goal_rate"] == 0.5  # the error row: a miss


def test_mean_and_std_over_runs(tmp_path):
    runs = [_report("a.onnx", [True, True, True], [1.0, 1.0, 1.0], [2.0, 2.0, 2.0]),
            _report("b.onnx", [True, False, True], [3.0, 3.0, 3.0], [2.0, 2.0, 2.0]),
            _report("c.onnx", [False, False, True], [5.0, 5.0, 5.0], [2.0, 2.0, 2.0])]
    stats = over_runs(runs)
    assert stats["mean_avg_cost"] == {"mean": 3.0, "std": 2.0, "n": 3}
    assert stats["goal_rate"]["mean"] == pytest.approx(0.5) and stats["goal_rate"]["std"] == pytest.approx(0.25)
    assert stats["mean_min_clearance_m"] == {"mean": 2.0, "std": 0.0, "n": 3}
    assert over_runs(runs[:1])["mean_avg_cost"] == {"mean": 1.0, "std": None, "n": 1}
    summary = write_runs_summary(runs, [tmp_path / f"run-{k}" for k in range(3)], tmp_path)
    assert summary["n_runs"] == 3 and [r["policy"] for r in summary["runs"]] == ["a.onnx", "b.onnx", "c.onnx"]
    assert "| mean_avg_cost | 3 ± 2 | 3 |" in (tmp_path / "runs.md").read_text()
    assert (tmp_path / "summary.json").is_file()


def test_a_goal_no_trajectory_can_reach_in_time_is_reported_out_of_reach(tmp_path):
    # the goal 290 m ahead with a window closing at 10 s: even at v_max (13.9 m/s) from 5 m/s the ego needs
    # 21+ s, so the miss is the scenario's, not the planner's; a goal 100 m ahead with 20 s is in reach
    far = write_scenario(tmp_path / "ZAM_Far-1_1_T-1.xml", straight_scenario("ZAM_Far-1_1_T-1"),
                         planning_problem(300.0, (90, 100)))
    near = write_scenario(tmp_path / "ZAM_Near-1_1_T-1.xml", straight_scenario("ZAM_Near-1_1_T-1"),
                          planning_problem(110.0, (150, 200)))
    env = MhhtofEnv([far, near], split="all", seed=0)
    rows = {}
    for name in ("ZAM_Far-1_1_T-1", "ZAM_Near-1_1_T-1"):
        _, rows[name] = run_episode(env, name, FixedWeightPolicy(), max_steps=5, keep_trajectories=False)
    far_row, near_row = rows["ZAM_Far-1_1_T-1"], rows["ZAM_Near-1_1_T-1"]
    assert far_row.out_of_reach == "time" and far_row.goal_window_end_s == pytest.approx(10.0)
    assert far_row.goal_earliest_s > 20.0
    assert near_row.out_of_reach == "" and near_row.goal_earliest_s < near_row.goal_window_end_s
    report = EvaluationReport([far_row, near_row], "fixed", "vehicle")
    assert report.aggregates()["n_out_of_reach"] == 1
    near_row.goal_reached = True           # the in-reach rate counts the near goal only
    assert report.goal_rate_position_in_reach == 1.0 and report.goal_rate_position == 0.5


def test_a_goal_pose_beyond_the_steering_limit_is_reported_out_of_reach(tmp_path):
    # 8 m ahead in 2 s but turned by 2.4-2.6 rad: with kappa <= 0.2 1/m a forward path there is 30 m long
    # (runtime/dubins.py), while the ego drives 16 m at most from 5 m/s; the same goal along the road is in reach
    turned = write_scenario(tmp_path / "ZAM_Turned-1_1_T-1.xml", straight_scenario("ZAM_Turned-1_1_T-1"),
                            planning_problem(18.0, (10, 20), goal_length_m=4.0, goal_heading_rad=(2.4, 2.6)))
    along = write_scenario(tmp_path / "ZAM_Along-1_1_T-1.xml", straight_scenario("ZAM_Along-1_1_T-1"),
                           planning_problem(18.0, (10, 20), goal_length_m=4.0, goal_heading_rad=(-0.1, 0.1)))
    env = MhhtofEnv([turned, along], split="all", seed=0)
    rows = {}
    for name in ("ZAM_Turned-1_1_T-1", "ZAM_Along-1_1_T-1"):
        _, rows[name] = run_episode(env, name, FixedWeightPolicy(), max_steps=3, keep_trajectories=False)
    assert rows["ZAM_Turned-1_1_T-1"].out_of_reach == "pose"
    assert rows["ZAM_Along-1_1_T-1"].out_of_reach == ""


# ----------------------------------------------------------------------------------------------- people
def test_person_clearance_counts_people_only_and_a_close_pass_fails_the_pedestrian_profile(tmp_path):
    from crafted_scenarios import add_pedestrian_track, add_static_car

    from mhhtof.trainer.evaluation import CLOSE_PASS_M

    with_person = straight_scenario("ZAM_EvalPerson-1_1_T-1")
    add_pedestrian_track(with_person, list(range(0, 101)), [(40.0, 1.8)] * 101, v_mps=0.0, orientation_rad=0.0)
    with_car = straight_scenario("ZAM_EvalPerson-2_1_T-1")
    add_static_car(with_car, 40.0, 1.8)
    paths = [write_scenario(tmp_path / f"{s.scenario_id}.xml", s, planning_problem(150.0, (80, 100)))
             for s in (with_person, with_car)]
    env = MhhtofEnv(paths, profile="vehicle", split="all", seed=0)
    log, row = run_episode(env, "ZAM_EvalPerson-1_1_T-1", FixedWeightPolicy(), max_steps=40, keep_trajectories=False)
    # the person is the only obstacle: its clearance is the nearest-obstacle clearance of every step
    assert np.allclose(log.person_clearance_m, log.clearance_m)
    assert math.isfinite(row.min_person_clearance_m) and not row.close_pass  # the vehicle profile has no threshold
    log, row = run_episode(env, "ZAM_EvalPerson-2_1_T-1", FixedWeightPolicy(), max_steps=40, keep_trajectories=False)
    assert all(math.isfinite(c) for c in log.clearance_m) and all(c == math.inf for c in log.person_clearance_m)
    assert row.min_person_clearance_m == math.inf

    info = {"goal_reached": True, "collision": False, "off_road": False, "timeout": False, "late_arrival": False}
    near = _log(status=[0, 0], j2=[1.0, 1.0], cost=[1.0, 1.0])
    near.person_clearance_m = [1.0, CLOSE_PASS_M["pedestrian"] - 0.05, math.inf]
    far = _log(status=[0, 0], j2=[1.0, 1.0], cost=[1.0, 1.0])
    far.person_clearance_m = [1.0, CLOSE_PASS_M["pedestrian"] + 0.05, math.inf]
    rows = [_metrics(near, info, _World(), 0.0, "pedestrian"), _metrics(far, info, _World(), 0.0, "pedestrian"),
            _metrics(near, info, _World(), 0.0, "vehicle")]
    assert [r.close_pass for r in rows] == [True, False, False]
    report = EvaluationReport(rows=rows[:2], policy="fixed", profile="pedestrian")
    assert report.goal_rate == 1.0 and report.close_pass_rate == 0.5 and report.success_rate == 0.5


def test_constant_weights_drive_lambda_to_the_target_and_hold_it(env):
    from mhhtof.trainer.policies import ConstantWeightPolicy, load_policy

    policy = load_policy("weights=1,1,5,0,1,2.5", profile="vehicle", planner_config=env.config)
    assert isinstance(policy, ConstantWeightPolicy) and policy.name == "weights=1,1,5,0,1,2.5"
    log, _ = run_episode(env, 0, policy, max_steps=20, keep_trajectories=False)
    weights = np.array(log.weights)
    target = np.array([1.0, 1.0, 5.0, 0.0, 1.0, 2.5])
    # one delta (0.5) per cycle: lambda_VO needs 8 cycles from 1 to 5, then every cycle holds the target
    assert np.allclose(weights[7:], target, atol=1e-12) and not np.allclose(weights[6], target)
    assert np.all(np.abs(np.array(log.action)) <= 1.0)
    for bad, message in (("weights=1,1,1", "6 numbers"), ("weights=1,1,1,1,1,x", "comma-separated"),
                         ("weights=1,1,9,1,1,1", "outside the planner's bounds")):
        with pytest.raises(ValueError, match=message):
            load_policy(bad, profile="vehicle", planner_config=env.config)
