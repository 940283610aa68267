"""Device simulator: the belt's microcontroller at the far end of a real pseudo-terminal (SPEC §15–16).

The simulator owns the master side of an ``os.openpty()`` pair and publishes the slave behind a stable
symlink (:attr:`DeviceSim.port`), which the host opens like any serial port. It decodes frames with the
same :class:`~mhhtof.firmware_io.framing.FrameDecoder`, drives a belt and an earcon player model
(``device_model.py``), answers CONFIG with ACK, sends HEARTBEAT and DEVICE_STATUS each second, turns every
motor off when the last GUIDANCE's validity expires (and logs the time), and logs every cue.

Fault injection on the host -> device bytes (:class:`FaultConfig`): dropped bytes, corrupted bytes
(XOR with a non-zero value, so a corrupted byte always differs), a delay, and disconnection
(:meth:`DeviceSim.disconnect`): the symlink is removed and the pty closed, so the host's file
descriptor fails for real (EIO) and its reconnect logic reopens the path once the simulator has
re-pointed it at a fresh pty.

Corruption is tracked as ground truth (``fault_injection.py``): every decoded frame span is marked
*tainted* when the bytes the decoder receives for it are not one frame as it was sent (a fault that leaves
the frame intact, such as a lost idle 0x00, taints nothing), so the simulator counts corrupted frames that
were rejected and the ones that slipped through the CRC (``DeviceStats``).
"""

from __future__ import annotations

import collections
import os
import select
import tempfile
import threading
import time
import tty
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from mhhtof.firmware_io.device_model import BeltConfig, BeltModel, CueEvent, EarconPlayer, Watchdog
from mhhtof.firmware_io.fault_injection import FaultConfig, FaultInjector
from mhhtof.firmware_io.framing import Frame, FrameDecoder, FrameStatus, encode_for_wire
from mhhtof.firmware_io.messages_generated import (
    Ack,
    AckResult,
    Config,
    DeviceStatus,
    FaultBits,
    Guidance,
    Heartbeat,
    Role,
    StatusBits,
)

__all__ = ["DeviceSim", "DeviceSimConfig", "DeviceStats", "FaultConfig"]


@dataclass(frozen=True)
class DeviceSimConfig:
    """The simulated device."""

    belt: BeltConfig = field(default_factory=BeltConfig)
    """Configuration at power-up (CONFIG replaces it)."""
    heartbeat_period_s: float = 1.0
    """HEARTBEAT period [s] (SPEC §16: 1 Hz)."""
    status_period_s: float = 1.0
    """DEVICE_STATUS period [s]."""
    peer_loss_timeout_s: float = 3.0
    """Motors off and PEER_LOST after this long without a host HEARTBEAT [s]."""
    earcon_duration_ms: int = 300
    """Length of an earcon [ms]."""
    record_frames: bool = False
    """Keep every accepted frame in :attr:`DeviceSim.frames` (for tests and the selftest)."""
    cue_log_capacity: int = 1_000_000
    """Cue log entries kept (oldest dropped beyond)."""
    battery_mv: int = 3900
    """Reported battery voltage [mV]."""

    def __post_init__(self) -> None:
        for name in ("heartbeat_period_s", "status_period_s", "peer_loss_timeout_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0 s")
        if self.earcon_duration_ms < 0:
            raise ValueError("earcon_duration_ms: must be >= 0")
        if self.cue_log_capacity < 1:
            raise ValueError("cue_log_capacity: must be >= 1")
        if not 0 <= self.battery_mv <= 0xFFFF:
            raise ValueError(f"battery_mv: {self.battery_mv} is not in 0..65535 mV")


class DeviceStats(NamedTuple):
    """Device-side counters; the fault ground truth is in the second block."""

    frames_ok: int
    framing_errors: int
    overflow_errors: int
    length_errors: int
    unknown_id_errors: int
    crc_errors: int
    guidance_received: int
    config_received: int
    heartbeats_received: int
    frames_sent: int
    tx_bytes_dropped: int  # device -> host bytes dropped because nobody read the pty
    motors_on: bool
    watchdog_expiries: int
    earcons_played: int
    disconnects: int
    bytes_dropped: int
    bytes_corrupted: int
    frames_touched: int  # original host frames that lost or had a byte changed
    tainted_accepted: int  # decoded frame spans with a fault that passed every check (CRC slip-through)
    tainted_rejected: int
    clean_rejected: int  # rejected spans no fault touched (partial frames around (re)connects)


class _Pty:
    def __init__(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)  # no echo, no line discipline: bytes pass untouched
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self.slave)

    def close(self) -> None:
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


class DeviceSim:
    """The simulated belt; use as a context manager or ``start()`` / ``stop()``. Thread-safe controls."""

    def __init__(self, config: DeviceSimConfig | None = None, faults: FaultConfig | None = None,
                 port_dir: str | os.PathLike[str] | None = None) -> None:
        self.config = config or DeviceSimConfig()
        self._injector = FaultInjector(faults)
        self._own_dir = port_dir is None
        self._dir = Path(tempfile.mkdtemp(prefix="mhhtof-sim-")) if port_dir is None else Path(port_dir)
        self.port = str(self._dir / "tty")
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._running = False
        self._stopped = threading.Event()  # ends a simulated unplugged period early on stop()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        self._commands: collections.deque[tuple[str, float]] = collections.deque()
        self._pty: _Pty | None = None
        self._t0_ns = time.perf_counter_ns()
        self._decoder = FrameDecoder()
        self._belt = BeltModel(self.config.belt)
        self._earcons = EarconPlayer(self.config.earcon_duration_ms)
        self._watchdog = Watchdog()
        self._wd_deadline_ns = 0
        self._tx = bytearray()
        self._seq = 0
        self._delayed: collections.deque[tuple[int, bytes]] = collections.deque()
        self.cue_log: collections.deque[CueEvent] = collections.deque(maxlen=self.config.cue_log_capacity)
        self.frames: list[Frame] = []
        self._last_host_hb_ns: int | None = None
        self.last_disconnect_ns = 0  # perf_counter_ns when the port last vanished
        self.last_reopen_ns = 0  # ... and when it was back
        self._greeted = False
        self._peer_lost = False
        self._config_invalid = False  # the last CONFIG was refused (FaultBits.CONFIG_INVALID until a valid one)
        self._command_invalid = False  # the last GUIDANCE was out of range (FaultBits.COMMAND_INVALID)
        self._c = collections.Counter()
        self.error: BaseException | None = None  # what stopped the simulator thread, if it died

    # ------------------------------------------------------------------ controls (any thread)
    def start(self) -> DeviceSim:
        if self._wake_r < 0:
            raise RuntimeError("DeviceSim.start: this simulator was stopped; make a new one")
        self._open_pty()
        self._running = True
        self._thread = threading.Thread(target=self._run_guarded, name="mhhtof-device-sim", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._running = False
        self._stopped.set()
        self._wake()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self._close_pty()
        wake_r, wake_w, self._wake_r, self._wake_w = self._wake_r, self._wake_w, -1, -1
        for fd in (wake_r, wake_w):  # once only: a closed number may be reused by the next open()
            if fd >= 0:
                os.close(fd)
        if self._own_dir:
            try:
                self._dir.rmdir()
            except OSError:
                pass

    def __enter__(self) -> DeviceSim:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def set_faults(self, faults: FaultConfig) -> None:
        with self._lock:
            self._injector.configure(faults)

    @property
    def faults(self) -> FaultConfig:
        return self._injector.faults

    def disconnect(self, down_s: float = 0.0) -> None:
        """Make the port vanish (host sees EIO), and reappear at the same path after ``down_s``."""
        if down_s < 0:
            raise ValueError("down_s: must be >= 0")
        with self._lock:
            self._commands.append(("disconnect", down_s))
        self._wake()

    def stats(self) -> DeviceStats:
        with self._lock:
            d = self._decoder.counters
            c = self._c
            return DeviceStats(d.frames_ok, d.framing_errors, d.overflow_errors, d.length_errors,
                               d.unknown_id_errors, d.crc_errors, c["guidance"], c["config"], c["heartbeat"],
                               c["frames_sent"], c["tx_dropped"], self._belt.motors_on, self._watchdog.expiries,
                               self._earcons.played, c["disconnects"], self._injector.bytes_dropped,
                               self._injector.bytes_corrupted, self._injector.frames_touched,
                               c["tainted_accepted"], c["tainted_rejected"],
                               c["clean_rejected"])

    @property
    def motors_on(self) -> bool:
        return self._belt.motors_on

    @property
    def belt_config(self) -> BeltConfig:
        return self._belt.config

    def motors_off_events(self) -> list[CueEvent]:
        with self._lock:
            return [e for e in self.cue_log if e.kind == "motors_off"]

    # ------------------------------------------------------------------ pty
    def _open_pty(self) -> None:
        self._pty = _Pty()
        tmp = self._dir / "tty.new"
        try:
            tmp.unlink()
        except FileNotFoundError:
            pass
        os.symlink(self._pty.path, tmp)
        os.replace(tmp, self.port)  # atomic re-point: the host never sees a half-made link
        self._decoder.reset()
        self._tx.clear()
        self._greeted = False

    def _close_pty(self) -> None:
        try:
            os.unlink(self.port)
        except FileNotFoundError:
            pass
        if self._pty is not None:
            self._pty.close()
            self._pty = None

    def _wake(self) -> None:
        if self._wake_w < 0:
            return  # closed
        try:
            os.write(self._wake_w, b"\x01")
        except OSError:
            pass

    def _now_ms(self, now_ns: int) -> int:
        return ((now_ns - self._t0_ns) // 1_000_000) & 0xFFFFFFFF

    # ------------------------------------------------------------------ main loop
    def _run_guarded(self) -> None:
        try:
            self._run()
        except BaseException as exc:
            # a simulator bug: the "device" dies the way a real one would, its port vanishes (the host sees it)
            self.error = exc
            self._running = False
            self._close_pty()
            raise

    def _run(self) -> None:
        now = time.perf_counter_ns()
        next_hb = now
        next_status = now + int(self.config.status_period_s * 1e9) // 2
        while self._running:
            now = time.perf_counter_ns()
            with self._lock:
                cmd = self._commands.popleft() if self._commands else None
            if cmd is not None and cmd[0] == "disconnect":
                self._do_disconnect(cmd[1])
                continue
            if now >= next_hb:
                self._send(Heartbeat(int(Role.DEVICE), self._now_ms(now), self._status_bits()))
                next_hb = now + int(self.config.heartbeat_period_s * 1e9)
            if now >= next_status:
                self._send(self._device_status())
                next_status = now + int(self.config.status_period_s * 1e9)
            self._tick(now)
            timeout_ns = min(next_hb, next_status) - now
            if self._watchdog.armed:
                timeout_ns = min(timeout_ns, max(0, self._wd_deadline_ns - now))
            if self._delayed:
                timeout_ns = min(timeout_ns, self._delayed[0][0] - now)
            if self._last_host_hb_ns is not None and not self._peer_lost:
                timeout_ns = min(timeout_ns, self._last_host_hb_ns + int(self.config.peer_loss_timeout_s * 1e9) - now)
            pty = self._pty
            if pty is None:
                break
            wlist = [pty.master] if self._tx else []
            try:
                readable, writable, _ = select.select([pty.master, self._wake_r], wlist, [],
                                                      max(0.0, timeout_ns / 1e9))
            except (OSError, ValueError):
                time.sleep(0.001)  # a descriptor closed under us (stop/disconnect): do not spin
                continue
            if self._wake_r in readable:
                try:
                    os.read(self._wake_r, 4096)
                except BlockingIOError:
                    pass
            if pty.master in readable:
                try:
                    data = os.read(pty.master, 4096)
                except (BlockingIOError, InterruptedError):
                    data = b""
                except OSError:
                    data = b""  # EIO: nobody holds the slave; impossible while we keep it open
                if data:
                    self._receive(data, time.perf_counter_ns())
            if self._delayed:
                t = time.perf_counter_ns()
                while self._delayed and self._delayed[0][0] <= t:
                    self._process(self._delayed.popleft()[1], t)
            if writable and self._tx:
                try:
                    n = os.write(pty.master, self._tx)
                    del self._tx[:n]
                except BlockingIOError:
                    pass
                except OSError:
                    self._tx.clear()

    def _do_disconnect(self, down_s: float) -> None:
        now = time.perf_counter_ns()
        self._close_pty()
        with self._lock:
            self._c["disconnects"] += 1
            self.last_disconnect_ns = now
        self._motors_off(now, "disconnect")
        self._delayed.clear()
        if down_s > 0:
            self._stopped.wait(down_s)  # the device is unplugged: it does nothing (stop() ends this)
        if not self._running:
            return  # stopped while unplugged: no new pty that nobody would close
        self._open_pty()
        with self._lock:
            self.last_reopen_ns = time.perf_counter_ns()

    def _tick(self, now: int) -> None:
        if self._watchdog.tick(self._now_ms(now)):
            self._belt.off()
            self._log(now, "motors_off", reason="validity")
        if (self._last_host_hb_ns is not None and not self._peer_lost
                and now - self._last_host_hb_ns > self.config.peer_loss_timeout_s * 1e9):
            self._peer_lost = True
            self._motors_off(now, "peer_lost")

    def _motors_off(self, now: int, reason: str) -> None:
        was_on = self._belt.motors_on
        self._belt.off()
        if self._watchdog.armed:
            self._watchdog.armed = False
        if was_on:
            self._log(now, "motors_off", reason=reason)

    def _log(self, now: int, kind: str, g: Guidance | None = None, earcon_id: int = 0, reason: str = "") -> None:
        with self._lock:
            if g is None:
                self.cue_log.append(CueEvent(now, kind, 0, 0, 0, 0, 0, earcon_id, reason))
            else:
                self.cue_log.append(CueEvent(now, kind, g.command_counter, g.tactor_index, g.intensity,
                                             g.speed_cue, g.hazard, g.earcon_id, reason))

    # ------------------------------------------------------------------ rx path
    def _receive(self, data: bytes, now: int) -> None:
        delay = self._injector.faults.delay_ms
        if delay > 0:
            self._delayed.append((now + int(delay * 1e6), data))
        else:
            self._process(data, now)

    def _process(self, data: bytes, now: int) -> None:
        with self._lock:
            pieces = self._injector.spans(data)
        for piece, tainted in pieces:
            for status, frame in self._decoder.feed_events(piece):
                self._outcome(status, frame, tainted, now)

    def _outcome(self, status: FrameStatus, frame: Frame | None, tainted: bool, now: int) -> None:
        if status is FrameStatus.OK:
            if tainted:
                with self._lock:
                    self._c["tainted_accepted"] += 1
            if frame is not None:
                self._handle(frame, now)
        else:
            with self._lock:
                self._c["tainted_rejected" if tainted else "clean_rejected"] += 1

    def _handle(self, frame: Frame, now: int) -> None:
        if self.config.record_frames:
            self.frames.append(frame)
        msg_id = frame.msg_id
        if msg_id == Guidance.MSG_ID:
            g = Guidance.unpack(frame.payload)
            with self._lock:
                self._c["guidance"] += 1
            self._log(now, "guidance", g)
            was_on = self._belt.motors_on
            self._command_invalid = not self._belt.apply(g)
            if self._command_invalid:
                # out of range for this belt (tactor index, a level): motors off, and say so in the fault bits
                self._watchdog.armed = False
                if was_on:
                    self._log(now, "motors_off", reason="invalid_command")
            else:
                cfg = self._belt.config
                self._watchdog.feed(self._now_ms(now), g.validity_ms, cfg.watchdog_ms)
                # the instant the millisecond watchdog (the C twin's clock) reaches its deadline
                self._wd_deadline_ns = self._t0_ns + ((now - self._t0_ns) // 1_000_000 + min(
                    g.validity_ms, cfg.watchdog_ms)) * 1_000_000
                if g.validity_ms == 0:
                    self._tick(now)
            if self._earcons.update(g.earcon_id, now):
                self._log(now, "earcon", earcon_id=g.earcon_id)
        elif msg_id == Config.MSG_ID:
            msg = Config.unpack(frame.payload)
            with self._lock:
                self._c["config"] += 1
            try:
                new = BeltConfig.from_message(msg)
                result = AckResult.OK
            except ValueError:
                new, result = None, AckResult.INVALID
            self._config_invalid = new is None
            if new is not None:
                self._belt.reconfigure(new)
                self._watchdog.armed = False
                self._log(now, "config")
            self._send(Ack(Config.MSG_ID, frame.seq, int(result), msg.config_id))
        elif msg_id == Heartbeat.MSG_ID:
            hb = Heartbeat.unpack(frame.payload)
            if hb.role == Role.HOST:
                with self._lock:
                    self._c["heartbeat"] += 1
                self._last_host_hb_ns = now
                self._peer_lost = False
                if not self._greeted:
                    # answer the first host HEARTBEAT on a (new) port at once, so a reconnect completes
                    # in one round trip instead of waiting up to a heartbeat period
                    self._greeted = True
                    self._send(Heartbeat(int(Role.DEVICE), self._now_ms(now), self._status_bits()))

    # ------------------------------------------------------------------ tx path
    def _send(self, msg: NamedTuple) -> None:
        frame = encode_for_wire(msg, self._seq)
        self._seq = (self._seq + 1) & 0xFF
        if len(self._tx) > 4096:  # nobody is reading: drop rather than grow (counted)
            with self._lock:
                self._c["tx_dropped"] += len(frame)
            return
        self._tx += frame
        with self._lock:
            self._c["frames_sent"] += 1
        pty = self._pty
        if pty is not None:
            try:
                n = os.write(pty.master, self._tx)
                del self._tx[:n]
            except BlockingIOError:
                pass
            except OSError:
                self._tx.clear()

    def _status_bits(self) -> int:
        bits = 0
        if self._belt.motors_on:
            bits |= StatusBits.MOTORS_ON
        if self._belt.config.config_id != 0:
            bits |= StatusBits.CONFIGURED
        if self._watchdog.expiries and not self._watchdog.armed:
            bits |= StatusBits.WATCHDOG_EXPIRED
        if self._peer_lost:
            bits |= StatusBits.PEER_LOST
        if self._fault_bits():
            bits |= StatusBits.FAULT
        return int(bits)

    def _fault_bits(self) -> int:
        bits = 0
        if self._decoder.counters.overflow_errors:
            bits |= FaultBits.RX_OVERFLOW
        if self._config_invalid:
            bits |= FaultBits.CONFIG_INVALID
        if self._command_invalid:
            bits |= FaultBits.COMMAND_INVALID
        return int(bits)

    def _device_status(self) -> DeviceStatus:
        d = self._decoder.counters
        pct = int(np.clip((self.config.battery_mv - 3300) / 9.0, 0, 100))
        return DeviceStatus(self.config.battery_mv, pct, int(self._belt.motors_on), self._fault_bits(),
                            _sat(d.crc_errors), _sat(d.framing_errors), _sat(d.overflow_errors), _sat(d.length_errors),
                            _sat(d.unknown_id_errors), d.frames_ok & 0xFFFFFFFF, _sat(self._watchdog.expiries),
                            self._belt.config.config_id)


def _sat(value: int) -> int:
    """u16 counters saturate on the wire instead of wrapping."""
    return min(int(value), 0xFFFF)
