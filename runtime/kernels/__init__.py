"""Numba kernels of the planner: private @njit functions over contiguous float64 arrays.

Public, validating wrappers live one level up (``mhhtof.runtime.planner`` and friends).
``layout`` fixes the array layouts every kernel shares.

Numba's cache (``cache=True``) is keyed on each kernel's own source file, not on the kernels it calls or inlines
from other modules (numba/numba#1833): after an edit of ``cost_dcmm.py`` the cached ``cycle.fused_cycle`` would
still run the old stage 2. Importing this package therefore compares one fingerprint of all kernel sources with
the one stored beside the cache and, when they differ, drops this package's cached kernels
(``drop_stale_cache``): a changed kernel file recompiles every kernel once, never runs stale code.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

#: The file beside the cached kernels that holds the fingerprint they were built from.
FINGERPRINT_FILE = "mhhtof-kernels.fingerprint"


def source_fingerprint(source_dir: Path) -> str:
    """SHA-256 over the names and contents of the kernel sources (*.py) in source_dir."""
    digest = hashlib.sha256()
    for path in sorted(source_dir.glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def drop_stale_cache(source_dir: Path, cache_dir: Path) -> int:
    """Delete the Numba cache files (*.nbi, *.nbc) in cache_dir unless they were built from the sources now in
    source_dir; record the current fingerprint. Returns how many files were deleted (0 when the cache is current,
    or cannot be written: then Numba cannot write there either)."""
    fingerprint = source_fingerprint(source_dir)
    stamp = cache_dir / FINGERPRINT_FILE
    try:
        if stamp.read_text() == fingerprint:
            return 0
    except OSError:
        pass
    removed = 0
    try:
        cache_dir.mkdir(parents=True, exist_ok=True)
        removed = remove_cached_kernels(cache_dir)
        stamp.write_text(fingerprint)
    except OSError:
        pass
    return removed


def remove_cached_kernels(cache_dir: Path) -> int:
    """Delete the Numba cache files (*.nbi index, *.nbc code) in cache_dir; returns how many."""
    removed = 0
    for pattern in ("*.nbi", "*.nbc"):
        for f in cache_dir.glob(pattern):
            f.unlink(missing_ok=True)
            removed += 1
    return removed


def cache_dirs() -> list[Path]:
    """Where Numba keeps this package's cached kernels: the in-tree __pycache__ and, when NUMBA_CACHE_DIR is set,
    the folder Numba derives for this package under it."""
    here = Path(__file__).resolve().parent
    dirs = [here / "__pycache__"]
    user_dir = os.environ.get("NUMBA_CACHE_DIR")
    if user_dir:
        try:
            from numba.core.caching import UserProvidedCacheLocator
            dirs.append(Path(user_dir) / UserProvidedCacheLocator.get_suitable_cache_subpath(str(here / "layout.py")))
        except (ImportError, AttributeError):  # pragma: no cover - depends on the numba version
            pass
    return dirs


def _drop_stale_jit_cache() -> None:
    from mhhtof.runtime import kernel_backend

    if kernel_backend.active() == "aot":          # no JIT (and no numba import) in this process
        return
    for folder in cache_dirs():
        drop_stale_cache(Path(__file__).resolve().parent, folder)


_drop_stale_jit_cache()

__all__ = ["FINGERPRINT_FILE", "cache_dirs", "drop_stale_cache", "remove_cached_kernels", "source_fingerprint"]
