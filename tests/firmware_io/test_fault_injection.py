"""The simulator's fault ground truth: an untainted span is always an intact frame."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from mhhtof.firmware_io.device_sim import FaultConfig
from mhhtof.firmware_io.fault_injection import FaultInjector
from mhhtof.firmware_io.framing import FrameDecoder, FrameStatus, encode_message
from mhhtof.firmware_io.messages_generated import Guidance


def _stream(n: int) -> tuple[bytes, set[bytes]]:
    msgs = [Guidance(i, i * 3, 200, i % 8, i % 4, i % 4, i % 4, 0) for i in range(n)]
    return b"".join(encode_message(m, i & 0xFF) for i, m in enumerate(msgs)), {m.pack() for m in msgs}


@given(st.floats(0.0, 0.2), st.floats(0.0, 0.1), st.integers(0, 2**31), st.lists(st.integers(1, 97), max_size=8))
@settings(max_examples=150, deadline=None)
def test_untainted_spans_are_intact_and_faults_are_counted(corrupt: float, drop: float, seed: int,
                                                            chunk_sizes: list[int]) -> None:
    data, originals = _stream(60)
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
    assert out_len == len(data) - inj.bytes_dropped
    if inj.bytes_dropped or inj.bytes_corrupted:
        assert 1 <= inj.frames_touched <= min(60, inj.bytes_dropped + inj.bytes_corrupted)
    else:
        assert inj.frames_touched == 0 and dec.counters.frames_ok == 60


def test_no_faults_pass_bytes_through_untouched() -> None:
    data, _ = _stream(10)
    inj = FaultInjector()
    assert inj.spans(data) == [(data, False)]
