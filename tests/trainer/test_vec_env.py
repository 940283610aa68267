"""LocalFirstVecEnv and the polling workers (trainer/vec_env.py): the same steps as SB3's SubprocVecEnv."""

from __future__ import annotations

import functools
import multiprocessing as mp

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers import TimeLimit
from stable_baselines3.common.vec_env import SubprocVecEnv

from mhhtof.trainer.vec_env import SPIN_S, LocalFirstVecEnv, PollingSubprocVecEnv, default_spin_s, wait_readable

N_ENVS = 3
STEPS = 120


def _factories() -> list:
    # CartPole: deterministic for a seed, episodes of varying length under random actions (resets mid-run);
    # gym.make by name pickles by reference into the forkserver workers
    return [functools.partial(gym.make, "CartPole-v1", max_episode_steps=30) for _ in range(N_ENVS)]


def _drive(venv, seed: int = 11, options: bool = True) -> dict:
    """Reset with a seed (and per-environment reset options), then STEPS steps of the same random actions:
    everything the VecEnv returned."""
    rng = np.random.default_rng(0)
    venv.seed(seed)
    if options:   # CartPole's start-state bounds, different per environment
        venv.set_options([{"low": -0.01 * (k + 1), "high": 0.01 * (k + 1)} for k in range(venv.num_envs)])
    out = {"obs": [venv.reset()], "rew": [], "done": [], "terminal": [], "truncated": [],
           "reset_infos": [list(venv.reset_infos)]}
    for _ in range(STEPS):
        obs, rew, done, infos = venv.step(rng.integers(0, 2, size=venv.num_envs))
        out["obs"].append(obs)
        out["rew"].append(rew)
        out["done"].append(done)
        out["terminal"].append([i.get("terminal_observation") for i in infos])
        out["truncated"].append([i.get("TimeLimit.truncated") for i in infos])
        out["reset_infos"].append(list(venv.reset_infos))
    return out


@pytest.fixture(scope="module")
def driven():
    runs = {}
    # polling forced on (on a 2-CPU machine the default turns it off for 3 environments), and off
    for name, make in (("subproc", SubprocVecEnv), ("local", functools.partial(LocalFirstVecEnv, spin_s=SPIN_S)),
                       ("local, no polling", functools.partial(LocalFirstVecEnv, spin_s=0.0))):
        venv = make(_factories())
        try:
            runs[name] = _drive(venv)
            runs[name]["attrs"] = (venv.get_attr("spec", [2, 0]), venv.env_is_wrapped(TimeLimit),
                                   venv.env_method("get_wrapper_attr", "np_random", indices=[1]))
            venv.set_attr("custom_tag", "x", indices=[0, 2])
            runs[name]["tags"] = [venv.has_attr("custom_tag")] + [
                venv.env_method("get_wrapper_attr", "custom_tag", indices=[k])[0] if k != 1 else None
                for k in range(N_ENVS)]
            for k in range(N_ENVS):
                venv.set_attr("env_no", k, indices=[k])
            runs[name]["negative"] = venv.get_attr("env_no", [-1, 0, -2])
        finally:
            venv.close()
    return runs


@pytest.mark.parametrize("name", ["local", "local, no polling"])
def test_local_first_steps_as_subproc_does(driven, name):
    ref, got = driven["subproc"], driven[name]
    assert sum(int(d.sum()) for d in ref["done"]) >= 3           # episodes ended (and reset) during the run
    for key in ("obs", "rew", "done"):
        for k, (a, b) in enumerate(zip(ref[key], got[key], strict=True)):
            np.testing.assert_array_equal(a, b, err_msg=f"{key} at step {k}")
            assert a.dtype == b.dtype, (key, a.dtype, b.dtype)   # float64 rewards, as the workers send them
    for a, b in zip(ref["terminal"], got["terminal"], strict=True):
        for x, y in zip(a, b, strict=True):
            assert (x is None) == (y is None)
            if x is not None:
                np.testing.assert_array_equal(x, y)
    assert ref["truncated"] == got["truncated"]
    assert got["reset_infos"] == ref["reset_infos"] and len(got["reset_infos"][0]) == N_ENVS


def test_local_first_answers_attribute_calls_in_index_order(driven):
    ref, got = driven["subproc"], driven["local"]
    specs_ref, wrapped_ref, _ = ref["attrs"]
    specs, wrapped, rng = got["attrs"]
    assert [s.id for s in specs] == [s.id for s in specs_ref] == ["CartPole-v1", "CartPole-v1"]
    assert wrapped == wrapped_ref == [True] * N_ENVS
    assert len(rng) == 1
    assert got["tags"] == ref["tags"] == [False, "x", None, "x"]   # not on every env; set on 0 and 2 only
    assert got["negative"] == ref["negative"] == [2, 0, 1]         # Python indexing, as SubprocVecEnv's lists


def test_the_latest_reset_info_comes_with_every_step_as_from_a_worker():
    # FrozenLake's reset info is {"prob": 1}; SB3's worker sends the latest reset's info with each step
    make = [functools.partial(gym.make, "FrozenLake-v1", max_episode_steps=6) for _ in range(2)]
    runs = []
    for venv in (SubprocVecEnv(make), LocalFirstVecEnv(make, spin_s=SPIN_S)):
        try:
            runs.append(_drive(venv, options=False))
        finally:
            venv.close()
    ref, got = runs
    assert got["reset_infos"] == ref["reset_infos"]
    assert all(info == {"prob": 1} for step in got["reset_infos"] for info in step)
    for a, b in zip(ref["obs"], got["obs"], strict=True):
        np.testing.assert_array_equal(a, b)


class _FailsOnStep(gym.Wrapper):
    def __init__(self, env, at: int):
        super().__init__(env)
        self.at, self.n = at, 0

    def step(self, action):
        self.n += 1
        if self.n == self.at:
            raise RuntimeError("environment 0 failed")
        return self.env.step(action)


def test_a_failing_local_step_leaves_the_workers_pipes_in_step():
    factories = _factories()[:2]
    first = factories[0]
    factories[0] = lambda: _FailsOnStep(first(), at=4)   # built in this process: needs no pickling
    venv = LocalFirstVecEnv(factories, spin_s=SPIN_S)
    try:
        venv.seed(0)
        venv.reset()
        for _ in range(3):
            venv.step(np.array([0, 1]))
        with pytest.raises(RuntimeError, match="environment 0 failed"):
            venv.step(np.array([0, 1]))
        # the worker's answer to that step was read: the next call gets its own answer, not the stale step's
        assert venv.get_attr("_elapsed_steps", [1]) == [4]
        obs, rew, done, infos = venv.step(np.array([0, 1]))
        assert obs.shape == (2, 4) and venv.get_attr("_elapsed_steps", [1]) == [5]
    finally:
        venv.close()


def test_one_environment_runs_in_this_process_only():
    venv = LocalFirstVecEnv(_factories()[:1])
    try:
        assert venv.remote is None and venv.processes == []
        venv.seed(3)
        obs = venv.reset()
        obs2, rew, done, infos = venv.step(np.array([1]))
        assert obs.shape == obs2.shape == (1, 4) and rew.shape == done.shape == (1,)
    finally:
        venv.close()


def test_polling_only_while_every_process_has_a_cpu(monkeypatch):
    import mhhtof.trainer.vec_env as ve

    monkeypatch.setattr(ve.os, "sched_getaffinity", lambda pid: {0, 1})
    assert default_spin_s(1) == default_spin_s(2) == SPIN_S
    assert default_spin_s(3) == 0.0       # three processes on two CPUs: a poller would take a worker's core
    venv = PollingSubprocVecEnv(_factories()[:1], spin_s=0.0)
    try:
        assert venv.spin_s == 0.0
    finally:
        venv.close()


def test_wait_readable_returns_when_data_is_there_after_the_spin_or_on_a_closed_pipe():
    a, b = mp.Pipe()
    wait_readable(a, 0.002)               # nothing to read: returns once the spin is over
    b.send("x")
    wait_readable(a, 10.0)                # data there: returns at once
    assert a.recv() == "x"
    b.close()
    wait_readable(a, 10.0)                # the other end closed: returns (the caller's recv raises EOFError)
    with pytest.raises(EOFError):
        a.recv()
    a.close()
    wait_readable(a, 0.0)


def test_close_returns_when_a_worker_died():
    import threading

    venv = LocalFirstVecEnv(_factories(), spin_s=0.0)     # 2 workers
    venv.seed(0)
    venv.reset()
    venv.processes[1].kill()                             # the second worker (environment 2)
    venv.processes[1].join(10.0)
    with pytest.raises((EOFError, OSError)):             # the first worker answered, the second cannot
        venv.step(np.array([0, 1, 0]))
    closer = threading.Thread(target=venv.close, daemon=True)
    closer.start()
    closer.join(60.0)
    assert not closer.is_alive(), "close() hung on a dead worker"
    assert not any(p.is_alive() for p in venv.processes)
