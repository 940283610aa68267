"""Serial guidance protocol: message table, framing, link supervision, device simulator, C decoder.

SPEC §15–16. The public names are importable from here (loaded on first use, so that the code generator
runs even while ``messages_generated.py`` is being rewritten)::

    from mhhtof.firmware_io import Link, LinkConfig, LinkState, Guidance, SpeedCue, Config

Modules: ``messages.toml`` (the one message table) -> ``codegen.py`` -> ``messages_generated.py`` and
``c/mhhtof_messages.h``; ``crc.py``, ``framing.py`` (COBS + CRC-16/CCITT-FALSE + CRC_EXTRA); ``link.py``
and ``link_config.py`` (host side); ``device_model.py``, ``fault_injection.py``, ``device_sim.py`` (the simulated belt);
``selftest.py``, ``slip_rate.py``; ``c/`` (C99 reference decoder and watchdog); ``PROTOCOL.md`` (generated
reference).
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "Link": "link", "LinkConfig": "link", "LinkState": "link", "LinkCounters": "link", "ConfigResult": "link",
    "Frame": "framing", "FrameDecoder": "framing", "FrameStatus": "framing", "DecoderCounters": "framing",
    "encode_frame": "framing", "encode_message": "framing", "encode_for_wire": "framing", "decode_message": "framing",
    "Heartbeat": "messages_generated", "Guidance": "messages_generated", "Ack": "messages_generated",
    "DeviceStatus": "messages_generated", "Config": "messages_generated", "SpeedCue": "messages_generated",
    "Role": "messages_generated", "AckResult": "messages_generated", "StatusBits": "messages_generated",
    "FaultBits": "messages_generated", "MESSAGES": "messages_generated",
    "DeviceSim": "device_sim", "DeviceSimConfig": "device_sim", "DeviceStats": "device_sim",
    "FaultConfig": "fault_injection", "BeltConfig": "device_model", "NO_TACTOR": "device_model",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'mhhtof.firmware_io' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value
