"""The simulator's fault ground truth: an untainted span is always an intact frame."""

from __future__ import annotations

from hypothesis import example, given, settings
from hypothesis import strategies as st

from mhhtof.firmware_io.device_sim import FaultConfig
from mhhtof.firmware_io.fault_injection import FaultInjector
from mhhtof.firmware_io.framing import FrameDecoder, FrameStatus, encode_for_wire, encode_message
from mhhtof.firmware_io.messages_generated import Guidance


def _stream(n: int, lead: bool = False) -> tuple[bytes, set[bytes]]:
    # lead: every frame led by an idle 0x00, as the link writes them (encode_for_wire)
    msgs = [Guidance(i, i * 3, 200, i % 8, i % 4, i % 4, i % 4, 0) for i in range(n)]
    encode = encode_for_wire if lead else encode_message
    return b"".join(encode(m, i & 0xFF) for i, m in enumerate(msgs)), {m.pack() for m in msgs}


@given(st.floats(0.0, 0.2), st.floats(0.0, 0.1), st.integers(0, 2**31), st.lists(st.integers(1, 97), max_size=8),
       st.booleans())
@settings(max_examples=150, deadline=None)
# a corner case hypothesis found (see fault_injection.py): must always run
@example(corrupt=0.0625, drop=0.09375, seed=2977, chunk_sizes=[68, 1, 1, 12, 16, 32, 40, 39], lead=True)
def test_untainted_spans_are_intact_and_faults_are_counted(corrupt: float, drop: float, seed: int,
                                                            chunk_sizes: list[int], lead: bool) -> None:
    data, originals = _stream(60, lead)
    inj = FaultInjector(FaultConfig(drop_prob=drop, corrupt_prob=corrupt, seed=seed))
    dec = FrameDecoder()
    pos, out_len = 0, 0
    sizes = chunk_sizes or [len(data)]
    k = 0
    while pos < len(data):
        chunk = data[pos:pos + sizes[k % len(sizes)]]
        pos += len(chunk)
        k += 1
        for piece, tainted in inj.spans(chunk):
            out_len += len(piece)
            for status, frame in dec.feed_events(piece):
                if not tainted:
                    # nothing touched it: it must be one of the sent frames, intact
                    assert status is FrameStatus.OK and frame is not None
                    assert frame.payload in originals
                elif frame is not None:
                    # tainted yet accepted: a real CRC slip-through, never an intact frame marked damaged
                    assert frame.payload not in originals
    assert out_len == len(data) - inj.bytes_dropped
    if inj.bytes_dropped or inj.bytes_corrupted:
        # a lost idle 0x00 next to a kept one damages no frame; a changed byte always damages one
        assert int(inj.bytes_corrupted > 0) <= inj.frames_touched <= min(60, inj.bytes_dropped + inj.bytes_corrupted)
    else:
        assert inj.frames_touched == 0 and dec.counters.frames_ok == 60


def test_no_faults_pass_bytes_through_untouched() -> None:
    data, _ = _stream(10)
    inj = FaultInjector()
    assert inj.spans(data) == [(data, False)]


def test_a_leading_delimiter_confines_damage_to_one_frame() -> None:
    # the same damage (one frame's delimiter corrupted) costs two frames without the idle 0x00, one with it
    for lead, lost in ((False, 2), (True, 1)):
        data, _ = _stream(10, lead)
        ends = [i for i, b in enumerate(data) if b == 0 and data[i - 1] != 0]
        damaged = bytearray(data)
        damaged[ends[4]] = 0x55  # frame 4 loses its delimiter
        dec = FrameDecoder()
        assert len(dec.feed(bytes(damaged))) == 10 - lost, lead
