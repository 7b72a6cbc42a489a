"""A sweep point as a runnable task, and the pure trial function the executors map over tasks.

A :class:`PointTask` carries everything a trial at that point needs, as data: the point's
resolved scenario and, when the sweep changes description fields, the point's description as
YAML text. The worker writes that text to a file named by its content hash in its own temporary
folder, removed when the process ends (the scenario API reads descriptions from files) and points the scenario at it, so the
task runs the same on any worker of any machine that has softsim and the scenario's files.
"""

from __future__ import annotations

import atexit
import functools
import hashlib
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from softsim.atomic_file import write_atomically
from softsim.task.batch import run_one
from softsim.task.scenario import Scenario
from softsim.task.trial import TrialSpec

WORKER_EXIT_ENV = "SOFTSIM_SWEEP_TEST_WORKER_EXIT"
"""Fault injection for tests: ``POINT:TRIAL:MARKER``. The worker running that trial exits
(``os._exit(3)``, no clean-up) the first time, and creates the file MARKER so it runs normally
when retried. Unset in normal use."""


@dataclass(frozen=True)
class Point:
    """One combination of parameter values (in the sweep's parameter order)."""

    point: int
    values: tuple[Any, ...]


@dataclass(frozen=True)
class PointTask:
    """What a worker needs to run the trials of one point."""

    point: int
    scenario: Scenario
    description_yaml: str | None

    def local_scenario(self) -> Scenario:
        """The scenario with its description file materialised on this machine."""
        if self.description_yaml is None:
            return self.scenario
        robot = self.scenario.robot.model_copy(update={"description": str(description_file(self.description_yaml))})
        return self.scenario.model_copy(update={"robot": robot})


def description_file(description_yaml: str) -> Path:
    """The description text as a file in this process's own temporary folder, named by its
    content hash; the folder goes when the process ends (each left a file in /tmp for good)."""
    digest = hashlib.sha256(description_yaml.encode()).hexdigest()[:16]
    path = _process_folder() / f"description-{digest}.yaml"
    if not path.is_file():
        write_atomically(path, description_yaml.encode())
    return path


@functools.lru_cache(maxsize=1)
def _process_folder() -> Path:
    """A temporary folder for this process, removed at its exit (a spawned worker exits through
    the interpreter too, so its own goes with it)."""
    folder = Path(tempfile.mkdtemp(prefix="softsim-sweep-"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    return folder


def run_point_trial(task: PointTask, spec: TrialSpec) -> dict[str, str]:
    """Run one trial of a point; its trials.csv row (a pure function of task and spec)."""
    _injected_worker_exit(task.point, spec.trial)
    return run_one(task.local_scenario(), spec, None)


def _injected_worker_exit(point: int, trial: int) -> None:
    """The test hook of WORKER_EXIT_ENV."""
    setting = os.environ.get(WORKER_EXIT_ENV)
    if not setting:
        return
    point_text, trial_text, marker = setting.split(":", 2)
    if (int(point_text), int(trial_text)) == (point, trial) and not Path(marker).exists():
        Path(marker).touch()
        os._exit(3)
