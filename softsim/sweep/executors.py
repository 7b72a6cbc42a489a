"""Executors for sweeps: thin adapters that map a pure function over jobs and yield results as
they complete.

Both have one method, ``map_unordered(function, jobs)``, yielding ``(index, result)`` pairs in
completion order, where ``result`` is the function's return value or a
:class:`~softsim.task.workers.WorkerDied` when the process running that job died (killed,
``os._exit``, out of memory). They never retry: :func:`softsim.task.workers.map_with_retries`
does, the same way for both.

- :class:`~softsim.task.workers.LocalExecutor`: processes on this machine (``softsim run``
  uses it too).
- :class:`RayExecutor`: Ray tasks (``max_retries=0``: a crash is reported, not hidden) on the
  cluster at ``address``, or on a local Ray with ``workers`` CPUs started for the sweep.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any

from softsim.errors import SoftsimError
from softsim.task.workers import LocalExecutor, WorkerDied

EXECUTORS = ("local", "ray")


class RayExecutor:
    """Ray tasks on an existing cluster (``address``) or on a local Ray started here."""

    def __init__(self, address: str | None = None, workers: int = 2):
        try:
            import ray
        except ImportError:
            raise SoftsimError("ray is not installed: pip install 'softsim[ray]'", field_path="--executor") from None
        if workers < 1:
            raise SoftsimError(f"must be >= 1 (got {workers})", field_path="--workers")
        self._ray = ray
        self.address = address
        self.workers = workers

    def __enter__(self) -> RayExecutor:
        if self.address is not None:
            self._ray.init(address=self.address, log_to_driver=False)
        else:
            self._ray.init(num_cpus=self.workers, include_dashboard=False, log_to_driver=False)
        return self

    def __exit__(self, *exc) -> None:
        self._ray.shutdown()

    def map_unordered(self, function: Callable, jobs: Sequence[tuple]) -> Iterator[tuple[int, Any]]:
        """``function(*jobs[i])`` as Ray tasks, yielded as ``(i, result or WorkerDied)`` on completion.

        Arguments shared by several jobs (the same object) are put in the object store once.
        """
        ray = self._ray
        remote = ray.remote(max_retries=0)(function)
        stored: dict[int, Any] = {}

        def argument(value):
            if id(value) not in stored:
                stored[id(value)] = ray.put(value)
            return stored[id(value)]

        pending = {remote.remote(*(argument(a) for a in job)): index for index, job in enumerate(jobs)}
        died = (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError, ray.exceptions.OutOfMemoryError,
                ray.exceptions.LocalRayletDiedError)
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for reference in ready:
                index = pending.pop(reference)
                try:
                    yield index, ray.get(reference)
                except died as error:
                    yield index, WorkerDied(f"the Ray worker died while running it ({type(error).__name__})")


def make_executor(kind: str, workers: int, address: str | None = None) -> LocalExecutor | RayExecutor:
    """The executor ``kind`` (local or ray); ``address`` only for ray."""
    if kind not in EXECUTORS:
        raise SoftsimError(f"must be one of {', '.join(EXECUTORS)} (got {kind!r})", field_path="--executor")
    if kind == "local":
        if address is not None:
            raise SoftsimError("--address is for --executor ray", field_path="--address")
        return LocalExecutor(workers)
    return RayExecutor(address, workers)
