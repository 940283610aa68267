"""Which code runs the planner kernels: Numba's JIT or the ahead-of-time extension (issue 11, resident memory).

The kernels (``mhhtof.runtime.kernels``, ``guidance._first_contact_step``, ``onnx_policy._finish_action``) are
Numba functions. Importing Numba
and running one jitted function costs a process ~130 MB of resident memory (LLVM, the typing machinery), most of
the device loop's 150 MB. ``mhhtof warmup --aot`` (``runtime/aot_build.py``) compiles the kernels the runtime
calls from Python, from the same source with the same flags, into one CPython extension (numba.pycc); a process
that runs on it never imports numba or llvmlite.

    backend = kernel_backend.select("auto")   # before the first import of mhhtof.runtime.kernels
    kernel_backend.active()                   # "aot" or "jit", fixed from the first kernel import on
    kernel_backend.reason()                   # one line: why

The choice is made once per process, when the first kernel module is imported (``kernels/_jit.py`` asks
``active()``): ``$MHHTOF_KERNELS`` (``jit``, ``aot``, ``auto``) if set, else what ``select`` was told, else
``jit`` (a library import, the trainer, the tests). The device commands (``mhhtof run``, ``bench loop``) select
``auto``: the extension when one was built for exactly these kernel sources, this numba, this Python and this
CPU (``fingerprint``; it lives in ``cache_root() / fingerprint``, so an edited kernel is never run from a stale
build: the runtime falls back to the JIT and says so), else the JIT.

In ``aot`` mode ``kernels._jit.njit`` is ``aot_njit``: a kernel the extension exports becomes a thin checking
wrapper around the compiled function (``_make_entry``: the argument types must be the ones the extension was
built for, as the JIT would have dispatched them, else TypeError); any other kernel becomes a guard that raises
when called from Python (the runtime calls only exported ones; their callees are compiled into the extension).
This module imports numpy only.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.metadata
import importlib.util
import json
import os
import platform
from pathlib import Path
from typing import Any, Callable

import numpy as np

#: Environment variable that overrides the choice: jit | aot | auto.
ENV = "MHHTOF_KERNELS"
CHOICES = ("jit", "aot", "auto")
#: The extension module's name (numba.pycc's PyInit_<name>).
MODULE_NAME = "mhhtof_kernels_aot"
#: The file beside the extension that says what it exports and what it was built from.
MANIFEST = "manifest.json"
#: Numba settings that change the JIT's code; they enter the fingerprint.
_NUMBA_ENV = ("NUMBA_OPT", "NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES", "NUMBA_LOOP_VECTORIZE", "NUMBA_SLP_VECTORIZE",
              "NUMBA_ENABLE_AVX", "NUMBA_BOUNDSCHECK", "NUMBA_FASTMATH")

_RUNTIME = Path(__file__).resolve().parent
_active: str | None = None
_reason = ""
_ext: Any = None
_exports: dict[str, dict[str, Any]] = {}


class AotUnavailable(RuntimeError):
    """``MHHTOF_KERNELS=aot`` (or ``select("aot")``) without a usable extension."""


# ---- identity of a build -------------------------------------------------------------------------------------
def _sources() -> list[Path]:
    """The files whose contents decide the compiled code: every kernel module, guidance.py and onnx_policy.py
    (one kernel each), the build script (the exports and their flags) and this module (the calling convention)."""
    return sorted((_RUNTIME / "kernels").glob("*.py")) + [_RUNTIME / "guidance.py", _RUNTIME / "onnx_policy.py",
                                                          _RUNTIME / "aot_build.py", Path(__file__).resolve()]


def cpu_id() -> str:
    """The CPU as /proc/cpuinfo describes it (model name and ISA flags of the first processor), else
    platform.machine(): a build made for one CPU model is never loaded on another."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.machine()
    model = flags = ""
    for line in text.splitlines():
        key, _, value = line.partition(":")
        key = key.strip()
        if key == "model name" and not model:
            model = value.strip()
        elif key in ("flags", "Features") and not flags:
            flags = " ".join(sorted(value.split()))
        if not line.strip() and model:
            break
    return f"{platform.machine()} | {model} | {flags}"


def numba_version() -> str:
    """The installed numba's version (package metadata: numba is not imported)."""
    try:
        return importlib.metadata.version("numba")
    except importlib.metadata.PackageNotFoundError:
        return "none"


def fingerprint() -> str:
    """SHA-256 (first 24 hex digits) over the kernel sources, numba's version, the Python extension ABI, the CPU
    and the Numba settings that change code generation."""
    digest = hashlib.sha256()
    for path in _sources():
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    parts = [numba_version(), importlib.machinery.EXTENSION_SUFFIXES[0], cpu_id()]
    parts += [f"{k}={os.environ.get(k, '')}" for k in _NUMBA_ENV]
    digest.update("\n".join(parts).encode())
    return digest.hexdigest()[:24]


def cache_root() -> Path:
    """Where builds live: ``$MHHTOF_CACHE/kernels-aot``, else ``~/.cache/mhhtof/kernels-aot``."""
    base = os.environ.get("MHHTOF_CACHE")
    return (Path(base) if base else Path.home() / ".cache" / "mhhtof") / "kernels-aot"


def build_dir(fp: str | None = None) -> Path:
    """The folder of the build for fingerprint fp (default: the current sources)."""
    return cache_root() / (fp or fingerprint())


def extension_path(folder: Path) -> Path:
    return folder / (MODULE_NAME + importlib.machinery.EXTENSION_SUFFIXES[0])


def find_build(folder: Path | None = None) -> tuple[Path | None, str]:
    """The extension built for the current sources, or (None, why not)."""
    fp = fingerprint()
    folder = build_dir(fp) if folder is None else folder
    try:
        manifest = json.loads((folder / MANIFEST).read_text())
    except (OSError, ValueError):
        return None, "no ahead-of-time build for these kernel sources (`mhhtof warmup --aot` makes one)"
    if manifest.get("fingerprint") != fp:
        return None, "the ahead-of-time build is stale (other kernel sources, numba or CPU)"
    if not extension_path(folder).is_file():
        return None, f"the ahead-of-time build in {folder} has no extension file"
    return folder, ""


# ---- the choice ------------------------------------------------------------------------------------------------
def select(preference: str = "auto", folder: Path | None = None) -> str:
    """Choose the backend for this process (``$MHHTOF_KERNELS`` wins over preference); returns it. A later call
    returns the first choice: the kernel modules are decorated once. ``aot`` without a usable build raises
    AotUnavailable; ``auto`` falls back to the JIT and ``reason()`` says why."""
    global _active, _reason, _ext, _exports
    if _active is not None:
        return _active
    want = os.environ.get(ENV, "").strip().lower() or preference
    if want not in CHOICES:
        raise ValueError(f"{ENV} / kernels must be one of {', '.join(CHOICES)}, got {want!r}")
    if want == "jit":
        _active, _reason = "jit", "Numba JIT (selected)"
        return _active
    found, why = find_build(folder)
    if found is not None:
        try:
            _ext, _exports = _load(found)
        except (ImportError, OSError, ValueError, KeyError) as exc:
            found, why = None, f"the ahead-of-time build in {found} does not load ({exc})"
    if found is None:
        if want == "aot":
            raise AotUnavailable(f"kernels: aot requested but {why}")
        _active, _reason = "jit", f"Numba JIT ({why})"
        return _active
    _active, _reason = "aot", f"ahead-of-time extension {extension_path(found)}"
    return _active


def active() -> str:
    """The backend of this process; fixes it (``$MHHTOF_KERNELS``, else ``jit``) if nothing was selected."""
    return _active if _active is not None else select("jit")


def reason() -> str:
    """One line: which backend and why."""
    active()
    return _reason


def _load(folder: Path) -> tuple[Any, dict[str, dict[str, Any]]]:
    manifest = json.loads((folder / MANIFEST).read_text())
    path = extension_path(folder)
    spec = importlib.util.spec_from_file_location(MODULE_NAME, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load {path}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    exports = manifest["exports"]
    for key, entry in exports.items():
        for variant in entry["variants"]:
            if not callable(getattr(module, variant["symbol"], None)):
                raise ImportError(f"{path} lacks {variant['symbol']} ({key})")
        if len(entry["variants"]) > 1 and not entry.get("checked"):
            raise ValueError(f"{key} has several variants but no checked arguments to choose by")
    return module, exports


# ---- the decorator of aot mode -------------------------------------------------------------------------------
def aot_njit(*args: Any, **options: Any) -> Callable:
    """``njit`` in aot mode: the exported kernel's checking wrapper, or a guard for the others."""
    if args and callable(args[0]) and not options:
        return _replace(args[0])
    return _replace


def _replace(func: Callable) -> Callable:
    key = f"{func.__module__}.{func.__qualname__}"
    entry = _exports.get(key)
    if entry is None:
        return _guard(key)
    variants = [(getattr(_ext, v["symbol"]), v["args"]) for v in entry["variants"]]
    return _make_entry(key, variants, entry.get("checked", ()))


def _guard(key: str) -> Callable:
    def not_exported(*_args: Any, **_kw: Any) -> Any:
        raise RuntimeError(f"kernel {key} is not in the ahead-of-time extension (it is called from inside other "
                           f"kernels only); run with {ENV}=jit to call it from Python")
    not_exported.__name__ = key.rsplit(".", 1)[-1]
    not_exported.__qualname__ = key
    return not_exported


#: Accepted Python types of each scalar kind, as the JIT would type them (int64 for int, float64 for float).
_SCALARS = {"float64": (float, np.floating), "int64": (int, np.integer), "bool": (bool, np.bool_)}


def _make_entry(key: str, variants: list[tuple[Callable, list[str]]], checked) -> Callable:
    """The compiled kernel, or where some arguments carry a caller's data (``checked``, positions; the build's
    CHECKED_ARGS) a wrapper that calls the first variant (contiguous before strided, as the JIT prefers) whose
    specs ("float64", "int64", "bool", or "array:<dtype>:<ndim>:<C|A>") those arguments match. An array of another
    dtype or ndim, a strided one where C is expected, or a read-only one would be misread by the extension (the
    JIT would have compiled another specialization for it), so when no variant matches it raises TypeError. The
    other arguments are the planner's own buffers (fixed types)."""
    if not checked:
        return variants[0][0]
    n_args = len(variants[0][1])
    names = [f"a{i}" for i in range(n_args)]
    ns: dict[str, Any] = {"_bad": _bad_argument(key, [specs for _, specs in variants], checked),
                          "ndarray": np.ndarray, "np": np}
    lines = [f"def {key.rsplit('.', 1)[-1]}({', '.join(names)}):"]
    for v, (compiled, specs) in enumerate(variants):
        ns[f"_call{v}"] = compiled
        conds = []
        for i in checked:
            spec = specs[i]
            a = names[i]
            if spec.startswith("array:"):
                _, dtype, ndim, layout = spec.split(":")
                ns[f"_d{v}_{i}"] = np.dtype(dtype)
                cond = (f"type({a}) is ndarray and ({a}.dtype is _d{v}_{i} or {a}.dtype == _d{v}_{i}) and "
                        f"{a}.ndim == {ndim} and {a}.flags.writeable")
                if layout == "C":
                    cond += f" and {a}.flags.c_contiguous"
            else:
                ns[f"_t{v}_{i}"] = _SCALARS[spec]
                cond = f"isinstance({a}, _t{v}_{i})"
                if spec == "int64":
                    cond += f" and not isinstance({a}, (bool, np.bool_))"
            conds.append(f"({cond})")
        lines.append(f"    if {' and '.join(conds)}:\n        return _call{v}({', '.join(names)})")
    lines.append(f"    _bad({', '.join(names)})")
    exec("\n".join(lines), ns)  # noqa: S102 - generated from the manifest's type specs, no user input
    wrapper = ns[key.rsplit(".", 1)[-1]]
    wrapper.__qualname__ = key
    wrapper.__doc__ = f"{key} from the ahead-of-time extension; arguments {specs}"
    return wrapper


def _describe(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return (f"{value.dtype}[{value.ndim}d, {'C' if value.flags.c_contiguous else 'strided'}"
                f"{'' if value.flags.writeable else ', read-only'}]")
    return type(value).__name__


def _bad_argument(key: str, variants: list[list[str]], checked) -> Callable:
    def bad(*args: Any) -> None:
        got = ", ".join(f"{i}: {_describe(args[i])}" for i in checked)
        want = " or ".join("(" + ", ".join(f"{i}: {specs[i]}" for i in checked) + ")" for specs in variants)
        raise TypeError(f"{key}: the ahead-of-time kernels take arguments {want}, got ({got}) (run with "
                        f"{ENV}=jit for other types)")
    return bad


__all__ = ["AotUnavailable", "CHOICES", "ENV", "MANIFEST", "MODULE_NAME", "active", "aot_njit", "build_dir",
           "cache_root", "cpu_id", "extension_path", "find_build", "fingerprint", "numba_version", "reason",
           "select"]
