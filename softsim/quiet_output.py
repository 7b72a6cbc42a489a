"""Keeping C libraries' own output off softsim's streams.

pybullet writes from C straight to the process's file descriptors: its build banner ("pybullet
build time: ...") to stderr when it is first imported, b3 warnings and V-HACD's log to stdout.
On a terminal the banner stood before every command's first line, an error included, and once
more for each batch worker, in the middle of the progress bar; on stdout such writes would
corrupt machine-readable output. :func:`silenced` closes a descriptor for a block of code, and
:func:`quiet_pybullet_import` makes the first ``import pybullet`` of the process, wherever it
happens, run inside it. This module imports nothing heavy, so the package can install the hook
without importing pybullet.
"""

from __future__ import annotations

import contextlib
import ctypes
import importlib.abc
import importlib.util
import os
import sys
from typing import Iterator

STDOUT_FD = 1
STDERR_FD = 2


@contextlib.contextmanager
def silenced(fd: int) -> Iterator[None]:
    """Redirect file descriptor ``fd`` (1 stdout, 2 stderr) to /dev/null for the block.

    Python's and C's buffers are flushed before and after, so nothing written before the block
    is lost and nothing written inside leaks out later. A Python exception raised inside still
    propagates (and is printed by whoever catches it, after the descriptor is back).
    """
    stream = sys.stdout if fd == STDOUT_FD else sys.stderr
    if stream is not None:
        stream.flush()
    libc = ctypes.CDLL(None)
    libc.fflush(None)
    try:
        saved_fd = os.dup(fd)
    except OSError:  # the descriptor is closed: nothing can be written to it anyway
        yield
        return
    devnull_fd = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull_fd, fd)
        yield
    finally:
        libc.fflush(None)
        os.dup2(saved_fd, fd)
        os.close(saved_fd)
        os.close(devnull_fd)


class _QuietLoader(importlib.abc.Loader):
    """Runs another loader's module creation and execution with stderr silenced."""

    def __init__(self, loader):
        self._loader = loader

    def create_module(self, spec):
        with silenced(STDERR_FD):  # an extension module's init (its banner) runs here
            return self._loader.create_module(spec)

    def exec_module(self, module):
        with silenced(STDERR_FD):
            self._loader.exec_module(module)


class _QuietPybulletFinder(importlib.abc.MetaPathFinder):
    """Finds ``pybullet`` as the other finders do, and hands it out with a quiet loader once."""

    def find_spec(self, name, path=None, target=None):
        if name != "pybullet":
            return None
        sys.meta_path.remove(self)  # once: later imports find the module already loaded
        spec = importlib.util.find_spec(name)  # as the remaining finders would find it
        if spec is not None and spec.loader is not None:
            spec.loader = _QuietLoader(spec.loader)
        return spec


def quiet_pybullet_import() -> None:
    """Make the process's first ``import pybullet`` print no build banner (nothing if pybullet
    is already imported, e.g. by the user's own code before softsim's)."""
    if "pybullet" in sys.modules or any(isinstance(f, _QuietPybulletFinder) for f in sys.meta_path):
        return
    sys.meta_path.insert(0, _QuietPybulletFinder())
