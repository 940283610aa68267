"""Host side of the serial link: non-blocking guidance, acknowledged CONFIG, heartbeat, loss, reconnect.

SPEC §16. One background I/O thread owns the pyserial port (opens, reads, supervises, reconnects):

- :meth:`Link.send_guidance` encodes the frame in the caller's thread (a few µs) and writes it at once
  when nothing is queued, else appends it to a bounded queue; it never blocks. When the queue is full the
  OLDEST queued GUIDANCE is dropped (GUIDANCE is idempotent state: the newest one matters) and counted.
  A queued GUIDANCE whose validity runs out before it reaches the driver (the port was gone, say) is
  stale: it is discarded and counted (``guidance_expired``), so a reconnect never replays old cues
  (earcons included); one with ``validity_ms == 0`` ("motors off now") is always delivered.
- :meth:`Link.send_config` sends CONFIG and waits for the matching ACK, retransmitting 3 times 50 ms
  apart (defaults); :meth:`Link.send_config_async` returns a ``concurrent.futures.Future`` instead.
- A HEARTBEAT goes out every second (and at once after every (re)open). The link is CONNECTED while
  device HEARTBEATs arrive, LOST after 3 s without one, RECONNECTING while the port is gone: on
  ``SerialException`` / ``OSError`` the port is closed and reopened with exponential back-off.
- :attr:`Link.counters` is a consistent snapshot of every counter.

Writes use ``os.write`` on the port's non-blocking file descriptor: from the caller's thread when nothing is
queued (no thread hand-off), else from the I/O thread once ``select`` reports the port writable. pyserial's
own ``write`` with ``write_timeout=0`` is not used because it retries EAGAIN in a loop when the driver
buffer is full, which would stall its caller. Ports without a file descriptor (``loop://``, ``socket://``)
fall back to polling and blocking writes in the I/O thread (the caller still never blocks).
"""

from __future__ import annotations

import collections
import os
import select
import threading
import time
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from dataclasses import dataclass, field
from typing import Callable, NamedTuple

import serial

from mhhtof.firmware_io.framing import Frame, FrameDecoder, decode_message, encode_for_wire
from mhhtof.firmware_io.link_config import ConfigResult, LinkConfig, LinkCounters, LinkState
from mhhtof.firmware_io.messages_generated import (
    Ack,
    AckResult,
    Config,
    DeviceStatus,
    Guidance,
    Heartbeat,
    Role,
    StatusBits,
)

__all__ = ["ConfigResult", "Link", "LinkConfig", "LinkCounters", "LinkState"]

_SENT_COUNTER = {"guidance": "guidance_sent", "config": "config_sent", "heartbeat": "heartbeats_sent"}


@dataclass
class _PendingConfig:
    msg: Config
    future: Future
    attempts: int = 0
    deadline_ns: int = 0
    sent_ns: dict[int, int] = field(default_factory=dict)  # seq -> perf_counter_ns of that attempt


class Link:
    """The host end of the serial link. ``with Link(LinkConfig(port)) as link: link.send_guidance(g)``."""

    def __init__(self, config: LinkConfig, on_message: Callable[[Frame, NamedTuple], None] | None = None,
                 on_state_change: Callable[[LinkState, LinkState], None] | None = None) -> None:
        """``on_message(frame, msg)`` runs in the I/O thread for every frame received;
        ``on_state_change(old, new)`` on every state change (I/O thread, or the caller of start/stop).
        Both must be quick; an exception they raise is counted (``callback_errors``) and swallowed."""
        self.config = config
        self._on_message = on_message
        self._on_state_change = on_state_change
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        self._guidance: collections.deque[tuple[bytes, int | None]] = collections.deque()  # (frame, expiry ns)
        self._control: collections.deque[tuple[str, bytes]] = collections.deque()
        self._config_requests: collections.deque[_PendingConfig] = collections.deque()
        self._pending: _PendingConfig | None = None
        self._seq = 0
        self._c = collections.Counter()
        self._state = LinkState.CLOSED
        self._state_since_ns = time.perf_counter_ns()
        self._device_status: DeviceStatus | None = None
        self._running = False
        self._thread: threading.Thread | None = None
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        self._decoder = FrameDecoder()
        # driver buffer, shared by the I/O thread and send_guidance's direct path (under self._lock)
        self._fd: int | None = None
        self._tx = bytearray()
        self._tx_frames: collections.deque[tuple[int, str]] = collections.deque()  # (stream end offset, kind)
        self._queued_total = 0  # bytes put into _tx since the port opened
        self._written_total = 0  # bytes written since the port opened
        self._tx_busy = False
        self._t0_ns = time.perf_counter_ns()
        self._last_rx_seq: int | None = None
        self._last_hb_rx_ns = 0
        self.error: BaseException | None = None  # what stopped the I/O thread, if it died

    # ------------------------------------------------------------------ public API (any thread)
    def start(self) -> Link:
        if self._wake_r < 0:
            raise RuntimeError("Link.start: this link was closed; make a new one")
        if self._running:
            return self
        self._running = True
        self._set_state(LinkState.RECONNECTING)
        self.error = None
        self._thread = threading.Thread(target=self._run_guarded, name="mhhtof-link", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the I/O thread and close the port (pending CONFIGs fail)."""
        self._running = False
        self._wake()
        if self._thread is not None:
            if self._thread is not threading.current_thread():  # stop() from a callback: the loop just ends
                self._thread.join(timeout=5.0)
            self._thread = None
        with self._lock:
            pending = ([self._pending] if self._pending else []) + list(self._config_requests)
            self._pending = None
            self._config_requests.clear()
        for p in pending:
            if not p.future.done():
                p.future.set_result(ConfigResult(False, None, p.attempts, None))
        self._set_state(LinkState.CLOSED)

    def close(self) -> None:
        self.stop()
        wake_r, wake_w, self._wake_r, self._wake_w = self._wake_r, self._wake_w, -1, -1
        for fd in (wake_r, wake_w):  # once only: a closed number may be reused by the next open()
            if fd >= 0:
                os.close(fd)

    def __enter__(self) -> Link:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def send_guidance(self, msg: Guidance) -> bool:
        """Send one GUIDANCE; never blocks. False when it displaced an older queued GUIDANCE.

        When nothing is queued and the port is open, the frame is written straight to the non-blocking
        file descriptor from the caller's thread (a few µs, no wake-up of the I/O thread, no GIL
        ping-pong); otherwise, or for whatever the driver did not take, it goes through the queue.
        """
        if not isinstance(msg, Guidance):
            raise ValueError(f"msg: send_guidance takes a Guidance, got {type(msg).__name__}")
        dropped = False
        with self._lock:
            frame = encode_for_wire(msg, self._seq)  # ValueError naming the field, before any state change
            self._seq = (self._seq + 1) & 0xFF
            self._c["guidance_queued"] += 1
            fd = self._fd
            if fd is not None and not self._tx and not self._guidance and not self._control:
                self._tx += frame
                self._queued_total += len(frame)
                self._tx_frames.append((self._queued_total, "guidance"))
                try:
                    self._wrote(os.write(fd, self._tx))
                except OSError:
                    pass  # full or failing: the I/O thread writes the rest or finds the error
                if not self._tx:
                    return True
                self._tx_busy = True
            else:
                if len(self._guidance) + len(self._control) >= self.config.queue_capacity and self._guidance:
                    self._guidance.popleft()
                    self._c["guidance_dropped"] += 1
                    dropped = True
                expires = time.perf_counter_ns() + msg.validity_ms * 1_000_000 if msg.validity_ms else None
                self._guidance.append((frame, expires))
        self._wake()
        return not dropped

    def send_config_async(self, msg: Config) -> Future:
        """Send CONFIG; the future resolves to a :class:`ConfigResult` after the ACK or the last retry."""
        if not isinstance(msg, Config):
            raise ValueError(f"msg: send_config takes a Config, got {type(msg).__name__}")
        msg.pack()  # ValueError naming a field that does not fit, in the caller's thread
        fut: Future = Future()
        with self._lock:
            self._config_requests.append(_PendingConfig(msg, fut))
        self._wake()
        return fut

    def send_config(self, msg: Config, timeout_s: float | None = None) -> ConfigResult:
        """Send CONFIG and wait for its ACK; never hangs.

        Gives up after ``timeout_s`` (default: every retry's wait plus 1 s of queueing), or at once when the
        link is not running, and returns a failed :class:`ConfigResult`.
        """
        if not self._running:
            return ConfigResult(False, None, 0, None)
        cfg = self.config
        if timeout_s is None:
            timeout_s = (cfg.config_retries + 1) * cfg.config_retry_interval_s + 1.0
        fut = self.send_config_async(msg)
        try:
            return fut.result(timeout=timeout_s)
        except FutureTimeout:
            with self._lock:
                attempts, ours = 0, False
                if self._pending is not None and self._pending.future is fut:
                    attempts, ours, self._pending = self._pending.attempts, True, None
                elif any(p.future is fut for p in self._config_requests):
                    ours = True
                    self._config_requests = collections.deque(p for p in self._config_requests if p.future is not fut)
                if ours:
                    self._c["config_failed"] += 1
            if not ours and fut.done():  # the ACK won the race
                return fut.result()
            return ConfigResult(False, None, attempts, None)

    @property
    def state(self) -> LinkState:
        return self._state

    @property
    def counters(self) -> LinkCounters:
        with self._lock:
            c = self._c
            d = self._decoder.counters
            return LinkCounters(c["frames_sent"], c["bytes_sent"], c["guidance_queued"], c["guidance_sent"],
                                c["guidance_dropped"], c["guidance_expired"], c["config_sent"], c["config_retried"],
                                c["config_acked"], c["config_failed"], c["heartbeats_sent"], c["heartbeats_received"],
                                d.frames_ok,
                                d.crc_errors, d.framing_errors, d.overflow_errors, d.length_errors,
                                d.unknown_id_errors, c["rx_seq_gaps"], c["reconnects"], c["open_failures"],
                                c["port_errors"], c["losses"], c["callback_errors"], c["tx_discarded"])

    @property
    def heartbeat_age_s(self) -> float | None:
        """Seconds since the last device HEARTBEAT (None while the port is not open)."""
        if self._state in (LinkState.CLOSED, LinkState.RECONNECTING):
            return None
        return (time.perf_counter_ns() - self._last_hb_rx_ns) / 1e9

    @property
    def device_status(self) -> DeviceStatus | None:
        """The last DEVICE_STATUS received, if any."""
        return self._device_status

    @property
    def queue_depth(self) -> int:
        with self._lock:
            return len(self._guidance) + len(self._control)

    def wait_for_state(self, states: LinkState | tuple[LinkState, ...], timeout_s: float) -> bool:
        """Block until the state is one of ``states``; False on timeout."""
        wanted = states if isinstance(states, tuple) else (states,)
        with self._changed:
            return self._changed.wait_for(lambda: self._state in wanted, timeout=timeout_s)

    def flush(self, timeout_s: float) -> bool:
        """Block until every queued frame has been handed to the driver; False on timeout."""
        with self._changed:
            return self._changed.wait_for(lambda: not self._guidance and not self._control and not self._tx_busy,
                                          timeout=timeout_s)

    # ------------------------------------------------------------------ I/O thread

    def _wake(self) -> None:
        if self._wake_w < 0:
            return  # closed
        try:
            os.write(self._wake_w, b"\x01")
        except (BlockingIOError, OSError):
            pass  # a wake-up is already pending (pipe full) or we are closing

    def _set_state(self, state: LinkState) -> None:
        with self._changed:
            old = self._state
            if state is old:
                return
            if state is LinkState.LOST and old is LinkState.CONNECTED:
                self._c["losses"] += 1
            self._state = state
            self._state_since_ns = time.perf_counter_ns()
            self._changed.notify_all()
        if self._on_state_change is not None:
            try:
                self._on_state_change(old, state)
            except Exception:  # noqa: BLE001 - a caller's bug must not kill the link
                with self._lock:
                    self._c["callback_errors"] += 1

    def _next_seq(self) -> int:
        seq = self._seq
        self._seq = (seq + 1) & 0xFF
        return seq

    def _queue_heartbeat(self, now: int) -> None:
        bits = StatusBits.PEER_LOST if self._state is LinkState.LOST else 0
        hb = Heartbeat(int(Role.HOST), ((now - self._t0_ns) // 1_000_000) & 0xFFFFFFFF, int(bits))
        with self._lock:
            self._control.append(("heartbeat", encode_for_wire(hb, self._next_seq())))

    def _open(self) -> serial.SerialBase | None:
        try:
            port = serial.serial_for_url(self.config.port, baudrate=self.config.baud, timeout=0, write_timeout=0)
        except (serial.SerialException, OSError, ValueError):
            with self._lock:
                self._c["open_failures"] += 1
            return None
        return port

    def _run_guarded(self) -> None:
        try:
            self._run()
        except BaseException as exc:
            # an unexpected failure: say so (state CLOSED, .error) instead of pretending to be connected
            self.error = exc
            self._running = False
            self._set_state(LinkState.CLOSED)
            raise

    def _run(self) -> None:
        cfg = self.config
        backoff = 0.0  # the first open is tried at once
        flap = 0.0  # back-off for a port that fails right after opening
        ever_opened = False
        while self._running:
            if backoff > 0:
                self._sleep(backoff)
                if not self._running:
                    break
            port = self._open()
            if port is None:
                backoff = min(max(2 * backoff, cfg.backoff_min_s), cfg.backoff_max_s)
                continue
            if ever_opened:
                with self._lock:
                    self._c["reconnects"] += 1
            ever_opened = True
            opened_ns = time.perf_counter_ns()
            try:
                self._serve(port)
            except (serial.SerialException, OSError):
                with self._lock:
                    self._c["port_errors"] += 1
            finally:
                try:
                    port.close()
                except (serial.SerialException, OSError):
                    pass
            # a port that served a while is retried at once (the device is often back already, e.g. a USB
            # re-enumeration); one that fails right after opening backs off, so a flapping port cannot spin
            if time.perf_counter_ns() - opened_ns > 1e9:
                backoff = flap = 0.0
            else:
                backoff = flap = min(max(2 * flap, cfg.backoff_min_s), cfg.backoff_max_s)
            if self._running:
                self._set_state(LinkState.RECONNECTING)

    def _sleep(self, seconds: float) -> None:
        """Back-off wait: the whole period (queued frames must not cut it short); only stop() ends it early."""
        end = time.perf_counter_ns() + int(seconds * 1e9)
        while self._running:
            left = (end - time.perf_counter_ns()) / 1e9
            if left <= 0:
                return
            try:
                r, _, _ = select.select([self._wake_r], [], [], left)
                if r:
                    os.read(self._wake_r, 4096)
            except BlockingIOError:
                pass
            except (OSError, ValueError):
                time.sleep(left)

    def _serve(self, port: serial.SerialBase) -> None:
        """Run the open port until it fails (raises) or the link stops."""
        try:
            fd: int | None = port.fileno()
        except (AttributeError, NotImplementedError, serial.SerialException, OSError):
            fd = None
        if fd is None:
            # no descriptor to write non-blocking: such ports (loop://, socket://) are written by the I/O
            # thread only, with pyserial's blocking write (loop:// refuses any write under a zero timeout)
            port.write_timeout = None
        self._decoder.reset()
        self._last_rx_seq = None
        self._last_hb_rx_ns = time.perf_counter_ns()  # the loss timer starts at open
        with self._lock:
            self._tx.clear()
            self._tx_frames.clear()
            self._queued_total = self._written_total = 0
            self._fd = fd  # callers may now write directly (see send_guidance)
        self._set_state(LinkState.WAITING)
        try:
            self._serve_loop(port, fd)
        finally:
            with self._lock:
                self._fd = None
                # handed to the driver buffer but never fully written: the port went away under them
                self._c["tx_discarded"] += len(self._tx_frames)
                self._tx.clear()
                self._tx_frames.clear()
                self._tx_busy = False

    def _serve_loop(self, port: serial.SerialBase, fd: int | None) -> None:
        cfg = self.config
        hb_period_ns = int(cfg.heartbeat_period_s * 1e9)
        next_hb = time.perf_counter_ns()  # a HEARTBEAT at once: the device answers, the link connects
        while self._running:
            now = time.perf_counter_ns()
            if now >= next_hb:
                self._queue_heartbeat(now)
                next_hb = now + hb_period_ns
            self._config_timers(now)
            if self._state in (LinkState.CONNECTED, LinkState.WAITING) and \
                    now - self._last_hb_rx_ns > cfg.loss_timeout_s * 1e9:
                self._set_state(LinkState.LOST)
            with self._lock:
                self._fill_tx()
                want_write = bool(self._tx)
            timeout = (next_hb - now) / 1e9
            pending = self._pending  # once: send_config() may clear it from another thread meanwhile
            if pending is not None:
                timeout = min(timeout, max(0.0, (pending.deadline_ns - now) / 1e9))
            if self._state is not LinkState.LOST:
                timeout = min(timeout, max(0.0, (self._last_hb_rx_ns + cfg.loss_timeout_s * 1e9 - now) / 1e9))
            if fd is None:
                readable, writable = port.in_waiting > 0, want_write
                if not readable:
                    time.sleep(max(0.0, min(timeout, cfg.poll_interval_s)))
            else:
                r, w, _ = select.select([fd, self._wake_r], [fd] if want_write else [], [], max(0.0, timeout))
                if self._wake_r in r:
                    try:
                        os.read(self._wake_r, 4096)
                    except BlockingIOError:
                        pass
                readable, writable = fd in r, fd in w
            if readable:
                data = os.read(fd, 4096) if fd is not None else port.read(port.in_waiting)
                if not data:
                    raise serial.SerialException("port closed by the device (read returned nothing)")
                self._receive(data)
            if writable:
                with self._changed:
                    if self._tx:
                        try:
                            n = os.write(fd, self._tx) if fd is not None else port.write(bytes(self._tx))
                        except BlockingIOError:
                            n = 0  # the driver filled up again since select(); try on the next round
                        self._wrote(n or 0)

    # --- transmit buffer; every method below runs with self._lock held
    def _fill_tx(self) -> None:
        """Move whole frames from the queues into the driver buffer, control traffic first; stale
        GUIDANCE (validity run out while queued) is discarded."""
        now = time.perf_counter_ns()
        while len(self._tx) < self.config.tx_buffer_bytes and (self._control or self._guidance):
            if self._control:
                kind, frame = self._control.popleft()
            else:
                frame, expires = self._guidance.popleft()
                if expires is not None and now >= expires:
                    self._c["guidance_expired"] += 1
                    continue
                kind = "guidance"
            self._tx += frame
            self._queued_total += len(frame)
            self._tx_frames.append((self._queued_total, kind))
        self._tx_busy = bool(self._tx)

    def _wrote(self, n: int) -> None:
        """n bytes of the driver buffer went out."""
        if n <= 0:
            return
        del self._tx[:n]
        self._written_total += n
        self._c["bytes_sent"] += n
        while self._tx_frames and self._tx_frames[0][0] <= self._written_total:  # its last byte went out
            _, kind = self._tx_frames.popleft()
            self._c["frames_sent"] += 1
            self._c[_SENT_COUNTER[kind]] += 1
        if not self._tx:
            self._tx_busy = False
            self._changed.notify_all()

    def _config_timers(self, now: int) -> None:
        cfg = self.config
        with self._lock:
            p = self._pending
            if p is None and self._config_requests:
                p = self._pending = self._config_requests.popleft()
            if p is None or now < p.deadline_ns:
                return
            if p.attempts > cfg.config_retries:
                self._pending = None
                self._c["config_failed"] += 1
                fail: _PendingConfig | None = p
            else:
                fail = None
                seq = self._next_seq()
                self._control.append(("config", encode_for_wire(p.msg, seq)))
                if p.attempts:
                    self._c["config_retried"] += 1
                p.attempts += 1
                p.sent_ns[seq] = now
                p.deadline_ns = now + int(cfg.config_retry_interval_s * 1e9)
        if fail is not None:
            fail.future.set_result(ConfigResult(False, None, fail.attempts, None))

    def _receive(self, data: bytes) -> None:
        now = time.perf_counter_ns()
        frames = self._decoder.feed(data)
        for frame in frames:
            if self._last_rx_seq is not None:
                gap = (frame.seq - self._last_rx_seq - 1) & 0xFF
                if gap:
                    with self._lock:
                        self._c["rx_seq_gaps"] += gap
            self._last_rx_seq = frame.seq
            msg = decode_message(frame)
            if frame.msg_id == Heartbeat.MSG_ID and msg.role == Role.DEVICE:  # type: ignore[attr-defined]
                with self._lock:
                    self._c["heartbeats_received"] += 1
                self._last_hb_rx_ns = now
                if self._state is not LinkState.CONNECTED:
                    self._set_state(LinkState.CONNECTED)
            elif frame.msg_id == Ack.MSG_ID:
                self._on_ack(msg, now)  # type: ignore[arg-type]
            elif frame.msg_id == DeviceStatus.MSG_ID:
                self._device_status = msg  # type: ignore[assignment]
            if self._on_message is not None:
                try:
                    self._on_message(frame, msg)
                except Exception:  # noqa: BLE001 - a caller's bug must not kill the link
                    with self._lock:
                        self._c["callback_errors"] += 1

    def _on_ack(self, ack: Ack, now: int) -> None:
        with self._lock:
            p = self._pending
            if p is None or ack.acked_msg_id != Config.MSG_ID or ack.ref_id != p.msg.config_id:
                return  # a late ACK of an earlier attempt or request
            self._pending = None
            ok = ack.result == AckResult.OK
            self._c["config_acked" if ok else "config_failed"] += 1
            sent = p.sent_ns.get(ack.acked_seq)
        try:
            result: AckResult | None = AckResult(ack.result)
        except ValueError:
            result = None  # a newer device's code: not OK, and not ours to name
        p.future.set_result(ConfigResult(ok, result, p.attempts, None if sent is None else now - sent))
        self._wake()
