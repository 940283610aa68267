"""The loop's input: one world snapshot per cycle, and the source that makes them (the perception entry point).

A perception stack drives the loop by implementing :class:`SnapshotSource` (three methods) or by calling
:meth:`~mhhtof.runtime.loop.core.RuntimeLoop.cycle` with a :class:`WorldSnapshot` itself::

    class MyPerception:
        def snapshot(self, cycle: int, t_s: float) -> WorldSnapshot | None:
            ego = EgoState(x, y, theta, v, a, yaw_rate)              # from localisation, SI units
            obstacles = ObstacleSet.from_arrays(pred, lengths, widths, types, valid, dt_s=0.1)  # predictions
            return WorldSnapshot(t_s, ego, obstacles, path, corridor)  # path/corridor: reuse the same objects
        def feedback(self, trajectory, has_plan: bool, t_s: float, dt_s: float) -> None:
            pass                                                      # a real stack does not simulate
        @property
        def done(self) -> bool:
            return False

    loop = RuntimeLoop(planner_config, link=link)
    loop.run(MyPerception())

The predictions must be at the planner's time step (``PlannerConfig.dt_s``), step k at ``t_s + k dt``, and cover
at least ``PlannerConfig.n_steps`` steps. A new ``reference_path`` / ``corridor`` object makes the planner
switch to it (and forget its previous trajectory); keep passing the same objects while the route is the same.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from mhhtof.runtime.cycle_inputs import ObservationInputs
from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ReferencePath


@dataclass(frozen=True, eq=False)
class WorldSnapshot:
    """What the loop knows of the world at one instant (SI units)."""

    t_s: float
    """Time of the snapshot [s] (monotonic; the planner's start-state continuity reads its previous plan there)."""
    ego: EgoState
    """Measured ego state."""
    obstacles: ObstacleSet
    """Predicted obstacles, step k at t_s + k * dt (the planner's dt)."""
    reference_path: ReferencePath
    """The route to follow."""
    corridor: Corridor
    """The planner's corridor on ``reference_path``."""
    lane_corridor: Corridor | None = None
    """The lane (or sidewalk) edges the observation measures clearances against; None = ``corridor``."""
    v_desired_mps: float | None = None
    """Target speed of this cycle [m/s]; None = the profile's desired speed."""
    stop_s_m: float | None = None
    """A stop position on the path [m] (e.g. where to wait in the goal region); None = none."""
    v_limit_mps: float | None = None
    """A speed limit of this cycle [m/s]; None = the profile's v_max."""
    goal_distance_m: float = 0.0
    """Distance to the goal along the path [m] (0 without a position goal): an observation feature."""
    time_remaining_s: float = 0.0
    """Time left until the goal's last moment [s]: an observation feature."""
    goal_flag: bool = False
    """Every goal condition except the time holds now: an observation feature."""
    observation: ObservationInputs | None = None
    """The observation's geometric features as ``runtime.cycle_inputs.CycleInputs.observation_inputs`` computes
    them (the replay of a recording gives them, so the policy sees what it saw in training); None: the loop
    computes them from this snapshot (heading to the path, lane clearances, nearest obstacle, the goal fields
    above)."""


@runtime_checkable
class SnapshotSource(Protocol):
    """Where the loop's snapshots come from (perception, a replayed recording, a benchmark scene)."""

    def snapshot(self, cycle: int, t_s: float) -> WorldSnapshot | None:
        """The snapshot of cycle ``cycle`` at loop time ``t_s`` [s] (cycle x period); None = no data now (a
        fault of the cycle, answered like a bad state)."""

    def feedback(self, trajectory: np.ndarray | None, has_plan: bool, t_s: float, dt_s: float) -> None:
        """After each cycle: the chosen trajectory (PlanResult.trajectory, valid during the call; None when the
        planner did not run) and whether it is one to follow; simulators move their ego along it by ``dt_s``."""

    @property
    def done(self) -> bool:
        """True when the source has nothing more (the run ends)."""


def ego_fault(ego: object, previous: EgoState | None, elapsed_s: float, v_max_mps: float, a_max_phys_mps2: float,
              yaw_rate_max_phys_radps: float, speed_factor: float, accel_factor: float,
              jump_speed_factor: float) -> str:
    """Why the measured ego state cannot be true ("" when it can): not an EgoState, a non-finite field, a
    speed below -0.5 m/s or above speed_factor x v_max + 0.5, |a| above accel_factor x the physical a_max + 1,
    |yaw rate| above accel_factor x the physical limit + 1, or a move since ``previous`` longer than
    jump_speed_factor x v_max x elapsed + 1 m."""
    if not isinstance(ego, EgoState):
        return f"ego is a {type(ego).__name__}, not an EgoState"
    try:
        x, y, th, v, a, w = (float(ego.x_m), float(ego.y_m), float(ego.theta_rad), float(ego.v_mps),
                             float(ego.a_mps2), float(ego.yaw_rate_radps))
    except (TypeError, ValueError):
        return "ego has a field that is not a number"
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th) and math.isfinite(v) and math.isfinite(a)
            and math.isfinite(w)):
        return "ego state is not finite"
    if v < -0.5 or v > speed_factor * v_max_mps + 0.5:
        return f"speed {v:.3g} m/s is impossible"
    if abs(a) > accel_factor * a_max_phys_mps2 + 1.0:
        return f"acceleration {a:.3g} m/s^2 is impossible"
    if abs(w) > accel_factor * yaw_rate_max_phys_radps + 1.0:
        return f"yaw rate {w:.3g} rad/s is impossible"
    if previous is not None and elapsed_s > 0.0:
        jump = math.hypot(x - previous.x_m, y - previous.y_m)
        if jump > jump_speed_factor * v_max_mps * elapsed_s + 1.0:
            return f"the ego moved {jump:.3g} m in {elapsed_s:.3g} s"
    return ""


def snapshot_fault(snap: object, n_steps: int, dt_s: float) -> str:
    """Why a snapshot is unusable apart from its ego ("" when it is usable): wrong types, a non-finite time, or
    predictions at another time step or shorter than the planner's horizon."""
    if not isinstance(snap, WorldSnapshot):
        return f"snapshot is a {type(snap).__name__}, not a WorldSnapshot"
    if not isinstance(snap.obstacles, ObstacleSet):
        return "snapshot.obstacles is not an ObstacleSet"
    if not isinstance(snap.reference_path, ReferencePath) or not isinstance(snap.corridor, Corridor):
        return "snapshot.reference_path / corridor are not a ReferencePath / Corridor"
    if not math.isfinite(float(snap.t_s)):
        return "snapshot time is not finite"
    if len(snap.obstacles) and (snap.obstacles.n_steps < n_steps or abs(snap.obstacles.dt_s - dt_s) > 1e-9):
        return (f"obstacle predictions must cover {n_steps} steps of {dt_s} s, got {snap.obstacles.n_steps} of "
                f"{snap.obstacles.dt_s} s")
    return ""


__all__ = ["WorldSnapshot", "SnapshotSource", "ego_fault", "snapshot_fault"]
