"""The speed/accuracy trade: each integrator setting's error against the references and its cost.

For every configuration (integrator, step, substeps, segments) the finger is measured four
times: statics under a tip load of alpha = 1 (error against the elastica, % of L), a free
vibration without damping (first frequency against Euler-Bernoulli, %), a free vibration with
the description's damping (the measured damping ratio against the one the joints are given, in
points of ratio), and a wrap around a fixed cylinder at full pressure (contact force against
explicit springs at true inertia and 1/4080 s, %, and the penetration). Cost is wall time per
simulated second of the free vibration. A configuration is on the Pareto front when no other is
both cheaper and at least as accurate on the worst of its errors.
"""

from __future__ import annotations

import math
import statistics
import tempfile
import time
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path

from softsim.bench.measurements import deflection, free_vibration, wrap_cylinder
from softsim.bench.rig import FingerOverrides, finger_model
from softsim.physics.guard import Diverged
from softsim.physics.solver import SolverSettings
from softsim.task.batch import run_batch
from softsim.task.scenario import Scenario


@dataclass(frozen=True)
class Configuration:
    integrator: str
    dt_s: float
    substeps: int
    segments: int


def default_configurations() -> list[Configuration]:
    """The settings a user would weigh against each other on the realistic finger."""
    configs = [Configuration("scaled", 1 / 240, k, 10) for k in (1, 2, 4, 8)]
    configs += [Configuration("scaled", 1 / 120, 1, 10), Configuration("scaled", 1 / 240, 1, 5),
                Configuration("scaled", 1 / 240, 1, 20)]
    configs += [Configuration("implicit", 1 / 240, k, 10) for k in (1, 4)]
    configs += [Configuration("rk4", 1 / 240, 1, n) for n in (5, 10)]
    configs += [Configuration("rk4", 1 / 120, 1, 10)]
    configs += [Configuration("euler", 1 / 240, k, 10) for k in (1, 12)]
    return configs


@dataclass(frozen=True)
class TradeoffRow:
    integrator: str
    dt_s: float
    substeps: int
    segments: int
    statics_error_percent_L: float
    frequency_error_percent: float
    damping_ratio_error: float
    contact_force_error_percent: float
    penetration_m: float
    worst_error_percent: float
    wall_s_per_sim_s: float
    status: str
    pareto: bool = False

    def as_dict(self) -> dict:
        return asdict(self)


def contact_reference_n(description: Path, segments: int) -> float:
    """Cylinder-wrap force of explicit springs at true inertia (link damping brings them to
    rest): 1/4080 s at 10 segments, the step shrinking as N^2 with the stiffest mode."""
    undamped = finger_model(description, overrides=FingerOverrides(segments=segments,
                                                                    damping_ratio=0.0))
    substeps = math.ceil(17 * (segments / 10) ** 2)
    return wrap_cylinder(undamped, SolverSettings(integrator="euler", substeps=substeps),
                         duration_s=5.0, link_damping_per_s=5.0).force_magnitude_n


def measure(description: Path, config: Configuration, contact_reference: float,
            vibration_s: float = 1.5) -> TradeoffRow:
    """All four errors and the cost of one configuration; diverged settings are marked."""
    settings = SolverSettings(integrator=config.integrator, dt_s=config.dt_s, substeps=config.substeps)
    model = finger_model(description, overrides=FingerOverrides(segments=config.segments))
    undamped = finger_model(description, overrides=FingerOverrides(segments=config.segments,
                                                                    damping_ratio=0.0))
    nan = math.nan
    try:
        force = model.bending_stiffness_nm2 / model.length_m**2
        statics = 100 * deflection(model, settings, tip_force_n=force).tip_error_m / model.length_m
        ringing = free_vibration(undamped, settings, vibration_s)
        frequency = 100 * (ringing.frequency_hz / ringing.euler_bernoulli_hz - 1)
        damped = free_vibration(model, settings, vibration_s)
        target_ratio = model.spec.damping.ratio
        damping_error = abs(damped.damping_ratio - target_ratio)
        wrap = wrap_cylinder(model, settings)
        contact = 100 * (wrap.force_magnitude_n / contact_reference - 1)
        penetration = wrap.max_penetration_m
        cost = ringing.wall_s / vibration_s
        worst = max(abs(statics), abs(frequency), 100 * damping_error, abs(contact))
        status = "ok"
    except Diverged as error:
        statics = frequency = damping_error = contact = penetration = worst = cost = nan
        status = f"diverged: {error.reason}"
    return TradeoffRow(config.integrator, config.dt_s, config.substeps, config.segments,
                       statics, frequency, damping_error, contact, penetration, worst, cost, status)


def mark_pareto(rows: list[TradeoffRow]) -> list[TradeoffRow]:
    """Flag the rows no other row beats on both cost and worst error."""
    valid = [r for r in rows if r.status == "ok"]
    marked = []
    for row in rows:
        front = row.status == "ok" and not any(
            other.wall_s_per_sim_s <= row.wall_s_per_sim_s
            and other.worst_error_percent <= row.worst_error_percent
            and (other.wall_s_per_sim_s, other.worst_error_percent)
            != (row.wall_s_per_sim_s, row.worst_error_percent)
            for other in valid
        )
        marked.append(TradeoffRow(**{**row.as_dict(), "pareto": front}))
    return marked


def run_tradeoff(description: Path, configs: list[Configuration] | None = None) -> list[TradeoffRow]:
    """Measure every configuration and mark the Pareto front."""
    configs = configs or default_configurations()
    references = {n: contact_reference_n(description, n) for n in {c.segments for c in configs}}
    return mark_pareto([measure(description, c, references[c.segments]) for c in configs])


@dataclass(frozen=True)
class TaskSetting:
    """One setting of the task trade-off: the soft-joint integrator, the physics step (s), its
    substeps, pybullet's contact solver iterations, and whether the pads' sticking contacts are
    anchored."""

    integrator: str
    dt_s: float
    substeps: int
    solver_iterations: int
    friction_anchor: bool = True


TASK_SETTINGS = (
    TaskSetting("scaled", 1 / 240, 1, 10), TaskSetting("scaled", 1 / 240, 1, 10, friction_anchor=False),
    TaskSetting("scaled", 1 / 240, 2, 10),
    TaskSetting("scaled", 1 / 240, 1, 5), TaskSetting("scaled", 1 / 240, 1, 20),
    TaskSetting("scaled", 1 / 200, 1, 10), TaskSetting("scaled", 1 / 160, 1, 10),
    TaskSetting("scaled", 1 / 120, 1, 10),
    TaskSetting("implicit", 1 / 240, 1, 10), TaskSetting("rk4", 1 / 240, 1, 10),
    TaskSetting("euler", 1 / 240, 1, 10),
)
"""The soft-joint integrators at the shipped 1/240 s and 10 iterations; the default without
friction anchors, with half and twice the iterations, and at the coarser steps a faster trial
would need."""


@dataclass(frozen=True)
class TaskRow:
    """One setting on a pick-and-place scenario: outcomes, how well the successes went, cost."""

    integrator: str
    dt_s: float
    substeps: int
    solver_iterations: int
    friction_anchor: bool
    trials: int
    successes: int
    outcomes: str  # e.g. "success 4, dropped 1"
    median_slip_m: float
    """Median over the successful trials of the object's shift in the palm while carried."""
    median_place_error_m: float
    """Median over the successful trials of the object's distance from the place pose."""
    real_time_factor: float

    def as_dict(self) -> dict:
        return asdict(self)


def task_tradeoff(base: Scenario, trials_per_object: int = 1,
                  settings=TASK_SETTINGS) -> list[TaskRow]:
    """Run a loaded scenario with each setting (one worker): what the task itself says.

    The finger-level front above does not see friction; this does: a scheme that cannot hold
    a grasp shows up as ``missed`` or ``dropped`` here, whatever its free-motion accuracy, and
    a contact solve cut short shows in the slip and the place error before it drops anything.
    """
    rows = []
    for setting in settings:
        robot = base.robot.model_copy(update=asdict(setting))
        scenario = base.model_copy(update={"robot": robot, "trials_per_object": trials_per_object})
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            trials = run_batch(scenario, out, workers=1, progress=False).trial_rows
            wall = time.perf_counter() - start
        simulated = sum(float(r["sim_time_s"] or 0.0) for r in trials)
        counts = Counter(r["outcome"] for r in trials)
        successes = [r for r in trials if r["outcome"] == "success"]

        def median(column: str) -> float:
            return statistics.median(float(r[column]) for r in successes) if successes else math.nan

        rows.append(TaskRow(**asdict(setting), trials=len(trials), successes=counts["success"],
                            outcomes=", ".join(f"{k} {v}" for k, v in sorted(counts.items())),
                            median_slip_m=median("slip_m"), median_place_error_m=median("place_error_m"),
                            real_time_factor=simulated / wall))
    return rows
