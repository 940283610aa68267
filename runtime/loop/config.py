"""LoopConfig: the settings of the real-time loop (SPEC §14), one frozen dataclass."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class LoopConfig:
    """Timing, budget and fault thresholds of :class:`~mhhtof.runtime.loop.core.RuntimeLoop`."""

    rate_hz: float = 10.0
    """Cycle rate [Hz]; releases are absolute, t0 + k / rate_hz (no drift)."""
    budget_ms: float = 20.0
    """The planner's budget per cycle [ms] (``Planner.plan`` is anytime); the loop gives it less when less is
    left until the deadline (less ``budget_reserve_ms``)."""
    deadline_ms: float | None = None
    """Deadline of a cycle after its release [ms]; None = the period (the next release). A cycle whose plan
    is not done by then is a deadline miss, answered with the last cue while it is valid, else STOP."""
    budget_reserve_ms: float = 1.0
    """Time kept back after the plan for guidance, send and telemetry when the budget is cut to the deadline
    [ms]."""
    min_budget_ms: float = 0.5
    """The smallest budget handed to the planner [ms] (it always evaluates one chunk anyway)."""
    fast: bool = False
    """As fast as possible: each cycle is released when the previous one ends (no sleeping); the deadline still
    counts from each release. For benchmarks and soak runs."""
    max_cycles: int | None = None
    """Stop after this many cycles (None = until the source is done or ``duration_s``)."""
    duration_s: float | None = None
    """Stop after this much simulated time [s] (cycles x period; None = no limit)."""
    telemetry_capacity: int = 4096
    """Rows of the telemetry ring buffer (drained between cycles; a full ring drops its oldest rows, counted)."""
    idle_margin_ms: float = 2.0
    """Work between cycles (draining the telemetry, the status callback) runs only while at least this much is
    left until the next release [ms]; otherwise it waits for a later gap."""
    drain_rows_per_gap: int = 64
    """Telemetry rows drained at most in one gap between cycles."""
    max_speed_factor: float = 2.0
    """A measured speed above max_speed_factor x the profile's v_max (+ 0.5 m/s) is impossible (a fault)."""
    max_accel_factor: float = 2.0
    """|a| above max_accel_factor x the physical a_max (+ 1 m/s^2) is impossible."""
    max_jump_speed_factor: float = 3.0
    """The ego moving farther between two cycles than max_jump_speed_factor x v_max x elapsed + 1 m is
    impossible (a teleport)."""

    def __post_init__(self) -> None:
        def positive(name: str) -> None:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
                    and value > 0):
                raise ValueError(f"LoopConfig.{name} must be a finite number > 0, got {value!r}")

        for name in ("rate_hz", "budget_ms", "budget_reserve_ms", "min_budget_ms", "idle_margin_ms",
                     "max_speed_factor", "max_accel_factor", "max_jump_speed_factor"):
            positive(name)
        if self.deadline_ms is not None:
            positive("deadline_ms")
        if self.duration_s is not None:
            positive("duration_s")
        if self.max_cycles is not None and not (isinstance(self.max_cycles, int) and self.max_cycles >= 1):
            raise ValueError(f"LoopConfig.max_cycles must be an int >= 1 or None, got {self.max_cycles!r}")
        if not (isinstance(self.telemetry_capacity, int) and self.telemetry_capacity >= 16):
            raise ValueError(f"LoopConfig.telemetry_capacity must be an int >= 16, got {self.telemetry_capacity!r}")
        if not (isinstance(self.drain_rows_per_gap, int) and self.drain_rows_per_gap >= 1):
            raise ValueError(f"LoopConfig.drain_rows_per_gap must be an int >= 1, got {self.drain_rows_per_gap!r}")
        if self.min_budget_ms > self.budget_ms:
            raise ValueError("LoopConfig.min_budget_ms must be <= budget_ms")

    @property
    def period_ns(self) -> int:
        """The cycle period [ns]."""
        return int(round(1e9 / self.rate_hz))

    @property
    def period_s(self) -> float:
        return self.period_ns * 1e-9

    @property
    def deadline_ns(self) -> int:
        """The deadline after a release [ns]."""
        return self.period_ns if self.deadline_ms is None else int(round(self.deadline_ms * 1e6))


__all__ = ["LoopConfig"]
