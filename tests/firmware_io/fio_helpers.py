"""Helpers of the firmware_io tests: compile the C test driver, run it, and its Python twin.

This folder has no ``conftest.py`` on purpose: other test folders import ``tests/conftest.py`` by the
plain name ``conftest``, which a second conftest would shadow. Test modules import from here instead (pytest's
default import mode puts this folder on ``sys.path``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from mhhtof.firmware_io.codegen import format_message
from mhhtof.firmware_io.framing import FrameDecoder, FrameStatus, decode_message

C_DIR = Path(__file__).resolve().parents[2] / "firmware_io" / "c"
CFLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion", "-Wsign-conversion", "-Wshadow",
          "-O2"]


def find_compiler() -> str | None:
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return path
    return None


# AddressSanitizer + UndefinedBehaviorSanitizer, any finding fatal; -O1 also checks that the -Werror build is
# warning-free at a second optimisation level (gcc's warnings differ between levels)
SANITIZE_FLAGS = ["-O1", "-g", "-fno-omit-frame-pointer", "-fsanitize=address,undefined", "-fno-sanitize-recover=all"]
SANITIZE_ENV = {"ASAN_OPTIONS": "detect_leaks=0:abort_on_error=0", "UBSAN_OPTIONS": "print_stacktrace=1"}


def compile_driver(cc: str, exe: Path, extra_flags: list[str] | None = None) -> subprocess.CompletedProcess:
    cmd = [cc, *CFLAGS, *(extra_flags or []), "-o", str(exe), str(C_DIR / "mhhtof_decoder.c"),
           str(C_DIR / "test_driver.c")]
    return subprocess.run(cmd, capture_output=True, text=True)


def sanitizers_work(cc: str, tmp: Path) -> bool:
    """Whether ``cc`` can build and run a trivial program with the sanitizers (their runtimes are optional)."""
    src, exe = tmp / "probe.c", tmp / "probe"
    src.write_text("int main(void) { return 0; }\n")
    built = subprocess.run([cc, *SANITIZE_FLAGS, "-o", str(exe), str(src)], capture_output=True)
    if built.returncode != 0:
        return False
    return subprocess.run([str(exe)], capture_output=True, env={**os.environ, **SANITIZE_ENV}).returncode == 0


def run_c(exe: Path, mode: str, data: bytes, env: dict[str, str] | None = None) -> list[str]:
    proc = subprocess.run([str(exe), mode], input=data, capture_output=True, timeout=120,
                          env=None if env is None else {**os.environ, **env})
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr.decode(errors="replace"))
    return proc.stdout.decode("ascii").splitlines()


def python_decode_lines(data: bytes) -> list[str]:
    """What the C driver prints for ``data``, computed by the Python decoder."""
    dec = FrameDecoder()
    lines = []
    for status, frame in dec.feed_events(data):
        if status is FrameStatus.OK and frame is not None:
            lines.append(f"F {frame.seq} {frame.msg_id} {frame.payload.hex()} | {format_message(decode_message(frame))}")
        else:
            lines.append(f"E {int(status)}")
    c = dec.counters
    lines.append(f"C {c.frames_ok} {c.framing_errors} {c.overflow_errors} {c.length_errors} "
                 f"{c.unknown_id_errors} {c.crc_errors}")
    return lines


@pytest.fixture(scope="session")
def c_driver(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The C reference decoder's test driver, compiled with -Wall -Wextra -Werror (skipped without cc)."""
    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler (cc/gcc/clang) on PATH: the C reference decoder tests need one")
    exe = tmp_path_factory.mktemp("cdriver") / "test_driver"
    proc = compile_driver(cc, exe)
    if proc.returncode != 0:
        pytest.fail(f"C decoder does not compile cleanly:\n{' '.join(proc.args)}\n{proc.stderr}")
    return exe


@pytest.fixture(scope="session")
def c_driver_sanitized(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The test driver built with -fsanitize=address,undefined (skipped when the sanitizer runtimes are missing)."""
    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler (cc/gcc/clang) on PATH: the C reference decoder tests need one")
    tmp = tmp_path_factory.mktemp("cdriver_asan")
    if not sanitizers_work(cc, tmp):
        pytest.skip(f"{cc} cannot build and run -fsanitize=address,undefined programs here")
    exe = tmp / "test_driver"
    proc = compile_driver(cc, exe, SANITIZE_FLAGS)
    if proc.returncode != 0:
        pytest.fail(f"C decoder does not compile cleanly:\n{' '.join(proc.args)}\n{proc.stderr}")
    return exe
