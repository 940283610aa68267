"""Hierarchical reward (SPEC §9, paper eq. for r_t and Table 4).

    r_t = lambda_task * sum_k r_task,k + lambda_behaviour * sum_k r_behaviour,k + lambda_risk * sum_k r_risk,k

Task layer (sparse: on the step that ends the episode; the close pass on the step it first happens):
    success          +1000 when the planning problem's goal is reached
    early bonus      up to +300, times the share of the goal's time window still left when it is reached:
                     (t_end - t) / (t_end - t_start) in goal steps (``time_left_share``; 1 for a window of one
                     step, where the only admissible arrival is the earliest)
    late arrival     -300 when every goal condition but the time is met within the grace period after the
                     goal's window (the ego got there, but late; ``termination.py``) — instead of the
                     timeout's failure penalty, which an ego that never gets there receives
    collision        -10000 (obstacle or road boundary)
    failure          -8000 for off-road, timeout (the grace period over without reaching the goal), or no
                     feasible trajectory for ``no_feasible_cycles`` cycles
    close pass       -3000 once per episode, on the first step the ego is closer than ``close_pass_m`` to a
                     person (pedestrian profile: 0.3 m, the evaluation's CLOSE_PASS_M; off for the vehicle)
Behaviour layer (dense, every step):
    lateral          -0.5 |d| / d_max         d: offset from the reference path, d_max: half the corridor width
    speed            -0.12 |v - v_target|     [per m/s]
    progress         +1.0 per metre of arc length gained along the path toward the goal this step
    cost             -0.1 (C_ego - C_min) / cost_scale   (paper's Delta C^cog = C_min - C_ego, so <= 0)
    personal space   -20 (1 - c / close_pass_m) on every step with a clearance c to a person below close_pass_m
                     (pedestrian only)
Risk layer (dense):
    ego risk         -3000 x ego risk of the chosen trajectory (SPEC §8)
    obstacle risk    -3000 x obstacle risk of the chosen trajectory
    over speed       -1 per m/s above the speed limit at the ego: the MAX_SPEED traffic sign of the route lanelet,
                     else the profile's comfort speed v_desired (``ScenarioWorld.speed_limit_mps``; issue 9:
                     it was the profile's v_max, which feasibility already keeps, so the term never fired)

Risk layer weight per profile (``RewardConfig.for_profile``): lambda_risk = 1 for the vehicle, 0.01 for the
pedestrian. The -3000 weights are the paper's, for vehicle scenes where the chosen trajectory's risk is ~1e-4
per step (paper Table 8: 4.85e-4 ego risk for its baseline; the fixed-weight planner here: 3e-5 to 3e-4 on
the ZAM T-junctions, a few 1e-3 in dense urban traffic). A walker passes people at a metre or two, and the
VRU harm curve gives walker-walker contacts a few per cent harm even at walking speed, so the same planner's
risk on the generated pedestrian TRAINING scenarios is 1e-2 to 4e-2 per step: with lambda_risk = 1 the risk
layer summed to -5,600 .. -43,000 over an episode that reaches the goal (measured on seeds 1003/1007 of the
sidewalk and narrow-passage families), worse than a collision (-10,000), and a policy trained on it learned to
trade goals for distance (validation goal rate 80 % -> 55 % in 40,000 steps). 0.01 brings the pedestrian's
per-step risk penalty to the vehicle's scale (ratio of the typical per-step risks, ~100), so reaching the goal
is worth more than any failure again while lower risk still pays. The paper leaves lambda_l to "user-specific
preferences or environmental context"; this is that choice for the walking user.

Close passes (issue 9; pedestrian only, ``CLOSE_PASS_M_BY_PROFILE``). Guiding a blind walker past a person
closer than about 0.3 m is a failure even without contact, and the evaluation counts it as one (its
``close_pass``), but the paper's reward only sees contacts and risk: a policy could reach the goal past people at
0.1 m and be paid +1000 for it. The one-off -3000 makes such an arrival (+1000 - 3000) worse than a late one
(-300) and better than giving up (-8000) or touching (-10000; touching a person is a close pass too, -13000 in
all); the dense term, at most -20 per step (at contact), tells the policy which steps did it. The reset state
gets no reward (no action led to it), so a scene that starts within 0.3 m of a person is a close pass in the
evaluation (which checks the initial state too) but costs the policy nothing until a step stays that close. Both are in the task and behaviour layers, which the pedestrian does not
scale down (lambda_risk = 0.01 would have made them vanish). The clearance is the evaluation's: the exact
distance between the ego's covering circles and the person's rectangle at the step (``MhhtofEnv.clearance_to_m``).

The paper's "late arrival" and "early completion" are not defined precisely; the definitions above are ours.
Early completion (issue 9): SPEC §9 says "share of time left", the paper (Table 4) "reward early task
completion". The share was computed as (t_end - t) / t_end, the share of the whole episode's time left, while
this docstring said "of the goal's time window". The window is what is meant: a CommonRoad goal can only be
reached inside its window, so "early" can only mean early within it. With the episode share the bonus was dead
in the files here: 54 of the 63 vehicle files have a window at the scenario's end (146-147, 149-150, 33-33,
...), where even an arrival at the window's opening earned at most 0.27 of the bonus, mostly < 0.01 (2 of
300); the two shares agree where the window starts at step 0 (the other 9 files).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import NamedTuple


#: lambda_risk by ego profile (module docstring: the pedestrian's risk per step is ~100x the vehicle's).
LAYER_RISK_BY_PROFILE: dict[str, float] = {"vehicle": 1.0, "pedestrian": 0.01}
#: Per profile: a clearance to a person below this is a failure even without contact [m] (the pedestrian: a
#: blind walker guided within about 0.3 m of someone brushes past them; the vehicle has none). The evaluation
#: counts it (``close_pass``) and the reward penalises it (``RewardConfig.close_pass_m``).
CLOSE_PASS_M_BY_PROFILE: dict[str, float] = {"pedestrian": 0.3}


@dataclass(frozen=True)
class RewardConfig:
    """Weights of the hierarchical reward; defaults are SPEC §9's."""

    layer_task: float = 1.0
    """lambda_task, weight of the task layer [-]."""
    layer_behaviour: float = 1.0
    """lambda_behav, weight of the behaviour layer [-]."""
    layer_risk: float = 1.0
    """lambda_risk, weight of the risk layer [-]."""
    success: float = 1000.0
    """Reward for reaching the goal [reward]."""
    early_bonus_max: float = 300.0
    """Bonus for reaching the goal, times the share of the goal's time window left (``time_left_share``)
    [reward]."""
    late_arrival: float = -300.0
    """Every goal condition but the time met within the grace period after the goal's window [reward]."""
    collision: float = -10000.0
    """Collision with an obstacle or the road boundary [reward]."""
    failure: float = -8000.0
    """Off-road, timeout, or no feasible trajectory for ``no_feasible_cycles`` cycles [reward]."""
    no_feasible_cycles: int = 5
    """Consecutive NO_FEASIBLE planning cycles that end the episode as a failure [cycles]."""
    lateral_per_ratio: float = -0.5
    """Per unit of |d| / d_max [reward per step]."""
    lateral_ratio_cap: float = 2.0
    """|d| / d_max is capped here so one step's penalty stays bounded [-]."""
    speed_per_mps: float = -0.12
    """Per m/s of |v - v_target| [reward per step]."""
    progress_per_m: float = 1.0
    """Per metre of progress along the path [reward]."""
    cost_weight: float = -0.1
    """Weight of (C_ego - C_min) / cost_scale [reward per step]."""
    cost_scale: float = 1.0
    """Normalising scale of the cost gap [cost units]."""
    ego_risk_weight: float = -3000.0
    """Per unit of ego risk [reward per step]."""
    obstacle_risk_weight: float = -3000.0
    """Per unit of obstacle risk [reward per step]."""
    overspeed_per_mps: float = -1.0
    """Per m/s above the speed limit [reward per step]."""
    close_pass_m: float = 0.0
    """Clearance to a person below which a step is a close pass [m]; 0 = no close-pass terms (the default, so
    a stored configuration without the field means what it meant; ``for_profile`` sets the pedestrian's)."""
    close_pass: float = -3000.0
    """Once per episode, on the first close-pass step [reward] (task layer)."""
    personal_space_per_ratio: float = -20.0
    """Per unit of 1 - c / close_pass_m on a close-pass step with clearance c [reward per step] (behaviour
    layer)."""

    @classmethod
    def for_profile(cls, profile: str, **changes: float) -> "RewardConfig":
        """The default reward of ego profile ``profile`` (lambda_risk from ``LAYER_RISK_BY_PROFILE``, 1 for a
        profile not listed there), with ``changes`` applied."""
        values = {"layer_risk": LAYER_RISK_BY_PROFILE.get(profile, 1.0),
                  "close_pass_m": CLOSE_PASS_M_BY_PROFILE.get(profile, 0.0)}
        values.update(changes)
        return cls(**values)

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if name == "no_feasible_cycles":
                if not (isinstance(value, int) and value >= 1):
                    raise ValueError(f"RewardConfig.no_feasible_cycles must be an int >= 1, got {value!r}")
            elif not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"RewardConfig.{name} must be a finite number, got {value!r}")
        for name in ("cost_scale", "lateral_ratio_cap"):
            if getattr(self, name) <= 0:
                raise ValueError(f"RewardConfig.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("layer_task", "layer_behaviour", "layer_risk", "close_pass_m"):
            if getattr(self, name) < 0:
                raise ValueError(f"RewardConfig.{name} must be >= 0, got {getattr(self, name)!r}")


class StepOutcome(NamedTuple):
    """What happened in one environment step, as the reward needs it."""

    goal_reached: bool
    """The planning problem's goal check passed at the new state."""
    collision: bool
    """Collision with an obstacle or the road boundary."""
    off_road: bool
    """The ego left the road."""
    timeout: bool
    """The grace period after the goal's window is over without reaching the goal."""
    late_arrival: bool
    """Every goal condition except the time holds within the grace period after the window (arrived late)."""
    no_feasible_limit: bool
    """No feasible trajectory for RewardConfig.no_feasible_cycles consecutive cycles."""
    time_left_share: float
    """Share of the goal's time window still left, in [0, 1] (for the early bonus; ``time_left_share``)."""
    lateral_offset_m: float
    """Ego offset d from the reference path [m]."""
    half_corridor_width_m: float
    """d_max, half the corridor width at the ego [m]."""
    speed_mps: float
    """Ego speed [m/s]."""
    target_speed_mps: float
    """v_target [m/s]."""
    speed_limit_mps: float
    """Speed limit at the ego [m/s] (a traffic sign's, else the comfort speed; ScenarioWorld.speed_limit_at)."""
    progress_m: float
    """Arc length gained along the path toward the goal this step [m] (negative when going back)."""
    cost_ego: float
    """C_ego, the cost of the chosen trajectory."""
    cost_min: float
    """C_min, the reference cost the chosen one is compared with (<= C_ego)."""
    ego_risk: float
    """Ego risk of the chosen trajectory [-]."""
    obstacle_risk: float
    """Obstacle risk of the chosen trajectory [-]."""
    person_clearance_m: float = math.inf
    """Clearance of the ego to the nearest person at the new state [m] (inf: none present, or not measured
    because the config has no close_pass_m)."""
    first_close_pass: bool = False
    """This is the episode's first step closer than close_pass_m to a person."""


#: Keys of the per-term breakdown, in a fixed order (for logging).
TERMS: tuple[str, ...] = (
    "task/success", "task/early_bonus", "task/late_arrival", "task/collision", "task/failure", "task/close_pass",
    "behaviour/lateral", "behaviour/speed", "behaviour/progress", "behaviour/cost", "behaviour/personal_space",
    "risk/ego", "risk/obstacle", "risk/overspeed",
)


def time_left_share(time_step: int, goal_start_step: int, goal_end_step: int) -> float:
    """(t_end - t) / (t_end - t_start) clipped to [0, 1]: the share of the goal's time window still left at
    scenario step t (1 at the window's first step, 0 at its last); 1 for a window of one step (t_start ==
    t_end), where the only admissible arrival is the earliest one (module docstring)."""
    window = goal_end_step - goal_start_step
    if window <= 0:
        return 1.0
    return min(max((goal_end_step - time_step) / window, 0.0), 1.0)


def _finite(value: float) -> float:
    return value if math.isfinite(value) else 0.0


def compute_reward(config: RewardConfig, outcome: StepOutcome) -> tuple[float, dict[str, float]]:
    """r_t and its per-term breakdown (unweighted by the layer weights; the total applies them)."""
    terms = dict.fromkeys(TERMS, 0.0)
    # --- task layer ----------------------------------------------------------------------------------
    if outcome.collision:
        terms["task/collision"] = config.collision
    elif outcome.goal_reached:
        terms["task/success"] = config.success
        share = min(max(_finite(outcome.time_left_share), 0.0), 1.0)
        terms["task/early_bonus"] = config.early_bonus_max * share
    elif outcome.off_road or outcome.no_feasible_limit:
        terms["task/failure"] = config.failure
    elif outcome.late_arrival:
        terms["task/late_arrival"] = config.late_arrival
    elif outcome.timeout:
        terms["task/failure"] = config.failure
    if config.close_pass_m > 0.0 and outcome.first_close_pass:
        terms["task/close_pass"] = config.close_pass
    # --- behaviour layer -----------------------------------------------------------------------------
    d_max = outcome.half_corridor_width_m
    if math.isfinite(d_max) and d_max > 0:
        ratio = min(abs(_finite(outcome.lateral_offset_m)) / d_max, config.lateral_ratio_cap)
    else:
        ratio = config.lateral_ratio_cap  # no corridor at the ego: as far off as we count
    terms["behaviour/lateral"] = config.lateral_per_ratio * ratio
    terms["behaviour/speed"] = config.speed_per_mps * abs(_finite(outcome.speed_mps - outcome.target_speed_mps))
    terms["behaviour/progress"] = config.progress_per_m * _finite(outcome.progress_m)
    gap = max(_finite(outcome.cost_ego - outcome.cost_min), 0.0)
    terms["behaviour/cost"] = config.cost_weight * gap / config.cost_scale
    if config.close_pass_m > 0.0 and outcome.person_clearance_m < config.close_pass_m:
        depth = 1.0 - max(outcome.person_clearance_m, 0.0) / config.close_pass_m
        terms["behaviour/personal_space"] = config.personal_space_per_ratio * depth
    # --- risk layer ----------------------------------------------------------------------------------
    terms["risk/ego"] = config.ego_risk_weight * max(_finite(outcome.ego_risk), 0.0)
    terms["risk/obstacle"] = config.obstacle_risk_weight * max(_finite(outcome.obstacle_risk), 0.0)
    over = max(_finite(outcome.speed_mps - outcome.speed_limit_mps), 0.0)
    terms["risk/overspeed"] = config.overspeed_per_mps * over

    task = sum(v for k, v in terms.items() if k.startswith("task/"))
    behaviour = sum(v for k, v in terms.items() if k.startswith("behaviour/"))
    risk = sum(v for k, v in terms.items() if k.startswith("risk/"))
    total = config.layer_task * task + config.layer_behaviour * behaviour + config.layer_risk * risk
    return float(total), terms


__all__ = ["RewardConfig", "StepOutcome", "compute_reward", "time_left_share", "TERMS", "CLOSE_PASS_M_BY_PROFILE",
           "LAYER_RISK_BY_PROFILE"]
