"""Fault injection on a received byte stream, with ground truth about which frames it damaged.

The device simulator passes every chunk it reads from the pty through :class:`FaultInjector`, which drops
and corrupts bytes (corruption XORs a random non-zero value, so a corrupted byte always differs) and cuts
the result into *spans*: the byte runs the decoder will see between ``0x00`` delimiters. A span is
*tainted* when a fault touched it, so the simulator can tell a correctly rejected corrupted frame from a
frame that slipped through the CRC, and from a clean frame rejected by a bug.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FaultConfig:
    """Faults injected into the bytes the device receives."""

    drop_prob: float = 0.0
    """Probability that a received byte is lost."""
    corrupt_prob: float = 0.0
    """Probability that a received byte is changed (XOR with a random non-zero value)."""
    delay_ms: float = 0.0
    """Extra latency before received bytes reach the decoder [ms]."""
    seed: int = 0
    """Seed of the fault generator (reproducible runs)."""

    def __post_init__(self) -> None:
        for name in ("drop_prob", "corrupt_prob"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name}: {v} is not a probability in [0, 1]")
        if not 0.0 <= self.delay_ms <= 60_000.0:
            raise ValueError(f"delay_ms: {self.delay_ms} is not in [0, 60000] ms")

    @property
    def active(self) -> bool:
        return self.drop_prob > 0.0 or self.corrupt_prob > 0.0


class FaultInjector:
    """Applies a :class:`FaultConfig` to a byte stream chunk by chunk; not thread-safe (one owner)."""

    def __init__(self, faults: FaultConfig | None = None) -> None:
        self.faults = faults or FaultConfig()
        self._rng = np.random.default_rng(self.faults.seed)
        self._span_tainted = False  # the open (unterminated) span has a fault in it
        self._pending_taint = False  # a fault at the end of the last chunk taints the next byte's span
        self._orig_frame = 0  # index of the sender's frame the next byte belongs to
        self._last_touched = -1
        self.bytes_dropped = 0
        self.bytes_corrupted = 0
        self.frames_touched = 0  # sender frames that lost a byte or had one changed

    def configure(self, faults: FaultConfig) -> None:
        self.faults = faults
        self._rng = np.random.default_rng(faults.seed)

    def spans(self, data: bytes) -> list[tuple[bytes, bool]]:
        """``data`` after the faults, cut into (bytes, tainted) pieces; each ends at a 0x00 except the last."""
        faults = self.faults
        if not faults.active and not self._span_tainted and not self._pending_taint:
            self._orig_frame += data.count(0)
            return [(data, False)]  # fast path: one untainted piece, however many frames it holds
        rng = self._rng
        arr = np.frombuffer(data, dtype=np.uint8).copy()
        n = arr.size
        orig_zero = arr == 0
        # shape (n,): index of the sender's frame each byte belongs to (its delimiter included)
        frame_idx = self._orig_frame + np.concatenate(([0], np.cumsum(orig_zero)[:-1]))
        self._orig_frame += int(orig_zero.sum())
        corrupt = rng.random(n) < faults.corrupt_prob
        drop = rng.random(n) < faults.drop_prob
        corrupt &= ~drop
        arr[corrupt] ^= rng.integers(1, 256, size=n, dtype=np.uint8)[corrupt]
        touched = np.unique(frame_idx[corrupt | drop])
        self.frames_touched += int(np.count_nonzero(touched != self._last_touched))
        if touched.size:
            self._last_touched = int(touched[-1])
        self.bytes_corrupted += int(corrupt.sum())
        self.bytes_dropped += int(drop.sum())
        keep = ~drop
        out = arr[keep]
        taint = corrupt[keep].copy()
        # a corrupted byte that became 0x00 ends a span early: the rest of that frame is tainted too;
        # a dropped byte taints the span of the next byte kept after it
        became_zero = np.flatnonzero(taint & (out == 0)) + 1
        drop_at = np.cumsum(keep)[drop]
        carry, self._pending_taint = self._pending_taint, False
        for j in np.concatenate((became_zero, drop_at)).tolist():
            if j < out.size:
                taint[j] = True
            else:
                self._pending_taint = True
        if carry:
            if out.size:
                taint[0] = True
            else:
                self._pending_taint = True
        out_b = out.tobytes()
        pieces = []
        start = 0
        for z in np.flatnonzero(out == 0).tolist() + [out.size]:
            piece = out_b[start:z + 1]
            if piece:
                tainted = self._span_tainted or bool(taint[start:z + 1].any())
                pieces.append((piece, tainted))
                self._span_tainted = False if piece.endswith(b"\x00") else tainted
            start = z + 1
        return pieces
