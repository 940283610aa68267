"""Other road users' recorded tracks, and their sampling at the planner's times (numpy only).

A scenario (a CommonRoad file on the trainer side, a recording on the device) describes each obstacle by one
state per scenario time step. :class:`ObstacleTracks` holds those arrays; :func:`sample_tracks` turns them into
the planner's predictions at t0 + k dt (the ONE implementation: the trainer's scenario adapter, the
environment, the recording and the runtime loop's replay all call it), and :meth:`ObstacleTracks.current`
gives the states at the current step for the observation's obstacle clearance.

CommonRoad semantics: a dynamic obstacle is absent before its first and after its last state; a static
obstacle stands at its step-0 state at every time, also beyond the data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from mhhtof.runtime.world_model import MAX_OBSTACLE_ABS, ObstacleSet, covariance_model

_TWO_PI = 2.0 * math.pi
#: Whole time steps whose fast-path test ``TrackPredictor`` remembers (then it starts over).
_WINDOW_MEMO_MAX = 4096


def sample_tracks(states: np.ndarray, valid: np.ndarray, static: np.ndarray, track_dt_s: float,
                  t0_s: float, n_steps: int, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Sample obstacle tracks at the planner's times t_k = t0_s + k * dt_s, k = 0 .. n_steps - 1.

    states: (K, T, 4) float64 [x, y, theta, v] at scenario times i * track_dt_s; valid: (K, T) bool;
    static: (K,) bool, a static obstacle stands at its index-0 state at every time, also beyond the data.
    Times between two scenario steps are interpolated linearly (theta along the shorter arc) and valid only
    when both neighbours are; times on a step (within 1e-6 of a step) use it exactly; times before 0 or past
    the last step are invalid for a dynamic obstacle (CommonRoad: absent after its last state), so past the
    data only the static obstacles remain; no index ever reaches past T - 1. Invalid entries hold finite values
    (the nearest stored state, or zeros).
    Returns (states (K, n_steps, 4) float64, valid (K, n_steps) bool), freshly allocated.
    """
    if states.ndim != 3 or states.shape[2] != 4:
        raise ValueError(f"states must have shape (K, T, 4), got {states.shape}")
    n_obs, n_track = states.shape[0], states.shape[1]
    if valid.shape != (n_obs, n_track):
        raise ValueError(f"valid must have shape {(n_obs, n_track)}, got {valid.shape}")
    if static.shape != (n_obs,):
        raise ValueError(f"static must have shape ({n_obs},), got {static.shape}")
    if not (math.isfinite(track_dt_s) and track_dt_s > 0 and math.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"track_dt_s and dt_s must be finite and > 0, got {track_dt_s!r}, {dt_s!r}")
    if not math.isfinite(t0_s):
        raise ValueError(f"t0_s must be finite, got {t0_s!r}")
    if not (isinstance(n_steps, (int, np.integer)) and n_steps >= 1):
        raise ValueError(f"n_steps must be an int >= 1, got {n_steps!r}")
    out_states = np.zeros((n_obs, n_steps, 4))
    out_valid = np.zeros((n_obs, n_steps), dtype=bool)
    if n_obs == 0 or n_track == 0:
        return out_states, out_valid
    # Fractional scenario index of each planner time, shape (n_steps,).
    f = (t0_s + dt_s * np.arange(n_steps)) / track_dt_s
    f_round = np.rint(f)
    on_step = np.abs(f - f_round) < 1e-6
    f = np.where(on_step, f_round, f)
    i0 = np.floor(f).astype(np.int64)
    w = f - i0  # 0 on a step
    if on_step.all() and n_steps > 1 and np.all(np.diff(i0) == 1):
        # Fast path (planner dt = scenario dt): a contiguous slice of the tracks, no interpolation.
        lo, hi = int(i0[0]), int(i0[-1]) + 1
        a, b = max(lo, 0), min(hi, n_track)
        if a < b:
            out_states[:, a - lo:b - lo] = states[:, a:b]
            out_valid[:, a - lo:b - lo] = valid[:, a:b]
        if np.any(static):
            out_states[static] = states[static, 0, :][:, None, :]
            out_valid[static] = True
        np.nan_to_num(out_states, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
        return out_states, out_valid
    inside = (i0 >= 0) & (i0 <= n_track - 1) & (on_step | (i0 + 1 <= n_track - 1))
    i0c = np.clip(i0, 0, n_track - 1)
    i1c = np.clip(i0 + 1, 0, n_track - 1)
    a = states[:, i0c, :]  # (K, n_steps, 4)
    b = states[:, i1c, :]
    wk = w[None, :, None]
    out_states[:] = a + wk * (b - a)
    # theta along the shorter arc between the two neighbours, wrapped to (-pi, pi].
    dtheta = np.remainder(b[:, :, 2] - a[:, :, 2] + math.pi, _TWO_PI) - math.pi
    out_states[:, :, 2] = a[:, :, 2] + w[None, :] * dtheta
    out_states[:, :, 2] = np.remainder(out_states[:, :, 2] + math.pi, _TWO_PI) - math.pi
    both = valid[:, i0c] & (on_step[None, :] | valid[:, i1c])
    out_valid[:] = both & inside[None, :]
    if np.any(static):
        out_states[static] = states[static, 0, :][:, None, :]
        out_valid[static] = True
    # Keep invalid entries finite (a track's NaN never leaks into the planner).
    np.nan_to_num(out_states, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
    return out_states, out_valid


@dataclass(frozen=True, eq=False)
class ObstacleTracks:
    """K obstacles' states at T scenario steps of ``dt_s`` (module docstring). Arrays are made read-only
    (not copied); ValueError naming the field for inconsistent shapes or values."""

    states: np.ndarray
    """(K, T, 4) float64 [x m, y m, theta rad, v m/s] per scenario step (finite; zeros where invalid)."""
    valid: np.ndarray
    """(K, T) bool: the obstacle exists at that step."""
    static: np.ndarray
    """(K,) bool: a static obstacle, standing at its step-0 state at every time (also past the data)."""
    length_m: np.ndarray
    """(K,) footprint length [m] (> 0; a circle's diameter)."""
    width_m: np.ndarray
    """(K,) footprint width [m] (> 0)."""
    types: np.ndarray
    """(K,) int64 ``ObstacleType`` values."""
    dt_s: float
    """Scenario time step of the tracks [s]."""

    def __post_init__(self) -> None:
        for name, kinds, ndim in (("states", "f", 3), ("valid", "b", 2), ("static", "b", 1),
                                  ("length_m", "f", 1), ("width_m", "f", 1), ("types", "iu", 1)):
            value = getattr(self, name)
            if not isinstance(value, np.ndarray) or value.ndim != ndim or \
                    (value.dtype.kind not in kinds and value.size > 0):
                raise ValueError(f"ObstacleTracks.{name} must be a {ndim}-D numpy array of kind {kinds!r}, got "
                                 f"{getattr(value, 'shape', type(value).__name__)} "
                                 f"{getattr(value, 'dtype', '')}")
        k, t = self.states.shape[:2]
        if self.states.shape != (k, t, 4) or not np.isfinite(self.states).all():
            raise ValueError(f"ObstacleTracks.states must be (K, T, 4) finite, got {self.states.shape}")
        if self.valid.shape != (k, t):
            raise ValueError(f"ObstacleTracks.valid must have shape {(k, t)}, got {self.valid.shape}")
        for name in ("static", "length_m", "width_m", "types"):
            if getattr(self, name).shape != (k,):
                raise ValueError(f"ObstacleTracks.{name} must have shape ({k},), got {getattr(self, name).shape}")
        if not (np.all(self.length_m > 0) and np.all(self.width_m > 0)):
            raise ValueError("ObstacleTracks.length_m and width_m must be > 0")
        if not (isinstance(self.dt_s, (int, float)) and math.isfinite(self.dt_s) and self.dt_s > 0):
            raise ValueError(f"ObstacleTracks.dt_s must be a finite number > 0 [s], got {self.dt_s!r}")
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                value.flags.writeable = False

    @classmethod
    def empty(cls, dt_s: float) -> "ObstacleTracks":
        """No obstacles (a live perception stack hands its predictions to the cycle instead)."""
        return cls(np.zeros((0, 0, 4)), np.zeros((0, 0), dtype=bool), np.zeros(0, dtype=bool), np.zeros(0),
                   np.zeros(0), np.zeros(0, dtype=np.int64), float(dt_s))

    def __len__(self) -> int:
        return int(self.states.shape[0])

    @property
    def n_track_steps(self) -> int:
        """Scenario steps with data (T)."""
        return int(self.states.shape[1])

    def predictions(self, time_step: float, n_steps: int, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(states (K, n_steps, 4), valid (K, n_steps)) at planner times time_step * self.dt_s + k * dt_s
        (``sample_tracks``; ``time_step`` may be fractional)."""
        return sample_tracks(self.states, self.valid, self.static, self.dt_s, float(time_step) * self.dt_s,
                             n_steps, dt_s)

    def obstacle_set(self, time_step: float, n_steps: int, dt_s: float, sigma0_m: float = 0.2,
                     sigma_rate_lon_mps: float = 0.3, sigma_rate_lat_mps: float = 0.1) -> ObstacleSet:
        """The planner's ``ObstacleSet`` at scenario step ``time_step``: :meth:`predictions` with the SPEC §2
        covariance model (sigma0 [m], growth rates [m/s])."""
        states, valid = self.predictions(time_step, n_steps, dt_s)
        return ObstacleSet.from_arrays(states, self.length_m, self.width_m, self.types, valid, dt_s=dt_s,
                                       sigma0_m=sigma0_m, sigma_rate_lon_mps=sigma_rate_lon_mps,
                                       sigma_rate_lat_mps=sigma_rate_lat_mps)

    def current(self, time_step: float) -> tuple[np.ndarray, np.ndarray]:
        """(states (K, 4) [x, y, theta, v], present (K,) bool) at scenario step ``time_step`` (>= 0).

        On a whole step (within 1e-6, as ``sample_tracks`` counts it): the stored state of that step (a view;
        past the data the last step's, with only the static obstacles present). Between steps:
        ``sample_tracks`` at that time.
        """
        t = float(time_step)
        if not (math.isfinite(t) and t >= 0.0):
            raise ValueError(f"time_step must be a finite number >= 0, got {time_step!r}")
        n_track = self.n_track_steps
        if n_track == 0:
            return np.zeros((len(self), 4)), np.zeros(len(self), dtype=bool)
        if abs(t - round(t)) < 1e-6:
            step = int(round(t))
            k = min(step, n_track - 1)
            present = self.valid[:, k] if step < n_track else self.static
            return self.states[:, k], present
        states, valid = sample_tracks(self.states, self.valid, self.static, self.dt_s, t * self.dt_s, 1, self.dt_s)
        return states[:, 0], valid[:, 0]


class TrackPredictor:
    """``tracks.obstacle_set(time_step, n_steps, dt_s, ...)`` for one planner set-up, bit for bit, with the
    per-step work of its common case done once per scenario (the environment asks for it every cycle).

    The common case is ``sample_tracks``' own fast path: the planner's times fall on consecutive scenario steps
    (planner dt = scenario dt, a whole ``time_step``). There the predictions are a window of the tracks: the
    states (zeros where an obstacle is absent; a static obstacle at its step-0 state throughout) and the
    validity are prepared once, padded past the data, and each call copies a window and computes the
    covariance with ``covariance_model`` on the same arrays as ``ObstacleSet.from_arrays`` would; the
    geometry and the types, which ``from_arrays`` derives from per-scenario constants, are those of the first
    call. Every other case (fractional steps, another dt, no obstacles, tracks outside the planner's value
    range) is ``tracks.obstacle_set`` itself. ``tests/runtime/test_scenario_tracks.py`` checks the identity
    field by field on the real scenarios.
    """

    def __init__(self, tracks: ObstacleTracks, n_steps: int, dt_s: float, sigma0_m: float = 0.2,
                 sigma_rate_lon_mps: float = 0.3, sigma_rate_lat_mps: float = 0.1) -> None:
        self.tracks = tracks
        self.n_steps = n_steps
        self.dt_s = dt_s
        self._sigmas = dict(sigma0_m=sigma0_m, sigma_rate_lon_mps=sigma_rate_lon_mps,
                            sigma_rate_lat_mps=sigma_rate_lat_mps)
        #: whole time_step -> first scenario step of the window (None: not the fast path), as sample_tracks
        #: decides.
        self._window_start: dict[float, int | None] = {}
        self._padded: tuple[np.ndarray, np.ndarray] | None = None
        self._constants: tuple[np.ndarray, np.ndarray] | None = None  # (geom, types) of from_arrays
        k = len(tracks)
        valid_states = tracks.states[tracks.valid | tracks.static[:, None]] if k else np.zeros((0, 4))
        # from_arrays refuses values beyond MAX_OBSTACLE_ABS at valid steps: leave those tracks to it
        self._windowed = k > 0 and tracks.n_track_steps > 0 and isinstance(n_steps, (int, np.integer)) \
            and n_steps > 1 and not (np.abs(valid_states) > MAX_OBSTACLE_ABS).any()

    def obstacle_set(self, time_step: float) -> ObstacleSet:
        """The planner's ``ObstacleSet`` at scenario step ``time_step`` (``ObstacleTracks.obstacle_set``)."""
        start = None
        if self._windowed and isinstance(time_step, (int, float, np.integer, np.floating)) \
                and float(time_step).is_integer():
            start = self._window_start.get(time_step, -1)
            if start == -1:
                if len(self._window_start) >= _WINDOW_MEMO_MAX:  # a long replay: keep the memo bounded
                    self._window_start.clear()
                start = self._window_start[time_step] = self._fast_path_start(float(time_step))
        if start is None or self._constants is None:
            obstacles = self.tracks.obstacle_set(time_step, self.n_steps, self.dt_s, **self._sigmas)
            if start is not None:  # per-scenario constants of from_arrays, validated by that call
                self._constants = (obstacles.geom, obstacles.types)
            return obstacles
        if self._padded is None:
            self._padded = self._pad()
        states_pad, valid_pad = self._padded
        start = min(start, self.tracks.n_track_steps)  # past the data every window is the same
        states = states_pad[:, start:start + self.n_steps].copy()
        valid = valid_pad[:, start:start + self.n_steps].copy()
        cov = covariance_model(states, self.dt_s, **self._sigmas)
        geom, types = self._constants
        return ObstacleSet(states, cov, geom.copy(), valid, types.copy(), float(self.dt_s))

    def _fast_path_start(self, time_step: float) -> int | None:
        """The window's first scenario step when ``sample_tracks`` takes its slice path at ``time_step``
        (its own test, on its own arithmetic), else None."""
        t0 = time_step * self.tracks.dt_s
        if not (math.isfinite(t0) and math.isfinite(self.dt_s) and self.dt_s > 0):
            return None
        f = (t0 + self.dt_s * np.arange(self.n_steps)) / self.tracks.dt_s
        f_round = np.rint(f)
        on_step = np.abs(f - f_round) < 1e-6
        i0 = np.floor(np.where(on_step, f_round, f)).astype(np.int64)
        if not (on_step.all() and np.all(np.diff(i0) == 1)) or i0[0] < 0:
            return None
        return int(i0[0])

    def _pad(self) -> tuple[np.ndarray, np.ndarray]:
        """States (K, T + n_steps, 4) and validity (K, T + n_steps) as the windows read them: the tracks, zeros
        past the data and where absent, the static obstacles at their step-0 state everywhere."""
        tr = self.tracks
        k, t = len(tr), tr.n_track_steps
        states = np.zeros((k, t + self.n_steps, 4))
        valid = np.zeros((k, t + self.n_steps), dtype=bool)
        states[:, :t] = tr.states
        valid[:, :t] = tr.valid
        states[tr.static] = tr.states[tr.static, 0, :][:, None, :]
        valid[tr.static] = True
        states[~valid] = 0.0
        return states, valid


__all__ = ["ObstacleTracks", "TrackPredictor", "sample_tracks"]
