"""Gymnasium environment: the policy tunes the planner's six stage-2 weights on CommonRoad scenarios (SPEC §9).

One step is one planning cycle:

1. lambda update from the action (``runtime/weights.py``);
2. plan with the obstacles predicted from the current scenario step (``ScenarioWorld.obstacles_at``) and the
   target speed (see below);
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
are resampled to the planner's dt (``ScenarioWorld.obstacles_at``), the ego is moved by the scenario's dt along
the chosen trajectory, and the checks and the observation use the scenario step. A scenario step longer than
the planner's horizon leaves nothing to follow and is refused at load time.

Target speed (the env's goal handling). Most position goals here are time windows at the scenario's end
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
drivable. Over the goal's stretch of path the corridor is narrowed (tapering in over 20 m,
``EnvConfig.goal_taper_m``) to keep the ego's centre within the goal region's lateral extent where that is
narrower than the lanes (a goal rectangle in one lane of a multi-lane road).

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
from mhhtof.runtime.goal_approach import GoalApproach, GoalWindow
from mhhtof.runtime.observation import (OBS_BOUND, ObservationConfig, build_observation,
                                        nearest_obstacle_clearance, planner_features)
from mhhtof.runtime.planner import Planner, PlanStatus
from mhhtof.runtime.weights import WeightSchedule
from mhhtof.runtime.world_model import Corridor, EgoState
from mhhtof.trainer.env_config import EnvConfig
from mhhtof.trainer.recording_writer import recording_from_world
from mhhtof.trainer.reward import StepOutcome, compute_reward, time_left_share
from mhhtof.trainer.scenario_adapter import ScenarioError, ScenarioWorld, load_scenario
from mhhtof.trainer.termination import EpisodeChecker, goal_bounding_circles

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
    environment's tuning values (default ``EnvConfig()``: corridor shaping, step limit, observation layout,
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
            env_config = EnvConfig()
        if not isinstance(env_config, EnvConfig):
            raise ValueError(f"env_config must be an EnvConfig, got {type(env_config).__name__}")
        #: The environment's tuning values (trainer/env_config.py); a run folder saves them.
        self.env_config = env_config
        self.reward_config = env_config.reward
        self.max_episode_steps = env_config.max_episode_steps
        self.corridor_margin_m = env_config.corridor_margin_for(self.profile)
        self._corridors: dict[int, Corridor] = {}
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
        self._goal_velocities = [_goal_velocity(w) for w in self.worlds]
        self._goal_spans = [_goal_span(w) for w in self.worlds]
        self._goal_span: tuple[float, float] | None = None
        self._goal_v: tuple[float, float] | None = None
        self._stop_s: float | None = None
        self._v_limit: float | None = None
        self._goal_window: GoalWindow | None = None
        self.goal_case = ""
        #: The goal approach (runtime/goal_approach.py): target speed and stop point per cycle.
        prof = self.profile
        self._approach = GoalApproach(v_max_mps=prof.v_max_mps, v_cruise_mps=prof.v_desired_mps,
                                      a_max_mps2=prof.a_max_mps2,
                                      a_lat_mps2=self.config.curve_speed_share * prof.a_lat_max_mps2,
                                      length_m=prof.length_m)
        self._checkers: dict[int, EpisodeChecker] = {}
        self._recordings: dict = {}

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
        return self._goal_span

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
                goal_circles=goal_bounding_circles(world.planning_problem),
                late_grace_steps=self.env_config.late_grace_steps(world.dt_s))
            self._checkers[index] = checker
        return checker

    def _recording_for(self, index: int):
        recording = self._recordings.get(index)
        if recording is None:
            recording = self._recordings[index] = recording_from_world(self.worlds[index])
        return recording

    def _planner_corridor(self, index: int) -> Corridor:
        """The corridor handed to the planner (module docstring: goal narrowing, start widening, margin)."""
        corridor = self._corridors.get(index)
        if corridor is None:
            world = self.worlds[index]
            ref = world.reference_path
            left = np.array(world.corridor.d_left_m, dtype=np.float64)
            right = np.array(world.corridor.d_right_m, dtype=np.float64)
            margin_m = self.corridor_margin_m
            env_cfg = self.env_config
            # Goal narrowing: over the goal's stretch of path (tapering in over goal_taper_m before it) the
            # corridor keeps the ego's centre inside the goal region's lateral extent, where that is narrower
            # than the lane (a goal rectangle in one lane of a multi-lane road, USA_Lanker-1_3).
            span = self._goal_spans[index]
            if span is not None:
                entry, exit_, g_lo, g_hi = span
                reach_goal = self.profile.half_width_m + margin_m
                weight = np.clip(1.0 - (entry - ref.s) / env_cfg.goal_taper_m, 0.0, 1.0)
                weight[ref.s > exit_] = 0.0
                new_left = np.minimum(left, g_hi + reach_goal)
                new_right = np.maximum(right, g_lo - reach_goal)
                ok = new_left - new_right >= self.profile.width_m + 2.0 * margin_m + 0.1
                weight[~ok] = 0.0
                left = (1.0 - weight) * left + weight * new_left
                right = (1.0 - weight) * right + weight * new_right
            # Start widening: an ego that starts across a lane edge must still have candidates that start
            # where it is; the corridor bulges out around the start and fades back over start_fade_m.
            ego = world.initial_state
            s0, d0 = ref.project(ego.x_m, ego.y_m)
            reach = self.profile.half_width_m + margin_m + 0.05
            fade = np.clip(1.0 - (ref.s - (s0 + env_cfg.start_hold_m)) / env_cfg.start_fade_m, 0.0, 1.0)
            fade[ref.s < s0 - env_cfg.start_hold_m] = 0.0
            left0, right0 = np.interp(s0, ref.s, left), np.interp(s0, ref.s, right)
            if d0 + reach > left0:  # only a side the ego's start actually sticks out of
                left = np.maximum(left, (1.0 - fade) * left + fade * (d0 + reach))
            if d0 - reach < right0:
                right = np.minimum(right, (1.0 - fade) * right + fade * (d0 - reach))
            # Margin, keeping at least the ego's width plus 0.1 m where the lane is narrow.
            room = np.maximum(0.5 * ((left - right) - (self.profile.width_m + 0.1)), 0.0)  # spare per side
            margin = np.minimum(margin_m, room)
            corridor = Corridor(ref, left - margin, right + margin)
            self._corridors[index] = corridor
        return corridor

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
        self._goal_v = self._goal_velocities[index]
        self._goal_span = self._goal_spans[index]
        self._goal_window = _goal_window(world, self._goal_span, self._goal_v)
        self._stop_s = None          # set each cycle by the goal approach (_target_speed)
        self.goal_case = ""
        self.checker = self._checker_for(index)
        self._recording = self._recording_for(index)
        self.checker.reset()
        corridor = self._planner_corridor(index)
        if self._planner is None:
            self._planner = Planner(self.config, world.reference_path, corridor)
            self._result = self._planner.new_result()
        else:
            self._planner.set_reference(world.reference_path, corridor)
        self._planner.reset()
        self.weights.reset()
        self.ego = world.initial_state
        self.time_step = 0
        self.episode_steps = 0
        self._done = False
        self.time_ns = {"plan": 0, "check": 0, "step": 0}
        self.s_m, self.d_m = world.reference_path.project(self.ego.x_m, self.ego.y_m)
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
        self.s_m, self.d_m = world.reference_path.project(ego.x_m, ego.y_m)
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
        d_left, d_right = world.corridor.bounds_at(self.s_m)
        cost_ego, cost_min = self._cost_gap()
        step_outcome = StepOutcome(
            goal_reached=outcome.goal_reached, collision=outcome.collision, off_road=outcome.off_road,
            timeout=outcome.timeout, late_arrival=outcome.late_arrival,
            no_feasible_limit=outcome.no_feasible_limit,
            time_left_share=time_left_share(self.time_step, goal_start, goal_end),
            lateral_offset_m=self.d_m, half_corridor_width_m=d_left if self.d_m >= 0 else -d_right,
            speed_mps=ego.v_mps, target_speed_mps=self.target_speed_mps,
            speed_limit_mps=world.speed_limit_at(self.s_m),  # a MAX_SPEED sign's, else the comfort speed
            progress_m=progress, cost_ego=cost_ego, cost_min=cost_min, ego_risk=float(result.ego_risk),
            obstacle_risk=float(result.obstacle_risk))
        reward, terms = compute_reward(self.reward_config, step_outcome)
        self._build_obs()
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
    def _target_speed(self) -> float:
        """The speed handed to the planner; also sets the stop position (module docstring: target speed)."""
        world = self.world
        ref = world.reference_path
        ego = self.ego
        v_default = world.v_desired_mps
        if self._goal_v is not None:
            v_default = min(v_default, max(self._goal_v[1], 0.0))
        v, stop, self.goal_case = self._approach.command(self._goal_window, ref.s, ref.kappa, self.s_m, ego.v_mps,
                                                         self.time_step * world.dt_s, v_default)
        self._stop_s = stop
        self._v_limit = self._approach.speed_limit(self._goal_window, self.s_m)
        return v

    def _plan(self) -> int:
        world = self.world
        cfg = self.config
        obstacles = world.obstacles_at(self.time_step, cfg.n_steps, cfg.dt_s, sigma0_m=cfg.sigma0_m,
                                       sigma_rate_lon_mps=cfg.sigma_rate_lon_mps,
                                       sigma_rate_lat_mps=cfg.sigma_rate_lat_mps)
        self.target_speed_mps = self._target_speed()
        t0 = time.perf_counter_ns()
        status = self._planner.plan(self.ego, obstacles, self.weights.weights, self._result,
                                    t_s=self.time_step * world.dt_s, v_desired_mps=self.target_speed_mps,
                                    stop_s_m=self._stop_s, v_limit_mps=self._v_limit)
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
            row = (1.0 - w) * traj[i] + w * traj[i + 1]
            # heading along the shorter arc: a blend of +pi and -pi would point the other way
            dtheta = math.remainder(float(traj[i + 1, _TH] - traj[i, _TH]), 2.0 * math.pi)
            theta = math.remainder(float(traj[i, _TH]) + w * dtheta, 2.0 * math.pi)
            return EgoState(float(row[_X]), float(row[_Y]), theta, max(float(row[_V]), 0.0),
                            float(row[_A]), float(row[_W]))
        ego = self.ego
        a = -self.profile.a_max_mps2
        v_new = max(ego.v_mps + a * dt, 0.0)
        dist = 0.5 * (ego.v_mps + v_new) * dt
        return EgoState(ego.x_m + dist * math.cos(ego.theta_rad), ego.y_m + dist * math.sin(ego.theta_rad),
                        ego.theta_rad, v_new, a if ego.v_mps > 0 else 0.0, 0.0)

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

    def _build_obs(self) -> None:
        world = self.world
        ego = self.ego
        ref = world.reference_path
        prof = self.profile
        s, d = self.s_m, self.d_m
        heading_ref = float(np.interp(s, ref.s, ref.theta))
        d_left, d_right = world.corridor.bounds_at(s)
        # Past the obstacle data only the static obstacles remain (they hold their state at every index).
        k = min(self.time_step, world.n_total_steps - 1)
        present = world.obstacle_valid[:, k] if self.time_step < world.n_total_steps else world.obstacle_static
        clearance = nearest_obstacle_clearance(
            ego.x_m, ego.y_m, ego.theta_rad, np.asarray(prof.circle_offsets_m), prof.circle_radius_m,
            world.obstacle_states[:, k], 0.5 * world.obstacle_length_m, 0.5 * world.obstacle_width_m, present)
        self.current_clearance_m = clearance
        goal_distance = (world.goal_s_m - s) if (world.has_position_goal and world.goal_s_m is not None) else 0.0
        build_observation(
            self.obs_config, self._obs, v_mps=ego.v_mps, a_mps2=ego.a_mps2, yaw_rate_radps=ego.yaw_rate_radps,
            heading_error_rad=ego.theta_rad - heading_ref, goal_distance_m=goal_distance,
            time_remaining_s=(world.goal_time_steps[1] - self.time_step) * world.dt_s,
            goal_flag=self._goal_flag(ego),
            clearance_left_m=d_left - d - prof.half_width_m, clearance_right_m=d - d_right - prof.half_width_m,
            obstacle_clearance_m=clearance, weights=self.weights.weights, **planner_features(self._result))

    def _goal_flag(self, ego: EgoState) -> bool:
        """Every goal condition but the time holds: the runtime's numpy goal check (``Recording``), the one the
        runtime loop builds its observation with, behind the checker's bounding-circle prefilter."""
        circles = self.checker.goal_circles
        if circles is not None and not any((ego.x_m - cx) ** 2 + (ego.y_m - cy) ** 2 <= r * r
                                           for cx, cy, r in circles):
            return False
        return bool(self._recording.goal_reached(ego.x_m, ego.y_m, ego.theta_rad, ego.v_mps,
                                                 self.world.goal_time_steps[1]))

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


def _goal_span(world: ScenarioWorld) -> tuple[float, float, float, float] | None:
    """(s_entry, s_exit, d_min, d_max) [m]: the stretch of the reference path the goal region covers and its
    lateral extent (its shapes' vertices within 10 m of the path, projected), or None without a position goal."""
    from commonroad.geometry.shape import Circle

    if not world.has_position_goal:
        return None
    ref = world.reference_path
    points = []
    for state in world.planning_problem.goal.state_list:
        shape = getattr(state, "position", None)
        for part in (getattr(shape, "shapes", None) or ([shape] if shape is not None else [])):
            if isinstance(part, Circle):  # its shapely_object has half the radius (commonroad-io 2024.3)
                phi = np.linspace(0.0, 2.0 * math.pi, 32, endpoint=False)
                points.append(np.asarray(part.center) + part.radius * np.column_stack((np.cos(phi), np.sin(phi))))
                continue
            points.append(np.asarray(part.shapely_object.exterior.coords, dtype=np.float64))
    if not points:
        return None
    xy = np.vstack(points)
    s, d = ref.project(xy[:, 0], xy[:, 1])
    near = np.abs(d) < 10.0
    if near.any():
        s, d = s[near], d[near]
    lo, hi = float(s.min()), float(s.max())
    if world.goal_s_m is not None and not lo <= world.goal_s_m <= hi:
        lo, hi = min(lo, world.goal_s_m), max(hi, world.goal_s_m)
    return lo, hi, float(d.min()), float(d.max())


def _goal_window(world: ScenarioWorld, span: tuple[float, float, float, float] | None,
                 velocity: tuple[float, float] | None) -> GoalWindow | None:
    """The goal as the approach sees it (runtime/goal_approach.py), None without a position goal."""
    if not world.has_position_goal or span is None:
        return None
    entry, exit_ = span[0], span[1]
    centre = world.goal_s_m if world.goal_s_m is not None else 0.5 * (entry + exit_)
    t0, t1 = (step * world.dt_s for step in world.goal_time_steps)
    return GoalWindow(entry_m=entry, exit_m=exit_, centre_m=centre, t_start_s=t0, t_end_s=t1,
                      v_lo_mps=None if velocity is None else velocity[0],
                      v_hi_mps=None if velocity is None else velocity[1])


def _goal_velocity(world: ScenarioWorld) -> tuple[float, float] | None:
    """(lo, hi) of the goal's velocity interval [m/s], or None."""
    for state in world.planning_problem.goal.state_list:
        v = getattr(state, "velocity", None)
        if v is not None:
            return float(getattr(v, "start", v)), float(getattr(v, "end", v))
    return None


__all__ = ["MhhtofEnv", "EnvConfig", "scenario_files", "split_of", "select_split", "SPLITS"]
