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
        self._last_byte_zero = True  # the last byte received was 0x00 (start of stream: as after a delimiter)
        self._last_kept_zero = True  # ... the last byte passed on
        self._pending_zero_drop: int | None = None  # frame of a 0x00 dropped at a chunk's end, fate undecided
        self._counted: set[int] = set()  # recent frames already counted in frames_touched
        self.bytes_dropped = 0
        self.bytes_corrupted = 0
        self.frames_touched = 0  # sender frames damaged (a byte changed or lost; an idle 0x00 lost next to
        # another one damages nothing)

    def configure(self, faults: FaultConfig) -> None:
        self.faults = faults
        self._rng = np.random.default_rng(faults.seed)

    def spans(self, data: bytes) -> list[tuple[bytes, bool]]:
        """``data`` after the faults, cut into (bytes, tainted) pieces; each ends at a 0x00 except the last."""
        faults = self.faults
        if not data:
            return []
        arr = np.frombuffer(data, dtype=np.uint8).copy()
        # a frame ends at a 0x00 that follows a non-zero byte; a 0x00 after a 0x00 is idle fill (the link
        # leads every frame with one) and belongs to the frame after it: damaging it damages that frame
        zero = arr == 0
        ends = zero & ~np.concatenate(([self._last_byte_zero], zero[:-1]))
        self._last_byte_zero = bool(zero[-1])
        if (not faults.active and not self._span_tainted and not self._pending_taint
                and self._pending_zero_drop is None):
            self._orig_frame += int(ends.sum())
            self._last_kept_zero = self._last_byte_zero
            return [(data, False)]  # fast path: one untainted piece, however many frames it holds
        rng = self._rng
        n = arr.size
        # shape (n,): index of the sender's frame each byte belongs to (its delimiters included)
        frame_idx = self._orig_frame + np.concatenate(([0], np.cumsum(ends)[:-1]))
        self._orig_frame += int(ends.sum())
        corrupt = rng.random(n) < faults.corrupt_prob
        drop = rng.random(n) < faults.drop_prob
        corrupt &= ~drop
        arr[corrupt] ^= rng.integers(1, 256, size=n, dtype=np.uint8)[corrupt]
        keep = ~drop
        out = arr[keep]
        taint = corrupt[keep].copy()
        out_zero = out == 0
        drop_at = np.cumsum(keep)[drop]  # shape (drops,): index in ``out`` of the next byte kept after each
        # A dropped 0x00 next to a kept 0x00 changes no span (the idle delimiter stands in for it): harmless.
        # One at the chunk's end waits for the next kept byte to decide.
        dropped_zero = arr[drop] == 0
        if out.size:
            prev_zero = np.where(drop_at > 0, out_zero[np.maximum(drop_at - 1, 0)], self._last_kept_zero)
            next_known = drop_at < out.size
            next_zero = next_known & out_zero[np.minimum(drop_at, out.size - 1)]
        else:
            prev_zero = np.full(drop_at.size, self._last_kept_zero)
            next_known = next_zero = np.zeros(drop_at.size, dtype=bool)
        harmless = dropped_zero & (prev_zero | next_zero)
        deferred = dropped_zero & ~harmless & ~next_known
        harmful = ~harmless & ~deferred
        damaged = [frame_idx[corrupt], frame_idx[drop][harmful]]
        pending, self._pending_zero_drop = self._pending_zero_drop, None
        if pending is not None:
            if not out.size:
                self._pending_zero_drop = pending
            elif not out_zero[0]:
                damaged.append(np.array([pending]))
                taint[0] = True
        if deferred.any() and self._pending_zero_drop is None:
            self._pending_zero_drop = int(frame_idx[drop][deferred][0])
        # count each damaged frame once (a frame can be damaged across chunks, its delimiter decided late)
        fresh = set(np.concatenate(damaged).tolist()) - self._counted
        self.frames_touched += len(fresh)
        self._counted |= fresh
        if len(self._counted) > 256:
            low = min(self._orig_frame, self._pending_zero_drop or self._orig_frame) - 4
            self._counted = {i for i in self._counted if i >= low}
        self.bytes_corrupted += int(corrupt.sum())
        self.bytes_dropped += int(drop.sum())
        if out.size:
            self._last_kept_zero = bool(out_zero[-1])
        # a corrupted byte that became 0x00 ends a span early: the rest of that frame is tainted too;
        # a harmful dropped byte taints the span of the next byte kept after it
        became_zero = np.flatnonzero(taint & out_zero) + 1
        carry, self._pending_taint = self._pending_taint, False
        for j in np.concatenate((became_zero, drop_at[harmful])).tolist():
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
