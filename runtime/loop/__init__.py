"""The device's real-time loop (SPEC §14–15, issue 11).

- ``core.py``: :class:`RuntimeLoop`, the fixed-rate cycle (state -> observation -> policy -> lambda -> plan ->
  guidance -> link -> telemetry) against absolute deadlines, its counters and summary.
- ``snapshot.py``: :class:`WorldSnapshot` and :class:`SnapshotSource`, the entry point of a perception stack.
- ``replay.py``: :class:`ReplaySource`, a recording replayed closed loop (the ego follows its own plan).
- ``faults.py``: the faults of a cycle and their answers.
- ``telemetry.py``: the preallocated telemetry ring, HdrHistogram stage statistics, the JSON-lines sink.
- ``config.py``: :class:`LoopConfig`; ``clock.py``: sleeping to absolute deadlines.

The guidance mapping itself is ``runtime/guidance.py``.
"""

from __future__ import annotations

from mhhtof.runtime.loop.config import LoopConfig
from mhhtof.runtime.loop.core import LoopCounters, RuntimeLoop
from mhhtof.runtime.loop.faults import Answer, Fault
from mhhtof.runtime.loop.replay import ReplaySource, replay_inputs
from mhhtof.runtime.loop.snapshot import SnapshotSource, WorldSnapshot
from mhhtof.runtime.loop.telemetry import JsonlSink, StageStats, TelemetryRing

__all__ = ["LoopConfig", "RuntimeLoop", "LoopCounters", "Answer", "Fault", "ReplaySource", "replay_inputs",
           "SnapshotSource", "WorldSnapshot", "JsonlSink", "StageStats", "TelemetryRing"]
