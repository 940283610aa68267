"""Serial link benchmark: encode + write per frame, and host -> device -> ACK round trip over a pty.

``mhhtof bench link [--json]``. Figures (each a distribution over single operations, perf_counter_ns):

- ``encode_ns``: ``encode_message(Guidance)`` alone (struct pack, CRC-16 + CRC_EXTRA, COBS).
- ``encode_write_ns``: encode + ``os.write`` of the frame into a pseudo-terminal (drained by a reader).
- ``send_guidance_ns``: :meth:`Link.send_guidance` — what the runtime cycle pays (encode + enqueue).
- ``guidance_one_way_us``: ``send_guidance`` -> the simulated device has decoded and applied it.
- ``roundtrip_us``: CONFIG -> ACK through the link and the device simulator.

The pty has no baud limit; ``baud_115200_frame_ms`` gives the wire time the real 115200 8N1 link adds.
"""

from __future__ import annotations

import os
import threading
import time
import tty
from dataclasses import asdict, dataclass

import numpy as np

from mhhtof.firmware_io.device_sim import DeviceSim, DeviceSimConfig
from mhhtof.firmware_io.framing import encode_message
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
        return cls(round(float(np.percentile(v, 50)), 2), round(float(np.percentile(v, 99)), 2),
                   round(float(v.mean()), 2), int(v.size))


def _guidance(i: int) -> Guidance:
    return Guidance(i, i * 10, 200, i % 8, 2, int(SpeedCue.KEEP), 1, 0)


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


def bench_link(cfg: LinkBenchConfig) -> dict[str, np.ndarray]:
    """send_guidance cost, one-way GUIDANCE latency and CONFIG round trips against the simulator."""
    out: dict[str, np.ndarray] = {}
    with DeviceSim(DeviceSimConfig()) as sim, Link(LinkConfig(sim.port, queue_capacity=256)) as link:
        if not link.wait_for_state(LinkState.CONNECTED, 3.0):
            raise RuntimeError(f"link did not connect to the simulator: {link.state}")
        clock = time.perf_counter_ns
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
        for k in range(cfg.one_way_samples):
            sent_at[base + k] = clock()
            link.send_guidance(_guidance(base + k))
            time.sleep(0.001)
        link.flush(5.0)
        time.sleep(0.05)
        one_way = [e.t_ns - sent_at[e.command_counter] for e in list(sim.cue_log)
                   if e.kind == "guidance" and e.command_counter in sent_at]
        out["guidance_one_way_ns"] = np.asarray(one_way, dtype=np.int64)
        rtts = []
        for k in range(cfg.roundtrip_samples):
            r = link.send_config(Config(1 + k, 8, (0, 90, 170, 255), 1000))
            if r.ok and r.rtt_ns is not None:
                rtts.append(r.rtt_ns)
        out["roundtrip_ns"] = np.asarray(rtts, dtype=np.int64)
    return out


def run(cfg: LinkBenchConfig | None = None) -> dict:
    """All figures as a JSON-ready dict."""
    cfg = cfg or LinkBenchConfig()
    enc, ew = bench_encode(cfg.encode_samples)
    live = bench_link(cfg)
    frame_bytes = len(encode_message(_guidance(12345), 0))
    return {
        "encode_ns": asdict(Percentiles.of(enc)),
        "encode_write_ns": asdict(Percentiles.of(ew)),
        "send_guidance_ns": asdict(Percentiles.of(live["send_guidance_ns"])),
        "guidance_one_way_us": asdict(Percentiles.of(live["guidance_one_way_ns"], 1e-3)),
        "roundtrip_us": asdict(Percentiles.of(live["roundtrip_ns"], 1e-3)),
        "frame_bytes": frame_bytes,
        "baud_115200_frame_ms": round(frame_bytes * 10 / 115200 * 1e3, 3),
        "note": "pty without baud limit; one process, link and device simulator in two threads",
    }
