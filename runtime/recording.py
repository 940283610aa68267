"""A compact recording of a scenario that the runtime replays without commonroad-io.

``mhhtof record SCENARIO.xml -o FILE`` (trainer side, ``mhhtof.trainer.recording_writer``) turns a CommonRoad
scenario into a :class:`Recording`: the reference-path points, the corridor (lane-edge offsets), the other
road users' tracks per scenario time step, the goal and the time step. The file is a ``.npz`` of plain numeric
and fixed-width string arrays, read with ``allow_pickle=False``: nothing here unpickles anything.

The obstacle tracks are sampled for the planner by :func:`sample_tracks`, the ONE implementation shared with the
trainer's scenario adapter (``mhhtof.trainer.scenario_adapter.ScenarioWorld.obstacles_at``), so a recording and
the live scenario hand the planner the same predictions.

Goal check. :meth:`Recording.goal_reached` mirrors commonroad-io's ``GoalRegion.is_reached``: the goal is
reached when, for ANY of its goal states, the time step lies in the state's interval and the position (if the
state has one), velocity and orientation (wrapped like commonroad's ``AngleInterval``) do too. Rectangles and
polygons are stored as polygons (exact), circles as centre and radius (exact).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

#: Version of the file layout written by :meth:`Recording.save`; :meth:`Recording.load` refuses others.
FORMAT_VERSION = 1

_TWO_PI = 2.0 * math.pi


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


def point_in_polygon(x: float, y: float, vertices: np.ndarray) -> bool:
    """Even-odd test of (x, y) against a closed polygon (V, 2); points on an edge count as inside."""
    px, py = vertices[:, 0], vertices[:, 1]
    qx, qy = np.roll(px, -1), np.roll(py, -1)
    # On an edge: collinear and within the segment's box (commonroad's shapely `intersects` counts it).
    cross = (qx - px) * (y - py) - (qy - py) * (x - px)
    seg_len = np.hypot(qx - px, qy - py)
    on_edge = (np.abs(cross) <= 1e-9 * np.maximum(seg_len, 1.0)) & \
        (np.minimum(px, qx) - 1e-9 <= x) & (x <= np.maximum(px, qx) + 1e-9) & \
        (np.minimum(py, qy) - 1e-9 <= y) & (y <= np.maximum(py, qy) + 1e-9)
    if np.any(on_edge):
        return True
    crosses = (py > y) != (qy > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = px + (y - py) * (qx - px) / (qy - py)
    return bool(np.count_nonzero(crosses & (x < x_at)) % 2 == 1)


def _angle_in_interval(value: float, lo: float, hi: float) -> bool:
    """commonroad's AngleInterval.contains: (value - lo) wrapped to [0, 2 pi) lies within hi - lo."""
    if hi - lo >= _TWO_PI:
        return True
    return float(np.remainder(value - lo, _TWO_PI)) <= hi - lo + 1e-12


# Array fields of the file: name -> (dtype kind(s), number of dimensions).
_ARRAY_FIELDS: dict[str, tuple[str, int]] = {
    "reference_points": ("f", 2), "corridor_s_m": ("f", 1), "corridor_d_left_m": ("f", 1),
    "corridor_d_right_m": ("f", 1), "obstacle_ids": ("iu", 1), "obstacle_states": ("f", 3),
    "obstacle_valid": ("b", 2), "obstacle_static": ("b", 1), "obstacle_length_m": ("f", 1),
    "obstacle_width_m": ("f", 1), "obstacle_types": ("iu", 1), "initial_state": ("f", 1),
    "goal_time_steps": ("iu", 2), "goal_velocity_mps": ("f", 2), "goal_orientation_rad": ("f", 2),
    "goal_polygon_vertices": ("f", 2), "goal_polygon_offsets": ("iu", 1), "goal_polygon_state": ("iu", 1),
    "goal_circles": ("f", 2), "goal_center_xy": ("f", 1), "dropped_ids": ("iu", 1), "dropped_reasons": ("U", 1),
}
_SCALAR_FIELDS: dict[str, str] = {
    "name": "U", "profile": "U", "dt_s": "f", "reference_ds_m": "f", "has_position_goal": "b",
    "goal_s_m": "f", "v_desired_mps": "f",
}


@dataclass(frozen=True, eq=False)
class Recording:
    """A scenario as plain arrays (SI units); see the module docstring. Arrays are made read-only."""

    name: str
    """Scenario id."""
    profile: str
    """Ego profile the recording was made for (``"vehicle"`` or ``"pedestrian"``)."""
    dt_s: float
    """Scenario time step [s] of the obstacle tracks and the goal's time steps."""
    reference_points: np.ndarray
    """(N, 2) [m] points given to ``ReferencePath.from_points`` (rebuilt identically by :meth:`reference_path`)."""
    reference_ds_m: float
    """Resampling step [m] passed to ``ReferencePath.from_points``."""
    corridor_s_m: np.ndarray
    """(M,) arc length [m] of the corridor samples."""
    corridor_d_left_m: np.ndarray
    """(M,) left lane-edge offset [m] (> right)."""
    corridor_d_right_m: np.ndarray
    """(M,) right lane-edge offset [m]."""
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
    has_position_goal: bool
    """True when some goal state has a position."""
    goal_center_xy: np.ndarray
    """(2,) centre of the goal region [m], NaN when there is none."""
    goal_s_m: float
    """Goal centre projected on the reference path [m], NaN when there is none."""
    v_desired_mps: float
    """Desired speed [m/s]."""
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
        for name in ("dt_s", "reference_ds_m", "v_desired_mps"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0 or (name == "v_desired_mps" and value == 0)):
                raise ValueError(f"Recording.{name} must be finite and > 0, got {value!r}")
        n_ref = self.reference_points.shape[0]
        if self.reference_points.shape != (n_ref, 2) or n_ref < 2 or not np.all(np.isfinite(self.reference_points)):
            raise ValueError(f"Recording.reference_points must be (N >= 2, 2) finite, got {self.reference_points.shape}")
        m = self.corridor_s_m.shape[0]
        if m < 2 or self.corridor_d_left_m.shape != (m,) or self.corridor_d_right_m.shape != (m,):
            raise ValueError("Recording.corridor_s_m/d_left_m/d_right_m must be (M >= 2,) arrays of one length")
        if not (np.all(np.isfinite(self.corridor_s_m)) and np.all(np.diff(self.corridor_s_m) > 0)):
            raise ValueError("Recording.corridor_s_m must be finite and strictly increasing")
        if not (np.all(np.isfinite(self.corridor_d_left_m)) and np.all(np.isfinite(self.corridor_d_right_m))
                and np.all(self.corridor_d_left_m > self.corridor_d_right_m)):
            raise ValueError("Recording.corridor_d_left_m must be finite and > corridor_d_right_m everywhere")
        k, t = self.obstacle_states.shape[:2]
        if self.obstacle_states.shape != (k, t, 4) or not np.all(np.isfinite(self.obstacle_states)):
            raise ValueError(f"Recording.obstacle_states must be (K, T, 4) finite, got {self.obstacle_states.shape}")
        if self.obstacle_valid.shape != (k, t):
            raise ValueError(f"Recording.obstacle_valid must be {(k, t)}, got {self.obstacle_valid.shape}")
        for name in ("obstacle_ids", "obstacle_static", "obstacle_length_m", "obstacle_width_m", "obstacle_types"):
            if getattr(self, name).shape != (k,):
                raise ValueError(f"Recording.{name} must have shape ({k},), got {getattr(self, name).shape}")
        if not (np.all(self.obstacle_length_m > 0) and np.all(self.obstacle_width_m > 0)):
            raise ValueError("Recording.obstacle_length_m and obstacle_width_m must be > 0")
        if self.initial_state.shape != (6,) or not np.all(np.isfinite(self.initial_state)):
            raise ValueError(f"Recording.initial_state must be (6,) finite, got {self.initial_state.shape}")
        g = self.goal_time_steps.shape[0]
        if g < 1 or self.goal_time_steps.shape != (g, 2) or np.any(self.goal_time_steps[:, 1] < self.goal_time_steps[:, 0]):
            raise ValueError("Recording.goal_time_steps must be (G >= 1, 2) intervals with end >= start")
        for name in ("goal_velocity_mps", "goal_orientation_rad"):
            if getattr(self, name).shape != (g, 2):
                raise ValueError(f"Recording.{name} must have shape ({g}, 2), got {getattr(self, name).shape}")
        q = self.goal_polygon_state.shape[0]
        offs = self.goal_polygon_offsets
        if offs.shape != (q + 1,) or offs[0] != 0 or offs[-1] != self.goal_polygon_vertices.shape[0] \
                or np.any(np.diff(offs) < 3):
            raise ValueError("Recording.goal_polygon_offsets must start at 0, end at the vertex count and give "
                             "each polygon >= 3 vertices")
        if q and (self.goal_polygon_vertices.shape[1] != 2 or np.any(self.goal_polygon_state >= g)):
            raise ValueError("Recording.goal_polygon_vertices must be (P, 2) and goal_polygon_state < G")
        if self.goal_circles.size and (self.goal_circles.shape[1] != 4 or np.any(self.goal_circles[:, 3] >= g)):
            raise ValueError("Recording.goal_circles must be (C, 4) with goal state index < G")
        if not (np.isfinite(self.goal_polygon_vertices).all() and np.isfinite(self.goal_circles).all()):
            # NaN vertices / circles would make the goal silently unreachable (every test False)
            raise ValueError("Recording.goal_polygon_vertices and goal_circles must be finite")
        if self.goal_circles.size and np.any(self.goal_circles[:, 2] <= 0):
            raise ValueError("Recording.goal_circles radii must be > 0")
        if self.goal_center_xy.shape != (2,):
            raise ValueError(f"Recording.goal_center_xy must have shape (2,), got {self.goal_center_xy.shape}")
        if self.dropped_ids.shape != self.dropped_reasons.shape:
            raise ValueError("Recording.dropped_ids and dropped_reasons must have one length")
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                value.flags.writeable = False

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
        """Read a file written by :meth:`save`; ValueError naming the problem for anything else."""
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
    def n_track_steps(self) -> int:
        """Number of scenario time steps with obstacle data (T)."""
        return int(self.obstacle_states.shape[1])

    @property
    def last_obstacle_step(self) -> int:
        """Last scenario time step with obstacle data (T - 1). Past it only the static obstacles remain
        (:func:`sample_tracks`); it is no end of the scenario, whose end is the goal's last time step."""
        return self.n_track_steps - 1

    def reference_path(self):
        """The planner's ``ReferencePath`` rebuilt from the stored points."""
        from mhhtof.runtime.world_model import ReferencePath
        return ReferencePath.from_points(np.array(self.reference_points), ds_m=self.reference_ds_m)

    def corridor(self, reference_path=None):
        """The ``Corridor`` on ``reference_path`` (rebuilt when None), offsets interpolated onto its s."""
        from mhhtof.runtime.world_model import Corridor
        ref = self.reference_path() if reference_path is None else reference_path
        d_left = np.interp(ref.s, self.corridor_s_m, self.corridor_d_left_m)
        d_right = np.interp(ref.s, self.corridor_s_m, self.corridor_d_right_m)
        return Corridor(ref, d_left, d_right)

    def ego_state(self):
        """The ego's initial ``EgoState``."""
        from mhhtof.runtime.world_model import EgoState
        x, y, theta, v, a, w = (float(c) for c in self.initial_state)
        return EgoState(x, y, theta, v, a, w)

    def to_world(self):
        """(ReferencePath, Corridor, EgoState): what a ``Planner`` needs besides the obstacles."""
        ref = self.reference_path()
        return ref, self.corridor(ref), self.ego_state()

    def obstacle_arrays(self, time_step: float, n_steps: int, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Tracks sampled for the planner from scenario step ``time_step`` (see :func:`sample_tracks`)."""
        return sample_tracks(self.obstacle_states, self.obstacle_valid, self.obstacle_static, self.dt_s,
                             float(time_step) * self.dt_s, n_steps, dt_s)

    def obstacles_at(self, time_step: float, n_steps: int, dt_s: float = 0.1, **obstacle_set_kwargs):
        """``ObstacleSet`` of the predictions at scenario step ``time_step`` for ``n_steps`` planner steps."""
        from mhhtof.runtime.world_model import ObstacleSet
        states, valid = self.obstacle_arrays(time_step, n_steps, dt_s)
        return ObstacleSet.from_arrays(states, np.array(self.obstacle_length_m), np.array(self.obstacle_width_m),
                                       np.array(self.obstacle_types), valid, dt_s=dt_s, **obstacle_set_kwargs)

    def goal_reached(self, x: float, y: float, theta: float, v: float, time_step: int) -> bool:
        """Whether the state satisfies some goal state (see the module docstring)."""
        for gi in range(self.goal_time_steps.shape[0]):
            lo, hi = self.goal_time_steps[gi]
            if not lo <= time_step <= hi:
                continue
            vlo, vhi = self.goal_velocity_mps[gi]
            if not math.isnan(vlo) and not vlo <= v <= vhi:
                continue
            olo, ohi = self.goal_orientation_rad[gi]
            if not math.isnan(olo) and not _angle_in_interval(theta, olo, ohi):
                continue
            polys = np.flatnonzero(self.goal_polygon_state == gi)
            circles = self.goal_circles[self.goal_circles[:, 3] == gi] if self.goal_circles.size else self.goal_circles
            if polys.size == 0 and circles.shape[0] == 0:
                return True
            for q in polys:
                verts = self.goal_polygon_vertices[self.goal_polygon_offsets[q]:self.goal_polygon_offsets[q + 1]]
                if point_in_polygon(x, y, verts):
                    return True
            for cx, cy, r, _ in circles:
                if math.hypot(x - cx, y - cy) <= r:
                    return True
        return False


def demo_recording_path() -> Path:
    """The recording bundled for the runtime's demo (``runtime/data/demo_recording.npz``: the bundled
    crosswalk scenario, seed 0, pedestrian profile; rewritten by ``mhhtof record``)."""
    from importlib import resources
    return Path(str(resources.files("mhhtof.runtime") / "data" / "demo_recording.npz"))


def demo_recording() -> Recording:
    """The bundled demo :class:`Recording`."""
    return Recording.load(demo_recording_path())
