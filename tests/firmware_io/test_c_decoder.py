"""The C reference decoder (firmware_io/c/) decodes exactly like the Python one.

Compiled here with the system C compiler (-std=c99 -Wall -Wextra -Werror -pedantic); driven with the golden
frames, 100,000 random byte strings, and 100,000 random corruptions of valid frames, each batch in one
process call; once more built with ``-fsanitize=address,undefined`` on every bounds edge. The rate at which
corruption slips through both decoders is measured and printed (run with ``-s`` to see it); the seeds are
fixed, so its bounds cannot flake.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest
from cobs import cobs
from fio_helpers import SANITIZE_ENV, c_driver, c_driver_sanitized, python_decode_lines, run_c  # noqa: F401 - fixtures
from golden_frames import GOLDEN_PATH

from mhhtof.firmware_io import slip_rate
from mhhtof.firmware_io.crc import crc16
from mhhtof.firmware_io.device_model import Watchdog
from mhhtof.firmware_io.framing import FrameDecoder
from mhhtof.firmware_io.messages_generated import MESSAGES
from mhhtof.firmware_io.slip_rate import corrupt_crc_level, corrupt_wire, random_frames


def _golden_stream() -> bytes:
    return b"".join(bytes.fromhex(line.split()[1]) for line in GOLDEN_PATH.read_text().splitlines())


def test_c_decoder_decodes_golden_frames_like_python(c_driver) -> None:
    stream = _golden_stream()
    c_lines = run_c(c_driver, "decode", stream)
    assert c_lines == python_decode_lines(stream)
    assert c_lines[-1].startswith(f"C {len(GOLDEN_PATH.read_text().splitlines())} 0 0 0 0 0")


def test_c_encoder_produces_the_golden_frames(c_driver) -> None:
    dec = FrameDecoder()
    lines, expected = [], []
    for line in GOLDEN_PATH.read_text().splitlines():
        frame_hex = line.split()[1]
        (frame,) = dec.feed(bytes.fromhex(frame_hex))
        lines.append(f"{frame.seq} {frame.msg_id} {frame.payload.hex()}\n")
        expected.append(frame_hex)
    lines.append("1 99 00\n")  # unknown id: the C encoder refuses
    assert run_c(c_driver, "encode", "".join(lines).encode()) == expected + ["ERR"]


def test_100k_random_byte_strings_decode_identically(c_driver) -> None:
    rng = np.random.default_rng(20261214)
    n = 100_000
    lengths = rng.integers(0, 90, n)
    blob = rng.integers(0, 256, int(lengths.sum()), dtype=np.uint8)
    # a quarter of the strings carry no zero byte, so they reach the COBS and length checks
    parts, pos = [], 0
    for i, length in enumerate(lengths):
        piece = blob[pos:pos + length]
        pos += length
        if i % 4 == 0:
            piece = np.where(piece == 0, 1, piece)
        parts.append(piece.tobytes())
    # and 10,000 random *raw* frames, COBS-encoded, that exercise the id, length and CRC checks
    raw_ids = rng.integers(0, 8, 10_000)
    for i in range(10_000):
        spec = MESSAGES.get(int(raw_ids[i]))
        plen = spec.payload_len if spec is not None and i % 2 else int(rng.integers(0, 40))
        raw = bytes((int(rng.integers(0, 256)), int(raw_ids[i]), plen)) + rng.bytes(plen + 2)
        parts.append(cobs.encode(raw))
    stream = b"\x00".join(parts) + b"\x00"
    py = python_decode_lines(stream)
    c = run_c(c_driver, "decode", stream)
    assert c == py
    counts = list(map(int, py[-1].split()[1:]))
    assert all(k > 0 for k in counts[1:]), f"every rejection class should occur: {py[-1]}"


def test_100k_random_corruptions_decode_identically_and_are_rejected(c_driver) -> None:
    rng = np.random.default_rng(7)
    n = 100_000
    stream = corrupt_wire(rng, random_frames(rng, n))
    py = python_decode_lines(stream)
    assert run_c(c_driver, "decode", stream) == py
    accepted = int(py[-1].split()[1])
    rate = accepted / n
    print(f"\n[slip-through] wire-level corruption: {accepted} of {n} corrupted frames accepted "
          f"({rate:.2e} per frame; CRC-16 bound 1/65536 = {1 / 65536:.2e})")
    assert accepted <= 10 + 5 * n / 65536


def test_crc_level_slip_through_rate_is_near_one_in_65536(c_driver) -> None:
    # 300,000 frames damaged where only the CRC can catch it: about 4.6 slip through at 1/65536. The seed
    # is fixed, so the bounds cannot flake; they fail when the CRC is weaker (or CRC_EXTRA unfolded) or
    # rejects more than a CRC-16 can.
    rng = np.random.default_rng(11)
    n = 300_000
    stream = corrupt_crc_level(rng, random_frames(rng, n))
    py = python_decode_lines(stream)
    assert run_c(c_driver, "decode", stream) == py
    ok, framing, overflow, length, unknown_id, crc = map(int, py[-1].split()[1:])
    print(f"\n[slip-through] CRC-level corruption: {ok} of {n} accepted ({ok / n:.2e}; "
          f"expected {n / 65536:.2f} frames at 1/65536)")
    assert ok + crc == n and framing == overflow == length == unknown_id == 0  # all reached the CRC check
    assert 0.3 < ok / (n / 65536) < 3.0


@pytest.mark.slow
def test_crc_level_slip_through_rate_2m() -> None:
    r = slip_rate.measure(2_000_000, "crc", seed=12)
    print(f"\n[slip-through] CRC-level corruption, 2M frames: {r.accepted} accepted, {r.rate:.3e} per frame "
          f"(1/65536 = {1 / 65536:.3e}, ratio {r.rate * 65536:.2f})")
    assert 0.3 < r.rate * 65536 < 3.0


def test_c_watchdog_matches_python(c_driver) -> None:
    rng = np.random.default_rng(3)
    lines, expected = [], []
    wd = Watchdog()
    now = 0xFFFFFFFF - 5000  # the millisecond counter wraps during the run
    for _ in range(5000):
        now = (now + int(rng.integers(0, 40))) & 0xFFFFFFFF
        if rng.random() < 0.2:
            validity, cap = int(rng.integers(0, 300)), int(rng.integers(1, 400))
            lines.append(f"F {now} {validity} {cap}\n")
            wd.feed(now, validity, cap)
        else:
            lines.append(f"T {now}\n")
            fired = wd.tick(now)
            expected.append(f"T {now} {'expired' if fired else 'on' if wd.armed else 'off'}")
    out = run_c(c_driver, "watchdog", "".join(lines).encode())
    assert out == expected
    assert any(x.endswith("expired") for x in out) and any(x.endswith(" on") for x in out)


def test_decoder_crc_helper_agrees_with_the_c_definition() -> None:
    # CRC over header+payload then CRC_EXTRA equals one CRC over the concatenation (what C computes)
    raw = struct.pack("<BBB", 1, 2, 3) + b"\x10\x20"
    assert crc16(bytes((99,)), crc16(raw)) == crc16(raw + bytes((99,)))


def test_random_valid_frames_unpack_identically_in_c(c_driver) -> None:
    # every field of every message through the generated C unpack functions (printed) and Python's
    frames = random_frames(np.random.default_rng(5), 20_000)
    stream = b"".join(frames)
    py = python_decode_lines(stream)
    assert py[-1] == "C 20000 0 0 0 0 0"
    assert run_c(c_driver, "decode", stream) == py


def test_c_decoder_is_clean_under_address_and_undefined_behaviour_sanitizers(c_driver_sanitized) -> None:
    # every path of the decoder's bounds: random bytes, delimiter-free runs of every length around the
    # 63-byte limit, 0xFF (254-byte block) and overrunning COBS codes, damaged and valid frames, no delimiter
    rng = np.random.default_rng(2026)
    parts = [rng.integers(1, 256, length, dtype=np.uint8).tobytes() for length in range(0, 140) for _ in range(5)]
    parts += [b"\xff" + rng.integers(1, 256, int(rng.integers(0, 70)), dtype=np.uint8).tobytes() for _ in range(500)]
    parts.append(rng.integers(0, 256, 200_000, dtype=np.uint8).tobytes())
    frames = random_frames(rng, 5000)
    stream = (b"\x00".join(parts) + b"\x00" + corrupt_wire(rng, frames) + corrupt_crc_level(rng, frames)
              + b"".join(frames) + b"\x01" * 300)
    assert run_c(c_driver_sanitized, "decode", stream, SANITIZE_ENV) == python_decode_lines(stream)
    encode_lines = "".join(f"{int(rng.integers(0, 256))} {int(rng.integers(0, 8))} "
                           f"{rng.bytes(int(rng.integers(0, 60))).hex()}\n" for _ in range(2000))
    assert all(line == "ERR" or len(line) <= 128 for line in
               run_c(c_driver_sanitized, "encode", encode_lines.encode(), SANITIZE_ENV))
