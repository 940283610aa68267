"""Helpers of the firmware_io tests: compile the C test driver, run it, and its Python twin.

This folder has no ``conftest.py`` on purpose: other test folders import ``tests/conftest.py`` by the
plain name ``conftest``, which a second conftest would shadow. Test modules import from here instead (pytest's
default import mode puts this folder on ``sys.path``).
"""

from __future__ import annotations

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


def compile_driver(cc: str, exe: Path) -> subprocess.CompletedProcess:
    cmd = [cc, *CFLAGS, "-o", str(exe), str(C_DIR / "mhhtof_decoder.c"), str(C_DIR / "test_driver.c")]
    return subprocess.run(cmd, capture_output=True, text=True)


def run_c(exe: Path, mode: str, data: bytes) -> list[str]:
    proc = subprocess.run([str(exe), mode], input=data, capture_output=True, timeout=120)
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
