"""Framing of the serial link (SPEC §16): COBS, CRC-16/CCITT-FALSE with CRC_EXTRA, a sequence number.

Frame on the wire::

    COBS( seq u8 | msg_id u8 | len u8 | payload[len] | crc16 u16 LE ) 0x00        (at most 64 bytes)

The CRC runs over ``seq .. payload`` and then over the message's CRC_EXTRA byte, so a peer built from a
different message table rejects the frame as a CRC error. COBS comes from the ``cobs`` package (a C
extension, ~0.1 µs per frame; a hand-written one would only be slower and less tested).

The streaming :class:`FrameDecoder` is specified byte by byte so the C reference decoder
(``c/mhhtof_decoder.c``) can match it exactly; the parity tests hold both to the same outputs:

- ``0x00`` ends a frame. An empty frame (two delimiters in a row) is idle fill, not an error; the link
  writes one before every frame (:func:`encode_for_wire`) so a damaged frame cannot take the next one along.
- A frame longer than 63 encoded bytes is an OVERFLOW the moment its 64th byte arrives; the decoder
  then discards everything up to the next ``0x00`` (resynchronisation) and counts it once.
- A completed frame is checked in this order: COBS valid and >= 5 decoded bytes (else FRAMING),
  ``len == decoded - 5`` (else LENGTH), ``msg_id`` known (else UNKNOWN_ID), ``len`` equals the message's
  payload length (else LENGTH), CRC (else CRC). Only then it is accepted.
"""

from __future__ import annotations

import enum
import struct
from typing import NamedTuple

from cobs import cobs

from mhhtof.firmware_io.crc import crc16
from mhhtof.firmware_io.messages_generated import (
    CRC_BYTES,
    HEADER_BYTES,
    MAX_FRAME_BYTES,
    MAX_PAYLOAD_BYTES,
    MESSAGES,
    MessageSpec,
)

MAX_ENCODED_BYTES = MAX_FRAME_BYTES - 1  # the delimiter is the 64th byte
MAX_RAW_BYTES = MAX_ENCODED_BYTES - 1  # COBS adds one byte to anything shorter than 254 bytes
MIN_RAW_BYTES = HEADER_BYTES + CRC_BYTES
_CRC_EXTRA_BYTE = tuple(bytes((i,)) for i in range(256))
_CRC_STRUCT = struct.Struct("<H")


class FrameStatus(enum.IntEnum):
    """What became of one completed (or overflowing) frame; also the C decoder's codes."""

    OK = 0
    FRAMING = 1  # COBS invalid or fewer than 5 decoded bytes
    OVERFLOW = 2  # longer than 64 bytes: discarded up to the next delimiter
    LENGTH = 3  # len field disagrees with the frame size or the message's payload length
    UNKNOWN_ID = 4
    CRC = 5


class Frame(NamedTuple):
    """One accepted frame: sequence number, message id and the raw payload bytes."""

    seq: int
    msg_id: int
    payload: bytes


class DecoderCounters(NamedTuple):
    """Snapshot of a decoder's counters (frames)."""

    frames_ok: int
    framing_errors: int
    overflow_errors: int
    length_errors: int
    unknown_id_errors: int
    crc_errors: int

    @property
    def rejected(self) -> int:
        return (self.framing_errors + self.overflow_errors + self.length_errors + self.unknown_id_errors
                + self.crc_errors)


def encode_frame(seq: int, msg_id: int, payload: bytes, crc_extra: int) -> bytes:
    """One complete frame, delimiter included. ValueError when it would exceed 64 bytes."""
    if not 0 <= seq <= 0xFF:
        raise ValueError(f"seq: {seq} is not in 0..255")
    if not 0 <= msg_id <= 0xFF:
        raise ValueError(f"msg_id: {msg_id} is not in 0..255")
    if not 0 <= crc_extra <= 0xFF:
        raise ValueError(f"crc_extra: {crc_extra} is not in 0..255")
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise ValueError(f"payload: {len(payload)} bytes exceed {MAX_PAYLOAD_BYTES} (frames are at most "
                         f"{MAX_FRAME_BYTES} bytes)")
    raw = bytes((seq, msg_id, len(payload))) + payload
    crc = crc16(_CRC_EXTRA_BYTE[crc_extra], crc16(raw))
    return cobs.encode(raw + _CRC_STRUCT.pack(crc)) + b"\x00"


def encode_message(msg: NamedTuple, seq: int) -> bytes:
    """Frame a generated message (``Guidance(...)``, ``Config(...)`` ...) with sequence number ``seq``."""
    return encode_frame(seq, msg.MSG_ID, msg.pack(), msg.CRC_EXTRA)  # type: ignore[attr-defined]


def encode_for_wire(msg: NamedTuple, seq: int) -> bytes:
    """``encode_message`` led by one 0x00, as the link and the device write every frame.

    The leading delimiter is idle fill (an empty frame, never an error), so each frame starts on a fresh
    decoder whatever came before: when noise destroys the previous frame's delimiter, or a byte lost in it
    leaves the decoder discarding an overlong run, only the damaged frame is lost, not its successor too.
    One byte more per frame; the frame itself stays at most 64 bytes.
    """
    return b"\x00" + encode_message(msg, seq)


def decode_message(frame: Frame, messages: dict[int, MessageSpec] = MESSAGES) -> NamedTuple:
    """The typed message of an accepted frame."""
    return messages[frame.msg_id].cls.unpack(frame.payload)


def check_raw(raw: bytes, messages: dict[int, MessageSpec] = MESSAGES) -> FrameStatus:
    """Validate one COBS-decoded frame (checks in the order of the module docstring)."""
    n = len(raw)
    if n < MIN_RAW_BYTES:
        return FrameStatus.FRAMING
    length = raw[2]
    if length != n - MIN_RAW_BYTES:
        return FrameStatus.LENGTH
    spec = messages.get(raw[1])
    if spec is None:
        return FrameStatus.UNKNOWN_ID
    if length != spec.payload_len:
        return FrameStatus.LENGTH
    crc = crc16(_CRC_EXTRA_BYTE[spec.crc_extra], crc16(raw[:-2]))
    if crc != raw[-2] | (raw[-1] << 8):
        return FrameStatus.CRC
    return FrameStatus.OK


class FrameDecoder:
    """Streaming decoder: feed it any chunks of the byte stream, get accepted frames back.

    Memory is bounded (one 63-byte buffer); garbage, truncated and overlong frames are counted and
    skipped, and decoding resynchronises at the next ``0x00``. Not thread-safe: one owner feeds it.
    """

    def __init__(self, messages: dict[int, MessageSpec] = MESSAGES) -> None:
        self._messages = messages
        self._buf = bytearray()
        self._discarding = False
        # counters, indexed by FrameStatus
        self._counts = [0, 0, 0, 0, 0, 0]

    @property
    def counters(self) -> DecoderCounters:
        c = self._counts
        return DecoderCounters(c[0], c[1], c[2], c[3], c[4], c[5])

    def reset(self) -> None:
        """Drop a partial frame (after a reconnect); counters are kept."""
        self._buf.clear()
        self._discarding = False

    def feed(self, data: bytes | bytearray) -> list[Frame]:
        """Accepted frames completed by ``data``, in order."""
        return [f for _, f in self.feed_events(data) if f is not None]

    def feed_events(self, data: bytes | bytearray) -> list[tuple[FrameStatus, Frame | None]]:
        """Every frame outcome completed by ``data`` (accepted or rejected), in stream order."""
        events: list[tuple[FrameStatus, Frame | None]] = []
        start = 0
        n = len(data)
        while start < n:
            z = data.find(0, start)
            end = n if z < 0 else z
            if end > start and not self._discarding:
                if len(self._buf) + (end - start) > MAX_ENCODED_BYTES:
                    self._counts[FrameStatus.OVERFLOW] += 1
                    events.append((FrameStatus.OVERFLOW, None))
                    self._buf.clear()
                    self._discarding = True
                else:
                    self._buf += data[start:end]
            if z < 0:
                break
            start = z + 1
            if self._discarding:
                self._discarding = False
                continue
            if self._buf:
                events.append(self._complete())
        return events

    def _complete(self) -> tuple[FrameStatus, Frame | None]:
        try:
            raw = cobs.decode(self._buf)
        except cobs.DecodeError:
            raw = b""  # fewer than 5 bytes: counted as FRAMING below
        self._buf.clear()
        status = check_raw(raw, self._messages)
        self._counts[status] += 1
        if status is FrameStatus.OK:
            return status, Frame(raw[0], raw[1], raw[3:-2])
        return status, None
