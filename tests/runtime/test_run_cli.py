"""The main job (``mhhtof run``, cli/run.py + cli/run_job.py) end to end against the device simulator on a
pseudo-terminal: the cues the simulator logged are the cues the loop sent, the outputs are written, and bad
inputs get one line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from mhhtof.cli.run_job import RunError, RunOptions, run_job

SUMMARY_KEYS = {"cycles", "deadline_misses", "cues_sent", "cues_received", "goal_reached", "cycle_ms_p50",
                "cycle_ms_p99", "fallbacks"}


def test_main_job_end_to_end_with_the_simulator(tmp_path, monkeypatch):
    """The default job (bundled recording, simulator), checked from the outside: every GUIDANCE the simulated
    belt decoded is, field by field, the command the loop's telemetry says it sent, and nothing is missing."""
    import mhhtof.firmware_io.device_sim as device_sim

    sims = []
    real = device_sim.DeviceSim

    class Recorded(real):                      # the production simulator; the test keeps a handle on it
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            sims.append(self)

    monkeypatch.setattr(device_sim, "DeviceSim", Recorded)
    out = tmp_path / "run"
    summary = run_job(RunOptions(out=out, live=False), echo=None)
    assert SUMMARY_KEYS <= set(summary)
    # deadline misses depend on the host's load (bench loop measures them; a test never asserts a speed): a
    # release slept through is a cycle not run, so the cycles and the skipped releases together fill the duration
    assert summary["goal_reached"] is True and summary["deadline_misses"] >= summary["skipped_releases"] >= 0
    assert summary["cues_sent"] == summary["cycles"] == summary["cues_received"]
    assert summary["cues_mismatched"] == 0 and summary["link"]["config_acked"]

    sent = {}
    for line in (out / "telemetry.jsonl").read_text().splitlines():
        row = json.loads(line)
        sent[row["command_counter"]] = (row["tactor"], row["intensity"], row["speed_cue"], row["hazard"],
                                        row["earcon"])
    assert len(sent) == summary["cycles"]
    logged = [e for e in sims[0].cue_log if e.kind == "guidance"]
    assert [e.command_counter for e in logged] == sorted(sent)
    for e in logged:
        assert (e.tactor_index, e.intensity, e.speed_cue, e.hazard, e.earcon_id) == sent[e.command_counter]
    for name in ("summary.json", "cues.csv", "trajectory.png", "cues.png"):
        assert (out / name).is_file(), name
    assert json.loads((out / "summary.json").read_text())["cues_sent"] == summary["cues_sent"]


def test_run_command_prints_one_json_summary(tmp_path):
    out = tmp_path / "cli"
    proc = subprocess.run([sys.executable, "-m", "mhhtof", "run", "--json", "--rate", "20", "--duration", "1.5",
                           "--fixed", "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert SUMMARY_KEYS <= set(summary) and summary["cycles"] + summary["skipped_releases"] == 30   # 1.5 s at 20 Hz
    assert summary["policy_note"].startswith("fixed weights") and summary["cues_mismatched"] == 0
    assert summary["torch_loaded"] is False


def test_a_model_of_the_contract_runs_and_one_of_another_profile_is_refused(tmp_path):
    from loop_helpers import tiny_policy

    model = tiny_policy(tmp_path / "ped.onnx", profile="pedestrian")
    summary = run_job(RunOptions(model=model, rate_hz=20.0, duration_s=0.5, out=tmp_path / "m", live=False,
                                 plots=False), echo=None)
    assert summary["policy"] == "onnx" and summary["cycles"] + summary["skipped_releases"] == 10
    assert summary["policy_errors"] == 0
    assert summary["cues_mismatched"] == 0
    wrong = tiny_policy(tmp_path / "veh.onnx", profile="vehicle")
    with pytest.raises(RunError, match="profile"):
        run_job(RunOptions(model=wrong, out=tmp_path / "w"), echo=None)


def test_bad_inputs_get_one_line(tmp_path):
    with pytest.raises(RunError, match="recording not found"):
        run_job(RunOptions(recording=tmp_path / "missing.npz", out=tmp_path / "o"), echo=None)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not an archive")
    with pytest.raises(RunError, match="not a recording"):
        run_job(RunOptions(recording=junk, out=tmp_path / "o"), echo=None)
    with pytest.raises(RunError, match="ONNX policy"):
        run_job(RunOptions(model=tmp_path / "missing.onnx", out=tmp_path / "o"), echo=None)
    proc = subprocess.run([sys.executable, "-m", "mhhtof", "run", "--recording", str(junk), "--out",
                           str(tmp_path / "o")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stderr.strip().count("\n") == 0 and "error:" in proc.stderr
