"""Types of the host link (SPEC §16): its configuration, states, counters and CONFIG outcome.

Split from ``link.py`` so the runtime can build a :class:`LinkConfig` and read :class:`LinkCounters`
without the I/O code; ``link.py`` re-exports every name.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import NamedTuple

from mhhtof.firmware_io.messages_generated import AckResult


class LinkState(enum.Enum):
    CLOSED = "closed"  # not started, or stopped
    RECONNECTING = "reconnecting"  # port not open; retrying with back-off
    WAITING = "waiting"  # port open, no device HEARTBEAT yet
    CONNECTED = "connected"  # device HEARTBEATs arriving
    LOST = "lost"  # port open but no device HEARTBEAT for loss_timeout_s


@dataclass(frozen=True)
class LinkConfig:
    """Serial link settings (SPEC §16)."""

    port: str
    """Serial device path or pyserial URL (``/dev/ttyACM0``, the simulator's symlink, ``loop://``)."""
    baud: int = 115200
    """Baud rate, 8N1 (a pty ignores it)."""
    queue_capacity: int = 8
    """Queued frames at most; a full queue drops the oldest GUIDANCE."""
    heartbeat_period_s: float = 1.0
    """Host HEARTBEAT period [s]."""
    loss_timeout_s: float = 3.0
    """Declare the link LOST after this long without a device HEARTBEAT [s]."""
    config_retries: int = 3
    """CONFIG retransmissions after the first try when no ACK comes."""
    config_retry_interval_s: float = 0.05
    """Wait for an ACK before retransmitting CONFIG [s]."""
    backoff_min_s: float = 0.02
    """First reconnect delay after the port vanished [s]; doubled per failed attempt."""
    backoff_max_s: float = 0.5
    """Longest reconnect delay [s]."""
    tx_buffer_bytes: int = 1024
    """Bytes handed to the driver ahead of time; the rest waits in the (droppable) queue."""
    poll_interval_s: float = 0.001
    """Polling period for ports without a file descriptor [s]."""

    def __post_init__(self) -> None:
        if not isinstance(self.port, str) or not self.port:
            raise ValueError("port: must be a non-empty path or URL")
        if self.baud <= 0:
            raise ValueError(f"baud: {self.baud} must be > 0")
        if self.queue_capacity < 1:
            raise ValueError(f"queue_capacity: {self.queue_capacity} must be >= 1")
        for name in ("heartbeat_period_s", "loss_timeout_s", "config_retry_interval_s", "backoff_min_s",
                     "poll_interval_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: {getattr(self, name)} must be > 0 s")
        if self.backoff_max_s < self.backoff_min_s:
            raise ValueError("backoff_max_s: must be >= backoff_min_s")
        if self.config_retries < 0:
            raise ValueError("config_retries: must be >= 0")
        if self.tx_buffer_bytes < 64:
            raise ValueError("tx_buffer_bytes: must hold at least one 64-byte frame")


class LinkCounters(NamedTuple):
    """Snapshot of the link's counters."""

    frames_sent: int  # frames handed to the driver
    bytes_sent: int
    guidance_queued: int
    guidance_sent: int
    guidance_dropped: int  # oldest GUIDANCE dropped from a full queue
    guidance_expired: int  # queued GUIDANCE whose validity ran out before it could be written (stale, not sent)
    config_sent: int  # CONFIG transmissions, retries included
    config_retried: int
    config_acked: int
    config_failed: int  # no ACK after every retry, or ACK result not OK
    heartbeats_sent: int
    heartbeats_received: int
    frames_received: int
    crc_errors: int
    framing_errors: int
    overflow_errors: int
    length_errors: int
    unknown_id_errors: int
    rx_seq_gaps: int  # device frames missing by sequence number
    reconnects: int  # successful reopens after the port vanished
    open_failures: int
    port_errors: int  # times the port failed under us
    losses: int  # CONNECTED -> LOST transitions
    callback_errors: int  # exceptions raised by the on_message callback (swallowed, counted)
    tx_discarded: int  # frames cut off mid-write when the port vanished


class ConfigResult(NamedTuple):
    """Outcome of :meth:`Link.send_config`."""

    ok: bool
    result: AckResult | None  # None: no ACK came
    attempts: int
    rtt_ns: int | None  # CONFIG -> ACK round trip of the acknowledged attempt
