"""A recording of a scenario: everything the runtime loop plans with, replayed without commonroad-io.

``mhhtof record SCENARIO.xml -o FILE`` (trainer side, ``mhhtof.trainer.recording_writer``) builds the
scenario's :class:`~mhhtof.runtime.planning_context.PlanningContext` exactly as the training environment does
and stores every array of it: the resampled reference path (its s, x, y, theta, kappa, dkappa samples, so the
device does not rebuild and re-smooth it), the lane corridor, the PLANNER corridor (shaped: goal narrowing,
start widening, margin; and the shaping values it was made with), the speed limits along the path, the goal
(its states' time, speed and heading intervals and regions), its span on the path and its window as the goal
approach sees it, the desired speed, the other road users' tracks per scenario step, the ego's initial state
and the time step. :meth:`Recording.context` gives the context back, bit for bit, and
``runtime/cycle_inputs.py`` turns it into the planner's inputs and the observation of each cycle, the same code
as in training.

The file is a ``.npz`` of plain numeric and fixed-width string arrays, read with ``allow_pickle=False``:
nothing here unpickles anything. :data:`FORMAT_VERSION` is 2 (issue 11). A version-1 file (it stored the lane
corridor only, no planner corridor, goal span or speed limits) is refused with a one-line error: it cannot be
upgraded in place, because the speed limits come from the CommonRoad file's traffic signs; record it again.

Goal check: :meth:`Recording.goal_reached` is ``GoalRegion.reached`` (``runtime/goal_region.py``), which mirrors
commonroad-io's ``GoalRegion.is_reached``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from mhhtof.runtime.goal_approach import GoalWindow
from mhhtof.runtime.goal_region import GoalRegion, point_in_polygon
from mhhtof.runtime.planning_context import CorridorShaping, GoalSpan, PlanningContext
from mhhtof.runtime.scenario_tracks import ObstacleTracks, sample_tracks
from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ReferencePath

#: Version of the file layout written by :meth:`Recording.save`; :meth:`Recording.load` refuses others.
FORMAT_VERSION = 2

#: What each earlier version lacked (the load error says it).
_OLD_VERSIONS = {1: "it has the lane corridor only: no planner corridor, goal span or window, speed limits or "
                    "reference-path samples"}

# Array fields of the file: name -> (dtype kind(s), number of dimensions).
_ARRAY_FIELDS: dict[str, tuple[str, int]] = {
    "reference_points": ("f", 2),
    "path_s_m": ("f", 1), "path_x_m": ("f", 1), "path_y_m": ("f", 1), "path_theta_rad": ("f", 1),
    "path_kappa_per_m": ("f", 1), "path_dkappa_per_m2": ("f", 1),
    "lane_d_left_m": ("f", 1), "lane_d_right_m": ("f", 1),
    "planner_d_left_m": ("f", 1), "planner_d_right_m": ("f", 1),
    "speed_limit_mps": ("f", 1), "speed_limit_from_sign": ("b", 1),
    "obstacle_ids": ("iu", 1), "obstacle_states": ("f", 3), "obstacle_valid": ("b", 2), "obstacle_static": ("b", 1),
    "obstacle_length_m": ("f", 1), "obstacle_width_m": ("f", 1), "obstacle_types": ("iu", 1),
    "initial_state": ("f", 1),
    "goal_time_steps": ("iu", 2), "goal_velocity_mps": ("f", 2), "goal_orientation_rad": ("f", 2),
    "goal_polygon_vertices": ("f", 2), "goal_polygon_offsets": ("iu", 1), "goal_polygon_state": ("iu", 1),
    "goal_circles": ("f", 2), "goal_center_xy": ("f", 1), "goal_span_m": ("f", 1), "goal_window": ("f", 1),
    "dropped_ids": ("iu", 1), "dropped_reasons": ("U", 1),
}
_SCALAR_FIELDS: dict[str, str] = {
    "name": "U", "profile": "U", "dt_s": "f", "reference_ds_m": "f", "path_ds_m": "f", "goal_s_m": "f",
    "v_desired_mps": "f", "corridor_margin_m": "f", "goal_taper_m": "f", "start_hold_m": "f", "start_fade_m": "f",
}
_PATH_FIELDS = ("path_s_m", "path_x_m", "path_y_m", "path_theta_rad", "path_kappa_per_m", "path_dkappa_per_m2")
_ALONG_PATH = _PATH_FIELDS + ("lane_d_left_m", "lane_d_right_m", "planner_d_left_m", "planner_d_right_m",
                              "speed_limit_mps", "speed_limit_from_sign")


def _none_if_nan(value: float) -> float | None:
    return None if math.isnan(value) else float(value)


def _nan_if_none(value: float | None) -> float:
    return math.nan if value is None else float(value)


@dataclass(frozen=True, eq=False)
class Recording:
    """A scenario's planning context and tracks as plain arrays (SI units); see the module docstring.

    The constructor validates every field (ValueError naming it) and makes the arrays read-only. Make one with
    :meth:`from_context` (the trainer's ``recording_from_world``) or :meth:`load`.
    """

    name: str
    """Scenario id."""
    profile: str
    """Ego profile the recording was made for (``"vehicle"`` or ``"pedestrian"``)."""
    dt_s: float
    """Scenario time step [s] of the obstacle tracks and the goal's time steps."""
    reference_points: np.ndarray
    """(N, 2) [m] points the reference path was built from (``ReferencePath.from_points``; for information:
    the path itself is stored as samples, ``path_*``)."""
    reference_ds_m: float
    """Resampling step [m] the path was built with (``ReferencePath.from_points``)."""
    path_s_m: np.ndarray
    """(n,) arc length [m] of the reference path's samples (uniform, from 0)."""
    path_x_m: np.ndarray
    """(n,) x [m]."""
    path_y_m: np.ndarray
    """(n,) y [m]."""
    path_theta_rad: np.ndarray
    """(n,) heading [rad], unwrapped."""
    path_kappa_per_m: np.ndarray
    """(n,) curvature [1/m]."""
    path_dkappa_per_m2: np.ndarray
    """(n,) d kappa / ds [1/m^2]."""
    path_ds_m: float
    """Sample spacing of the path [m] (``ReferencePath.ds_m``)."""
    lane_d_left_m: np.ndarray
    """(n,) left lane-edge offset [m] (> right): the lane corridor (observation, reward)."""
    lane_d_right_m: np.ndarray
    """(n,) right lane-edge offset [m]."""
    planner_d_left_m: np.ndarray
    """(n,) left edge of the planner corridor [m] (``planning_context.shape_planner_corridor``)."""
    planner_d_right_m: np.ndarray
    """(n,) right edge of the planner corridor [m]."""
    speed_limit_mps: np.ndarray
    """(n,) speed limit [m/s] at each path sample (MAX_SPEED signs, else the profile's comfort speed)."""
    speed_limit_from_sign: np.ndarray
    """(n,) bool: the limit there comes from a traffic sign."""
    obstacle_ids: np.ndarray
    """(K,) CommonRoad obstacle ids."""
    obstacle_states: np.ndarray
    """(K, T, 4) [x m, y m, theta rad, v m/s] per scenario time step."""
    obstacle_valid: np.ndarray
    """(K, T) bool: the obstacle exists at that step."""
    obstacle_static: np.ndarray
    """(K,) bool: stands at its step-0 state at every time."""
    obstacle_length_m: np.ndarray
    """(K,) footprint length [m]."""
    obstacle_width_m: np.ndarray
    """(K,) footprint width [m]."""
    obstacle_types: np.ndarray
    """(K,) ``ObstacleType`` values."""
    initial_state: np.ndarray
    """(6,) ego at step 0: [x m, y m, theta rad, v m/s, a m/s^2, yaw rate rad/s]."""
    goal_time_steps: np.ndarray
    """(G, 2) int: each goal state's time-step interval [start, end] (inclusive)."""
    goal_velocity_mps: np.ndarray
    """(G, 2) velocity interval [m/s] per goal state, NaN where the state has none."""
    goal_orientation_rad: np.ndarray
    """(G, 2) orientation interval [rad] per goal state, NaN where the state has none."""
    goal_polygon_vertices: np.ndarray
    """(P, 2) [m] vertices of all goal polygons, one after another."""
    goal_polygon_offsets: np.ndarray
    """(Q + 1,) start index of each goal polygon in ``goal_polygon_vertices`` (last = P)."""
    goal_polygon_state: np.ndarray
    """(Q,) index of the goal state each polygon belongs to."""
    goal_circles: np.ndarray
    """(C, 4) [x m, y m, radius m, goal state index] of circular goal regions."""
    goal_center_xy: np.ndarray
    """(2,) centre of the goal region [m], NaN when there is none."""
    goal_s_m: float
    """Goal centre projected on the reference path [m], NaN when there is none."""
    goal_span_m: np.ndarray
    """(4,) [entry, exit, d_min, d_max] [m] of the goal region on the path (``GoalSpan``), NaN: none."""
    goal_window: np.ndarray
    """(7,) [entry m, exit m, centre m, t_start s, t_end s, v_lo m/s, v_hi m/s] (``GoalWindow``), all NaN:
    none; v_lo, v_hi NaN: no speed interval."""
    v_desired_mps: float
    """Desired speed [m/s]."""
    corridor_margin_m: float
    """``CorridorShaping.margin_m`` the planner corridor was made with [m]."""
    goal_taper_m: float
    """``CorridorShaping.goal_taper_m`` [m]."""
    start_hold_m: float
    """``CorridorShaping.start_hold_m`` [m]."""
    start_fade_m: float
    """``CorridorShaping.start_fade_m`` [m]."""
    dropped_ids: np.ndarray
    """(D,) ids of obstacles left out of the tracks."""
    dropped_reasons: np.ndarray
    """(D,) str: why each was left out."""

    def __post_init__(self) -> None:
        for name, (kinds, ndim) in _ARRAY_FIELDS.items():
            value = getattr(self, name)
            if not isinstance(value, np.ndarray):
                raise ValueError(f"Recording.{name} must be a numpy array, got {type(value).__name__}")
            if value.ndim != ndim or (value.dtype.kind not in kinds and value.size > 0):
                raise ValueError(f"Recording.{name} must be {ndim}-D of kind {kinds!r}, "
                                 f"got shape {value.shape} dtype {value.dtype}")
        for name, kind in _SCALAR_FIELDS.items():
            value = getattr(self, name)
            ok = isinstance(value, str) if kind == "U" else \
                isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool)
            if not ok:
                raise ValueError(f"Recording.{name} must be a {'string' if kind == 'U' else 'number'}, "
                                 f"got {value!r}")
        for name in ("dt_s", "reference_ds_m", "path_ds_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"Recording.{name} must be finite and > 0, got {value!r}")
        n_ref = self.reference_points.shape[0]
        if self.reference_points.shape != (n_ref, 2) or n_ref < 2 or not np.all(np.isfinite(self.reference_points)):
            raise ValueError(f"Recording.reference_points must be (N >= 2, 2) finite, got {self.reference_points.shape}")
        n = self.path_s_m.shape[0]
        for name in _ALONG_PATH:
            if getattr(self, name).shape != (n,):
                raise ValueError(f"Recording.{name} must have shape ({n},) like path_s_m, got "
                                 f"{getattr(self, name).shape}")
        s = self.path_s_m
        if n < 2 or not all(np.isfinite(getattr(self, f)).all() for f in _PATH_FIELDS) or s[0] != 0.0 \
                or not np.all(np.abs(np.diff(s) - self.path_ds_m) <= 1e-9 * max(1.0, self.path_ds_m)):
            raise ValueError("Recording.path_* must be >= 2 finite samples, path_s_m from 0 in steps of path_ds_m")
        if self.goal_span_m.shape != (4,) or self.goal_window.shape != (7,):
            raise ValueError("Recording.goal_span_m must have shape (4,) and goal_window shape (7,)")
        if self.initial_state.shape != (6,) or not np.all(np.isfinite(self.initial_state)):
            raise ValueError(f"Recording.initial_state must be (6,) finite, got {self.initial_state.shape}")
        if self.obstacle_ids.shape != self.obstacle_static.shape:
            raise ValueError(f"Recording.obstacle_ids must have shape {self.obstacle_static.shape}, "
                             f"got {self.obstacle_ids.shape}")
        if self.dropped_ids.shape != self.dropped_reasons.shape:
            raise ValueError("Recording.dropped_ids and dropped_reasons must have one length")
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                value.flags.writeable = False
        self.context()  # the context's own checks: corridors, goal, tracks, span and window (cached)

    # ------------------------------------------------------------------ context
    @classmethod
    def from_context(cls, context: PlanningContext, *, reference_points: np.ndarray, reference_ds_m: float,
                     obstacle_ids: np.ndarray, dropped_ids: np.ndarray | None = None,
                     dropped_reasons: np.ndarray | None = None) -> "Recording":
        """The recording of ``context`` (its arrays copied), with the provenance the context does not hold: the
        points the path was built from, the obstacles' ids, the obstacles left out and why."""
        ref = context.reference_path
        goal = context.goal
        tracks = context.tracks
        span = context.goal_span
        window = context.goal_window
        shaping = context.shaping
        c = np.array  # copies: the recording owns its arrays
        return cls(
            name=context.name, profile=context.profile, dt_s=float(context.dt_s),
            reference_points=c(reference_points, dtype=np.float64), reference_ds_m=float(reference_ds_m),
            path_s_m=c(ref.s), path_x_m=c(ref.x), path_y_m=c(ref.y), path_theta_rad=c(ref.theta),
            path_kappa_per_m=c(ref.kappa), path_dkappa_per_m2=c(ref.dkappa), path_ds_m=float(ref.ds_m),
            lane_d_left_m=c(context.lane_corridor.d_left_m), lane_d_right_m=c(context.lane_corridor.d_right_m),
            planner_d_left_m=c(context.planner_corridor.d_left_m),
            planner_d_right_m=c(context.planner_corridor.d_right_m),
            speed_limit_mps=c(context.speed_limit_mps, dtype=np.float64),
            speed_limit_from_sign=c(context.speed_limit_from_sign, dtype=bool),
            obstacle_ids=c(obstacle_ids, dtype=np.int64), obstacle_states=c(tracks.states, dtype=np.float64),
            obstacle_valid=c(tracks.valid, dtype=bool), obstacle_static=c(tracks.static, dtype=bool),
            obstacle_length_m=c(tracks.length_m, dtype=np.float64), obstacle_width_m=c(tracks.width_m, dtype=np.float64),
            obstacle_types=c(tracks.types, dtype=np.int64), initial_state=context.initial_state.as_array(),
            goal_time_steps=c(goal.time_steps), goal_velocity_mps=c(goal.velocity_mps),
            goal_orientation_rad=c(goal.orientation_rad), goal_polygon_vertices=c(goal.polygon_vertices),
            goal_polygon_offsets=c(goal.polygon_offsets), goal_polygon_state=c(goal.polygon_state),
            goal_circles=c(goal.circles), goal_center_xy=c(goal.center_xy),
            goal_s_m=_nan_if_none(context.goal_s_m),
            goal_span_m=c(span, dtype=np.float64) if span is not None else np.full(4, math.nan),
            goal_window=(np.array([window.entry_m, window.exit_m, window.centre_m, window.t_start_s, window.t_end_s,
                                   _nan_if_none(window.v_lo_mps), _nan_if_none(window.v_hi_mps)])
                         if window is not None else np.full(7, math.nan)),
            v_desired_mps=float(context.v_desired_mps), corridor_margin_m=shaping.margin_m,
            goal_taper_m=shaping.goal_taper_m, start_hold_m=shaping.start_hold_m, start_fade_m=shaping.start_fade_m,
            dropped_ids=c(dropped_ids if dropped_ids is not None else [], dtype=np.int64),
            dropped_reasons=c(dropped_reasons if dropped_reasons is not None else [], dtype=str),
        )

    def context(self) -> PlanningContext:
        """The scenario's ``PlanningContext`` as recorded (built once, then cached): what ``CycleInputs`` plans
        with. ValueError naming the problem when the arrays do not fit together."""
        cached = self.__dict__.get("_context")
        if cached is not None:
            return cached
        try:
            arrays = [np.ascontiguousarray(getattr(self, f), dtype=np.float64) for f in _PATH_FIELDS]
            ref = ReferencePath(*arrays, ds_m=float(self.path_ds_m))
            goal = GoalRegion(time_steps=self.goal_time_steps, velocity_mps=self.goal_velocity_mps,
                              orientation_rad=self.goal_orientation_rad, polygon_vertices=self.goal_polygon_vertices,
                              polygon_offsets=self.goal_polygon_offsets, polygon_state=self.goal_polygon_state,
                              circles=self.goal_circles, center_xy=self.goal_center_xy)
            tracks = ObstacleTracks(states=self.obstacle_states, valid=self.obstacle_valid, static=self.obstacle_static,
                                    length_m=self.obstacle_length_m, width_m=self.obstacle_width_m,
                                    types=self.obstacle_types, dt_s=float(self.dt_s))
            span_ok = np.isfinite(self.goal_span_m)
            if span_ok.any() and not span_ok.all():
                raise ValueError("goal_span_m must be all finite or all NaN")
            span = GoalSpan(*(float(v) for v in self.goal_span_m)) if span_ok.all() else None
            w = self.goal_window
            if np.isnan(w[:5]).all():
                window = None
            elif np.isfinite(w[:5]).all():
                window = GoalWindow(entry_m=float(w[0]), exit_m=float(w[1]), centre_m=float(w[2]),
                                    t_start_s=float(w[3]), t_end_s=float(w[4]), v_lo_mps=_none_if_nan(w[5]),
                                    v_hi_mps=_none_if_nan(w[6]))
            else:
                raise ValueError("goal_window must have its first five entries all finite or all NaN")
            x, y, theta, v, a, yaw_rate = (float(value) for value in self.initial_state)
            context = PlanningContext(
                name=self.name, profile=self.profile, dt_s=float(self.dt_s), reference_path=ref,
                lane_corridor=Corridor(ref, self.lane_d_left_m, self.lane_d_right_m),
                planner_corridor=Corridor(ref, self.planner_d_left_m, self.planner_d_right_m),
                goal=goal, goal_s_m=_none_if_nan(self.goal_s_m), goal_span=span, goal_window=window,
                v_desired_mps=float(self.v_desired_mps), speed_limit_mps=self.speed_limit_mps,
                speed_limit_from_sign=self.speed_limit_from_sign, tracks=tracks,
                initial_state=EgoState(x, y, theta, v, a, yaw_rate),
                shaping=CorridorShaping(margin_m=float(self.corridor_margin_m), goal_taper_m=float(self.goal_taper_m),
                                        start_hold_m=float(self.start_hold_m), start_fade_m=float(self.start_fade_m)))
        except ValueError as exc:
            raise ValueError(f"Recording {self.name!r}: {exc}") from None
        object.__setattr__(self, "_context", context)
        return context

    # ------------------------------------------------------------------ file
    def save(self, path: str | Path) -> Path:
        """Write the recording as a compressed ``.npz`` (numeric and string arrays only); returns the path."""
        path = Path(path)
        data = {name: getattr(self, name) for name in _ARRAY_FIELDS}
        for name in _SCALAR_FIELDS:
            data[name] = np.asarray(getattr(self, name))
        data["format_version"] = np.asarray(FORMAT_VERSION)
        with open(path, "wb") as fh:  # a file object: numpy would otherwise append ".npz"
            np.savez_compressed(fh, **data)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Recording":
        """Read a file written by :meth:`save`; ValueError (one line, naming the problem) for anything else."""
        path = Path(path)
        try:
            archive = np.load(path, allow_pickle=False)
        except FileNotFoundError:
            raise
        except Exception as exc:  # zipfile/pickle/format errors all mean "not a recording"
            raise ValueError(f"{path}: not a recording (.npz) file: {exc}") from exc
        if not hasattr(archive, "files"):      # a .npy file loads as a plain array (no context manager)
            raise ValueError(f"{path}: not a recording: expected an .npz archive, got a single array")
        with archive:
            if "format_version" not in archive.files:
                raise ValueError(f"{path}: not a recording: field 'format_version' is missing")
            try:
                version = int(archive["format_version"])
            except Exception as exc:
                raise ValueError(f"{path}: field 'format_version' is unreadable: {exc}") from exc
            if version in _OLD_VERSIONS:
                raise ValueError(f"{path}: recording format version {version} ({_OLD_VERSIONS[version]}); this code "
                                 f"reads version {FORMAT_VERSION}: record it again with `mhhtof record SCENARIO.xml "
                                 f"-o {path.name}`")
            if version != FORMAT_VERSION:
                raise ValueError(f"{path}: recording format version {version}, this code reads {FORMAT_VERSION}")
            kwargs = {}
            for name in (*_ARRAY_FIELDS, *_SCALAR_FIELDS):
                if name not in archive.files:
                    raise ValueError(f"{path}: recording field {name!r} is missing")
                try:
                    kwargs[name] = archive[name]
                except Exception as exc:
                    raise ValueError(f"{path}: recording field {name!r} is unreadable: {exc}") from exc
        for name, kind in _SCALAR_FIELDS.items():
            value = kwargs[name]
            if value.shape != () or value.dtype.kind != kind:
                raise ValueError(f"{path}: recording field {name!r} must be a scalar of kind {kind!r}, "
                                 f"got shape {value.shape} dtype {value.dtype}")
            kwargs[name] = value.item()
        try:
            return cls(**kwargs)
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from exc

    # ------------------------------------------------------------------ world
    @property
    def has_position_goal(self) -> bool:
        """True when some goal state has a position."""
        return self.context().goal.has_position

    @property
    def n_track_steps(self) -> int:
        """Number of scenario time steps with obstacle data (T)."""
        return int(self.obstacle_states.shape[1])

    @property
    def last_obstacle_step(self) -> int:
        """Last scenario time step with obstacle data (T - 1). Past it only the static obstacles remain
        (:func:`sample_tracks`); it is no end of the scenario, whose end is the goal's last time step."""
        return self.n_track_steps - 1

    def reference_path(self) -> ReferencePath:
        """The planner's ``ReferencePath`` (the stored samples)."""
        return self.context().reference_path

    def corridor(self, reference_path: ReferencePath | None = None) -> Corridor:
        """The LANE corridor (format 1's only corridor, kept for its callers), on ``reference_path`` (default:
        :meth:`reference_path`; another path gets the offsets interpolated onto its samples). The planner's
        corridor is :meth:`planner_corridor`."""
        lane = self.context().lane_corridor
        if reference_path is None or reference_path is lane.reference_path:
            return lane
        return Corridor(reference_path, np.interp(reference_path.s, self.path_s_m, self.lane_d_left_m),
                        np.interp(reference_path.s, self.path_s_m, self.lane_d_right_m))

    def lane_corridor(self) -> Corridor:
        """The lane corridor (lane edges) on :meth:`reference_path`."""
        return self.context().lane_corridor

    def planner_corridor(self) -> Corridor:
        """The corridor the planner is given, on :meth:`reference_path`."""
        return self.context().planner_corridor

    def ego_state(self) -> EgoState:
        """The ego's initial ``EgoState``."""
        return self.context().initial_state

    def to_world(self) -> tuple[ReferencePath, Corridor, EgoState]:
        """(ReferencePath, planner Corridor, EgoState): what a ``Planner`` needs besides the obstacles."""
        ctx = self.context()
        return ctx.reference_path, ctx.planner_corridor, ctx.initial_state

    def obstacle_arrays(self, time_step: float, n_steps: int, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Tracks sampled for the planner from scenario step ``time_step`` (see :func:`sample_tracks`)."""
        return self.context().tracks.predictions(time_step, n_steps, dt_s)

    def obstacles_at(self, time_step: float, n_steps: int, dt_s: float = 0.1, **obstacle_set_kwargs) -> ObstacleSet:
        """``ObstacleSet`` of the predictions at scenario step ``time_step`` for ``n_steps`` planner steps."""
        return self.context().tracks.obstacle_set(time_step, n_steps, dt_s, **obstacle_set_kwargs)

    def goal_reached(self, x: float, y: float, theta: float, v: float, time_step: int) -> bool:
        """Whether the state satisfies some goal state (``GoalRegion.reached``)."""
        return self.context().goal.reached(x, y, theta, v, time_step)


def demo_recording_path() -> Path:
    """The recording bundled for the runtime's demo (``runtime/data/demo_recording.npz``: the bundled
    crosswalk scenario, seed 0, pedestrian profile; rewritten by ``mhhtof record``)."""
    from importlib import resources
    return Path(str(resources.files("mhhtof.runtime") / "data" / "demo_recording.npz"))


def demo_recording() -> Recording:
    """The bundled demo :class:`Recording`."""
    return Recording.load(demo_recording_path())


__all__ = ["Recording", "FORMAT_VERSION", "demo_recording", "demo_recording_path", "sample_tracks",
           "point_in_polygon"]
