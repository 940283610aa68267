"""Golden frames: encoded frames that must never drift (STYLE: golden files for what must not drift).

``python tests/firmware_io/golden_frames.py`` rewrites ``golden/frames.txt`` — only do that on a deliberate
protocol change (which also changes CRC_EXTRA and the protocol version). Each line: ``label hex``.
"""

from __future__ import annotations

from pathlib import Path

from mhhtof.firmware_io.framing import encode_message
from mhhtof.firmware_io.messages_generated import (
    Ack,
    AckResult,
    Config,
    DeviceStatus,
    Guidance,
    Heartbeat,
    Role,
    SpeedCue,
    StatusBits,
)

GOLDEN_PATH = Path(__file__).resolve().parent / "golden" / "frames.txt"


def golden_messages() -> list[tuple[str, int, tuple]]:
    """(label, seq, message): every message, zeros in the payload, extreme values, seq wrap."""
    return [
        ("heartbeat_host", 0, Heartbeat(int(Role.HOST), 0, 0)),
        ("heartbeat_device", 1, Heartbeat(int(Role.DEVICE), 123_456_789, int(StatusBits.MOTORS_ON | StatusBits.CONFIGURED))),
        ("heartbeat_max", 255, Heartbeat(255, 0xFFFFFFFF, 0xFFFF)),
        ("guidance_keep", 2, Guidance(1, 100, 200, 3, 2, int(SpeedCue.KEEP), 0, 0)),
        ("guidance_stop_earcon", 3, Guidance(77, 7_700, 500, 255, 0, int(SpeedCue.STOP), 3, 4)),
        ("guidance_zeros", 0, Guidance(0, 0, 0, 0, 0, 0, 0, 0)),
        ("guidance_max", 255, Guidance(0xFFFFFFFF, 0xFFFFFFFF, 0xFFFF, 255, 255, 255, 255, 255)),
        ("ack_ok", 4, Ack(Config.MSG_ID, 9, int(AckResult.OK), 42)),
        ("ack_invalid", 5, Ack(Config.MSG_ID, 10, int(AckResult.INVALID), 43)),
        ("device_status", 6, DeviceStatus(3900, 66, 1, 0, 1, 2, 3, 4, 5, 100_000, 7, 42)),
        ("device_status_max", 7, DeviceStatus(*([0xFFFF, 255, 255] + [0xFFFF] * 6 + [0xFFFFFFFF, 0xFFFF, 0xFFFF]))),
        ("config_default", 8, Config(42, 8, (0, 90, 170, 255), 1000)),
        ("config_zero_id", 9, Config(0, 1, (0, 0, 0, 0), 1)),
    ]


def render() -> str:
    return "".join(f"{label} {encode_message(msg, seq).hex()}\n" for label, seq, msg in golden_messages())


if __name__ == "__main__":
    GOLDEN_PATH.write_text(render(), encoding="ascii")
    print(GOLDEN_PATH)
