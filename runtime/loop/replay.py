"""Replay a recording (``mhhtof record``) through the loop, closed loop: the ego follows its own plan, the other
road users replay their recorded tracks, and the run ends when the goal is reached (``Recording.goal_reached``)
or its time window plus a grace period has passed.

The planner's inputs and the observation's features come from the training environment's own code: the
recording's :class:`~mhhtof.runtime.planning_context.PlanningContext` (reference path, lane and PLANNER corridor,
goal window, tracks; stored in the recording as the environment built it) and
:class:`~mhhtof.runtime.cycle_inputs.CycleInputs` (per cycle: the obstacle predictions sampled from the tracks, the
goal approach's target speed, stop position and speed limit, and the observation's geometric features). So the
device plans with the inputs training used (``tests/runtime/test_loop_replay.py`` checks the loop's planner
inputs and observation against ``CycleInputs`` bit for bit). :func:`replay_inputs` is the one place where this
source derives them.

Each cycle at loop time t (cycle x period) the source hands the loop the ego where its previous plans took it
and the inputs at scenario step t / dt (a whole step when the period is the recording's step). After the cycle
it moves the ego along the chosen trajectory by one period (interpolated between the trajectory's rows), or
brakes straight on at the profile's comfort deceleration when the planner gave nothing to follow, as the
training environment does (``trainer/env.py``).
"""

from __future__ import annotations

import math

import numpy as np

from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.cycle_inputs import CycleInputs
from mhhtof.runtime.loop.snapshot import WorldSnapshot
from mhhtof.runtime.observation import ObservationConfig, nearest_obstacle_clearance
from mhhtof.runtime.recording import Recording
from mhhtof.runtime.world_model import EgoState

# PlanResult.trajectory columns [t, x, y, theta, v, a, kappa, yaw_rate]
_X, _Y, _TH, _V, _A, _W = 1, 2, 3, 4, 5, 7
#: Time after the goal's window during which reaching it still ends the run as a (late) arrival [s]
#: (the training environment's EnvConfig.late_arrival_grace_s).
GOAL_GRACE_S = 2.0


def replay_inputs(recording: Recording, config: PlannerConfig,
                  obs_config: ObservationConfig | None = None) -> CycleInputs:
    """The per-cycle inputs of a recording: ``CycleInputs`` on its planning context (module docstring)."""
    return CycleInputs(recording.context(), config, obs_config)


class ReplaySource:
    """A :class:`~mhhtof.runtime.loop.snapshot.SnapshotSource` that replays ``recording`` closed loop.

    :meth:`outcome` reports goal_reached, the end reason, the time, the ego's path (``path_xy``, one row per
    cycle), the cycles in contact with an obstacle and the smallest clearance.
    """

    def __init__(self, recording: Recording, config: PlannerConfig,
                 obs_config: ObservationConfig | None = None) -> None:
        if not isinstance(recording, Recording):
            raise ValueError(f"recording must be a Recording, got {type(recording).__name__}")
        if recording.profile != config.profile.name:
            raise ValueError(f"the recording was made for the {recording.profile} profile, the planner is "
                             f"{config.profile.name}")
        self.recording = recording
        self.config = config
        self.inputs = replay_inputs(recording, config, obs_config)
        self.context = self.inputs.context
        self._traj = np.zeros((config.n_steps, 8))
        self._dt = float(config.dt_s)
        prof = config.profile
        self._circles = np.asarray(prof.circle_offsets_m, dtype=np.float64)
        self._radius = float(prof.circle_radius_m)
        self._decel = float(prof.a_max_mps2)
        tracks = self.context.tracks
        self._half_l = 0.5 * np.asarray(tracks.length_m, dtype=np.float64)
        self._half_w = 0.5 * np.asarray(tracks.width_m, dtype=np.float64)
        self.goal_last_step = int(self.context.goal_time_steps[1])
        self.reset()

    def reset(self) -> None:
        self.ego = self.context.initial_state
        self.t_s = 0.0
        self.goal_reached = False
        self.reason = ""
        self.collision_cycles = 0
        self.min_clearance_m = math.inf
        self.path_xy: list[tuple[float, float, float]] = [(0.0, self.ego.x_m, self.ego.y_m)]

    @property
    def done(self) -> bool:
        return bool(self.reason)

    def time_step(self, t_s: float) -> float:
        """The scenario step of loop time t_s: a whole number when t_s is (close to) one, as the environment
        passes it (CycleInputs: only a whole step keeps t_s bit-identical to training's)."""
        step = t_s / self.context.dt_s
        whole = round(step)
        return float(whole) if abs(step - whole) < 1e-6 else step

    def snapshot(self, cycle: int, t_s: float) -> WorldSnapshot | None:
        ctx = self.context
        frame = self.inputs.at(self.ego, self.time_step(t_s))
        p = frame.planner
        return WorldSnapshot(p.t_s, p.ego, p.obstacles, ctx.reference_path, ctx.planner_corridor,
                             ctx.lane_corridor, v_desired_mps=p.v_desired_mps, stop_s_m=p.stop_s_m,
                             v_limit_mps=p.v_limit_mps, goal_distance_m=frame.observation.goal_distance_m,
                             time_remaining_s=frame.observation.time_remaining_s,
                             goal_flag=frame.observation.goal_flag, observation=frame.observation)

    def feedback(self, trajectory: np.ndarray | None, has_plan: bool, t_s: float, dt_s: float) -> None:
        """Move the ego to t_s + dt_s along the trajectory (or brake straight on), then check the goal."""
        if has_plan and trajectory is not None and np.isfinite(trajectory[:2]).all():
            self._traj[:] = trajectory
            self.ego = self._follow(dt_s)
        else:
            self.ego = self._brake(dt_s)
        self.t_s = t_s + dt_s
        rec = self.recording
        step = int(math.floor(self.t_s / self.context.dt_s + 1e-6))
        ego = self.ego
        self.path_xy.append((self.t_s, ego.x_m, ego.y_m))
        now, present = self.context.tracks.current(step)
        if now.shape[0]:
            clearance = nearest_obstacle_clearance(ego.x_m, ego.y_m, ego.theta_rad, self._circles, self._radius,
                                                   now, self._half_l, self._half_w, present)
            self.min_clearance_m = min(self.min_clearance_m, clearance)
            if clearance < 0.0:
                self.collision_cycles += 1
        if rec.goal_reached(ego.x_m, ego.y_m, ego.theta_rad, ego.v_mps, step):
            self.goal_reached = True
            self.reason = "goal_reached"
        elif step > self.goal_last_step + GOAL_GRACE_S / self.context.dt_s:
            self.reason = "timeout"

    def _follow(self, dt_s: float) -> EgoState:
        traj = self._traj
        pos = dt_s / self._dt
        i = min(int(pos + 1e-9), traj.shape[0] - 2)
        w = min(max(pos - i, 0.0), 1.0)
        row = (1.0 - w) * traj[i] + w * traj[i + 1]
        dtheta = math.remainder(float(traj[i + 1, _TH] - traj[i, _TH]), 2.0 * math.pi)
        theta = math.remainder(float(traj[i, _TH]) + w * dtheta, 2.0 * math.pi)
        return EgoState(float(row[_X]), float(row[_Y]), theta, max(float(row[_V]), 0.0), float(row[_A]),
                        float(row[_W]))

    def _brake(self, dt_s: float) -> EgoState:
        ego = self.ego
        a = -self._decel
        v_new = max(ego.v_mps + a * dt_s, 0.0)
        dist = 0.5 * (ego.v_mps + v_new) * dt_s
        return EgoState(ego.x_m + dist * math.cos(ego.theta_rad), ego.y_m + dist * math.sin(ego.theta_rad),
                        ego.theta_rad, v_new, a if ego.v_mps > 0 else 0.0, 0.0)

    def outcome(self) -> dict:
        return {"scenario": self.recording.name, "goal_reached": self.goal_reached,
                "end_reason": self.reason or "stopped", "scenario_time_s": round(self.t_s, 3),
                "collision_cycles": self.collision_cycles,
                "min_clearance_m": None if not math.isfinite(self.min_clearance_m) else round(self.min_clearance_m, 4)}


__all__ = ["ReplaySource", "replay_inputs", "GOAL_GRACE_S"]
