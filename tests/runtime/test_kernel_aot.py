"""The ahead-of-time kernels (runtime/kernel_backend.py, runtime/aot_build.py; issue 11, resident memory).

The extension must give the planner the JIT's results bit for bit, a process running on it must not import numba
or llvmlite, and a build for other sources must never be loaded. The tests that need the extension use the build
``mhhtof warmup --aot`` makes for the current sources (``$MHHTOF_CACHE/kernels-aot``, else
``~/.cache/mhhtof/kernels-aot``) and make it there when it is missing (minutes, once per kernel change); they
skip when there is no C compiler.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from mhhtof.runtime import aot_build, kernel_backend


def _env(**extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env.pop(kernel_backend.ENV, None)
    env.update(extra)
    return env


@pytest.fixture(scope="module")
def aot_folder() -> Path:
    """The fresh build for the current sources (built now when missing)."""
    folder, _ = kernel_backend.find_build()
    if folder is not None:
        return folder
    if aot_build.c_compiler() is None:
        pytest.skip("no C compiler ($CC or cc): the ahead-of-time kernels cannot be built here")
    ok, line = aot_build.build_subprocess()
    assert ok, line
    folder, why = kernel_backend.find_build()
    assert folder is not None, why
    return folder


def _select_in_subprocess(code: str, **env: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                          env=_env(**env))


# ---- without a build -------------------------------------------------------------------------------------------
def test_a_stale_or_missing_build_is_ignored(tmp_path):
    """A build folder whose manifest names other sources, or no build at all: auto falls back to the JIT and says
    why; aot refuses with one line."""
    code = ("from mhhtof.runtime import kernel_backend as k\n"
            "print(k.select('auto')); print(k.reason())\n")
    out = _select_in_subprocess(code, MHHTOF_CACHE=str(tmp_path))
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines()[0] == "jit"
    assert "no ahead-of-time build" in out.stdout
    # a folder at the current fingerprint, but built from other sources
    fp = subprocess.run([sys.executable, "-c", "from mhhtof.runtime import kernel_backend as k; "
                         "print(k.build_dir())"], capture_output=True, text=True, env=_env(MHHTOF_CACHE=str(tmp_path)))
    folder = Path(fp.stdout.strip())
    folder.mkdir(parents=True)
    (folder / kernel_backend.MANIFEST).write_text(json.dumps({"fingerprint": "0" * 24, "exports": {}}))
    kernel_backend.extension_path(folder).write_bytes(b"not an extension")
    out = _select_in_subprocess(code, MHHTOF_CACHE=str(tmp_path))
    assert out.stdout.splitlines()[0] == "jit", out.stderr
    assert "stale" in out.stdout
    out = _select_in_subprocess("from mhhtof.runtime import kernel_backend as k\nk.select('aot')\n",
                                MHHTOF_CACHE=str(tmp_path))
    assert out.returncode != 0 and "AotUnavailable: kernels: aot requested but the ahead-of-time build is stale" \
        in out.stderr


def test_an_extension_that_does_not_load_falls_back_to_the_jit(tmp_path):
    """A manifest that matches but a broken extension file: auto runs the JIT, and the planner still plans."""
    code = ("from mhhtof.runtime import kernel_backend as k\n"
            "import json\n"
            "d = k.build_dir(); d.mkdir(parents=True)\n"
            "(d / k.MANIFEST).write_text(json.dumps({'fingerprint': k.fingerprint(), 'exports': {}}))\n"
            "k.extension_path(d).write_bytes(b'garbage')\n"
            "print(k.select('auto')); print(k.reason())\n")
    out = _select_in_subprocess(code, MHHTOF_CACHE=str(tmp_path))
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines()[0] == "jit"
    assert "does not load" in out.stdout


def test_no_c_compiler_keeps_the_jit_with_one_line(monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent/cc")
    ok, line = aot_build.build_subprocess()
    assert not ok
    assert line.startswith("no C compiler found") and "\n" not in line


def test_the_fingerprint_follows_every_kernel_source():
    """The sources that decide the compiled code include every kernel module, the guidance kernel and the build."""
    names = {p.name for p in kernel_backend._sources()}
    assert {"cycle.py", "prepare.py", "_jit.py", "guidance.py", "aot_build.py", "kernel_backend.py"} <= names
    assert len(kernel_backend.fingerprint()) == 24


def test_compare_takes_discrete_outputs_exactly_and_floats_to_a_few_ulp():
    import numpy as np

    x = np.array([1.0, -2.5, 0.0, np.nan])
    near = x.copy()
    near[0] = np.nextafter(np.nextafter(1.0, 2.0), 2.0)               # 2 ulp
    near[2] = -0.0
    far = x.copy()
    far[1] = -2.5 * (1 + 1e-12)                                        # thousands of ulp
    nan_moved = x.copy()
    nan_moved[3] = 0.0
    ints = {"s": np.array([1, 2, 3])}
    assert aot_build.compare({"a": x, **ints}, {"a": near, **ints}) == []
    assert aot_build.compare({"a": x}, {"a": near}, max_ulp=0) == ["a"]
    assert aot_build.compare({"a": x}, {"a": far}) == ["a"]
    assert aot_build.compare({"a": x}, {"a": nan_moved}) == ["a"]
    assert aot_build.compare(ints, {"s": np.array([1, 2, 4])}) == ["s"]
    assert aot_build.compare(ints, {}) == ["s"] and aot_build.compare({}, ints) == ["s"]


# ---- with the build --------------------------------------------------------------------------------------------
@pytest.mark.timeout(3600)
def test_aot_plans_bit_identical_to_the_jit(aot_folder):
    """Seeded problems of both profiles (other seeds than the build's own check), fused and anytime schedules,
    3 cycles each: every output array and scalar of PlanResult and the status; discrete ones equal in every bit,
    floating ones within aot_build.MAX_ULP (two JIT compile histories differ that much; see there)."""
    bad = aot_build.check_identical(aot_folder, seed=7, count=40)
    assert bad == [], f"{len(bad)} outputs differ, first {bad[:5]}"


@pytest.mark.timeout(900)
def test_a_process_on_the_extension_never_imports_numba(aot_folder, tmp_path):
    """``mhhtof run`` (the main job: planner, guidance, world model, replay, link, the simulated belt) on the
    extension: kernels "aot" in its summary and neither numba nor llvmlite in its sys.modules at the end."""
    code = ("import json, sys\n"
            "from mhhtof.runtime import kernel_backend\n"
            "kernel_backend.select('aot')\n"
            "from mhhtof.cli.run_job import RunOptions, run_job\n"
            f"s = run_job(RunOptions(out=__import__('pathlib').Path({str(tmp_path / 'run')!r}), duration_s=2.0, "
            "live=False, fixed=True, plots=False), echo=None)\n"
            "print(json.dumps({'kernels': s['kernels'], 'cycles': s['cycles'], 'mismatched': s['cues_mismatched'],"
            " 'loaded': sorted(m for m in sys.modules if m.split('.')[0] in ('numba', 'llvmlite'))}))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600,
                         env=_env(MHHTOF_CACHE=str(kernel_backend.cache_root().parent)))
    assert out.returncode == 0, out.stderr[-3000:]
    r = json.loads(out.stdout.strip().splitlines()[-1])
    assert r["kernels"] == "aot"
    assert r["cycles"] > 0 and r["mismatched"] == 0
    assert r["loaded"] == []


def test_wrong_argument_types_raise_instead_of_misreading(aot_folder):
    """The extension reads a caller's arrays as built (dtype, ndim, contiguity, writable): another kind raises
    TypeError (the JIT would have compiled another specialization); the contiguous and the strided half sizes of
    one and of several obstacles each run their own variant; a kernel the extension does not export raises."""
    code = ("import numpy as np\n"
            "from mhhtof.runtime import kernel_backend\n"
            "kernel_backend.select('aot')\n"
            "from mhhtof.runtime.guidance import TimeToCollision\n"
            "from mhhtof.runtime.kernels import polynomials\n"
            "ttc = TimeToCollision((0.0,), 0.3)\n"
            "for k in (1, 2):\n"
            "    st = np.zeros((k, 20, 4)); st[:, :, 0] = 1.5; g = np.full((k, 3), 0.5)\n"
            "    print(ttc(0.0, 0.0, 0.0, 1.0, st, g[:, 0], g[:, 1], np.ones((k, 20), bool), 0.1))\n"
            "st = np.zeros((2, 20, 4)); g = np.full((2, 3), 0.5); ok = np.ones((2, 20), bool)\n"
            "ro = st.copy(); ro.flags.writeable = False\n"
            "for bad in ((st.astype(np.float32), ok), (st[:, ::2], ok[:, ::2]), (st, ok.astype(np.uint8)), (ro, ok)):\n"
            "    try:\n"
            "        ttc(0.0, 0.0, 0.0, 1.0, bad[0], g[:, 0], g[:, 1], bad[1], 0.1)\n"
            "    except TypeError as e:\n"
            "        print('TypeError', e)\n"
            "try:\n"
            "    polynomials.quintic_tuple(0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0)\n"
            "except RuntimeError as e:\n"
            "    print('RuntimeError', e)\n")
    out = _select_in_subprocess(code, MHHTOF_CACHE=str(kernel_backend.cache_root().parent))
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert float(lines[0]) == float(lines[1]) and 0.5 < float(lines[0]) < 1.0   # 1.5 m ahead, 0.8 m reach, 1 m/s
    assert sum(line.startswith("TypeError") for line in lines) == 4
    assert any(line.startswith("RuntimeError") and "not in the ahead-of-time extension" in line for line in lines)
