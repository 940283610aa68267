"""Build the ahead-of-time kernel extension (``mhhtof warmup --aot``; ``runtime/kernel_backend.py`` loads it).

    python -m mhhtof.runtime.aot_build [--out DIR]      # default: kernel_backend.build_dir()

Run in its own interpreter (``build_subprocess``): it patches two private hooks of numba's AOT compiler for the
length of the build. What it does:

1. Plans through every code path with the JIT (``warmup``) and runs the guidance's contact check, so every kernel
   in ``ENTRY_POINTS`` (each one the runtime calls from Python) has been called with the argument types the
   runtime gives it; each must have exactly one signature once literals are widened (``_signature``).
2. Exports each one with ``numba.pycc.CC``, compiled from the kernel's own Python function with the kernel's own
   ``@njit`` options (fastmath flags, error model, NRT on or off, nogil; ``_compile_extra``), not pycc's
   defaults: the same front end, the same IR, the same callees (linked from the JIT's compiled callee modules,
   as the JIT links them) and one optimisation of the final module, as in the JIT.
3. Targets the CPU the JIT targets: pycc's ``target_cpu = "host"`` names the same CPU model as the JIT; its AOT
   code generator would take that model's nominal ISA features, the JIT takes the host's detected ones (a VM may
   lack some of the model's), so the build gives the AOT code generator the JIT's feature string
   (``_host_features``). The code is for this CPU only; the fingerprint (kernel_backend.cpu_id) keeps it there.
4. Checks the extension against the JIT bit for bit on seeded planning inputs (``check_identical``) and
   writes it, with its manifest (the export table, argument specs, numba version, CPU, features), into the
   build folder; an extension that differs is not installed.

fastmath's reassoc/contract let LLVM reorder floating-point arithmetic, so two compilations of the same source
are bit-identical only if they run the same passes on the same IR for the same target; with pycc's defaults
(no fastmath, Python error model) or a pycc export that wraps the jitted kernel (its optimised module optimised
a second time), the results differed in the last bits of a stage-2 cost term (the prototype's finding).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

import numpy as np

from mhhtof.runtime import kernel_backend

#: (module, function) of every kernel the runtime calls from Python (planner.py, world_model.py, guidance.py,
#: onnx_policy.py).
ENTRY_POINTS: tuple[tuple[str, str], ...] = (
    ("mhhtof.runtime.kernels.prepare", "load_obstacles"),
    ("mhhtof.runtime.kernels.prepare", "prepare"),
    ("mhhtof.runtime.kernels.cost_dcmm", "prepare_obstacles"),
    ("mhhtof.runtime.kernels.cycle", "fused_cycle"),
    ("mhhtof.runtime.kernels.cycle", "stage1_profiles"),
    ("mhhtof.runtime.kernels.cycle", "heap_build"),
    ("mhhtof.runtime.kernels.cycle", "stage2_chunk"),
    ("mhhtof.runtime.kernels.cycle", "finalize"),
    ("mhhtof.runtime.kernels.emergency", "emergency_cycle"),
    ("mhhtof.runtime.kernels.emergency", "emergency_begin"),
    ("mhhtof.runtime.kernels.emergency", "emergency_profiles"),
    ("mhhtof.runtime.kernels.emergency", "emergency_finish"),
    ("mhhtof.runtime.kernels.refine", "refine"),
    ("mhhtof.runtime.kernels.collision", "ego_reach"),
    ("mhhtof.runtime.kernels.frenet", "project_points"),
    ("mhhtof.runtime.kernels.frenet", "to_cartesian_points"),
    ("mhhtof.runtime.guidance", "_first_contact_step"),
    ("mhhtof.runtime.onnx_policy", "_finish_action"),
)

#: Arguments (by position) that carry a caller's arrays, checked on every call (kernel_backend._make_entry): the
#: obstacle set's arrays (a caller may build an ObstacleSet of any arrays; the JIT would compile another
#: specialization for a strided or read-only one). Every other array argument is a buffer the planner or the world
#: model allocates itself with a fixed dtype, shape and layout; checking those would cost ~1 us per argument per
#: call (tens of calls per cycle) for nothing.
CHECKED_ARGS: dict[str, tuple[int, ...]] = {
    "mhhtof.runtime.kernels.prepare.load_obstacles": (0, 1, 2, 3, 4),
    "mhhtof.runtime.guidance._first_contact_step": (8, 9, 10, 11),
}


def c_compiler() -> str | None:
    """The C compiler pycc will call ($CC, else the one Python was built with), if it is on PATH."""
    cc = os.environ.get("CC") or (sysconfig.get_config_var("CC") or "cc")
    exe = cc.split()[0] if cc.split() else "cc"
    return shutil.which(exe)


# ---- the build (in its own interpreter) ------------------------------------------------------------------------
def _exercise() -> None:
    """Call every entry point from Python with the runtime's types (JIT)."""
    from mhhtof.runtime.guidance import TimeToCollision
    from mhhtof.runtime.onnx_policy import warm_kernel
    from mhhtof.runtime.warmup import warmup

    warm_kernel()                  # the policy's action kernel (float32 graph output -> float64 action)
    warmup(("vehicle", "pedestrian"))
    warmup(("vehicle", "pedestrian"), anytime_only=True)
    for k in (1, 2):               # the loop passes geom[:, 0]: contiguous for one obstacle, strided for more
        states = np.zeros((k, 5, 4))
        states[:, :, 0] = 3.0
        geom = np.full((k, 3), 0.5)
        TimeToCollision((0.0,), 0.3)(0.0, 0.0, 0.0, 1.0, states, geom[:, 0], geom[:, 1], np.ones((k, 5), bool), 0.1)


def _spec(t) -> str:
    from numba import types

    if isinstance(t, types.Array):
        return f"array:{t.dtype}:{t.ndim}:{'C' if t.layout == 'C' else 'A'}"
    name = str(types.unliteral(t))
    if name not in ("float64", "int64", "bool"):
        raise ValueError(f"argument type {t} has no ahead-of-time spec")
    return name


def _signatures(dispatcher, key: str) -> list:
    """The signatures the runtime calls ``dispatcher`` with (literal arguments widened), contiguous before
    strided (the JIT's preference when both fit). Only the CHECKED_ARGS may differ between them (the wrapper
    picks by those); any other argument has one type."""
    from numba import types

    sigs = {}
    for sig in dispatcher.nopython_signatures:
        wide = sig.return_type(*[types.unliteral(a) for a in sig.args])
        sigs[str(wide)] = wide
    if not sigs:
        raise RuntimeError(f"{key}: the runtime's calls did not reach it")
    checked = set(CHECKED_ARGS.get(key, ()))
    out = sorted(sigs.values(), key=lambda s: sum(getattr(a, "layout", "C") != "C" for a in s.args))
    for sig in out[1:]:
        if any(a != b for i, (a, b) in enumerate(zip(sig.args, out[0].args)) if i not in checked):
            raise RuntimeError(f"{key}: signatures differ in an unchecked argument: {sorted(sigs)}")
    return out


def _host_features(self) -> str:
    return self._get_host_cpu_features()


def build(out_dir: Path) -> dict:
    """Compile the extension into out_dir (a fresh folder); returns the manifest (not yet written)."""
    import importlib

    import numba.pycc.compiler as pycc_compiler
    from numba.core import codegen
    from numba.core import compiler as core_compiler
    from numba.pycc import CC

    _exercise()
    by_func = {}

    def compile_extra(typingctx, targetctx, func, args, return_type, flags, locals, library=None, **kw):
        disp = by_func[func]
        own = core_compiler.Flags()
        disp.targetdescr.options.parse_as_flags(own, disp.targetoptions)      # the kernel's own @njit options
        own.no_compile = flags.no_compile
        own.no_cpython_wrapper = flags.no_cpython_wrapper
        own.no_cfunc_wrapper = flags.no_cfunc_wrapper
        return core_compiler.compile_extra(typingctx, targetctx, func, args, return_type, own, disp.locals,
                                           library=library, **kw)

    pycc_compiler.compile_extra = compile_extra
    codegen.AOTCPUCodegen._customize_tm_features = _host_features
    cc = CC(kernel_backend.MODULE_NAME)
    cc.output_dir = str(out_dir)
    cc.target_cpu = "host"
    exports = {}
    for module_name, name in ENTRY_POINTS:
        disp = getattr(importlib.import_module(module_name), name)
        key = f"{module_name}.{name}"
        by_func[disp.py_func] = disp
        variants = []
        for n, sig in enumerate(_signatures(disp, key)):
            symbol = f"{module_name.rsplit('.', 1)[-1]}__{name.lstrip('_')}__{n}"
            cc.export(symbol, sig)(disp.py_func)
            variants.append({"symbol": symbol, "args": [_spec(a) for a in sig.args], "returns": str(sig.return_type)})
        exports[key] = {"variants": variants, "checked": list(CHECKED_ARGS.get(key, ())),
                        "options": {k: sorted(v) if isinstance(v, (set, frozenset)) else v
                                    for k, v in disp.targetoptions.items()}}
    cc.compile()
    tm = codegen.JITCPUCodegen("probe")
    return {"fingerprint": kernel_backend.fingerprint(), "numba": kernel_backend.numba_version(),
            "cpu_name": tm._get_host_cpu_name(), "cpu_features": tm._get_host_cpu_features(),
            "cpu_id": kernel_backend.cpu_id(), "python": sys.version.split()[0], "exports": exports,
            "built_unix_s": round(time.time())}


# ---- the bit-for-bit check -------------------------------------------------------------------------------------
def planning_inputs(seed: int = 2024, count: int = 60):
    """Seeded planning problems over both profiles: random bent paths and corridors, ego states (moving, at rest,
    off the centre line), 0-9 obstacles ahead, across and behind (moving, standing, some steps missing), random
    weights, with and without refinement; each planned for 3 cycles (start-state continuity)."""
    from mhhtof.runtime.config import PlannerConfig
    from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ReferencePath

    rng = np.random.default_rng(seed)
    for i in range(count):
        profile = "vehicle" if i % 2 == 0 else "pedestrian"
        scale = 1.0 if profile == "vehicle" else 0.25
        n = int(rng.integers(4, 30))
        heading = rng.uniform(-math.pi, math.pi) + np.cumsum(rng.normal(0.0, 0.08 if scale == 1.0 else 0.25, n))
        step = rng.uniform(2.0, 5.0) * (1.0 if scale == 1.0 else 0.4)
        xy = np.column_stack((np.cumsum(step * np.cos(heading)), np.cumsum(step * np.sin(heading))))
        try:
            path = ReferencePath.from_points(xy)
        except ValueError:
            path = ReferencePath.from_points(xy[[0, -1]])
        half = rng.uniform(0.7, 5.0) * (1.0 if scale == 1.0 else 0.5)
        corridor = Corridor.constant(path, half, -half)
        config = PlannerConfig.for_profile(profile, refine_steps=int(rng.integers(0, 2)))
        s0 = rng.uniform(0.0, 0.5) * float(path.s[-1])
        x, y = path.to_cartesian(s0, rng.uniform(-0.5, 0.5) * half)
        th = float(np.interp(s0, path.s, path.theta)) + rng.normal(0.0, 0.15)
        v = float(rng.choice([0.0, rng.uniform(0.0, 14.0 * scale)]))
        ego = EgoState(float(x), float(y), th, v, float(rng.uniform(-1.0, 1.0)), float(rng.uniform(-0.1, 0.1)))
        k = int(rng.integers(0, 10))
        steps = config.n_steps
        st = np.zeros((k, steps, 4))
        t = np.arange(steps) * config.dt_s
        for j in range(k):
            ox, oy = path.to_cartesian(s0 + rng.uniform(-10.0, 50.0) * scale, rng.uniform(-4.0, 4.0) * scale)
            oth = rng.uniform(-math.pi, math.pi)
            ov = float(rng.choice([0.0, rng.uniform(0.0, 10.0 * scale)]))
            st[j, :, 0] = ox + ov * math.cos(oth) * t
            st[j, :, 1] = oy + ov * math.sin(oth) * t
            st[j, :, 2] = oth
            st[j, :, 3] = ov
        obstacles = ObstacleSet.from_arrays(st, rng.uniform(0.3, 5.0, k) * scale, rng.uniform(0.3, 2.0, k) * scale,
                                            rng.integers(0, 8, k), rng.random((k, steps)) > 0.05, dt_s=config.dt_s)
        yield config, path, corridor, ego, obstacles, rng.uniform(0.0, 2.0, 6)


def plan_outputs(seed: int = 2024, count: int = 60) -> dict[str, np.ndarray]:
    """Plan ``planning_inputs`` with whichever backend this process runs, 3 cycles each (the second under a budget
    it never reaches: the anytime schedule, whose chunking follows the clock but whose result does not); every
    output of every cycle, by name (the trajectory, Frenet states, stage-2 terms, the scalars and counters of
    PlanResult, the status)."""
    from mhhtof.runtime.planner import Planner

    out: dict[str, np.ndarray] = {}
    for i, (config, path, corridor, ego, obstacles, weights) in enumerate(planning_inputs(seed, count)):
        planner = Planner(config, path, corridor)
        result = planner.new_result()
        for c in range(3):                                  # fused, anytime (a budget nothing reaches), fused
            budget = 1e5 if c == 1 else None
            status = planner.plan(ego, obstacles, weights, result, t_s=0.1 * c, budget_ms=budget)
            for name, value in vars(result).items():
                if name.startswith("time_ms"):
                    continue                                # wall-clock timings
                if isinstance(value, np.ndarray) or isinstance(value, (int, float, bool, np.number)):
                    out[f"{i}.{c}.{name}"] = np.array(value)
            out[f"{i}.{c}.status"] = np.array(int(status))
    return out


#: Largest difference in units in the last place a floating output of the extension may have from the JIT's [-].
#: Two JIT compilations of the same kernel source differ by that much when their compile histories differ (a
#: kernel binds to the callee specializations that exist when it compiles; with fastmath's reassoc the sums then
#: round differently): a JIT cache rebuilt after a merge gave one stage-2 term (phi) of one of 40 seeded problems
#: 1 ulp away from the extension built beside the earlier cache. Everything discrete (statuses, chosen
#: candidates, counts, flags) and every NaN must still match exactly; a miscompiled kernel is off by far more.
MAX_ULP = 4


def _ulp_distance(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """|x - y| in units in the last place of float64 (ordered integer view; equal NaNs are 0)."""
    xi = x.astype(np.float64).view(np.int64)
    yi = y.astype(np.float64).view(np.int64)
    xi = np.where(xi < 0, np.int64(-0x8000000000000000) - xi, xi)
    yi = np.where(yi < 0, np.int64(-0x8000000000000000) - yi, yi)
    dist = np.abs(xi.astype(np.float64) - yi.astype(np.float64))
    both_nan = np.isnan(x) & np.isnan(y)
    return np.where(both_nan, 0.0, dist)


def compare(a: dict[str, np.ndarray], b: dict[str, np.ndarray], max_ulp: int = MAX_ULP) -> list[str]:
    """Names whose arrays differ (or are missing on one side): discrete arrays in any bit, floating ones by more
    than ``max_ulp`` units in the last place or in where they are NaN (0: every bit)."""
    bad = []
    for k in a:
        if k not in b or a[k].shape != b[k].shape or a[k].dtype != b[k].dtype:
            bad.append(k)
        elif a[k].tobytes() != b[k].tobytes():
            if max_ulp <= 0 or a[k].dtype.kind != "f" or not np.array_equal(np.isnan(a[k]), np.isnan(b[k])) \
                    or float(_ulp_distance(a[k], b[k]).max(initial=0.0)) > max_ulp:
                bad.append(k)
    return bad + [k for k in b if k not in a]


def _outputs_subprocess(kernels: str, folder: Path | None, seed: int, count: int) -> dict[str, np.ndarray]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out.npz"
        env = dict(os.environ, **{kernel_backend.ENV: kernels})
        cmd = [sys.executable, "-m", "mhhtof.runtime.aot_build", "outputs", str(out), "--seed", str(seed),
               "--count", str(count)] + ([] if folder is None else ["--folder", str(folder)])
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"planning with kernels={kernels} failed: {proc.stderr[-2000:]}")
        with np.load(out, allow_pickle=False) as data:
            got = {k: data[k] for k in data.files}
    if str(got.pop("__kernels__")) != kernels:
        raise RuntimeError(f"the planning subprocess did not run on kernels={kernels}")
    got.pop("__numba_loaded__")
    return got


def check_identical(folder: Path, seed: int = 2024, count: int = 60) -> list[str]:
    """Plan the seeded inputs with the JIT (this process) and with the extension in folder (a fresh
    interpreter); the output names that differ (``compare``: discrete outputs in any bit, floating ones by more
    than MAX_ULP)."""
    jit = plan_outputs(seed, count)
    aot = _outputs_subprocess("aot", folder, seed, count)
    return compare(jit, aot)


def build_subprocess(out_dir: Path | None = None, timeout_s: float = 3600.0) -> tuple[bool, str]:
    """Build, check and install the extension from a fresh interpreter; (ok, one line)."""
    if c_compiler() is None:
        return False, "no C compiler found ($CC or cc): the kernels stay on the Numba JIT"
    cmd = [sys.executable, "-m", "mhhtof.runtime.aot_build", "build"] + ([] if out_dir is None else
                                                                        ["--out", str(out_dir)])
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return False, f"the ahead-of-time build took longer than {timeout_s:.0f} s: the kernels stay on the JIT"
    lines = (proc.stdout.strip().splitlines() or [""])
    if proc.returncode != 0:
        err = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
        return False, f"ahead-of-time build failed: {err}: the kernels stay on the Numba JIT"
    return True, lines[-1]


def _build_main(out: Path | None) -> int:
    final = kernel_backend.build_dir() if out is None else out
    final.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(dir=final.parent, prefix=".build-") as tmp:
        stage = Path(tmp) / "ext"
        stage.mkdir()
        manifest = build(stage)
        (stage / kernel_backend.MANIFEST).write_text(json.dumps(manifest, indent=1))
        bad = check_identical(stage)
        if bad:
            print(f"the extension differs from the JIT in {len(bad)} outputs (first: {bad[0]}); not installed",
                  file=sys.stderr)
            return 1
        if final.exists():
            shutil.rmtree(final)
        stage.rename(final)
    if out is None:                                   # drop the builds of other sources (stale)
        for other in final.parent.iterdir():
            if other.is_dir() and other != final and not other.name.startswith("."):
                shutil.rmtree(other, ignore_errors=True)
    print(f"ahead-of-time kernels built in {time.perf_counter() - t0:.0f} s, equal to the JIT on {60} seeded "
          f"inputs x 3 cycles (discrete outputs in every bit, floats within {MAX_ULP} ulp): "
          f"{kernel_backend.extension_path(final)}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Build the ahead-of-time planner kernels (numba.pycc).")
    sub = parser.add_subparsers(dest="command", required=True)
    p_build = sub.add_parser("build")
    p_build.add_argument("--out", type=Path, default=None)
    p_out = sub.add_parser("outputs", help="plan the seeded inputs with $MHHTOF_KERNELS; write an .npz")
    p_out.add_argument("path", type=Path)
    p_out.add_argument("--seed", type=int, default=2024)
    p_out.add_argument("--count", type=int, default=60)
    p_out.add_argument("--folder", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.command == "build":
        return _build_main(args.out)
    kernel_backend.select(os.environ.get(kernel_backend.ENV, "jit"), folder=args.folder)
    out = plan_outputs(args.seed, args.count)
    out["__kernels__"] = np.array(kernel_backend.active())
    out["__numba_loaded__"] = np.array("numba" in sys.modules or "llvmlite" in sys.modules)
    np.savez(args.path, **out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
