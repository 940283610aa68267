"""CRC-16/CCITT-FALSE and the MAVLink-style CRC_EXTRA schema hash (SPEC §16).

CRC-16/CCITT-FALSE: polynomial 0x1021, initial value 0xFFFF, no reflection, no final XOR; check value
``crc16(b"123456789") == 0x29B1``. ``binascii.crc_hqx`` computes exactly this polynomial without
reflection from a caller-given start value, in C, so the hot path needs no Python loop.
"""

from __future__ import annotations

import binascii

CRC16_INIT = 0xFFFF
CRC16_CHECK = 0x29B1  # CRC-16/CCITT-FALSE of b"123456789" (the catalogue check value)


def crc16(data: bytes | bytearray | memoryview, crc: int = CRC16_INIT) -> int:
    """CRC-16/CCITT-FALSE of ``data``, continuing from ``crc`` (default: the initial 0xFFFF)."""
    return binascii.crc_hqx(data, crc)


def crc_extra(message_name: str, fields: list[tuple[str, str, int]]) -> int:
    """The one-byte schema hash of a message definition (MAVLink's CRC_EXTRA, adapted).

    Hashes ``"NAME "`` then, per field in wire order, ``"type name "`` and, for arrays, one byte holding
    the element count; folds the CRC-16 to 8 bits by XOR of its two bytes. Units and descriptions do
    not enter: they do not change the wire format. ``fields`` holds ``(name, type, count)`` with
    ``count == 1`` for a scalar.
    """
    text = bytearray(f"{message_name} ".encode("ascii"))
    for name, type_name, count in fields:
        text += f"{type_name} {name} ".encode("ascii")
        if count != 1:
            text.append(count & 0xFF)
    value = crc16(bytes(text))
    return (value & 0xFF) ^ (value >> 8)
