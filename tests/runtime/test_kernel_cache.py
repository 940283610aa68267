"""The kernel cache is dropped when any kernel source changes (Numba tracks only each kernel's own file)."""

from __future__ import annotations

from pathlib import Path

import mhhtof.runtime.kernels as kernels
from mhhtof.runtime.kernels import FINGERPRINT_FILE, drop_stale_cache, source_fingerprint


def _tree(tmp_path: Path) -> tuple[Path, Path]:
    src = tmp_path / "kernels"
    cache = src / "__pycache__"
    cache.mkdir(parents=True)
    (src / "a.py").write_text("x = 1\n")
    (src / "b.py").write_text("y = 2\n")
    return src, cache


def _cached(cache: Path) -> None:
    for name in ("a.f-1.py311.nbi", "a.f-1.py311.1.nbc", "b.g-3.py311.nbi"):
        (cache / name).write_bytes(b"compiled")


def test_a_changed_source_drops_every_cached_kernel_once(tmp_path):
    src, cache = _tree(tmp_path)
    _cached(cache)
    assert drop_stale_cache(src, cache) == 3            # no fingerprint yet: built from unknown sources
    assert (cache / FINGERPRINT_FILE).read_text() == source_fingerprint(src)
    _cached(cache)                                      # Numba compiles and writes again
    assert drop_stale_cache(src, cache) == 0            # same sources: kept
    assert len(list(cache.glob("*.nb*"))) == 3
    (src / "b.py").write_text("y = 3\n")                # an edit of another module than a.py
    assert drop_stale_cache(src, cache) == 3
    assert not list(cache.glob("*.nb*"))
    assert (src / "__pycache__" / FINGERPRINT_FILE).read_text() == source_fingerprint(src)


def test_the_fingerprint_depends_on_content_not_on_times(tmp_path):
    src, _ = _tree(tmp_path)
    before = source_fingerprint(src)
    (src / "a.py").write_text("x = 1\n")                # rewritten, same content
    assert source_fingerprint(src) == before
    (src / "c.py").write_text("")                       # a new module
    assert source_fingerprint(src) != before


def test_an_unwritable_cache_folder_is_left_alone(tmp_path):
    src, _ = _tree(tmp_path)
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert drop_stale_cache(src, blocker / "__pycache__") == 0   # mkdir fails: no error, nothing removed


def test_the_installed_kernels_carry_a_current_fingerprint():
    here = Path(kernels.__file__).resolve().parent
    stamp = kernels.cache_dirs()[0] / FINGERPRINT_FILE
    assert stamp.read_text() == source_fingerprint(here)
