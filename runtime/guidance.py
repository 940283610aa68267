"""Guidance mapping (SPEC §15): the chosen trajectory -> what the belt and the earpiece tell the wearer.

Three channels, each with its own dwell:

- **heading**: the heading error from the ego's heading to the point of the chosen trajectory at the look-ahead
  distance max(lookahead_min_m, lookahead_time_s * v) (arc length along the trajectory) -> the tactor of an
  N-tactor belt that points there and an intensity 0..3 from |error|. Belt convention: tactor 0 at the front,
  indices counter-clockwise seen from above (for N = 8: 2 is the left side, 4 the back, 6 the right side), so
  a positive (left) error gives an index in 1 .. N/2 - 1 and a right one in N/2 + 1 .. N - 1. A tactor keeps
  its sector ``tactor_hysteresis_deg`` beyond the sector edge (a heading error on a boundary does not
  alternate). A trajectory that stays within ``min_point_distance_m`` of the ego (standing) has no heading:
  tactor ``NO_TACTOR`` (255), intensity 0.
- **speed**: GO / KEEP / SLOW / STOP from the planned speeds: STOP when the plan stands (speed below
  ``stop_speed_mps``) ``stop_within_s`` from now; SLOW when it ends ``speed_change_mps`` slower than now or
  ``slow_share`` of the current speed slower (a creeping approach to a stop), brakes harder than
  ``accel_threshold_mps2`` on average over the next ``cue_window_s``, or stops later within the horizon; GO
  when it ends ``speed_change_mps`` faster or accelerates that hard; else KEEP.
- **hazard** 0..3: the larger of a level from the chosen trajectory's ego risk (``risk_levels``) and one from
  the time to collision of the ego going on at its current speed and heading (``ttc_levels_s``) against the
  obstacle predictions (the ego's covering circles against each obstacle's rectangle, first predicted step
  with a contact). An emergency answer of the planner is hazard 3.

Dwell (SPEC §15): a channel's output changes only after it has held for ``dwell_s``, except a rise in hazard
and a change to STOP, which go out at once. An earcon id goes out when the hazard rises (``EARCON_HAZARD``
by level) or STOP begins (``EARCON_STOP``, which wins when both happen); the id stays in the commands for
``earcon_hold_s`` (the device plays an id once when it changes, so a lost frame does not lose the earcon),
then 0. The fault answers (:meth:`GuidanceMapper.stop`, :meth:`GuidanceMapper.hold`) bypass the dwell.

Every command carries ``validity_ms``: the device's watchdog turns the motors off that long after receipt
unless a newer command comes. A held command (:meth:`GuidanceMapper.hold`) carries only what is left of the
held one's validity, so holding never extends a cue.

Two clocks. The dwell and the earcon hold run on the cue clock ``now_ns``: the time of the world the cues
describe (the loop passes its cycle time, so a replay run faster than real time gives the same cues as one in
real time). The validity runs on the wall clock ``wall_ns`` (``perf_counter_ns``; the device's watchdog is
real time); it defaults to ``now_ns`` where a caller has one clock.

Hot path: :meth:`GuidanceMapper.update` reads the trajectory and the obstacle arrays and writes the cue into
preallocated fields; the time to collision is a Numba kernel of this module (cached like the planner's; it
calls no other kernel, so its cache entry depends on this file alone). Nothing is allocated but the Cue tuple.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from mhhtof.firmware_io.messages_generated import Guidance, SpeedCue
from mhhtof.runtime.kernels._jit import JIT, njit

#: Tactor index meaning "no tactor" (the protocol's 255; firmware_io.device_model.NO_TACTOR).
NO_TACTOR = 255
#: Earcon ids (0 = none): one per hazard level 1..3, and one for STOP.
EARCON_NONE = 0
EARCON_HAZARD: tuple[int, int, int, int] = (0, 1, 2, 3)
EARCON_STOP = 4

# PlanResult.trajectory columns [t, x, y, theta, v, a, kappa, yaw_rate] (runtime/planner.py)
_T, _X, _Y, _TH, _V = 0, 1, 2, 3, 4


def _check_levels(name: str, values: tuple[float, ...], increasing: bool) -> None:
    if len(values) != 3 or not all(isinstance(v, (int, float)) and math.isfinite(v) and v > 0 for v in values):
        raise ValueError(f"GuidanceConfig.{name} must be three finite numbers > 0, got {values!r}")
    ordered = all(a < b for a, b in zip(values, values[1:])) if increasing else \
        all(a > b for a, b in zip(values, values[1:]))
    if not ordered:
        raise ValueError(f"GuidanceConfig.{name} must be strictly {'increasing' if increasing else 'decreasing'}, "
                         f"got {values!r}")


@dataclass(frozen=True)
class GuidanceConfig:
    """Settings of the guidance mapping (SPEC §15; see the module docstring)."""

    tactor_count: int = 8
    """Tactors on the belt, 1..32 (SPEC §15 default 8)."""
    lookahead_min_m: float = 1.5
    """Shortest look-ahead distance [m]."""
    lookahead_time_s: float = 1.5
    """Look-ahead time: the distance is max(lookahead_min_m, lookahead_time_s * v) [s]."""
    intensity_thresholds_deg: tuple[float, float, float] = (10.0, 30.0, 60.0)
    """|heading error| at or above which the intensity is 1, 2, 3 [deg] (below the first: 0)."""
    tactor_hysteresis_deg: float = 5.0
    """A tactor keeps its sector this far beyond the sector's edge [deg]."""
    min_point_distance_m: float = 0.3
    """A look-ahead point closer than this to the ego gives no heading (NO_TACTOR) [m]."""
    stop_speed_mps: float = 0.1
    """Planned speeds below this count as standing [m/s]."""
    stop_within_s: float = 1.0
    """STOP when the plan stands this long from now [s]."""
    speed_change_mps: float = 0.2
    """End speed this much below / above the current speed gives SLOW / GO [m/s]."""
    slow_share: float = 0.15
    """End speed below (1 - slow_share) x the current speed gives SLOW [-] (in (0, 1))."""
    accel_threshold_mps2: float = 0.15
    """Mean planned acceleration over cue_window_s below minus / above plus this gives SLOW / GO [m/s^2]."""
    cue_window_s: float = 1.0
    """Window of the mean planned acceleration [s]."""
    ttc_levels_s: tuple[float, float, float] = (6.0, 4.0, 2.0)
    """Time to collision at or below which the hazard is 1, 2, 3 [s] (strictly decreasing)."""
    risk_levels: tuple[float, float, float] = (3e-3, 1e-2, 3e-2)
    """Ego risk of the chosen trajectory at or above which the hazard is 1, 2, 3 [-] (strictly increasing)."""
    dwell_s: float = 0.5
    """A channel's cue changes only after it has held this long, except a hazard rise or STOP [s]."""
    earcon_hold_s: float = 0.5
    """An earcon id stays in the commands this long [s]."""
    validity_ms: int = 300
    """Validity of every fresh command [ms] (three cycles at 10 Hz: one lost frame does not cut the motors)."""

    def __post_init__(self) -> None:
        if not (isinstance(self.tactor_count, int) and 1 <= self.tactor_count <= 32):
            raise ValueError(f"GuidanceConfig.tactor_count must be an int in 1..32, got {self.tactor_count!r}")
        for name in ("lookahead_min_m", "lookahead_time_s", "min_point_distance_m", "stop_speed_mps",
                     "stop_within_s", "speed_change_mps", "accel_threshold_mps2", "cue_window_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"GuidanceConfig.{name} must be a finite number > 0, got {value!r}")
        for name in ("tactor_hysteresis_deg", "dwell_s", "earcon_hold_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"GuidanceConfig.{name} must be a finite number >= 0, got {value!r}")
        if not (isinstance(self.slow_share, (int, float)) and 0.0 < self.slow_share < 1.0):
            raise ValueError(f"GuidanceConfig.slow_share must be a number in (0, 1), got {self.slow_share!r}")
        if self.tactor_hysteresis_deg >= 180.0 / self.tactor_count:
            raise ValueError("GuidanceConfig.tactor_hysteresis_deg must be below half a sector "
                             f"({180.0 / self.tactor_count:g} deg for {self.tactor_count} tactors)")
        _check_levels("intensity_thresholds_deg", self.intensity_thresholds_deg, increasing=True)
        _check_levels("ttc_levels_s", self.ttc_levels_s, increasing=False)
        _check_levels("risk_levels", self.risk_levels, increasing=True)
        if not (isinstance(self.validity_ms, int) and 1 <= self.validity_ms <= 0xFFFF):
            raise ValueError(f"GuidanceConfig.validity_ms must be an int in 1..65535, got {self.validity_ms!r}")

    @classmethod
    def for_profile(cls, name: str, **overrides: object) -> "GuidanceConfig":
        """Defaults for ``"pedestrian"`` (the above) or ``"vehicle"`` (car speeds: a longer look-ahead time
        scale is not needed, but hazards come sooner at 8 m/s, so the time-to-collision levels are 4/2.5/1.2 s
        and a speed change of 0.5 m/s counts)."""
        fields: dict[str, object] = {}
        if name == "vehicle":
            fields.update(lookahead_min_m=5.0, ttc_levels_s=(4.0, 2.5, 1.2), speed_change_mps=0.5,
                          accel_threshold_mps2=0.4, stop_speed_mps=0.3)
        elif name != "pedestrian":
            raise ValueError(f"GuidanceConfig.for_profile: profile must be 'pedestrian' or 'vehicle', got {name!r}")
        fields.update(overrides)
        return cls(**fields)  # type: ignore[arg-type]


class Cue(NamedTuple):
    """One guidance command's content (without the counter and time)."""

    tactor_index: int
    intensity: int
    speed_cue: int
    hazard: int
    earcon_id: int
    validity_ms: int


# ------------------------------------------------------------------------------------------ pure mappings
def wrap_angle(angle_rad: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def lookahead_point(trajectory: np.ndarray, distance_m: float) -> tuple[float, float, float]:
    """(x, y, arc length reached) of the point ``distance_m`` along the trajectory's (x, y) from row 0
    (linear between rows; the last row when the trajectory is shorter). trajectory (n, >=3) [t, x, y, ...]."""
    x0 = float(trajectory[0, _X])
    y0 = float(trajectory[0, _Y])
    travelled = 0.0
    px, py = x0, y0
    for i in range(1, trajectory.shape[0]):
        qx = float(trajectory[i, _X])
        qy = float(trajectory[i, _Y])
        seg = math.hypot(qx - px, qy - py)
        if travelled + seg >= distance_m and seg > 0.0:
            w = (distance_m - travelled) / seg
            return px + w * (qx - px), py + w * (qy - py), distance_m
        travelled += seg
        px, py = qx, qy
    return px, py, travelled


def tactor_for(error_rad: float, tactor_count: int, previous: int = NO_TACTOR, hysteresis_rad: float = 0.0) -> int:
    """The tactor whose sector holds the heading error (tactor 0 at the front, counter-clockwise); ``previous``
    is kept while the error lies within its sector widened by ``hysteresis_rad`` on each side."""
    sector = 2.0 * math.pi / tactor_count
    if previous != NO_TACTOR and 0 <= previous < tactor_count:
        off = wrap_angle(error_rad - previous * sector)
        if abs(off) <= 0.5 * sector + hysteresis_rad:
            return previous
    return int(round(wrap_angle(error_rad) / sector)) % tactor_count


def level_at_or_above(value: float, thresholds: tuple[float, float, float]) -> int:
    """0..3: how many of the increasing thresholds ``value`` reaches."""
    level = 0
    for t in thresholds:
        if value >= t:
            level += 1
    return level


def level_at_or_below(value: float, thresholds: tuple[float, float, float]) -> int:
    """0..3: how many of the decreasing thresholds ``value`` is at or below."""
    level = 0
    for t in thresholds:
        if value <= t:
            level += 1
    return level


def speed_cue_for(trajectory: np.ndarray, config: GuidanceConfig) -> int:
    """GO / KEEP / SLOW / STOP from the planned speeds (module docstring). trajectory (n, >=5) rows at a fixed
    dt [t, x, y, theta, v, ...]."""
    n = trajectory.shape[0]
    dt = float(trajectory[1, _T] - trajectory[0, _T]) if n > 1 else 0.1
    if not dt > 0.0:
        dt = 0.1
    v0 = float(trajectory[0, _V])
    v_end = float(trajectory[n - 1, _V])
    i_stop = min(int(round(config.stop_within_s / dt)), n - 1)
    if float(trajectory[i_stop, _V]) < config.stop_speed_mps:
        return int(SpeedCue.STOP)
    i_win = max(min(int(round(config.cue_window_s / dt)), n - 1), 1)
    a_mean = (float(trajectory[i_win, _V]) - v0) / (i_win * dt)
    stops_later = False
    for i in range(i_stop, n):
        if float(trajectory[i, _V]) < config.stop_speed_mps:
            stops_later = True
            break
    if (v_end < v0 - config.speed_change_mps or v_end < (1.0 - config.slow_share) * v0
            or a_mean < -config.accel_threshold_mps2 or stops_later):
        return int(SpeedCue.SLOW)
    if v_end > v0 + config.speed_change_mps or a_mean > config.accel_threshold_mps2:
        return int(SpeedCue.GO)
    return int(SpeedCue.KEEP)


@njit(**JIT)
def _first_contact_step(x: float, y: float, cos_e: float, sin_e: float, v: float, dt_s: float,
                        offsets: np.ndarray, radius: float, states: np.ndarray, half_length: np.ndarray,
                        half_width: np.ndarray, valid: np.ndarray) -> int:
    """The first step k at which a covering circle (centre x + (off + v k dt)(cos_e, sin_e), radius) overlaps an
    obstacle's rectangle (states[j, k] = [x, y, theta, ...], half sizes), -1 when none does. Exact
    circle-to-rectangle distance in the obstacle's frame; stops at the first contact."""
    n_obs = states.shape[0]
    n = states.shape[1]
    for k in range(n):
        travelled = v * k * dt_s
        for j in range(n_obs):
            if not valid[j, k]:
                continue
            ox = states[j, k, 0]
            oy = states[j, k, 1]
            co = np.cos(states[j, k, 2])
            so = np.sin(states[j, k, 2])
            for i in range(offsets.shape[0]):
                along = offsets[i] + travelled
                dx = x + along * cos_e - ox
                dy = y + along * sin_e - oy
                qx = abs(co * dx + so * dy) - half_length[j]
                qy = abs(-so * dx + co * dy) - half_width[j]
                outside = np.sqrt(max(qx, 0.0) ** 2 + max(qy, 0.0) ** 2)
                if outside + min(max(qx, qy), 0.0) <= radius:
                    return k
    return -1


class TimeToCollision:
    """Time to collision [s] of the ego going on at its current speed and heading, against obstacle predictions.

    The ego's covering circles (offsets along its heading, one radius) move at constant velocity; each obstacle
    is its rectangle at its predicted pose. The answer is the first predicted step k (t = k dt) at which some
    circle overlaps some obstacle (exact circle-to-rectangle distance), inf when none does within the
    predictions. A Numba kernel (``_first_contact_step``; no allocation, stops at the first contact).
    """

    def __init__(self, circle_offsets_m: tuple[float, ...], radius_m: float) -> None:
        self.offsets = np.ascontiguousarray(circle_offsets_m, dtype=np.float64)
        self.radius_m = float(radius_m)

    def __call__(self, x: float, y: float, theta: float, v: float, states: np.ndarray, half_length: np.ndarray,
                 half_width: np.ndarray, valid: np.ndarray, dt_s: float) -> float:
        """states (K, n, >=3) float64 [x, y, theta, ...] at t = k dt_s; half sizes (K,); valid (K, n) bool."""
        if states.shape[0] == 0:
            return math.inf
        k = _first_contact_step(float(x), float(y), math.cos(theta), math.sin(theta), float(v), float(dt_s),
                                self.offsets, self.radius_m, states, half_length, half_width, valid)
        return math.inf if k < 0 else k * dt_s


# ------------------------------------------------------------------------------------------ the mapper
class GuidanceMapper:
    """Trajectory -> cue, with the dwell and escalation of SPEC §15. One per loop; ``reset`` per run.

    After :meth:`update`, :meth:`stop` or :meth:`hold` the current command is in the fields ``tactor_index``,
    ``intensity``, ``speed_cue``, ``hazard``, ``earcon_id``, ``validity_ms``; the proposal before the dwell in
    ``proposed_*`` and the raw measures in ``heading_error_rad``, ``ttc_s``.
    """

    def __init__(self, config: GuidanceConfig, circle_offsets_m: tuple[float, ...] = (0.0,),
                 radius_m: float = 0.35) -> None:
        if not isinstance(config, GuidanceConfig):
            raise ValueError(f"config must be a GuidanceConfig, got {type(config).__name__}")
        self.config = config
        self._ttc = TimeToCollision(circle_offsets_m, radius_m)
        self._dwell_ns = int(config.dwell_s * 1e9)
        self._earcon_hold_ns = int(config.earcon_hold_s * 1e9)
        self._hyst = math.radians(config.tactor_hysteresis_deg)
        self._thr = tuple(math.radians(d) for d in config.intensity_thresholds_deg)
        self.reset()

    def reset(self) -> None:
        """Forget every held cue (a new run): the next update's proposal goes out as it is."""
        self.started = False
        self.tactor_index = NO_TACTOR
        self.intensity = 0
        self.speed_cue = int(SpeedCue.STOP)
        self.hazard = 0
        self.earcon_id = EARCON_NONE
        self.validity_ms = self.config.validity_ms
        self.made_ns = 0
        """Wall clock [ns] when the current command was made (fresh, not held)."""
        self._heading_since = 0
        self._speed_since = 0
        self._hazard_since = 0
        self._earcon_until = 0
        self.proposed_tactor = NO_TACTOR
        self.proposed_intensity = 0
        self.proposed_speed = int(SpeedCue.STOP)
        self.proposed_hazard = 0
        self.heading_error_rad = math.nan
        self.ttc_s = math.inf

    # -- proposal ---------------------------------------------------------------------------------------------
    def propose(self, trajectory: np.ndarray, ego_theta_rad: float, ego_risk: float, emergency: bool,
                obstacle_states: np.ndarray, obstacle_half_length: np.ndarray, obstacle_half_width: np.ndarray,
                obstacle_valid: np.ndarray, dt_s: float) -> None:
        """The cue the trajectory asks for, before the dwell, into ``proposed_*``.

        trajectory (n, 8) PlanResult.trajectory (row 0 = now); ego_theta_rad: the ego's measured heading;
        ego_risk: the chosen trajectory's; emergency: an emergency answer (hazard 3); obstacle arrays as
        :class:`TimeToCollision` takes them (the predictions the planner got).
        """
        cfg = self.config
        v = max(float(trajectory[0, _V]), 0.0)
        distance = max(cfg.lookahead_min_m, cfg.lookahead_time_s * v)
        px, py, _ = lookahead_point(trajectory, distance)
        x0 = float(trajectory[0, _X])
        y0 = float(trajectory[0, _Y])
        if math.hypot(px - x0, py - y0) < cfg.min_point_distance_m:
            self.heading_error_rad = math.nan
            self.proposed_tactor = NO_TACTOR
            self.proposed_intensity = 0
        else:
            error = wrap_angle(math.atan2(py - y0, px - x0) - ego_theta_rad)
            self.heading_error_rad = error
            self.proposed_tactor = tactor_for(error, cfg.tactor_count, self.proposed_tactor, self._hyst)
            self.proposed_intensity = level_at_or_above(abs(error), self._thr)  # type: ignore[arg-type]
        self.proposed_speed = speed_cue_for(trajectory, cfg)
        ttc = self._ttc(x0, y0, ego_theta_rad, v, obstacle_states, obstacle_half_length, obstacle_half_width,
                        obstacle_valid, dt_s)
        self.ttc_s = ttc
        risk = float(ego_risk) if math.isfinite(ego_risk) else 0.0
        hazard = max(level_at_or_below(ttc, cfg.ttc_levels_s), level_at_or_above(risk, cfg.risk_levels))
        self.proposed_hazard = 3 if emergency else hazard

    # -- the dwell ------------------------------------------------------------------------------------------
    def apply(self, now_ns: int, wall_ns: int | None = None) -> Cue:
        """The command for now: the proposal through the dwell and escalation rules (module docstring).
        now_ns: the cue clock; wall_ns: the wall clock (default now_ns)."""
        cfg = self.config
        dwell = self._dwell_ns
        tactor, intensity = self.proposed_tactor, self.proposed_intensity
        speed, hazard = self.proposed_speed, self.proposed_hazard
        earcon_event = EARCON_NONE
        if not self.started:
            self.started = True
            self.tactor_index, self.intensity, self.speed_cue, self.hazard = tactor, intensity, speed, hazard
            self._heading_since = self._speed_since = self._hazard_since = now_ns
            if speed == SpeedCue.STOP:
                earcon_event = EARCON_STOP
            elif hazard > 0:
                earcon_event = EARCON_HAZARD[hazard]
        else:
            if (tactor != self.tactor_index or intensity != self.intensity) and \
                    now_ns - self._heading_since >= dwell:
                self.tactor_index, self.intensity = tactor, intensity
                self._heading_since = now_ns
            if speed != self.speed_cue:
                if speed == SpeedCue.STOP:            # escalation: at once
                    self.speed_cue = speed
                    self._speed_since = now_ns
                    earcon_event = EARCON_STOP
                elif now_ns - self._speed_since >= dwell:
                    self.speed_cue = speed
                    self._speed_since = now_ns
            if hazard > self.hazard:                  # escalation: at once
                self.hazard = hazard
                self._hazard_since = now_ns
                if earcon_event == EARCON_NONE:
                    earcon_event = EARCON_HAZARD[hazard]
            elif hazard < self.hazard and now_ns - self._hazard_since >= dwell:
                self.hazard = hazard
                self._hazard_since = now_ns
        self._set_earcon(earcon_event, now_ns)
        self.validity_ms = cfg.validity_ms
        self.made_ns = now_ns if wall_ns is None else wall_ns
        return self.cue()

    def update(self, now_ns: int, trajectory: np.ndarray, ego_theta_rad: float, ego_risk: float, emergency: bool,
               obstacle_states: np.ndarray, obstacle_half_length: np.ndarray, obstacle_half_width: np.ndarray,
               obstacle_valid: np.ndarray, dt_s: float, wall_ns: int | None = None) -> Cue:
        """:meth:`propose` then :meth:`apply`."""
        self.propose(trajectory, ego_theta_rad, ego_risk, emergency, obstacle_states, obstacle_half_length,
                     obstacle_half_width, obstacle_valid, dt_s)
        return self.apply(now_ns, wall_ns)

    # -- fault answers (no dwell) -------------------------------------------------------------------------------
    def stop(self, now_ns: int, hazard: int = 3, wall_ns: int | None = None) -> Cue:
        """STOP now, no tactor, hazard at least ``hazard``, the STOP earcon when STOP begins; a fresh validity.
        now_ns: the cue clock; wall_ns: the wall clock (default now_ns)."""
        began = not self.started or self.speed_cue != SpeedCue.STOP
        self.started = True
        if self.tactor_index != NO_TACTOR or self.intensity != 0:
            self._heading_since = now_ns
        self.tactor_index = NO_TACTOR
        self.intensity = 0
        if began:
            self._speed_since = now_ns
        self.speed_cue = int(SpeedCue.STOP)
        if hazard > self.hazard:
            self.hazard = int(hazard)
            self._hazard_since = now_ns
        # the next proposal starts from here (no stale hysteresis)
        self.proposed_tactor, self.proposed_intensity = NO_TACTOR, 0
        self.proposed_speed, self.proposed_hazard = int(SpeedCue.STOP), self.hazard
        self._set_earcon(EARCON_STOP if began else EARCON_NONE, now_ns)
        self.validity_ms = self.config.validity_ms
        self.made_ns = now_ns if wall_ns is None else wall_ns
        return self.cue()

    def remaining_validity_ms(self, wall_ns: int) -> int:
        """What is left of the current command's validity at wall clock ``wall_ns`` [ms] (0 once it has run
        out, or before any command)."""
        if not self.started:
            return 0
        left = self.validity_ms - (wall_ns - self.made_ns) // 1_000_000
        return int(left) if left > 0 else 0

    def hold(self, wall_ns: int, now_ns: int | None = None) -> Cue | None:
        """The current command again with what is left of its validity, or None when it has run out (the caller
        then answers with :meth:`stop`). The held command keeps its making time: holding never extends it.
        wall_ns: the wall clock; now_ns: the cue clock (default wall_ns), for the earcon hold."""
        left = self.remaining_validity_ms(wall_ns)
        if left <= 0:
            return None
        if self.earcon_id != EARCON_NONE and (wall_ns if now_ns is None else now_ns) >= self._earcon_until:
            self.earcon_id = EARCON_NONE
        return Cue(self.tactor_index, self.intensity, self.speed_cue, self.hazard, self.earcon_id, left)

    def cue(self) -> Cue:
        """The current command's content."""
        return Cue(self.tactor_index, self.intensity, self.speed_cue, self.hazard, self.earcon_id, self.validity_ms)

    def _set_earcon(self, event: int, now_ns: int) -> None:
        if event != EARCON_NONE:
            self.earcon_id = event
            self._earcon_until = now_ns + self._earcon_hold_ns
        elif self.earcon_id != EARCON_NONE and now_ns >= self._earcon_until:
            self.earcon_id = EARCON_NONE


def guidance_message(cue: Cue, command_counter: int, host_time_ms: int) -> Guidance:
    """The GUIDANCE message (firmware_io/messages.toml) of a cue."""
    return Guidance(command_counter & 0xFFFFFFFF, host_time_ms & 0xFFFFFFFF, cue.validity_ms, cue.tactor_index,
                    cue.intensity, cue.speed_cue, cue.hazard, cue.earcon_id)


__all__ = ["GuidanceConfig", "GuidanceMapper", "Cue", "TimeToCollision", "guidance_message", "lookahead_point",
           "tactor_for", "speed_cue_for", "level_at_or_above", "level_at_or_below", "wrap_angle", "NO_TACTOR",
           "EARCON_NONE", "EARCON_HAZARD", "EARCON_STOP"]
