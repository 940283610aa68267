"""Where the sweep's tasks run: this process, a local process pool, or a Ray cluster. Every executor runs the
same top-level task functions (trainer/reproduce/sweep.py) on the same picklable task objects, so the results
for the same seeds are the same whichever runs them (a training run seeds torch, numpy and its environments
from its own seed; torch uses one thread in every run).

    LocalExecutor(workers=1)   the tasks one after another in this process (the default on 2 cores: a training
                               run already keeps both busy with its 2 environment processes)
    LocalExecutor(workers=N)   a ``ProcessPoolExecutor`` of N spawned processes (not daemonic, so a training
                               run may start its environment processes)
    RayExecutor(address)       Ray remote tasks (the optional ``ray`` extra): ``address`` is a cluster's
                               (``auto``, ``ray://host:10001``, ...) or ``local`` for a Ray instance started
                               here. A training task asks for as many CPUs as it has environment processes.
                               The output folder must be on a file system every node sees.

``map(fn, tasks, cpus)`` yields ``(task, result)`` as tasks finish; a task that raises yields a result with
``action`` "failed" and the error, so one failure never stops a sweep.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any

RAY_MISSING = "--ray-address needs the ray extra (ray is not installed): pip install 'mhhtof[ray]'"


def _failed(error: BaseException) -> dict[str, Any]:
    return {"action": "failed", "error": f"{type(error).__name__}: {error}"}


class LocalExecutor:
    """This process (``workers`` = 1) or a pool of ``workers`` spawned processes."""

    def __init__(self, workers: int = 1) -> None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.workers = workers

    @property
    def description(self) -> str:
        return "this process" if self.workers == 1 else f"a local pool of {self.workers} processes"

    def map(self, fn: Callable[[Any], dict], tasks: Sequence[Any],
            cpus: Callable[[Any], int] | None = None) -> Iterator[tuple[Any, dict]]:
        if self.workers == 1 or len(tasks) <= 1:
            for task in tasks:
                try:
                    yield task, fn(task)
                except Exception as error:
                    yield task, _failed(error)
            return
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=self.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = {pool.submit(fn, task): task for task in tasks}
            for future in as_completed(futures):
                try:
                    yield futures[future], future.result()
                except Exception as error:  # the worker died or the task raised past its own guard
                    yield futures[future], _failed(error)

    def close(self) -> None:
        pass


class RayExecutor:
    """Ray remote tasks (module docstring)."""

    def __init__(self, address: str, num_cpus: int | None = None) -> None:
        try:
            import ray
        except ImportError:
            raise RuntimeError(RAY_MISSING) from None
        self._ray = ray
        self.address = address
        self._started_here = address == "local"
        if not ray.is_initialized():
            if self._started_here:
                ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
            else:
                ray.init(address=address, log_to_driver=False)

    @property
    def description(self) -> str:
        return "a local Ray instance" if self._started_here else f"the Ray cluster at {self.address}"

    def map(self, fn: Callable[[Any], dict], tasks: Sequence[Any],
            cpus: Callable[[Any], int] | None = None) -> Iterator[tuple[Any, dict]]:
        ray = self._ray
        remote = ray.remote(max_retries=0)(fn)
        pending = {}
        for task in tasks:
            ref = remote.options(num_cpus=cpus(task) if cpus else 1).remote(task)
            pending[ref] = task
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                task = pending.pop(ref)
                try:
                    yield task, ray.get(ref)
                except Exception as error:  # RayTaskError, a lost worker
                    yield task, _failed(error)

    def close(self) -> None:
        if self._started_here and self._ray.is_initialized():
            self._ray.shutdown()


def make_executor(workers: int = 1, ray_address: str | None = None, num_cpus: int | None = None):
    """A RayExecutor with an address, else a LocalExecutor."""
    if ray_address:
        return RayExecutor(ray_address, num_cpus=num_cpus)
    return LocalExecutor(workers)


__all__ = ["LocalExecutor", "RayExecutor", "make_executor", "RAY_MISSING"]
