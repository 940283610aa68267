"""The guidance mapping (runtime/guidance.py, SPEC §15): tactor and intensity from the heading error, the speed cue,
the hazard, the dwell and its escalations, the validity of held cues, and the loop with the real planner giving
SLOW then STOP before a standing obstacle."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mhhtof.firmware_io.messages_generated import SpeedCue
from mhhtof.runtime.guidance import (EARCON_HAZARD, EARCON_NONE, EARCON_STOP, NO_TACTOR, GuidanceConfig,
                                     GuidanceMapper, TimeToCollision, guidance_message, speed_cue_for, tactor_for)

pytestmark = pytest.mark.usefixtures("warm_planner_kernels")   # conftest.py: no compilation in a timed cycle

MS = 1_000_000
GO, KEEP, SLOW, STOP = (int(c) for c in (SpeedCue.GO, SpeedCue.KEEP, SpeedCue.SLOW, SpeedCue.STOP))
LEFT_TACTORS = {1, 2, 3}      # 8 tactors, 0 at the front, counter-clockwise
RIGHT_TACTORS = {5, 6, 7}


def arc_trajectory(curvature: float, v: float, n: int = 51, dt: float = 0.1, v_end: float | None = None) -> np.ndarray:
    """(n, 8) [t, x, y, theta, v, a, kappa, yaw_rate] from the origin heading +x along a circle of the given
    curvature (> 0 turns left), speed from v to v_end linearly."""
    v_end = v if v_end is None else v_end
    t = np.arange(n) * dt
    speed = v + (v_end - v) * t / t[-1]
    s = np.concatenate(([0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * dt)))
    traj = np.zeros((n, 8))
    traj[:, 0] = t
    if abs(curvature) < 1e-9:
        traj[:, 1] = s
    else:
        traj[:, 1] = np.sin(curvature * s) / curvature
        traj[:, 2] = (1.0 - np.cos(curvature * s)) / curvature
    traj[:, 3] = curvature * s
    traj[:, 4] = speed
    traj[:, 5] = np.gradient(speed, dt)
    traj[:, 6] = curvature
    return traj


def no_obstacles(n: int = 51):
    return np.zeros((0, n, 4)), np.zeros(0), np.zeros(0), np.zeros((0, n), dtype=bool)


def mapper(**overrides) -> GuidanceMapper:
    return GuidanceMapper(GuidanceConfig(**overrides), (0.0,), 0.35)


def test_left_turn_gives_a_left_tactor_and_right_turn_a_right_one():
    m = mapper()
    m.propose(arc_trajectory(1.0, 0.8), 0.0, 0.0, False, *no_obstacles(), 0.1)
    assert m.proposed_tactor in LEFT_TACTORS and m.heading_error_rad > 0 and m.proposed_intensity >= 2
    m = mapper()
    m.propose(arc_trajectory(-1.0, 0.8), 0.0, 0.0, False, *no_obstacles(), 0.1)
    assert m.proposed_tactor in RIGHT_TACTORS and m.heading_error_rad < 0 and m.proposed_intensity >= 2
    m = mapper()
    m.propose(arc_trajectory(0.0, 1.2), 0.0, 0.0, False, *no_obstacles(), 0.1)
    assert m.proposed_tactor == 0 and m.proposed_intensity == 0


def test_intensity_grows_with_the_heading_error():
    levels = []
    for kappa in (0.0, 0.15, 0.5, 1.5):
        m = mapper()
        m.propose(arc_trajectory(kappa, 0.8), 0.0, 0.0, False, *no_obstacles(), 0.1)
        levels.append(m.proposed_intensity)
    assert levels == sorted(levels) and levels[0] == 0 and levels[-1] == 3


def test_standing_plan_has_no_tactor_and_is_stop():
    m = mapper()
    m.propose(arc_trajectory(0.0, 0.0), 0.0, 0.0, False, *no_obstacles(), 0.1)
    assert m.proposed_tactor == NO_TACTOR and m.proposed_intensity == 0 and m.proposed_speed == STOP


def test_tactor_hysteresis_keeps_a_tactor_at_its_sector_edge():
    edge = math.radians(22.5)
    assert tactor_for(edge + 0.01, 8) == 1
    assert tactor_for(edge + 0.01, 8, previous=0, hysteresis_rad=math.radians(5.0)) == 0
    assert tactor_for(edge + math.radians(6.0), 8, previous=0, hysteresis_rad=math.radians(5.0)) == 1
    assert tactor_for(math.pi, 8) == 4 and tactor_for(-math.pi / 2, 8) == 6


def test_speed_cues_from_the_planned_speeds():
    cfg = GuidanceConfig()
    assert speed_cue_for(arc_trajectory(0.0, 0.0, v_end=1.2), cfg) == GO
    assert speed_cue_for(arc_trajectory(0.0, 1.2), cfg) == KEEP
    assert speed_cue_for(arc_trajectory(0.0, 1.2, v_end=0.6), cfg) == SLOW
    stopping = arc_trajectory(0.0, 1.2, v_end=0.0)
    assert speed_cue_for(stopping, cfg) == SLOW                 # stops within the horizon, not within 1 s
    assert speed_cue_for(arc_trajectory(0.0, 0.05), cfg) == STOP


def test_time_to_collision_of_going_on():
    ttc = TimeToCollision((0.0,), 0.35)
    n = 51
    states = np.zeros((2, n, 4))
    states[0, :, 0] = 4.0                  # a box standing 4 m ahead: contact when the ego centre is 3.4 m on
    states[1, :, 0:2] = (3.0, 5.0)         # one far to the side: never
    half_l, half_w = np.array([0.25, 0.25]), np.array([1.0, 1.0])
    valid = np.ones((2, n), dtype=bool)
    t = ttc(0.0, 0.0, 0.0, 1.0, states, half_l, half_w, valid, 0.1)
    assert t == pytest.approx(3.4, abs=0.101)
    assert ttc(0.0, 0.0, math.pi, 1.0, states, half_l, half_w, valid, 0.1) == math.inf   # walking away
    valid[0] = False
    assert ttc(0.0, 0.0, 0.0, 1.0, states, half_l, half_w, valid, 0.1) == math.inf


def _feed(m: GuidanceMapper, t_ms: float, tactor: int, speed: int, hazard: int, intensity: int = 1):
    m.proposed_tactor, m.proposed_intensity, m.proposed_speed, m.proposed_hazard = tactor, intensity, speed, hazard
    return m.apply(int(t_ms * MS))


def test_no_cue_flaps_faster_than_the_dwell():
    """A proposal that alternates every cycle (10 Hz, 10 s) never changes a channel's output sooner than the
    dwell after its previous change, except the escalations (hazard rise, STOP)."""
    m = mapper(dwell_s=0.5)
    rng = np.random.default_rng(3)
    last_change = {}
    previous = None
    for k in range(100):
        t = 100.0 * k
        cue = _feed(m, t, tactor=int(rng.integers(0, 3)), speed=int(rng.choice([GO, KEEP, SLOW])),
                    hazard=int(rng.integers(0, 2)), intensity=int(rng.integers(0, 4)))
        if previous is not None:
            for name, now_v, before in (("heading", (cue.tactor_index, cue.intensity),
                                         (previous.tactor_index, previous.intensity)),
                                        ("speed", cue.speed_cue, previous.speed_cue),
                                        ("hazard", cue.hazard, previous.hazard)):
                if now_v != before:
                    escalation = (name == "hazard" and now_v > before) or (name == "speed" and now_v == STOP)
                    if not escalation and name in last_change:
                        assert t - last_change[name] >= 500.0, (name, k)
                    last_change[name] = t
        previous = cue
    assert len(last_change) == 3        # every channel did change


def test_hazard_rise_and_stop_go_out_at_once_with_earcons():
    m = mapper(dwell_s=0.5, earcon_hold_s=0.3)
    cue = _feed(m, 0.0, tactor=0, speed=KEEP, hazard=0)
    assert cue.hazard == 0 and cue.earcon_id == EARCON_NONE
    cue = _feed(m, 100.0, tactor=0, speed=KEEP, hazard=2)           # 0.1 s after the last change
    assert cue.hazard == 2 and cue.earcon_id == EARCON_HAZARD[2]
    cue = _feed(m, 200.0, tactor=0, speed=KEEP, hazard=0)           # a fall waits for the dwell
    assert cue.hazard == 2 and cue.earcon_id == EARCON_HAZARD[2]    # the earcon is held (lost frames)
    cue = _feed(m, 450.0, tactor=0, speed=KEEP, hazard=0)
    assert cue.hazard == 2 and cue.earcon_id == EARCON_NONE
    cue = _feed(m, 600.0, tactor=0, speed=KEEP, hazard=0)
    assert cue.hazard == 0
    cue = _feed(m, 650.0, tactor=0, speed=STOP, hazard=0)           # STOP: at once, with its earcon
    assert cue.speed_cue == STOP and cue.earcon_id == EARCON_STOP
    cue = _feed(m, 700.0, tactor=0, speed=GO, hazard=0)             # leaving STOP waits for the dwell
    assert cue.speed_cue == STOP
    cue = _feed(m, 1200.0, tactor=0, speed=GO, hazard=0)
    assert cue.speed_cue == GO


def test_hold_carries_what_is_left_of_the_validity_then_stop():
    m = mapper(validity_ms=300)
    assert m.hold(0) is None                          # nothing sent yet: no cue to hold
    _feed(m, 1000.0, tactor=1, speed=KEEP, hazard=1)
    held = m.hold(1120 * MS)
    assert held is not None and held.validity_ms == 180 and held.tactor_index == 1
    assert m.hold(1300 * MS) is None                  # ran out: the caller answers with STOP
    stop = m.stop(1300 * MS)
    assert stop.speed_cue == STOP and stop.tactor_index == NO_TACTOR and stop.hazard == 3
    assert stop.earcon_id == EARCON_STOP and stop.validity_ms == 300


def test_every_command_is_a_valid_guidance_message():
    m = mapper()
    cue = m.update(0, arc_trajectory(0.8, 1.0), 0.0, 0.0, False, *no_obstacles(), 0.1)
    msg = guidance_message(cue, 7, 1234)
    assert msg.command_counter == 7 and msg.validity_ms == 300 and msg.pack()
    assert guidance_message(m.stop(10), 2 ** 32 + 1, 0).command_counter == 1   # wraps like the u32 field


def test_config_validation():
    with pytest.raises(ValueError, match="tactor_count"):
        GuidanceConfig(tactor_count=0)
    with pytest.raises(ValueError, match="ttc_levels_s"):
        GuidanceConfig(ttc_levels_s=(1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="validity_ms"):
        GuidanceConfig(validity_ms=70000)
    with pytest.raises(ValueError, match="profile"):
        GuidanceConfig.for_profile("bicycle")


# ------------------------------------------------------------------------------------------------ with the planner
def _corner_world():
    """A sidewalk that turns 90 degrees left at (2, 0) (corridor +-1 m)."""
    from mhhtof.runtime.world_model import Corridor, ReferencePath
    pts = np.array([[-6.0, 0.0], [2.0, 0.0], [2.0, 12.0]])
    ref = ReferencePath.from_points(pts, ds_m=0.25, smoothing_m=0.5)
    return ref, Corridor.constant(ref, 1.0, -1.0)


def test_left_corner_with_the_real_planner_gives_a_left_tactor():
    from mhhtof.runtime.config import PlannerConfig
    from mhhtof.runtime.loop import LoopConfig, RuntimeLoop, WorldSnapshot
    from mhhtof.runtime.world_model import EgoState, ObstacleSet

    cfg = PlannerConfig.for_profile("pedestrian")
    ref, corridor = _corner_world()
    # a budget that never cuts the plan short: the cues then depend on the world only, not on the machine's load
    loop = RuntimeLoop(cfg, config=LoopConfig(fast=True, budget_ms=500.0, deadline_ms=5000.0), warm_kernels=False)
    snap = WorldSnapshot(0.0, EgoState(1.6, 0.0, 0.0, 0.0), ObstacleSet.empty(cfg.n_steps), ref, corridor)
    loop.prepare(snap)
    loop.cycle(snap)
    assert loop.last_status is not None and loop.last_status >= 0
    assert loop.mapper.tactor_index in LEFT_TACTORS, (loop.mapper.heading_error_rad, loop.mapper.tactor_index)


def test_standing_obstacle_ahead_gives_slow_then_stop():
    """Closed loop with the real planner: walking at 1.2 m/s towards a box that blocks the sidewalk 10 m ahead,
    the speed cue goes KEEP -> SLOW -> STOP (never GO after slowing), and the walker stops short of it."""
    from mhhtof.runtime.config import PlannerConfig
    from mhhtof.runtime.loop import LoopConfig, RuntimeLoop, WorldSnapshot
    from mhhtof.runtime.world_model import Corridor, EgoState, ObstacleSet, ObstacleType, ReferencePath

    cfg = PlannerConfig.for_profile("pedestrian")
    xs = np.linspace(-5.0, 60.0, 131)
    ref = ReferencePath.from_points(np.column_stack((xs, np.zeros_like(xs))))
    corridor = Corridor.constant(ref, 1.5, -1.5)
    states = np.zeros((1, cfg.n_steps, 4))
    states[0, :, 0] = 10.0
    box = ObstacleSet.from_arrays(states, [0.6], [3.4], [int(ObstacleType.STATIC)], dt_s=cfg.dt_s)
    # a budget that never cuts the plan short: the cues then depend on the world only, not on the machine's load
    loop = RuntimeLoop(cfg, config=LoopConfig(fast=True, budget_ms=500.0, deadline_ms=5000.0), warm_kernels=False)
    ego = EgoState(0.0, 0.0, 0.0, 1.2)
    loop.prepare(WorldSnapshot(0.0, ego, box, ref, corridor))
    cues = []
    for k in range(140):
        loop.cycle(WorldSnapshot(k * cfg.dt_s, ego, box, ref, corridor))
        cues.append(loop.mapper.speed_cue)
        row = loop.result.trajectory[1]
        ego = EgoState(float(row[1]), float(row[2]), float(row[3]), max(float(row[4]), 0.0), float(row[5]),
                       float(row[7]))
    first_slow = cues.index(SLOW)
    first_stop = cues.index(STOP)
    assert first_slow < first_stop
    assert GO not in cues[first_slow:]
    assert cues[-10:] == [STOP] * 10
    assert ego.v_mps < 0.05 and ego.x_m + 0.35 < 10.0 - 0.3
