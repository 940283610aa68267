"""examples/01_plan_once.py runs (STYLE: numbered, runnable examples, smoke-tested)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "01_plan_once.py"


def test_example_01_plan_once_runs():
    out = subprocess.run([sys.executable, str(EXAMPLE)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("status OK")


def test_example_02_replay_recording_runs():
    example = EXAMPLE.parent / "02_replay_recording.py"
    out = subprocess.run([sys.executable, str(example)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert len(lines) == 6 and lines[0].startswith("step  0") and all(" OK" in line for line in lines)


def test_example_03_perception_loop_runs():
    example = EXAMPLE.parent / "03_perception_loop.py"
    out = subprocess.run([sys.executable, str(example)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0].startswith("cycles 40  deadline misses") and lines[1].startswith("last cue: tactor")
