"""Reduced end-to-end selftest, the CLI commands and the link benchmark (runs, never timed)."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest
from typer.testing import CliRunner

from mhhtof.firmware_io.selftest import SelftestConfig, run_selftest

pytestmark = pytest.mark.timeout(120)

# Motors-off allowance for the simulator thread on a loaded 2-core CI machine: well above the default 21 ms,
# yet well below the ~0.3 s between the simulator's other wake-ups (its HEARTBEAT and DEVICE_STATUS, the host's
# HEARTBEAT), so a simulator that did not wake for the deadline would usually fail.
SLACK_MS = 100.0
ISSUE_KEYS = {"clean_sent", "clean_received", "corrupt_sent", "corrupt_rejected", "corrupt_accepted",
              "reconnect_s", "roundtrip_us_p50", "roundtrip_us_p99"}


def test_reduced_selftest_holds_every_invariant() -> None:
    r = run_selftest(SelftestConfig(frames=500, roundtrips=50, validity_ms=100, outage_s=0.2,
                                    motors_off_slack_ms=SLACK_MS))
    assert r.failures == []
    assert r.clean_sent == r.clean_received == 500 and r.clean_rejected == 0
    assert r.corrupt_sent > 20  # 1 % of ~22 bytes: about one frame in five is hit
    assert r.corrupt_accepted + r.corrupt_rejected == r.corrupt_sent and r.corrupt_accepted <= 3
    assert r.corrupt_accepted_unmatched == r.corrupt_accepted
    assert r.reconnect_s < 1.0 and r.reconnect_after_outage_s < 1.0
    assert r.clean_host_dropped == 0
    assert 99.0 <= r.motors_off_after_last_command_ms <= 100 + SLACK_MS
    assert 0 < r.roundtrip_us_p50 <= r.roundtrip_us_p99
    assert ISSUE_KEYS <= set(r.to_dict())


def _cli():
    from mhhtof import cli

    cli._register()
    return cli.app


def test_cli_link_selftest_json() -> None:
    res = CliRunner().invoke(_cli(), ["link", "selftest", "--json", "--frames", "200", "--roundtrips", "20",
                                          "--motors-off-slack-ms", str(SLACK_MS)])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert ISSUE_KEYS <= set(out) and out["passed"] is True


def test_cli_bench_link_runs() -> None:
    res = CliRunner().invoke(_cli(), ["bench", "link", "--json", "--samples", "200", "--roundtrips", "20"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    for key in ("encode_ns", "encode_write_ns", "send_guidance_ns", "roundtrip_us"):
        assert out[key]["n"] > 0 and out[key]["p50"] <= out[key]["p99"]


@pytest.mark.parametrize("sigint_ignored", [False, True], ids=["default", "sigint-ignored"])
def test_cli_device_sim_prints_its_port_logs_cues_and_stops_on_interrupt(tmp_path, sigint_ignored) -> None:
    # sigint-ignored: started the way pytest-xdist's workers and a shell's background jobs start children, with
    # SIGINT ignored (inherited across exec); Ctrl-C must stop it all the same
    import signal

    log = tmp_path / "cues.jsonl"
    ignore = (lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if sigint_ignored else None
    proc = subprocess.Popen([sys.executable, "-c", "from mhhtof.cli import main; main()", "device-sim", "--quiet",
                             "--log", str(log)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=ignore)
    try:
        port = proc.stdout.readline().strip()
        assert port.endswith("/tty")
        from mhhtof.firmware_io.link import Link, LinkConfig, LinkState
        from mhhtof.firmware_io.messages_generated import Guidance

        with Link(LinkConfig(port)) as link:
            assert link.wait_for_state(LinkState.CONNECTED, 5.0)
            link.send_guidance(Guidance(77, 0, 100, 2, 1, 0, 0, 0))
            link.flush(2.0)
            time.sleep(0.5)  # the CLI writes its log every 0.2 s; the motors go off after 100 ms
    finally:
        proc.send_signal(2)  # Ctrl-C
        proc.wait(timeout=10)
    assert proc.returncode == 0
    cues = [json.loads(line) for line in log.read_text().splitlines()]
    assert [c["kind"] for c in cues] == ["guidance", "motors_off"] and cues[0]["command_counter"] == 77
    assert cues[1]["reason"] == "validity"


def test_cli_slip_rate_json() -> None:
    res = CliRunner().invoke(_cli(), ["link", "slip-rate", "--frames", "2000", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["frames"] == out["crc_checked"] == 2000 and out["accepted"] <= 3


def test_firmware_io_imports_nothing_else_of_mhhtof() -> None:
    code = ("import sys, mhhtof.firmware_io.link, mhhtof.firmware_io.device_sim, mhhtof.firmware_io.selftest, "
            "mhhtof.firmware_io.codegen\n"
            "bad = sorted(m for m in sys.modules if m.startswith('mhhtof.') and not m.startswith('mhhtof.firmware_io')"
            " or m.split('.')[0] in ('torch', 'stable_baselines3', 'gymnasium', 'commonroad', 'numba'))\n"
            "print(bad)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[]"
