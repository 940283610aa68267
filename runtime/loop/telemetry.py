"""Telemetry of the loop: a preallocated ring buffer written in the cycle, drained outside it (SPEC §14).

The cycle writes one row of float64 numbers per cycle into :class:`TelemetryRing` (no allocation, no I/O, no
logging); between cycles the loop drains the rows it has not read yet to its sinks: :class:`StageStats`
(HdrHistogram per stage, for p50 / p99 / p99.9 / max), :class:`JsonlSink` (one JSON object per line) and any
callable the caller adds. When the sinks fall a whole ring behind, the oldest rows are overwritten and counted
(``TelemetryRing.dropped``); the cycle never waits for them.

Columns (:data:`COLUMNS`; times in ms, positions in m, angles in rad):
``cycle`` index; ``release_ms`` the cycle's release and ``start_ms`` when it started, both since the run
began; ``lateness_ms`` = start - release; ``t_s`` the snapshot's time; one ``<stage>_ms`` per stage of
:data:`STAGES` and ``cycle_ms`` (start to the end of the telemetry write); ``status`` the PlanStatus (NaN when
the planner did not run); ``faults`` the :class:`~mhhtof.runtime.loop.faults.Fault` bits; ``answer`` the
:class:`~mhhtof.runtime.loop.faults.Answer`; ``weights_source`` 0 policy, 1 fixed (no model), 2 fixed after a
policy error; ``budget_ms`` handed to the planner; the command sent (``tactor``, ``intensity``, ``speed_cue``,
``hazard``, ``earcon``, ``validity_ms``, ``command_counter``; ``displaced`` 1 when the link, not writing at the
moment, dropped an older queued command for it); the ego (``x``, ``y``, ``theta``, ``v``); the weights ``w_ae`` .. ``w_sc``; the
planner's ``n_candidates``, ``n_feasible``, ``n_collision_free``, ``ego_risk``, ``min_clearance_m``; the
guidance's ``ttc_s`` and ``heading_error_rad``; ``link_state`` (:data:`LINK_STATE_CODES`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Callable, TextIO

import numpy as np

#: The timed stages of a cycle, in order (SPEC §14).
STAGES: tuple[str, ...] = ("state", "observation", "policy", "weights", "plan", "guidance", "send", "telemetry")

COLUMNS: tuple[str, ...] = (
    "cycle", "release_ms", "start_ms", "lateness_ms", "t_s",
    *(f"{s}_ms" for s in STAGES), "cycle_ms",
    "status", "faults", "answer", "weights_source", "budget_ms",
    "tactor", "intensity", "speed_cue", "hazard", "earcon", "validity_ms", "command_counter", "displaced",
    "x", "y", "theta", "v", "w_ae", "w_jm", "w_vo", "w_opp", "w_rfp", "w_sc",
    "n_candidates", "n_feasible", "n_collision_free", "ego_risk", "min_clearance_m", "ttc_s", "heading_error_rad",
    "link_state",
)
#: Column index by name.
COL: dict[str, int] = {name: i for i, name in enumerate(COLUMNS)}
N_COLUMNS = len(COLUMNS)
#: Index of the first stage column; stage i is at STAGE_COL0 + i.
STAGE_COL0 = COL["state_ms"]
#: firmware_io LinkState values as numbers in the ``link_state`` column (-1: no link).
LINK_STATE_CODES: dict[str, int] = {"closed": 0, "reconnecting": 1, "waiting": 2, "connected": 3, "lost": 4}

#: Integer-valued columns (written as JSON integers).
_INT_COLUMNS = frozenset({"cycle", "faults", "answer", "weights_source", "tactor", "intensity", "speed_cue", "hazard",
                          "earcon", "validity_ms", "command_counter", "displaced", "n_candidates", "n_feasible",
                          "n_collision_free", "link_state", "status"})


class TelemetryRing:
    """``capacity`` rows of :data:`COLUMNS`, float64, preallocated. The writer (the cycle) fills
    ``row()`` then calls ``commit()``; the reader calls ``drain()`` between cycles. One writer, one reader,
    the same thread (no locking)."""

    def __init__(self, capacity: int = 4096) -> None:
        if not (isinstance(capacity, int) and capacity >= 1):
            raise ValueError(f"TelemetryRing capacity must be an int >= 1, got {capacity!r}")
        self.capacity = capacity
        self.data = np.full((capacity, N_COLUMNS), np.nan)
        self.head = 0
        """Rows committed since the start."""
        self.tail = 0
        """Rows drained since the start (or overwritten)."""
        self.dropped = 0
        """Rows overwritten before they were drained."""

    def row(self) -> np.ndarray:
        """The row the next commit publishes (a view into the buffer; it still holds a lap-old row: the writer
        fills it with NaN first)."""
        return self.data[self.head % self.capacity]

    def commit(self) -> None:
        self.head += 1
        if self.head - self.tail > self.capacity:
            self.tail = self.head - self.capacity
            self.dropped += 1

    @property
    def pending(self) -> int:
        return self.head - self.tail

    def drain(self, sinks: list[Callable[[np.ndarray], None]], max_rows: int | None = None) -> int:
        """Hand up to ``max_rows`` undrained rows (oldest first) to every sink; returns how many. A sink gets a
        view of the row, valid during the call."""
        n = self.pending if max_rows is None else min(self.pending, max_rows)
        for _ in range(n):
            row = self.data[self.tail % self.capacity]
            for sink in sinks:
                sink(row)
            self.tail += 1
        return n

    def last(self) -> np.ndarray | None:
        """A copy of the newest committed row (None before the first)."""
        if self.head == 0:
            return None
        return self.data[(self.head - 1) % self.capacity].copy()


def row_dict(row: np.ndarray) -> dict[str, float | int | None]:
    """A row as a JSON-ready dict (NaN and inf -> None; integer columns as int)."""
    out: dict[str, float | int | None] = {}
    for name, value in zip(COLUMNS, row.tolist()):
        if not math.isfinite(value):
            out[name] = None
        elif name in _INT_COLUMNS:
            out[name] = int(value)
        else:
            out[name] = round(value, 6)
    return out


class StageStats:
    """HdrHistograms of every stage and of the whole cycle (microsecond resolution, 3 significant digits, up
    to 60 s) and of the release lateness; a sink for :meth:`TelemetryRing.drain`."""

    def __init__(self) -> None:
        from hdrh.histogram import HdrHistogram

        self._make = lambda: HdrHistogram(1, 60_000_000, 3)
        self.names = (*STAGES, "cycle", "lateness")
        self.hist = {name: self._make() for name in self.names}
        self._cols = [(self.hist[s], STAGE_COL0 + i) for i, s in enumerate(STAGES)]
        self._cols.append((self.hist["cycle"], COL["cycle_ms"]))
        self._cols.append((self.hist["lateness"], COL["lateness_ms"]))
        self._sums = {name: 0.0 for name in self.names}   # for the mean (hdrh's iterates every bucket in Python)
        self._cols = [(name, hist, col) for (hist, col), name in zip(self._cols, self.names)]
        self.count = 0

    def __call__(self, row: np.ndarray) -> None:
        self.count += 1
        sums = self._sums
        for name, hist, col in self._cols:
            value = row[col]
            if value == value:                       # not NaN (a stage that did not run)
                hist.record_value(max(int(value * 1000.0 + 0.5), 1))
                sums[name] += value

    def summary(self, name: str) -> dict[str, float | int]:
        """p50, p99, p99.9, max and mean [ms] and the count of one histogram."""
        h = self.hist[name]
        n = h.get_total_count()
        if n == 0:
            return {"p50": None, "p99": None, "p999": None, "max": None, "mean": None, "n": 0}  # type: ignore[dict-item]
        return {"p50": h.get_value_at_percentile(50.0) / 1000.0, "p99": h.get_value_at_percentile(99.0) / 1000.0,
                "p999": h.get_value_at_percentile(99.9) / 1000.0, "max": h.get_max_value() / 1000.0,
                "mean": round(float(self._sums[name]) / n, 4), "n": int(n)}

    def summaries(self) -> dict[str, dict[str, float | int]]:
        return {name: self.summary(name) for name in self.names}


class JsonlSink:
    """Writes every drained row as one JSON object per line to a text file (opened by the caller or here)."""

    def __init__(self, path: str | Path | None = None, stream: TextIO | None = None) -> None:
        if (path is None) == (stream is None):
            raise ValueError("JsonlSink needs exactly one of path or stream")
        self._own = stream is None
        self.stream: TextIO = open(path, "w", encoding="utf-8") if stream is None else stream  # noqa: SIM115
        self.rows = 0

    def __call__(self, row: np.ndarray) -> None:
        self.stream.write(json.dumps(row_dict(row), separators=(",", ":")) + "\n")
        self.rows += 1

    def close(self) -> None:
        if self._own and not self.stream.closed:
            self.stream.close()


__all__ = ["TelemetryRing", "StageStats", "JsonlSink", "row_dict", "COLUMNS", "COL", "STAGES", "N_COLUMNS",
           "STAGE_COL0", "LINK_STATE_CODES"]
