"""How often does a corrupted frame get past the decoder? Random frames, random damage, counted.

Two kinds of damage (``mhhtof link slip-rate``; the tests feed the same streams to the C decoder):

- ``wire``: what a noisy line does to the encoded bytes: 1..4 bytes changed, a byte lost, a byte
  inserted, or the frame truncated. COBS structure and the length checks catch most of these before the
  CRC is even consulted, so the slip rate is far below 1/65536.
- ``crc``: 3..8 bytes of the payload/CRC changed in the decoded frame, which is then re-encoded, so every
  damaged frame passes COBS and the length checks and only the CRC stands between it and the motors: the
  rate should be near 1/65536 (CRC-16 with CRC_EXTRA; errors of <= 16 bits are all caught).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from cobs import cobs

from mhhtof.firmware_io.framing import FrameDecoder, encode_frame
from mhhtof.firmware_io.messages_generated import MESSAGES

CRC16_ODDS = 1.0 / 65536.0
_SPECS = tuple(MESSAGES.values())


class SlipResult(NamedTuple):
    kind: str  # "wire" or "crc"
    frames: int  # corrupted frames fed to the decoder
    accepted: int  # ... that it accepted anyway (slip-through)
    rate: float  # accepted / frames
    crc_checked: int  # pieces that got as far as the CRC check (crc errors + accepted)
    rate_at_crc: float  # accepted / crc_checked: compare with 1/65536


def random_frames(rng: np.random.Generator, n: int) -> list[bytes]:
    """n valid frames of random messages with random payload bytes (every bit pattern is a valid value)."""
    ids = rng.integers(0, len(_SPECS), n)
    seqs = rng.integers(0, 256, n)
    blob = rng.integers(0, 256, n * 32, dtype=np.uint8).tobytes()
    out = []
    for i in range(n):
        spec = _SPECS[ids[i]]
        out.append(encode_frame(int(seqs[i]), spec.msg_id, blob[32 * i:32 * i + spec.payload_len], spec.crc_extra))
    return out


def corrupt_wire(rng: np.random.Generator, frames: list[bytes]) -> bytes:
    """Each frame damaged once on the wire; the damaged frames joined by 0x00 into one stream."""
    out = []
    for i, frame in enumerate(frames):
        body = bytearray(frame[:-1])
        kind = i % 5
        if kind <= 1:  # 1..4 bytes changed (XOR with a non-zero value: always a change)
            for pos in rng.choice(len(body), size=min(len(body), 1 + i % 4), replace=False):
                body[pos] ^= int(rng.integers(1, 256))
        elif kind == 2:
            del body[int(rng.integers(0, len(body)))]
        elif kind == 3:
            body.insert(int(rng.integers(0, len(body) + 1)), int(rng.integers(1, 256)))
        else:
            del body[int(rng.integers(1, len(body))):]
        out.append(bytes(body))
    return b"\x00".join(out) + b"\x00"


def corrupt_crc_level(rng: np.random.Generator, frames: list[bytes]) -> bytes:
    """3..8 payload/CRC bytes of each decoded frame changed, re-encoded: only the CRC can reject it."""
    n = len(frames)
    if n == 0:
        return b""
    raws = [cobs.decode(frame[:-1]) for frame in frames]
    body = np.fromiter((len(r) - 3 for r in raws), dtype=np.int64, count=n)  # payload + CRC bytes per frame
    width = int(body.max())
    col = np.arange(width)
    # shape (n, width): a random permutation of each frame's body positions (padding sorts last); the first
    # k = min(3..8, body) of them are changed by XOR with a random non-zero byte (always a change)
    keys = rng.random((n, width))
    keys[col[None, :] >= body[:, None]] = 2.0
    order = np.argsort(keys, axis=1)
    chosen = col[None, :] < np.minimum(rng.integers(3, 9, n), body)[:, None]
    xor = np.zeros((n, width), dtype=np.uint8)
    rows = np.broadcast_to(np.arange(n)[:, None], (n, width))
    xor[rows[chosen], order[chosen]] = rng.integers(1, 256, (n, width), dtype=np.uint8)[chosen]
    xor_bytes = xor.tobytes()
    out = []
    for i, raw in enumerate(raws):
        m = len(raw) - 3
        mask = int.from_bytes(xor_bytes[i * width:i * width + m], "little")
        out.append(cobs.encode(raw[:3] + (int.from_bytes(raw[3:], "little") ^ mask).to_bytes(m, "little")))
    return b"\x00".join(out) + b"\x00"


def measure(frames: int, kind: str = "crc", seed: int = 0) -> SlipResult:
    """Corrupt ``frames`` random frames (``kind`` "wire" or "crc") and count what the decoder accepts."""
    if frames < 1:
        raise ValueError("frames: must be >= 1")
    rng = np.random.default_rng(seed)
    if kind == "wire":
        stream = corrupt_wire(rng, random_frames(rng, frames))
    elif kind == "crc":
        stream = corrupt_crc_level(rng, random_frames(rng, frames))
    else:
        raise ValueError(f"kind: {kind!r} is not 'wire' or 'crc'")
    dec = FrameDecoder()
    dec.feed(stream)
    c = dec.counters
    checked = c.crc_errors + c.frames_ok
    return SlipResult(kind, frames, c.frames_ok, c.frames_ok / frames, checked,
                      c.frames_ok / checked if checked else 0.0)
