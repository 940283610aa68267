"""A scenario's static planning context: everything the planner's per-cycle inputs are made of (numpy only).

Built once per scenario (per episode), read by every cycle (``runtime/cycle_inputs.py``). Two producers make
the SAME context, so that training and the device plan with the same inputs (issue 11):

* the trainer, from a CommonRoad scenario: ``mhhtof.trainer.planning_context.context_from_world`` (the lane
  corridor, the route's speed limits and the goal come from commonroad there);
* the device, from a recording: ``Recording.context()`` (``runtime/recording.py``), which stores every array of
  the context as it was built, so nothing is recomputed on the device.

What it holds: the reference path; the lane corridor (the lane or sidewalk edges: what the observation and the
reward measure against); the planner corridor (the corridor handed to ``Planner``: the lane corridor shaped by
:func:`shape_planner_corridor`); the goal (``runtime/goal_region.py``), its projection on the path
(:func:`goal_span_on_path`) and its time window as the goal approach sees it (:func:`goal_window_for`); the
desired speed; the speed limit along the path (MAX_SPEED signs, else the comfort speed); the scenario's time
step; the other road users' tracks (``runtime/scenario_tracks.py``); the ego's initial state.

Planner corridor (moved here from ``trainer/env.py``; the reasons and the measured effects are in that module's
docstring, "Corridor margin"):

1. goal narrowing: over the goal's stretch of path the corridor keeps the ego's centre inside the goal
   region's lateral extent where that is narrower than the lanes (a goal rectangle in one lane of a
   multi-lane road, USA_Lanker-1_3), unless that would leave less than the ego's width plus twice the margin
   plus 0.1 m. It tapers in *inside* the stretch, from its entry over ``goal_taper_m`` or half the stretch,
   whichever is shorter, and leaves the corridor before the entry as it is. Tapered in over the 20 m before
   the entry (the rule until issue 8's last round), it closed the way around whatever stood or crossed there:
   a car that had swerved around a parked truck 6 m before the goal's stretch found the corridor narrowed to
   its own lane beside the truck and stopped behind it for the rest of the window (C-DEU_B471-1_3), and one
   that passed a crossing pedestrian on the left braked to 0.8 m/s in the narrowing and arrived late
   (OSC_PedestrianCollision-1_1); both reach their goals now, and no file of the 63 loses one;
2. start widening: an ego that starts with part of its footprint beyond a lane edge gets a corridor that
   bulges out to contain its start (half width + margin + 0.05 m) within ``start_hold_m`` of it and fades back
   to the lane over ``start_fade_m``; only a side the start actually sticks out of is widened;
3. margin: the corridor is narrowed by ``margin_m`` on each side, keeping at least the ego's width plus 0.1 m.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from mhhtof.runtime.goal_approach import GoalWindow
from mhhtof.runtime.goal_region import GoalRegion
from mhhtof.runtime.profiles import EgoProfile
from mhhtof.runtime.scenario_tracks import ObstacleTracks
from mhhtof.runtime.world_model import Corridor, EgoState, ReferencePath

#: Goal outline points farther than this from the reference path are left out of the goal span [m] (unless
#: all are).
GOAL_SPAN_NEAR_M = 10.0


def _number(name: str, value, low: float, high: float, low_open: bool = False) -> float:
    ok = isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool) \
        and math.isfinite(value) and (value > low if low_open else value >= low) and value < high
    if not ok:
        raise ValueError(f"{name} must be a number in {'(' if low_open else '['}{low:g}, {high:g}), got {value!r}")
    return float(value)


@dataclass(frozen=True)
class CorridorShaping:
    """How the lane corridor becomes the planner corridor (module docstring). The trainer's values are
    ``EnvConfig``'s (``EnvConfig.corridor_shaping``); a recording stores the ones it was made with."""

    margin_m: float = 0.1
    """Narrowing on each side [m] (``EnvConfig.corridor_margin_m`` / ``disc_corridor_margin_m``), in [0, 5)."""
    goal_taper_m: float = 20.0
    """Goal narrowing tapers in over this distance from the entry of the goal's stretch (at most over half the
    stretch) [m], in (0, 1e4)."""
    start_hold_m: float = 10.0
    """Start widening at full width within this distance of the ego's start [m], in [0, 1e4) ..."""
    start_fade_m: float = 30.0
    """... then fading back to the lane over this distance ahead [m], in (0, 1e4)."""

    def __post_init__(self) -> None:
        _number("CorridorShaping.margin_m", self.margin_m, 0.0, 5.0)
        _number("CorridorShaping.goal_taper_m", self.goal_taper_m, 0.0, 1e4, low_open=True)
        _number("CorridorShaping.start_hold_m", self.start_hold_m, 0.0, 1e4)
        _number("CorridorShaping.start_fade_m", self.start_fade_m, 0.0, 1e4, low_open=True)


class GoalSpan(NamedTuple):
    """The stretch of the reference path a goal region covers, and its lateral extent there [m]."""

    entry_m: float
    """Arc length where the region starts along the path."""
    exit_m: float
    """Arc length where it ends."""
    d_min_m: float
    """Smallest lateral offset of the region's outline (near the path)."""
    d_max_m: float
    """Largest lateral offset."""


def goal_span_on_path(reference_path: ReferencePath, goal: GoalRegion, goal_s_m: float | None) -> GoalSpan | None:
    """The goal region's stretch of ``reference_path`` and lateral extent, or None without a position goal.

    The region's outline points (``GoalRegion.outline_points``) within GOAL_SPAN_NEAR_M of the path (all of
    them when none is) are projected; the stretch is widened to contain ``goal_s_m`` (the goal centre's
    projection) when that lies outside.
    """
    if not goal.has_position:
        return None
    xy = goal.outline_points()
    if xy.shape[0] == 0:
        return None
    s, d = reference_path.project(xy[:, 0], xy[:, 1])
    near = np.abs(d) < GOAL_SPAN_NEAR_M
    if near.any():
        s, d = s[near], d[near]
    lo, hi = float(s.min()), float(s.max())
    if goal_s_m is not None and not lo <= goal_s_m <= hi:
        lo, hi = min(lo, goal_s_m), max(hi, goal_s_m)
    return GoalSpan(lo, hi, float(d.min()), float(d.max()))


def goal_window_for(goal: GoalRegion, span: GoalSpan | None, goal_s_m: float | None, dt_s: float) -> GoalWindow | None:
    """The goal as the goal approach sees it (``runtime/goal_approach.py``), None without a position goal:
    the span's stretch, the centre ``goal_s_m`` (the stretch's middle when None), the time window in seconds
    (steps x ``dt_s``) and the first goal state's velocity interval."""
    if not goal.has_position or span is None:
        return None
    entry, exit_ = span[0], span[1]
    centre = goal_s_m if goal_s_m is not None else 0.5 * (entry + exit_)
    t0, t1 = (step * dt_s for step in goal.time_window)
    velocity = goal.velocity_interval
    return GoalWindow(entry_m=entry, exit_m=exit_, centre_m=centre, t_start_s=t0, t_end_s=t1,
                      v_lo_mps=None if velocity is None else velocity[0],
                      v_hi_mps=None if velocity is None else velocity[1])


def shape_planner_corridor(reference_path: ReferencePath, lane_corridor: Corridor, span: GoalSpan | None,
                           start_xy: tuple[float, float], profile: EgoProfile,
                           shaping: CorridorShaping) -> Corridor:
    """The planner corridor from the lane corridor (module docstring: goal narrowing, start widening, margin).

    ``span``: the goal's span (None: no narrowing); ``start_xy``: the ego's initial position [m]; ``profile``:
    its half width and width. Returns a new ``Corridor`` on ``reference_path``.
    """
    ref = reference_path
    left = np.array(lane_corridor.d_left_m, dtype=np.float64)
    right = np.array(lane_corridor.d_right_m, dtype=np.float64)
    margin_m = shaping.margin_m
    # Goal narrowing (a goal rectangle in one lane of a multi-lane road, USA_Lanker-1_3).
    if span is not None:
        entry, exit_, g_lo, g_hi = span
        reach_goal = profile.half_width_m + margin_m
        taper = min(shaping.goal_taper_m, max(0.5 * (exit_ - entry), 1e-3))
        weight = np.clip((ref.s - entry) / taper, 0.0, 1.0)   # 0 before the entry, 1 from entry + taper on
        weight[ref.s > exit_] = 0.0
        new_left = np.minimum(left, g_hi + reach_goal)
        new_right = np.maximum(right, g_lo - reach_goal)
        ok = new_left - new_right >= profile.width_m + 2.0 * margin_m + 0.1
        weight[~ok] = 0.0
        left = (1.0 - weight) * left + weight * new_left
        right = (1.0 - weight) * right + weight * new_right
    # Start widening: an ego that starts across a lane edge must still have candidates that start where it is.
    s0, d0 = ref.project(float(start_xy[0]), float(start_xy[1]))
    reach = profile.half_width_m + margin_m + 0.05
    fade = np.clip(1.0 - (ref.s - (s0 + shaping.start_hold_m)) / shaping.start_fade_m, 0.0, 1.0)
    fade[ref.s < s0 - shaping.start_hold_m] = 0.0
    left0, right0 = np.interp(s0, ref.s, left), np.interp(s0, ref.s, right)
    if d0 + reach > left0:  # only a side the ego's start actually sticks out of
        left = np.maximum(left, (1.0 - fade) * left + fade * (d0 + reach))
    if d0 - reach < right0:
        right = np.minimum(right, (1.0 - fade) * right + fade * (d0 - reach))
    # Margin, keeping at least the ego's width plus 0.1 m where the lane is narrow.
    room = np.maximum(0.5 * ((left - right) - (profile.width_m + 0.1)), 0.0)  # spare per side
    margin = np.minimum(margin_m, room)
    return Corridor(ref, left - margin, right + margin)


def piecewise_constant_at(s_samples: np.ndarray, values: np.ndarray, s_m: float) -> float:
    """The value of the sample at or before arc length ``s_m`` [m] (no interpolation: a speed limit changes at
    a sign), the end values beyond the ends. ``s_samples`` (n,) increasing, ``values`` (n,)."""
    i = int(np.searchsorted(s_samples, float(s_m), side="right")) - 1
    return float(values[min(max(i, 0), values.shape[0] - 1)])


@dataclass(frozen=True, eq=False)
class PlanningContext:
    """The static planning context of one scenario for one ego profile (module docstring).

    Build it with :meth:`build` (computes the goal span and window and the planner corridor), the trainer's
    ``context_from_world`` or ``Recording.context()``; the constructor takes every field as given and checks
    that they fit together (ValueError naming the field).
    """

    name: str
    """Scenario id."""
    profile: str
    """Ego profile the context was built for (``"vehicle"`` or ``"pedestrian"``)."""
    dt_s: float
    """Scenario time step [s]: goal time steps and obstacle tracks count in it; one replayed cycle is one step."""
    reference_path: ReferencePath
    """The planner's reference path."""
    lane_corridor: Corridor
    """Lane (sidewalk) edge offsets on ``reference_path`` [m]: the observation's and the reward's corridor."""
    planner_corridor: Corridor
    """The corridor handed to ``Planner`` (``shape_planner_corridor``) [m]."""
    goal: GoalRegion
    """The goal, parsed once (``runtime/goal_region.py``)."""
    goal_s_m: float | None
    """The goal centre's projection on ``reference_path`` [m], None without a position goal."""
    goal_span: GoalSpan | None
    """The goal region's stretch of path and lateral extent (``goal_span_on_path``), None without one."""
    goal_window: GoalWindow | None
    """The goal as the goal approach sees it (``goal_window_for``), None without a position goal."""
    v_desired_mps: float
    """Desired speed [m/s]: the middle of the goal's velocity interval clipped to [0, v_max], else the profile's."""
    speed_limit_mps: np.ndarray
    """(n,) speed limit at each sample of ``reference_path.s`` [m/s] (MAX_SPEED signs, else the comfort speed)."""
    speed_limit_from_sign: np.ndarray
    """(n,) bool: ``speed_limit_mps`` comes from a traffic sign there."""
    tracks: ObstacleTracks
    """The other road users' tracks (empty for a live perception source)."""
    initial_state: EgoState
    """The ego at scenario step 0."""
    shaping: CorridorShaping
    """The corridor shaping ``planner_corridor`` was made with."""

    def __post_init__(self) -> None:
        for name, kind in (("reference_path", ReferencePath), ("lane_corridor", Corridor),
                           ("planner_corridor", Corridor), ("goal", GoalRegion), ("tracks", ObstacleTracks),
                           ("initial_state", EgoState), ("shaping", CorridorShaping)):
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"PlanningContext.{name} must be a {kind.__name__}, got "
                                 f"{type(getattr(self, name)).__name__}")
        if not (isinstance(self.name, str) and isinstance(self.profile, str)):
            raise ValueError("PlanningContext.name and profile must be strings")
        _number("PlanningContext.dt_s", self.dt_s, 0.0, math.inf, low_open=True)
        _number("PlanningContext.v_desired_mps", self.v_desired_mps, 0.0, math.inf)
        ref = self.reference_path
        for name in ("lane_corridor", "planner_corridor"):
            if getattr(self, name).reference_path is not ref:
                raise ValueError(f"PlanningContext.{name} must lie on PlanningContext.reference_path")
        n = ref.n_points
        limits, from_sign = self.speed_limit_mps, self.speed_limit_from_sign
        if not (isinstance(limits, np.ndarray) and limits.shape == (n,) and limits.dtype.kind == "f"
                and np.isfinite(limits).all() and np.all(limits > 0)):
            raise ValueError(f"PlanningContext.speed_limit_mps must be ({n},) finite floats > 0")
        if not (isinstance(from_sign, np.ndarray) and from_sign.shape == (n,) and from_sign.dtype.kind == "b"):
            raise ValueError(f"PlanningContext.speed_limit_from_sign must be ({n},) bool")
        has_goal = self.goal.has_position
        if (self.goal_s_m is not None) and not (has_goal and math.isfinite(self.goal_s_m)):
            raise ValueError("PlanningContext.goal_s_m must be a finite number with a position goal, else None")
        if self.goal_span is not None and not (has_goal and len(self.goal_span) == 4
                                               and all(math.isfinite(v) for v in self.goal_span)
                                               and self.goal_span[0] <= self.goal_span[1]):
            raise ValueError("PlanningContext.goal_span must be None or 4 finite numbers (entry <= exit) with a "
                             "position goal")
        if self.goal_window is not None and not isinstance(self.goal_window, GoalWindow):
            raise ValueError("PlanningContext.goal_window must be a GoalWindow or None")
        if (self.goal_window is None) != (self.goal_span is None):
            raise ValueError("PlanningContext.goal_window must be given exactly when goal_span is")
        if abs(self.tracks.dt_s - self.dt_s) > 1e-12:
            raise ValueError(f"PlanningContext.tracks.dt_s ({self.tracks.dt_s}) must be dt_s ({self.dt_s})")
        for arr in (limits, from_sign):
            arr.flags.writeable = False

    @classmethod
    def build(cls, *, name: str, profile: EgoProfile, dt_s: float, reference_path: ReferencePath,
              lane_corridor: Corridor, goal: GoalRegion, goal_s_m: float | None, v_desired_mps: float,
              tracks: ObstacleTracks, initial_state: EgoState, shaping: CorridorShaping,
              speed_limit_mps: np.ndarray | None = None,
              speed_limit_from_sign: np.ndarray | None = None) -> "PlanningContext":
        """A context from its raw parts: the goal span and window and the planner corridor are computed here
        (``goal_span_on_path``, ``goal_window_for``, ``shape_planner_corridor``). ``speed_limit_mps`` None:
        ``v_desired_mps`` everywhere (no sign)."""
        n = reference_path.n_points
        if speed_limit_mps is None:
            speed_limit_mps = np.full(n, float(v_desired_mps))
            speed_limit_from_sign = np.zeros(n, dtype=bool)
        elif speed_limit_from_sign is None:
            speed_limit_from_sign = np.zeros(n, dtype=bool)
        span = goal_span_on_path(reference_path, goal, goal_s_m)
        window = goal_window_for(goal, span, goal_s_m, dt_s)
        planner_corridor = shape_planner_corridor(reference_path, lane_corridor, span,
                                                  (initial_state.x_m, initial_state.y_m), profile, shaping)
        return cls(name=name, profile=profile.name, dt_s=float(dt_s), reference_path=reference_path,
                   lane_corridor=lane_corridor, planner_corridor=planner_corridor, goal=goal, goal_s_m=goal_s_m,
                   goal_span=span, goal_window=window, v_desired_mps=float(v_desired_mps),
                   speed_limit_mps=speed_limit_mps, speed_limit_from_sign=speed_limit_from_sign, tracks=tracks,
                   initial_state=initial_state, shaping=shaping)

    # ------------------------------------------------------------------ derived
    @property
    def goal_time_steps(self) -> tuple[int, int]:
        """The goal's time window [first, last] in scenario steps."""
        return self.goal.time_window

    @property
    def has_position_goal(self) -> bool:
        return self.goal.has_position

    @property
    def v_default_mps(self) -> float:
        """The speed asked for without a position goal [m/s]: the desired speed, capped by the goal's speed
        interval's top (when it has one; at least 0)."""
        velocity = self.goal.velocity_interval
        if velocity is None:
            return self.v_desired_mps
        return min(self.v_desired_mps, max(velocity[1], 0.0))

    @functools.cached_property
    def goal_circles(self) -> list[tuple[float, float, float]] | None:
        """``GoalRegion.bounding_circles`` of the goal, computed once."""
        return self.goal.bounding_circles()

    def speed_limit_at(self, s_m: float) -> float:
        """The speed limit [m/s] at arc length ``s_m``: the sample's at or before it (``piecewise_constant_at``)."""
        return piecewise_constant_at(self.reference_path.s, self.speed_limit_mps, s_m)


__all__ = ["PlanningContext", "CorridorShaping", "GoalSpan", "goal_span_on_path", "goal_window_for",
           "shape_planner_corridor", "piecewise_constant_at", "GOAL_SPAN_NEAR_M"]
