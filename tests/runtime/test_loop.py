"""The real-time loop itself (runtime/loop): absolute releases, frozen garbage collection, timed stages, the
telemetry ring and its sinks, the perception entry point, and the closed-loop replay of the bundled recording."""

from __future__ import annotations

import gc
import json
import math

import numpy as np
import pytest
from loop_helpers import ScriptedSource, sidewalk

from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.loop import (JsonlSink, LoopConfig, ReplaySource, RuntimeLoop, TelemetryRing, WorldSnapshot)
from mhhtof.runtime.loop.telemetry import COL, COLUMNS, STAGE_COL0, STAGES
from mhhtof.runtime.world_model import EgoState, ObstacleSet

pytestmark = pytest.mark.usefixtures("warm_planner_kernels")   # conftest.py: no compilation in a timed cycle


@pytest.fixture(scope="module")
def config() -> PlannerConfig:
    return PlannerConfig.for_profile("pedestrian")


def test_releases_are_absolute_and_every_stage_is_timed(config):
    rows = []
    loop = RuntimeLoop(config, config=LoopConfig(rate_hz=20.0), sinks=(lambda r: rows.append(r.copy()),),
                       warm_kernels=False)
    summary = loop.run(ScriptedSource(config, 8))
    rows = np.array(rows)
    assert summary["cycles"] == 8 and rows.shape == (8, len(COLUMNS))
    release = rows[:, COL["release_ms"]]
    np.testing.assert_allclose(np.diff(release), 50.0, atol=1e-6)         # t0 + k period: no drift
    assert (rows[:, COL["lateness_ms"]] >= 0).all()
    stages = rows[:, STAGE_COL0:STAGE_COL0 + len(STAGES)]
    assert np.isfinite(stages).all() and (stages >= 0).all()
    assert (stages.sum(axis=1) <= rows[:, COL["cycle_ms"]] + 1e-3).all()
    assert all(summary["stages_ms"][name]["n"] == 8 for name in STAGES)
    assert 0 < summary["cycle_ms_p50"] <= summary["cycle_ms_p99"] <= summary["cycle_ms_max"]


def test_garbage_collection_is_frozen_while_running(config):
    seen = []

    def probe(loop):
        seen.append((gc.isenabled(), gc.get_freeze_count()))

    enabled_before = gc.isenabled()
    loop = RuntimeLoop(config, config=LoopConfig(rate_hz=20.0), on_idle=probe, warm_kernels=False)
    loop.run(ScriptedSource(config, 4))
    assert seen and all(not enabled and frozen > 0 for enabled, frozen in seen)
    assert gc.isenabled() == enabled_before and gc.get_freeze_count() == 0


def test_telemetry_ring_drops_the_oldest_rows_and_drains_in_order():
    ring = TelemetryRing(4)
    for k in range(6):
        row = ring.row()
        row.fill(math.nan)
        row[COL["cycle"]] = k
        ring.commit()
    assert ring.dropped == 2 and ring.pending == 4
    got = []
    assert ring.drain([lambda r: got.append(int(r[COL["cycle"]]))], max_rows=3) == 3
    assert got == [2, 3, 4] and ring.pending == 1
    with pytest.raises(ValueError):
        TelemetryRing(0)


def test_jsonl_sink_writes_one_object_per_cycle(config, tmp_path):
    path = tmp_path / "t.jsonl"
    sink = JsonlSink(path)
    loop = RuntimeLoop(config, config=LoopConfig(fast=True), sinks=(sink,), warm_kernels=False)
    loop.run(ScriptedSource(config, 5))
    sink.close()
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    assert [d["cycle"] for d in lines] == [0, 1, 2, 3, 4]
    assert set(COLUMNS) == set(lines[0]) and lines[0]["answer"] == 0 and lines[0]["plan_ms"] > 0


class Perception:
    """The module docstring's example of a perception stack (snapshot.py): three members, nothing else."""

    def __init__(self, config, n):
        self.ref, self.corridor = sidewalk()
        self.obstacles = ObstacleSet.empty(config.n_steps, config.dt_s)
        self.n = n
        self.k = 0

    def snapshot(self, cycle, t_s):
        return WorldSnapshot(t_s, EgoState(0.1 * cycle, 0.0, 0.0, 1.0), self.obstacles, self.ref, self.corridor)

    def feedback(self, trajectory, has_plan, t_s, dt_s):
        self.k += 1

    @property
    def done(self):
        return self.k >= self.n


def test_a_perception_stack_drives_the_loop_through_the_entry_point(config):
    loop = RuntimeLoop(config, config=LoopConfig(rate_hz=20.0), warm_kernels=False)
    summary = loop.run(Perception(config, 5))
    assert summary["cycles"] == 5 and summary["fallbacks"] == 0 and summary["cues_sent"] == 5


def test_replay_of_the_bundled_recording_reaches_its_goal_closed_loop(config):
    from mhhtof.runtime.recording import demo_recording

    rec = demo_recording()
    source = ReplaySource(rec, PlannerConfig.for_profile(rec.profile))
    loop = RuntimeLoop(PlannerConfig.for_profile(rec.profile),
                       config=LoopConfig(fast=True, budget_ms=500.0, deadline_ms=5000.0), warm_kernels=False)
    summary = loop.run(source)
    assert summary["goal_reached"] and summary["end_reason"] == "goal_reached"
    assert summary["collision_cycles"] == 0 and summary["fallbacks"] == 0
    # the ego followed its own plans: its path starts at the recording's initial state and moves on
    path = np.array(source.path_xy)
    assert np.allclose(path[0, 1:], rec.initial_state[:2]) and np.hypot(*(path[-1, 1:] - path[0, 1:])) > 5.0
    assert path.shape[0] == summary["cycles"] + 1


def test_replay_refuses_a_recording_of_another_profile():
    from mhhtof.runtime.recording import demo_recording

    with pytest.raises(ValueError, match="profile"):
        ReplaySource(demo_recording(), PlannerConfig.for_profile("vehicle"))


def test_loop_config_validation():
    with pytest.raises(ValueError, match="rate_hz"):
        LoopConfig(rate_hz=0.0)
    with pytest.raises(ValueError, match="min_budget_ms"):
        LoopConfig(budget_ms=0.2, min_budget_ms=0.5)
    assert LoopConfig(rate_hz=10.0).deadline_ns == 100_000_000
    assert LoopConfig(deadline_ms=30.0).deadline_ns == 30_000_000
