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


def _drive(venv, seed: int = 11) -> dict:
    """Reset with a seed, then STEPS steps of the same random actions: everything the VecEnv returned."""
    rng = np.random.default_rng(0)
    venv.seed(seed)
    out = {"obs": [venv.reset()], "rew": [], "done": [], "terminal": [], "truncated": [],
           "reset_infos": [list(venv.reset_infos)]}
    for _ in range(STEPS):
        obs, rew, done, infos = venv.step(rng.integers(0, 2, size=venv.num_envs))
        out["obs"].append(obs)
        out["rew"].append(rew)
        out["done"].append(done)
        out["terminal"].append([i.get("terminal_observation") for i in infos])
        out["truncated"].append([i.get("TimeLimit.truncated") for i in infos])
    return out


@pytest.fixture(scope="module")
def driven():
    runs = {}
    for name, make in (("subproc", SubprocVecEnv), ("local", LocalFirstVecEnv),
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
    assert len(got["reset_infos"][0]) == N_ENVS


def test_local_first_answers_attribute_calls_in_index_order(driven):
    ref, got = driven["subproc"], driven["local"]
    specs_ref, wrapped_ref, _ = ref["attrs"]
    specs, wrapped, rng = got["attrs"]
    assert [s.id for s in specs] == [s.id for s in specs_ref] == ["CartPole-v1", "CartPole-v1"]
    assert wrapped == wrapped_ref == [True] * N_ENVS
    assert len(rng) == 1
    assert got["tags"] == ref["tags"] == [False, "x", None, "x"]   # not on every env; set on 0 and 2 only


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
