"""The loop replays a recording with the training environment's inputs: each cycle's planner inputs and the
observation the policy gets are, bit for bit, what ``runtime.cycle_inputs.CycleInputs`` (the environment's own
per-cycle code) gives for the same state, and the first observation carries the statistics of a plan at the
initial state with the default weights, as the environment's reset does."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from loop_helpers import tiny_policy

from mhhtof.runtime.config import PlannerConfig
from mhhtof.runtime.cycle_inputs import CycleInputs
from mhhtof.runtime.loop import LoopConfig, ReplaySource, RuntimeLoop
from mhhtof.runtime.observation import planner_features
from mhhtof.runtime.onnx_policy import OnnxPolicy
from mhhtof.runtime.recording import demo_recording

pytestmark = pytest.mark.usefixtures("warm_planner_kernels")   # conftest.py: no compilation in a timed cycle


class Recorded(ReplaySource):
    """The production source; the test keeps every snapshot it handed out."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.snapshots = []

    def snapshot(self, cycle, t_s):
        snap = super().snapshot(cycle, t_s)
        self.snapshots.append((cycle, snap))
        return snap


class Watching:
    """A real ONNX policy; records what it was given and the loop's state at that moment."""

    def __init__(self, path):
        self.inner = OnnxPolicy(path)
        self.obs_dim = self.inner.obs_dim
        self.loop = None
        self.seen = []

    def reset(self):
        self.inner.reset()

    def act(self, obs):
        loop = self.loop
        stats = planner_features(loop.result if loop is not None and loop._has_result else None)
        weights = None if loop is None else loop.weights.weights.copy()
        self.seen.append((obs.copy(), stats, weights))
        return self.inner.act(obs)


def test_replay_gives_the_planner_and_the_policy_what_training_gives(tmp_path):
    rec = demo_recording()
    config = PlannerConfig.for_profile(rec.profile)
    policy = Watching(tiny_policy(tmp_path / "p.onnx"))
    loop = RuntimeLoop(config, policy=policy, config=LoopConfig(fast=True, max_cycles=40), warm_kernels=False)
    policy.loop = loop
    source = Recorded(rec, config, loop.obs_config)
    loop.run(source)
    reference = CycleInputs(rec.context(), config, loop.obs_config)
    cycles = [(k, s) for k, s in source.snapshots[1:]]          # [0] was read for the reset plan
    acts = policy.seen[-len(cycles):]
    assert len(cycles) == 40 and len(acts) == 40
    for (k, snap), (obs, stats, weights) in zip(cycles, acts):
        assert snap.t_s == k * rec.context().dt_s
        frame = reference.at(snap.ego, k)
        p = frame.planner
        assert (p.t_s, p.v_desired_mps, p.stop_s_m, p.v_limit_mps) == \
            (snap.t_s, snap.v_desired_mps, snap.stop_s_m, snap.v_limit_mps)
        for name in ("states", "cov", "geom", "valid", "types"):
            assert np.array_equal(getattr(p.obstacles, name), getattr(snap.obstacles, name)), (k, name)
        assert snap.corridor is rec.context().planner_corridor
        expected = np.zeros(reference.obs_config.obs_dim, dtype=np.float32)
        reference.fill_observation(expected, snap.ego, frame.observation, SimpleNamespace(**stats), weights)
        assert np.array_equal(expected, obs), k


def test_first_observation_carries_the_reset_plan(tmp_path):
    rec = demo_recording()
    config = PlannerConfig.for_profile(rec.profile)
    policy = Watching(tiny_policy(tmp_path / "p.onnx"))
    loop = RuntimeLoop(config, policy=policy, config=LoopConfig(fast=True, max_cycles=1), warm_kernels=False)
    policy.loop = loop
    loop.run(ReplaySource(rec, config, loop.obs_config))
    obs, stats, weights = policy.seen[-1]
    assert stats["n_candidates"] > 0 and obs[10] > 0          # eta_valid of the plan at the initial state
    np.testing.assert_array_equal(weights, config.lambda_default_array())
