"""Every fault of the loop has a defined, counted, safe answer and the loop keeps running (issue 11; the table in
runtime/loop/faults.py): a bad or impossible state, a policy error, NO_FEASIBLE, an emergency status, a planner
error, a deadline miss (late plan, slept-through releases), a vanished serial port, a link that refuses frames."""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np
import pytest
from loop_helpers import ScriptedSource, nan_ego, sidewalk, standing_box, tiny_policy

from mhhtof.firmware_io.messages_generated import SpeedCue
from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.guidance import NO_TACTOR
from mhhtof.runtime.loop import Answer, Fault, LoopConfig, RuntimeLoop, WorldSnapshot
from mhhtof.runtime.loop.telemetry import COL
from mhhtof.runtime.planner import PlanStatus
from mhhtof.runtime.world_model import EgoState, ObstacleSet, ObstacleType

pytestmark = pytest.mark.usefixtures("warm_planner_kernels")   # conftest.py: no compilation in a timed cycle

STOP = int(SpeedCue.STOP)
#: A budget and deadline that never cut a plan short: the planner's answer depends on the world only, not on
#: the machine's load (for the tests of the planner-status answers).
EXACT = {"budget_ms": 500.0, "deadline_ms": 5000.0}


@pytest.fixture(scope="module")
def config() -> PlannerConfig:
    return PlannerConfig.for_profile("pedestrian")


def _loop(config, **loop_kwargs) -> RuntimeLoop:
    kwargs = dict(warm_kernels=False, config=LoopConfig(**loop_kwargs.pop("loop", {})))
    kwargs.update(loop_kwargs)
    return RuntimeLoop(config, **kwargs)


def _snap(config, ego=None, obstacles=None, t_s=0.0, world=None):
    ref, corridor = world or sidewalk()
    return WorldSnapshot(t_s, ego or EgoState(0.0, 0.0, 0.0, 1.0),
                         obstacles if obstacles is not None else ObstacleSet.empty(config.n_steps), ref, corridor)


def _rows(loop: RuntimeLoop) -> np.ndarray:
    """Every telemetry row still in the ring, oldest first."""
    rows: list[np.ndarray] = []
    loop.ring.tail = max(loop.ring.head - loop.ring.capacity, 0)
    loop.ring.drain([lambda r: rows.append(r.copy())])
    return np.array(rows)


def test_bad_states_hold_the_last_cue_while_valid_then_stop(config):
    world = sidewalk()
    loop = _loop(config)
    good = _snap(config, world=world)
    loop.prepare(good)
    assert loop.cycle(good) == Answer.CUE
    fresh = loop.mapper.cue()
    time.sleep(0.1)
    assert loop.cycle(nan_ego(_snap(config, t_s=0.1, world=world))) == Answer.HOLD
    held = _rows(loop)[-1]
    assert int(held[COL["validity_ms"]]) < fresh.validity_ms and int(held[COL["faults"]]) & Fault.BAD_STATE
    assert (held[COL["tactor"]], held[COL["speed_cue"]]) == (fresh.tactor_index, fresh.speed_cue)
    time.sleep(0.35)                                    # the held cue's 300 ms are over
    assert loop.cycle(nan_ego(_snap(config, t_s=0.5, world=world))) == Answer.STOP
    assert loop.mapper.speed_cue == STOP and loop.mapper.tactor_index == NO_TACTOR
    assert loop.counters.bad_states == 2 and loop.counters.holds == 1 and loop.counters.stops == 1
    assert loop.counters.fallbacks == 2
    assert loop.cycle(_snap(config, t_s=0.6, world=world)) == Answer.CUE      # and it goes on


@pytest.mark.parametrize("bad", ["speed", "accel", "teleport", "not_an_ego", "none", "wrong_dt"])
def test_impossible_or_malformed_states_are_bad_states(config, bad):
    world = sidewalk()
    loop = _loop(config)
    good = _snap(config, world=world)
    loop.prepare(good)
    loop.cycle(good)
    snap = _snap(config, t_s=0.1, world=world)
    if bad == "speed":
        snap = replace(snap, ego=EgoState(0.1, 0.0, 0.0, 25.0))
    elif bad == "accel":
        snap = replace(snap, ego=EgoState(0.1, 0.0, 0.0, 1.0, a_mps2=40.0))
    elif bad == "teleport":
        snap = replace(snap, ego=EgoState(30.0, 0.0, 0.0, 1.0))
    elif bad == "not_an_ego":
        snap = replace(snap, ego=(0.1, 0.0, 0.0, 1.0))
    elif bad == "none":
        snap = None
    else:                                   # predictions at another time step than the planner's
        snap = replace(snap, obstacles=ObstacleSet.from_arrays(np.zeros((1, config.n_steps, 4)), [0.5], [0.5], [0],
                                                               dt_s=0.2))
    answer = loop.cycle(snap)
    assert answer in (Answer.HOLD, Answer.STOP) and loop.counters.bad_states == 1
    assert loop.last_fault_reason


def test_a_source_that_raises_is_a_bad_state_and_the_run_goes_on(config):
    def boom(snap):
        raise RuntimeError("perception crashed")

    source = ScriptedSource(config, 6, inject={2: boom, 3: boom})
    loop = _loop(config, loop={"fast": True})
    summary = loop.run(source)
    assert summary["cycles"] == 6 and summary["bad_states"] == 2
    rows = _rows(loop)
    assert [int(a) for a in rows[:, COL["answer"]]] == [0, 0, 1, 1, 0, 0]


class FlakyPolicy:
    """A real OnnxPolicy whose act raises (or returns inf) on chosen calls: the fault, injected."""

    def __init__(self, path, raise_on=(), inf_on=()):
        from mhhtof.runtime.onnx_policy import OnnxPolicy
        self.inner = OnnxPolicy(path)
        self.obs_dim = self.inner.obs_dim
        self.raise_on, self.inf_on = set(raise_on), set(inf_on)
        self.calls = 0
        self.resets = 0

    def reset(self):
        self.resets += 1
        self.inner.reset()

    def act(self, obs):
        self.calls += 1
        if self.calls in self.raise_on:
            raise RuntimeError("onnxruntime failed")
        action = self.inner.act(obs)
        if self.calls in self.inf_on:
            action = action.copy()
            action[2] = math.inf
        return action


def test_policy_error_plans_with_the_fixed_weights(config, tmp_path):
    policy = FlakyPolicy(tiny_policy(tmp_path / "p.onnx"), raise_on={4}, inf_on={6})
    loop = _loop(config, policy=policy, loop={"fast": True})
    source = ScriptedSource(config, 8)
    loop.prepare(source.snapshot(0, 0.0))
    policy.calls = 0                      # prepare ran the policy once
    summary = loop.run(source)
    rows = _rows(loop)
    w = rows[:, COL["w_ae"]:COL["w_ae"] + 6]
    lam0 = np.array(config.lambda_default)
    sources = [int(v) for v in rows[:, COL["weights_source"]]]
    assert sources == [0, 0, 0, 2, 0, 2, 0, 0]
    np.testing.assert_allclose(w[3], lam0)
    np.testing.assert_allclose(w[5], lam0)
    assert not np.allclose(w[2], lam0)    # the policy had moved the weights before
    assert summary["policy_errors"] == 2 and summary["fallbacks"] == 2 and summary["cycles"] == 8
    assert all(int(a) == Answer.CUE for a in rows[:, COL["answer"]])


def test_no_feasible_answers_stop(config):
    cfg = config.with_overrides(emergency_answers=False)
    loop = _loop(cfg, loop=EXACT)
    box = standing_box(cfg, 0.3, length_m=1.0)         # the ego stands inside it: nothing is collision-free
    snap = _snap(cfg, ego=EgoState(0.0, 0.0, 0.0, 0.5), obstacles=box)
    loop.prepare(snap)
    assert loop.cycle(snap) == Answer.STOP
    assert loop.last_status == PlanStatus.NO_FEASIBLE and loop.counters.no_feasible == 1
    cue = loop.mapper.cue()
    assert cue.speed_cue == STOP and cue.tactor_index == NO_TACTOR and cue.hazard == 3


def test_emergency_status_answers_stop_and_hazard_at_once(config):
    loop = _loop(config, loop=EXACT)
    world = sidewalk()
    clear = _snap(config, ego=EgoState(0.0, 0.0, 0.0, 1.2), world=world)
    loop.prepare(clear)
    assert loop.cycle(clear) == Answer.CUE and loop.mapper.speed_cue != STOP
    n = config.n_steps
    states = np.zeros((1, n, 4))                       # a cyclist cuts across 1.2 m ahead, right now
    t = np.arange(n) * config.dt_s
    states[0, :, 0] = 1.2
    states[0, :, 1] = -1.0 + 3.0 * t
    states[0, :, 2] = math.pi / 2
    states[0, :, 3] = 3.0
    cyclist = ObstacleSet.from_arrays(states, [1.8], [0.6], [int(ObstacleType.BICYCLE)], dt_s=config.dt_s)
    answer = loop.cycle(_snap(config, ego=EgoState(0.12, 0.0, 0.0, 1.2), obstacles=cyclist, t_s=0.1,
                              world=world))
    assert loop.last_status in (PlanStatus.EMERGENCY_BRAKE, PlanStatus.EMERGENCY_EVASIVE, PlanStatus.LEAST_HARM)
    assert answer == Answer.EMERGENCY_STOP and loop.counters.emergencies == 1
    assert loop.mapper.speed_cue == STOP and loop.mapper.hazard == 3      # within 0.1 s of a KEEP/GO: no dwell


def test_planner_error_status_answers_stop(config):
    loop = _loop(config, loop=EXACT)
    world = sidewalk()
    loop.prepare(_snap(config, world=world))
    off = _snap(config, ego=EgoState(10.0, 25.0, 0.0, 1.0), world=world)   # 25 m beside the path
    assert loop.cycle(off) == Answer.STOP
    assert loop.last_status == PlanStatus.ERROR_OFF_PATH and loop.counters.plan_errors == 1


def test_late_plan_is_a_deadline_miss_answered_with_the_last_cue(config):
    loop = _loop(config)
    world = sidewalk()
    good = _snap(config, world=world)
    loop.prepare(good)
    loop.cycle(good)
    now = time.perf_counter_ns()
    answer = loop.cycle(_snap(config, t_s=0.1, world=world), release_ns=now - 150_000_000,
                        deadline_ns=now - 50_000_000)
    assert answer == Answer.HOLD and loop.counters.deadline_misses == 1
    row = _rows(loop)[-1]
    assert int(row[COL["faults"]]) & Fault.DEADLINE_MISS
    assert row[COL["budget_ms"]] == loop.config.min_budget_ms      # the planner got the least there is


def test_slept_through_releases_count_as_misses_and_the_grid_holds(config):
    def stall():
        time.sleep(0.33)

    source = ScriptedSource(config, 6, on_cycle={2: stall})
    loop = _loop(config, loop={"rate_hz": 10.0})
    summary = loop.run(source)
    rows = _rows(loop)
    cycles = [int(c) for c in rows[:, COL["cycle"]]]
    assert cycles[:3] == [0, 1, 2] and cycles[3] >= 5              # releases 3 and 4 were slept through
    assert summary["skipped_releases"] >= 2 and summary["deadline_misses"] >= summary["skipped_releases"] + 1
    release = rows[:, COL["release_ms"]]
    np.testing.assert_allclose(release - release[0], (np.array(cycles) - cycles[0]) * 100.0, atol=1e-6)
    # the late cycle itself: a miss, and as the stall outlasted the last cue's 300 ms, STOP
    assert int(rows[2, COL["faults"]]) & Fault.DEADLINE_MISS and int(rows[2, COL["answer"]]) == Answer.STOP
    assert int(rows[3, COL["answer"]]) == Answer.CUE


def test_vanished_serial_port_the_loop_keeps_running_and_resumes(config):
    from mhhtof.firmware_io.device_sim import DeviceSim
    from mhhtof.firmware_io.link import Link, LinkConfig, LinkState

    with DeviceSim() as sim:
        link = Link(LinkConfig(sim.port)).start()
        try:
            assert link.wait_for_state(LinkState.CONNECTED, 3.0)
            source = ScriptedSource(config, 25, on_cycle={5: lambda: sim.disconnect(down_s=0.6)})
            loop = _loop(config, link=link, loop={"rate_hz": 10.0})
            summary = loop.run(source)
            link.flush(1.0)
            time.sleep(0.2)
            assert summary["cycles"] == 25 and summary["cues_sent"] == 25
            assert summary["link_down_cycles"] >= 3
            assert link.counters.reconnects >= 1 and sim.stats().disconnects == 1
            after = [e for e in list(sim.cue_log) if e.kind == "guidance" and e.t_ns > sim.last_reopen_ns]
            assert after and after[-1].command_counter == loop._command_counter   # the newest cue got through
        finally:
            link.close()


class RefusingLink:
    """A link whose driver refuses every frame (the fault, injected)."""

    state = None

    def send_guidance(self, msg):
        raise OSError("port gone")


def test_a_link_that_refuses_frames_is_counted_and_the_loop_goes_on(config):
    loop = _loop(config, link=RefusingLink(), loop={"fast": True})
    summary = loop.run(ScriptedSource(config, 4))
    assert summary["cycles"] == 4 and summary["send_errors"] == 4 and summary["link_down_cycles"] == 4
    assert summary["cues_sent"] == 0
