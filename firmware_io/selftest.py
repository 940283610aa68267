"""End-to-end link selftest over a real pseudo-terminal against the device simulator.

``mhhtof link selftest`` runs :func:`run_selftest`: (1) CONFIG -> ACK round trips, (2) N GUIDANCE frames on
a clean link, (3) N frames with a fraction of the received bytes corrupted, (4) a disconnect and reconnect
mid-stream, (5) the host goes silent and the device must switch its motors off within one validity
period. The result holds the keys of the issue (``clean_sent`` ... ``roundtrip_us_p99``) and more.

The link and the simulator run as two threads of one process (the pty between them is real); round-trip
times therefore include Python thread hand-offs on both ends, as a host talking to a real belt would.
"""

from __future__ import annotations

import threading
import time
from dataclasses import asdict, dataclass

import numpy as np

from mhhtof.firmware_io.device_sim import DeviceSim, DeviceSimConfig, FaultConfig
from mhhtof.firmware_io.framing import encode_for_wire
from mhhtof.firmware_io.link import Link, LinkConfig, LinkState
from mhhtof.firmware_io.messages_generated import Config, Guidance, SpeedCue

BAUD = 115200
BITS_PER_BYTE = 10  # 8N1: start + 8 data + stop
MOTORS_OFF_SLACK_MS = 21.0  # default scheduling allowance, see SelftestResult.failures


@dataclass(frozen=True)
class SelftestConfig:
    """Sizes and fault levels of the selftest."""

    frames: int = 10_000
    """GUIDANCE frames per phase (clean, corrupted)."""
    corrupt_prob: float = 0.01
    """Fraction of received bytes corrupted in the corrupted phase."""
    roundtrips: int = 1000
    """CONFIG -> ACK round trips timed."""
    validity_ms: int = 200
    """Validity of the GUIDANCE frames [ms]."""
    seed: int = 1
    """Seed of the fault injector."""
    queue_capacity: int = 256
    """Host queue; the sender paces itself below it so the clean phase never drops."""
    settle_s: float = 0.3
    """Wait for the device to drain its input after each phase [s]."""
    outage_s: float = 0.5
    """How long the port stays away in the second disconnect [s]."""
    motors_off_slack_ms: float = MOTORS_OFF_SLACK_MS
    """Scheduling allowance of the simulator thread beyond the validity before "motors off" fails [ms]:
    1 ms of watchdog resolution + 20 ms for the GIL and the CPU; raise it on a heavily loaded machine."""

    def __post_init__(self) -> None:
        if self.frames < 1:
            raise ValueError("frames: must be >= 1")
        if not 0.0 <= self.corrupt_prob <= 1.0:
            raise ValueError("corrupt_prob: must be in [0, 1]")
        if self.roundtrips < 1:
            raise ValueError("roundtrips: must be >= 1")
        if not 1 <= self.validity_ms <= 10_000:
            raise ValueError("validity_ms: must be in 1..10000")
        if not 0.0 <= self.outage_s <= 10.0:
            raise ValueError("outage_s: must be in [0, 10] s")
        if self.queue_capacity < 8:
            raise ValueError("queue_capacity: must be >= 8")
        if not 0.0 <= self.motors_off_slack_ms <= 1000.0:
            raise ValueError("motors_off_slack_ms: must be in [0, 1000] ms")


@dataclass(frozen=True)
class SelftestResult:
    clean_sent: int
    clean_received: int
    corrupt_sent: int  # frames with at least one byte corrupted on the way
    corrupt_rejected: int
    corrupt_accepted: int  # corrupted frames that passed COBS, length and CRC checks (slip-through)
    reconnect_s: float  # port vanished (and back at once) -> first GUIDANCE accepted on the new port
    roundtrip_us_p50: float  # send_config() call -> ACK result returned to the caller
    roundtrip_us_p99: float
    # more detail
    corrupt_accepted_unmatched: int  # accepted GUIDANCE payloads the host never sent (independent check)
    corrupt_collateral_lost: int  # untouched frames lost with a corrupted neighbour (merged by a lost 0x00)
    corrupt_bytes: int
    clean_rejected: int
    clean_elapsed_s: float
    clean_frames_per_s: float
    clean_host_dropped: int  # GUIDANCE dropped by the host queue during the clean phase (must be 0)
    outage_host_dropped: int  # ... while the port was gone (the queue keeps the newest; by design)
    outage_host_expired: int  # queued GUIDANCE gone stale while the port was gone (discarded, never sent)
    reconnect_after_outage_s: float  # port back after an outage -> first GUIDANCE accepted
    outage_s: float
    roundtrip_io_us_p50: float  # CONFIG queued by the I/O thread -> ACK decoded by it (no caller hand-off)
    roundtrip_io_us_p99: float
    motors_off_after_last_command_ms: float  # device: last GUIDANCE accepted -> motors off
    motors_off_after_host_silent_ms: float  # host: last GUIDANCE written -> motors off
    validity_ms: int
    motors_off_slack_ms: float  # allowance beyond validity_ms before the motors-off check fails
    frame_bytes: int  # bytes on the wire per GUIDANCE (the leading idle 0x00 included)
    baud_115200_frame_ms: float
    baud_115200_max_frames_per_s: float
    baud_115200_clean_phase_s: float  # the clean phase's frames on a real 115200 8N1 wire
    roundtrips: int

    @property
    def failures(self) -> list[str]:
        """The invariants of the issue that this run broke (empty: passed)."""
        out = []
        if self.clean_received != self.clean_sent or self.clean_rejected or self.clean_host_dropped:
            out.append(f"clean link lost frames: sent {self.clean_sent}, received {self.clean_received}")
        # CRC-16 odds: 1/65536 per corrupted frame; allow 5 expected values + 3 before calling it broken
        if self.corrupt_accepted > 3 + 5 * self.corrupt_sent / 65536:
            out.append(f"{self.corrupt_accepted} corrupted frames accepted of {self.corrupt_sent}")
        if self.corrupt_rejected + self.corrupt_accepted != self.corrupt_sent:
            out.append("corrupted frames unaccounted for")
        if not self.reconnect_s < 1.0:
            out.append(f"reconnect took {self.reconnect_s:.3f} s (limit 1 s)")
        if not self.reconnect_after_outage_s < 1.0:
            out.append(f"reconnect after the port came back took {self.reconnect_after_outage_s:.3f} s (limit 1 s)")
        # the watchdog counts whole ms; the simulator is a Python thread on a shared machine, which may wait
        # for the GIL (5 ms switch interval) or the CPU: allow 1 ms + 20 ms of scheduling by default (the C
        # watchdog on a microcontroller fires at its 1 ms tick)
        if not self.motors_off_after_last_command_ms <= self.validity_ms + self.motors_off_slack_ms:
            out.append(f"motors off {self.motors_off_after_last_command_ms:.1f} ms after the last command "
                       f"(validity {self.validity_ms} ms)")
        return out

    def to_dict(self) -> dict[str, float | int]:
        return asdict(self)


def _guidance(i: int, validity_ms: int) -> Guidance:
    return Guidance(i & 0xFFFFFFFF, (i * 10) & 0xFFFFFFFF, validity_ms, i % 8, 1 + i % 3,
                    int(SpeedCue.KEEP), i % 4, 0)


def _send_paced(link: Link, start: int, count: int, validity_ms: int, high_water: int) -> None:
    # The pty has no baud limit; pacing on the queue depth keeps the host from dropping (GUIDANCE drops
    # are the link working as designed under overload, but this phase measures loss on the wire).
    for i in range(start, start + count):
        while link.queue_depth >= high_water:
            time.sleep(0.0002)
        link.send_guidance(_guidance(i, validity_ms))


def _wait_until(predicate, timeout_s: float) -> bool:
    end = time.perf_counter() + timeout_s
    while time.perf_counter() < end:
        if predicate():
            return True
        time.sleep(0.002)
    return predicate()


def run_selftest(config: SelftestConfig | None = None) -> SelftestResult:
    cfg = config or SelftestConfig()
    n = cfg.frames
    high_water = cfg.queue_capacity // 2
    sim = DeviceSim(DeviceSimConfig(record_frames=True))
    sim.start()
    link = Link(LinkConfig(sim.port, queue_capacity=cfg.queue_capacity))  # default back-off
    try:
        link.start()
        if not link.wait_for_state(LinkState.CONNECTED, 3.0):
            raise RuntimeError(f"link did not connect to the simulator at {sim.port}: {link.state}")

        # (1) round trips CONFIG -> ACK
        rtts, io_rtts = [], []
        for k in range(cfg.roundtrips):
            t = time.perf_counter_ns()
            r = link.send_config(Config(1 + k % 60000, 8, (0, 90, 170, 255), 1000))
            if r.ok and r.rtt_ns is not None:
                rtts.append(time.perf_counter_ns() - t)
                io_rtts.append(r.rtt_ns)
        rtt_us = np.asarray(rtts, dtype=np.float64) / 1e3 if rtts else np.full(1, np.nan)
        io_rtt_us = np.asarray(io_rtts, dtype=np.float64) / 1e3 if io_rtts else np.full(1, np.nan)

        # (2) clean
        s0, h0 = sim.stats(), link.counters
        t0 = time.perf_counter_ns()
        _send_paced(link, 0, n, cfg.validity_ms, high_water)
        link.flush(10.0)
        _wait_until(lambda: sim.stats().guidance_received - s0.guidance_received >= n, 5.0)
        clean_elapsed = (time.perf_counter_ns() - t0) / 1e9
        time.sleep(cfg.settle_s / 3)
        s1, h1 = sim.stats(), link.counters
        clean_sent = h1.guidance_sent - h0.guidance_sent
        clean_received = s1.guidance_received - s0.guidance_received

        # (3) corrupted: the simulator corrupts received bytes and keeps the ground truth
        frames_before = len(sim.frames)
        sim.set_faults(FaultConfig(corrupt_prob=cfg.corrupt_prob, seed=cfg.seed))
        _send_paced(link, n, n, cfg.validity_ms, high_water)
        link.flush(10.0)
        time.sleep(cfg.settle_s)
        sim.set_faults(FaultConfig())
        # one clean frame flushes a span left open by a corrupted delimiter
        link.send_guidance(_guidance(2 * n, cfg.validity_ms))
        link.flush(2.0)
        time.sleep(cfg.settle_s / 3)
        s2 = sim.stats()
        sent_payloads = {_guidance(i, cfg.validity_ms).pack() for i in range(n, 2 * n + 1)}
        accepted = [f for f in sim.frames[frames_before:] if f.msg_id == Guidance.MSG_ID]
        unmatched = sum(1 for f in accepted if f.payload not in sent_payloads)
        touched = s2.frames_touched - s1.frames_touched
        slipped = s2.tainted_accepted - s1.tainted_accepted
        good_received = len(accepted) - unmatched
        collateral = max(0, (n + 1 - touched) - good_received)

        # (4) disconnect mid-stream: the port vanishes and is back at once, then a 0.5 s outage
        stop_sender = threading.Event()

        def sender() -> None:
            i = 3 * n
            while not stop_sender.is_set():
                link.send_guidance(_guidance(i, cfg.validity_ms))
                i += 1
                time.sleep(0.0005)

        thread = threading.Thread(target=sender, daemon=True)
        thread.start()
        reconnect = []
        try:
            for k, down_s in enumerate((0.0, cfg.outage_s)):
                time.sleep(0.1)
                sim.disconnect(down_s)
                _wait_until(lambda k=k: sim.stats().disconnects > k and sim.last_reopen_ns > sim.last_disconnect_ns,
                            down_s + 3.0)
                t_cut, t_back = sim.last_disconnect_ns, sim.last_reopen_ns

                def first_after(t_back: int = t_back) -> int | None:
                    first = None
                    for e in reversed(list(sim.cue_log)):  # newest first; stop at the reopen
                        if e.t_ns < t_back:
                            break
                        if e.kind == "guidance":
                            first = e.t_ns
                    return first

                ok = _wait_until(lambda: first_after() is not None, 5.0)
                t_dev = first_after() if ok else None
                link.wait_for_state(LinkState.CONNECTED, 5.0)
                reconnect.append((float("inf") if t_dev is None else (t_dev - t_cut) / 1e9,
                                  float("inf") if t_dev is None else (t_dev - t_back) / 1e9))
        finally:
            stop_sender.set()
            thread.join()
        reconnect_s = reconnect[0][0]
        reconnect_after_outage_s = reconnect[1][1]

        # (5) host silent: one last command, then nothing; the device must cut the motors
        link.flush(2.0)
        time.sleep(0.05)
        link.send_guidance(_guidance(4 * n, cfg.validity_ms))
        link.flush(2.0)
        t_host_last = time.perf_counter_ns()
        _wait_until(lambda: not sim.motors_on, cfg.validity_ms / 1e3 + 2.0)
        log = list(sim.cue_log)
        last_cmd = [e.t_ns for e in log if e.kind == "guidance" and e.command_counter == 4 * n]
        offs = [e.t_ns for e in log if e.kind == "motors_off" and last_cmd and e.t_ns >= last_cmd[-1]]
        off_after_cmd = (offs[0] - last_cmd[-1]) / 1e6 if offs else float("inf")
        off_after_host = (offs[0] - t_host_last) / 1e6 if offs else float("inf")
        h_end = link.counters
    finally:
        link.close()
        sim.stop()

    frame_bytes = len(encode_for_wire(_guidance(12345, cfg.validity_ms), 0))  # idle 0x00 + frame
    frame_ms = frame_bytes * BITS_PER_BYTE / BAUD * 1e3
    return SelftestResult(
        clean_sent=clean_sent, clean_received=clean_received, corrupt_sent=touched,
        corrupt_rejected=touched - slipped, corrupt_accepted=slipped, reconnect_s=round(reconnect_s, 6),
        roundtrip_us_p50=round(float(np.percentile(rtt_us, 50)), 1),
        roundtrip_us_p99=round(float(np.percentile(rtt_us, 99)), 1),
        corrupt_accepted_unmatched=unmatched, corrupt_collateral_lost=collateral,
        corrupt_bytes=s2.bytes_corrupted - s1.bytes_corrupted, clean_rejected=s1.clean_rejected - s0.clean_rejected,
        clean_elapsed_s=round(clean_elapsed, 4), clean_frames_per_s=round(n / clean_elapsed, 1),
        clean_host_dropped=h1.guidance_dropped - h0.guidance_dropped,
        outage_host_dropped=h_end.guidance_dropped - h1.guidance_dropped,
        outage_host_expired=h_end.guidance_expired - h1.guidance_expired,
        reconnect_after_outage_s=round(reconnect_after_outage_s, 6), outage_s=cfg.outage_s,
        roundtrip_io_us_p50=round(float(np.percentile(io_rtt_us, 50)), 1),
        roundtrip_io_us_p99=round(float(np.percentile(io_rtt_us, 99)), 1),
        motors_off_after_last_command_ms=round(off_after_cmd, 3),
        motors_off_after_host_silent_ms=round(off_after_host, 3), validity_ms=cfg.validity_ms,
        motors_off_slack_ms=cfg.motors_off_slack_ms,
        frame_bytes=frame_bytes, baud_115200_frame_ms=round(frame_ms, 3),
        baud_115200_max_frames_per_s=round(1e3 / frame_ms, 1),
        baud_115200_clean_phase_s=round(n * frame_ms / 1e3, 2), roundtrips=len(rtts))
