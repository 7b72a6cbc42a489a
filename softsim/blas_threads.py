"""One BLAS thread for softsim's numerics, in every process that runs them.

softsim's matrices are small (a finger's chain: tens of states), and numpy's and scipy's
OpenBLAS start a thread per core. On a 2-core machine those threads only wait for each other,
and for the other core's work. Measured on this machine with another process busy:
scipy's exponential of a 21-state matrix (rk4's 10-segment finger), 3-5 ms with two threads
against 0.03-0.05 ms with one; the rk4 tests 190 s against 33 s.

- :func:`one_blas_thread` sets it for this process (if numpy is not loaded yet) and for every
  process it spawns: the ``softsim`` command calls it first thing, batch workers get it.
- :func:`single_threaded_workers` sets it only while processes are spawned.
- :func:`blas_scope` limits BLAS already loaded, for a while: the solver runs its rk4 and
  implicit steps inside it, so softsim used from Python, a notebook or pytest runs them as its
  command does, and the caller's BLAS is back as it was after each step.

A count the user set in the environment is always kept.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator
from typing import ContextManager

BLAS_THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def one_blas_thread() -> None:
    """One BLAS thread for this process (if numpy is not loaded yet) and the processes it
    spawns, unless the user set a count."""
    for name in BLAS_THREAD_ENV:
        os.environ.setdefault(name, "1")


@contextlib.contextmanager
def single_threaded_workers() -> Iterator[None]:
    """While open, processes spawned from here start with one BLAS thread (unless the user set
    a count, :func:`one_blas_thread`); the environment is restored afterwards."""
    saved = {name: os.environ.get(name) for name in BLAS_THREAD_ENV}
    one_blas_thread()
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def blas_scope() -> Callable[[], ContextManager]:
    """A maker of contexts in which the BLAS libraries loaded now run on one thread.

    Call it once the libraries the work needs are imported (rk4: after ``scipy.linalg``, which
    loads its own OpenBLAS), then enter a fresh context around each piece of work: about 30 us
    each, nothing when every loaded BLAS already has one thread (the ``softsim`` command, its
    workers) or the user set a count."""
    if any(name in os.environ for name in BLAS_THREAD_ENV):
        return contextlib.nullcontext
    from threadpoolctl import ThreadpoolController

    blas = ThreadpoolController().select(user_api="blas")
    if all(library["num_threads"] == 1 for library in blas.info()):
        return contextlib.nullcontext
    return lambda: blas.limit(limits=1)
