"""Latency benchmark of the real-time loop (``mhhtof bench loop``, issue 11).

Set-up, as on the 2-core device: this process runs with its affinity set to two CPUs; a busy process (a spinning
interpreter, started and stopped by the benchmark) is pinned to the second one, and so is the simulated belt (a
separate process, ``python -m mhhtof.benchmarks.loop device-sim``, as the real belt is separate hardware); the
loop gets the first CPU to itself only as far as the OS scheduler gives it. Numba and onnxruntime run one
thread. The loop sends every command over the serial link (a pseudo-terminal) to the simulated belt.

Workloads (:data:`WORKLOADS`): the scene of ``mhhtof bench planner``'s full MHHTOF cycle (``anchors/harness.py``:
a straight two-lane road, the ego at 8 m/s, ten obstacles: cars ahead, oncoming and behind, parked cars, crossing
pedestrians, a cyclist) at 800 (8x10x10) and 3,200 (8x20x20) candidates, vehicle profile, default weights (or a
policy with ``--model``); ``--profile pedestrian`` runs a sidewalk scene with ten walkers, cyclists, parked and
standing obstacles at the pedestrian profile instead. The snapshot source (:class:`BenchSource`) replays the
scene in the ego's frame: the ego stays at the scene's start state (at its speed), and at time tau = t mod
``scene_period_s`` every obstacle is where its line takes it relative to an ego that had driven tau at that speed;
its predictions continue its own line from there. So the predictions change every cycle, tau = 0 is exactly the
planner benchmark's scene, and within a period no obstacle runs into the ego (the car ahead closes from 25 m to
13 m at the vehicle's 3 s period). The arrays are updated in place: the source allocates nothing.

Per workload: a run of ``cycles`` cycles at 10 Hz (the deadline is the period; misses counted) and one of
``fast_cycles`` cycles as fast as possible; for each, p50 / p99 / p99.9 / max of every stage and of the whole
cycle (HdrHistogram, from the loop's telemetry), deadline misses, the release lateness, the process's CPU share
(user + system CPU time over wall time, in cores) and its resident memory. Then a soak: ``soak_cycles`` fast
cycles at the first workload, resident memory after a warm-up (2,000 cycles, or a quarter of a shorter soak) and at the end. And the time from
start to the first cue in a fresh interpreter with the Numba cache warm (``first-cue``: imports, kernel warm-up,
device simulator, link, the demo recording's first cycle; measured from before the interpreter is spawned).
``kernels`` says which planner kernels ran (``--kernels``: "aot", the ahead-of-time extension, runtime/
kernel_backend.py, in a process that never imports numba: ``numba_loaded`` false; or "jit").
``memory`` splits the resident memory into reclaimable library code and anonymous memory, and
``numba_floor_rss_mb`` is what a fresh interpreter holds after one trivial Numba function (the floor under any
Numba runtime). ``allocation`` is the Python-heap allocation per cycle (tracemalloc). ``torch_loaded`` says whether torch is in the
measuring process (it must not be).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: (name, profile, grid (n_T, n_v, n_d)) of the default workloads.
WORKLOADS: dict[str, tuple[tuple[str, str, tuple[int, int, int]], ...]] = {
    "vehicle": (("vehicle-800", "vehicle", (8, 10, 10)), ("vehicle-3200", "vehicle", (8, 20, 20))),
    "pedestrian": (("pedestrian-800", "pedestrian", (8, 10, 10)), ("pedestrian-3200", "pedestrian", (8, 20, 20))),
}


@dataclass(frozen=True)
class LoopBenchConfig:
    """What ``mhhtof bench loop`` runs."""

    cycles: int = 10_000
    """Cycles of the 10 Hz run of each workload (10,000 take 1000 s)."""
    fast_cycles: int = 10_000
    """Cycles of the as-fast-as-possible run of each workload."""
    soak_cycles: int = 100_000
    """Fast cycles of the soak (resident memory growth); 0 = no soak."""
    rate_hz: float = 10.0
    """Rate of the timed run [Hz]."""
    budget_ms: float = 20.0
    """Planner budget [ms] (the loop's default)."""
    profile: str = "vehicle"
    """Scene and profile of the workloads: "vehicle" (bench planner's scene) or "pedestrian" (a sidewalk)."""
    busy_cpu: bool = True
    """Load the second CPU with a busy process."""
    model: str | None = None
    """An ONNX weight policy to run in the cycle (None: the fixed weights)."""
    first_cue: bool = True
    """Measure start to first cue in a fresh interpreter."""
    scene_period_s: float | None = None
    """The scene restarts after this long [s] (None: 3 s for the vehicle scene, 5 s for the sidewalk)."""
    workloads: tuple[str, ...] = field(default_factory=tuple)
    """Names of :data:`WORKLOADS` to run (empty: all of the profile's)."""
    kernels: str = "auto"
    """Planner kernels: "auto" (the ahead-of-time extension when a fresh one is built, else the JIT), "jit",
    "aot" (runtime/kernel_backend.py; $MHHTOF_KERNELS overrides)."""

    def __post_init__(self) -> None:
        if self.cycles < 1 or self.fast_cycles < 1 or self.soak_cycles < 0:
            raise ValueError("cycles and fast_cycles must be >= 1, soak_cycles >= 0")
        if self.profile not in WORKLOADS:
            raise ValueError(f"profile must be one of {sorted(WORKLOADS)}, got {self.profile!r}")
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError("rate_hz must be > 0")
        if not (math.isfinite(self.budget_ms) and self.budget_ms >= 0.5):
            raise ValueError("budget_ms must be >= 0.5 (LoopConfig.min_budget_ms)")
        if self.kernels not in ("auto", "jit", "aot"):
            raise ValueError(f"kernels must be auto, jit or aot, got {self.kernels!r}")
        known = {w[0] for w in WORKLOADS[self.profile]}
        if any(w not in known for w in self.workloads):
            raise ValueError(f"workloads must be among {sorted(known)}, got {list(self.workloads)}")


# ---------------------------------------------------------------------------------------------------- scenes
@dataclass(frozen=True)
class _Line:
    """An obstacle moving along a straight line, restarting every period (SI units)."""

    x_m: float
    y_m: float
    theta_rad: float
    v_mps: float
    length_m: float
    width_m: float
    kind: int   # ObstacleType value


def _sidewalk_obstacles() -> tuple[_Line, ...]:
    from mhhtof.runtime.world_model import ObstacleType as T
    p, b, s, c = int(T.PEDESTRIAN), int(T.BICYCLE), int(T.STATIC), int(T.CAR)
    return (
        _Line(7.0, 0.6, 0.0, 0.8, 0.5, 0.5, p),              # a slower walker ahead
        _Line(16.0, -0.9, math.pi, 1.3, 0.5, 0.5, p),        # oncoming walkers
        _Line(24.0, 0.9, math.pi, 1.1, 0.5, 0.5, p),
        _Line(-12.0, 1.2, 0.0, 3.0, 1.8, 0.6, b),             # a cyclist overtaking
        _Line(10.0, -1.1, 0.0, 0.0, 0.5, 0.5, p),             # a standing person
        _Line(15.0, 1.2, 0.0, 0.0, 0.6, 0.6, s),              # a bin
        _Line(25.0, -2.8, 0.0, 0.0, 4.5, 1.8, s),             # a parked car beside the sidewalk
        _Line(40.0, -5.0, math.pi, 8.0, 4.5, 1.8, c),         # traffic on the road
        _Line(-30.0, -6.5, 0.0, 9.0, 4.5, 1.8, c),
        _Line(18.0, -4.0, math.pi / 2, 1.0, 0.5, 0.5, p),     # a pedestrian stepping onto the sidewalk
    )


class BenchSource:
    """A :class:`~mhhtof.runtime.loop.snapshot.SnapshotSource` on a fixed scene (module docstring).

    The ego stays at its scene state; at tau = t mod period, obstacle j's prediction step k is at its line's start
    + v_j (tau + k dt) along its heading - v_ego tau along the path (module docstring). One preallocated
    ObstacleSet is updated in place each cycle.
    """

    def __init__(self, profile: str, config, period_s: float | None = None) -> None:
        from mhhtof.benchmarks.anchors.harness import BenchScene
        from mhhtof.runtime.loop.snapshot import WorldSnapshot
        from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ObstacleType, ReferencePath

        self._Snapshot = WorldSnapshot
        n = config.n_steps
        dt = config.dt_s
        if profile == "vehicle":
            scene = BenchScene()
            kinds = {"car": ObstacleType.CAR, "pedestrian": ObstacleType.PEDESTRIAN,
                     "bicycle": ObstacleType.BICYCLE, "static": ObstacleType.STATIC}
            lines = tuple(_Line(o.x_m, o.y_m, o.theta_rad, o.v_mps, o.length_m, o.width_m, int(kinds[o.kind]))
                          for o in (scene.obstacle_ahead, *scene.extra_obstacles))
            self.reference_path = ReferencePath.from_points(scene.reference_xy(), ds_m=scene.path_ds_m)
            self.corridor = Corridor.constant(self.reference_path, scene.d_left_m, scene.d_right_m)
            self.ego = EgoState(0.0, 0.0, 0.0, scene.ego_v_mps)
            self.v_desired = scene.v_desired_mps
        else:
            lines = _sidewalk_obstacles()
            xs = np.linspace(-20.0, 200.0, 441)
            self.reference_path = ReferencePath.from_points(np.column_stack((xs, np.zeros_like(xs))), ds_m=0.5)
            self.corridor = Corridor.constant(self.reference_path, 1.5, -1.5)
            self.ego = EgoState(0.0, 0.0, 0.0, 1.2)
            self.v_desired = 1.2
        self.lines = lines
        k = len(lines)
        self._x0 = np.array([ln.x_m for ln in lines])
        self._y0 = np.array([ln.y_m for ln in lines])
        self._vx = np.array([ln.v_mps * math.cos(ln.theta_rad) for ln in lines])
        self._vy = np.array([ln.v_mps * math.sin(ln.theta_rad) for ln in lines])
        states = np.zeros((k, n, 4))
        states[:, :, 2] = np.array([ln.theta_rad for ln in lines])[:, None]
        states[:, :, 3] = np.array([ln.v_mps for ln in lines])[:, None]
        self.obstacles = ObstacleSet.from_arrays(states, np.array([ln.length_m for ln in lines]),
                                                 np.array([ln.width_m for ln in lines]),
                                                 np.array([ln.kind for ln in lines], dtype=np.int64), dt_s=dt,
                                                 sigma0_m=config.sigma0_m,
                                                 sigma_rate_lon_mps=config.sigma_rate_lon_mps,
                                                 sigma_rate_lat_mps=config.sigma_rate_lat_mps)
        self._steps_t = np.arange(n) * dt
        self._tk = np.zeros(n)
        self.period_s = float(period_s if period_s is not None else (3.0 if profile == "vehicle" else 5.0))
        self._v_ego = float(self.ego.v_mps)
        self.done = False

    def snapshot(self, cycle: int, t_s: float):
        st = self.obstacles.states                     # (K, n, 4), updated in place
        tau = t_s % self.period_s
        np.add(self._steps_t, tau, out=self._tk)
        np.multiply(self._vx[:, None], self._tk[None, :], out=st[:, :, 0])
        st[:, :, 0] += self._x0[:, None]
        st[:, :, 0] -= self._v_ego * tau               # the scene scrolls by the ego's travel
        np.multiply(self._vy[:, None], self._tk[None, :], out=st[:, :, 1])
        st[:, :, 1] += self._y0[:, None]
        return self._Snapshot(t_s, self.ego, self.obstacles, self.reference_path, self.corridor,
                              v_desired_mps=self.v_desired)

    def feedback(self, trajectory, has_plan: bool, t_s: float, dt_s: float) -> None:
        pass


def planner_config_for(profile: str, grid: tuple[int, int, int], corridor_width_m: float):
    """The profile's config at the grid; the lateral spacing shrunk so that n_d offsets fit the corridor (the
    candidate count the grid names, as ``bench planner`` does)."""
    from mhhtof.runtime.config import PlannerConfig

    n_t, n_v, n_d = grid
    config = PlannerConfig.for_profile(profile, n_t=n_t, n_v=n_v, n_d=n_d)
    room = corridor_width_m - config.profile.width_m
    if n_d > 1 and (n_d - 1) * config.lateral_spacing_m * config.alpha_p_max > room + 0.05:
        config = config.with_overrides(lateral_spacing_m=room / ((n_d - 1) * config.alpha_p_max))
    return config


# ---------------------------------------------------------------------------------------------------- process
def rss_mb() -> float:
    """Resident memory of this process now [MB] (/proc/self/statm; ru_maxrss where /proc is missing)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as fh:
            pages = int(fh.read().split()[1])
        return pages * os.sysconf("SC_PAGE_SIZE") / 1e6
    except (OSError, ValueError, IndexError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3


def memory_breakdown() -> dict[str, float]:
    """This process's resident memory by kind [MB] (/proc/self/smaps_rollup): file-backed pages no one else maps
    (``private_clean_mb``: mostly the code of the shared libraries, LLVM's above all; reclaimable) and anonymous
    memory (``anonymous_mb``: the heap, Python objects, Numba's and LLVM's data)."""
    out: dict[str, float] = {}
    try:
        with open("/proc/self/smaps_rollup", encoding="ascii") as fh:
            for line in fh:
                parts = line.split()
                if len(parts) >= 3 and parts[2] == "kB":
                    out[parts[0].rstrip(":")] = int(parts[1]) / 1e3
    except OSError:
        return {}
    return {"rss_mb": round(out.get("Rss", math.nan), 1), "pss_mb": round(out.get("Pss", math.nan), 1),
            "private_clean_mb": round(out.get("Private_Clean", math.nan), 1),
            "anonymous_mb": round(out.get("Anonymous", math.nan), 1)}


_FLOOR_CODE = ("import numpy, numba\n"
               "f = numba.njit(lambda x: x + 1)\n"
               "f(1)\n"
               "print(int(open('/proc/self/statm').read().split()[1]) * __import__('os').sysconf('SC_PAGE_SIZE'))\n")


def numba_floor_mb() -> float | None:
    """Resident memory [MB] of a fresh interpreter that imported NumPy and Numba and ran one trivial jitted
    function: the floor of any process that runs Numba code (LLVM and Numba's typing machinery loaded)."""
    proc = subprocess.run([sys.executable, "-c", _FLOOR_CODE], capture_output=True, text=True, timeout=300)
    if proc.returncode != 0:
        return None
    return round(int(proc.stdout.strip().splitlines()[-1]) / 1e6, 1)


def _cpu_s() -> float:
    t = os.times()
    return t.user + t.system


def _start_device_sim(cpu: int | None) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen([sys.executable, "-m", "mhhtof.benchmarks.loop", "device-sim"], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    if cpu is not None and hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(proc.pid, {cpu})
        except OSError:
            pass
    port = proc.stdout.readline().strip() if proc.stdout else ""
    if not port:
        proc.kill()
        raise RuntimeError("the device simulator did not start")
    return proc, port


def _start_busy(cpu: int) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", "while True:\n    pass\n"])
    try:
        os.sched_setaffinity(proc.pid, {cpu})
    except OSError:
        pass
    return proc


def _stop(proc: subprocess.Popen | None) -> None:
    if proc is None:
        return
    if proc.stdin is not None:
        try:
            proc.stdin.close()
        except OSError:
            pass
    try:
        proc.wait(timeout=3.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=3.0)


class PlanTally:
    """A telemetry sink: what the budget left of each cycle's plan. Counts the cycles whose stage 2 the deadline
    cut (status OK_DEADLINE: the best of the candidates visited so far was returned), keeps the candidates
    generated per cycle (fewer than the grid when stage 1 shrank the cluster to fit the budget), and the plan
    time per answer: a cycle whose comfort cluster had no collision-free candidate runs the emergency pass (a
    second, physical-limit cluster; kernels/emergency.py) and plans about three times as long, so the plan's
    p99 is the emergency cycles' wherever they are more than 1 % of the run (``plan_ms_by_answer``: "comfort"
    OK and OK_DEADLINE, "emergency" the emergency answers and NO_FEASIBLE, which ran the pass and found none)."""

    def __init__(self, capacity: int) -> None:
        from mhhtof.runtime.loop.telemetry import COL
        from mhhtof.runtime.planner import PlanStatus
        self._status, self._cand, self._plan = COL["status"], COL["n_candidates"], COL["plan_ms"]
        self._cut_status = float(PlanStatus.OK_DEADLINE)
        self._normal = (float(PlanStatus.OK), float(PlanStatus.OK_DEADLINE))
        self._emergency = (float(PlanStatus.EMERGENCY_BRAKE), float(PlanStatus.EMERGENCY_EVASIVE),
                           float(PlanStatus.LEAST_HARM), float(PlanStatus.NO_FEASIBLE))   # all ran the pass
        self.candidates = np.zeros(capacity)
        self.plan_ms = np.zeros(capacity)
        self.status = np.zeros(capacity)
        self.n = self.cut = 0

    def reset(self) -> None:
        self.n = self.cut = 0

    def __call__(self, row: np.ndarray) -> None:
        if self.n < self.candidates.size:
            self.candidates[self.n] = row[self._cand]
            self.plan_ms[self.n] = row[self._plan]
            self.status[self.n] = row[self._status]
            self.n += 1
        if row[self._status] == self._cut_status:
            self.cut += 1

    def _answer(self, statuses: tuple[float, ...]) -> dict[str, Any]:
        plan, status = self.plan_ms[:self.n], self.status[:self.n]
        t = plan[np.isin(status, statuses) & np.isfinite(plan)]
        if not t.size:
            return {"cycles": 0, "plan_ms_p50": None, "plan_ms_p99": None, "plan_ms_max": None}
        p50, p99 = np.percentile(t, [50, 99])
        return {"cycles": int(t.size), "plan_ms_p50": round(float(p50), 3), "plan_ms_p99": round(float(p99), 3),
                "plan_ms_max": round(float(t.max()), 3)}

    def as_dict(self, grid_candidates: int) -> dict[str, Any]:
        c = self.candidates[:self.n]
        c = c[np.isfinite(c)]
        return {"budget_cut_cycles": int(self.cut),
                "candidates_generated_min": int(c.min()) if c.size else None,
                "candidates_generated_p50": float(np.median(c)) if c.size else None,
                "cycles_with_fewer_candidates": int((c < grid_candidates).sum()),
                "plan_ms_by_answer": {"comfort": self._answer(self._normal),
                                      "emergency": self._answer(self._emergency)}}


def _timed_run(loop, source, cycles: int, fast: bool, rate_hz: float, budget_ms: float,
               tally: PlanTally | None = None):
    """One run of a prepared loop (``tally``: its sink, reset first); returns (summary, wall_s, cpu_s)."""
    from mhhtof.runtime.loop import LoopConfig
    if tally is not None:
        tally.reset()
    loop.config = LoopConfig(rate_hz=rate_hz, budget_ms=budget_ms, fast=fast, max_cycles=cycles)
    cpu0, t0 = _cpu_s(), time.perf_counter()
    summary = loop.run(source)
    return summary, time.perf_counter() - t0, _cpu_s() - cpu0


def _run_entry(summary: dict, wall_s: float, cpu_s: float) -> dict[str, Any]:
    keys = ("cycles", "deadline_misses", "skipped_releases", "cycle_ms_p50", "cycle_ms_p99", "cycle_ms_p999",
            "cycle_ms_max", "fallbacks", "cues_sent", "link_dropped", "link_down_cycles", "no_feasible",
            "emergencies", "plan_errors", "bad_states", "policy_errors")
    entry = {k: summary[k] for k in keys}
    entry["stages_ms"] = summary["stages_ms"]
    entry["wall_s"] = round(wall_s, 3)
    entry["cpu_share"] = round(cpu_s / wall_s, 4) if wall_s > 0 else None
    entry["cycles_per_s"] = round(summary["cycles"] / wall_s, 1) if wall_s > 0 else None
    entry["rss_mb"] = round(rss_mb(), 1)
    return entry


def allocation_check(loop, source, cycles: int = 200) -> dict[str, Any]:
    """Python-heap allocation per cycle (tracemalloc): the largest rise within one ``RuntimeLoop.cycle`` above
    its start, and what stays allocated per cycle. The GUIDANCE tuple, its frame and the link's bookkeeping are
    expected (a few hundred bytes); an array of the candidates would be kilobytes."""
    import tracemalloc

    for k in range(5):
        loop.cycle(source.snapshot(k, 0.1 * k))
    peaks = np.zeros(cycles, dtype=np.int64)
    tracemalloc.start()
    try:
        start = tracemalloc.get_traced_memory()[0]
        for i in range(cycles):
            snap = source.snapshot(i, 0.1 * i)
            before = tracemalloc.get_traced_memory()[0]
            tracemalloc.reset_peak()
            loop.cycle(snap)
            peaks[i] = tracemalloc.get_traced_memory()[1] - before
            loop.ring.drain(loop.sinks)
        end = tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    return {"tracemalloc_peak_bytes_per_cycle": int(peaks.max()),
            "tracemalloc_peak_bytes_per_cycle_median": int(np.median(peaks)),
            "tracemalloc_retained_bytes_per_cycle": round((end - start) / cycles, 1), "cycles": cycles}


def run(bench: LoopBenchConfig) -> dict[str, Any]:
    """The measurement, in this process (``mhhtof bench loop`` runs it in a fresh one)."""
    from mhhtof.benchmarks.anchors.harness import machine_description, single_thread_env
    from mhhtof.runtime import kernel_backend
    single_thread_env()
    kernels = kernel_backend.select(bench.kernels)
    if kernels == "jit":
        import numba
        numba.set_num_threads(1)

    from mhhtof.firmware_io.link import Link, LinkConfig, LinkState
    from mhhtof.runtime.loop import LoopConfig, RuntimeLoop

    allowed = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    cpus = allowed[:2]
    if len(cpus) == 2:
        os.sched_setaffinity(0, set(cpus))
    loop_cpu, other_cpu = (cpus[0], cpus[1]) if len(cpus) == 2 else (None, None)
    busy = _start_busy(other_cpu) if bench.busy_cpu and other_cpu is not None else None
    sim, port = _start_device_sim(other_cpu)
    policy = None
    if bench.model is not None:
        from mhhtof.runtime.onnx_policy import OnnxPolicy
        policy = OnnxPolicy(bench.model)
    out: dict[str, Any] = {"machine": machine_description(), "cpus": cpus, "loop_cpu": loop_cpu,
                           "busy_cpu": other_cpu if busy is not None else None, "profile": bench.profile,
                           "policy": "fixed" if policy is None else f"onnx {bench.model}", "kernels": kernels,
                           "kernels_source": kernel_backend.reason(), "workloads": []}
    link = Link(LinkConfig(port)).start()
    try:
        out["link_connected"] = link.wait_for_state(LinkState.CONNECTED, 5.0)
        rss_start = rss_mb()
        selected = [w for w in WORKLOADS[bench.profile] if not bench.workloads or w[0] in bench.workloads]
        soak_loop = soak_source = None
        for name, profile, grid in selected:
            width = 7.0 if profile == "vehicle" else 3.0       # the scenes' corridors
            config = planner_config_for(profile, grid, width)
            source = BenchSource(profile, config, bench.scene_period_s)
            t0 = time.perf_counter()
            tally = PlanTally(max(bench.cycles, bench.fast_cycles) + 16)
            loop = RuntimeLoop(config, link=link, policy=policy, sinks=(tally,),
                               config=LoopConfig(rate_hz=bench.rate_hz, budget_ms=bench.budget_ms,
                                                 max_cycles=bench.cycles))
            loop.prepare(source.snapshot(0, 0.0))
            prepare_s = time.perf_counter() - t0
            entry: dict[str, Any] = {"name": name, "profile": profile, "grid": "x".join(map(str, grid)),
                                     "candidates": int(config.n_candidates), "obstacles": len(source.obstacles),
                                     "prepare_s": round(prepare_s, 3)}
            summary, wall, cpu = _timed_run(loop, source, bench.cycles, False, bench.rate_hz, bench.budget_ms,
                                            tally)
            entry["timed"] = {"rate_hz": bench.rate_hz, **_run_entry(summary, wall, cpu),
                              **tally.as_dict(config.n_candidates)}
            entry["candidates_generated"] = int(loop.result.n_candidates)
            summary, wall, cpu = _timed_run(loop, source, bench.fast_cycles, True, bench.rate_hz, bench.budget_ms,
                                            tally)
            entry["fast"] = {**_run_entry(summary, wall, cpu), **tally.as_dict(config.n_candidates)}
            entry["allocation"] = allocation_check(loop, source)
            # the headline keys of the workload: the 10 Hz run's
            for key in ("cycles", "deadline_misses", "cycle_ms_p50", "cycle_ms_p99", "cycle_ms_p999", "cycle_ms_max"):
                entry[key] = entry["timed"][key]
            entry["rss_mb"] = entry["fast"]["rss_mb"]
            out["workloads"].append(entry)
            if soak_loop is None:
                soak_loop, soak_source = loop, source
            else:
                del loop
        if bench.soak_cycles > 0 and soak_loop is not None:
            warm = min(2000, bench.soak_cycles // 4 + 1)
            _timed_run(soak_loop, soak_source, warm, True, bench.rate_hz, bench.budget_ms)
            before = rss_mb()
            summary, wall, cpu = _timed_run(soak_loop, soak_source, bench.soak_cycles, True, bench.rate_hz,
                                            bench.budget_ms)
            after = rss_mb()
            out["soak"] = {"workload": out["workloads"][0]["name"], "cycles": summary["cycles"],
                           "rss_mb_before": round(before, 2), "rss_mb_after": round(after, 2),
                           "rss_growth_mb": round(after - before, 3), "wall_s": round(wall, 1),
                           "cycle_ms_p99": summary["cycle_ms_p99"], "deadline_misses": summary["deadline_misses"]}
        out["rss_mb_at_start"] = round(rss_start, 1)
    finally:
        link.close()
        _stop(sim)
        if busy is not None:
            busy.kill()
            busy.wait(timeout=3.0)
    out["rss_mb"] = round(rss_mb(), 1)
    out["rss_peak_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3, 1)
    out["memory"] = memory_breakdown()
    out["numba_floor_rss_mb"] = numba_floor_mb()
    out["torch_loaded"] = "torch" in sys.modules
    out["numba_loaded"] = "numba" in sys.modules or "llvmlite" in sys.modules
    first = out["workloads"][0] if out["workloads"] else {}
    out["cycles"] = first.get("cycles")
    out["deadline_misses"] = sum(w["timed"]["deadline_misses"] for w in out["workloads"])
    out["cycle_ms_p50"] = first.get("cycle_ms_p50")
    out["cycle_ms_p99"] = first.get("cycle_ms_p99")
    out["cycle_ms_p999"] = first.get("cycle_ms_p999")
    out["candidates"] = first.get("candidates")
    return out


# ---------------------------------------------------------------------------------------------------- first cue
def first_cue() -> dict[str, Any]:
    """In this (fresh) interpreter: import the runtime, start the simulated belt and the link, build the loop
    on the bundled recording and run one cycle; perf_counter_ns of each step (CLOCK_MONOTONIC, comparable with
    the parent's)."""
    t_import = time.perf_counter_ns()
    from mhhtof.runtime import kernel_backend
    kernel_backend.select("auto")                       # $MHHTOF_KERNELS (set by the parent) decides
    from mhhtof.firmware_io.device_sim import DeviceSim
    from mhhtof.firmware_io.link import Link, LinkConfig, LinkState
    from mhhtof.runtime.config import PlannerConfig
    from mhhtof.runtime.loop import LoopConfig, ReplaySource, RuntimeLoop
    from mhhtof.runtime.recording import demo_recording
    t_imported = time.perf_counter_ns()
    sim = DeviceSim().start()
    link = Link(LinkConfig(sim.port)).start()
    try:
        link.wait_for_state(LinkState.CONNECTED, 3.0)
        t_link = time.perf_counter_ns()
        rec = demo_recording()
        config = PlannerConfig.for_profile(rec.profile)
        loop = RuntimeLoop(config, link=link, config=LoopConfig(max_cycles=1))
        loop.run(ReplaySource(rec, config))
        link.flush(1.0)
        deadline = time.perf_counter() + 1.0
        while not any(e.kind == "guidance" for e in list(sim.cue_log)) and time.perf_counter() < deadline:
            time.sleep(0.001)
        received = [e.t_ns for e in list(sim.cue_log) if e.kind == "guidance"]
    finally:
        link.close()
        sim.stop()
    return {"import_start_ns": t_import, "imported_ns": t_imported, "link_connected_ns": t_link,
            "first_cue_sent_ns": loop.first_cue_ns, "first_cue_received_ns": received[0] if received else None,
            "warmup_s": loop.warmup_s, "kernels": kernel_backend.active()}


def first_cue_subprocess(timeout_s: float = 300.0) -> dict[str, Any]:
    """``first-cue`` in a fresh interpreter; times from just before the spawn [s]."""
    t_spawn = time.perf_counter_ns()
    proc = subprocess.run([sys.executable, "-m", "mhhtof.benchmarks.loop", "first-cue"], capture_output=True,
                          text=True, timeout=timeout_s)
    if proc.returncode != 0:
        raise RuntimeError(f"first-cue failed (rc {proc.returncode}): {proc.stderr[-2000:]}")
    r = json.loads(proc.stdout.strip().splitlines()[-1])

    def since(key: str) -> float | None:
        return None if r.get(key) is None else round((r[key] - t_spawn) * 1e-9, 4)

    return {"interpreter_and_imports_s": since("imported_ns"), "link_connected_s": since("link_connected_ns"),
            "first_cue_sent_s": since("first_cue_sent_ns"), "first_cue_received_s": since("first_cue_received_ns"),
            "kernel_warmup_s": round(r["warmup_s"], 4), "kernels": r["kernels"]}


# ---------------------------------------------------------------------------------------------------- entry
def device_sim_main() -> int:
    """A simulated belt for the benchmark: prints its port, runs until stdin closes (small cue log)."""
    from mhhtof.firmware_io.device_sim import DeviceSim, DeviceSimConfig
    sim = DeviceSim(DeviceSimConfig(cue_log_capacity=1000)).start()
    try:
        sys.stdout.write(sim.port + "\n")
        sys.stdout.flush()
        sys.stdin.read()
    finally:
        sim.stop()
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Latency benchmark of the real-time loop; prints JSON.")
    sub = parser.add_subparsers(dest="command", required=True)
    p_run = sub.add_parser("run")
    p_run.add_argument("--config", required=True, help="LoopBenchConfig as JSON")
    sub.add_parser("first-cue")
    sub.add_parser("device-sim")
    args = parser.parse_args(argv)
    if args.command == "device-sim":
        return device_sim_main()
    if args.command == "first-cue":
        result = first_cue()
    else:
        fields_ = json.loads(args.config)
        fields_["workloads"] = tuple(fields_.get("workloads", ()))
        bench = LoopBenchConfig(**fields_)
        os.environ.setdefault("MHHTOF_KERNELS", bench.kernels)
        result = run(bench)
        if bench.first_cue:
            # the first-cue interpreter runs the backend this one ran, not its own "auto" choice: an extension
            # built in the meantime (by a test on another worker) made the two differ
            os.environ["MHHTOF_KERNELS"] = result["kernels"]
            result["start_to_first_cue"] = first_cue_subprocess()
    json.dump(result, sys.stdout)
    sys.stdout.write("\n")
    return 0


def run_subprocess(bench: LoopBenchConfig, timeout_s: float | None = None) -> dict[str, Any]:
    """The benchmark in a fresh interpreter (no CLI modules loaded; its own affinity)."""
    from dataclasses import asdict
    cfg = asdict(bench)
    cfg["workloads"] = list(cfg["workloads"])
    proc = subprocess.run([sys.executable, "-m", "mhhtof.benchmarks.loop", "run", "--config", json.dumps(cfg)],
                          capture_output=True, text=True, timeout=timeout_s)
    if proc.returncode != 0:
        raise RuntimeError(f"bench loop failed (rc {proc.returncode}): {proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


if __name__ == "__main__":
    raise SystemExit(main())
