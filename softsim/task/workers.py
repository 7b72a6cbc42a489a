"""Worker processes on this machine, for batches and sweeps.

- :class:`LocalExecutor` maps a function over jobs in ``spawn``-ed processes and yields each
  result as it completes, or a :class:`WorkerDied` for a job whose process died (killed, out of
  memory, ``os._exit``): at most ``workers`` jobs are in flight, so a dying worker takes down
  only the jobs that were running; the broken pool is replaced and the other jobs go on. (A
  ``multiprocessing.Pool`` loses a dead worker's job without a word and waits for it forever.)
- :func:`map_with_retries` runs a job whose worker died again, up to a number of attempts.
- Each worker gets one BLAS thread (:mod:`softsim.blas_threads`): numpy's BLAS starts a thread
  per core in every process, and two trial workers on a two-core machine then fight over the
  cores with four spinning threads (measured: 2 workers gave 0.87x the throughput of one, 1.31x
  with one BLAS thread each). Ray sets the same for its workers.
"""

from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from softsim.blas_threads import single_threaded_workers
from softsim.errors import SoftsimError

@dataclass(frozen=True)
class WorkerDied:
    """The process running a job died before returning; ``reason`` says how, in plain words."""

    reason: str


class LocalExecutor:
    """Processes on this machine; nothing to start.

    While entered, the worker processes it spawns get one BLAS thread each
    (:func:`single_threaded_workers`).
    """

    def __init__(self, workers: int):
        if workers < 1:
            raise SoftsimError(f"must be >= 1 (got {workers})", field_path="--workers")
        self.workers = workers
        self._threads = None

    def __enter__(self) -> LocalExecutor:
        self._threads = single_threaded_workers()
        self._threads.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        self._threads.__exit__(*exc)

    def map_unordered(self, function: Callable, jobs: Sequence[tuple]) -> Iterator[tuple[int, Any]]:
        """``function(*jobs[i])`` for every i, yielded as ``(i, result or WorkerDied)`` on completion."""
        waiting = list(range(len(jobs)))[::-1]
        context = multiprocessing.get_context("spawn")
        while waiting:
            with ProcessPoolExecutor(min(self.workers, len(waiting)), mp_context=context,
                                     initializer=_leave_interrupts_to_the_parent) as pool, _stopped_on_exit(pool):
                running = {}
                broken = False
                while (waiting and not broken) or running:
                    while waiting and not broken and len(running) < self.workers:
                        index = waiting.pop()
                        running[pool.submit(function, *jobs[index])] = index
                    done, _ = wait(running, return_when=FIRST_COMPLETED)
                    for future in done:
                        index = running.pop(future)
                        try:
                            yield index, future.result()
                        except BrokenProcessPool:
                            broken = True
                            yield index, WorkerDied("the process pool broke while it ran (a worker process died)")


def _leave_interrupts_to_the_parent() -> None:
    """In a worker: ignore Ctrl-C, which the terminal sends the whole process group; the parent
    stops the workers itself (a worker interrupted mid-import printed a traceback each)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextmanager
def _stopped_on_exit(pool: ProcessPoolExecutor):
    """Terminate the pool's workers when the parent leaves early (Ctrl-C, SIGTERM, an error):
    shutting a pool down waits for its running jobs, whole trials."""
    try:
        yield
    except BaseException:
        processes = list((getattr(pool, "_processes", None) or {}).values())  # no public call before 3.14
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.terminate()
        raise


MAX_ATTEMPTS = 3
"""How many times a job whose worker died is started before it is given up."""


@dataclass(frozen=True)
class JobOutcome:
    """What became of one job: its result (a :class:`WorkerDied` if its worker died on every
    attempt), how many times it was started, and why it was last restarted ("" if never)."""

    index: int
    result: Any
    attempts: int
    retry_reason: str


def map_with_retries(executor, function: Callable, jobs: Sequence[tuple],
                     max_attempts: int = MAX_ATTEMPTS) -> Iterator[JobOutcome]:
    """``executor.map_unordered(function, jobs)``, starting a job whose worker died again (the
    function is pure, so a rerun gives the same result), up to ``max_attempts`` times."""
    attempts = [0] * len(jobs)
    reasons = [""] * len(jobs)
    todo = list(range(len(jobs)))
    while todo:
        again = []
        for position, result in executor.map_unordered(function, [jobs[i] for i in todo]):
            index = todo[position]
            attempts[index] += 1
            if isinstance(result, WorkerDied):
                reasons[index] = f"{result.reason} (attempt {attempts[index]})"
                if attempts[index] < max_attempts:
                    again.append(index)
                    continue
            yield JobOutcome(index, result, attempts[index], reasons[index])
        todo = again
