"""The host link against the device simulator over a real pseudo-terminal."""

from __future__ import annotations

import threading
import time

import pytest

from mhhtof.firmware_io.device_model import BeltConfig
from mhhtof.firmware_io.device_sim import DeviceSim, DeviceSimConfig, FaultConfig
from mhhtof.firmware_io.link import Link, LinkConfig, LinkState
from mhhtof.firmware_io.messages_generated import AckResult, Config, FaultBits, Guidance, SpeedCue

pytestmark = pytest.mark.timeout(60)


def _g(i: int, validity_ms: int = 500, tactor: int = 1, earcon: int = 0) -> Guidance:
    return Guidance(i, i, validity_ms, tactor, 2, int(SpeedCue.KEEP), 0, earcon)


def _wait(predicate, timeout_s: float = 3.0) -> bool:
    end = time.perf_counter() + timeout_s
    while time.perf_counter() < end:
        if predicate():
            return True
        time.sleep(0.002)
    return bool(predicate())


@pytest.fixture
def sim():
    with DeviceSim(DeviceSimConfig(record_frames=True)) as s:
        yield s


@pytest.fixture
def link(sim):
    with Link(LinkConfig(sim.port, queue_capacity=64)) as lk:
        assert lk.wait_for_state(LinkState.CONNECTED, 3.0), lk.state
        yield lk


def test_link_config_validation_names_the_field() -> None:
    with pytest.raises(ValueError, match="queue_capacity"):
        LinkConfig("/dev/null", queue_capacity=0)
    with pytest.raises(ValueError, match="backoff_max_s"):
        LinkConfig("/dev/null", backoff_min_s=1.0, backoff_max_s=0.5)
    with pytest.raises(ValueError, match="port"):
        LinkConfig("")
    with pytest.raises(ValueError, match="drop_prob"):
        FaultConfig(drop_prob=1.5)
    with pytest.raises(ValueError, match="battery_mv"):
        DeviceSimConfig(battery_mv=70_000)  # would not fit DEVICE_STATUS (and kill the simulator thread)
    link = Link(LinkConfig("/nonexistent/mhhtof-port"))
    with pytest.raises(ValueError, match="takes a Guidance"):
        link.send_guidance(Config(1, 8, (0, 1, 2, 3), 100))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="GUIDANCE.hazard"):
        link.send_guidance(Guidance(1, 2, 3, 4, 1, 0, 999, 0))
    with pytest.raises(ValueError, match="CONFIG.watchdog_ms"):
        link.send_config_async(Config(1, 8, (0, 1, 2, 3), -1))
    assert link.counters.guidance_queued == 0
    link.close()


def test_guidance_reaches_the_belt_and_motors_stop_after_validity(sim, link) -> None:
    link.send_guidance(_g(1, validity_ms=150, tactor=3))
    assert _wait(lambda: sim.motors_on)
    assert sim._belt.pwm[3] > 0
    assert _wait(lambda: not sim.motors_on, 2.0)
    off = sim.motors_off_events()[-1]
    cmd = [e for e in sim.cue_log if e.kind == "guidance"][-1]
    assert off.reason == "validity"
    # the watchdog counts whole milliseconds: off at most 1 ms early. Late only by scheduling: 100 ms
    # tolerates a loaded 2-core machine yet stays well below the ~0.3 s between the simulator's other
    # wake-ups (its HEARTBEAT and DEVICE_STATUS, the host's HEARTBEAT), so it shows the deadline wake-up.
    assert 149.0 <= (off.t_ns - cmd.t_ns) / 1e6 <= 150.0 + 100.0
    assert sim.stats().watchdog_expiries == 1


def test_config_is_acknowledged_and_applied(sim, link) -> None:
    r = link.send_config(Config(7, 12, (0, 60, 120, 240), 400))
    assert r.ok and r.result is AckResult.OK and r.attempts == 1 and r.rtt_ns > 0
    assert sim.belt_config == BeltConfig(12, (0, 60, 120, 240), 400, 7)
    bad = link.send_config(Config(8, 0, (0, 1, 2, 3), 400))  # 0 tactors: the device refuses
    assert not bad.ok and bad.result is AckResult.INVALID
    assert sim.belt_config.config_id == 7
    c = link.counters
    assert (c.config_acked, c.config_failed, c.config_retried) == (1, 1, 0)


def test_config_without_ack_is_retried_three_times_50ms_apart(sim, link) -> None:
    sim.set_faults(FaultConfig(drop_prob=1.0))
    t = time.perf_counter()
    r = link.send_config(Config(9, 8, (0, 90, 170, 255), 1000))
    elapsed = time.perf_counter() - t
    assert not r.ok and r.result is None and r.attempts == 4
    assert 0.19 <= elapsed < 1.5  # 4 tries x 50 ms (1 s apart would not fit the 1.2 s default timeout)
    c = link.counters
    assert (c.config_sent, c.config_retried, c.config_failed) == (4, 3, 1)
    sim.set_faults(FaultConfig())
    assert link.send_config(Config(10, 8, (0, 90, 170, 255), 1000)).ok


def test_full_queue_drops_the_oldest_guidance_without_blocking(sim) -> None:
    link = Link(LinkConfig(sim.port, queue_capacity=4))  # not started: nothing drains the queue
    try:
        results = [link.send_guidance(_g(i)) for i in range(10)]
        assert results == [True] * 4 + [False] * 6
        assert link.counters.guidance_dropped == 6 and link.queue_depth == 4
        link.start()
        assert link.flush(3.0)
        assert _wait(lambda: sim.stats().guidance_received == 4)
        got = [e.command_counter for e in sim.cue_log if e.kind == "guidance"]
        assert got == [6, 7, 8, 9]  # the newest four survive
    finally:
        link.close()


def test_stale_queued_guidance_is_discarded_not_replayed(sim) -> None:
    link = Link(LinkConfig(sim.port, queue_capacity=16))  # not started: the commands wait in the queue
    try:
        for i in range(5):
            link.send_guidance(_g(i, validity_ms=50, earcon=1 + i))
        link.send_guidance(_g(5, validity_ms=0))  # "motors off now": delivered however old
        time.sleep(0.1)  # every validity has run out
        link.send_guidance(_g(6, validity_ms=5000))  # fresh
        link.start()
        assert link.flush(3.0)
        assert _wait(lambda: sim.stats().guidance_received == 2)
        assert [e.command_counter for e in sim.cue_log if e.kind == "guidance"] == [5, 6]
        c = link.counters
        assert (c.guidance_expired, c.guidance_sent, c.guidance_dropped) == (5, 2, 0)
        assert sim.stats().earcons_played == 0  # no stale earcon replayed
    finally:
        link.close()


def test_heartbeats_flow_both_ways_and_loss_is_detected() -> None:
    # a device that falls silent after its first HEARTBEAT (period far beyond the loss timeout)
    changes: list[tuple[LinkState, LinkState]] = []
    with DeviceSim(DeviceSimConfig(heartbeat_period_s=60.0, status_period_s=60.0)) as sim:
        with Link(LinkConfig(sim.port, loss_timeout_s=0.3, heartbeat_period_s=0.05),
                  on_state_change=lambda old, new: changes.append((old, new))) as link:
            assert link.wait_for_state(LinkState.CONNECTED, 3.0)
            assert link.wait_for_state(LinkState.LOST, 2.0)
            assert link.heartbeat_age_s >= 0.3
            c = link.counters
            assert c.losses == 1 and c.heartbeats_received >= 1 and c.heartbeats_sent >= 2
            assert _wait(lambda: sim.stats().heartbeats_received >= 2)
    news = [new for _, new in changes]
    # (a machine slow enough to miss the first answer within 0.3 s adds a WAITING -> LOST before CONNECTED)
    assert news[:2] == [LinkState.RECONNECTING, LinkState.WAITING]
    assert news[-3:] == [LinkState.CONNECTED, LinkState.LOST, LinkState.CLOSED]


def test_device_cuts_motors_when_the_host_goes_silent() -> None:
    # a long validity (5 s) that only the peer-loss timer (0.5 s without a host HEARTBEAT) can cut short;
    # the host sends HEARTBEATs every 50 ms until it closes, so the device sees the peer alive until then
    cfg = DeviceSimConfig(peer_loss_timeout_s=0.5, belt=BeltConfig(watchdog_ms=5000))
    with DeviceSim(cfg) as sim:
        with Link(LinkConfig(sim.port, heartbeat_period_s=0.05)) as link:
            assert link.wait_for_state(LinkState.CONNECTED, 3.0)
            link.send_guidance(_g(1, validity_ms=5000))
            assert _wait(lambda: sim.motors_on)
        assert _wait(lambda: not sim.motors_on, 3.0)  # well before the 5 s validity
        assert sim.motors_off_events()[-1].reason == "peer_lost"
        assert sim.stats().watchdog_expiries == 0


def test_reconnects_after_the_port_vanishes(sim, link) -> None:
    link.send_guidance(_g(1))
    assert _wait(lambda: sim.motors_on)
    t0 = time.perf_counter()
    sim.disconnect(down_s=0.3)
    assert link.wait_for_state(LinkState.RECONNECTING, 2.0)
    # writes never block while the port is gone (a long validity: not yet stale when the port is back)
    for i in range(100):
        link.send_guidance(_g(100 + i, validity_ms=10_000))
    assert link.queue_depth <= 64
    assert link.wait_for_state(LinkState.CONNECTED, 3.0)
    assert time.perf_counter() - t0 < 0.3 + 1.0
    c = link.counters
    assert c.reconnects == 1 and c.port_errors == 1 and c.open_failures >= 1
    assert _wait(lambda: any(e.kind == "guidance" and e.command_counter == 199 for e in sim.cue_log))
    # a device that loses its port fails safe at once (validity expiries of the replayed queue may follow)
    reasons = [e.reason for e in sim.motors_off_events()]
    assert reasons[0] == "disconnect" and set(reasons[1:]) <= {"validity"}


def test_earcon_and_device_status_reach_the_host(sim, link) -> None:
    link.send_guidance(_g(1, earcon=3))
    link.send_guidance(_g(2, earcon=3))
    assert _wait(lambda: sim.stats().earcons_played == 1)
    assert _wait(lambda: link.device_status is not None, 3.0)
    assert link.device_status.battery_mv == sim.config.battery_mv


def test_corruption_ground_truth_adds_up(sim, link) -> None:
    sim.set_faults(FaultConfig(corrupt_prob=0.05, drop_prob=0.01, seed=5))
    for i in range(400):
        while link.queue_depth > 32:
            time.sleep(0.0005)
        link.send_guidance(_g(i))
    link.flush(3.0)
    time.sleep(0.1)
    sim.set_faults(FaultConfig())

    def delivered() -> bool:
        return any(e.command_counter == 10_000 for e in sim.cue_log)

    # the first clean frame may be lost with the last damaged one (its delimiter lost or corrupted: merged,
    # or swallowed by the discard after an overflow), so repeat it; GUIDANCE is state, repeats are harmless
    for _ in range(5):
        link.send_guidance(_g(10_000))
        if _wait(delivered, 1.0):
            break
    assert delivered()
    s = sim.stats()
    assert s.frames_touched > 50 and s.bytes_corrupted > 0 and s.bytes_dropped > 0
    assert s.tainted_accepted <= 2  # CRC-16 odds
    assert s.clean_rejected == 0
    sent = {_g(i).pack() for i in range(400)} | {_g(10_000).pack()}
    accepted = [f.payload for f in sim.frames if f.msg_id == Guidance.MSG_ID]
    assert sum(p not in sent for p in accepted) == s.tainted_accepted
    assert len(accepted) >= 401 - s.frames_touched - 2 * 20  # collateral losses stay small


def test_delay_fault_delays_delivery(sim, link) -> None:
    sim.set_faults(FaultConfig(delay_ms=80))
    t = time.perf_counter()
    link.send_guidance(_g(42))
    assert _wait(lambda: any(e.command_counter == 42 for e in sim.cue_log))
    assert time.perf_counter() - t >= 0.075


def test_send_config_never_hangs() -> None:
    stopped = Link(LinkConfig("/nonexistent/mhhtof-port"))
    assert stopped.send_config(Config(1, 8, (0, 90, 170, 255), 1000)) == (False, None, 0, None)
    with Link(LinkConfig("/nonexistent/mhhtof-port", backoff_min_s=0.01, backoff_max_s=0.05)) as link:
        t = time.perf_counter()
        r = link.send_config(Config(1, 8, (0, 90, 170, 255), 1000), timeout_s=0.2)
        assert not r.ok and time.perf_counter() - t < 1.0
        assert link.state is LinkState.RECONNECTING
        assert _wait(lambda: link.counters.open_failures >= 2)
        assert link.send_guidance(_g(1))  # queued; never blocks


def test_a_failing_callback_is_counted_not_fatal(sim) -> None:
    def boom(frame, msg) -> None:
        raise RuntimeError("caller bug")

    with Link(LinkConfig(sim.port), on_message=boom) as link:
        assert link.wait_for_state(LinkState.CONNECTED, 3.0)
        assert _wait(lambda: link.counters.callback_errors >= 1)  # on_message runs after the state change
        assert link.send_config(Config(3, 8, (0, 90, 170, 255), 1000)).ok
        assert link.error is None


def test_package_exports_resolve() -> None:
    import mhhtof.firmware_io as fio

    assert fio.Link is Link and fio.Guidance is Guidance
    for name in fio.__all__:
        getattr(fio, name)


def test_ports_without_a_file_descriptor_are_polled() -> None:
    # pyserial's loop:// echoes what we send: our own frames come back and are decoded (and ignored,
    # a host HEARTBEAT is not the device's, so the link stays WAITING)
    with Link(LinkConfig("loop://")) as link:
        assert link.wait_for_state(LinkState.WAITING, 2.0)
        link.send_guidance(_g(1))
        assert _wait(lambda: link.counters.frames_received >= 2)
        assert link.state is LinkState.WAITING and link.counters.guidance_sent == 1


def test_refused_config_is_reported_as_a_fault() -> None:
    with DeviceSim(DeviceSimConfig(status_period_s=0.05)) as sim:
        with Link(LinkConfig(sim.port)) as link:
            assert link.wait_for_state(LinkState.CONNECTED, 3.0)
            absurd = link.send_config(Config(5, 200, (9, 1, 2, 3), 0))  # 200 tactors, level 0 on, 0 ms
            assert not absurd.ok and absurd.result is AckResult.INVALID
            assert sim.belt_config == BeltConfig()  # the defaults stay in force
            assert _wait(lambda: link.device_status is not None
                         and link.device_status.fault_bits & FaultBits.CONFIG_INVALID)
            assert link.send_config(Config(6, 8, (0, 90, 170, 255), 1000)).ok
            assert _wait(lambda: not link.device_status.fault_bits & FaultBits.CONFIG_INVALID
                         and link.device_status.config_id == 6)


def test_stop_while_unplugged_returns_at_once_and_leaks_nothing() -> None:
    import os

    fds = len(os.listdir("/proc/self/fd")) if os.path.isdir("/proc/self/fd") else None
    sim = DeviceSim().start()
    sim.disconnect(down_s=30.0)
    assert _wait(lambda: sim.stats().disconnects == 1)
    t = time.perf_counter()
    sim.stop()
    assert time.perf_counter() - t < 2.0
    assert not os.path.lexists(sim.port)
    if fds is not None:
        assert len(os.listdir("/proc/self/fd")) == fds


def test_close_from_a_callback_ends_the_link_cleanly(sim) -> None:
    links: list[Link] = []
    link = Link(LinkConfig(sim.port), on_message=lambda frame, msg: links[0].close())
    links.append(link)
    thread_count = threading.active_count()
    link.start()
    assert _wait(lambda: link.state is LinkState.CLOSED and threading.active_count() < thread_count + 1)
    assert link.error is None and link.counters.callback_errors == 0


def test_writes_never_block_when_nobody_reads_the_port() -> None:
    import os
    import tty

    master, slave = os.openpty()  # we hold the device end and never read it: the driver buffer fills up
    try:
        tty.setraw(slave)
        with Link(LinkConfig(os.ttyname(slave), queue_capacity=8)) as link:
            assert link.wait_for_state(LinkState.WAITING, 3.0)
            for i in range(5000):  # a blocking write would hang here (and trip the test timeout)
                link.send_guidance(_g(i))
            assert link.queue_depth <= 8
            c = link.counters
            assert c.guidance_queued == 5000 and c.guidance_dropped > 0
            assert c.guidance_sent + c.guidance_dropped + link.queue_depth <= 5000
    finally:
        os.close(slave)
        os.close(master)


def test_out_of_range_guidance_stops_the_belt_and_is_reported() -> None:
    with DeviceSim(DeviceSimConfig(status_period_s=0.05)) as sim:
        with Link(LinkConfig(sim.port)) as link:
            assert link.wait_for_state(LinkState.CONNECTED, 3.0)
            link.send_guidance(_g(1, validity_ms=5000, tactor=2))
            assert _wait(lambda: sim.motors_on)
            link.send_guidance(_g(2, validity_ms=5000, tactor=8))  # the belt has 8 tactors: 0..7
            assert _wait(lambda: not sim.motors_on)
            assert sim.motors_off_events()[-1].reason == "invalid_command"
            assert _wait(lambda: link.device_status is not None
                         and link.device_status.fault_bits & FaultBits.COMMAND_INVALID)
            link.send_guidance(_g(3, validity_ms=5000, tactor=7))
            assert _wait(lambda: sim.motors_on and not link.device_status.fault_bits & FaultBits.COMMAND_INVALID)
