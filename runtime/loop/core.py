"""The fixed-rate real-time loop (SPEC §14): read state -> observation -> policy -> lambda update -> plan (within
its budget) -> guidance mapping -> one frame to the link -> telemetry, every period, against absolute deadlines.

    loop = RuntimeLoop(PlannerConfig.for_profile("pedestrian"), link=link, policy=OnnxPolicy(path))
    summary = loop.run(source)          # source: a SnapshotSource (snapshot.py), e.g. ReplaySource(recording)

Timing. Cycle k is released at t0 + k x period (absolute, ``perf_counter_ns``; the loop sleeps with
``clock.sleep_until_ns``, so nothing drifts) and its deadline is the release + ``LoopConfig.deadline_ms`` (default:
the next release). The planner gets ``LoopConfig.budget_ms``, or less when less is left before the deadline (the
planner is anytime: its budget bounds the whole call). Every stage reads the clock at its end, and the stage times
go into the telemetry row. When the loop wakes up whole periods late (the machine stalled), every release it
slept through counts as a deadline miss and the cycle runs for the newest one: releases stay on the grid, there is
no burst of catch-up cycles. ``LoopConfig.fast`` releases each cycle when the previous one ends (benchmarks).

While :meth:`RuntimeLoop.run` runs, garbage collection is frozen (``gc.freeze`` after a full collection, then
``gc.disable``): the cycle creates no reference cycles, so reference counting frees everything it makes, and no
collection pause can land in a cycle. Between cycles, while at least ``LoopConfig.idle_margin_ms`` is left before
the next release, the loop drains the telemetry ring to its sinks and calls the ``on_idle`` callback.

Faults and their answers: ``faults.py``. The cycle itself never raises for a bad input: a malformed snapshot, an
impossible state, a policy that raises, a planner error status, a late plan or a failing link are each detected,
counted in :attr:`RuntimeLoop.counters` and answered (the only ``try`` blocks of the cycle guard the calls into
code the loop does not own: the snapshot source, the policy and the link; Python's try costs nothing unless it
raises).

Allocation. The loop's own state (weights, observation, plan result, guidance scratch, telemetry ring) is
preallocated; per cycle it creates only small Python objects (the GUIDANCE NamedTuple and its encoded frame, the
link's queue entry) that reference counting frees at once. What a snapshot source allocates is its own affair
(``ReplaySource`` samples the recording's tracks into fresh arrays each cycle, as a perception stack would produce
new predictions).
"""

from __future__ import annotations

import gc
import math
import time
from dataclasses import dataclass, fields
from typing import Callable, Protocol

import numpy as np

from mhhtof.firmware_io.messages_generated import Guidance, SpeedCue
from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.guidance import GuidanceConfig, GuidanceMapper, guidance_message
from mhhtof.runtime.loop.clock import sleep_until_ns
from mhhtof.runtime.loop.config import LoopConfig
from mhhtof.runtime.loop.faults import FAULT_COUNTERS, Answer, Fault
from mhhtof.runtime.loop.snapshot import SnapshotSource, WorldSnapshot, ego_fault, snapshot_fault
from mhhtof.runtime.loop.telemetry import (COL, LINK_STATE_CODES, STAGE_COL0, STAGES, StageStats, TelemetryRing)
from mhhtof.runtime.cycle_inputs import ObservationInputs
from mhhtof.runtime.observation import (ObservationConfig, build_observation, nearest_obstacle_clearance,
                                        planner_features)
from mhhtof.runtime.planner import Planner, PlanResult, PlanStatus
from mhhtof.runtime.weights import WeightSchedule

_EMERGENCY = (int(PlanStatus.EMERGENCY_BRAKE), int(PlanStatus.EMERGENCY_EVASIVE), int(PlanStatus.LEAST_HARM))
_NO_FEASIBLE = int(PlanStatus.NO_FEASIBLE)
_STOP = int(SpeedCue.STOP)
#: weights_source column values
WEIGHTS_POLICY, WEIGHTS_FIXED, WEIGHTS_FALLBACK = 0, 1, 2


class Policy(Protocol):
    """What the loop needs of a weight policy (``runtime.onnx_policy.OnnxPolicy`` is one)."""

    obs_dim: int

    def reset(self) -> None: ...

    def act(self, obs: np.ndarray) -> np.ndarray: ...


class GuidanceLink(Protocol):
    """What the loop needs of the serial link (``firmware_io.link.Link`` is one)."""

    def send_guidance(self, msg: Guidance) -> bool: ...

    @property
    def state(self) -> object: ...


@dataclass
class LoopCounters:
    """Counts since :meth:`RuntimeLoop.begin` (faults.py names what each fault means)."""

    cycles: int = 0
    deadline_misses: int = 0
    """Cycles whose plan ended after the deadline plus releases slept through."""
    skipped_releases: int = 0
    """Releases the loop slept through (part of deadline_misses)."""
    bad_states: int = 0
    policy_errors: int = 0
    no_feasible: int = 0
    plan_errors: int = 0
    emergencies: int = 0
    link_down_cycles: int = 0
    send_errors: int = 0
    holds: int = 0
    """Cycles answered with the last cue again."""
    stops: int = 0
    """Cycles answered with a fault STOP (not a STOP the plan asked for)."""
    fallbacks: int = 0
    """Cycles with a fault answer: HOLD, a fault STOP, an emergency STOP, or the fixed weights after a policy
    error."""
    cues_sent: int = 0
    """GUIDANCE commands handed to the link (made, without a link)."""
    link_dropped: int = 0
    """Commands with which the link displaced an older queued one (it was not writing)."""

    def as_dict(self) -> dict[str, int]:
        return {f.name: int(getattr(self, f.name)) for f in fields(self)}


class RuntimeLoop:
    """The device's loop (module docstring). One per run; ``run`` may be called again after ``begin``."""

    def __init__(self, planner_config: PlannerConfig, link: GuidanceLink | None = None, policy: Policy | None = None,
                 config: LoopConfig | None = None, guidance: GuidanceConfig | None = None,
                 sinks: tuple[Callable[[np.ndarray], None], ...] = (),
                 on_idle: Callable[["RuntimeLoop"], None] | None = None, warm_kernels: bool = True) -> None:
        """``link`` None: the commands are made and counted but go nowhere (benchmarks of the loop alone).
        ``policy`` None: the fixed weights lambda_0 every cycle. ``sinks`` receive every telemetry row between
        cycles (``telemetry.py``); ``on_idle(loop)`` runs in the gaps between cycles (a status line).
        ``warm_kernels``: compile (or load from the cache) every planner kernel before the first cycle
        (``runtime.warmup``), so that no code path compiles inside a deadline."""
        if not isinstance(planner_config, PlannerConfig):
            raise ValueError(f"planner_config must be a PlannerConfig, got {type(planner_config).__name__}")
        self.config = config or LoopConfig()
        if not isinstance(self.config, LoopConfig):
            raise ValueError(f"config must be a LoopConfig, got {type(self.config).__name__}")
        # the budget in the planner's own config: its anytime rows are allocated when it is built, not in a cycle
        self.planner_config = planner_config.with_overrides(budget_ms=self.config.budget_ms)
        profile = self.planner_config.profile
        self.guidance_config = guidance or GuidanceConfig.for_profile(
            profile.name if profile.name in ("pedestrian", "vehicle") else "pedestrian")
        self.link = link
        self.policy = policy
        obs_dim = None if policy is None else int(policy.obs_dim)
        paper_dim = ObservationConfig.for_planner(self.planner_config, include_weights=False).obs_dim
        self.obs_config = ObservationConfig.for_planner(self.planner_config,
                                                        include_weights=obs_dim != paper_dim)
        if obs_dim is not None and obs_dim != self.obs_config.obs_dim:
            raise ValueError(f"the policy takes {obs_dim} observation features; this runtime builds "
                             f"{paper_dim} or {paper_dim + 6}")
        self.weights = WeightSchedule.from_config(self.planner_config)
        self._fixed = self.planner_config.lambda_default_array()
        self._obs = np.zeros(self.obs_config.obs_dim, dtype=np.float32)
        self._circles = np.asarray(profile.circle_offsets_m, dtype=np.float64)
        self._radius = float(profile.circle_radius_m)
        self._half_width = float(profile.half_width_m)
        self.mapper = GuidanceMapper(self.guidance_config, profile.circle_offsets_m, profile.circle_radius_m)
        self.ring = TelemetryRing(self.config.telemetry_capacity)
        self.stats = StageStats()
        self._user_sinks = tuple(sinks)
        self.sinks: list[Callable[[np.ndarray], None]] = [self.stats, *sinks]
        self.on_idle = on_idle
        self.counters = LoopCounters()
        self.planner: Planner | None = None
        self.result: PlanResult | None = None
        self.warm_kernels = warm_kernels
        self.warmup_s = 0.0
        self._ts = np.zeros(len(STAGES) + 1, dtype=np.int64)
        self._ref = None
        self._corridor = None
        self._last_ego = None
        self._last_t_s = math.nan
        self._has_result = False
        self._command_counter = 0
        self._t0_ns = time.perf_counter_ns()
        self._cue_ns = 0
        self._cue_wall_ns = self._t0_ns
        self._dt_s = float(self.planner_config.dt_s)
        self._n_steps = int(self.planner_config.n_steps)
        self._v_max = float(profile.v_max_mps)
        self._a_phys = float(profile.a_max_phys_mps2)
        self._w_phys = float(profile.yaw_rate_max_phys_radps)
        self.last_fault_reason = ""
        """Why the last bad-state cycle had no usable state."""
        self.last_status: int | None = None
        self.last_answer = Answer.STOP
        self.first_cue_ns: int | None = None
        """perf_counter_ns when the first command was handed to the link (start-to-first-cue)."""
        self.start_ns: int | None = None
        """perf_counter_ns when :meth:`run` began (before the kernels were warmed)."""
        self.wall_s = 0.0

    # ------------------------------------------------------------------------------------------ set-up
    def prepare(self, snapshot: WorldSnapshot) -> None:
        """Build the planner on the snapshot's path and corridor, warm the kernels (``warm_kernels``) and run
        the policy once (onnxruntime allocates its arenas on the first run), then :meth:`begin` on the snapshot,
        so the first real cycle runs warm. Raises ValueError for a snapshot that cannot start a run."""
        why = snapshot_fault(snapshot, self._n_steps, self._dt_s)
        if why:
            raise ValueError(f"the first snapshot is unusable: {why}")
        if self.warm_kernels and self.planner_config.profile.name in ("vehicle", "pedestrian"):
            from mhhtof.runtime.warmup import warmup
            # the loop always plans under a budget: the anytime paths (and the refinement only when it is on)
            self.warmup_s = warmup((self.planner_config.profile.name,),
                                   anytime_only=self.planner_config.refine_steps == 0)
        self._switch_reference(snapshot)
        obs = snapshot.obstacles           # the guidance's time-to-collision kernel: load it now, not in a cycle
        self.mapper.propose(self.result.trajectory, snapshot.ego.theta_rad, 0.0, False, obs.states, obs.geom[:, 0],
                            obs.geom[:, 1], obs.valid, obs.dt_s)
        if self.policy is not None:
            self._has_result = False
            self._observe(snapshot)
            self.policy.reset()
            self.policy.act(self._obs)
        self.begin(snapshot)

    def begin(self, snapshot: WorldSnapshot | None = None) -> None:
        """A new run: counters, stage statistics, weights, policy state, guidance dwell and the planner's
        continuity restart (undrained telemetry rows of an earlier run are dropped). With a (usable) first
        ``snapshot``, as the training environment's reset does: one plan there with the default weights, whose
        candidate statistics the first observation carries, then the planner forgets it (the first cycle plans
        afresh from the measured state)."""
        self.counters = LoopCounters()
        self.stats = StageStats()
        self.sinks = [self.stats, *self._user_sinks]
        self.ring.tail = self.ring.head
        self.weights.reset()
        if self.policy is not None:
            self.policy.reset()
        self.mapper.reset()
        self._has_result = False
        if self.planner is not None:
            if snapshot is not None and not snapshot_fault(snapshot, self._n_steps, self._dt_s) and \
                    not ego_fault(snapshot.ego, None, 0.0, self._v_max, self._a_phys, self._w_phys,
                                  self.config.max_speed_factor, self.config.max_accel_factor,
                                  self.config.max_jump_speed_factor):
                if snapshot.reference_path is not self._ref or snapshot.corridor is not self._corridor:
                    self._switch_reference(snapshot)
                self.planner.reset()
                self.planner.plan(snapshot.ego, snapshot.obstacles, self.weights.weights, self.result,
                                  t_s=snapshot.t_s, v_desired_mps=snapshot.v_desired_mps,
                                  stop_s_m=snapshot.stop_s_m, v_limit_mps=snapshot.v_limit_mps)
                self._has_result = True
            self.planner.reset()
        self._last_ego = None
        self._last_t_s = math.nan
        self.first_cue_ns = None

    def _switch_reference(self, snap: WorldSnapshot) -> None:
        if self.planner is None:
            self.planner = Planner(self.planner_config, snap.reference_path, snap.corridor)
            self.result = self.planner.new_result()
        else:
            self.planner.set_reference(snap.reference_path, snap.corridor)
        self._ref = snap.reference_path
        self._corridor = snap.corridor

    # ------------------------------------------------------------------------------------------ one cycle
    def cycle(self, snapshot: WorldSnapshot | None, release_ns: int | None = None,
              deadline_ns: int | None = None) -> Answer:
        """Run one cycle on ``snapshot`` now (the entry point for a caller with its own scheduler). The release
        defaults to now and the deadline to the release + LoopConfig.deadline_ms. Returns the answer sent."""
        return self._cycle(None, snapshot, 0, math.nan, release_ns, deadline_ns)

    def _cycle(self, source: SnapshotSource | None, snapshot: WorldSnapshot | None, k: int, t_loop_s: float,
               release_ns: int | None, deadline_ns: int | None) -> Answer:
        """One cycle. t_loop_s: the cycle's time [s] (run: k x period), also the guidance's cue clock; NaN
        (``cycle``): the snapshot's time, or, without a usable snapshot, the last cue time plus the wall time
        since."""
        clock = time.perf_counter_ns
        ts = self._ts
        t_start = clock()
        ts[0] = t_start
        if release_ns is None:
            release_ns = t_start
        if deadline_ns is None:
            deadline_ns = release_ns + self.config.deadline_ns
        cfg = self.config
        c = self.counters
        row = self.ring.row()
        row.fill(math.nan)
        faults = 0

        # --- state ------------------------------------------------------------------------------------------
        snap = snapshot
        why = ""
        if source is not None:
            try:
                snap = source.snapshot(k, t_loop_s)
            except Exception as error:  # noqa: BLE001 - a perception bug is a bad state, not a dead loop
                snap = None
                why = f"the source raised {type(error).__name__}"
        if snap is None:
            why = why or "no snapshot"
        else:
            why = snapshot_fault(snap, self._n_steps, self._dt_s)
            if not why:
                elapsed = snap.t_s - self._last_t_s if self._last_ego is not None else 0.0
                why = ego_fault(snap.ego, self._last_ego, elapsed, self._v_max, self._a_phys, self._w_phys,
                                cfg.max_speed_factor, cfg.max_accel_factor, cfg.max_jump_speed_factor)
        state_ok = not why
        if state_ok:
            if snap.reference_path is not self._ref or snap.corridor is not self._corridor:
                try:
                    self._switch_reference(snap)
                except ValueError:
                    state_ok = False
                    why = "the corridor is not on the reference path"
        if not state_ok:
            faults |= Fault.BAD_STATE
            self.last_fault_reason = why
        ts[1] = clock()

        # --- observation ----------------------------------------------------------------------------------
        policy = self.policy
        if state_ok and policy is not None:
            self._observe(snap)
        ts[2] = clock()

        # --- policy ---------------------------------------------------------------------------------------
        action = None
        if state_ok and policy is not None:
            try:
                action = policy.act(self._obs)
                if not math.isfinite(float(np.sum(action))) or np.shape(action) != (6,):
                    action = None
            except Exception:  # noqa: BLE001 - any policy failure has the same answer
                action = None
            if action is None:
                faults |= Fault.POLICY_ERROR
        ts[3] = clock()

        # --- weights --------------------------------------------------------------------------------------
        if policy is None:
            weights = self._fixed
            weights_source = WEIGHTS_FIXED
        elif not state_ok:                       # no plan this cycle: the weights stay as they are
            weights = self.weights.weights
            weights_source = WEIGHTS_POLICY
        elif action is not None:
            weights = self.weights.update(action)
            weights_source = WEIGHTS_POLICY
        else:
            weights = self.weights.reset()       # lambda_0 this cycle, and the schedule restarts from it
            weights_source = WEIGHTS_FALLBACK
            policy.reset()
        ts[4] = clock()

        # --- plan -----------------------------------------------------------------------------------------
        status = None
        result = self.result
        budget = math.nan
        if state_ok:
            left_ms = (deadline_ns - ts[4]) * 1e-6 - cfg.budget_reserve_ms
            budget = min(cfg.budget_ms, max(left_ms, cfg.min_budget_ms))
            status = int(self.planner.plan(snap.ego, snap.obstacles, weights, result, t_s=snap.t_s,
                                           budget_ms=budget, v_desired_mps=snap.v_desired_mps,
                                           stop_s_m=snap.stop_s_m, v_limit_mps=snap.v_limit_mps))
            self._has_result = True
            self._last_ego = snap.ego
            self._last_t_s = snap.t_s
        ts[5] = clock()

        # --- guidance -------------------------------------------------------------------------------------
        now = int(ts[5])
        if t_loop_s == t_loop_s:                      # not NaN: the loop's own cycle time
            cue_ns = int(round(t_loop_s * 1e9))
        elif state_ok:
            cue_ns = int(round(snap.t_s * 1e9))
        else:
            cue_ns = self._cue_ns + (now - self._cue_wall_ns)
        self._cue_ns, self._cue_wall_ns = cue_ns, now
        mapper = self.mapper
        if not state_ok or now > deadline_ns:
            if state_ok:
                faults |= Fault.DEADLINE_MISS
            cue = mapper.hold(now, cue_ns)
            if cue is None:
                cue = mapper.stop(cue_ns, wall_ns=now)
                answer = Answer.STOP
            else:
                answer = Answer.HOLD
        elif status < 0 or status == _NO_FEASIBLE:
            faults |= Fault.NO_FEASIBLE if status == _NO_FEASIBLE else Fault.PLAN_ERROR
            cue = mapper.stop(cue_ns, wall_ns=now)
            answer = Answer.STOP
        else:
            obs = snap.obstacles
            emergency = status in _EMERGENCY
            mapper.propose(result.trajectory, snap.ego.theta_rad, result.ego_risk, emergency, obs.states,
                           obs.geom[:, 0], obs.geom[:, 1], obs.valid, obs.dt_s)
            if emergency:
                faults |= Fault.EMERGENCY
                mapper.proposed_speed = _STOP
                mapper.proposed_hazard = 3
                answer = Answer.EMERGENCY_STOP
            else:
                answer = Answer.CUE
            cue = mapper.apply(cue_ns, now)
        ts[6] = clock()

        # --- send -----------------------------------------------------------------------------------------
        link = self.link
        displaced = 0
        link_code = -1
        self._command_counter += 1
        counter = self._command_counter
        if self.first_cue_ns is None:
            self.first_cue_ns = clock()
        if link is not None:
            state = link.state
            link_code = LINK_STATE_CODES.get(getattr(state, "value", ""), -1)
            if link_code != 3:
                faults |= Fault.LINK_DOWN
            try:
                if not link.send_guidance(guidance_message(cue, counter, (now - self._t0_ns) // 1_000_000)):
                    displaced = 1
                    c.link_dropped += 1
                c.cues_sent += 1
            except Exception:  # noqa: BLE001 - the link refused the frame: counted, the next cycle sends again
                faults |= Fault.SEND_ERROR
        else:
            c.cues_sent += 1
        ts[7] = clock()

        # --- telemetry ------------------------------------------------------------------------------------
        row[0] = k
        row[1] = (release_ns - self._t0_ns) * 1e-6
        row[2] = (t_start - self._t0_ns) * 1e-6
        row[3] = (t_start - release_ns) * 1e-6
        if snap is not None:
            try:
                row[4] = snap.t_s
            except (TypeError, ValueError):
                pass
        row[COL["status"]] = math.nan if status is None else status
        row[COL["faults"]] = int(faults)
        row[COL["answer"]] = int(answer)
        row[COL["weights_source"]] = weights_source
        row[COL["budget_ms"]] = budget
        row[COL["tactor"]] = cue.tactor_index
        row[COL["intensity"]] = cue.intensity
        row[COL["speed_cue"]] = cue.speed_cue
        row[COL["hazard"]] = cue.hazard
        row[COL["earcon"]] = cue.earcon_id
        row[COL["validity_ms"]] = cue.validity_ms
        row[COL["command_counter"]] = counter
        row[COL["displaced"]] = displaced
        row[COL["link_state"]] = link_code
        if state_ok:
            ego = snap.ego
            row[COL["x"]] = ego.x_m
            row[COL["y"]] = ego.y_m
            row[COL["theta"]] = ego.theta_rad
            row[COL["v"]] = ego.v_mps
            w0 = COL["w_ae"]
            row[w0:w0 + 6] = weights
            row[COL["n_candidates"]] = result.n_candidates
            row[COL["n_feasible"]] = result.n_feasible
            row[COL["n_collision_free"]] = result.n_collision_free
            row[COL["ego_risk"]] = result.ego_risk
            row[COL["min_clearance_m"]] = result.min_clearance_m
            row[COL["ttc_s"]] = mapper.ttc_s
            row[COL["heading_error_rad"]] = mapper.heading_error_rad
        for i in range(len(STAGES) - 1):
            row[STAGE_COL0 + i] = (ts[i + 1] - ts[i]) * 1e-6
        t_end = clock()
        row[STAGE_COL0 + len(STAGES) - 1] = (t_end - ts[len(STAGES) - 1]) * 1e-6
        row[COL["cycle_ms"]] = (t_end - t_start) * 1e-6
        self.ring.commit()

        # --- counters -------------------------------------------------------------------------------------
        c.cycles += 1
        if faults:
            for bit, name in FAULT_COUNTERS.items():
                if faults & bit:
                    setattr(c, name, getattr(c, name) + 1)
        if answer == Answer.HOLD:
            c.holds += 1
        elif answer == Answer.STOP:
            c.stops += 1
        if answer != Answer.CUE or weights_source == WEIGHTS_FALLBACK:
            c.fallbacks += 1
        self.last_status = status
        self.last_answer = answer
        return answer

    def _observe(self, snap: WorldSnapshot) -> None:
        """o_cog of the snapshot and the previous cycle's plan into self._obs: ``build_observation`` called as
        ``CycleInputs.fill_observation`` calls it in training, on the snapshot's ``observation`` features (a
        replayed recording's come from ``CycleInputs``) or, without them, on features computed here the same way
        (``CycleInputs.observation_inputs``) from the snapshot's path, lane corridor, obstacles and goal fields."""
        ego = snap.ego
        inputs = snap.observation
        if inputs is None:
            inputs = self._observation_inputs(snap)
        r = self.result if self._has_result else None
        build_observation(
            self.obs_config, self._obs, v_mps=ego.v_mps, a_mps2=ego.a_mps2, yaw_rate_radps=ego.yaw_rate_radps,
            heading_error_rad=inputs.heading_error_rad, goal_distance_m=inputs.goal_distance_m,
            time_remaining_s=inputs.time_remaining_s, goal_flag=inputs.goal_flag,
            clearance_left_m=inputs.clearance_left_m, clearance_right_m=inputs.clearance_right_m,
            obstacle_clearance_m=inputs.obstacle_clearance_m, weights=self.weights.weights, **planner_features(r))

    def _observation_inputs(self, snap: WorldSnapshot) -> ObservationInputs:
        ego = snap.ego
        ref = snap.reference_path
        s, d = ref.project(ego.x_m, ego.y_m)
        heading_ref = float(np.interp(s, ref.s, ref.theta))
        lane = snap.lane_corridor if snap.lane_corridor is not None else snap.corridor
        d_left, d_right = lane.bounds_at(s)
        obs = snap.obstacles
        clearance = math.inf
        if len(obs):
            clearance = nearest_obstacle_clearance(ego.x_m, ego.y_m, ego.theta_rad, self._circles, self._radius,
                                                   obs.states[:, 0], obs.geom[:, 0], obs.geom[:, 1],
                                                   obs.valid[:, 0])
        return ObservationInputs(
            s_m=s, d_m=d, heading_error_rad=ego.theta_rad - heading_ref, goal_distance_m=snap.goal_distance_m,
            time_remaining_s=snap.time_remaining_s, goal_flag=bool(snap.goal_flag), lane_left_m=d_left,
            lane_right_m=d_right, clearance_left_m=d_left - d - self._half_width,
            clearance_right_m=d - d_right - self._half_width, obstacle_clearance_m=clearance)

    # ------------------------------------------------------------------------------------------ the run
    def run(self, source: SnapshotSource) -> dict:
        """Cycle on ``source`` at the configured rate until it is done, ``max_cycles`` or ``duration_s``;
        returns :meth:`summary`. The first snapshot prepares the planner when :meth:`prepare` was not called."""
        cfg = self.config
        period = cfg.period_ns
        period_s = cfg.period_s
        self.start_ns = time.perf_counter_ns()
        first = source.snapshot(0, 0.0)
        if self.planner is None:
            self.prepare(first)            # raises ValueError for an unusable first snapshot
        else:
            self.begin(first)
        max_cycles = cfg.max_cycles
        max_k = None if cfg.duration_s is None else int(math.floor(cfg.duration_s / period_s + 1e-9))
        gc.collect()
        gc.freeze()
        gc_was_enabled = gc.isenabled()
        gc.disable()
        clock = time.perf_counter_ns
        t_run = clock()
        self._t0_ns = t_run
        release = t_run
        k = 0
        try:
            while not source.done:
                if max_cycles is not None and self.counters.cycles >= max_cycles:
                    break
                if max_k is not None and k >= max_k:
                    break
                if cfg.fast:
                    release = clock()
                else:
                    sleep_until_ns(release)
                    late = clock() - release
                    if late >= period:             # slept through whole releases: each one is a miss
                        skipped = late // period
                        self.counters.skipped_releases += skipped
                        self.counters.deadline_misses += skipped
                        release += skipped * period
                        k += skipped
                t_loop = k * period_s
                self._cycle(source, None, k, t_loop, release, release + cfg.deadline_ns)
                has_plan = self.last_status is not None and self.last_status >= _NO_FEASIBLE
                source.feedback(self.result.trajectory if self.last_status is not None else None, has_plan,
                                t_loop, period_s)
                k += 1
                if cfg.fast:
                    self.ring.drain(self.sinks)
                    if self.on_idle is not None:
                        self.on_idle(self)
                else:
                    release += period
                    self._idle(release)
        finally:
            if gc_was_enabled:
                gc.enable()
            gc.unfreeze()
            self.wall_s = (clock() - t_run) * 1e-9
            self.ring.drain(self.sinks)
        return self.summary(source)

    def _idle(self, next_release: int) -> None:
        """Between cycles: drain telemetry and call on_idle while the gap lasts (LoopConfig.idle_margin_ms)."""
        margin = int(self.config.idle_margin_ms * 1e6)
        clock = time.perf_counter_ns
        per_gap = self.config.drain_rows_per_gap
        while self.ring.pending and next_release - clock() > margin:
            self.ring.drain(self.sinks, max_rows=min(per_gap, 8))
        if self.on_idle is not None and next_release - clock() > margin:
            self.on_idle(self)

    # ------------------------------------------------------------------------------------------ results
    def summary(self, source: SnapshotSource | None = None) -> dict:
        """Counters, per-stage p50 / p99 / p99.9 / max [ms] and what the source reports (``outcome()``)."""
        c = self.counters.as_dict()
        stages = self.stats.summaries()
        cycle = stages["cycle"]
        out: dict = {
            **c,
            "cycle_ms_p50": cycle["p50"], "cycle_ms_p99": cycle["p99"], "cycle_ms_p999": cycle["p999"],
            "cycle_ms_max": cycle["max"],
            "stages_ms": {name: stages[name] for name in (*STAGES, "lateness")},
            "telemetry_dropped": self.ring.dropped,
            "rate_hz": self.config.rate_hz, "budget_ms": self.config.budget_ms,
            "deadline_ms": self.config.deadline_ns * 1e-6, "fast": self.config.fast,
            "wall_s": round(self.wall_s, 3), "warmup_s": round(self.warmup_s, 3),
            "policy": "fixed" if self.policy is None else "onnx",
            "profile": self.planner_config.profile.name,
            "candidates": int(self.planner_config.n_candidates),
            "start_to_first_cue_s": (None if self.first_cue_ns is None or self.start_ns is None
                                     else round((self.first_cue_ns - self.start_ns) * 1e-9, 4)),
        }
        outcome = getattr(source, "outcome", None)
        if callable(outcome):
            out.update(outcome())
        return out


__all__ = ["RuntimeLoop", "LoopCounters", "Policy", "GuidanceLink", "WEIGHTS_POLICY", "WEIGHTS_FIXED",
           "WEIGHTS_FALLBACK"]
