"""What a running trial shows to whoever watches it: loggers, renderers, progress.

The trial loop (``softsim.task.trial.run_trial``) owns the simulation; observers only read. It
calls ``on_start`` once, ``on_sample`` every ``sample_period_s`` of simulated time rounded to
whole steps (every step when 0; :func:`sample_steps`), ``on_event`` at each task phase change
and at the outcome, and ``on_end`` exactly once, also when the trial diverged, failed or was
interrupted (it is called from a ``finally``), so an observer can always close its files cleanly;
an observer that raises there does not keep the others from theirs. ``on_end`` comes before the
trial's pybullet client is closed: the ``SceneView`` given to ``on_start`` still shows the
trial's last state (the logger writes it as its end sample).

Data flows one way: an observer never changes the simulation, so a trial's result is the same
whether or not anybody watches it.

An observer that never reads the robot's visual shapes may say so with a class attribute
``reads_visuals = False``: a trial whose observers all say so (or that has none) loads the robot
without them, about 35 ms less per trial. Observers without the attribute are taken to read them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from softsim.description.compiler import CompiledModel
    from softsim.physics.solver import SoftJointSolver


def sample_steps(sample_period_s: float, dt_s: float) -> int:
    """Physics steps between an observer's samples: its period rounded to whole steps, at least
    one (0 s: every step). The trial samples at this; a log states the period it gives."""
    return max(1, round(sample_period_s / dt_s)) if sample_period_s > 0 else 1


OBJECT_FRAME_PREFIX = "object/"
"""Prefix of an object's frame and entity names in logs and views."""


@dataclass(frozen=True)
class TrialInfo:
    """Which trial this is."""

    trial: int
    object_name: str
    seed: int
    scenario_name: str
    metadata: dict[str, str] = field(default_factory=dict)  # resolved scenario, versions


@dataclass
class SceneView:
    """The parts of a built scene an observer may read (pybullet ids are in ``client``)."""

    client: int
    robot: int
    solver: SoftJointSolver
    compiled: CompiledModel
    object_ids: dict[str, int]  # object name -> pybullet body id
    static_ids: dict[str, int]  # conveyor frame, belt, box, floor -> pybullet body id
    link_names: dict[int, str]  # robot link index -> link name (-1 is the base)

    def world_bodies(self) -> dict[str, int]:
        """Every body but the robot, by the frame name logs and views give it: static bodies by
        their own names, objects as ``object/<name>`` (a user's object file may be named box.obj
        or link6.obj; its frame must take neither the container's name nor a robot link's)."""
        return {**self.static_ids, **{f"{OBJECT_FRAME_PREFIX}{name}": body for name, body in self.object_ids.items()}}


class TrialObserver(Protocol):
    """Receives a trial's samples and events; see the module docstring for the call order."""

    sample_period_s: float

    def on_start(self, info: TrialInfo, scene: SceneView) -> None: ...

    def on_sample(self, time_s: float, scene: SceneView) -> None: ...

    def on_event(self, time_s: float, name: str, detail: str) -> None: ...

    def on_end(self, outcome: str, reason: str, metrics: dict[str, float]) -> None: ...
