"""Serial link benchmark: encode + write per frame, and host -> device -> ACK round trip over a pty.

``mhhtof bench link [--json]``. Figures (each a distribution over single operations, perf_counter_ns):

- ``encode_ns``: ``encode_message(Guidance)`` alone (struct pack, CRC-16 + CRC_EXTRA, COBS).
- ``encode_write_ns``: encode + ``os.write`` of the frame into a pseudo-terminal (drained by a reader).
- ``send_guidance_ns``: :meth:`Link.send_guidance` — what the runtime cycle pays (encode + enqueue) —
  called back to back (the I/O thread busy, so the tail shows GIL hand-offs); ``send_guidance_paced_ns``
  the same one call per millisecond, closer to a 10 Hz cycle.
- ``same_process_guidance_one_way_us``: ``send_guidance`` -> the simulated device (a thread of this
  process, so its cue log is readable) has decoded and applied it.
- ``roundtrip_us``: ``send_config()`` call -> ACK result back in the caller, through the link and the
  device simulator; ``roundtrip_io_us`` the same from the I/O thread's point of view (no caller hand-off).

The host-side figures run against ``mhhtof device-sim`` in a separate process (as a real belt would be: it
does not share our GIL); ``same_process_*`` repeat them against a simulator thread. The pty has no baud
limit; ``baud_115200_frame_ms`` gives the wire time the real 115200 8N1 link adds.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
import tty
from dataclasses import asdict, dataclass

import numpy as np

from mhhtof.firmware_io.device_sim import DeviceSim, DeviceSimConfig
from mhhtof.firmware_io.framing import encode_for_wire, encode_message
from mhhtof.firmware_io.link import Link, LinkConfig, LinkState
from mhhtof.firmware_io.messages_generated import Config, Guidance, SpeedCue


@dataclass(frozen=True)
class LinkBenchConfig:
    """Sample counts of the link benchmark."""

    encode_samples: int = 20_000
    """Single encodes / encode+writes timed."""
    roundtrip_samples: int = 1000
    """CONFIG -> ACK round trips timed."""
    one_way_samples: int = 500
    """GUIDANCE host -> device latencies timed (paced 1 ms apart)."""

    def __post_init__(self) -> None:
        for name in ("encode_samples", "roundtrip_samples", "one_way_samples"):
            if getattr(self, name) < 10:
                raise ValueError(f"{name}: must be >= 10")


@dataclass(frozen=True)
class Percentiles:
    p50: float
    p99: float
    mean: float
    n: int

    @classmethod
    def of(cls, values: np.ndarray, scale: float = 1.0) -> Percentiles:
        v = np.asarray(values, dtype=np.float64) * scale
        if v.size == 0:
            return cls(float("nan"), float("nan"), float("nan"), 0)
        return cls(round(float(np.percentile(v, 50)), 2), round(float(np.percentile(v, 99)), 2),
                   round(float(v.mean()), 2), int(v.size))


def _guidance(i: int) -> Guidance:
    return Guidance(i, i * 10, 200, i % 8, 2, int(SpeedCue.KEEP), 1, 0)


def bench_encode_paced(n: int) -> np.ndarray:
    """encode_message alone, one call per millisecond: the baseline for ``send_guidance_paced_ns`` (after a
    sleep the caches and the core are cold; on a busy machine that alone costs tens of µs)."""
    out = np.empty(n, dtype=np.int64)
    clock = time.perf_counter_ns
    for i in range(n):
        msg = _guidance(i)
        t = clock()
        encode_message(msg, i & 0xFF)
        out[i] = clock() - t
        time.sleep(0.001)
    return out


def bench_encode(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(encode_ns, encode_write_ns), each shape (n,)."""
    msgs = [_guidance(i) for i in range(n)]
    enc = np.empty(n, dtype=np.int64)
    clock = time.perf_counter_ns
    for i, m in enumerate(msgs):
        t = clock()
        encode_message(m, i & 0xFF)
        enc[i] = clock() - t
    master, slave = os.openpty()
    tty.setraw(slave)
    stop = threading.Event()

    def drain() -> None:
        while not stop.is_set():
            try:
                os.read(master, 65536)
            except OSError:
                return

    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    ew = np.empty(n, dtype=np.int64)
    try:
        for i, m in enumerate(msgs):
            t = clock()
            os.write(slave, encode_message(m, i & 0xFF))
            ew[i] = clock() - t
    finally:
        stop.set()
        os.close(slave)  # wakes the reader with EIO
        reader.join(timeout=2.0)
        os.close(master)
    return enc, ew


def _measure(port: str, cfg: LinkBenchConfig, sim: DeviceSim | None = None) -> dict[str, np.ndarray]:
    """send_guidance cost (back to back and paced), CONFIG round trips, and, with an in-process ``sim``
    whose cue log we can read, the one-way GUIDANCE latency."""
    out: dict[str, np.ndarray] = {}
    clock = time.perf_counter_ns
    with Link(LinkConfig(port, queue_capacity=256)) as link:
        if not link.wait_for_state(LinkState.CONNECTED, 5.0):
            raise RuntimeError(f"link did not connect to the simulator at {port}: {link.state}")
        send = np.empty(cfg.encode_samples, dtype=np.int64)
        for i in range(cfg.encode_samples):
            while link.queue_depth >= 128:
                time.sleep(0.0002)
            t = clock()
            link.send_guidance(_guidance(i))
            send[i] = clock() - t
        link.flush(10.0)
        out["send_guidance_ns"] = send
        time.sleep(0.05)
        base = 10_000_000
        sent_at = {}
        paced = np.empty(cfg.one_way_samples, dtype=np.int64)
        for k in range(cfg.one_way_samples):
            msg = _guidance(base + k)
            t = sent_at[base + k] = clock()
            link.send_guidance(msg)
            paced[k] = clock() - t
            time.sleep(0.001)
        out["send_guidance_paced_ns"] = paced
        link.flush(5.0)
        time.sleep(0.05)
        if sim is not None:
            one_way = [e.t_ns - sent_at[e.command_counter] for e in list(sim.cue_log)
                       if e.kind == "guidance" and e.command_counter in sent_at]
            out["guidance_one_way_ns"] = np.asarray(one_way, dtype=np.int64)
        rtts, io_rtts = [], []
        for k in range(cfg.roundtrip_samples):
            t = clock()
            r = link.send_config(Config(1 + k % 60000, 8, (0, 90, 170, 255), 1000))
            if r.ok and r.rtt_ns is not None:
                rtts.append(clock() - t)
                io_rtts.append(r.rtt_ns)
        out["roundtrip_ns"] = np.asarray(rtts, dtype=np.int64)
        out["roundtrip_io_ns"] = np.asarray(io_rtts, dtype=np.int64)
    return out


def bench_link_separate_process(cfg: LinkBenchConfig) -> dict[str, np.ndarray]:
    """Against ``mhhtof device-sim`` in its own process: the host's costs without the simulator's GIL."""
    proc = subprocess.Popen([sys.executable, "-c", "from mhhtof.cli import main; main()", "device-sim", "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        port = proc.stdout.readline().strip() if proc.stdout else ""
        if not port:
            raise RuntimeError("mhhtof device-sim did not print its port")
        return _measure(port, cfg)
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def bench_link_same_process(cfg: LinkBenchConfig) -> dict[str, np.ndarray]:
    """Against an in-process simulator thread (its cue log gives the one-way latency)."""
    with DeviceSim(DeviceSimConfig()) as sim:
        return _measure(sim.port, cfg, sim)


def run(cfg: LinkBenchConfig | None = None) -> dict:
    """All figures as a JSON-ready dict."""
    cfg = cfg or LinkBenchConfig()
    enc, ew = bench_encode(cfg.encode_samples)
    enc_paced = bench_encode_paced(cfg.one_way_samples)
    ext = bench_link_separate_process(cfg)
    same = bench_link_same_process(cfg)
    frame_bytes = len(encode_for_wire(_guidance(12345), 0))  # on the wire: the idle 0x00 + the frame

    def pct(values: np.ndarray, scale: float = 1.0) -> dict:
        return asdict(Percentiles.of(values, scale))

    return {
        "encode_ns": pct(enc),
        "encode_write_ns": pct(ew),
        "send_guidance_ns": pct(ext["send_guidance_ns"]),
        "send_guidance_paced_ns": pct(ext["send_guidance_paced_ns"]),
        "encode_paced_ns": pct(enc_paced),
        "roundtrip_us": pct(ext["roundtrip_ns"], 1e-3),
        "roundtrip_io_us": pct(ext["roundtrip_io_ns"], 1e-3),
        "same_process_send_guidance_paced_ns": pct(same["send_guidance_paced_ns"]),
        "same_process_roundtrip_us": pct(same["roundtrip_ns"], 1e-3),
        "same_process_guidance_one_way_us": pct(same["guidance_one_way_ns"], 1e-3),
        "frame_bytes": frame_bytes,
        "baud_115200_frame_ms": round(frame_bytes * 10 / 115200 * 1e3, 3),
        "note": ("pty without baud limit; device simulator in a separate process unless 'same_process' "
                 "(then a thread of this process, sharing the GIL)"),
    }
