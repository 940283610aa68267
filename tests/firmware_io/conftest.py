"""Shared helpers of the firmware_io tests: the compiled C test driver and its Python twin."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from mhhtof.firmware_io.codegen import format_message
from mhhtof.firmware_io.framing import FrameDecoder, FrameStatus, decode_message

C_DIR = Path(__file__).resolve().parents[2] / "firmware_io" / "c"
CFLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion", "-Wsign-conversion", "-Wshadow", "-O2"]

sys.path.insert(0, str(Path(__file__).resolve().parent))  # golden_frames.py lives next to the tests


def _compiler() -> str | None:
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return path
    return None


@pytest.fixture(scope="session")
def c_driver(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The C reference decoder's test driver, compiled with -Wall -Wextra -Werror (skipped without cc)."""
    cc = _compiler()
    if cc is None:
        pytest.skip("no C compiler (cc/gcc/clang) on PATH: the C reference decoder tests need one")
    exe = tmp_path_factory.mktemp("cdriver") / "test_driver"
    cmd = [cc, *CFLAGS, "-o", str(exe), str(C_DIR / "mhhtof_decoder.c"), str(C_DIR / "test_driver.c")]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.fail(f"C decoder does not compile cleanly:\n{' '.join(cmd)}\n{proc.stderr}")
    return exe


def run_c(exe: Path, mode: str, data: bytes) -> list[str]:
    proc = subprocess.run([str(exe), mode], input=data, capture_output=True, timeout=120)
    assert proc.returncode == 0, proc.stderr.decode(errors="replace")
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
