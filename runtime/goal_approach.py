"""Goal time windows: the speed and stop point that put the ego inside the goal region while its window is open.

numpy only (the device runs it, the environment calls it). A CommonRoad position goal is a region *and* a time
window (and sometimes a speed interval): passing through the region before the window opens, or reaching it
after it closed, is a miss. The planner tracks a target speed and may be given a stop position; this module
chooses both each cycle from where the ego is, how fast it goes and what the path ahead allows.

Travel time. ``travel_time`` estimates how long the ego needs to the region along the reference path at a
cruise speed: the speed profile is the cruise speed, lowered in bends to sqrt(a_lat / |kappa|) (a_lat: the
share of the comfort lateral acceleration that the planner's bend cap uses, PlannerConfig.curve_speed_share)
and joined by accelerating and braking at half the comfort a_max (a forward and a backward pass, both
vectorised as running minima of v^2 -/+ 2 a s). Without the bends an ego that slows for a turn arrived late
(USA_Lanker-1_2, USA_Peach-4_8).

Strategy per cycle (``GoalApproach.command``). The stretch is [entry + inset, exit - inset] of the goal's
projection on the path (inset: AIM_INSET_M or a quarter of the stretch); v_need is the lowest cruise speed (up
to v_max) whose travel time reaches it by the window's end less a slack (1 s or half the window):

* **inside while the window is open**: cruise (the goal check decides).
* **late** (v_need above the desired cruise speed): hurry, at the speed that arrives by the window's end less
  twice the slack (but not before its start plus the slack; v_max when even that is late); the planner's bend
  and following caps still apply. A window that is open already is late only when cruising would miss its end.
* **moving goal** (speed bottom > 0), not late: the lowest speed (up to cruise, at least v_need) that reaches
  the aim (the goal centre kept inside the stretch) as the window opens, so the ego is inside from before the
  window until well after its start: early and late by the same margins; close to the aim the target is
  raised to the speed bottom. (Timing the stretch's entry instead left no margin for a delay:
  OSC_PedestrianCollision-1_1 was held up by a pedestrian and missed its window by 0.3 m.)
* **early, standing allowed** (cruising would arrive before the window opens; no speed interval, or one whose
  bottom is <= 0): drive at cruise speed and stop at the aim (the goal centre kept inside the stretch): target
  min(cruise, sqrt(a_max (s_aim - s))) and stop position s_aim, which the planner treats as a standing car
  (its following cap brakes for it, prepare.follow_speed_cap); once at or past the aim, stop as soon as
  comfortable braking allows (s + v^2 / a_max) and wait there. Creeping to arrive just in time (the rule
  before) crept past the goal at a slow speed it did not hold (DEU_Schwetzingen-112_1).
* otherwise (on time): cruise.

With a speed interval, the top less 0.5 m/s (the planner tracks speed with a lag) holds in the region, not on
the way to it: the ego cruises there at its own speed, the target capped by the speed from which braking at
a_max / 2 reaches that top by the region's entry, and the travel-time estimates brake into the top at the
region (``travel_times``' top), so the late / on-time / early decision sees the slower arrival; the
planner also gets a speed limit (``speed_limit``) that keeps its end speeds below the top. Capping the cruise
speed by the top from the start crawled the whole approach at it: USA_US101-5_1 (a 3.1 m/s top, the goal 46 m
ahead of an ego at 8.4 m/s) slowed to 2.6 m/s at once and was 1.1 m short when the window closed. Goals
without a position use ``v_default`` capped by the speed interval's top.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: The aim stays this far inside the goal's stretch of path (or a quarter of it when shorter) [m].
AIM_INSET_M = 3.0
#: Share of the comfort a_max used for the travel-time estimate's speed changes and the approach braking.
APPROACH_ACCEL_SHARE = 0.5
#: Cruise speeds evaluated at once when searching the speed that arrives in time (GoalApproach._speed_for).
SPEED_GRID = 17
#: The speed limit handed to the planner stays this far below a goal's speed top [m/s] (speed_limit).
SPEED_TOP_MARGIN_MPS = 0.2


def travel_time(path_s: np.ndarray, path_kappa: np.ndarray, s0: float, s1: float, v0: float, v_cruise: float,
                a_lat: float, a: float, top: tuple[float, float] | None = None) -> float:
    """Time [s] to go from s0 to s1 [m] along the path at v_cruise, slower in bends (module docstring).

    path_s, path_kappa (n,): the path's samples. v0: the current speed [m/s]. a_lat: lateral acceleration for
    the bend speeds (<= 0: bends ignored) [m/s^2]; a: acceleration and braking [m/s^2]; top: (from [m], speed
    [m/s]), a speed top from that arc length on (a goal's, which holds from the region's entry: the ego brakes
    into it), None for none. inf when v_cruise <= 0 and s1 > s0; 0 when s1 <= s0.
    """
    return float(travel_times(path_s, path_kappa, s0, s1, v0, np.array([v_cruise], dtype=np.float64), a_lat, a,
                              top)[0])


def _speed_caps(path_s: np.ndarray, path_kappa: np.ndarray, s0: float, s1: float, v_cruise: np.ndarray,
                a_lat: float, top: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The stretch [s0, s1] as samples s (n,) (its ends and the path's samples between, and top's start when it
    lies inside) and the squared speed caps (m, n): each cruise speed, lowered in bends to a_lat / |kappa|
    (a_lat <= 0: bends ignored) and from top's start on to its speed."""
    i0 = int(np.searchsorted(path_s, s0, side="right"))
    i1 = int(np.searchsorted(path_s, s1, side="left"))
    s = np.concatenate(([s0], path_s[i0:i1], [s1]))
    if top is not None and s0 < top[0] < s1:
        at = int(np.searchsorted(s, top[0]))
        s = np.concatenate((s[:at], [top[0]], s[at:]))
    cap2 = np.broadcast_to((v_cruise * v_cruise)[:, None], (v_cruise.shape[0], s.shape[0]))
    if a_lat > 0.0:
        k = np.abs(np.interp(s, path_s, path_kappa))
        cap2 = np.minimum(cap2, (a_lat / np.maximum(k, 1e-9))[None, :])
    if top is not None:
        cap2 = np.where((s >= top[0])[None, :], np.minimum(cap2, top[1] * top[1]), cap2)
    return s, cap2


def _forward_bound(s: np.ndarray, cap2: np.ndarray, v0: float, a: float) -> np.ndarray:
    """Squared speeds (m, n) reachable from v0 at s[0] accelerating at a under the caps:
    v_i^2 <= min(v0^2 + 2 a (s_i - s0), min_{j <= i} cap_j^2 + 2 a (s_i - s_j))."""
    return np.minimum(np.minimum.accumulate(cap2 - 2.0 * a * s, axis=1) + 2.0 * a * s,
                      v0 * v0 + 2.0 * a * (s - s[0]))


def travel_times(path_s: np.ndarray, path_kappa: np.ndarray, s0: float, s1: float, v0: float,
                 v_cruise: np.ndarray, a_lat: float, a: float, top: tuple[float, float] | None = None) -> np.ndarray:
    """``travel_time`` for several cruise speeds v_cruise (m,) at once (one pass over the path, (m, n))."""
    v_cruise = np.asarray(v_cruise, dtype=np.float64)
    if not s1 > s0:
        return np.zeros(v_cruise.shape)
    s, cap2 = _speed_caps(path_s, path_kappa, s0, s1, v_cruise, a_lat, top)
    a = max(a, 1e-3)
    fwd = _forward_bound(s, cap2, v0, a)
    # backward: v_i^2 <= min_{j >= i} cap_j^2 + 2 a (s_j - s_i)  (braking into the next bend)
    bwd = np.minimum.accumulate((cap2 + 2.0 * a * s)[:, ::-1], axis=1)[:, ::-1] - 2.0 * a * s
    v = np.sqrt(np.maximum(np.minimum(fwd, bwd), 0.0))
    seg = np.diff(s)
    v_mid = 0.5 * (v[:, 1:] + v[:, :-1])
    out = np.sum(seg / np.maximum(v_mid, 1e-3), axis=1)
    out[~(v_cruise > 0.0)] = np.inf
    return out


def reach_within_limits(path_s: np.ndarray, path_kappa: np.ndarray, s0: float, entry: float, exit_: float,
                        v0: float, v_max: float, a_lat: float, a: float) -> tuple[float, float]:
    """What the ego can do at best along the path: (earliest time [s] to the goal's entry, the highest speed
    [m/s] it can have anywhere in [entry, exit]).

    The best case within the given limits (v_max, lateral acceleration a_lat in bends, a for speeding up and
    braking into bends), from s0 at v0: ``travel_time`` at v_max for the time, the forward pass alone (full
    acceleration, the bend speeds as caps) for the speed. A goal whose window closes before the earliest time,
    or whose speed interval starts above the highest speed, cannot be reached by any trajectory within those
    limits along this path: ``mhhtof evaluate`` reports it as out of reach (its evidence, not a planner
    failure). Heading intervals are not checked here.
    """
    t_min = travel_time(path_s, path_kappa, s0, entry, v0, v_max, a_lat, a)
    if not exit_ > s0:
        return t_min, v0
    s, cap2 = _speed_caps(path_s, path_kappa, s0, exit_, np.array([float(v_max)]), a_lat)
    fwd = _forward_bound(s, cap2, v0, max(a, 1e-3))[0]
    inside = s >= entry
    v_top = float(np.sqrt(max(float(fwd[inside].max()), 0.0))) if inside.any() else v0
    return t_min, v_top


@dataclass(frozen=True)
class GoalWindow:
    """A position goal as the approach sees it: its stretch of path, its time window, its speed interval."""

    entry_m: float
    """Where the goal region starts along the path [m]."""
    exit_m: float
    """Where it ends [m]."""
    centre_m: float
    """The goal centre's projection on the path [m] (the aim when standing is allowed)."""
    t_start_s: float
    """The window's first moment [s] (scenario time)."""
    t_end_s: float
    """Its last moment [s]."""
    v_lo_mps: float | None = None
    """The speed interval's bottom [m/s], None without one."""
    v_hi_mps: float | None = None
    """Its top [m/s], None without one."""

    @property
    def may_stand(self) -> bool:
        return self.v_lo_mps is None or self.v_lo_mps <= 0.0


@dataclass(frozen=True)
class GoalApproach:
    """The target speed and stop point of each cycle for one goal (module docstring)."""

    v_max_mps: float
    v_cruise_mps: float
    a_max_mps2: float
    a_lat_mps2: float
    """Lateral acceleration for the bend speeds of the travel-time estimate (0 = ignore bends) [m/s^2]."""
    length_m: float

    def command(self, goal: GoalWindow | None, path_s: np.ndarray, path_kappa: np.ndarray, s: float, v: float,
                t: float, v_default: float) -> tuple[float, float | None, str]:
        """(target speed [m/s], stop position [m] or None, the case: "free", "late", "stand", "timed", "cruise").

        goal None: no position goal (v_default, capped by nothing else).
        """
        if goal is None:
            return float(min(v_default, self.v_max_mps)), None, "free"
        inset = min(AIM_INSET_M, 0.25 * (goal.exit_m - goal.entry_m))
        lo, hi = goal.entry_m + inset, goal.exit_m - inset
        aim = min(max(goal.centre_m, lo), hi)
        v_cruise = self.v_cruise_mps
        v_top = self.v_max_mps
        top = None                             # the goal's speed top from its entry (the travel times brake into it)
        if goal.v_hi_mps is not None:
            v_lo = max(goal.v_lo_mps or 0.0, 0.0)
            v_top = max(min(goal.v_hi_mps - 0.5, self.v_max_mps), 0.5 * (v_lo + min(goal.v_hi_mps, self.v_max_mps)),
                        0.0)
            top = (goal.entry_m, v_top)
            if s >= goal.entry_m:              # the top holds in the region, not on the way to it
                v_cruise = min(v_cruise, v_top)
        a = APPROACH_ACCEL_SHARE * self.a_max_mps2
        slack = min(1.0, 0.5 * (goal.t_end_s - goal.t_start_s))
        stop = None
        inside_open = s >= lo and goal.t_start_s - 1e-9 <= t <= goal.t_end_s + 1e-9
        # the lowest cruise speed (up to v_max) that still reaches the stretch by the window's end less the slack
        v_max = self.v_max_mps
        # the arrival times at the stretch of the cruise speeds 0 .. v_max, once: v_need and the hurry speed
        # both read them
        to_stretch = None if inside_open else self._arrival_times(0.0, v_max, path_s, path_kappa, s, lo, v, t, a, top)
        v_need = 0.0 if to_stretch is None else _lowest_in_time(*to_stretch, goal.t_end_s - slack)
        if to_stretch is None:
            case, target = "cruise", v_cruise  # inside while the window is open: the goal check decides
        elif v_need > v_cruise:                # hurry, no faster than needed (the planner's caps still apply),
            t_want = max(goal.t_start_s + slack, goal.t_end_s - 2.0 * slack)   # keeping a margin for delays
            case, target = "late", max(v_need, _lowest_in_time(*to_stretch, t_want))
        elif not goal.may_stand:             # a moving goal: at the aim as the window opens, never late
            v_aim = self._speed_for(goal.t_start_s + slack, 0.0, v_cruise, path_s, path_kappa, s, aim, v, t, a,
                                    top)
            case, target = "timed", max(v_need, v_aim)
        elif t + travel_time(path_s, path_kappa, s, lo, v, v_cruise, self.a_lat_mps2, a, top) < goal.t_start_s:
            case = "stand"                     # early: drive there, stop at the aim and wait
            remaining = aim - s
            if remaining > 0.5:
                target = min(v_cruise, math.sqrt(2.0 * a * remaining))
                stop = aim
            else:                              # at or past the aim: stop as soon as comfortable
                target = 0.0
                stop = max(s + v * v / (2.0 * a), s + 0.05)
        else:
            case, target = "cruise", v_cruise
        if goal.v_hi_mps is not None:
            remaining = max(aim - s, 0.0)
            to_entry = max(goal.entry_m - s, 0.0)
            target = min(target, math.sqrt(v_top * v_top + 2.0 * a * to_entry))
            if case != "stand" and goal.v_lo_mps is not None and goal.v_lo_mps > 0.0 \
                    and remaining < 2.0 * self.length_m + target:
                target = max(target, min(goal.v_lo_mps, self.v_max_mps))
        return float(min(max(target, 0.0), self.v_max_mps)), stop, case

    def speed_limit(self, goal: GoalWindow | None, s: float) -> float | None:
        """The speed limit [m/s] that keeps a goal's speed top (None without one): its top less
        SPEED_TOP_MARGIN_MPS in and after the stretch, before it the speed from which braking at a_max / 2
        gets there. The planner's grid end speeds stay below it (Planner.plan's v_limit_mps): the target speed
        alone overshot the top by a grid step (ZAM_Tjunction-1_100: 7.55 m/s in a goal whose top is 7.48)."""
        if goal is None or goal.v_hi_mps is None:
            return None
        top = max(goal.v_hi_mps - SPEED_TOP_MARGIN_MPS, 0.0)
        remaining = max(goal.entry_m - s, 0.0)
        return float(math.sqrt(top * top + 2.0 * APPROACH_ACCEL_SHARE * self.a_max_mps2 * remaining))

    def _arrival_times(self, v_lo: float, v_hi: float, path_s: np.ndarray, path_kappa: np.ndarray, s: float,
                       s_in: float, v: float, t: float, a: float,
                       top: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(SPEED_GRID cruise speeds from v_lo to v_hi, the scenario time each reaches s_in at): one pass of
        ``travel_times``. The last speed is v_hi exactly (np.linspace's end point), and each row is computed as
        it would be alone, so its time is ``travel_time`` at v_hi to the last bit."""
        speeds = np.linspace(v_lo, v_hi, SPEED_GRID)
        return speeds, t + travel_times(path_s, path_kappa, s, s_in, v, speeds, self.a_lat_mps2, a, top)

    def _speed_for(self, t_want: float, v_lo: float, v_hi: float, path_s: np.ndarray, path_kappa: np.ndarray,
                   s: float, s_in: float, v: float, t: float, a: float,
                   top: tuple[float, float] | None = None) -> float:
        """The lowest cruise speed in [v_lo, v_hi] that reaches s_in by t_want (v_hi when none does)."""
        return _lowest_in_time(*self._arrival_times(v_lo, v_hi, path_s, path_kappa, s, s_in, v, t, a, top), t_want)


def _lowest_in_time(speeds: np.ndarray, times: np.ndarray, t_want: float) -> float:
    """The lowest of ``speeds`` (rising) whose arrival ``times`` (falling as the speed rises) is by t_want, the top
    speed when even it is late; interpolated between the two speeds that bracket t_want."""
    if times[-1] > t_want:
        return float(speeds[-1])               # even the top speed is late
    ok = np.nonzero(times <= t_want)[0]
    if ok.size == 0:
        return float(speeds[-1])
    i = int(ok[0])
    if i == 0 or not math.isfinite(times[i - 1]):
        return float(speeds[i])
    share = (times[i - 1] - t_want) / max(times[i - 1] - times[i], 1e-12)   # time ~ linear over a bracket
    return float(speeds[i - 1] + share * (speeds[i] - speeds[i - 1]))


__all__ = ["GoalApproach", "GoalWindow", "travel_time", "travel_times", "SPEED_GRID", "AIM_INSET_M", "APPROACH_ACCEL_SHARE",
           "SPEED_TOP_MARGIN_MPS"]
