"""CommonRoad obstacles -> the planner's obstacle tracks, one state per scenario time step (SPEC §2, §9).

``obstacle_tracks(scenario, ego, min_end_step)`` reads every obstacle of a scenario into arrays per scenario time
step ([x, y, theta, v] of the footprint's centre, and a valid flag) and says what it did with the obstacles that
needed more than reading (``TrackReading.repairs``) or were left out (``TrackReading.dropped``).

Sources:

* Trajectory prediction: the initial state plus ``prediction.trajectory.state_list``, each at its own
  ``time_step``. Heading and speed that the file leaves out come from finite differences of the positions within
  each run of consecutive steps (a PMState's ``velocity_y`` counts: speed hypot(v_x, v_y), heading
  atan2(v_y, v_x)).
* Set-based prediction (an occupancy set per time step instead of states: ZAM_Urban-4_1_S-1's pedestrian, 20
  occupancies of 0.25 s): one track whose state at each step is the centre (centroid) of that step's occupancy
  (the mean of the centroids where several occupancies share a step), heading along the motion of the centres
  (kept while the centre stands still) and speed from the same finite differences; the initial state keeps the
  heading and speed the file gives. The footprint is the largest extent of all the occupancy shapes about
  their centres, along and across the heading (twice the largest vertex distance on each axis), so the box at
  each state contains that step's occupancy: conservative. The episode's collision check needs nothing more:
  commonroad-drivability-checker reads set-based predictions itself (the initial footprint, then one shape
  per occupancy, in order).
* No prediction: the initial state only. Static obstacles: their initial state at every step.

A state without a finite position drops the obstacle (``dropped`` says which step); a time step listed twice
keeps the last state listed for it (ZAM_Urban-3_155's car lists step 1 twice, the second 0.5 m on, as its
5 m/s asks) and says so in ``repairs``.

An obstacle is absent after its last state (CommonRoad's semantics): beyond it the track is invalid. The arrays
span the last step any obstacle has data for, or a repaired track reaches.

Gaps (time steps that do not follow one another, NOTES.md "Trajectories with gaps"). The TUM Pedestrian Simulator
files give each pedestrian states at steps 0, 1 and 20, the last one its destination 100-200 m away;
commonroad-io reads the list as consecutive (``state_at_time(2)`` is the destination, nothing from step 3 on).
Each gap between states at steps a and b > a + 1 is judged by the speed it implies, |p_b - p_a| / ((b - a) dt):

* plausible when it is at most max(2 v_ref, v_ref + 3 m/s) — v_ref the larger of the speeds measured on either
  side (the state's own velocity, else the finite difference within its run of consecutive steps; with none
  measured only the next bound applies) — and at most the type's physical bound ``MAX_SPEED_MPS`` (pedestrian
  7, bicycle 20, any other road user 70 m/s): the steps in between are interpolated linearly (position and
  speed; heading along the shorter arc);
* otherwise the states from b on are unusable: the track goes on from the last state before the gap at constant
  velocity (position + v t along the kept heading, speed kept) up to the scenario's end, the later of the last
  step any obstacle has data for and ``min_end_step`` (the goal's last time step); no later gap is looked at.

Measured on the five Pedestrian Simulator files (40 + 362 + 310 + 100 + 154 pedestrians, all at 1.2 m/s, limit
4.2 m/s): the gaps imply 0.3-166 m/s (median 59-100 m/s per file); 5 of the 966 pedestrians, whose destination
lies within 8 m, are interpolated, the other 961 extrapolated. ZAM_Urban-4_1_S-1's occupancies grow from
0.7 x 1.1 m to 4.5 x 6.9 m (a reachable set), so its track's box is 7.7 x 4.5 m at every step.

``repairs`` has one entry per repaired obstacle saying which branch, over which steps and with which speeds;
``corrected_predictions`` holds each repaired trajectory as a commonroad ``TrajectoryPrediction`` of consecutive
states, which the scenario adapter puts into its scenario so that the collision checker and the plots see the
obstacle the planner sees (commonroad-drivability-checker appends a trajectory's occupancies one step after
another whatever their time steps, so the file's own gapped list would put a destination at step 2).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from mhhtof.runtime.world_model import EgoState, ObstacleType

#: An obstacle this close to the ego's initial state (position [m], heading [rad], speed [m/s]) is the ego.
SELF_MATCH_TOLERANCE = (0.5, 0.2, 1.0)
#: Speed no road user of a type reaches [m/s]: a gap implying more cannot be interpolated (module docstring).
MAX_SPEED_MPS = {ObstacleType.PEDESTRIAN: 7.0, ObstacleType.BICYCLE: 20.0}
#: The bound of every other type [m/s].
MAX_SPEED_OTHER_MPS = 70.0
#: A gap is plausible up to max(GAP_SPEED_FACTOR v_ref, v_ref + GAP_SPEED_MARGIN_MPS) (module docstring).
GAP_SPEED_FACTOR = 2.0
GAP_SPEED_MARGIN_MPS = 3.0
#: Below this speed [m/s] a track's heading from the motion is undefined and the last one is kept.
STANDING_SPEED_MPS = 0.05

_TYPE_MAP = {
    "CAR": ObstacleType.CAR, "TAXI": ObstacleType.CAR, "PRIORITY_VEHICLE": ObstacleType.CAR,
    "PARKED_VEHICLE": ObstacleType.CAR, "TRUCK": ObstacleType.TRUCK, "TRAIN": ObstacleType.TRUCK,
    "BUS": ObstacleType.BUS, "MOTORCYCLE": ObstacleType.MOTORCYCLE, "BICYCLE": ObstacleType.BICYCLE,
    "PEDESTRIAN": ObstacleType.PEDESTRIAN,
}


class TrackReading(NamedTuple):
    """What :func:`obstacle_tracks` returns (K kept obstacles, T scenario time steps): the file's reading, with
    what was dropped and repaired. The planner's view of the same arrays is ``runtime.scenario_tracks.ObstacleTracks``
    (built from the scenario world by ``trainer.planning_context.world_tracks``)."""

    ids: list[int]
    """Kept obstacles, in array order (dynamic by id, then static by id)."""
    states: np.ndarray
    """(K, T, 4) [x m, y m, theta rad, v m/s] of the footprint's centre per step (zeros where invalid)."""
    valid: np.ndarray
    """(K, T) bool: the obstacle exists at that step."""
    static: np.ndarray
    """(K,) bool: a static obstacle."""
    length_m: np.ndarray
    """(K,) footprint length [m] (circles: the diameter)."""
    width_m: np.ndarray
    """(K,) footprint width [m]."""
    types: np.ndarray
    """(K,) int64 ``ObstacleType`` values (static obstacles: STATIC)."""
    dropped: list[tuple[int, str]]
    """(id, reason) of obstacles left out."""
    repairs: list[tuple[int, str]]
    """(id, what was done) of obstacles whose track is not a plain reading of the file (gaps, set-based)."""
    corrected_predictions: dict[int, Any]
    """id -> commonroad ``TrajectoryPrediction`` of consecutive states, for obstacles whose gaps were repaired."""


class _Unusable(ValueError):
    """An obstacle whose data cannot be read (the message says why)."""


class _Track(NamedTuple):
    steps: np.ndarray   # (n,) int64, strictly increasing
    xy: np.ndarray      # (n, 2) [m] reference point of the state (footprint centre for set-based tracks)
    theta: np.ndarray   # (n,) [rad]
    v: np.ndarray       # (n,) [m/s]
    measured: np.ndarray  # (n,) bool: v is the file's value or a finite difference (not a guess)
    note: str = ""      # what reading the file had to decide ("" when nothing)


def obstacle_tracks(scenario, ego: EgoState, min_end_step: int) -> TrackReading:
    """The scenario's obstacles as tracks (see the module docstring); ``min_end_step`` is the goal's last step."""
    from commonroad.prediction.prediction import SetBasedPrediction

    dt = float(scenario.dt)
    dynamic = sorted(scenario.dynamic_obstacles, key=lambda o: o.obstacle_id)
    read: list[tuple[Any, _Track | None, str]] = []  # (obstacle, raw track or None, reason it is unusable)
    for obs in dynamic:
        try:
            read.append((obs, _read_states(obs, dt), ""))
        except _Unusable as exc:
            read.append((obs, None, str(exc)))
    data_end = max([int(t.steps[-1]) for _, t, _ in read if t is not None] + [0])
    end_step = max(data_end, int(min_end_step))

    ids, tracks, static, lengths, widths, types = [], [], [], [], [], []
    dropped, repairs, corrected = [], [], {}
    for obs, raw, reason in read:
        oid = int(obs.obstacle_id)
        if raw is None:
            dropped.append((oid, reason))
            continue
        self_match = _ego_match(obs.initial_state, ego)
        if self_match:
            dropped.append((oid, self_match))
            continue
        kind = int(_TYPE_MAP.get(obs.obstacle_type.name, ObstacleType.UNKNOWN))
        notes = [raw.note] if raw.note else []
        if isinstance(obs.prediction, SetBasedPrediction):
            length, width = _occupancy_extent(obs, raw)
            offset = np.zeros(2)
            notes.append(f"set-based prediction ({len(obs.prediction.occupancy_set)} occupancies, steps "
                         f"{int(raw.steps[0])}-{int(raw.steps[-1])}): a track of the occupancy centres, heading and "
                         f"speed from their motion, footprint {length:.2f} x {width:.2f} m (the largest extent of "
                         "the occupancy shapes)")
        else:
            try:
                length, width, offset = _shape_dims(obs.obstacle_shape)
            except TypeError as exc:
                dropped.append((oid, str(exc)))
                continue
        bound = MAX_SPEED_MPS.get(ObstacleType(kind), MAX_SPEED_OTHER_MPS)
        track, gap_notes = _repair_gaps(raw, dt, bound, end_step)
        if gap_notes:
            notes.extend(gap_notes)
            prediction = _trajectory_prediction(obs, track, length, width)
            if prediction is not None:
                corrected[oid] = prediction
        if notes:
            repairs.append((oid, "; ".join(notes)))
        xy = track.xy
        if np.any(offset != 0.0):  # shape centre offset from the state's position, in the obstacle frame
            c, s_ = np.cos(track.theta), np.sin(track.theta)
            xy = xy + np.column_stack((c * offset[0] - s_ * offset[1], s_ * offset[0] + c * offset[1]))
        ids.append(oid)
        tracks.append((track.steps, np.column_stack((xy, track.theta, track.v))))
        static.append(False)
        lengths.append(length)
        widths.append(width)
        types.append(kind)
    for obs in sorted(scenario.static_obstacles, key=lambda o: o.obstacle_id):
        try:
            length, width, offset = _shape_dims(obs.obstacle_shape)
        except TypeError as exc:
            dropped.append((int(obs.obstacle_id), str(exc)))
            continue
        s0 = obs.initial_state
        th = float(getattr(s0, "orientation", 0.0) or 0.0)
        c, s_ = math.cos(th), math.sin(th)
        x = float(s0.position[0]) + c * offset[0] - s_ * offset[1]
        y = float(s0.position[1]) + s_ * offset[0] + c * offset[1]
        ids.append(int(obs.obstacle_id))
        tracks.append((None, np.array([[x, y, th, 0.0]])))
        static.append(True)
        lengths.append(length)
        widths.append(width)
        types.append(int(ObstacleType.STATIC))

    n_total = max([data_end + 1] + [int(st[-1]) + 1 for st, _ in tracks if st is not None])
    k = len(ids)
    states = np.zeros((k, n_total, 4))
    valid = np.zeros((k, n_total), dtype=bool)
    for row, (steps, values) in enumerate(tracks):
        if steps is None:  # static: every step
            states[row] = values[0]
            valid[row] = True
            continue
        ok = (steps >= 0) & np.isfinite(values).all(axis=1)
        states[row, steps[ok]] = values[ok]
        valid[row, steps[ok]] = True
    return TrackReading(ids, states, valid, np.array(static, dtype=bool), np.array(lengths, dtype=np.float64),
                          np.array(widths, dtype=np.float64), np.array(types, dtype=np.int64), dropped, repairs,
                          corrected)


# ------------------------------------------------------------------------------------------------ reading
def _read_states(obs, dt: float) -> _Track:
    """The obstacle's own states (or occupancy centres) by time step, kinematics filled within runs."""
    from commonroad.prediction.prediction import SetBasedPrediction, TrajectoryPrediction
    from commonroad.scenario.state import PMState

    init = obs.initial_state
    pred = obs.prediction
    if isinstance(pred, SetBasedPrediction):
        return _occupancy_track(obs, dt)
    if pred is not None and not isinstance(pred, TrajectoryPrediction):
        raise _Unusable(f"unsupported prediction {type(pred).__name__}")
    states = [init]
    if pred is not None:
        states += [s for s in pred.trajectory.state_list if _step(s) > _step(init)]
    steps = np.array([_step(s) for s in states], dtype=np.int64)
    xy = np.full((len(states), 2), np.nan)
    theta = np.full(len(states), np.nan)
    vel = np.full(len(states), np.nan)
    for i, s in enumerate(states):
        pos = getattr(s, "position", None)
        try:
            p = np.asarray(pos, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            p = np.zeros(0)
        if pos is None or p.size != 2 or not np.isfinite(p).all():
            raise _Unusable(f"its state at time step {int(steps[i])} has no finite (x, y) position "
                            f"(got {pos!r})")
        xy[i] = p
        vx, orientation = _number(getattr(s, "velocity", None)), _number(getattr(s, "orientation", None))
        vy = _number(s.velocity_y) if isinstance(s, PMState) else math.nan  # ExtendedPMState's is derived
        if math.isfinite(vy):  # point-mass state: velocity is v_x, velocity_y v_y
            vel[i] = math.hypot(vx, vy) if math.isfinite(vx) else math.nan
            if not math.isfinite(orientation) and math.isfinite(vx):
                orientation = math.atan2(vy, vx)
        else:
            vel[i] = vx
        theta[i] = orientation
    order = np.argsort(steps, kind="stable")
    steps, xy, theta, vel = steps[order], xy[order], theta[order], vel[order]
    note = ""
    repeated = np.diff(steps) == 0
    if np.any(repeated):  # the last state listed for a step wins (ZAM_Urban-3_155's car lists step 1 twice)
        keep = np.append(~repeated, True)
        twice = sorted({int(k) for k in steps[1:][repeated]})
        note = (f"time step(s) {', '.join(map(str, twice[:5]))}{' ...' if len(twice) > 5 else ''} listed more than "
                "once: the last state listed for each is kept")
        steps, xy, theta, vel = steps[keep], xy[keep], theta[keep], vel[keep]
    return _filled(steps, xy, theta, vel, dt)._replace(note=note)


def _occupancy_track(obs, dt: float) -> _Track:
    """A set-based prediction as the track of its occupancy centres (module docstring)."""
    from commonroad.common.util import Interval

    init = obs.initial_state
    t0 = _step(init)
    shapes: dict[int, list] = {}
    for occ in obs.prediction.occupancy_set:
        ts = occ.time_step
        if isinstance(ts, Interval):
            span = range(int(math.ceil(ts.start)), int(math.floor(ts.end)) + 1)
        else:
            span = range(int(ts), int(ts) + 1)
        for k in span:
            if k > t0:
                shapes.setdefault(k, []).append(occ.shape)
    steps = np.array([t0] + sorted(shapes), dtype=np.int64)
    xy = np.full((steps.size, 2), np.nan)
    theta = np.full(steps.size, np.nan)
    vel = np.full(steps.size, np.nan)
    first = obs.occupancy_at_time(t0)
    xy[0] = _centroid([first.shape]) if first is not None else np.asarray(init.position, dtype=np.float64)
    theta[0] = _number(getattr(init, "orientation", None))
    vel[0] = _number(getattr(init, "velocity", None))
    for i, k in enumerate(steps[1:], start=1):
        xy[i] = _centroid(shapes[int(k)])
    if not np.isfinite(xy).all():
        raise _Unusable("its occupancy set has shapes without a finite centre")
    return _filled(steps, xy, theta, vel, dt)


def _filled(steps: np.ndarray, xy: np.ndarray, theta: np.ndarray, vel: np.ndarray, dt: float) -> _Track:
    """Missing heading and speed from finite differences within each run of consecutive steps (the heading is
    kept while the motion stands still). ``measured`` flags speeds the file gives or differences measure."""
    measured = np.isfinite(vel)
    runs = np.split(np.arange(steps.size), np.flatnonzero(np.diff(steps) != 1) + 1)
    for run in runs:
        if run.size >= 2:
            t = steps[run] * dt
            vx = np.gradient(xy[run, 0], t)
            vy = np.gradient(xy[run, 1], t)
            speed = np.hypot(vx, vy)
            heading = np.arctan2(vy, vx)
            measured[run] = True
        else:
            speed = np.zeros(1)
            heading = np.full(1, np.nan)
        missing_v = ~np.isfinite(vel[run])
        vel[run[missing_v]] = speed[missing_v]
        missing_th = ~np.isfinite(theta[run])
        moving = speed > STANDING_SPEED_MPS
        theta[run[missing_th & moving]] = heading[missing_th & moving]
    # headings still missing (standing, or a lone state): the last known one, else the next, else 0
    known = np.flatnonzero(np.isfinite(theta))
    if known.size == 0:
        theta[:] = 0.0
    else:
        idx = np.searchsorted(known, np.arange(steps.size), side="right") - 1
        theta[:] = np.where(idx >= 0, theta[known[np.maximum(idx, 0)]], theta[known[0]])
    return _Track(steps, xy, theta, vel, measured)


# ------------------------------------------------------------------------------------------------ gaps
def _repair_gaps(track: _Track, dt: float, v_bound_mps: float, end_step: int) -> tuple[_Track, list[str]]:
    """Interpolate plausible gaps, cut at the first implausible one and extrapolate (module docstring)."""
    steps, xy, theta, vel, measured = track[:5]
    if steps.size < 2 or np.all(np.diff(steps) == 1):
        return track, []
    parts = [(steps[:1], xy[:1], theta[:1], vel[:1], measured[:1])]
    notes: list[str] = []
    for i in range(steps.size - 1):
        a, b = int(steps[i]), int(steps[i + 1])
        nxt = (steps[i + 1:i + 2], xy[i + 1:i + 2], theta[i + 1:i + 2], vel[i + 1:i + 2], measured[i + 1:i + 2])
        if b == a + 1:
            parts.append(nxt)
            continue
        gap_s = (b - a) * dt
        implied = float(np.hypot(*(xy[i + 1] - xy[i]))) / gap_s
        sides = [abs(float(vel[j])) for j in (i, i + 1) if measured[j]]
        limit = v_bound_mps
        if sides:
            v_ref = max(sides)
            limit = min(limit, max(GAP_SPEED_FACTOR * v_ref, v_ref + GAP_SPEED_MARGIN_MPS))
        measured_txt = f"measured {max(sides):.2f} m/s" if sides else "no speed measured"
        if implied <= limit:
            k = np.arange(a + 1, b)
            w = (k - a) / (b - a)
            dth = (theta[i + 1] - theta[i] + math.pi) % (2.0 * math.pi) - math.pi
            parts.append((k, xy[i] + w[:, None] * (xy[i + 1] - xy[i]), theta[i] + w * dth,
                          vel[i] + w * (vel[i + 1] - vel[i]), np.zeros(k.size, dtype=bool)))
            parts.append(nxt)
            notes.append(f"steps {a + 1}-{b - 1} interpolated (the gap from step {a} to {b} implies {implied:.1f} "
                         f"m/s; {measured_txt}, limit {limit:.1f} m/s)")
            continue
        k = np.arange(a + 1, max(end_step, a) + 1)
        c, s_ = math.cos(theta[i]), math.sin(theta[i])
        travel = vel[i] * (k - a) * dt
        parts.append((k, xy[i] + np.column_stack((travel * c, travel * s_)), np.full(k.size, theta[i]),
                      np.full(k.size, vel[i]), np.zeros(k.size, dtype=bool)))
        reach = f" to step {int(k[-1])}" if k.size else " (the scenario ends there)"
        notes.append(f"the {steps.size - i - 1} state(s) from step {b} on are unusable (the gap from step {a} to {b} "
                     f"implies {implied:.1f} m/s; {measured_txt}, limit {limit:.1f} m/s): constant velocity from "
                     f"step {a} ({float(vel[i]):.2f} m/s, heading {float(theta[i]):.2f} rad){reach}")
        break
    joined = [np.concatenate([p[f] for p in parts]) for f in range(5)]
    return _Track(joined[0].astype(np.int64), joined[1], joined[2], joined[3], joined[4].astype(bool),
                  track.note), notes


def _trajectory_prediction(obs, track: _Track, length_m: float, width_m: float):
    """A commonroad TrajectoryPrediction of the repaired track after the initial state (None: nothing after it).
    Set-based obstacles get their conservative box as the shape."""
    from commonroad.geometry.shape import Rectangle
    from commonroad.prediction.prediction import SetBasedPrediction, TrajectoryPrediction
    from commonroad.scenario.state import CustomState
    from commonroad.scenario.trajectory import Trajectory

    if track.steps.size < 2:
        return None
    shape = Rectangle(length_m, width_m) if isinstance(obs.prediction, SetBasedPrediction) else obs.obstacle_shape
    states = [CustomState(time_step=int(k), position=np.array(p, dtype=np.float64), orientation=float(th),
                          velocity=float(v))
              for k, p, th, v in zip(track.steps[1:], track.xy[1:], track.theta[1:], track.v[1:])]
    return TrajectoryPrediction(Trajectory(int(track.steps[1]), states), shape)


# ------------------------------------------------------------------------------------------------ helpers
def _ego_match(s0, ego: EgoState) -> str:
    """Why the obstacle's first state is the ego's initial state ("" when it is not)."""
    pos_tol, ang_tol, v_tol = SELF_MATCH_TOLERANCE
    pos = getattr(s0, "position", None)
    if pos is None:
        return ""
    d = math.hypot(float(pos[0]) - ego.x_m, float(pos[1]) - ego.y_m)
    dth = abs((float(getattr(s0, "orientation", ego.theta_rad) or 0.0) - ego.theta_rad + math.pi)
              % (2 * math.pi) - math.pi)
    dv = abs(float(getattr(s0, "velocity", ego.v_mps) or 0.0) - ego.v_mps)
    if d <= pos_tol and dth <= ang_tol and dv <= v_tol:
        return (f"its state at time step {_step(s0)} is the ego's initial state ({d:.2f} m, {dth:.2f} rad, "
                f"{dv:.2f} m/s apart): the ego recorded as an obstacle")
    return ""


def _step(state) -> int:
    ts = getattr(state, "time_step", None)
    try:
        return int(ts)
    except (TypeError, ValueError):
        raise _Unusable(f"a state has no integer time step (got {ts!r})") from None


def _number(value) -> float:
    """float(value), NaN for None or anything that is not a finite-or-not real number (e.g. an Interval)."""
    if value is None:
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _vertices(shape) -> np.ndarray:
    """(n, 2) outline vertices [m] of a commonroad shape (a shape group: all its shapes'); a circle as the
    64-gon around it (its ``shapely_object`` is a disc of HALF the radius in commonroad-io 2024.3)."""
    from commonroad.geometry.shape import Circle

    parts = getattr(shape, "shapes", None)
    if parts is not None:
        return np.vstack([_vertices(p) for p in parts])
    if isinstance(shape, Circle):
        phi = np.linspace(0.0, 2.0 * math.pi, 64, endpoint=False)
        r = float(shape.radius) / math.cos(math.pi / 64)
        return np.asarray(shape.center, dtype=np.float64) + r * np.column_stack((np.cos(phi), np.sin(phi)))
    return np.asarray(shape.shapely_object.exterior.coords, dtype=np.float64)


def _centroid(shapes: list) -> np.ndarray:
    """(2,) mean of the shapes' centroids [m] (a shape group: of its shapes)."""
    points = []
    for shape in shapes:
        parts = getattr(shape, "shapes", None) or [shape]
        points.extend(np.array(p.shapely_object.centroid.coords[0], dtype=np.float64) for p in parts)
    return np.mean(points, axis=0)


def _occupancy_extent(obs, track: _Track) -> tuple[float, float]:
    """(length, width) [m] of a box about each occupancy's centre, along its heading, that contains them all."""
    from commonroad.common.util import Interval

    by_step: dict[int, list] = {}
    first = obs.occupancy_at_time(int(track.steps[0]))
    if first is not None:
        by_step[int(track.steps[0])] = [first.shape]
    for occ in obs.prediction.occupancy_set:
        ts = occ.time_step
        span = (range(int(math.ceil(ts.start)), int(math.floor(ts.end)) + 1) if isinstance(ts, Interval)
                else range(int(ts), int(ts) + 1))
        for k in span:
            by_step.setdefault(k, []).append(occ.shape)
    half_l, half_w = 0.0, 0.0
    for i, k in enumerate(track.steps):
        for shape in by_step.get(int(k), []):
            rel = _vertices(shape) - track.xy[i]
            c, s_ = math.cos(track.theta[i]), math.sin(track.theta[i])
            half_l = max(half_l, float(np.max(np.abs(rel[:, 0] * c + rel[:, 1] * s_))))
            half_w = max(half_w, float(np.max(np.abs(-rel[:, 0] * s_ + rel[:, 1] * c))))
    if half_l <= 0.0 or half_w <= 0.0:
        raise _Unusable("its occupancy set has no extent")
    return 2.0 * half_l, 2.0 * half_w


def _shape_dims(shape) -> tuple[float, float, np.ndarray]:
    """(length, width, centre offset (2,) in the obstacle frame) of a commonroad shape [m]."""
    from commonroad.geometry.shape import Circle, Polygon, Rectangle, ShapeGroup
    if isinstance(shape, Rectangle):
        return float(shape.length), float(shape.width), np.asarray(shape.center, dtype=np.float64)
    if isinstance(shape, Circle):
        return 2.0 * float(shape.radius), 2.0 * float(shape.radius), np.asarray(shape.center, dtype=np.float64)
    if isinstance(shape, (Polygon, ShapeGroup)):
        verts = (np.asarray(shape.vertices) if isinstance(shape, Polygon)
                 else np.vstack([np.asarray(getattr(s, "vertices", [s.center])) for s in shape.shapes]))
        lo, hi = verts.min(axis=0), verts.max(axis=0)
        return float(hi[0] - lo[0]), float(hi[1] - lo[1]), 0.5 * (lo + hi)
    raise TypeError(f"unsupported obstacle shape {type(shape).__name__}")


__all__ = ["TrackReading", "obstacle_tracks", "SELF_MATCH_TOLERANCE", "MAX_SPEED_MPS", "MAX_SPEED_OTHER_MPS",
           "GAP_SPEED_FACTOR", "GAP_SPEED_MARGIN_MPS"]
