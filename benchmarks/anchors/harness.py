"""The scene every planner in ``mhhtof bench planner`` is timed on, and the timing rules they share.

One scene, so that the comparison is like for like (the issue: "the same sampling grids ... 31 states at dt 0.1 s,
a straight reference path, one obstacle ahead"):

- reference path: the x axis from x = -20 m to x = 200 m (the ego lane's centre line);
- road: two lanes of 3.5 m, the ego in the right one; lateral edges d_right = -1.75 m, d_left = +5.25 m;
- ego (CommonRoad vehicle 2, 4.508 m x 1.61 m): at the origin, heading 0, 8 m/s, not accelerating;
- obstacle ahead: a car (4.5 m x 1.8 m) 25 m ahead in the ego lane, driving at 4 m/s along the path; its
  position covariance grows as SPEC §2 says, sigma(t) = 0.2 m + (0.3, 0.1) m/s * t (lon, lat);
- end-condition grid (SPEC §3): T in linspace(1.1 s, 3.0 s, n_T); s_dot_T in
  linspace(max(0, v0 - a_max T), min(v_max, v0 + a_max T), n_v) for each T; d_T in linspace over the corridor
  shrunk by the ego half-width, n_d values.
- the full MHHTOF cycle adds nine more obstacles (parked, oncoming, crossing pedestrians) - ``extra_obstacles``.

Timing rules: each planner runs in its own process, pinned to one core, with every thread pool it knows of set to
one thread; a cycle is timed with ``time.perf_counter_ns`` around exactly the work the planner does per planning
step; warm-up cycles first; the garbage collector is collected and then disabled while timing (for every planner
alike), so a collection that one planner's garbage triggers does not land in another's p99.
"""

from __future__ import annotations

import gc
import math
import os
import platform
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

# --- the scene ---------------------------------------------------------------------------------------------------

#: Grids of the issue: (n_T, n_v, n_d) end conditions.
GRIDS: tuple[tuple[int, int, int], ...] = ((8, 10, 10), (8, 20, 20), (16, 25, 25))


@dataclass(frozen=True)
class ObstacleSpec:
    """One obstacle moving at constant velocity along a straight line (SI units, scene frame)."""

    x_m: float
    """Position at t0 [m]."""
    y_m: float
    """Position at t0 [m]."""
    theta_rad: float
    """Heading [rad]."""
    v_mps: float
    """Speed along the heading [m/s]."""
    length_m: float = 4.5
    """Footprint length [m]."""
    width_m: float = 1.8
    """Footprint width [m]."""
    kind: str = "car"
    """``car``, ``pedestrian``, ``bicycle`` or ``static``; mapped to each planner's obstacle types."""

    def states(self, n_steps: int, dt_s: float, first_step: int = 0) -> np.ndarray:
        """(n_steps, 4) [x, y, theta, v] at t = (first_step + k) * dt."""
        t = (first_step + np.arange(n_steps)) * dt_s
        out = np.empty((n_steps, 4))
        out[:, 0] = self.x_m + self.v_mps * math.cos(self.theta_rad) * t
        out[:, 1] = self.y_m + self.v_mps * math.sin(self.theta_rad) * t
        out[:, 2] = self.theta_rad
        out[:, 3] = self.v_mps
        return out


def _default_extra_obstacles() -> tuple[ObstacleSpec, ...]:
    # Nine more for the full cycle (10 in all): traffic around the ego on both lanes, some within the 30 m MTO
    # radius and some beyond it, so every branch of the per-obstacle work is exercised.
    return (
        ObstacleSpec(60.0, 3.5, math.pi, 8.0),                       # oncoming car, left lane
        ObstacleSpec(110.0, 3.5, math.pi, 9.0),                      # oncoming car further away
        ObstacleSpec(-15.0, 0.0, 0.0, 9.0),                          # follower behind the ego
        ObstacleSpec(45.0, -3.0, 0.0, 0.0, 4.5, 1.8, "static"),      # parked car right of the lane
        ObstacleSpec(70.0, -3.0, 0.0, 0.0, 4.5, 1.8, "static"),      # another parked car
        ObstacleSpec(35.0, -4.0, math.pi / 2, 1.2, 0.5, 0.5, "pedestrian"),   # pedestrian stepping out
        ObstacleSpec(55.0, 7.0, -math.pi / 2, 1.0, 0.5, 0.5, "pedestrian"),   # pedestrian on the far kerb
        ObstacleSpec(20.0, 5.0, 0.0, 5.0, 1.8, 0.6, "bicycle"),      # cyclist left of the ego
        ObstacleSpec(90.0, 0.0, 0.0, 6.0),                           # car far ahead in the ego lane
    )


@dataclass(frozen=True)
class BenchScene:
    """The straight-road scene of the planner benchmark (see the module docstring)."""

    dt_s: float = 0.1
    """Time step [s]."""
    n_steps: int = 31
    """States per candidate (horizon 3.0 s at 0.1 s, both ends included)."""
    t_min_s: float = 1.1
    """Shortest end time of the grid [s] (SPEC §3)."""
    path_x_start_m: float = -20.0
    """Reference path start [m]."""
    path_x_end_m: float = 200.0
    """Reference path end [m]."""
    path_ds_m: float = 0.5
    """Reference path point spacing [m]."""
    d_left_m: float = 5.25
    """Left road edge [m] (two 3.5 m lanes, ego in the right one)."""
    d_right_m: float = -1.75
    """Right road edge [m]."""
    ego_length_m: float = 4.508
    """CommonRoad vehicle 2 [m]."""
    ego_width_m: float = 1.61
    """CommonRoad vehicle 2 [m]."""
    ego_v_mps: float = 8.0
    """Initial speed [m/s] (= the vehicle profile's desired speed)."""
    v_desired_mps: float = 8.0
    """Desired speed of the velocity-offset cost [m/s]."""
    v_max_mps: float = 13.9
    """Vehicle profile v_max [m/s]."""
    a_sample_mps2: float = 3.0
    """Vehicle profile comfort a_max, which spans the s_dot_T range (SPEC §3) [m/s^2]."""
    obstacle_ahead: ObstacleSpec = ObstacleSpec(25.0, 0.0, 0.0, 4.0)
    """The one obstacle of the like-for-like workload."""
    extra_obstacles: tuple[ObstacleSpec, ...] = field(default_factory=_default_extra_obstacles)
    """The nine added for the full MHHTOF cycle."""
    sigma0_m: float = 0.2
    """Position standard deviation at t0 [m] (SPEC §2)."""
    sigma_rate_lon_mps: float = 0.3
    """Growth of the longitudinal standard deviation [m/s] (SPEC §2)."""
    sigma_rate_lat_mps: float = 0.1
    """Growth of the lateral standard deviation [m/s] (SPEC §2)."""

    @property
    def horizon_s(self) -> float:
        return (self.n_steps - 1) * self.dt_s

    def reference_xy(self) -> np.ndarray:
        """(N, 2) points of the straight reference path."""
        n = int(round((self.path_x_end_m - self.path_x_start_m) / self.path_ds_m)) + 1
        xs = np.linspace(self.path_x_start_m, self.path_x_end_m, n)
        return np.stack([xs, np.zeros_like(xs)], axis=1)

    def d_range_m(self) -> tuple[float, float]:
        """Lateral end offsets the grid spans: the corridor shrunk by the ego half-width [m]."""
        half = 0.5 * self.ego_width_m
        return self.d_right_m + half, self.d_left_m - half

    def end_conditions(self, n_t: int, n_v: int, n_d: int) -> np.ndarray:
        """(n_t * n_v * n_d, 3) [T, s_dot_T, d_T], T slowest, d fastest (SPEC §3 ranges)."""
        if min(n_t, n_v, n_d) < 1:
            raise ValueError(f"grid sizes must be >= 1, got {(n_t, n_v, n_d)}")
        out = np.empty((n_t * n_v * n_d, 3))
        d_lo, d_hi = self.d_range_m()
        ds = np.linspace(d_lo, d_hi, n_d)
        row = 0
        for t_end in np.linspace(self.t_min_s, self.horizon_s, n_t):
            v_lo = max(0.0, self.ego_v_mps - self.a_sample_mps2 * t_end)
            v_hi = min(self.v_max_mps, self.ego_v_mps + self.a_sample_mps2 * t_end)
            for v_end in np.linspace(v_lo, v_hi, n_v):
                out[row:row + n_d, 0] = t_end
                out[row:row + n_d, 1] = v_end
                out[row:row + n_d, 2] = ds
                row += n_d
        return out

    def sigmas(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(sigma_lon, sigma_lat) at times t [m] (SPEC §2)."""
        return self.sigma0_m + self.sigma_rate_lon_mps * t_s, self.sigma0_m + self.sigma_rate_lat_mps * t_s

    def position_covariance(self, theta_rad: float, t_s: np.ndarray) -> np.ndarray:
        """(len(t), 2, 2) Sigma(t) = R(theta) diag(sigma_lon^2, sigma_lat^2) R(theta)^T (SPEC §2)."""
        s_lon, s_lat = self.sigmas(np.asarray(t_s, dtype=float))
        c, s = math.cos(theta_rad), math.sin(theta_rad)
        rot = np.array([[c, -s], [s, c]])
        diag = np.zeros((len(s_lon), 2, 2))
        diag[:, 0, 0] = s_lon ** 2
        diag[:, 1, 1] = s_lat ** 2
        return rot @ diag @ rot.T


def grid_name(grid: tuple[int, int, int]) -> str:
    return "x".join(str(n) for n in grid)


def parse_grid(text: str) -> tuple[int, int, int]:
    """``"8x10x10"`` -> (8, 10, 10); ValueError naming the problem otherwise."""
    parts = text.lower().split("x")
    if len(parts) != 3 or not all(p.strip().isdigit() and int(p) > 0 for p in parts):
        raise ValueError(f"grid must look like 8x10x10 (positive n_T x n_v x n_d), got {text!r}")
    return int(parts[0]), int(parts[1]), int(parts[2])


# --- one core, one thread -----------------------------------------------------------------------------------------

#: Environment variables that cap the thread pools of OpenMP, BLAS and Numba at one thread.
SINGLE_THREAD_ENV: dict[str, str] = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
}


def single_thread_env() -> None:
    """Set ``SINGLE_THREAD_ENV`` in this process; call before importing the library that reads it."""
    for key, value in SINGLE_THREAD_ENV.items():
        os.environ[key] = value


def pin_to_core(core: int | None) -> int | None:
    """Pin this process to one core (the last allowed one when ``core`` is None); returns it, None if unsupported."""
    if not hasattr(os, "sched_setaffinity"):
        return None
    allowed = sorted(os.sched_getaffinity(0))
    chosen = allowed[-1] if core is None else core
    if chosen not in allowed:
        raise ValueError(f"core {chosen} is not one of the allowed cores {allowed}")
    os.sched_setaffinity(0, {chosen})
    return chosen


def thread_count() -> int:
    """Threads of this process right now (Linux; 0 where /proc is missing)."""
    try:
        return len(os.listdir("/proc/self/task"))
    except OSError:
        return 0


# --- timing ------------------------------------------------------------------------------------------------------

def time_cycles(cycle: Callable[[], object], repeats: int, warmup: int) -> np.ndarray:
    """Run ``cycle`` ``warmup`` times, then time ``repeats`` runs; int64 (repeats,) nanoseconds."""
    if repeats < 1 or warmup < 0:
        raise ValueError(f"repeats must be >= 1 and warmup >= 0, got {repeats}, {warmup}")
    for _ in range(warmup):
        cycle()
    out = np.empty(repeats, dtype=np.int64)
    gc.collect()
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        from time import perf_counter_ns
        for i in range(repeats):
            start = perf_counter_ns()
            cycle()
            out[i] = perf_counter_ns() - start
    finally:
        if was_enabled:
            gc.enable()
    return out


def summarise_ns(samples_ns: np.ndarray) -> dict[str, float]:
    """Median, p99, min and mean of per-cycle times, in milliseconds."""
    ms = np.asarray(samples_ns, dtype=np.float64) / 1e6
    return {
        "ms_median": float(np.median(ms)),
        "ms_p99": float(np.percentile(ms, 99)),
        "ms_min": float(ms.min()),
        "ms_mean": float(ms.mean()),
        "n": int(ms.size),
    }


def machine_description() -> dict[str, object]:
    """CPU model, core counts and interpreter of this machine."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    allowed = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    return {
        "cpu": cpu,
        "logical_cores": os.cpu_count(),
        "cores_allowed": allowed,
        "load_avg_1min": round(load, 2),
        "python": platform.python_version(),
        "platform": platform.platform(),
    }
