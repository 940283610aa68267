"""Gymnasium environment: the policy tunes the planner's six stage-2 weights on CommonRoad scenarios (SPEC §9).

One step is one planning cycle:

1. lambda update from the action (``runtime/weights.py``);
2. plan with the obstacles predicted from the current scenario step (``ObstacleTracks.obstacle_set``) and the
   target speed (see below; both from ``CycleInputs.planner_inputs``);
3. the ego moves along the chosen trajectory by one scenario time step (the trajectory is sampled at the
   planner's dt; when the scenario's dt is no multiple of it — DEU_AAH1-2 has 0.04 s — the state is
   interpolated between the two neighbouring samples, the heading along the shorter arc);
4. termination / truncation (``trainer/termination.py``), reward (``trainer/reward.py``), observation
   (``runtime/observation.py``).

Episode end. An episode ends at the goal, a collision, off-road, no feasible trajectory for 5 cycles, a late
arrival (the goal's region reached within ``EnvConfig.late_arrival_grace_s``, default 2 s, after its window's
last step) or the timeout (that grace period over), or is truncated at ``EnvConfig.max_episode_steps`` (reason
"step_limit"). The end of the obstacle data is no end (SPEC §9 as amended for issue 8; episodes used to be
truncated there with reason "end_of_data"): an obstacle is absent after its last state, so from there on the
planner, the observation and the collision check see only the static obstacles and the obstacles whose data
goes on. A time-only goal ("be at step 33") is survived to its step even when the data ends before.

Scenario time steps. One cycle is one scenario step, whatever its size (0.04 s in DEU_AAH1-2, 0.2 s in the inD
files, 0.25 s in ZAM_Urban-4_1_S-1; the planner's own dt is 0.1 s): the planner is told the scenario time
(``t_s``) so that its start-state continuity reads the previous plan at the elapsed time, the obstacle tracks
are resampled to the planner's dt (``runtime/scenario_tracks.py``), the ego is moved by the scenario's dt along
the chosen trajectory, and the checks and the observation use the scenario step. A scenario step longer than
the planner's horizon leaves nothing to follow and is refused at load time.

The planner's inputs (issue 11). What the planner and the policy get each cycle is computed by the runtime's
numpy modules, the same code the device's loop runs on a recording: ``trainer/planning_context.py`` turns the
loaded world into a ``PlanningContext`` once per scenario (``runtime/planning_context.py``: the planner
corridor, the goal's span and window, the speed limits), and ``runtime/cycle_inputs.py`` (``CycleInputs``)
gives, per cycle, the obstacle predictions, the target speed, the stop position and the speed limit
(``planner_inputs``) and the observation (``observation_inputs``, ``fill_observation``). The environment
itself only moves the ego, checks the episode's end (commonroad-drivability-checker) and computes the reward.

Target speed (the goal handling). Most position goals here are time windows at the scenario's end
(e.g. steps 146–147 of a T-junction whose goal lanelets start 30 m ahead): arriving early is as much a
failure as arriving late. Each cycle the goal approach (``runtime/goal_approach.py``, shared with the device)
chooses the planner's target speed and stop position from a bend-aware travel-time estimate: late → hurry
(v_max); early with standing allowed → drive to the goal centre, stop there and wait; early with a positive
speed floor → a slower cruise that reaches the goal when its window opens; on time → cruise. Goals without a
position use the world's desired speed (the goal velocity's middle or the profile default).

Corridor margin. The planner checks the footprint's lateral extent against the corridor (a turned car's
corners included), so the env only keeps a small tracking margin: it narrows the corridor it gives the planner
by ``EnvConfig.corridor_margin_m`` (``disc_corridor_margin_m`` for a disc) on each side (default 0.1 m for
both footprints; for the disc, the lane-edge offsets measured along the path normals also miss an inner
corner's vertex by a few centimetres in tight turns). With the earlier centre-line check the rectangle needed
0.25 m; kept together with the footprint check that margin counted twice and cost DEU_Salzwedel-80_1 its goal
(28/33 goals at 0.1 m vs 27/33 at 0.25 m, same single collision) — the lane stays the one the reward and the
observation measure against. Where the ego starts with part of its footprint beyond the lane edges (DEU_AAH1-2
starts 1.06 m left of its lane centre, 0.17 m over the edge), no candidate could start inside the corridor, so
the planner's corridor bulges out to contain the ego's start and fades back to the lane over 30 m
(``EnvConfig.start_hold_m``, ``start_fade_m``); commonroad's road boundary stays the judge of what is
drivable. Over the goal's stretch of path the corridor is narrowed (tapering in from the stretch's entry over 20 m,
``EnvConfig.goal_taper_m``, or half the stretch) to keep the ego's centre within the goal region's lateral
extent where that is narrower than the lanes (a goal rectangle in one lane of a multi-lane road); before the
entry the corridor is left as it is, so the way around what stands or crosses there stays open. The shaping itself is
``runtime/planning_context.shape_planner_corridor``.

Info (reset and step): scenario, time_step, status (PlanStatus of the cycle; None at reset), phi (6,), j2,
ego_risk, obstacle_risk, min_clearance_m, max_abs_jerk (of the chosen trajectory), n_feasible,
n_collision_free, lambda_ (6,) the weights used, x, y, theta, v, a, s, d (the ego after the step),
target_speed, reward_terms (per-term breakdown, None at reset), goal_reached, collision, off_road, timeout,
late_arrival, no_feasible, reason ("" while running; see termination.py, plus "step_limit").

Reset plans once at the initial state with the default weights, so the first observation already carries
the candidate-cluster statistics of a real plan.
"""

from __future__ import annotations

import hashlib
import math
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.cycle_inputs import CycleInputs, ObservationInputs
from mhhtof.runtime.observation import OBS_BOUND, ObservationConfig
from mhhtof.runtime.planner import Planner, PlanStatus
from mhhtof.runtime.planning_context import PlanningContext
from mhhtof.runtime.weights import WeightSchedule
from mhhtof.runtime.world_model import PERSON_TYPES, Corridor, EgoState
from mhhtof.trainer.env_config import EnvConfig
from mhhtof.trainer.planning_context import context_from_world
from mhhtof.trainer.reward import StepOutcome, compute_reward, time_left_share
from mhhtof.trainer.scenario_adapter import ScenarioError, ScenarioWorld, load_scenario
from mhhtof.trainer.termination import EpisodeChecker

# Trajectory columns of PlanResult.trajectory (runtime/planner.py): [t, x, y, theta, v, a, kappa, yaw_rate].
_T, _X, _Y, _TH, _V, _A, _K, _W = range(8)

SPLITS = ("train", "val", "all")


def scenario_files(scenarios: Path | str | Sequence[Path | str]) -> list[Path]:
    """The XML files of a folder (sorted by name), or the given list (order kept, duplicates dropped).

    Paths are made absolute, so a file named relatively and the loaded world's path compare equal.
    """
    if isinstance(scenarios, (str, Path)):
        root = Path(scenarios).resolve()
        if root.is_dir():
            files = sorted(root.glob("*.xml"))
            if not files:
                raise ValueError(f"scenarios: no *.xml file in folder {root}")
            return files
        return [root]
    files: list[Path] = []
    for item in scenarios:
        path = Path(item).resolve()
        if path.is_dir():
            files.extend(p for p in sorted(path.glob("*.xml")) if p not in files)
        elif path not in files:
            files.append(path)
    if not files:
        raise ValueError("scenarios: the list is empty")
    return files


def split_of(path: Path, val_fraction: float) -> str:
    """``"val"`` or ``"train"``, from a hash of the file name only: stable across machines and folder moves."""
    digest = hashlib.sha256(Path(path).name.encode("utf-8")).digest()
    u = int.from_bytes(digest[:8], "little") / 2.0 ** 64  # uniform in [0, 1)
    return "val" if u < val_fraction else "train"


def select_split(files: Sequence[Path], split: str, val_fraction: float) -> list[Path]:
    """The files of ``split`` ("train", "val" or "all"), deterministic and disjoint between train and val."""
    if split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
    if not (isinstance(val_fraction, (int, float)) and 0.0 <= val_fraction <= 1.0):
        raise ValueError(f"val_fraction must be a number in [0, 1], got {val_fraction!r}")
    if split == "all":
        return list(files)
    return [p for p in files if split_of(p, val_fraction) == split]


class MhhtofEnv(gym.Env):
    """CommonRoad scenarios, the MHHTOF planner, and a policy that adjusts its cost weights (SPEC §9).

    ``scenarios``: a folder of CommonRoad XML files or a list of files; ``split`` picks the train or the
    validation part by a hash of the file name (``val_fraction`` of them are validation), or "all".
    Scenarios that cannot be loaded are skipped with a warning (``load_errors`` lists them); none usable
    raises ValueError. ``config`` is the planner's (default: the profile's), ``env_config`` the
    environment's tuning values (default ``EnvConfig.for_profile(profile)``: corridor shaping, step limit, observation layout,
    reward).
    """

    metadata = {"render_modes": []}

    def __init__(self, scenarios: Path | str | Sequence[Path | str], profile: str = "vehicle",
                 config: PlannerConfig | None = None, env_config: EnvConfig | None = None,
                 split: str = "train", val_fraction: float = 0.2, seed: int | None = None) -> None:
        super().__init__()
        # A given config wins over ``profile`` (its profile is the one simulated).
        self.config = config if config is not None else PlannerConfig.for_profile(profile)
        self.profile = self.config.profile
        if env_config is None:
            env_config = EnvConfig.for_profile(self.profile.name)
        if not isinstance(env_config, EnvConfig):
            raise ValueError(f"env_config must be an EnvConfig, got {type(env_config).__name__}")
        #: The environment's tuning values (trainer/env_config.py); a run folder saves them.
        self.env_config = env_config
        self.reward_config = env_config.reward
        self.max_episode_steps = env_config.max_episode_steps
        self.corridor_margin_m = env_config.corridor_margin_for(self.profile)
        self.obs_config = ObservationConfig.for_planner(self.config, include_weights=not env_config.paper_obs)
        self.observation_space = gym.spaces.Box(-OBS_BOUND, OBS_BOUND, (self.obs_config.obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (6,), np.float32)

        files = select_split(scenario_files(scenarios), split, val_fraction)
        if not files:
            raise ValueError(f"split {split!r} with val_fraction={val_fraction} leaves no scenario")
        self.worlds: list[ScenarioWorld] = []
        self.load_errors: list[tuple[Path, str]] = []
        for path in files:
            try:
                world = load_scenario(path, self.profile.name, self.config)
                if not world.dt_s <= self.config.horizon_s:
                    raise ScenarioError(f"{path.name}: its time step ({world.dt_s} s) is longer than the planner's "
                                        f"horizon ({self.config.horizon_s} s): no plan reaches the next step")
                self.worlds.append(world)
            except ScenarioError as error:
                self.load_errors.append((path, str(error)))
                warnings.warn(f"skipping scenario: {error}", RuntimeWarning, stacklevel=2)
        if not self.worlds:
            raise ValueError("no usable scenario: " + "; ".join(msg for _, msg in self.load_errors))
        self.goal_case = ""
        #: Per scenario index: its planning context and per-cycle inputs (runtime/cycle_inputs.py), built once.
        self._cycles: dict[int, CycleInputs] = {}
        self._cycle: CycleInputs | None = None
        self._checkers: dict[int, EpisodeChecker] = {}

        self.weights = WeightSchedule.from_config(self.config)
        self._lambda_default = self.config.lambda_default_array()
        self._planner: Planner | None = None
        self._result = None
        self._obs = np.zeros(self.obs_config.obs_dim, dtype=np.float32)
        self._initial_seed = seed
        self._seeded = False
        # episode state
        self.world: ScenarioWorld | None = None
        self.checker: EpisodeChecker | None = None
        self.ego: EgoState | None = None
        self.time_step = 0
        self.episode_steps = 0
        self.s_m = 0.0
        self.d_m = 0.0
        self.target_speed_mps = 0.0
        self._done = True
        #: Clearance [m] of the ego to the nearest obstacle footprint at the current step (inf: none).
        self.current_clearance_m = math.inf
        #: Time spent since the last reset [ns]: planning, commonroad checks, and the whole step.
        self.time_ns = {"plan": 0, "check": 0, "step": 0}

    # ----------------------------------------------------------------------------------------------
    @property
    def scenario_names(self) -> list[str]:
        return [w.name for w in self.worlds]

    @property
    def goal_span(self) -> tuple[float, float, float, float] | None:
        """(s_entry, s_exit, d_min, d_max) [m] of the current scenario's goal region on the path, or None."""
        return None if self._cycle is None else self._cycle.context.goal_span

    @property
    def context(self) -> PlanningContext | None:
        """The current scenario's planning context (None before the first reset)."""
        return None if self._cycle is None else self._cycle.context

    def context_for(self, index: int) -> PlanningContext:
        """The planning context of scenario ``index`` (built on first use): what a recording of it stores."""
        return self._cycle_for(index).context

    @property
    def last_result(self):
        """The PlanResult of the latest planning cycle (preallocated; overwritten by the next step)."""
        return self._result

    def _checker_for(self, index: int) -> EpisodeChecker:
        checker = self._checkers.get(index)
        if checker is None:
            world = self.worlds[index]
            checker = EpisodeChecker(
                world.scenario, self.profile, world.goal_reached, world.goal_time_steps,
                exclude_obstacle_ids=[i for i, _ in world.dropped_obstacles],
                no_feasible_cycles=self.reward_config.no_feasible_cycles,
                goal_circles=world.goal.bounding_circles(),
                late_grace_steps=self.env_config.late_grace_steps(world.dt_s))
            self._checkers[index] = checker
        return checker

    def _cycle_for(self, index: int) -> CycleInputs:
        cycle = self._cycles.get(index)
        if cycle is None:
            context = context_from_world(self.worlds[index], self.env_config, self.profile)
            cycle = self._cycles[index] = CycleInputs(context, self.config, self.obs_config)
        return cycle

    def _planner_corridor(self, index: int) -> Corridor:
        """The corridor handed to the planner (module docstring: goal narrowing, start widening, margin)."""
        return self._cycle_for(index).context.planner_corridor

    def _scenario_index(self, options: dict[str, Any] | None) -> int:
        choice = None if options is None else options.get("scenario")
        if choice is None:
            return int(self.np_random.integers(len(self.worlds)))
        if isinstance(choice, (int, np.integer)) and not isinstance(choice, bool):
            if not 0 <= int(choice) < len(self.worlds):
                raise ValueError(f"options['scenario'] index {choice} out of range 0..{len(self.worlds) - 1}")
            return int(choice)
        names = self.scenario_names
        if choice in names:
            return names.index(choice)
        raise ValueError(f"options['scenario'] {choice!r} is not one of the loaded scenarios")

    # ----------------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is None and not self._seeded:
            seed = self._initial_seed
        super().reset(seed=seed)
        self._seeded = True
        index = self._scenario_index(options)
        world = self.worlds[index]
        self.world = world
        self._cycle = self._cycle_for(index)
        context = self._cycle.context
        self.goal_case = ""
        self.checker = self._checker_for(index)
        self.checker.reset()
        if self._planner is None:
            self._planner = Planner(self.config, context.reference_path, context.planner_corridor)
            self._result = self._planner.new_result()
        else:
            self._planner.set_reference(context.reference_path, context.planner_corridor)
        self._planner.reset()
        self.weights.reset()
        self.ego = world.initial_state
        self.time_step = 0
        self.episode_steps = 0
        self._done = False
        self._close_passed = False   # the episode came closer than reward.close_pass_m to a person (reward.py)
        self.time_ns = {"plan": 0, "check": 0, "step": 0}
        self.s_m, self.d_m = self._cycle.locate(self.ego)
        self._plan()  # a first plan with the default weights: the first observation sees a real cluster
        # ... but the first step plans afresh from the measured state: continuing this plan would carry an
        # emergency trajectory (NO_FEASIBLE at the start) into the first executed step.
        self._planner.reset()
        self._build_obs()
        return self._obs.copy(), self._info(status=None, terms=None)

    def step(self, action):
        if self._done or self.world is None:
            raise RuntimeError("step() called before reset() or after the episode ended")
        t_start = time.perf_counter_ns()
        world = self.world
        weights = self.weights.update(np.asarray(action, dtype=np.float64))
        status = self._plan()
        s_old = self.s_m
        self.ego = self._advance(status)
        self.time_step += 1
        self.episode_steps += 1
        ego = self.ego
        self.s_m, self.d_m = self._cycle.locate(ego)
        t0 = time.perf_counter_ns()
        outcome = self.checker.check(ego.x_m, ego.y_m, ego.theta_rad, ego.v_mps, self.time_step,
                                     plan_feasible=status >= 0)
        self.time_ns["check"] += time.perf_counter_ns() - t0
        terminated, truncated = outcome.terminated, outcome.truncated
        if not terminated and not truncated and self.max_episode_steps is not None \
                and self.episode_steps >= self.max_episode_steps:
            truncated = True

        result = self._result
        goal_start, goal_end = world.goal_time_steps
        progress = self.s_m - s_old
        if world.goal_s_m is not None:  # no reward for running past the goal centre
            progress = min(self.s_m, world.goal_s_m) - min(s_old, world.goal_s_m)
        obs_inputs = self._cycle.observation_inputs(ego, self.time_step, s_m=self.s_m, d_m=self.d_m)
        d_left, d_right = obs_inputs.lane_left_m, obs_inputs.lane_right_m  # the lane corridor's edges
        cost_ego, cost_min = self._cost_gap()
        person_clearance, first_close = math.inf, False
        if self.reward_config.close_pass_m > 0.0:
            person_clearance = self.clearance_to_m(PERSON_TYPES)
            if person_clearance < self.reward_config.close_pass_m and not self._close_passed:
                self._close_passed = first_close = True
        step_outcome = StepOutcome(
            goal_reached=outcome.goal_reached, collision=outcome.collision, off_road=outcome.off_road,
            timeout=outcome.timeout, late_arrival=outcome.late_arrival,
            no_feasible_limit=outcome.no_feasible_limit,
            time_left_share=time_left_share(self.time_step, goal_start, goal_end),
            lateral_offset_m=self.d_m, half_corridor_width_m=d_left if self.d_m >= 0 else -d_right,
            speed_mps=ego.v_mps, target_speed_mps=self.target_speed_mps,
            speed_limit_mps=self._cycle.context.speed_limit_at(self.s_m),  # a MAX_SPEED sign's, else comfort
            progress_m=progress, cost_ego=cost_ego, cost_min=cost_min, ego_risk=float(result.ego_risk),
            obstacle_risk=float(result.obstacle_risk), person_clearance_m=person_clearance,
            first_close_pass=first_close)
        reward, terms = compute_reward(self.reward_config, step_outcome)
        self._build_obs(obs_inputs)
        self._done = terminated or truncated
        info = self._info(status=status, terms=terms)
        info.update(reason=outcome.reason if (outcome.terminated or outcome.truncated)
                    else ("step_limit" if truncated else ""),
                    goal_reached=outcome.goal_reached, collision=outcome.collision, off_road=outcome.off_road,
                    timeout=outcome.timeout, late_arrival=outcome.late_arrival,
                    no_feasible=outcome.no_feasible_limit, lambda_=weights.copy())
        self.time_ns["step"] += time.perf_counter_ns() - t_start
        return self._obs.copy(), float(reward), bool(terminated), bool(truncated), info

    # ----------------------------------------------------------------------------------------------
    def _plan(self) -> int:
        """Plan one cycle at the current state with the current weights (inputs: ``CycleInputs.planner_inputs``)."""
        inputs = self._cycle.planner_inputs(self.ego, self.time_step, s_m=self.s_m)
        self.target_speed_mps = inputs.v_desired_mps
        self.goal_case = inputs.goal_case
        t0 = time.perf_counter_ns()
        status = self._planner.plan(self.ego, inputs.obstacles, self.weights.weights, self._result,
                                    t_s=inputs.t_s, v_desired_mps=inputs.v_desired_mps, stop_s_m=inputs.stop_s_m,
                                    v_limit_mps=inputs.v_limit_mps)
        self.time_ns["plan"] += time.perf_counter_ns() - t0
        return int(status)

    def _advance(self, status: int) -> EgoState:
        """The ego one scenario step later on the chosen trajectory (or braking straight on when the planner
        gave nothing to follow)."""
        dt = self.world.dt_s
        traj = self._result.trajectory
        if status >= PlanStatus.NO_FEASIBLE and np.isfinite(traj[:2]).all():
            pos = dt / self.config.dt_s  # fractional row of the trajectory one scenario step ahead
            i = min(int(pos + 1e-9), traj.shape[0] - 2)  # 0.3 / 0.1 is 2.9999999999999996
            w = min(max(pos - i, 0.0), 1.0)
            a, b = traj[i].tolist(), traj[i + 1].tolist()  # the two rows as Python floats (same arithmetic)
            u = 1.0 - w
            # heading along the shorter arc: a blend of +pi and -pi would point the other way
            dtheta = math.remainder(b[_TH] - a[_TH], 2.0 * math.pi)
            theta = math.remainder(a[_TH] + w * dtheta, 2.0 * math.pi)
            return EgoState(u * a[_X] + w * b[_X], u * a[_Y] + w * b[_Y], theta, max(u * a[_V] + w * b[_V], 0.0),
                            u * a[_A] + w * b[_A], u * a[_W] + w * b[_W])
        ego = self.ego
        a = -self.profile.a_max_mps2
        v_new = max(ego.v_mps + a * dt, 0.0)
        dist = 0.5 * (ego.v_mps + v_new) * dt
        return EgoState(ego.x_m + dist * math.cos(ego.theta_rad), ego.y_m + dist * math.sin(ego.theta_rad),
                        ego.theta_rad, v_new, a if ego.v_mps > 0 else 0.0, 0.0)

    def clearance_to_m(self, types) -> float:
        """Clearance [m] of the ego now to the nearest present obstacle of one of ``types`` (ObstacleType
        values; inf if none): what evaluation reports as the distance to people, and what the reward's
        close-pass terms use (``RewardConfig.close_pass_m``). Not an input of the observation."""
        return self._cycle.clearance_to_types_m(self.ego, self.time_step, types)

    def _cost_gap(self) -> tuple[float, float]:
        """(C_ego, C_min) for the reward's cost term.

        C_ego is the chosen trajectory's stage-2 cost under the DEFAULT weights, lambda_0 . phi: measured with
        the current weights the policy could shrink it by shrinking lambda, and the chosen trajectory is the
        argmin of the current J2 anyway (so "J2 - min J2" would always be 0). C_min = 0, the floor of a sum
        of non-negative normalised terms: the planner does not report the cluster's best lambda_0 . phi
        (that would give the paper's C_min exactly).
        """
        phi = self._result.phi
        c_ego = float(np.dot(self._lambda_default, phi))
        if not math.isfinite(c_ego):
            return 0.0, 0.0
        return c_ego, 0.0

    def _build_obs(self, inputs: ObservationInputs | None = None) -> None:
        """The observation of the current state (``CycleInputs``: the same code as the runtime loop's);
        ``inputs``: its ``observation_inputs`` when already computed."""
        if inputs is None:
            inputs = self._cycle.observation_inputs(self.ego, self.time_step, s_m=self.s_m, d_m=self.d_m)
        self.current_clearance_m = inputs.obstacle_clearance_m
        self._cycle.fill_observation(self._obs, self.ego, inputs, self._result, self.weights.weights)

    def _info(self, status: int | None, terms: dict[str, float] | None) -> dict[str, Any]:
        result = self._result
        ego = self.ego
        return {
            "scenario": self.world.name, "time_step": self.time_step, "status": status,
            "phi": result.phi.copy(), "j2": float(result.j2), "ego_risk": float(result.ego_risk),
            "obstacle_risk": float(result.obstacle_risk), "min_clearance_m": float(result.min_clearance_m),
            "max_abs_jerk": float(result.max_abs_jerk), "n_feasible": int(result.n_feasible),
            "n_collision_free": int(result.n_collision_free), "lambda_": self.weights.weights.copy(),
            "x": ego.x_m, "y": ego.y_m, "theta": ego.theta_rad, "v": ego.v_mps, "a": ego.a_mps2, "s": self.s_m, "d": self.d_m,
            "target_speed": self.target_speed_mps, "reward_terms": terms, "goal_reached": False,
            "collision": False, "off_road": False, "timeout": False, "late_arrival": False, "no_feasible": False,
            "reason": "",
        }


__all__ = ["MhhtofEnv", "EnvConfig", "scenario_files", "split_of", "select_split", "SPLITS"]
