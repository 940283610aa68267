"""Per-step latency of the weight policy: the onnxruntime runner, the torch module in eager mode and SB3's
``predict``, side by side in one process (``mhhtof bench policy [--json]``).

The model: a run folder's best model (``run_dir``) or, without one, a freshly initialised LSTM-ResB (SB3's
initialisation, seed 0) with non-trivial observation statistics; latency does not depend on the weights'
values. The same model is measured three ways, each on the same sequence of raw observations cut into episodes
(export/parity.py's generator, resets included):

    ort     runtime/onnx_policy.py ``OnnxPolicy.act``: what the device runs (copy in, onnxruntime with IO
            binding, state swap, action kernel); the graph is the export's default (export/lean_graph.py),
            written to a temporary file with its manifest first
    ort_traced  the same runner on the traced graph of the same model (``mhhtof export --graph traced``, the
            export before the lean graph): the A/B of the two graphs in one run
    torch   export/actor_graph.py's ``ActorGraph`` called eagerly under ``torch.inference_mode`` on one thread:
            the same computation as the graph (normalisation, extractor, LSTM, head, clamp) in torch, with the
            numpy -> tensor conversion of the observation and the state carried as tensors
    sb3     the trainer's policy (trainer/trained_policy.py): VecNormalize.normalize_obs, then SB3's
            ``predict(deterministic=True)`` with the state and episode_start, as the evaluation runs it

    reference  not a policy: a fixed amount of arithmetic (one Numba loop, no memory traffic, no Python inside),
            calibrated at the start to take about as long as the ort step; the same work every call, so its
            p99 / p50 is what this host's own jitter does to a step of that length (``reference_*``)

One step = one call for one observation, timed with ``perf_counter_ns`` (wall: ``<name>_us_*``) and with the
thread's CPU clock (``<name>_cpu_us_*``: what the step costs when nothing preempts it; on a shared machine the
wall p99 is mostly other processes' time slices); ``reset()`` at an episode start is outside the timed call (it
is not part of a cycle's policy step). The process is pinned to one core
(``os.sched_setaffinity``, restored at the end) and torch runs on one thread. The three are measured in ``rounds`` interleaved
rounds (ort, ort_traced, torch, sb3, ort, ...) after a warm-up of each; the headline figures are each runner's quietest
round (lowest p50) and every round is in the JSON. Load times: ``OnnxPolicy`` from the file (read, manifest
hash, session, its action kernel from Numba's cache; Numba's one-off initialisation in the process, which the
device's planner pays at its warm-up anyway, is done before and reported as ``numba_init_ms``), and SB3's
``load`` of the model.zip.

Targets (issue 10): ort p99 <= 25 µs per step on one core, and ort at least 5x faster than torch eager (p50).
The machine is shared: compare the ratios, which one run measures under the same load.
"""

from __future__ import annotations

import os
import platform
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

TARGET_ORT_P99_US = 25.0
TARGET_SPEEDUP_VS_TORCH = 5.0


def pin_to_core(core: int | None = None) -> int | None:
    """Pin this process to ``core`` (default: the highest allowed one); None where the OS has no affinity call."""
    if not hasattr(os, "sched_setaffinity"):
        return None
    allowed = sorted(os.sched_getaffinity(0))
    chosen = allowed[-1] if core is None else int(core)
    if chosen not in allowed:
        raise ValueError(f"core {chosen} is not one this process may run on ({allowed})")
    os.sched_setaffinity(0, {chosen})
    return chosen


def _stats_us(ns: np.ndarray) -> dict[str, float]:
    us = np.asarray(ns, dtype=np.float64) / 1000.0
    return {"p50": round(float(np.percentile(us, 50)), 2), "p99": round(float(np.percentile(us, 99)), 2),
            "max": round(float(us.max()), 2), "mean": round(float(us.mean()), 2), "n": int(us.size)}


def _timed_loop(step, reset, obs: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(wall ns, thread CPU ns) of ``step(obs[k])`` for every k; ``reset()`` before a start, untimed."""
    n = len(obs)
    wall = np.empty(n, dtype=np.int64)
    cpu = np.empty(n, dtype=np.int64)
    clock = time.perf_counter_ns
    cpu_clock = time.thread_time_ns
    for k in range(n):
        if starts[k]:
            reset()
        x = obs[k]
        c0 = cpu_clock()
        t0 = clock()
        step(x)
        t1 = clock()
        c1 = cpu_clock()
        wall[k] = t1 - t0
        cpu[k] = c1 - c0
    return wall, cpu


def _time_ort(policy, obs: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return _timed_loop(policy.act, policy.reset, obs, starts)


def _time_torch(actor, obs: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    import torch as th

    hidden = actor.hidden_size
    state = {"h": th.zeros(1, 1, hidden), "c": th.zeros(1, 1, hidden)}
    start = th.zeros(1)

    def reset() -> None:
        start.fill_(1.0)

    def step(x: np.ndarray) -> None:
        action, state["h"], state["c"] = actor(th.from_numpy(x).reshape(1, -1), state["h"], state["c"], start)
        action.numpy()
        start.fill_(0.0)

    with th.inference_mode():
        return _timed_loop(step, reset, obs, starts)


def _time_sb3(policy, obs: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return _timed_loop(policy.act, policy.reset, obs, starts)


def _fixed_work_kernel():
    """A Numba loop of ``n`` dependent multiply-adds (no memory traffic): the same work at every call."""
    import numba

    @numba.njit(cache=False, nogil=True)
    def work(n: int) -> float:
        x = 1.0
        for _ in range(n):
            x = x * 1.0000001 + 1e-9
        return x

    work(10)
    return work


class FixedWork:
    """The ``reference`` runner: ``act`` does ``n`` iterations of :func:`_fixed_work_kernel`'s loop, with ``n``
    calibrated (median of repeated timings) so that one call takes about ``target_us``."""

    def __init__(self, target_us: float) -> None:
        self._work = _fixed_work_kernel()
        probe = 20_000
        clock = time.perf_counter_ns
        samples = []
        for _ in range(60):
            t0 = clock()
            self._work(probe)
            samples.append(clock() - t0)
        ns_per_iteration = float(np.median(samples)) / probe
        self.n = max(1, int(target_us * 1000.0 / ns_per_iteration))

    def act(self, obs: np.ndarray) -> float:
        return self._work(self.n)

    def reset(self) -> None:
        pass


def run(run_dir: Path | None = None, variant: str = "lstm-resb", ort_steps: int = 20_000,
        torch_steps: int = 5_000, sb3_steps: int = 2_000, rounds: int = 3, warmup: int = 200,
        core: int | None = None, seed: int = 0) -> dict[str, Any]:
    """The benchmark of the module docstring; a JSON-able dict."""
    import torch as th

    from mhhtof.export.actor_graph import ActorGraph, ObsNormalization
    from mhhtof.export.onnx_export import PASS_THROUGH_HIDDEN, build
    from mhhtof.export.parity import episode_starts, observation_sequence
    from mhhtof.export.source import fresh_source, load_source
    from mhhtof.runtime.model_manifest import build_manifest, manifest_path, write_manifest
    from mhhtof.runtime.observation import OBS_BOUND
    from mhhtof.runtime.onnx_policy import OnnxPolicy, warm_kernel
    from mhhtof.trainer.variants import algorithm_class, get_variant

    for name, value in (("ort_steps", ort_steps), ("torch_steps", torch_steps), ("sb3_steps", sb3_steps),
                        ("rounds", rounds)):
        if value < 1:
            raise ValueError(f"{name} must be >= 1, got {value}")
    affinity = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    pinned = pin_to_core(core)
    threads = th.get_num_threads()
    th.set_num_threads(1)
    try:
        if run_dir is not None:
            source = load_source(run_dir)
            model_label = f"{source.source_run}/{source.source_model}"
        else:
            rng = np.random.default_rng(seed)
            source = fresh_source(variant, obs_mean=rng.normal(0.0, 0.5, 21), obs_var=rng.uniform(0.2, 2.0, 21),
                                  seed=seed)
            model_label = source.source_model
        data, props = build(source)
        data_traced, props_traced = build(source, graph="traced")
        numba_init_s = warm_kernel()
        with tempfile.TemporaryDirectory(prefix="mhhtof-bench-policy-") as tmp:
            loaded = {}
            for name, graph, graph_props in (("ort", data, props), ("ort_traced", data_traced, props_traced)):
                path = Path(tmp) / f"{name}.onnx"
                path.write_bytes(graph)
                write_manifest(manifest_path(path), build_manifest(graph, path.name, graph_props, {}))
                t0 = time.perf_counter()
                loaded[name] = (OnnxPolicy(path, profile=source.profile, obs_dim=source.obs_dim),
                                time.perf_counter() - t0)
            (ort_policy, ort_load_s), (traced_policy, traced_load_s) = loaded["ort"], loaded["ort_traced"]
            zip_path = Path(tmp) / "model.zip"
            source.model.save(zip_path)
            t0 = time.perf_counter()
            algorithm_class(get_variant(source.variant)).load(zip_path, device="cpu")
            sb3_load_s = time.perf_counter() - t0
        actor = ActorGraph(source.model.policy, ObsNormalization.from_vec_normalize(source.vec_normalize),
                           pass_through_hidden=PASS_THROUGH_HIDDEN).eval()
        sb3_policy = source.trained_policy()

        n = max(ort_steps, torch_steps, sb3_steps) + warmup
        obs = observation_sequence(source.obs_dim, n, seed, None, None, OBS_BOUND)
        starts = episode_starts(n, seed, 120)
        agreement = max(_agreement(ort_policy, actor, sb3_policy, obs[:300], starts[:300]),
                        _agreement(traced_policy, actor, sb3_policy, obs[:300], starts[:300]))
        ort_wall, _ = _time_ort(ort_policy, obs[:warmup], starts[:warmup])
        _time_ort(traced_policy, obs[:warmup], starts[:warmup])
        _time_torch(actor, obs[:warmup], starts[:warmup])
        _time_sb3(sb3_policy, obs[:warmup], starts[:warmup])
        # the reference step lasts as long as the warm half of the ort warm-up's steps
        reference = FixedWork(float(np.median(ort_wall[warmup // 2:])) / 1000.0)
        _time_ort(reference, obs[:warmup], starts[:warmup])
        per_round: dict[str, list[dict[str, float]]] = {"ort": [], "ort_traced": [], "torch": [], "sb3": [],
                                                        "reference": []}
        timers = {"ort": (_time_ort, ort_policy, ort_steps), "ort_traced": (_time_ort, traced_policy, ort_steps),
                  "torch": (_time_torch, actor, torch_steps), "sb3": (_time_sb3, sb3_policy, sb3_steps),
                  "reference": (_time_ort, reference, ort_steps)}
        for _ in range(rounds):
            for name, (timer, runner, steps) in timers.items():
                wall, cpu = timer(runner, obs[warmup:warmup + steps], starts[warmup:warmup + steps])
                per_round[name].append({**_stats_us(wall), "cpu": _stats_us(cpu)})
    finally:
        th.set_num_threads(threads)
        if affinity is not None:
            os.sched_setaffinity(0, affinity)
    best = {name: min(rows, key=lambda r: r["p50"]) for name, rows in per_round.items()}
    result: dict[str, Any] = {}
    for name in ("ort", "ort_traced", "torch", "sb3", "reference"):
        for key in ("p50", "p99", "max"):
            result[f"{name}_us_{key}"] = best[name][key]
        for key in ("p50", "p99"):
            result[f"{name}_cpu_us_{key}"] = best[name]["cpu"][key]
    result.update({
        "torch_over_ort_p50": round(best["torch"]["p50"] / best["ort"]["p50"], 2),
        "torch_over_ort_p99": round(best["torch"]["p99"] / best["ort"]["p99"], 2),
        "sb3_over_ort_p50": round(best["sb3"]["p50"] / best["ort"]["p50"], 2),
        "sb3_over_ort_p99": round(best["sb3"]["p99"] / best["ort"]["p99"], 2),
        "traced_over_ort_p50": round(best["ort_traced"]["p50"] / best["ort"]["p50"], 2),
        # the same ratio for a step of fixed work of the ort step's length: the host's share of the ort tail
        "ort_p99_over_p50": round(best["ort"]["p99"] / best["ort"]["p50"], 2),
        "reference_p99_over_p50": round(best["reference"]["p99"] / best["reference"]["p50"], 2),
        "reference_iterations": reference.n,
        "traced_over_ort_cpu_p50": round(best["ort_traced"]["cpu"]["p50"] / best["ort"]["cpu"]["p50"], 2),
        "ort_load_ms": round(1000 * ort_load_s, 2), "ort_traced_load_ms": round(1000 * traced_load_s, 2),
        "sb3_load_ms": round(1000 * sb3_load_s, 2), "numba_init_ms": round(1000 * numba_init_s, 2),
        "model": {"label": model_label, "variant": source.variant, "profile": source.profile,
                  "obs_dim": source.obs_dim, "hidden_size": ort_policy.hidden_size, "onnx_bytes": len(data),
                  "onnx_traced_bytes": len(data_traced), "graph_nodes": _node_count(data),
                  "graph_traced_nodes": _node_count(data_traced)},
        "agreement_max_abs_action_diff": agreement,
        "rounds": per_round,
        "targets": {
            "ort_us_p99_max": TARGET_ORT_P99_US, "ort_p99_met": bool(best["ort"]["p99"] <= TARGET_ORT_P99_US),
            "speedup_vs_torch_min": TARGET_SPEEDUP_VS_TORCH,
            "speedup_met": bool(best["torch"]["p50"] / best["ort"]["p50"] >= TARGET_SPEEDUP_VS_TORCH)},
        "machine": {"cpu": platform.processor() or platform.machine(), "logical_cores": os.cpu_count(),
                    "pinned_core": pinned, "torch_threads": 1,
                    "load_avg_1min_at_start": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
                    "python": platform.python_version(), "torch": th.__version__, "onnxruntime": _ort_version()},
        "settings": {"ort_steps": ort_steps, "torch_steps": torch_steps, "sb3_steps": sb3_steps, "rounds": rounds,
                     "warmup": warmup, "seed": seed},
    })
    return result


def _node_count(data: bytes) -> int:
    import onnx

    return len(onnx.load_from_string(data).graph.node)


def _ort_version() -> str:
    import onnxruntime as ort

    return ort.__version__


def _agreement(ort_policy, actor, sb3_policy, obs: np.ndarray, starts: np.ndarray) -> float:
    """max |action| difference between the three runners over a short sequence (they compute one function)."""
    import torch as th

    worst = 0.0
    h = th.zeros(1, 1, actor.hidden_size)
    c = th.zeros(1, 1, actor.hidden_size)
    with th.inference_mode():
        for k in range(len(obs)):
            if starts[k]:
                ort_policy.reset()
                sb3_policy.reset()
            a_ort = ort_policy.act(obs[k]).copy()
            a_sb3 = sb3_policy.act(obs[k])
            a_torch, h, c = actor(th.from_numpy(obs[k]).reshape(1, -1), h, c, th.tensor([float(starts[k])]))
            worst = max(worst, float(np.max(np.abs(a_ort - a_sb3))),
                        float(np.max(np.abs(a_ort - a_torch.numpy().reshape(-1)))))
    return worst


__all__ = ["run", "pin_to_core", "TARGET_ORT_P99_US", "TARGET_SPEEDUP_VS_TORCH"]
