"""What the belt's microcontroller does with decoded messages: belt, earcon player, watchdog (SPEC §15–16).

Pure state machines, no I/O: the device simulator drives them from its pseudo-terminal, and the tests
drive them directly. :class:`Watchdog` is the Python twin of ``mhhtof_watchdog_*`` in
``c/mhhtof_decoder.c`` (same u32 millisecond arithmetic; the parity test compares both).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from mhhtof.firmware_io.messages_generated import Config, Guidance, SpeedCue

NO_TACTOR = 255
DEFAULT_INTENSITY_PWM = (0, 90, 170, 255)  # PWM duty /255 for intensity levels 0..3


class Watchdog:
    """Motors may run until ``min(validity, max_validity)`` ms after the last GUIDANCE (u32 ms clock)."""

    def __init__(self) -> None:
        self.deadline_ms = 0
        self.armed = False
        self.expiries = 0

    def feed(self, now_ms: int, validity_ms: int, max_validity_ms: int) -> None:
        self.deadline_ms = (now_ms + min(validity_ms, max_validity_ms)) & 0xFFFFFFFF
        self.armed = True

    def tick(self, now_ms: int) -> bool:
        """True exactly once, at the first tick at or after the deadline: switch every motor off."""
        diff = (now_ms - self.deadline_ms) & 0xFFFFFFFF
        if self.armed and diff < 0x80000000:  # (int32)(now - deadline) >= 0
            self.armed = False
            self.expiries += 1
            return True
        return False


class CueEvent(NamedTuple):
    """One line of the device's cue log: what the wearer felt or heard, and when."""

    t_ns: int  # perf_counter_ns on the device side
    kind: str  # "guidance", "motors_off", "earcon", "config"
    command_counter: int
    tactor_index: int
    intensity: int
    speed_cue: int
    hazard: int
    earcon_id: int
    reason: str  # why motors went off ("validity", "peer_lost", "disconnect", "invalid_command"), else ""


@dataclass(frozen=True)
class BeltConfig:
    """The device's active configuration (changed by CONFIG)."""

    tactor_count: int = 8
    """Tactors on the belt (SPEC §15 default 8), 1..32."""
    intensity_pwm: tuple[int, int, int, int] = DEFAULT_INTENSITY_PWM
    """PWM duty (/255) per intensity level 0..3."""
    watchdog_ms: int = 1000
    """Upper bound on any GUIDANCE validity [ms]."""
    config_id: int = 0
    """Id of the CONFIG that set this; 0 = defaults."""

    def __post_init__(self) -> None:
        if not 1 <= self.tactor_count <= 32:
            raise ValueError(f"tactor_count: {self.tactor_count} is not in 1..32")
        if len(self.intensity_pwm) != 4 or any(not 0 <= p <= 255 for p in self.intensity_pwm):
            raise ValueError(f"intensity_pwm: {self.intensity_pwm} must be 4 values in 0..255")
        if self.intensity_pwm[0] != 0:
            raise ValueError("intensity_pwm: level 0 must be 0 (off)")
        if not 1 <= self.watchdog_ms <= 0xFFFF:
            raise ValueError(f"watchdog_ms: {self.watchdog_ms} is not in 1..65535")

    @classmethod
    def from_message(cls, msg: Config) -> BeltConfig:
        return cls(msg.tactor_count, tuple(msg.intensity_pwm), msg.watchdog_ms, msg.config_id)  # type: ignore[arg-type]


class BeltModel:
    """N tactors (PWM duty per tactor, shape (N,) uint8) and the speed cue shown with them."""

    def __init__(self, config: BeltConfig) -> None:
        self.config = config
        self.pwm = np.zeros(config.tactor_count, dtype=np.uint8)
        self.speed_cue = int(SpeedCue.STOP)

    def reconfigure(self, config: BeltConfig) -> None:
        self.config = config
        self.pwm = np.zeros(config.tactor_count, dtype=np.uint8)

    @property
    def motors_on(self) -> bool:
        return bool(self.pwm.any())

    def apply(self, g: Guidance) -> bool:
        """Drive the belt from one GUIDANCE; False (motors off, speed cue STOP) when it is out of range."""
        self.pwm[:] = 0
        if (g.intensity > 3 or g.speed_cue > 3 or g.hazard > 3
                or (g.tactor_index != NO_TACTOR and g.tactor_index >= self.config.tactor_count)):
            self.speed_cue = int(SpeedCue.STOP)
            return False
        self.speed_cue = g.speed_cue
        if g.tactor_index != NO_TACTOR:
            self.pwm[g.tactor_index] = self.config.intensity_pwm[g.intensity]
        return True

    def off(self) -> None:
        self.pwm[:] = 0


class EarconPlayer:
    """Plays an earcon when GUIDANCE carries a non-zero id different from the previous command's.

    GUIDANCE is state re-sent every cycle, so the earcon field is edge-triggered: repeating the same id
    does not replay it; 0 re-arms.
    """

    def __init__(self, duration_ms: int = 300) -> None:
        self.duration_ns = duration_ms * 1_000_000
        self.last_id = 0
        self.playing_id = 0
        self.busy_until_ns = 0
        self.played = 0

    def update(self, earcon_id: int, now_ns: int) -> bool:
        """True when this command starts an earcon (a newer one interrupts the current one)."""
        start = earcon_id != 0 and earcon_id != self.last_id
        self.last_id = earcon_id
        if start:
            self.playing_id = earcon_id
            self.busy_until_ns = now_ns + self.duration_ns
            self.played += 1
        return start
