"""Belt, earcon player and watchdog models of the device (no I/O)."""

from __future__ import annotations

import pytest

from mhhtof.firmware_io.device_model import NO_TACTOR, BeltConfig, BeltModel, EarconPlayer, Watchdog
from mhhtof.firmware_io.messages_generated import Config, Guidance, SpeedCue


def test_watchdog_fires_once_at_the_deadline() -> None:
    wd = Watchdog()
    assert not wd.tick(0)  # never fed: nothing to switch off
    wd.feed(100, 200, 1000)
    assert not wd.tick(299)
    assert wd.tick(300)
    assert not wd.tick(301) and wd.expiries == 1


def test_watchdog_caps_validity_and_survives_clock_wrap() -> None:
    wd = Watchdog()
    wd.feed(0xFFFFFF00, 5000, 300)  # capped at 300 ms; the deadline wraps past 2^32
    assert not wd.tick(0xFFFFFFFF)
    assert not wd.tick(0x2B)  # 299 ms after feeding
    assert wd.tick(0x2C)


def test_belt_drives_one_tactor_from_the_intensity_map() -> None:
    belt = BeltModel(BeltConfig(tactor_count=8, intensity_pwm=(0, 50, 100, 200)))
    assert belt.apply(Guidance(1, 0, 200, 5, 3, int(SpeedCue.GO), 0, 0))
    assert belt.pwm.tolist() == [0, 0, 0, 0, 0, 200, 0, 0] and belt.motors_on
    assert belt.apply(Guidance(2, 0, 200, NO_TACTOR, 0, int(SpeedCue.STOP), 3, 1))
    assert not belt.motors_on and belt.speed_cue == SpeedCue.STOP
    assert belt.apply(Guidance(3, 0, 200, 2, 1, int(SpeedCue.GO), 0, 0)) and belt.motors_on
    assert not belt.apply(Guidance(4, 0, 200, 8, 1, 0, 0, 0))  # no tactor 8 on an 8-tactor belt
    assert not belt.motors_on and belt.speed_cue == SpeedCue.STOP
    assert not belt.apply(Guidance(5, 0, 200, NO_TACTOR, 0, 7, 0, 0))  # no speed cue 7, even without a tactor
    assert not belt.apply(Guidance(6, 0, 200, 1, 4, 0, 0, 0)) and not belt.motors_on  # no intensity 4


def test_belt_config_validation_names_the_field() -> None:
    with pytest.raises(ValueError, match="tactor_count"):
        BeltConfig(tactor_count=0)
    with pytest.raises(ValueError, match="intensity_pwm"):
        BeltConfig(intensity_pwm=(10, 20, 30, 40))
    with pytest.raises(ValueError, match="watchdog_ms"):
        BeltConfig.from_message(Config(1, 8, (0, 1, 2, 3), 0))


def test_earcon_is_edge_triggered() -> None:
    player = EarconPlayer(duration_ms=300)
    assert player.update(2, 0)
    assert not player.update(2, 1)  # the same state re-sent: not replayed
    assert not player.update(0, 2)
    assert player.update(2, 3) and player.update(4, 4)
    assert player.played == 3
