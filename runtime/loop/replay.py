"""Replay a recording (``mhhtof record``) through the loop, closed loop: the ego follows its own plan, the other
road users replay their recorded tracks, and the run ends when the goal is reached (``Recording.goal_reached``)
or its time window plus a grace period has passed.

Each cycle at loop time t (cycle x period) the source hands the loop the ego where its previous plans took it,
the recording's obstacle predictions sampled from scenario time t (``Recording.obstacles_at``, the sampling the
trainer uses), the reference path and the planner's corridor, and the per-cycle planner inputs (target speed,
stop position, speed limit, and the goal features of the observation). After the cycle it moves the ego along
the chosen trajectory by one period (interpolated between the trajectory's rows), or brakes straight on at the
profile's comfort deceleration when the planner gave nothing to follow, exactly as the training environment
does (``trainer/env.py``, ``MhhtofEnv._advance``).

The planner's inputs come from :func:`replay_inputs`, the one place where this source derives them from the
recording.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.goal_approach import GoalApproach, GoalWindow
from mhhtof.runtime.loop.snapshot import WorldSnapshot
from mhhtof.runtime.observation import nearest_obstacle_clearance
from mhhtof.runtime.recording import Recording
from mhhtof.runtime.world_model import Corridor, EgoState, ReferencePath

# PlanResult.trajectory columns [t, x, y, theta, v, a, kappa, yaw_rate]
_X, _Y, _TH, _V, _A, _W = 1, 2, 3, 4, 5, 7
#: Time after the goal's window during which reaching it still ends the run as a (late) arrival [s]
#: (the training environment's EnvConfig.late_arrival_grace_s).
GOAL_GRACE_S = 2.0


@dataclass(frozen=True)
class CycleInputs:
    """The planner's per-cycle inputs and the observation's goal features."""

    v_desired_mps: float | None
    stop_s_m: float | None
    v_limit_mps: float | None
    goal_distance_m: float
    time_remaining_s: float
    goal_flag: bool


class ReplayInputs:
    """What the planner gets from a recording: path, planner corridor, lane corridor, and per cycle the target
    speed, stop position, speed limit and goal features. Built by :func:`replay_inputs`.

    Interim derivation (issue 11, first part, moves the trainer's own derivation into runtime modules and stores
    it in the recording; this class then reads those): the planner corridor is the recording's lane corridor as
    stored (the training environment narrows it by its margin, bulges it around the start and narrows it over
    the goal: not applied here), the goal window is the recording's goal polygons projected on the path (the
    environment projects commonroad's shapes the same way), and the target speed, stop position and speed
    limit come from the shared ``runtime.goal_approach.GoalApproach`` as in the environment.
    """

    def __init__(self, recording: Recording, config: PlannerConfig) -> None:
        self.recording = recording
        self.reference_path: ReferencePath = recording.reference_path()
        self.lane_corridor: Corridor = recording.corridor(self.reference_path)
        self.corridor: Corridor = self.lane_corridor
        prof = config.profile
        self.approach = GoalApproach(v_max_mps=prof.v_max_mps, v_cruise_mps=prof.v_desired_mps,
                                     a_max_mps2=prof.a_max_mps2,
                                     a_lat_mps2=config.curve_speed_share * prof.a_lat_max_mps2,
                                     length_m=prof.length_m)
        steps = recording.goal_time_steps
        self.goal_first_step = int(steps[:, 0].min())
        self.goal_last_step = int(steps[:, 1].max())
        vel = recording.goal_velocity_mps
        finite = np.isfinite(vel[:, 0])
        self.goal_velocity = (float(vel[finite][0, 0]), float(vel[finite][0, 1])) if finite.any() else None
        self.window = self._goal_window()

    def _goal_window(self) -> GoalWindow | None:
        rec = self.recording
        if not rec.has_position_goal:
            return None
        ref = self.reference_path
        points = [rec.goal_polygon_vertices] if rec.goal_polygon_vertices.size else []
        for cx, cy, r, _ in rec.goal_circles:
            phi = np.linspace(0.0, 2.0 * math.pi, 32, endpoint=False)
            points.append(np.column_stack((cx + r * np.cos(phi), cy + r * np.sin(phi))))
        if not points:
            return None
        xy = np.vstack(points)
        s, d = ref.project(xy[:, 0], xy[:, 1])
        near = np.abs(d) < 10.0
        if near.any():
            s = s[near]
        lo, hi = float(s.min()), float(s.max())
        centre = rec.goal_s_m if math.isfinite(rec.goal_s_m) else 0.5 * (lo + hi)
        lo, hi = min(lo, centre), max(hi, centre)
        v = self.goal_velocity
        return GoalWindow(entry_m=lo, exit_m=hi, centre_m=centre, t_start_s=self.goal_first_step * rec.dt_s,
                          t_end_s=self.goal_last_step * rec.dt_s, v_lo_mps=None if v is None else v[0],
                          v_hi_mps=None if v is None else v[1])

    def at(self, ego: EgoState, s_m: float, t_s: float) -> CycleInputs:
        """The inputs of the cycle at scenario time t_s [s] with the ego at arc length s_m."""
        rec = self.recording
        ref = self.reference_path
        v_default = rec.v_desired_mps
        if self.goal_velocity is not None:
            v_default = min(v_default, max(self.goal_velocity[1], 0.0))
        v, stop, _case = self.approach.command(self.window, ref.s, ref.kappa, s_m, ego.v_mps, t_s, v_default)
        limit = self.approach.speed_limit(self.window, s_m)
        goal_distance = (rec.goal_s_m - s_m) if (rec.has_position_goal and math.isfinite(rec.goal_s_m)) else 0.0
        return CycleInputs(v, stop, limit, goal_distance, self.goal_last_step * rec.dt_s - t_s,
                           rec.goal_reached(ego.x_m, ego.y_m, ego.theta_rad, ego.v_mps, self.goal_last_step))


def replay_inputs(recording: Recording, config: PlannerConfig) -> ReplayInputs:
    """The planner's inputs of a recording (see :class:`ReplayInputs`)."""
    return ReplayInputs(recording, config)


class ReplaySource:
    """A :class:`~mhhtof.runtime.loop.snapshot.SnapshotSource` that replays ``recording`` closed loop.

    :meth:`outcome` reports goal_reached, the end reason, the time, the ego's path (``path_xy``, one row per
    cycle), the cycles in contact with an obstacle and the smallest clearance.
    """

    def __init__(self, recording: Recording, config: PlannerConfig) -> None:
        if not isinstance(recording, Recording):
            raise ValueError(f"recording must be a Recording, got {type(recording).__name__}")
        if recording.profile != config.profile.name:
            raise ValueError(f"the recording was made for the {recording.profile} profile, the planner is "
                             f"{config.profile.name}")
        self.recording = recording
        self.config = config
        self.inputs = replay_inputs(recording, config)
        self._traj = np.zeros((config.n_steps, 8))
        self._n = config.n_steps
        self._dt = float(config.dt_s)
        prof = config.profile
        self._circles = np.asarray(prof.circle_offsets_m, dtype=np.float64)
        self._radius = float(prof.circle_radius_m)
        self._decel = float(prof.a_max_mps2)
        self._half_l = 0.5 * np.asarray(recording.obstacle_length_m, dtype=np.float64)
        self._half_w = 0.5 * np.asarray(recording.obstacle_width_m, dtype=np.float64)
        self.reset()

    def reset(self) -> None:
        self.ego = self.recording.ego_state()
        self.t_s = 0.0
        self.goal_reached = False
        self.reason = ""
        self.collision_cycles = 0
        self.min_clearance_m = math.inf
        self.path_xy: list[tuple[float, float, float]] = [(0.0, self.ego.x_m, self.ego.y_m)]

    @property
    def done(self) -> bool:
        return bool(self.reason)

    def snapshot(self, cycle: int, t_s: float) -> WorldSnapshot | None:
        rec = self.recording
        cfg = self.config
        ego = self.ego
        ref = self.inputs.reference_path
        s, _ = ref.project(ego.x_m, ego.y_m)
        inputs = self.inputs.at(ego, s, t_s)
        obstacles = rec.obstacles_at(t_s / rec.dt_s, self._n, cfg.dt_s, sigma0_m=cfg.sigma0_m,
                                     sigma_rate_lon_mps=cfg.sigma_rate_lon_mps,
                                     sigma_rate_lat_mps=cfg.sigma_rate_lat_mps)
        return WorldSnapshot(t_s, ego, obstacles, ref, self.inputs.corridor, self.inputs.lane_corridor,
                             v_desired_mps=inputs.v_desired_mps, stop_s_m=inputs.stop_s_m,
                             v_limit_mps=inputs.v_limit_mps, goal_distance_m=inputs.goal_distance_m,
                             time_remaining_s=inputs.time_remaining_s, goal_flag=inputs.goal_flag)

    def feedback(self, trajectory: np.ndarray | None, has_plan: bool, t_s: float, dt_s: float) -> None:
        """Move the ego to t_s + dt_s along the trajectory (or brake straight on), then check the goal."""
        if has_plan and trajectory is not None and np.isfinite(trajectory[:2]).all():
            self._traj[:] = trajectory
            self.ego = self._follow(dt_s)
        else:
            self.ego = self._brake(dt_s)
        self.t_s = t_s + dt_s
        rec = self.recording
        step = int(math.floor(self.t_s / rec.dt_s + 1e-6))
        ego = self.ego
        self.path_xy.append((self.t_s, ego.x_m, ego.y_m))
        states, valid = rec.obstacle_arrays(step, 1, rec.dt_s)
        if states.shape[0]:
            clearance = nearest_obstacle_clearance(ego.x_m, ego.y_m, ego.theta_rad, self._circles, self._radius,
                                                   states[:, 0], self._half_l, self._half_w, valid[:, 0])
            self.min_clearance_m = min(self.min_clearance_m, clearance)
            if clearance < 0.0:
                self.collision_cycles += 1
        if rec.goal_reached(ego.x_m, ego.y_m, ego.theta_rad, ego.v_mps, step):
            self.goal_reached = True
            self.reason = "goal_reached"
        elif step > self.inputs.goal_last_step + GOAL_GRACE_S / rec.dt_s:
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


__all__ = ["ReplaySource", "ReplayInputs", "CycleInputs", "replay_inputs", "GOAL_GRACE_S"]
