"""Evaluate a policy on scenarios: one episode per scenario, the SPEC §12 metrics, CSV and Markdown tables.

Per scenario (paper Tables 8 and 10):
    goal_reached      1 when the planning problem's goal check passed
    clusters          planning cycles (trajectory clusters) until the episode ended
    avg_ego_risk      mean over cycles of the chosen trajectory's ego risk (SPEC §8)
    avg_obstacle_risk mean over cycles of the chosen trajectory's obstacle risk
    avg_cost          mean over the planned cycles of the chosen trajectory's stage-2 cost at the DEFAULT weights,
                      lambda_0 . phi (phi: its six normalised terms), and var_cost its variance: the comparable
                      figure (issue 9; a policy could lower the cost under its own weights by shrinking them)
    avg_cost_current_weights  the same for J2 under the weights the policy set (= avg_cost for `fixed`)
    no_feasible_cycles  cycles with no plan: status NO_FEASIBLE (the braking fallback) or an error; their cost is
                      left out of both averages and counted here
    collision         1 for a collision with an obstacle or the road boundary
    late_arrival      1 when the goal region was reached only in the grace period after the goal's window
    min_clearance_m   smallest clearance between the ego (as driven) and any obstacle footprint
    min_person_clearance_m  the same to the nearest person (a pedestrian or a cyclist; inf when none is there)
    close_pass        1 for the pedestrian profile when min_person_clearance_m < CLOSE_PASS_M (0.3 m): guiding a
                      blind walker past a person that close is a failure even without contact
    max_abs_jerk      largest |jerk| of the ego as driven, from its acceleration step to step [m/s^3]
plus the episode's end (reason), its return, the planner's mean cycle time, how far the ego still was from
the goal's stretch of path and its speed when the episode ended (for the failure analysis). A scenario that cannot be
used (or whose episode raises) gives a row with status "error" and the message; the others still run.
Rates count error rows as failures: an unusable scenario is not a reached goal. ``success_rate`` is the share
of goals reached without a collision and without a close pass.

Over the scenarios (``EvaluationReport.aggregates``, in summary.json's "aggregates" and metrics.md): the means
over the usable rows of avg_cost, var_cost, avg_cost_current_weights, avg_ego_risk, avg_obstacle_risk and
min_clearance_m (rows with no obstacle, clearance inf, left out), and the totals of cycles and of no-feasible
cycles. One evaluation is deterministic (a fixed or exported policy, the env has no randomness once the scenario
is chosen), so a spread comes from several policies — one per training seed: ``evaluate`` takes several and
``over_runs`` gives mean ± std (sample std, n - 1) of the rates and aggregates over them.
"""

from __future__ import annotations

import csv
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from mhhtof.runtime.world_model import PERSON_TYPES
from mhhtof.trainer.policies import Policy
from mhhtof.trainer.reward import CLOSE_PASS_M_BY_PROFILE

#: Per profile: a clearance to a person below this is a failure even without contact [m] (reward.py's table,
#: which the reward's close-pass terms use too).
CLOSE_PASS_M = CLOSE_PASS_M_BY_PROFILE
#: A goal pose is out of reach only when the shortest path to it is longer than the drive by this much [m]: the
#: goal's poses are sampled (runtime/dubins.goal_pose_reach), so a shorter path between samples must not count.
POSE_REACH_MARGIN_M = 1.0


@dataclass
class EpisodeLog:
    """Per-step record of one episode (index k = after step k; row 0 is the initial state)."""

    name: str
    dt_s: float
    time_step: list[int] = field(default_factory=list)
    x: list[float] = field(default_factory=list)
    y: list[float] = field(default_factory=list)
    theta: list[float] = field(default_factory=list)
    v: list[float] = field(default_factory=list)
    a: list[float] = field(default_factory=list)
    s: list[float] = field(default_factory=list)
    clearance_m: list[float] = field(default_factory=list)
    person_clearance_m: list[float] = field(default_factory=list)
    """Clearance to the nearest person (PERSON_TYPES) [m]; inf when none is present."""
    # per planning cycle (one per step)
    j2: list[float] = field(default_factory=list)
    """J2 of the chosen trajectory under the weights of the cycle."""
    cost_default: list[float] = field(default_factory=list)
    """lambda_0 . phi of the chosen trajectory: its J2 at the default weights (NaN without a plan)."""
    ego_risk: list[float] = field(default_factory=list)
    obstacle_risk: list[float] = field(default_factory=list)
    status: list[int] = field(default_factory=list)
    reward: list[float] = field(default_factory=list)
    action: list[np.ndarray] = field(default_factory=list)
    weights: list[np.ndarray] = field(default_factory=list)
    plan_ms: list[float] = field(default_factory=list)
    chosen_xy: list[np.ndarray] = field(default_factory=list)
    """Chosen trajectory of each cycle, (n_steps, 2) [m]."""
    reason: str = ""

    #: Fields ``to_record`` leaves out: the chosen trajectories (31 x 2 floats a cycle) are for plots only.
    UNRECORDED = ("chosen_xy",)

    def to_record(self) -> dict:
        """The log as JSON-able lists (non-finite floats as None), without the chosen trajectories."""
        out: dict = {}
        for name in self.__dataclass_fields__:
            if name in self.UNRECORDED:
                continue
            value = getattr(self, name)
            if isinstance(value, list):
                value = [np.asarray(v, dtype=np.float64).tolist() if isinstance(v, np.ndarray) else v for v in value]
                value = [[_clean(x) for x in v] if isinstance(v, list) else _clean(v) for v in value]
            out[name] = value
        return out

    @classmethod
    def from_record(cls, record: dict) -> "EpisodeLog":
        """The inverse of ``to_record`` (None back to NaN; actions and weights as arrays)."""
        data = {k: v for k, v in record.items() if k in cls.__dataclass_fields__ and k not in cls.UNRECORDED}
        for name in ("x", "y", "theta", "v", "a", "s", "clearance_m", "person_clearance_m", "j2", "cost_default", "ego_risk",
                     "obstacle_risk", "reward", "plan_ms"):
            data[name] = [math.nan if v is None else float(v) for v in data.get(name, [])]
        for name in ("action", "weights"):
            data[name] = [np.array([math.nan if x is None else x for x in v], dtype=np.float64)
                          for v in data.get(name, [])]
        return cls(**data)

    def record_state(self, info: dict, clearance_m: float, person_clearance_m: float = math.inf) -> None:
        self.time_step.append(int(info["time_step"]))
        self.x.append(float(info["x"]))
        self.y.append(float(info["y"]))
        self.theta.append(float(info["theta"]))
        self.v.append(float(info["v"]))
        self.a.append(float(info["a"]))
        self.s.append(float(info["s"]))
        self.clearance_m.append(float(clearance_m))
        self.person_clearance_m.append(float(person_clearance_m))


@dataclass
class ScenarioMetrics:
    """One row of the evaluation table (see the module docstring)."""

    name: str
    status: str
    """"ok" or "error"."""
    goal_reached: bool = False
    collision: bool = False
    off_road: bool = False
    timeout: bool = False
    late_arrival: bool = False
    """The goal region reached within the grace period after its window (EnvConfig.late_arrival_grace_s)."""
    reason: str = ""
    has_position_goal: bool = False
    clusters: int = 0
    avg_cost: float = math.nan
    """Mean over the planned cycles of lambda_0 . phi, the chosen trajectory's J2 at the default weights."""
    var_cost: float = math.nan
    """Its variance over the planned cycles."""
    avg_cost_current_weights: float = math.nan
    """Mean over the planned cycles of J2 under the policy's weights of the cycle."""
    avg_ego_risk: float = math.nan
    avg_obstacle_risk: float = math.nan
    min_clearance_m: float = math.nan
    min_person_clearance_m: float = math.inf
    """Smallest clearance to a person (PERSON_TYPES) over the episode [m]; inf when none was there."""
    close_pass: bool = False
    """The profile has a CLOSE_PASS_M and min_person_clearance_m fell below it (a failure even without contact)."""
    max_abs_jerk: float = math.nan
    episode_return: float = math.nan
    mean_plan_ms: float = math.nan
    no_feasible_cycles: int = 0
    """Cycles with status NO_FEASIBLE or an error (no plan): left out of the cost averages."""
    end_short_of_goal_m: float = math.nan
    """Arc length still to go to the goal's stretch of path when the episode ended (0 inside it or past)."""
    end_speed_mps: float = math.nan
    goal_earliest_s: float = math.nan
    """The earliest time [s] any trajectory within the profile's comfort limits (v_max, a_max, lateral a_max in
    bends) reaches the goal's stretch of path from the start (goal_approach.reach_within_limits)."""
    goal_window_end_s: float = math.nan
    """The goal's time window's end [s]."""
    out_of_reach: str = ""
    """Why no trajectory within those limits reaches the goal in time along the path: "time" (the window
    closes before goal_earliest_s), "speed" (the goal's speed interval starts above the highest speed the
    ego can have in the region), "pose" (a goal with a heading interval: even the shortest forward path of
    curvature <= kappa_max to any of its poses, a Dubins path, is longer by POSE_REACH_MARGIN_M than the
    ego can drive within v_max and a_max before the window closes; runtime/dubins.goal_pose_reach; not for a
    holonomic profile), "" where it can."""
    error: str = ""


#: Columns of metrics.csv / metrics.md, in order.
COLUMNS = tuple(ScenarioMetrics.__dataclass_fields__)


def run_episode(env, scenario: int | str, policy: Policy, max_steps: int | None = None,
                keep_trajectories: bool = True) -> tuple[EpisodeLog, ScenarioMetrics]:
    """One deterministic episode of ``policy`` on ``scenario`` (index or name) of ``env`` (an MhhtofEnv)."""
    obs, info = env.reset(options={"scenario": scenario})
    world = env.world
    reach = _reach_within_limits(env, info)
    log = EpisodeLog(name=world.name, dt_s=world.dt_s)
    log.record_state(info, env.current_clearance_m, env.clearance_to_m(PERSON_TYPES))
    policy.reset()
    lambda_default = env.config.lambda_default_array()
    total = 0.0
    while True:
        action = np.array(policy.act(obs), dtype=np.float64)
        obs, reward, terminated, truncated, info = env.step(action.astype(np.float32))
        result = env.last_result
        log.record_state(info, env.current_clearance_m, env.clearance_to_m(PERSON_TYPES))
        log.j2.append(float(result.j2))
        log.cost_default.append(float(np.dot(lambda_default, info["phi"])) if info["status"] >= 0 else math.nan)
        log.ego_risk.append(float(result.ego_risk))
        log.obstacle_risk.append(float(result.obstacle_risk))
        log.status.append(int(info["status"]))
        log.reward.append(float(reward))
        log.action.append(action)
        log.weights.append(np.array(info["lambda_"]))
        log.plan_ms.append(float(getattr(result, "time_ms_total", math.nan)))
        if keep_trajectories:
            log.chosen_xy.append(np.array(result.trajectory[:, 1:3]))
        total += reward
        if terminated or truncated or (max_steps is not None and len(log.j2) >= max_steps):
            log.reason = info["reason"] if (terminated or truncated) else "step_limit"
            break
    metrics = _metrics(log, info, world, total, env.profile.name)
    span = getattr(env, "goal_span", None)
    if span is not None:
        metrics.end_short_of_goal_m = float(max(span[0] - log.s[-1], 0.0))
    metrics.end_speed_mps = float(log.v[-1])
    metrics.goal_earliest_s, metrics.goal_window_end_s, metrics.out_of_reach = reach
    return log, metrics


def _reach_within_limits(env, info: dict) -> tuple[float, float, str]:
    """(earliest arrival [s], window end [s], out-of-reach reason) of the episode's position goal from its
    start state (ScenarioMetrics.goal_earliest_s); (nan, nan, "") without a position goal."""
    from mhhtof.runtime.dubins import goal_pose_reach
    from mhhtof.runtime.goal_approach import reach_within_limits

    context = getattr(env, "context", None)  # the env's PlanningContext (runtime/planning_context.py)
    goal = None if context is None else context.goal_window
    if goal is None:
        return math.nan, math.nan, ""
    ref = env.world.reference_path
    prof = env.profile
    t0 = float(info.get("time_step", 0)) * env.world.dt_s
    t_min, v_top = reach_within_limits(ref.s, ref.kappa, float(info["s"]), goal.entry_m, goal.exit_m,
                                       float(info["v"]), prof.v_max_mps, prof.a_lat_max_mps2, prof.a_max_mps2)
    earliest = t0 + t_min
    reason = ""
    if earliest > goal.t_end_s + 1e-9:
        reason = "time"
    elif goal.v_lo_mps is not None and goal.v_lo_mps > v_top + 1e-9:
        reason = "speed"
    elif not prof.holonomic:   # a walker turns on the spot and steps back: no curvature bound on its path
        pose = goal_pose_reach(context.goal, float(info["x"]), float(info["y"]), float(info["theta"]),
                               float(info["v"]), t0, env.world.dt_s, prof.kappa_max_per_m, prof.v_max_mps,
                               prof.a_max_mps2)
        if pose is not None and pose[0] > pose[1] + POSE_REACH_MARGIN_M:
            reason = "pose"
    return earliest, goal.t_end_s, reason


def _finite_mean(values: Sequence[float]) -> float:
    arr = np.asarray(values, dtype=np.float64)
    arr = arr[np.isfinite(arr)]
    return float(arr.mean()) if arr.size else math.nan


def _metrics(log: EpisodeLog, info: dict, world, episode_return: float, profile: str = "") -> ScenarioMetrics:
    planned = np.asarray(log.status, dtype=np.int64) >= 0  # NO_FEASIBLE and errors: counted, not averaged
    cost = np.asarray(log.cost_default, dtype=np.float64)[planned]
    cost = cost[np.isfinite(cost)]
    j2 = np.asarray(log.j2, dtype=np.float64)[planned]
    j2 = j2[np.isfinite(j2)]
    a = np.asarray(log.a, dtype=np.float64)
    jerk = np.abs(np.diff(a)) / log.dt_s if a.size > 1 else np.zeros(0)
    clearance = np.asarray(log.clearance_m, dtype=np.float64)
    clearance = clearance[np.isfinite(clearance)]
    person = np.asarray(log.person_clearance_m, dtype=np.float64)
    person = person[~np.isnan(person)]
    min_person = float(person.min()) if person.size else math.inf
    close_pass = profile in CLOSE_PASS_M and min_person < CLOSE_PASS_M[profile]
    return ScenarioMetrics(
        name=log.name, status="ok", goal_reached=bool(info["goal_reached"]), collision=bool(info["collision"]),
        off_road=bool(info["off_road"]), timeout=bool(info["timeout"]), late_arrival=bool(info["late_arrival"]),
        reason=log.reason,
        has_position_goal=bool(world.has_position_goal), clusters=len(log.j2),
        avg_cost=float(cost.mean()) if cost.size else math.nan, var_cost=float(cost.var()) if cost.size else math.nan,
        avg_cost_current_weights=float(j2.mean()) if j2.size else math.nan,
        avg_ego_risk=_finite_mean(log.ego_risk), avg_obstacle_risk=_finite_mean(log.obstacle_risk),
        min_clearance_m=float(clearance.min()) if clearance.size else math.inf,
        min_person_clearance_m=min_person, close_pass=bool(close_pass),
        max_abs_jerk=float(jerk.max()) if jerk.size else 0.0, episode_return=float(episode_return),
        mean_plan_ms=_finite_mean(log.plan_ms), no_feasible_cycles=int(sum(1 for s in log.status if s < 0)),
    )


@dataclass
class EvaluationReport:
    rows: list[ScenarioMetrics]
    policy: str
    profile: str
    wall_s: float = 0.0

    def _rate(self, pick: Callable[[ScenarioMetrics], bool], among: Callable[[ScenarioMetrics], bool]) -> float:
        pool = [r for r in self.rows if among(r)]
        return sum(1 for r in pool if pick(r)) / len(pool) if pool else math.nan

    @property
    def goal_rate(self) -> float:
        return self._rate(lambda r: r.goal_reached, lambda r: True)

    @property
    def collision_rate(self) -> float:
        return self._rate(lambda r: r.collision, lambda r: True)

    @property
    def close_pass_rate(self) -> float:
        """Share of the scenarios in which the ego came closer to a person than CLOSE_PASS_M (its profile's)."""
        return self._rate(lambda r: r.close_pass, lambda r: True)

    @property
    def success_rate(self) -> float:
        """Share of the scenarios whose goal was reached without a collision and without a close pass."""
        return self._rate(lambda r: r.goal_reached and not r.collision and not r.close_pass, lambda r: True)

    @property
    def goal_rate_position(self) -> float:
        """Goal rate on the scenarios with a position goal (errors excluded: their goal kind is unknown)."""
        return self._rate(lambda r: r.goal_reached, lambda r: r.status == "ok" and r.has_position_goal)

    @property
    def goal_rate_position_in_reach(self) -> float:
        """Goal rate on the position goals that some trajectory within the profile's limits can reach in time
        (ScenarioMetrics.out_of_reach empty)."""
        return self._rate(lambda r: r.goal_reached,
                          lambda r: r.status == "ok" and r.has_position_goal and not r.out_of_reach)

    @property
    def n_errors(self) -> int:
        return sum(1 for r in self.rows if r.status == "error")

    def aggregates(self) -> dict[str, float | int]:
        """Means over the usable rows (module docstring); NaN where no row has the value."""
        ok = [r for r in self.rows if r.status == "ok"]

        def mean(name: str) -> float:
            values = np.array([getattr(r, name) for r in ok], dtype=np.float64)
            values = values[np.isfinite(values)]
            return float(values.mean()) if values.size else math.nan

        return {
            "mean_avg_cost": mean("avg_cost"), "mean_var_cost": mean("var_cost"),
            "mean_avg_cost_current_weights": mean("avg_cost_current_weights"),
            "mean_avg_ego_risk": mean("avg_ego_risk"), "mean_avg_obstacle_risk": mean("avg_obstacle_risk"),
            "mean_min_clearance_m": mean("min_clearance_m"),
            "mean_min_person_clearance_m": mean("min_person_clearance_m"),
            "n_ok": len(ok), "n_cycles": int(sum(r.clusters for r in ok)),
            "n_no_feasible_cycles": int(sum(r.no_feasible_cycles for r in ok)),
            "n_late_arrivals": int(sum(1 for r in ok if r.late_arrival)),
            "n_out_of_reach": int(sum(1 for r in ok if r.out_of_reach)),
        }

    def rates(self) -> dict[str, float]:
        return {"goal_rate": self.goal_rate, "collision_rate": self.collision_rate,
                "close_pass_rate": self.close_pass_rate, "success_rate": self.success_rate,
                "goal_rate_position": self.goal_rate_position,
                "goal_rate_position_in_reach": self.goal_rate_position_in_reach}

    def as_json(self) -> dict:
        return {
            "scenarios": [{k: _clean(v) for k, v in asdict(r).items()} for r in self.rows],
            **{k: _clean(v) for k, v in self.rates().items()},
            "aggregates": {k: _clean(v) for k, v in self.aggregates().items()},
            "n_scenarios": len(self.rows), "n_errors": self.n_errors, "policy": self.policy,
            "profile": self.profile, "wall_s": round(self.wall_s, 2),
        }


def _clean(value):
    """JSON has no NaN or inf: None."""
    return None if isinstance(value, float) and not math.isfinite(value) else value


#: The figures ``over_runs`` summarises: the rates and the aggregates that are means.
RUN_FIGURES = ("goal_rate", "collision_rate", "close_pass_rate", "success_rate", "goal_rate_position", "mean_avg_cost", "mean_var_cost",
               "mean_avg_cost_current_weights",
               "mean_avg_ego_risk", "mean_avg_obstacle_risk", "mean_min_clearance_m", "mean_min_person_clearance_m",
               "n_no_feasible_cycles")


def over_runs(reports: Sequence[EvaluationReport]) -> dict[str, dict[str, float | int | None]]:
    """Mean ± std over several evaluations (one per policy, e.g. per training seed) of each of RUN_FIGURES:
    {figure: {"mean", "std", "n"}}; std is the sample std (n - 1), None for a single run; runs where a figure
    is NaN are left out of it."""
    out: dict[str, dict[str, float | int | None]] = {}
    for name in RUN_FIGURES:
        values = []
        for report in reports:
            value = report.rates().get(name, report.aggregates().get(name))
            values.append(math.nan if value is None else float(value))
        arr = np.array(values, dtype=np.float64)
        arr = arr[np.isfinite(arr)]
        out[name] = {"mean": _clean(float(arr.mean())) if arr.size else None,
                     "std": _clean(float(arr.std(ddof=1))) if arr.size > 1 else None, "n": int(arr.size)}
    return out


def _fmt(value) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        if math.isnan(value):
            return "—"
        if value != 0 and (abs(value) < 1e-3 or abs(value) >= 1e5):
            return f"{value:.3e}"
        return f"{value:.4g}"
    return str(value)


def write_csv(report: EvaluationReport, path: Path) -> Path:
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(COLUMNS)
        for row in report.rows:
            writer.writerow([_fmt(getattr(row, c)) if isinstance(getattr(row, c), bool) else getattr(row, c)
                             for c in COLUMNS])
    return path


MARKDOWN_COLUMNS = ("name", "status", "goal_reached", "collision", "close_pass", "reason", "out_of_reach", "clusters",
                    "no_feasible_cycles",
                    "avg_cost", "var_cost", "avg_cost_current_weights", "avg_ego_risk", "avg_obstacle_risk",
                    "min_clearance_m", "min_person_clearance_m", "max_abs_jerk")


def _aggregates_line(agg: dict) -> str:
    return (f"Means over the usable scenarios: cost at the default weights {_fmt(agg['mean_avg_cost'])} (under the "
            f"policy's weights {_fmt(agg['mean_avg_cost_current_weights'])}), ego risk "
            f"{_fmt(agg['mean_avg_ego_risk'])}, obstacle risk {_fmt(agg['mean_avg_obstacle_risk'])}, min clearance "
            f"{_fmt(agg['mean_min_clearance_m'])} m; {agg['n_no_feasible_cycles']} of {agg['n_cycles']} cycles "
            f"without a plan (NO_FEASIBLE or error), {agg['n_late_arrivals']} late arrivals.")


def write_markdown(report: EvaluationReport, path: Path) -> Path:
    rows = report.rows
    reached = sum(1 for r in rows if r.goal_reached)
    position = [r for r in rows if r.status == "ok" and r.has_position_goal]
    collided = sum(1 for r in rows if r.collision)
    close = sum(1 for r in rows if r.close_pass)
    succeeded = sum(1 for r in rows if r.goal_reached and not r.collision and not r.close_pass)
    unreachable = [r for r in position if r.out_of_reach]
    in_reach = [r for r in position if not r.out_of_reach]

    def share(k: int, n: int) -> str:
        return f"{k}/{n} ({100.0 * k / n:.1f} %)" if n else "—"

    lines = [f"# Evaluation: policy `{report.policy}`, profile `{report.profile}`", "",
             f"Goal reached: {share(reached, len(rows))} of the scenarios; on the position goals "
             f"{share(sum(1 for r in position if r.goal_reached), len(position))}. Collisions: "
             f"{share(collided, len(rows))}."
             + (f" Closer than {CLOSE_PASS_M[report.profile]} m to a person (a failure even without contact): "
                f"{share(close, len(rows))}." if report.profile in CLOSE_PASS_M else "")
             + f" Goal reached safely (no collision"
             + (", no close pass" if report.profile in CLOSE_PASS_M else "")
             + f"): {share(succeeded, len(rows))}. Unusable scenarios (errors): {report.n_errors}.", "",
             f"Out of reach within the profile's comfort limits along the path (no trajectory reaches the goal "
             f"in its window: `out_of_reach`): {len(unreachable)}"
             + (f" ({', '.join(f'`{r.name}` ({r.out_of_reach})' for r in unreachable)})" if unreachable else "")
             + f"; the position goals in reach: {share(sum(1 for r in in_reach if r.goal_reached), len(in_reach))}.",
             "",
             _aggregates_line(report.aggregates()), "",
             "| " + " | ".join(MARKDOWN_COLUMNS) + " |", "|" + "---|" * len(MARKDOWN_COLUMNS)]
    for row in report.rows:
        cells = [_fmt(getattr(row, c)) for c in MARKDOWN_COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    errors = [r for r in report.rows if r.status == "error"]
    if errors:
        lines += ["", "## Errors", ""] + [f"- `{r.name}`: {r.error}" for r in errors]
    path.write_text("\n".join(lines) + "\n")
    return path


def write_runs_summary(reports: Sequence[EvaluationReport], folders: Sequence[Path], out_dir: Path) -> dict:
    """Several evaluations of the same scenarios (one per policy, e.g. per training seed): ``out_dir/summary.json``
    with each run's rates and aggregates and ``over_runs``, and ``out_dir/runs.md`` (mean ± std); returns the
    summary."""
    summary = {
        "runs": [{"policy": r.policy, "folder": str(folder), "n_scenarios": len(r.rows), "n_errors": r.n_errors,
                  **{k: _clean(v) for k, v in r.rates().items()},
                  "aggregates": {k: _clean(v) for k, v in r.aggregates().items()}}
                 for r, folder in zip(reports, folders)],
        "over_runs": over_runs(reports),
        "profile": reports[0].profile if reports else "", "n_runs": len(reports),
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))

    def cell(stats: dict) -> str:
        if stats["mean"] is None:
            return "—"
        return _fmt(stats["mean"]) + ("" if stats["std"] is None else f" ± {_fmt(stats['std'])}")

    lines = [f"# Evaluation over {len(reports)} runs, profile `{summary['profile']}`", "",
             "Mean ± sample std over the runs (one per policy).", "", "| figure | mean ± std | runs |", "|---|---|---|"]
    lines += [f"| {name} | {cell(stats)} | {stats['n']} |" for name, stats in summary["over_runs"].items()]
    lines += ["", "| run | policy | goal_rate | collision_rate | mean_avg_cost |", "|---|---|---|---|---|"]
    lines += [f"| {k} | `{r.policy}` | {_fmt(r.goal_rate)} | {_fmt(r.collision_rate)} | "
              f"{_fmt(r.aggregates()['mean_avg_cost'])} |" for k, r in enumerate(reports)]
    (out_dir / "runs.md").write_text("\n".join(lines) + "\n")
    return summary


def evaluate(scenarios: Sequence[Path], policy_spec: str, profile: str, out_dir: Path | None = None,
             plots: bool = True, max_steps: int | None = None, progress: Callable | None = None,
             config=None, env_config=None,
             on_episode: Callable[[EpisodeLog, object, ScenarioMetrics], None] | None = None) -> EvaluationReport:
    """Run one episode per scenario; write ``out_dir/metrics.csv``, ``metrics.md`` and per-scenario plots.

    ``config``: the PlannerConfig (default: the profile's); ``env_config``: the EnvConfig (default ``EnvConfig.for_profile``,
    with ``paper_obs`` set to the policy's observation size: 15 features or 21). ``policy_spec``: see
    ``trainer.policies.load_policy`` (fixed, bundled, MODEL.onnx, a run folder or checkpoint).

    ``progress(name)`` is called after each scenario (for a progress bar); ``on_episode(log, world, metrics)``
    after each episode that ran (its EpisodeLog, the scenario's world, its row), e.g. to keep the logs.
    """
    import warnings

    from mhhtof.trainer.env import MhhtofEnv, scenario_files
    from mhhtof.trainer.policies import load_policy

    from mhhtof.runtime.config import PlannerConfig
    from mhhtof.runtime.observation import N_COG, ObservationConfig
    from mhhtof.trainer.env_config import EnvConfig

    started = time.perf_counter()
    planner_config = config if config is not None else PlannerConfig.for_profile(profile)
    # The policy first: an unusable one fails before any scenario is loaded. Its own observation size (ONNX
    # metadata, or the run's model) decides the environment's observation: 21 features, or the paper's 15.
    expected_obs = None if env_config is None else \
        ObservationConfig.for_planner(planner_config, include_weights=not env_config.paper_obs).obs_dim
    policy = load_policy(policy_spec, obs_dim=expected_obs, profile=profile, planner_config=planner_config)
    if env_config is None and policy.obs_dim is not None:
        env_config = EnvConfig.for_profile(planner_config.profile.name, paper_obs=policy.obs_dim == N_COG)
    files = scenario_files(list(scenarios))
    rows: dict[Path, ScenarioMetrics] = {}
    env = None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # load errors become rows below
        try:
            env = MhhtofEnv(files, profile=profile, config=planner_config, env_config=env_config, split="all")
        except ValueError as error:  # not a single usable scenario
            for path in files:
                rows[path] = ScenarioMetrics(name=path.stem, status="error", error=str(error))
    if env is not None:
        for path, message in env.load_errors:
            rows[path] = ScenarioMetrics(name=path.stem, status="error", error=message)
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    usable = [] if env is None else [w.path for w in env.worlds]
    for path in files:
        if path in rows:
            if progress is not None:
                progress(path.stem)
            continue
        index = usable.index(path)
        name = env.worlds[index].name
        try:
            log, metrics = run_episode(env, index, policy, max_steps=max_steps)
        except Exception as error:  # one broken episode must not stop the evaluation
            rows[path] = ScenarioMetrics(name=name, status="error", error=f"{type(error).__name__}: {error}")
        else:
            rows[path] = metrics
            if on_episode is not None:
                on_episode(log, env.worlds[index], metrics)
            if plots and out_dir is not None:
                from mhhtof.trainer.plots import plot_episode
                try:
                    plot_episode(log, env.worlds[index], out_dir / name)
                except Exception as error:  # a plotting failure is reported, the metrics stand
                    metrics.error = f"plots failed: {type(error).__name__}: {error}"
        if progress is not None:
            progress(name)
    report = EvaluationReport([rows[p] for p in files], policy=policy_spec, profile=profile,
                              wall_s=time.perf_counter() - started)
    if out_dir is not None:
        write_csv(report, out_dir / "metrics.csv")
        write_markdown(report, out_dir / "metrics.md")
        (out_dir / "summary.json").write_text(json.dumps(report.as_json(), indent=2))
    return report


__all__ = ["EpisodeLog", "ScenarioMetrics", "EvaluationReport", "run_episode", "evaluate", "over_runs", "write_csv",
           "write_markdown", "write_runs_summary", "COLUMNS", "RUN_FIGURES"]
