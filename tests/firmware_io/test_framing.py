"""Framing and codec: round trips, golden frames, decoder robustness (property tests)."""

from __future__ import annotations

import struct

import pytest
from cobs import cobs
from golden_frames import GOLDEN_PATH, golden_messages, render
from hypothesis import given, settings
from hypothesis import strategies as st

from mhhtof.firmware_io.crc import CRC16_CHECK, crc16
from mhhtof.firmware_io.framing import (
    MAX_ENCODED_BYTES,
    FrameDecoder,
    FrameStatus,
    check_raw,
    decode_message,
    encode_frame,
    encode_message,
)
from mhhtof.firmware_io.messages_generated import (
    MAX_FRAME_BYTES,
    MAX_PAYLOAD_BYTES,
    MESSAGES,
    Config,
    Guidance,
    MessageSpec,
)

_RANGES = {"u8": (0, 2**8 - 1), "u16": (0, 2**16 - 1), "u32": (0, 2**32 - 1), "i8": (-2**7, 2**7 - 1),
           "i16": (-2**15, 2**15 - 1), "i32": (-2**31, 2**31 - 1)}


def _field_strategy(info):
    if info.type == "f32":
        scalar = st.floats(width=32, allow_nan=False)
    else:
        scalar = st.integers(*_RANGES[info.type])
    return st.tuples(*[scalar] * info.count) if info.count != 1 else scalar


def _message_strategy(spec):
    return st.builds(spec.cls, *[_field_strategy(f) for f in spec.cls.FIELDS])


any_message = st.one_of(*[_message_strategy(s) for s in MESSAGES.values()])


def test_crc16_is_ccitt_false() -> None:
    assert crc16(b"123456789") == CRC16_CHECK == 0x29B1
    assert crc16(b"") == 0xFFFF


def _bitwise_crc(data: bytes) -> int:
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


@given(st.binary(max_size=80))
@settings(max_examples=200, deadline=None)
def test_crc16_matches_the_bitwise_definition(data: bytes) -> None:
    assert crc16(data) == _bitwise_crc(data)


@given(any_message, st.integers(0, 255))
@settings(max_examples=500, deadline=None)
def test_every_message_round_trips_through_a_frame(msg, seq: int) -> None:
    frame = encode_message(msg, seq)
    assert len(frame) <= MAX_FRAME_BYTES and frame.endswith(b"\x00") and frame.count(0) == 1
    dec = FrameDecoder()
    (out,) = dec.feed(frame)
    assert (out.seq, out.msg_id) == (seq, msg.MSG_ID)
    assert decode_message(out) == msg
    assert dec.counters.rejected == 0


@given(st.lists(st.tuples(any_message, st.integers(0, 255)), max_size=12), st.data())
@settings(max_examples=200, deadline=None)
def test_any_chunking_of_a_stream_decodes_the_same(messages, data) -> None:
    stream = b"".join(encode_message(m, s) for m, s in messages)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=10)))
    dec = FrameDecoder()
    frames = []
    for a, b in zip([0, *cuts], [*cuts, len(stream)]):
        frames += dec.feed(stream[a:b])
    assert [decode_message(f) for f in frames] == [m for m, _ in messages]


@given(st.binary(max_size=400))
@settings(max_examples=500, deadline=None)
def test_byte_soup_never_crashes_and_is_accounted(data: bytes) -> None:
    dec = FrameDecoder()
    events = dec.feed_events(data)
    c = dec.counters
    assert len(events) == c.frames_ok + c.rejected
    for status, frame in events:
        assert (frame is not None) == (status is FrameStatus.OK)
        if frame is not None:
            decode_message(frame)  # an accepted frame always unpacks
    # the decoder resynchronises: a valid frame after any garbage decodes
    good = encode_message(Guidance(1, 2, 3, 4, 1, 0, 0, 0), 9)
    assert dec.feed(b"\x00" + good)[-1].payload == Guidance(1, 2, 3, 4, 1, 0, 0, 0).pack()


def test_golden_frames_have_not_drifted() -> None:
    assert GOLDEN_PATH.read_text(encoding="ascii") == render(), \
        "encoded frames changed: a protocol change needs a new protocol version and a regenerated golden file"
    dec = FrameDecoder()
    for (label, seq, msg), line in zip(golden_messages(), GOLDEN_PATH.read_text().splitlines()):
        (frame,) = dec.feed(bytes.fromhex(line.split()[1]))
        assert decode_message(frame) == msg and frame.seq == seq, label


def test_mismatched_message_table_is_rejected_as_crc_error() -> None:
    msg = Guidance(5, 6, 200, 1, 1, 0, 0, 0)
    foreign = encode_frame(1, msg.MSG_ID, msg.pack(), (msg.CRC_EXTRA + 1) & 0xFF)
    dec = FrameDecoder()
    assert dec.feed(foreign) == []
    assert dec.counters.crc_errors == 1


def test_each_rejection_reason_is_counted() -> None:
    g = Guidance(1, 2, 200, 3, 1, 0, 0, 0)
    raw = bytes((0, g.MSG_ID, g.PAYLOAD_LEN)) + g.pack()
    crc = crc16(bytes((g.CRC_EXTRA,)), crc16(raw))
    good_raw = raw + struct.pack("<H", crc)
    assert check_raw(good_raw) is FrameStatus.OK
    assert check_raw(good_raw[:4]) is FrameStatus.FRAMING
    assert check_raw(good_raw[:-1]) is FrameStatus.LENGTH  # len field no longer matches the size
    assert check_raw(bytes((0, 200, 0, 0, 0))) is FrameStatus.UNKNOWN_ID
    short = bytes((0, g.MSG_ID, 2, 1, 2)) + struct.pack("<H", 0)
    assert check_raw(short) is FrameStatus.LENGTH  # right size for its len, wrong len for GUIDANCE
    assert check_raw(good_raw[:-2] + bytes((good_raw[-2] ^ 1, good_raw[-1]))) is FrameStatus.CRC
    dec = FrameDecoder()
    dec.feed(b"\x05\x01\x00")  # COBS code overruns
    dec.feed(cobs.encode(good_raw[:-1]) + b"\x00")
    dec.feed(b"\x01" * 70 + b"\x00")  # overlong: counted once, resynchronised at the 0x00
    dec.feed(cobs.encode(good_raw) + b"\x00")
    c = dec.counters
    assert (c.framing_errors, c.length_errors, c.overflow_errors, c.frames_ok) == (1, 1, 1, 1)


def test_overflow_is_declared_at_the_64th_byte() -> None:
    dec = FrameDecoder()
    assert dec.feed_events(b"\x01" * MAX_ENCODED_BYTES) == []
    assert dec.feed_events(b"\x01") == [(FrameStatus.OVERFLOW, None)]
    assert dec.feed_events(b"\x01" * 10 + b"\x00") == []  # discarded silently up to the delimiter


def test_encode_rejects_what_cannot_be_a_frame() -> None:
    with pytest.raises(ValueError, match="payload"):
        encode_frame(0, 1, bytes(58), 0)
    with pytest.raises(ValueError, match="seq"):
        encode_frame(256, 1, b"", 0)
    with pytest.raises(ValueError, match="crc_extra"):
        encode_frame(0, 1, bytes(15), -1)  # would index the CRC_EXTRA byte table from the end
    with pytest.raises(ValueError, match="GUIDANCE.intensity"):
        encode_message(Guidance(1, 2, 3, 4, 256, 0, 0, 0), 0)
    with pytest.raises(ValueError, match="CONFIG.intensity_pwm"):
        encode_message(Config(1, 8, (0, 1, 2), 100), 0)  # type: ignore[arg-type]


# a table with a largest-possible and an empty message (the real one has neither): the frame-size edges
_EDGE_TABLE = {**MESSAGES, 200: MessageSpec(200, "BIG", bytes, MAX_PAYLOAD_BYTES, 0x5A),
               201: MessageSpec(201, "EMPTY", bytes, 0, 0xA5)}


@given(st.binary(min_size=MAX_PAYLOAD_BYTES, max_size=MAX_PAYLOAD_BYTES), st.integers(0, 255))
@settings(max_examples=200, deadline=None)
def test_a_frame_of_exactly_64_bytes_decodes_byte_by_byte(payload: bytes, seq: int) -> None:
    frame = encode_frame(seq, 200, payload, 0x5A)
    assert len(frame) == MAX_FRAME_BYTES
    dec = FrameDecoder(_EDGE_TABLE)
    out = [f for b in frame for f in dec.feed(bytes((b,)))]
    assert out == [(seq, 200, payload)] and dec.counters.rejected == 0


def test_zero_length_payload_and_seq_wrap() -> None:
    dec = FrameDecoder(_EDGE_TABLE)
    stream = b"".join(encode_frame(s & 0xFF, 201, b"", 0xA5) for s in range(250, 262))
    assert [f.seq for f in dec.feed(stream)] == [*range(250, 256), *range(0, 6)]
    assert all(f.payload == b"" for f in dec.feed(encode_frame(0, 201, b"", 0xA5)))
    assert dec.counters.rejected == 0


def test_decoder_resynchronises_after_garbage_and_cobs_block_codes() -> None:
    good = encode_message(Guidance(1, 2, 3, 4, 1, 0, 0, 0), 9)
    dec = FrameDecoder()
    # a 0xFF code byte (a 254-byte COBS block) cannot fit a frame; nor can a code that overruns the frame
    garbage = [b"\xff" + bytes(range(1, 40)), b"\x40\x01\x02", b"\x01", b"\x02\x01\x01\x01\x01\x01"]
    frames = dec.feed(b"\x00".join(garbage) + b"\x00" + good + b"\x00\x00" + good)
    assert len(frames) == 2 and dec.counters.rejected == len(garbage)
    # a frame whose delimiter was lost is merged with the next one: both rejected, the third one is fine
    dec = FrameDecoder()
    assert dec.feed(good[:-1] + good + good) == frames[:1] and dec.counters.rejected == 1
