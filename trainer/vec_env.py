"""Vectorised training environments for a machine with few cores: the first environment in the learner's
process, the others in worker processes that poll for their next command before they sleep.

Why. PPO steps its environments in lockstep with the policy: the learner computes the actions, every
environment steps, the learner waits for all of them. With SB3's ``SubprocVecEnv`` and 2 environments on 2
cores that is three processes taking turns, and each of them sleeps (blocks on its pipe) for a few milliseconds
per step. On the shared development machine a core that sleeps that long comes back slow: an environment step
after a 2 ms sleep took 2.6-2.9 ms against 1.75 ms back to back or after 2 ms of busy waiting (the same process,
pinned to one core, nothing else of ours running). So:

* environment 0 runs in the learner's process while the others step in their workers, and
  the learner does not sleep while they work: one process fewer, and the learner's own environment step
  overlaps the workers';
* a waiting side polls its pipe for up to ``spin_s`` before it blocks (the worker for its next command, the
  learner for the workers' results), so a core that will be needed again within that time stays awake. The
  PPO update and the evaluations take far longer than ``spin_s``; after it the worker sleeps as before.

Polling burns the core it runs on, so it is only worth it while every process has a core of its own:
``default_spin_s`` is 0 (block at once, SB3's behaviour) when the workers and the learner outnumber the CPUs
this process may run on.

The environments and what they compute are SB3's: each environment is built by its factory in its own process
(the drivability checker's objects are not picklable), the workers run SB3's own worker loop
(``subproc_vec_env._worker``, with the polling wrapped around its pipe), environment k gets seed ``seed + k``
on reset as in ``SubprocVecEnv``, and the steps, resets and terminal observations are the same to the last bit
(tests/trainer/test_vec_env.py).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import SubprocVecEnv, VecEnv
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper, VecEnvIndices
from stable_baselines3.common.vec_env.patch_gym import _patch_env
from stable_baselines3.common.vec_env.subproc_vec_env import _stack_obs, _worker

#: Longest poll before a waiting side blocks on its pipe [s]: above an environment step and a policy step of
#: the vehicle (about 2 and 1 ms), far below a PPO update.
SPIN_S = 0.005
#: How long ``close`` waits for a worker's pending answer and for its exit before it terminates it [s].
CLOSE_TIMEOUT_S = 10.0


def default_spin_s(n_envs: int) -> float:
    """SPIN_S while the learner and the n_envs - 1 workers have a CPU each, else 0 (block at once). Only this
    process's CPU affinity is counted: several trainings sharing those CPUs (``mhhtof reproduce --workers``
    schedules each task on n_envs CPUs of its pool) should be given disjoint CPUs."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cpus = os.cpu_count() or 1
    return SPIN_S if n_envs <= cpus else 0.0


def wait_readable(conn: Any, spin_s: float) -> None:
    """Poll ``conn`` until it has something to read or ``spin_s`` has passed; the caller's ``recv`` then blocks
    for the rest (a closed pipe ends the poll at once: ``recv`` raises)."""
    if spin_s <= 0.0:
        return
    end = time.perf_counter() + spin_s
    try:
        while not conn.poll():
            if time.perf_counter() >= end:
                return
    except (EOFError, OSError):
        return


class _PollingConnection:
    """A worker's end of its pipe whose ``recv`` polls for ``spin_s`` before it blocks."""

    __slots__ = ("_conn", "_spin_s")

    def __init__(self, conn: Any, spin_s: float) -> None:
        self._conn = conn
        self._spin_s = spin_s

    def recv(self) -> Any:
        wait_readable(self._conn, self._spin_s)
        return self._conn.recv()

    def send(self, obj: Any) -> None:
        self._conn.send(obj)

    def close(self) -> None:
        self._conn.close()


def _polling_worker(remote: Any, parent_remote: Any, env_fn_wrapper: CloudpickleWrapper, spin_s: float) -> None:
    """SB3's worker loop on a polling pipe."""
    _worker(_PollingConnection(remote, spin_s), parent_remote, env_fn_wrapper)  # type: ignore[arg-type]


class PollingSubprocVecEnv(SubprocVecEnv):
    """``SubprocVecEnv`` whose workers and ``step_wait`` poll their pipes for ``spin_s`` before blocking."""

    def __init__(self, env_fns: list[Callable[[], Any]], spin_s: float = SPIN_S, start_method: str | None = None):
        self.waiting = False
        self.closed = False
        self.spin_s = float(spin_s)
        if start_method is None:
            start_method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
        ctx = mp.get_context(start_method)
        pipes = [ctx.Pipe() for _ in env_fns]
        self.remotes = tuple(p[0] for p in pipes)
        self.work_remotes = tuple(p[1] for p in pipes)
        self.processes = []
        for work_remote, remote, env_fn in zip(self.work_remotes, self.remotes, env_fns, strict=True):
            process = ctx.Process(target=_polling_worker,  # type: ignore[attr-defined]
                                  args=(work_remote, remote, CloudpickleWrapper(env_fn), self.spin_s), daemon=True)
            process.start()
            self.processes.append(process)
            work_remote.close()
        try:
            self.remotes[0].send(("get_spaces", None))
            observation_space, action_space = self.remotes[0].recv()
            VecEnv.__init__(self, len(env_fns), observation_space, action_space)
        except BaseException:
            self.close()
            raise

    def step_wait(self):
        for remote in self.remotes:
            wait_readable(remote, self.spin_s)
        return super().step_wait()

    def drain(self) -> None:
        """Read and drop the pending answer of each worker that was sent a command (so the pipes stay in step
        after this process failed between a send and its receive)."""
        for remote, process in zip(self.remotes, self.processes, strict=True):
            try:
                if process.is_alive() and remote.poll(CLOSE_TIMEOUT_S):
                    remote.recv()
            except (EOFError, OSError):
                pass
        self.waiting = False

    def close(self) -> None:
        """SubprocVecEnv's close that does not hang on a dead or stuck worker: pending answers are awaited for at
        most CLOSE_TIMEOUT_S, a worker that has not exited CLOSE_TIMEOUT_S after "close" is terminated."""
        if self.closed:
            return
        self.closed = True
        if self.waiting:
            self.drain()
        for remote in self.remotes:
            try:
                remote.send(("close", None))
            except (OSError, ValueError):
                pass
        for process in self.processes:
            process.join(CLOSE_TIMEOUT_S)
            if process.is_alive():
                process.terminate()
                process.join(1.0)
        for remote in self.remotes:
            remote.close()


class LocalFirstVecEnv(VecEnv):
    """Environment 0 in this process, environments 1 .. n-1 in ``PollingSubprocVecEnv`` workers (module
    docstring). Returns what ``SubprocVecEnv(env_fns)`` returns: environment 0 is stepped, reset and asked for
    attributes with the worker loop's own rules (``_step_local`` and friends), and the answers of all of them
    are stacked as SubprocVecEnv stacks them (the rewards stay float64, as the workers send Python floats;
    DummyVecEnv would round them to float32)."""

    def __init__(self, env_fns: list[Callable[[], Any]], spin_s: float | None = None,
                 start_method: str | None = None) -> None:
        if not env_fns:
            raise ValueError("LocalFirstVecEnv needs at least one environment factory")
        self.spin_s = default_spin_s(len(env_fns)) if spin_s is None else float(spin_s)
        self.remote: PollingSubprocVecEnv | None = None
        if len(env_fns) > 1:   # the workers first (a failing worker start leaves nothing in this process)
            self.remote = PollingSubprocVecEnv(env_fns[1:], self.spin_s, start_method)
        try:
            self.env = _patch_env(env_fns[0]())
            super().__init__(len(env_fns), self.env.observation_space, self.env.action_space)
        except BaseException:
            if self.remote is not None:
                self.remote.close()
            raise
        self._action: Any = None
        self._reset_info0: dict[str, Any] = {}   # as the worker loop: the latest reset's info, sent every step
        self.closed = False

    @property
    def processes(self) -> list[Any]:
        """The worker processes (environments 1 .. n-1)."""
        return [] if self.remote is None else list(self.remote.processes)

    def _remotes(self) -> tuple[Any, ...]:
        return () if self.remote is None else self.remote.remotes

    def _receive(self, first: tuple) -> list[tuple]:
        """Environment 0's answer, then each worker's (polling first), in environment order."""
        results = [first]
        for remote in self._remotes():
            wait_readable(remote, self.spin_s)
            results.append(remote.recv())
        if self.remote is not None:
            self.remote.waiting = False
        return results

    def _step_local(self, action: Any) -> tuple:
        """SB3's worker loop's "step": auto-reset, the terminal observation and TimeLimit.truncated in info, and the
        latest reset's info with every step."""
        observation, reward, terminated, truncated, info = self.env.step(action)
        done = terminated or truncated
        info["TimeLimit.truncated"] = truncated and not terminated
        if done:
            info["terminal_observation"] = observation
            observation, self._reset_info0 = self.env.reset()
        return observation, reward, done, info, self._reset_info0

    def step_async(self, actions: np.ndarray) -> None:
        for remote, action in zip(self._remotes(), actions[1:], strict=True):
            remote.send(("step", action))
        if self.remote is not None:
            self.remote.waiting = True
        self._action = actions[0]

    def step_wait(self):
        action, self._action = self._action, None
        try:
            first = self._step_local(action)
        except BaseException:
            if self.remote is not None:   # the workers stepped: read their answers, or the next step reads these
                self.remote.drain()
            raise
        obs, rews, dones, infos, self.reset_infos = zip(*self._receive(first), strict=True)
        return _stack_obs(obs, self.observation_space), np.stack(rews), np.stack(dones), infos

    def reset(self):
        for k, remote in enumerate(self._remotes(), start=1):   # the workers reset while this process does
            remote.send(("reset", (self._seeds[k], self._options[k])))
        options = {"options": self._options[0]} if self._options[0] else {}
        first = self.env.reset(seed=self._seeds[0], **options)
        self._reset_info0 = first[1]
        obs, self.reset_infos = zip(*self._receive(first), strict=True)
        self._reset_seeds()
        self._reset_options()
        return _stack_obs(obs, self.observation_space)

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        try:
            self.env.close()
        finally:
            if self.remote is not None:
                self.remote.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        rest = [] if self.remote is None else list(self.remote.get_images())
        return [self.env.render() if self.render_mode == "rgb_array" else None] + rest

    def _each(self, indices: VecEnvIndices, local: Callable[[], Any],
              remote: Callable[[list[int]], list[Any]]) -> list[Any]:
        """local() for environment 0, remote(worker indices) for the others, the answers in ``indices`` order."""
        order = [self._index(i) for i in self._get_indices(indices)]
        others = [i - 1 for i in order if i != 0]
        answers = iter(remote(others) if others else [])
        return [local() if i == 0 else next(answers) for i in order]

    def _index(self, i: int) -> int:
        """An environment index as SubprocVecEnv reads it (Python indexing: -1 is the last)."""
        k = int(i) + self.num_envs if int(i) < 0 else int(i)
        if not 0 <= k < self.num_envs:
            raise IndexError(f"environment index {i} out of range for {self.num_envs} environments")
        return k

    def has_attr(self, attr_name: str) -> bool:
        try:
            self.env.get_wrapper_attr(attr_name)
        except AttributeError:
            return False
        return self.remote is None or self.remote.has_attr(attr_name)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return self._each(indices, lambda: self.env.get_wrapper_attr(attr_name),
                          lambda idx: self.remote.get_attr(attr_name, idx))   # type: ignore[union-attr]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self._each(indices, lambda: setattr(self.env, attr_name, value),
                   lambda idx: [self.remote.set_attr(attr_name, value, idx)] * len(idx))  # type: ignore[union-attr]

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        return self._each(indices, lambda: self.env.get_wrapper_attr(method_name)(*method_args, **method_kwargs),
                          lambda idx: self.remote.env_method(method_name, *method_args,   # type: ignore[union-attr]
                                                             indices=idx, **method_kwargs))

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        from stable_baselines3.common.env_util import is_wrapped

        return self._each(indices, lambda: is_wrapped(self.env, wrapper_class),
                          lambda idx: self.remote.env_is_wrapped(wrapper_class, idx))   # type: ignore[union-attr]


__all__ = ["LocalFirstVecEnv", "PollingSubprocVecEnv", "default_spin_s", "wait_readable", "SPIN_S"]
