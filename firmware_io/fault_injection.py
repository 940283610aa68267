"""Fault injection on a received byte stream, with ground truth about which frames it damaged.

The device simulator passes every chunk it reads from the pty through :class:`FaultInjector`, which drops
and corrupts bytes (corruption XORs a random non-zero value, so a corrupted byte always differs) and cuts
the result into *spans*: the byte runs the decoder will see between ``0x00`` delimiters. A span is
*tainted* when the faults damaged the frame it ends with, so the simulator can tell a correctly rejected
corrupted frame from a frame that slipped through the CRC, and from a clean frame rejected by a bug.

The taint is judged on what the decoder sees, not on where a fault happened: a span is clean exactly when
its bytes before the ``0x00`` are, byte for byte, the run of the sent stream (between two ``0x00``: one
frame) that its last byte came from. Faults that leave that frame intact do not taint it: a lost delimiter
whose place is taken by an idle ``0x00``, or by the next frame's first byte corrupted into ``0x00`` (that
fault damages the next frame and taints its span), or a lost byte whose place an idle ``0x00`` corrupted
into the same value takes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_SENT_WINDOW = 1024  # sent bytes kept before each chunk, to compare damaged spans with what was sent
_SPAN_MAX = 256  # longer spans are not compared (frames are at most 64 bytes)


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
        self._received = 0  # bytes received so far (index of the next one in the sent stream)
        # the open (unterminated) span: its bytes before the next 0x00 passed on
        self._open_len = 0  # how many (0: none, the next byte starts a span)
        self._open_clean = True  # all unchanged, none lost between them, the first one starts a sent run
        self._open_last = -1  # index in the sent stream of the last of them
        self._open_end_zero: bool | None = None  # the sent byte after that one is 0x00 (None: not received yet)
        self._open_bytes = bytearray()  # them (the first _SPAN_MAX)
        self._sent = bytearray()  # the last bytes received, before the faults ...
        self._sent_off = 0  # ... from this index in the sent stream on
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
        g0 = self._received  # index of data[0] in the sent stream
        self._received += arr.size
        if len(self._sent) > _SENT_WINDOW:
            self._sent_off += len(self._sent) - _SENT_WINDOW
            del self._sent[:-_SENT_WINDOW]
        self._sent += data
        prev_byte_zero = self._last_byte_zero  # the sent byte before data[0]
        if self._open_len and self._open_end_zero is None:  # the open span's last byte ended the last chunk
            self._open_end_zero = bool(arr[0] == 0)
        # a frame ends at a 0x00 that follows a non-zero byte; a 0x00 after a 0x00 is idle fill (the link
        # leads every frame with one) and belongs to the frame after it: damaging it damages that frame
        zero = arr == 0
        ends = zero & ~np.concatenate(([self._last_byte_zero], zero[:-1]))
        self._last_byte_zero = bool(zero[-1])
        n = arr.size
        if (not faults.active and self._pending_zero_drop is None
                and (self._open_clean and self._open_last == g0 - 1 if self._open_len else prev_byte_zero)):
            # fast path (nothing open, or an open span intact so far that goes on with data[0])
            self._orig_frame += int(ends.sum())
            self._last_kept_zero = self._last_byte_zero
            if self._last_byte_zero:
                self._open_len = 0
                self._open_bytes.clear()
            else:  # data ends in an open span, intact so far
                zs = np.flatnonzero(zero)
                if zs.size:
                    self._open_len = n - 1 - int(zs[-1])
                    self._open_bytes[:] = data[int(zs[-1]) + 1:int(zs[-1]) + 1 + _SPAN_MAX]
                else:
                    self._open_len += n
                    self._open_bytes += data[:max(0, _SPAN_MAX - len(self._open_bytes))]
                self._open_clean = True
                self._open_last, self._open_end_zero = g0 + n - 1, None
            return [(data, False)]  # one untainted piece, however many frames it holds
        rng = self._rng
        # shape (n,): index of the sender's frame each byte belongs to (its delimiters included)
        frame_idx = self._orig_frame + np.concatenate(([0], np.cumsum(ends)[:-1]))
        self._orig_frame += int(ends.sum())
        corrupt = rng.random(n) < faults.corrupt_prob
        drop = rng.random(n) < faults.drop_prob
        corrupt &= ~drop
        arr[corrupt] ^= rng.integers(1, 256, size=n, dtype=np.uint8)[corrupt]
        keep = ~drop
        out = arr[keep]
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
        return self._cut(out, np.flatnonzero(keep), corrupt[keep], zero, prev_byte_zero, g0)

    def _cut(self, out: np.ndarray, src: np.ndarray, changed: np.ndarray, sent_zero: np.ndarray,
             prev_sent_zero: bool, g0: int) -> list[tuple[bytes, bool]]:
        """Cut the bytes passed on into pieces and judge each span the decoder will see.

        ``out``, ``src``, ``changed``: shape (k,): the bytes passed on, their index in the chunk, whether
        corrupted; ``sent_zero``: shape (n,): which bytes of the chunk were sent as 0x00; ``prev_sent_zero``:
        the sent byte before the chunk was; ``g0``: index of the chunk's first byte in the sent stream.
        """
        n = sent_zero.size
        out_b = out.tobytes()
        pieces = []
        start = 0
        for z in np.flatnonzero(out == 0).tolist() + [out.size]:
            if z == out.size and start == z:
                break
            if z > start:  # bytes of the span before its 0x00 (never 0x00 themselves)
                s = src[start:z]
                clean = not changed[start:z].any() and bool((np.diff(s) == 1).all())
                if self._open_len:  # goes on from an earlier piece: the next sent byte, nothing lost between
                    clean = clean and self._open_clean and g0 + int(s[0]) == self._open_last + 1
                else:  # starts a span: must be where the sent stream starts a run
                    clean = clean and bool(sent_zero[s[0] - 1] if s[0] else prev_sent_zero)
                self._open_len += z - start
                self._open_bytes += out_b[start:min(z, start + _SPAN_MAX - len(self._open_bytes))]
                self._open_clean = clean
                self._open_last = g0 + int(s[-1])
                self._open_end_zero = bool(sent_zero[s[-1] + 1]) if s[-1] + 1 < n else None
            if z < out.size:  # a 0x00 ends the span: intact when it is one whole run of the sent stream
                tainted = (bool(self._open_len) and not (self._open_clean and bool(self._open_end_zero))
                           and not self._open_as_sent())
                self._open_len = 0
                self._open_bytes.clear()
                pieces.append((out_b[start:z + 1], tainted))
            else:  # open at the chunk's end: as far as known yet (the decoder only overflows on it)
                pieces.append((out_b[start:z], not self._open_clean))
            start = z + 1
        return pieces

    def _open_as_sent(self) -> bool:
        """The open span (touched by a fault) holds, byte for byte, the sent run its last byte came from.

        That run is the one holding the last byte, or, when that byte was a 0x00 sent (corrupted), the run
        before it. False when it is not known whole here (it goes on past the bytes received, or began
        before the kept window) or the span is longer than ``_SPAN_MAX``.
        """
        if self._open_len > _SPAN_MAX:
            return False
        w = self._sent
        p = self._open_last - self._sent_off
        if p < 0:
            return False
        if w[p] == 0:
            end = p
            while end > 0 and w[end - 1] == 0:
                end -= 1
            if end == 0:
                return False
        else:
            end = w.find(0, p)
            if end < 0:
                return False
        begin = w.rfind(0, 0, end) + 1
        if begin == 0 and self._sent_off > 0:
            return False  # the byte before the window is unknown
        return self._open_len == end - begin and self._open_bytes == w[begin:end]
