"""Speed benches: how fast a trial runs, where its step time goes, and how the cost scales.

Everything is measured in one process, one case after the other, on the same scene, so the
ratios between cases carry the answer and the machine's noise mostly cancels:

- :func:`trial_speed`: one full trial with a :class:`PhaseClock` observer, real-time factor
  (simulated s per wall s) per task phase, logging off or on;
- :func:`split_trial_time`: the same trial with the pybullet calls on the hot path timed
  (:func:`timed_pybullet_calls`), so the share of pybullet's own step in a real trial is known;
- :func:`scene_step_rates` and :func:`gripper_step_rates`: bare ``stepSimulation`` of a built
  model against ``SoftJointSolver.step`` (and the scene's loop), from the same saved state;
- scaling: :func:`trial_cost` against segments (:func:`with_segments`) and fingers
  (:func:`with_fingers`), :func:`scene_cost` against objects on the belt, and
  :func:`batch_wall_s` and :func:`worker_rows` against worker processes; :func:`loglog_slope` fits the exponent.

Speed is never asserted against a wall-clock threshold in tests: the machine is shared.
"""

from __future__ import annotations

import contextlib
import math
import tempfile
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pybullet as p
from ruamel.yaml import YAML

from softsim.bench.rig import FingerModel, FingerOverrides, FingerRig, finger_model, gripper_model
from softsim.control.arm import ArmController
from softsim.description.compiler import is_yaml_description
from softsim.description.model import load_description
from softsim.errors import SoftsimError
from softsim.physics.solver import SolverSettings
from softsim.task.batch import expand_trials, run_batch
from softsim.task.planner import plan_for
from softsim.task.trial import PHASES, TrialResult, TrialSpec, object_spec, run_trial
from softsim.world.scene import build_scene

HOT_PYBULLET_CALLS = (
    "stepSimulation", "getJointStates", "setJointMotorControlArray", "getContactPoints",
    "getLinkState", "getLinkStates", "getAABB", "getBasePositionAndOrientation",
    "getBaseVelocity", "resetBaseVelocity",
)
"""pybullet functions the trial loop calls every step or every check, timed by the split."""

OBJECT_SPACING_M = 0.15
"""Distance along the belt between the objects of :func:`scene_cost`."""
FIRST_OBJECT_M = 0.1
"""Where along the belt the first of them stands."""


@dataclass(frozen=True)
class PhaseTime:
    """Simulated and wall time spent in one task phase of a trial."""

    phase: str
    sim_s: float
    wall_s: float

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall second."""
        return self.sim_s / self.wall_s if self.wall_s > 0 else math.nan


class PhaseClock:
    """A trial observer that splits the trial loop's wall time by task phase.

    A phase runs from its ``on_event`` to the next phase's (or the outcome's); wall time of
    the build before the loop is not in any phase (it is in ``TrialResult.wall_time_s``).
    """

    sample_period_s = 1e6  # on_sample only at the first step: the clock costs nothing per step
    reads_visuals = False

    def __init__(self) -> None:
        self.phases: list[PhaseTime] = []
        self._open: tuple[str, float, float] | None = None

    def on_start(self, info, scene) -> None:
        self.phases.clear()

    def on_sample(self, time_s: float, scene) -> None:
        pass

    def on_event(self, time_s: float, name: str, detail: str) -> None:
        now = time.perf_counter()
        if self._open is not None:
            phase, sim_start, wall_start = self._open
            self.phases.append(PhaseTime(phase, time_s - sim_start, now - wall_start))
        self._open = (name, time_s, now) if name in PHASES else None

    def on_end(self, outcome: str, reason: str, metrics: dict[str, float]) -> None:
        self._open = None

    def loop_time(self) -> PhaseTime:
        """The whole trial loop (every phase together)."""
        return PhaseTime("loop", sum(x.sim_s for x in self.phases), sum(x.wall_s for x in self.phases))


@dataclass
class CallTime:
    """Number of calls of one pybullet function and the wall time spent in them (s)."""

    calls: int = 0
    wall_s: float = 0.0


@contextlib.contextmanager
def timed_pybullet_calls(names: Sequence[str] = HOT_PYBULLET_CALLS) -> Iterator[dict[str, CallTime]]:
    """Time every call of the named pybullet functions made inside the block (any caller).

    The module attributes are swapped for timing wrappers and restored on exit; each call
    costs about 0.2 us more while timed (two ``perf_counter`` calls), against 100-400 us for
    a step of the full scene.
    """
    originals = {name: getattr(p, name) for name in names}
    totals = {name: CallTime() for name in names}

    def timed(function, total: CallTime):
        clock = time.perf_counter

        def wrapper(*args, **kwargs):
            start = clock()
            try:
                return function(*args, **kwargs)
            finally:
                total.wall_s += clock() - start
                total.calls += 1

        return wrapper

    for name, function in originals.items():
        setattr(p, name, timed(function, totals[name]))
    try:
        yield totals
    finally:
        for name, function in originals.items():
            setattr(p, name, function)


@dataclass(frozen=True)
class TrialSpeed:
    """One trial's result, its per-phase times and, when split, its pybullet call times."""

    result: TrialResult
    phases: tuple[PhaseTime, ...]
    loop: PhaseTime
    calls: dict[str, CallTime] = field(default_factory=dict)


def first_trial(scenario) -> TrialSpec:
    """The batch's first trial (first object, its first seed): the one the benches time."""
    return expand_trials(scenario, 1)[0]


def trial_speed(scenario, spec: TrialSpec, log_path: Path | None = None) -> TrialSpeed:
    """Run one trial timed per phase; with ``log_path``, an MCAP logger at the scenario's rate."""
    clock = PhaseClock()
    observers = [clock]
    if log_path is not None:
        from softsim.log.mcap_log import McapTrialLogger

        observers.append(McapTrialLogger(log_path, 1.0 / scenario.logging.sample_rate_hz))
    result = run_trial(scenario, spec, observers)
    return TrialSpeed(result, tuple(clock.phases), clock.loop_time())


def split_trial_time(scenario, spec: TrialSpec) -> TrialSpeed:
    """Run one trial (logging off) with the hot pybullet calls timed."""
    clock = PhaseClock()
    with timed_pybullet_calls() as calls:
        result = run_trial(scenario, spec, [clock])
    return TrialSpeed(result, tuple(clock.phases), clock.loop_time(), dict(calls))


@dataclass(frozen=True)
class StepRates:
    """Steps per wall second of one model: bare pybullet, with the solver, with a scene loop."""

    model: str
    bare_steps_per_s: float
    solver_steps_per_s: float
    loop_steps_per_s: float  # solver plus the scene's per-step bookkeeping (nan where none)
    steps: int

    @property
    def solver_share(self) -> float:
        """Fraction of a solver step's time that is not pybullet's own step."""
        return 1.0 - self.solver_steps_per_s / self.bare_steps_per_s


def _steps_per_s(step, steps: int) -> float:
    start = time.perf_counter()
    for _ in range(steps):
        step()
    return steps / (time.perf_counter() - start)


def _best_steps_per_s(client: int, state: int, solver, step, steps: int, repeats: int) -> float:
    """The best of ``repeats`` timings of ``steps`` calls of ``step``, each from ``state``
    (the best, not the mean: on a shared machine noise only ever slows a run down)."""
    best = 0.0
    for _ in range(repeats):
        p.restoreState(state, physicsClientId=client)
        solver.sync()
        best = max(best, _steps_per_s(step, steps))
    return best


def _bare_step(client: int):
    step = p.stepSimulation

    def bare() -> None:
        step(physicsClientId=client)

    return bare


def _rates_from_state(name: str, client: int, solver, steps: int, loop_step=None, repeats: int = 3) -> StepRates:
    """Bare stepping, the solver's step and ``loop_step``, each from the same saved state,
    interleaved ``repeats`` times (best of each kept)."""
    state = p.saveState(physicsClientId=client)
    cases = [_bare_step(client), solver.step] + ([loop_step] if loop_step is not None else [])
    best = [0.0] * len(cases)
    try:
        for _ in range(repeats):
            for k, step in enumerate(cases):
                best[k] = max(best[k], _best_steps_per_s(client, state, solver, step, steps, 1))
    finally:
        p.restoreState(state, physicsClientId=client)
        p.removeState(state, physicsClientId=client)
    loop = best[2] if loop_step is not None else math.nan
    return StepRates(name, best[0], best[1], loop, steps)


class _SceneLoop:
    """A built trial scene (arm held at its start pose, objects on the running belt).

    ``episode_s`` is all the simulated time it will run, repeats from a saved state included
    (the belt's bookkeeping counts travel across them).
    """

    def __init__(self, scenario, objects: int, episode_s: float):
        self.dt_s = scenario.robot.dt_s
        belt = scenario.world.conveyor
        self.scene = build_scene(scenario, belt.belt_speed_m_s, episode_s + 1.0)
        try:
            plan = plan_for(scenario, 0)
            self.solver = self.scene.start(plan.start_rad, scenario.robot.solver_settings())
            yaw = math.atan2(belt.direction_xy[1], belt.direction_xy[0])
            for k in range(objects):
                entry = scenario.objects[k % len(scenario.objects)]
                spec = object_spec(entry)
                self.scene.add_object(spec, FIRST_OBJECT_M + OBJECT_SPACING_M * k, 0.0, yaw, spec.mass_kg,
                                      spec.lateral_friction)
            robot = self.scene.robot
            self.arm = ArmController(self.scene.client, robot.body, robot.arm_joints, robot.effort_limits_n_m)
            self.hold_rad = [float(x) for x in plan.start_rad]
            self.zero_rad_s = [0.0] * len(self.hold_rad)
            self.arm.command(self.hold_rad, self.zero_rad_s)
        except BaseException:
            self.scene.close()
            raise

    def step(self) -> None:
        """What the trial loop does every step, less the task checks."""
        self.arm.command(self.hold_rad, self.zero_rad_s)
        self.solver.step()
        self.scene.conveyor.step(self.dt_s)

    def close(self) -> None:
        self.scene.close()


def scene_step_rates(scenario, steps: int = 960) -> StepRates:
    """The full trial scene with one object: bare ``stepSimulation`` against the solver's step
    and the scene loop (arm command, solver, belt), from the same state."""
    loop = _SceneLoop(scenario, 1, 3 * 3 * steps * scenario.robot.dt_s)
    try:
        return _rates_from_state("scene", loop.scene.client, loop.solver, steps, loop.step)
    finally:
        loop.close()


def gripper_step_rates(description_path: str | Path, settings: SolverSettings, steps: int = 2400) -> StepRates:
    """The gripper alone on a fixed palm, gravity on: bare step against the solver's step."""
    with FingerRig(gripper_model(description_path), settings, gravity_m_s2=9.81) as rig:
        return _rates_from_state("gripper", rig.client, rig.solver, steps)


def scene_cost(scenario, objects: int, duration_s: float, repeats: int = 2) -> float:
    """Wall seconds per simulated second of the scene loop with ``objects`` on the belt (best
    of ``repeats`` runs from the same state)."""
    loop = _SceneLoop(scenario, objects, repeats * duration_s)
    client = loop.scene.client
    state = p.saveState(physicsClientId=client)
    try:
        steps = max(1, round(duration_s / loop.dt_s))
        return 1.0 / (_best_steps_per_s(client, state, loop.solver, loop.step, steps, repeats) * loop.dt_s)
    finally:
        loop.close()


def trial_cost(scenario, spec: TrialSpec) -> tuple[float, TrialResult]:
    """Wall seconds per simulated second of one trial's loop (build excluded; NaN if the trial
    never reached its loop), and its result."""
    speed = trial_speed(scenario, spec)
    cost = speed.loop.wall_s / speed.loop.sim_s if speed.loop.sim_s > 0 else math.nan
    return cost, speed.result


def with_segments(scenario, segments: int):
    """The scenario with every finger cut into ``segments`` segments."""
    robot = scenario.robot
    overrides = robot.overrides.model_copy(update={"segments": segments})
    return scenario.model_copy(update={"robot": robot.model_copy(update={"overrides": overrides})})


def _check_scaling(scenario, config: SpeedBenchConfig, folder: Path) -> None:
    """Refuse finger and object counts the scene cannot hold before any timing starts (they
    would otherwise fail minutes in): each finger variant must load as a description, and the
    objects must fit on the belt at their spacing; the description must be YAML, which the
    variants edit."""
    if not is_yaml_description(scenario.robot.description):
        raise SoftsimError("the speed bench varies segments and fingers by editing the description: give a "
                           f"scenario whose description is YAML (this one names "
                           f"{Path(scenario.robot.description).name})", field_path="SCENARIO.yaml")
    for fingers in config.fingers:
        try:
            load_description(description_variant(scenario.robot.description, folder, fingers))
        except SoftsimError as error:
            raise SoftsimError(f"{fingers} fingers: {error.message}", field_path="--fingers") from None
    belt_m = scenario.world.conveyor.length_m
    most = int((belt_m - FIRST_OBJECT_M) // OBJECT_SPACING_M) + 1
    if max(config.objects, default=0) > most:
        raise SoftsimError(f"at most {most} objects fit on the {belt_m} m belt "
                           f"({OBJECT_SPACING_M} m apart)", field_path="--objects")


def description_variant(description_path: str | Path, folder: Path, fingers: int) -> Path:
    """A copy of a description written into ``folder`` with ``fingers`` fingers.

    The per-finger channel list is dropped and only the first channel kept, shared by every
    finger (its calibration file made absolute). The description must place its fingers with a
    layout (``count``).
    """
    source = Path(description_path)
    yaml = YAML(typ="safe", pure=True)
    document = yaml.load(source.read_text(encoding="utf-8"))
    layout = document.get("gripper", {}).get("fingers")
    if not isinstance(layout, dict) or "count" not in layout:
        raise SoftsimError("scaling needs a description whose fingers are a layout with a count",
                           field_path="gripper.fingers")
    layout["count"] = fingers
    layout.pop("channels", None)
    layout.pop("angles_rad", None)
    channel = dict(document["actuation"]["channels"][0])
    calibration = channel.get("calibration")
    if isinstance(calibration, dict) and "file" in calibration:
        channel["calibration"] = {**calibration, "file": str((source.parent / calibration["file"]).resolve())}
    document["actuation"]["channels"] = [channel]
    path = Path(folder) / f"{source.stem}_{fingers}_fingers.yaml"
    with open(path, "w", encoding="utf-8") as stream:
        yaml.dump(document, stream)
    return path


def with_fingers(scenario, fingers: int, folder: Path):
    """The scenario with ``fingers`` evenly spaced fingers on one shared channel (a description
    variant written into ``folder``)."""
    path = description_variant(scenario.robot.description, folder, fingers=fingers)
    return scenario.model_copy(update={"robot": scenario.robot.model_copy(update={"description": str(path)})})


def stand_cost(model: FingerModel, settings: SolverSettings, duration_s: float, repeats: int = 3) -> float:
    """Wall seconds per simulated second of the solver step of a finger stand (gravity on),
    best of ``repeats`` runs from the same state."""
    with FingerRig(model, settings, gravity_m_s2=9.81) as rig:
        steps = max(1, round(duration_s / settings.dt_s))
        state = p.saveState(physicsClientId=rig.client)
        rate = _best_steps_per_s(rig.client, state, rig.solver, rig.solver.step, steps, repeats)
        return 1.0 / (rate * settings.dt_s)


def batch_wall_s(scenario, workers: int, trials_per_object: int) -> tuple[float, int, float]:
    """Wall seconds of a batch (logging off) with ``workers`` processes, its size, and the mean
    wall seconds of its trials themselves (their ``wall_time_s``).

    Process start-up (spawn, imports, compiling the robot) is included: a user pays it too.
    The trials' own time tells the machine's share of a shortfall from the batch's: on a host
    whose cores slow each other down, every trial of a two-worker batch takes longer.
    """
    with tempfile.TemporaryDirectory(prefix="softsim-speed-") as folder:
        start = time.perf_counter()
        summary = run_batch(scenario, folder, workers=workers, progress=False, trials=trials_per_object)
        wall = time.perf_counter() - start
    trial_walls = [float(row["wall_time_s"]) for row in summary.trial_rows]
    return wall, summary.trials_run, float(np.mean(trial_walls))


def worker_rows(fastest: dict[tuple[int, int], tuple[float, int, float]]) -> list[dict]:
    """Throughput rows from the fastest (wall s, trials, mean trial wall s) of each (workers,
    trials per object).

    ``workers``: trials per wall second of the largest batch, start-up included, its note also
    the trials' own mean wall time against one worker's. ``workers_steady``
    (with two batch sizes): the extra trials of the larger batch over the extra wall time, so the
    fixed start-up (spawning workers, their imports and first scene) cancels: the rate a long
    batch (a sweep of thousands of trials) runs at. Ratios are against the first worker count.
    """
    counts = sorted({w for w, _ in fastest})
    sizes = sorted({k for _, k in fastest})
    rows = []
    total = {w: fastest[w, sizes[-1]][1] / fastest[w, sizes[-1]][0] for w in counts}
    first_trial_s = fastest[counts[0], sizes[-1]][2]
    for w in counts:
        wall, trials, trial_s = fastest[w, sizes[-1]]
        rows.append(_row("workers", f"{w}", w, None, wall, ratio=total[w] / total[counts[0]],
                         note=f"{trials} trials, {total[w]:.3f} trials/s, start-up included; a trial took "
                              f"{trial_s:.3f} s ({trial_s / first_trial_s:.2f}x with {counts[0]} worker)"))
    if len(sizes) > 1:
        steady = {}
        for w in counts:
            (small_wall, small, _), (large_wall, large, _) = fastest[w, sizes[0]], fastest[w, sizes[-1]]
            steady[w] = (large - small) / (large_wall - small_wall)
        for w in counts:
            rows.append(_row("workers_steady", f"{w}", w, None, None, ratio=steady[w] / steady[counts[0]],
                             note=f"{steady[w]:.3f} trials/s between batches of {fastest[w, sizes[0]][1]} and "
                                  f"{fastest[w, sizes[-1]][1]} trials (start-up cancelled)"))
    return rows


def loglog_slope(x: Sequence[float], y: Sequence[float]) -> float:
    """Least-squares slope of log y against log x (the exponent of a power law)."""
    if len(x) < 2:
        return math.nan
    return float(np.polyfit(np.log(np.asarray(x, float)), np.log(np.asarray(y, float)), 1)[0])


@dataclass(frozen=True)
class SpeedBenchConfig:
    """What ``softsim bench speed`` measures; the defaults are the issue's ranges."""

    segments: tuple[int, ...] = (2, 5, 10, 20, 30, 40, 50)
    fingers: tuple[int, ...] = (2, 3, 4, 5, 6)
    objects: tuple[int, ...] = (0, 1, 2, 3, 5)
    workers: tuple[int, ...] = (1, 2)
    worker_trials_per_object: int = 8
    worker_repeats: int = 2
    trial_repeats: int = 3  # the default trial, logging off and on, interleaved
    step_count: int = 960
    scene_duration_s: float = 2.0
    stand_duration_s: float = 10.0
    slope_range: tuple[int, int] = (5, 50)


def _row(section: str, case: str, x=None, sim_s=None, wall_s=None, steps_per_s=None, ratio=None,
         note: str = "") -> dict:
    """One row of speed.csv: every row has every column (None where it does not apply)."""
    rtf = sim_s / wall_s if sim_s is not None and wall_s else None
    cost = wall_s / sim_s if sim_s and wall_s is not None else None
    return {"section": section, "case": case, "x": x, "sim_s": sim_s, "wall_s": wall_s,
            "real_time_factor": rtf, "wall_s_per_sim_s": cost, "steps_per_s": steps_per_s,
            "ratio": ratio, "note": note}


def speed_rows(scenario, config: SpeedBenchConfig = SpeedBenchConfig(), log_folder: Path | None = None) -> list[dict]:
    """Run every speed bench on ``scenario`` and return the rows of speed.csv.

    Sections: ``trial`` (per phase and whole loop, logging off and on; ``x`` is 1 with
    logging), ``split`` (pybullet calls inside the trial; ``ratio`` is the share of the loop's
    wall time), ``step`` (bare, solver, loop steps/s of the scene and of the gripper alone;
    ``ratio`` is the rate against bare), ``segments``, ``fingers``, ``objects`` (cost per
    simulated second, ``ratio`` against the first case), ``workers`` and ``workers_steady``
    (throughput against one worker, see :func:`worker_rows`) and ``slope``.
    """
    spec = first_trial(scenario)
    rows = []
    with tempfile.TemporaryDirectory(prefix="softsim-speed-") as scratch:
        _check_scaling(scenario, config, Path(scratch))
        folder = Path(log_folder or scratch)
        fastest = {}
        for _ in range(config.trial_repeats):  # interleaved, fastest loop of each: noise only slows
            for logged in (False, True):
                speed = trial_speed(scenario, spec, folder / "speed_trial.mcap" if logged else None)
                if logged not in fastest or speed.loop.wall_s < fastest[logged].loop.wall_s:
                    fastest[logged] = speed
        for logged, speed in fastest.items():
            note = f"{speed.result.object} seed {speed.result.seed}: {speed.result.outcome}"
            for phase in speed.phases + (speed.loop,):
                rows.append(_row("trial", phase.phase, int(logged), phase.sim_s, phase.wall_s, note=note))
            rows.append(_row("trial", "with_build", int(logged), speed.result.sim_time_s,
                             speed.result.wall_time_s, note="build, plan and loop"))
        split = split_trial_time(scenario, spec)
        for name, total in split.calls.items():
            if total.calls:
                rows.append(_row("split", name, total.calls, split.loop.sim_s, total.wall_s,
                                 ratio=total.wall_s / split.loop.wall_s,
                                 note=f"{1e6 * total.wall_s / total.calls:.1f} us per call"))
        rest = split.loop.wall_s - sum(t.wall_s for t in split.calls.values())
        rows.append(_row("split", "python", None, split.loop.sim_s, rest, ratio=rest / split.loop.wall_s,
                         note="solver, task layer, numpy: everything but the timed pybullet calls"))
        settings = scenario.robot.solver_settings()
        for rates in (scene_step_rates(scenario, config.step_count),
                      gripper_step_rates(scenario.robot.description, settings, 2 * config.step_count)):
            for case, rate in (("bare", rates.bare_steps_per_s), ("solver", rates.solver_steps_per_s),
                               ("loop", rates.loop_steps_per_s)):
                if not math.isnan(rate):
                    rows.append(_row("step", f"{rates.model}_{case}", rates.steps, steps_per_s=rate,
                                     ratio=rate / rates.bare_steps_per_s))
        trial_rate = split.loop.sim_s / split.loop.wall_s / scenario.robot.dt_s
        rows.append(_row("step", "trial_loop", None, split.loop.sim_s, split.loop.wall_s, trial_rate,
                         ratio=trial_rate / next(r["steps_per_s"] for r in rows if r["case"] == "scene_bare"),
                         note="the whole trial loop, contact phases included"))
        segment_costs = []
        for n in config.segments:
            cost, result = trial_cost(with_segments(scenario, n), spec)
            segment_costs.append((n, cost))
            rows.append(_row("segments", f"{n}", n, 1.0, cost, ratio=cost / segment_costs[0][1],
                             note=result.outcome if math.isfinite(cost) else f"{result.outcome}: {result.reason}"))
        finger_costs = []
        for n in config.segments:
            model = finger_model(scenario.robot.description, 0, FingerOverrides(segments=n))
            cost = stand_cost(model, settings, config.stand_duration_s)
            finger_costs.append((n, cost))
            rows.append(_row("finger_segments", f"{n}", n, 1.0, cost, ratio=cost / finger_costs[0][1],
                             note="one finger on the stand, solver step"))
        low, high = config.slope_range
        for case, costs in (("segments", segment_costs), ("finger_segments", finger_costs)):
            fitted = [(n, c) for n, c in costs if low <= n <= high and math.isfinite(c)]
            span = f"{fitted[0][0]}..{fitted[-1][0]}" if fitted else "none"
            rows.append(_row("slope", case, None, ratio=loglog_slope(*zip(*fitted)) if len(fitted) > 1 else math.nan,
                             note=f"log-log slope of cost against segments over {span}"))
        finger_costs = []
        for n in config.fingers:
            cost, result = trial_cost(with_fingers(scenario, n, Path(scratch)), spec)
            finger_costs.append(cost)
            rows.append(_row("fingers", f"{n}", n, 1.0, cost, ratio=cost / finger_costs[0], note=result.outcome))
        if len(config.fingers) > 1:
            rows.append(_row("slope", "fingers", None, ratio=loglog_slope(config.fingers, finger_costs),
                             note="log-log slope of cost against fingers"))
        object_costs = []
        for n in config.objects:
            cost = scene_cost(scenario, n, config.scene_duration_s)
            object_costs.append(cost)
            rows.append(_row("objects", f"{n}", n, 1.0, cost, ratio=cost / object_costs[0],
                             note="scene loop, objects riding the belt"))
        sizes = (config.worker_trials_per_object, 2 * config.worker_trials_per_object)
        fastest = {(w, k): (math.inf, 0, math.nan) for w in config.workers for k in sizes}
        for _ in range(config.worker_repeats):  # interleaved, fastest of each: noise only slows a run
            for w in config.workers:
                for k in sizes:
                    fastest[w, k] = min(fastest[w, k], batch_wall_s(scenario, w, k))
        rows += worker_rows(fastest)
    return rows
