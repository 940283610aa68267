"""The planner's world model (SPEC §2): reference path, corridor, obstacles, ego state. numpy only.

ReferencePath construction (documented choice, SPEC §2 "smooth enough that kappa is finite and continuous"):
1. validate the points (finite, >= 2 distinct, no self-overlap) and drop repeated points;
2. resample the polyline at ``ds_m / 4`` by linear interpolation along its arc length;
3. smooth it with repeated [1/4, 1/2, 1/4] binomial passes (a discrete Gaussian of standard deviation
   ``smoothing_m``), the ends extended by point reflection so straight ends stay straight;
4. resample the smooth curve at a uniform spacing (the largest ds <= ``ds_m`` that divides its length);
5. theta from central differences of x, y (unwrapped), kappa = dtheta/ds and dkappa/ds by central
   differences (numpy.gradient, second order inside). The Gaussian smoothing cuts a corner's curvature peak
   into a bell of width ~``smoothing_m``; on a circle of radius R it shrinks R by about smoothing_m^2 / 2R.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from mhhtof.runtime.kernels import frenet as _fk
from mhhtof.runtime.kernels.layout import (C_XX, C_XY, C_YY, G_HALF_LENGTH, G_HALF_WIDTH, G_MASS,
                                           N_REF_FIELDS, R_COS, R_D_LEFT, R_D_LEFT_AHEAD, R_D_LEFT_BEHIND, R_D_RIGHT,
                                           R_D_RIGHT_AHEAD, R_D_RIGHT_BEHIND, R_DKAPPA, R_KAPPA,
                                           R_SIN, R_THETA, R_X, R_Y)

#: Points closer than this are one point [m].
DUPLICATE_TOLERANCE_M = 1e-6
#: Most samples of the fine (ds_m / 4) resampling: bounds memory and time for a tiny ds_m or a huge path.
MAX_FINE_SAMPLES = 4_000_000
#: Most element updates of the binomial smoothing (passes x samples): a huge smoothing_m would run for hours.
MAX_SMOOTHING_WORK = 200_000_000
#: Largest |value| accepted in obstacle states [m, rad, m/s]: beyond it squares and kinetic energies overflow
#: (garbage costs); no real road user is 1e6 km away or faster than light.
MAX_OBSTACLE_ABS = 1e9


def _real(value) -> bool:
    """A finite real number (numpy scalars included), not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def _segments_cross(p: np.ndarray) -> tuple[int, int] | None:
    """First pair (i, j) of polyline segments that overlap: j >= i + 2 intersecting or touching, or j = i + 1
    folding straight back; None when none.

    p: (n, 2). Exact orientation tests, vectorised over all pairs in blocks (bounding boxes first).
    """
    a = p[:-1]
    b = p[1:]
    m = a.shape[0]
    # adjacent segments overlap only when the path folds straight back on itself
    e = b - a
    if m >= 2:
        cross = e[:-1, 0] * e[1:, 1] - e[:-1, 1] * e[1:, 0]
        dot = (e[:-1] * e[1:]).sum(axis=1)
        norms = np.hypot(e[:-1, 0], e[:-1, 1]) * np.hypot(e[1:, 0], e[1:, 1])
        fold = np.nonzero((np.abs(cross) <= 1e-9 * norms) & (dot < 0))[0]
        if fold.size:
            return int(fold[0]), int(fold[0]) + 1
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    scale = max(float(np.abs(p).max()), 1.0)
    eps = 1e-12 * scale * scale

    def orient(ax, ay, bx, by, cx, cy):
        return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)

    block = max(1, 4_000_000 // max(m, 1))
    for start in range(0, m, block):
        i = np.arange(start, min(m, start + block))[:, None]
        j = np.arange(m)[None, :]
        mask = j >= i + 2
        mask &= (lo[i, 0] <= hi[j, 0]) & (lo[j, 0] <= hi[i, 0]) & (lo[i, 1] <= hi[j, 1]) & (lo[j, 1] <= hi[i, 1])
        if not mask.any():
            continue
        ii, jj = np.nonzero(mask)
        ii = ii + start
        ax, ay, bx, by = a[ii, 0], a[ii, 1], b[ii, 0], b[ii, 1]
        cx, cy, dx, dy = a[jj, 0], a[jj, 1], b[jj, 0], b[jj, 1]
        o1 = orient(ax, ay, bx, by, cx, cy)
        o2 = orient(ax, ay, bx, by, dx, dy)
        o3 = orient(cx, cy, dx, dy, ax, ay)
        o4 = orient(cx, cy, dx, dy, bx, by)
        proper = (o1 * o2 <= eps) & (o3 * o4 <= eps)
        # collinear pairs pass the test above only if their boxes overlap, which the mask already ensured,
        # but collinear disjoint pieces on one line have o1 = o2 = 0: check the projections overlap.
        collinear = (np.abs(o1) <= eps) & (np.abs(o2) <= eps)
        if collinear.any():
            ex, ey = bx - ax, by - ay
            t_c = (cx - ax) * ex + (cy - ay) * ey
            t_d = (dx - ax) * ex + (dy - ay) * ey
            len2 = ex * ex + ey * ey
            overlap = (np.maximum(t_c, t_d) >= 0) & (np.minimum(t_c, t_d) <= len2)
            proper = np.where(collinear, overlap, proper)
        hit = np.nonzero(proper)[0]
        if hit.size:
            return int(ii[hit[0]]), int(jj[hit[0]])
    return None


def _resample(p: np.ndarray, step: float) -> np.ndarray:
    """Polyline p (n, 2) resampled at (at most) step along its arc length, both ends kept."""
    seg = np.hypot(np.diff(p[:, 0]), np.diff(p[:, 1]))
    s = np.concatenate(([0.0], np.cumsum(seg)))
    n = max(2, int(math.ceil(s[-1] / step - 1e-9)) + 1)
    s_new = np.linspace(0.0, s[-1], n)
    return np.column_stack((np.interp(s_new, s, p[:, 0]), np.interp(s_new, s, p[:, 1])))


def _smooth(p: np.ndarray, sigma_samples: float) -> np.ndarray:
    """Binomial smoothing of p (n, 2), n_passes = round(2 sigma^2), ends extended by point reflection."""
    n_passes = int(round(2.0 * sigma_samples * sigma_samples))
    if n_passes <= 0 or p.shape[0] < 3:
        return p
    pad = n_passes + 1
    pad = min(pad, p.shape[0] - 1)
    head = 2.0 * p[0] - p[pad:0:-1]
    tail = 2.0 * p[-1] - p[-2:-pad - 2:-1]
    q = np.concatenate((head, p, tail))
    for _ in range(n_passes):
        q[1:-1] = 0.25 * q[:-2] + 0.5 * q[1:-1] + 0.25 * q[2:]
    return q[pad:pad + p.shape[0]]


@dataclass(frozen=True, eq=False)
class ReferencePath:
    """Uniformly sampled, smoothed reference path (SPEC §2). Arrays are (n,), sample i at s = i * ds_m."""

    s: np.ndarray
    """Arc length [m], s[0] = 0."""
    x: np.ndarray
    """x [m]."""
    y: np.ndarray
    """y [m]."""
    theta: np.ndarray
    """Heading [rad], unwrapped (continuous)."""
    kappa: np.ndarray
    """Curvature [1/m], positive turning left."""
    dkappa: np.ndarray
    """d kappa / ds [1/m^2]."""
    ds_m: float
    """Uniform sample spacing [m]."""

    @classmethod
    def from_points(cls, xy: np.ndarray, ds_m: float = 0.5, smoothing_m: float = 1.0) -> "ReferencePath":
        """Validated, resampled, smoothed path through the points xy (N, 2) [m].

        ValueError (naming ``xy``/``ds_m``) for NaN/inf, fewer than 2 distinct points, or a self-overlapping
        polyline (a segment touching or crossing a non-adjacent one). Repeated consecutive points are dropped.
        """
        if not (_real(ds_m) and ds_m > 0):
            raise ValueError(f"ReferencePath ds_m must be a finite number > 0, got {ds_m!r}")
        if not (_real(smoothing_m) and smoothing_m >= 0):
            raise ValueError(f"ReferencePath smoothing_m must be finite and >= 0, got {smoothing_m!r}")
        ds_m = float(ds_m)
        smoothing_m = float(smoothing_m)
        try:
            p = np.array(xy, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"reference path xy must be an (N, 2) array of numbers: {exc}") from None
        if p.ndim != 2 or p.shape[1] != 2:
            raise ValueError(f"reference path xy must have shape (N, 2), got {p.shape}")
        if not np.isfinite(p).all():
            raise ValueError("reference path xy contains NaN or inf")
        if p.shape[0] >= 2:
            step = np.hypot(np.diff(p[:, 0]), np.diff(p[:, 1]))
            keep = np.concatenate(([True], step > DUPLICATE_TOLERANCE_M))
            p = p[keep]
        if p.shape[0] < 2:
            raise ValueError(f"reference path xy needs at least 2 distinct points, got {p.shape[0]}")
        crossing = _segments_cross(p)
        if crossing is not None:
            i, j = crossing
            raise ValueError(f"reference path xy is self-overlapping: segment {i} meets segment {j}")
        length = float(np.hypot(np.diff(p[:, 0]), np.diff(p[:, 1])).sum())
        n_fine = length / (ds_m / 4.0)
        if not n_fine <= MAX_FINE_SAMPLES:
            raise ValueError(f"reference path xy ({length:.6g} m) at ds_m = {ds_m!r} needs {n_fine:.3g} samples "
                             f"(at most {MAX_FINE_SAMPLES} at ds_m / 4): use a larger ds_m")
        sigma = smoothing_m / (ds_m / 4.0)
        if 2.0 * sigma * sigma * n_fine > MAX_SMOOTHING_WORK:
            raise ValueError(f"ReferencePath smoothing_m = {smoothing_m!r} is too large for ds_m = {ds_m!r} on a "
                             f"{length:.6g} m path (the smoothing would take hours): use a smaller smoothing_m "
                             "or a larger ds_m")
        fine = _resample(p, ds_m / 4.0)
        smooth = _smooth(fine, smoothing_m / (ds_m / 4.0))
        q = _resample(smooth, ds_m)
        return cls._from_uniform(q)

    @classmethod
    def _from_uniform(cls, q: np.ndarray) -> "ReferencePath":
        seg = np.hypot(np.diff(q[:, 0]), np.diff(q[:, 1]))
        length = float(seg.sum())
        n = q.shape[0]
        ds = length / (n - 1)
        s = np.arange(n) * ds
        if n >= 3:
            dx = np.gradient(q[:, 0], ds)
            dy = np.gradient(q[:, 1], ds)
            theta = np.unwrap(np.arctan2(dy, dx))
            kappa = np.gradient(theta, ds)
            dkappa = np.gradient(kappa, ds)
        else:
            theta = np.full(n, math.atan2(q[1, 1] - q[0, 1], q[1, 0] - q[0, 0]))
            kappa = np.zeros(n)
            dkappa = np.zeros(n)
        arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in (s, q[:, 0], q[:, 1], theta, kappa, dkappa)]
        for a in arrays:
            a.setflags(write=False)
        return cls(*arrays, ds_m=ds)

    @property
    def length_m(self) -> float:
        """Path length [m]."""
        return float(self.s[-1])

    @property
    def n_points(self) -> int:
        return int(self.s.shape[0])

    def kernel_array(self, d_left_m: np.ndarray | float = 0.0, d_right_m: np.ndarray | float = 0.0,
                     reach_m: float = 0.0) -> np.ndarray:
        """The kernels' ``ref`` array, float64 (N_REF_FIELDS, n), with the corridor edges filled in.

        reach_m [m]: the rows R_D_*_AHEAD / R_D_*_BEHIND hold the edges at s + reach_m and s - reach_m (end
        values beyond the ends), where a footprint reaching that far ahead of and behind its reference point
        has its front and rear corners (the planner passes half the ego's length; 0 for a disc).
        """
        ref = np.zeros((N_REF_FIELDS, self.n_points))
        left = np.broadcast_to(np.asarray(d_left_m, dtype=np.float64), (self.n_points,))
        right = np.broadcast_to(np.asarray(d_right_m, dtype=np.float64), (self.n_points,))
        ahead, behind = self.s + float(reach_m), self.s - float(reach_m)
        ref[R_D_LEFT_AHEAD] = np.interp(ahead, self.s, left)
        ref[R_D_LEFT_BEHIND] = np.interp(behind, self.s, left)
        ref[R_D_RIGHT_AHEAD] = np.interp(ahead, self.s, right)
        ref[R_D_RIGHT_BEHIND] = np.interp(behind, self.s, right)
        ref[R_X] = self.x
        ref[R_Y] = self.y
        ref[R_THETA] = self.theta
        ref[R_KAPPA] = self.kappa
        ref[R_DKAPPA] = self.dkappa
        ref[R_D_LEFT] = d_left_m
        ref[R_D_RIGHT] = d_right_m
        ref[R_COS] = np.cos(self.theta)
        ref[R_SIN] = np.sin(self.theta)
        return ref

    def project(self, x, y):
        """Frenet (s, d) [m] of Cartesian point(s) (x, y): nearest-segment projection (kernel).

        Scalars give floats, arrays give arrays of the broadcast shape.
        """
        if isinstance(x, (float, int)) and isinstance(y, (float, int)):  # one point (each cycle): no broadcasting
            pts = np.array([[x, y]], dtype=np.float64)
            out = np.empty((1, 2))
            _fk.project_points(self._ref(), self.ds_m, pts, out)
            if not (math.isfinite(pts[0, 0]) and math.isfinite(pts[0, 1])):
                return math.nan, math.nan                 # a non-finite point has no projection
            return float(out[0, 0]), float(out[0, 1])
        xa, ya = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
        pts = np.ascontiguousarray(np.column_stack((xa.ravel(), ya.ravel())))
        out = np.empty_like(pts)
        _fk.project_points(self._ref(), self.ds_m, pts, out)
        out[~np.isfinite(pts).all(axis=1)] = np.nan        # a non-finite point has no projection
        if xa.ndim == 0:
            return float(out[0, 0]), float(out[0, 1])
        return out[:, 0].reshape(xa.shape), out[:, 1].reshape(xa.shape)

    def to_cartesian(self, s, d):
        """Cartesian (x, y) [m] of Frenet point(s) (s, d): r(s) + d n(s); straight extension beyond the ends."""
        sa, da = np.broadcast_arrays(np.asarray(s, dtype=np.float64), np.asarray(d, dtype=np.float64))
        sd = np.ascontiguousarray(np.column_stack((sa.ravel(), da.ravel())))
        out = np.empty_like(sd)
        _fk.to_cartesian_points(self._ref(), self.ds_m, sd, out)
        if sa.ndim == 0:
            return float(out[0, 0]), float(out[0, 1])
        return out[:, 0].reshape(sa.shape), out[:, 1].reshape(sa.shape)

    def _ref(self) -> np.ndarray:
        cached = self.__dict__.get("_ref_cache")
        if cached is None:
            cached = self.kernel_array()
            object.__setattr__(self, "_ref_cache", cached)
        return cached


@dataclass(frozen=True, eq=False)
class Corridor:
    """Lateral corridor: lane (or sidewalk) EDGE offsets along ``reference_path.s`` (SPEC §2).

    d_left_m > d_right_m at every sample (usually d_left > 0 > d_right). The planner subtracts the ego
    half-width itself, so these are the physical edges.
    """

    reference_path: ReferencePath
    d_left_m: np.ndarray
    """(n,) left edge offset [m] at each reference sample."""
    d_right_m: np.ndarray
    """(n,) right edge offset [m] at each reference sample."""

    def __post_init__(self) -> None:
        if not isinstance(self.reference_path, ReferencePath):
            raise ValueError(f"Corridor.reference_path must be a ReferencePath, got "
                             f"{type(self.reference_path).__name__}")
        n = self.reference_path.n_points
        for name in ("d_left_m", "d_right_m"):
            try:
                arr = np.array(getattr(self, name), dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(f"Corridor.{name} must be an array of numbers") from None
            if arr.ndim == 0:
                arr = np.full(n, float(arr))
            if arr.shape != (n,):
                raise ValueError(f"Corridor.{name} must have shape ({n},) (one value per reference sample), "
                                 f"got {arr.shape}")
            if not np.isfinite(arr).all():
                raise ValueError(f"Corridor.{name} contains NaN or inf")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if not (self.d_left_m > self.d_right_m).all():
            raise ValueError("Corridor.d_left_m must be greater than Corridor.d_right_m at every sample")

    @classmethod
    def constant(cls, reference_path: ReferencePath, d_left_m: float, d_right_m: float) -> "Corridor":
        """A corridor with constant edge offsets [m]."""
        n = reference_path.n_points
        return cls(reference_path, np.full(n, float(d_left_m)), np.full(n, float(d_right_m)))

    def bounds_at(self, s: float) -> tuple[float, float]:
        """(d_left, d_right) [m] at arc length s (linear interpolation, end values beyond the ends)."""
        return (float(np.interp(s, self.reference_path.s, self.d_left_m)),
                float(np.interp(s, self.reference_path.s, self.d_right_m)))

    def kernel_array(self, reach_m: float = 0.0) -> np.ndarray:
        """The kernels' ``ref`` array with this corridor's edges (N_REF_FIELDS, n); reach_m as
        ``ReferencePath.kernel_array``."""
        return self.reference_path.kernel_array(self.d_left_m, self.d_right_m, reach_m)


class ObstacleType(IntEnum):
    """Obstacle classes (CommonRoad's obstacle types folded to what the costs distinguish)."""

    UNKNOWN = 0
    CAR = 1
    TRUCK = 2
    BUS = 3
    MOTORCYCLE = 4
    BICYCLE = 5
    PEDESTRIAN = 6
    STATIC = 7


#: The obstacle types that are people: the walkers and the riders the ego keeps a personal space to
#: (the planner's ``PlannerConfig.person_clearance_m``, the evaluation's close passes, the reward's).
PERSON_TYPES: tuple[int, ...] = (int(ObstacleType.PEDESTRIAN), int(ObstacleType.BICYCLE))

#: Mass m_j by type [kg] (MTO's obstacle force, SPEC §6). Typical values: a mid-size car, a 2-axle truck,
#: a city bus, a motorcycle with rider, a bicycle with rider, an adult. UNKNOWN is treated as a car. STATIC
#: obstacles do not move, so their kinetic energy (the force's scale) is zero whatever the mass.
OBSTACLE_MASS_KG: dict[ObstacleType, float] = {
    ObstacleType.UNKNOWN: 1500.0, ObstacleType.CAR: 1500.0, ObstacleType.TRUCK: 10000.0,
    ObstacleType.BUS: 12000.0, ObstacleType.MOTORCYCLE: 250.0, ObstacleType.BICYCLE: 90.0,
    ObstacleType.PEDESTRIAN: 75.0, ObstacleType.STATIC: 1500.0,
}
_MASS_TABLE = np.array([OBSTACLE_MASS_KG[ObstacleType(i)] for i in range(len(ObstacleType))])


def covariance_model(states: np.ndarray, dt_s: float, sigma0_m: float, sigma_rate_lon_mps: float,
                     sigma_rate_lat_mps: float, out: np.ndarray | None = None) -> np.ndarray:
    """Position covariance [sxx, sxy, syy] (K, n, 3) of predictions states (K, n, 4) (SPEC §2).

    Sigma(t) = R(theta) diag(s_lon^2, s_lat^2) R(theta)^T, s(t) = sigma0 + rate * t, t = k * dt.
    """
    k_steps = states.shape[1]
    t = np.arange(k_steps) * dt_s
    lon2 = (sigma0_m + sigma_rate_lon_mps * t) ** 2
    lat2 = (sigma0_m + sigma_rate_lat_mps * t) ** 2
    c = np.cos(states[:, :, 2])
    s = np.sin(states[:, :, 2])
    if out is None:
        out = np.empty(states.shape[:2] + (3,))
    out[:, :, C_XX] = c * c * lon2 + s * s * lat2
    out[:, :, C_XY] = c * s * (lon2 - lat2)
    out[:, :, C_YY] = s * s * lon2 + c * c * lat2
    return out


@dataclass(frozen=True, eq=False)
class ObstacleSet:
    """K predicted obstacles over the planner's steps (SPEC §2). Build with ``from_arrays`` or ``empty``."""

    states: np.ndarray
    """float64 (K, n_steps, 4) [x, y, theta, v], step k at t0 + k * dt (zeros where invalid)."""
    cov: np.ndarray
    """float64 (K, n_steps, 3) position covariance [sxx, sxy, syy] [m^2]."""
    geom: np.ndarray
    """float64 (K, 3) [half_length, half_width, mass_kg]."""
    valid: np.ndarray
    """bool (K, n_steps): the obstacle exists at that step."""
    types: np.ndarray
    """int64 (K,) ObstacleType values."""
    dt_s: float = 0.1
    """Time step of the predictions [s]."""

    def __len__(self) -> int:
        return int(self.states.shape[0])

    @property
    def n_steps(self) -> int:
        return int(self.states.shape[1])

    @classmethod
    def empty(cls, n_steps: int, dt_s: float = 0.1) -> "ObstacleSet":
        """No obstacles."""
        return cls(np.zeros((0, n_steps, 4)), np.zeros((0, n_steps, 3)), np.zeros((0, 3)),
                   np.zeros((0, n_steps), dtype=bool), np.zeros(0, dtype=np.int64), dt_s)

    @classmethod
    def from_arrays(cls, states: np.ndarray, length_m: np.ndarray, width_m: np.ndarray, types: np.ndarray,
                    valid: np.ndarray | None = None, dt_s: float = 0.1, sigma0_m: float = 0.2,
                    sigma_rate_lon_mps: float = 0.3, sigma_rate_lat_mps: float = 0.1) -> "ObstacleSet":
        """Validated obstacle set. states (K, n_steps, 4) [x, y, theta, v]; length_m, width_m, types (K,);
        valid (K, n_steps) bool or None (all valid). Values at invalid steps are ignored (may be NaN)."""
        try:
            st = np.array(states, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError("ObstacleSet states must be a (K, n_steps, 4) array of numbers") from None
        if st.ndim != 3 or st.shape[2] != 4:
            raise ValueError(f"ObstacleSet states must have shape (K, n_steps, 4), got {st.shape}")
        k, n = st.shape[:2]
        if valid is None:
            val = np.ones((k, n), dtype=bool)
        else:
            val = np.array(valid, dtype=bool)
            if val.shape != (k, n):
                raise ValueError(f"ObstacleSet valid must have shape {(k, n)}, got {val.shape}")
        st[~val] = 0.0
        if not np.isfinite(st).all():
            raise ValueError("ObstacleSet states contain NaN or inf at valid steps")
        if (np.abs(st) > MAX_OBSTACLE_ABS).any():
            raise ValueError(f"ObstacleSet states must be within +-{MAX_OBSTACLE_ABS:g} [m, rad, m/s] at valid steps")
        for name, value, low in (("dt_s", dt_s, None), ("sigma0_m", sigma0_m, 0.0),
                                 ("sigma_rate_lon_mps", sigma_rate_lon_mps, 0.0),
                                 ("sigma_rate_lat_mps", sigma_rate_lat_mps, 0.0)):
            if not (_real(value) and (value > 0 if low is None else value >= low)):
                raise ValueError(f"ObstacleSet {name} must be a finite number {'> 0' if low is None else '>= 0'}, "
                                 f"got {value!r}")
        geom = np.empty((k, 3))
        for name, arr, col in (("length_m", length_m, G_HALF_LENGTH), ("width_m", width_m, G_HALF_WIDTH)):
            try:
                a = np.asarray(arr, dtype=np.float64).reshape(-1) if np.ndim(arr) else np.full(k, float(arr))
            except (TypeError, ValueError):
                raise ValueError(f"ObstacleSet {name} must be ({k},) numbers [m]") from None
            if a.shape != (k,):
                raise ValueError(f"ObstacleSet {name} must have shape ({k},), got {a.shape}")
            if not (np.isfinite(a).all() and (a > 0).all()):
                raise ValueError(f"ObstacleSet {name} must be finite and > 0")
            geom[:, col] = 0.5 * a
        ty = np.asarray(types).reshape(-1) if np.ndim(types) else np.asarray([types] * k)
        if ty.shape != (k,):
            raise ValueError(f"ObstacleSet types must have shape ({k},), got {ty.shape}")
        if k and ty.dtype.kind not in "iub":
            # floats only when integral (1.0 is CAR, 1.5 is nothing); strings, None, bools are not types
            if ty.dtype.kind != "f" or not (np.isfinite(ty).all() and (ty == np.round(ty)).all()):
                raise ValueError("ObstacleSet types must be ObstacleType values (integers)")
        ty = ty.astype(np.int64)
        if ((ty < 0) | (ty >= len(ObstacleType))).any():
            raise ValueError(f"ObstacleSet types must be ObstacleType values 0..{len(ObstacleType) - 1}")
        geom[:, G_MASS] = _MASS_TABLE[ty]
        cov = covariance_model(st, dt_s, sigma0_m, sigma_rate_lon_mps, sigma_rate_lat_mps)
        return cls(st, cov, geom, val, ty, float(dt_s))


@dataclass(frozen=True)
class EgoState:
    """Measured ego state (SPEC §2). Carries the measurement as is: the planner answers non-finite values
    with ``PlanStatus.ERROR_INPUT`` instead of raising in the hot path."""

    x_m: float
    y_m: float
    theta_rad: float
    v_mps: float
    a_mps2: float = 0.0
    yaw_rate_radps: float = 0.0

    def as_array(self) -> np.ndarray:
        """float64 (6,) [x, y, theta, v, a, yaw_rate]."""
        return np.array([self.x_m, self.y_m, self.theta_rad, self.v_mps, self.a_mps2, self.yaw_rate_radps])

    def is_finite(self) -> bool:
        return all(math.isfinite(float(v)) for v in (self.x_m, self.y_m, self.theta_rad, self.v_mps,
                                                       self.a_mps2, self.yaw_rate_radps))


__all__ = ["ReferencePath", "Corridor", "ObstacleSet", "ObstacleType", "PERSON_TYPES", "EgoState", "OBSTACLE_MASS_KG",
           "covariance_model", "DUPLICATE_TOLERANCE_M"]
