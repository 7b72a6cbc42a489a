"""One pick-and-place trial: the task manager's phases, the planner's paths, the controllers, physics.

:func:`run_trial` owns the loop; everything it needs is computed from the resolved scenario and
the trial's spec (its seed included) before the first step, so a trial gives the same result in
any process. The object is held by contact and friction alone: nothing in this module attaches,
constrains, teleports or sets the velocity of the object after it was put on the belt.

Outcomes (the first that applies):

- ``diverged``: the solver's divergence guard fired;
- ``error``: anything else went wrong at run time (the reason says what);
- ``missed``: the object's lowest point never rose ``task.lift_clear_m`` above the belt;
- ``dropped``: it did, but between that moment and the release no finger touched it for
  ``DROP_GAP_S`` or longer;
- ``misplaced``: held until the release, but at the end its frame is not inside the box's inner
  volume (grown by ``task.place_tolerance_m``, the contact margin);
- ``success``: lifted clear, held by the fingers until the release, resting in the box.
"""

from __future__ import annotations

import contextlib
import functools
import math
import time
from dataclasses import asdict, dataclass, fields

import numpy as np
import pybullet as p

from softsim.control.arm import ArmController
from softsim.control.pneumatic import PneumaticController
from softsim.errors import Location, SoftsimError
from softsim.physics.guard import Diverged
from softsim.source import file_stamps
from softsim.task.observer import TrialInfo, sample_steps
from softsim.task.planner import ArmPlan, hold, plan_for
from softsim.task.scenario import PYTHON_SCENARIO, check_fields, dump_scenario
from softsim.world.objects import ObjectSpec, collision_hull, object_pose, resolve_object
from softsim.world.scene import build_scene, stop_belt

PHASES = ("wait", "approach", "pressurise", "lift", "transfer", "release", "retreat")
OUTCOMES = ("success", "dropped", "missed", "misplaced", "diverged", "error")
CHECK_RATE_HZ = 60.0
"""Contacts, object height and inner torque are read at this rate of simulated time."""
DROP_GAP_S = 0.05
"""A held object with no finger contact for this long counts as dropped."""
BELT_STOP_SETTLE_S = 0.15
"""Pause after the scheduled belt stop before the descent (the object stops by friction)."""


@dataclass(frozen=True)
class TrialSpec:
    """Which trial to run: its index, which object entry, and its own seed."""

    trial: int
    object_index: int
    object_name: str
    seed: int


@dataclass(frozen=True)
class TrialDraw:
    """The randomised quantities of one trial, drawn from its seed."""

    lateral_offset_m: float
    along_offset_m: float
    yaw_offset_rad: float
    mass_kg: float
    friction: float
    belt_speed_m_s: float
    pressure_pa: tuple[float, ...]  # factor on the grasp pressure, per channel


@dataclass(frozen=True)
class TrialResult:
    """One row of trials.csv (NaN where a quantity does not apply)."""

    trial: int
    object: str
    seed: int
    outcome: str
    reason: str
    grasp_time_s: float
    lift_height_m: float
    slip_m: float
    place_error_m: float
    peak_contact_force_n: float
    peak_inner_torque_nm: float
    first_mode_ratio: float  # fingers' first bending mode as modelled / their chain's own (scaled < 1)
    sim_time_s: float
    wall_time_s: float
    lateral_offset_m: float
    yaw_offset_rad: float
    mass_kg: float
    friction: float
    belt_speed_m_s: float
    pressure_pa: float

    @classmethod
    def columns(cls) -> tuple[str, ...]:
        """CSV column names, in order."""
        return tuple(f.name for f in fields(cls))

    def row(self) -> dict[str, str]:
        """The result as CSV text fields (floats to 6 significant digits, NaN as empty)."""
        return {k: _text(v) for k, v in asdict(self).items()}

    def metrics(self) -> dict[str, float]:
        """The numeric fields, for observers."""
        return {k: float(v) for k, v in asdict(self).items() if isinstance(v, float)}


def _text(value) -> str:
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.6g}"
    return str(value)


def object_spec(entry) -> ObjectSpec:
    """The object an entry names (cached per process while its file is unchanged; meshes are
    also cached on disk)."""
    return _object_spec(entry, file_stamps([entry.object]))


@functools.lru_cache(maxsize=32)
def _object_spec(entry, stamps: tuple) -> ObjectSpec:
    return resolve_object(entry.object, mass_kg=entry.mass_kg, friction=entry.friction,
                          mesh_scale=entry.mesh_scale, rest_rpy_rad=entry.rest_rpy_rad)


def draw_trial(scenario, spec: ObjectSpec, channel_count: int, rng: np.random.Generator) -> TrialDraw:
    """Draw the trial's randomised quantities from ``rng`` in a fixed order."""
    r = scenario.randomisation

    def spread(half_width: float) -> float:
        return float(rng.uniform(-half_width, half_width))

    lateral = spread(r.lateral_m)
    along = spread(r.along_m)
    yaw = spread(r.yaw_rad)
    mass = spec.mass_kg * (1.0 + spread(r.mass_fraction))
    friction = spec.lateral_friction * (1.0 + spread(r.friction_fraction))
    speed = scenario.world.conveyor.belt_speed_m_s * (1.0 + spread(r.belt_speed_fraction))
    noise = [1.0 + spread(r.pressure_fraction) for _ in range(channel_count)]
    return TrialDraw(lateral, along, yaw, mass, friction, speed, tuple(noise))


def trial_info(scenario, spec: TrialSpec) -> TrialInfo:
    """What observers are told about a trial."""
    return TrialInfo(spec.trial, spec.object_name, spec.seed, scenario.name,
                     {"object": scenario.objects[spec.object_index].object,
                      "integrator": scenario.robot.integrator,
                      "scenario_yaml": dump_scenario(scenario)})


def run_trial(scenario, spec: TrialSpec, observers=(), plan: ArmPlan | None = None) -> TrialResult:
    """Run one trial and return its row; a pure function of (scenario, spec).

    ``plan`` is the object's arm plan when the caller has it already (``plan_for``'s answer: a
    batch plans in its own process and hands the plans to its workers).

    Before the loop: the object's randomised quantities are drawn from ``spec.seed``, the scene is
    built in a fresh pybullet client, the planner solves IK at the waypoints and samples every
    arm motion at the physics step, and the phase timeline is fixed (the object's arrival time
    comes from the schedule and the belt speed, never from its simulated pose).

    Each step, in this order:

    1. task manager: at a phase boundary, emit the phase event; at the scheduled arrival, stop
       the belt (the pick station's scheduled stop);
    2. planner: take this step's arm joint target (position and velocity) from the plan;
    3. controllers: the arm controller sets the joint motors; the pneumatic controller commands
       the channel pressures of the profile;
    4. physics: ``solver.step()`` (channel lag, soft-joint torques, one ``stepSimulation``,
       divergence guard), and the belt's bookkeeping;
    5. at ``CHECK_RATE_HZ``: read finger contacts, object height and inner torque for the
       outcome and the metrics; at each observer's period, ``on_sample``.

    After the last step the outcome is decided (module docstring) and ``on_end`` is called from
    a ``finally``, also on divergence, error or KeyboardInterrupt.
    """
    wall_start = time.perf_counter()
    check_fields(scenario)  # not the robot checks: a worker must not plan again
    if not 0 <= spec.object_index < len(scenario.objects):
        raise SoftsimError(f"trial {spec.trial} names object {spec.object_index}, and the scenario has "
                           f"{len(scenario.objects)} (0..{len(scenario.objects) - 1})", Location(PYTHON_SCENARIO),
                           "object_index")
    entry = scenario.objects[spec.object_index]
    rng = np.random.default_rng(spec.seed)
    dt = scenario.robot.dt_s
    record = _Record()
    scene = None
    started = []
    draw = None
    outcome, reason = "error", "not started"
    try:
        obj = object_spec(entry)
        pressure_nominal = entry.pressure_pa if entry.pressure_pa is not None else scenario.task.pressure_pa
        channel_count, max_pressure = _channel_limits(scenario)
        draw = draw_trial(scenario, obj, channel_count, rng)
        pressure = np.minimum(pressure_nominal * np.asarray(draw.pressure_pa), max_pressure)
        record.pressure_pa = float(np.mean(pressure))
        timeline_guess_s = 60.0
        scene = build_scene(scenario, draw.belt_speed_m_s, timeline_guess_s,
                            robot_visuals=any(getattr(o, "reads_visuals", True) for o in observers))
        plan = plan if plan is not None else plan_for(scenario, spec.object_index)
        timeline = _Timeline(scenario, plan, draw, dt)
        solver = scene.start(plan.start_rad, scenario.robot.solver_settings())
        record.first_mode_ratio = float(np.mean(solver.first_frequency_hz / solver.true_first_frequency_hz))
        belt = scenario.world.conveyor
        scene.add_object(obj, scenario.schedule.start_distance_m + draw.along_offset_m, draw.lateral_offset_m,
                         math.atan2(belt.direction_xy[1], belt.direction_xy[0]) + entry.yaw_rad + draw.yaw_offset_rad,
                         draw.mass_kg, draw.friction)
        view = scene.view()
        info = trial_info(scenario, spec) if observers else None
        for observer in observers:
            observer.on_start(info, view)
            started.append(observer)
        arm = ArmController(scene.client, scene.robot.body, scene.robot.arm_joints, scene.robot.effort_limits_n_m)
        pneumatic = PneumaticController(solver.channels, pressure, timeline.phase_step["pressurise"],
                                        round(scenario.task.pressure_ramp_s / dt), timeline.phase_step["release"])
        sample_every = [sample_steps(o.sample_period_s, dt) for o in started]
        check_every = max(1, round(1.0 / (CHECK_RATE_HZ * dt)))
        events = {step: name for name, step in timeline.phase_step.items()}
        checker = _Checker(scene, scenario, timeline, record)
        q_plan, qd_plan = timeline.q, timeline.qd
        for step in range(timeline.steps):
            time_s = step * dt
            if step in events:  # 1. task manager
                for observer in started:
                    observer.on_event(time_s, events[step], "")
            if step == timeline.stop_step:
                stop_belt(scene.conveyor)
            arm.command(q_plan[step], qd_plan[step])  # 2-3. planner and controllers
            pneumatic.update(step)
            solver.step()  # 4. physics
            if step < timeline.stop_step:
                scene.conveyor.step(dt)
            if step % check_every == 0:  # 5. checks and samples
                checker.check(step)
            for observer, every in zip(started, sample_every):
                if step % every == 0:
                    observer.on_sample(solver.time_s, view)
        record.sim_time_s = timeline.steps * dt
        outcome, reason = checker.outcome()
    except Diverged as error:
        outcome, reason = "diverged", error.detail
        record.sim_time_s = error.time_s
    except KeyboardInterrupt:
        outcome, reason = "error", "interrupted"
        raise
    except (SoftsimError, p.error, ValueError, RuntimeError, OSError) as error:
        outcome, reason = "error", f"{type(error).__name__}: {error}"
    finally:
        result = _result(spec, outcome, reason, record, draw, scenario, time.perf_counter() - wall_start)
        # every observer is told and closed, and the client closed after them, even when one of
        # them raises (its error is raised after the rest have run)
        with contextlib.ExitStack() as closing:
            if scene is not None:
                closing.callback(scene.close)
            for observer in reversed(started):
                closing.callback(observer.on_end, outcome, reason, result.metrics())
            for observer in reversed(started):
                closing.callback(observer.on_event, record.sim_time_s, "outcome", f"{outcome}: {reason}")
    return result


def _channel_limits(scenario):
    """Number of channels and their maximum pressures, from the compiled description."""
    from softsim.world.scene import compile_robot

    channels = compile_robot(scenario.robot).channels
    return len(channels), np.array([c.max_pressure_pa for c in channels])


class _Timeline:
    """The whole trial sampled at the physics step: arm targets and the phase start steps."""

    def __init__(self, scenario, plan, draw: TrialDraw, dt: float):
        task = scenario.task
        schedule = scenario.schedule
        speed = draw.belt_speed_m_s
        distance = schedule.station_distance_m - schedule.start_distance_m
        arrival_s = distance / speed if distance > 0 else 0.0
        self.stop_step = round(arrival_s / dt)
        settle = hold("wait", plan.start_rad, self.stop_step + round(BELT_STOP_SETTLE_S / dt))
        q_grasp = plan.descend.q_rad[-1]
        pressurise = hold("pressurise", q_grasp, round((task.pressure_ramp_s + task.grasp_settle_s) / dt))
        q_release = plan.lower.q_rad[-1]
        release = hold("release", q_release, round(task.release_s / dt))
        q_end = plan.retreat.q_rad[-1]
        settle_end = hold("retreat", q_end, round(task.end_settle_s / dt))
        pieces = [("wait", [settle]), ("approach", [plan.descend]), ("pressurise", [pressurise]),
                  ("lift", [plan.lift]), ("transfer", [plan.transfer, plan.lower]), ("release", [release]),
                  ("retreat", [plan.retreat, settle_end])]
        self.phase_step = {}
        q, qd = [], []
        count = 0
        for name, motions in pieces:
            self.phase_step[name] = count
            for motion in motions:
                q.append(motion.q_rad)
                qd.append(motion.qd_rad_s)
                count += motion.steps
        self.steps = count
        self.q = np.concatenate(q).tolist()
        self.qd = np.concatenate(qd).tolist()


@dataclass
class _Record:
    """What the checks gathered, for the outcome and the row."""

    lifted_step: int = -1
    max_lift_m: float = -math.inf
    last_contact_step: int = -1
    drop_step: int = -1
    peak_force_n: float = 0.0
    peak_torque_nm: float = 0.0
    slip_m: float = math.nan
    place_error_m: float = math.nan
    sim_time_s: float = 0.0
    grasp_time_s: float = math.nan
    pressure_pa: float = math.nan
    first_mode_ratio: float = math.nan
    held_offset: np.ndarray | None = None


class _Checker:
    """Reads contacts and the object's height at sampled instants and decides the outcome."""

    def __init__(self, scene, scenario, timeline: _Timeline, record: _Record):
        self.scene = scene
        self.scenario = scenario
        self.record = record
        self.dt = scenario.robot.dt_s
        self.client = scene.client
        self.object_id = scene.object_id
        self.hull = collision_hull(self.client, self.object_id)
        self.robot = scene.robot.body
        self.fingers = scene.robot.finger_links
        self.belt_z = scenario.world.conveyor.height_m
        self.lift_step = timeline.phase_step["lift"]
        self.pressurise_step = timeline.phase_step["pressurise"]
        self.release_step = timeline.phase_step["release"]
        self.gap_steps = round(DROP_GAP_S / self.dt)

    def check(self, step: int) -> None:
        """One sampled check at ``step`` (after that step's physics)."""
        record = self.record
        contacts = p.getContactPoints(bodyA=self.object_id, bodyB=self.robot, physicsClientId=self.client)
        force = 0.0
        touching = False
        for c in contacts:
            force += c[9]
            touching = touching or c[4] in self.fingers
        record.peak_force_n = max(record.peak_force_n, force)
        torque = self.scene.solver.elastic_torque()
        record.peak_torque_nm = max(record.peak_torque_nm, float(np.max(np.abs(torque))))
        if touching:
            record.last_contact_step = step
        if step < self.lift_step or step >= self.release_step:
            return
        position, orientation = p.getBasePositionAndOrientation(self.object_id, physicsClientId=self.client)
        height = self.hull.lowest_z(position, orientation) - self.belt_z
        record.max_lift_m = max(record.max_lift_m, height)
        if record.lifted_step < 0 and height >= self.scenario.task.lift_clear_m:
            record.lifted_step = step
            record.grasp_time_s = (step - self.pressurise_step) * self.dt
            record.held_offset = self._offset_in_palm()
        if record.lifted_step >= 0 and record.drop_step < 0 and step - record.last_contact_step >= self.gap_steps:
            record.drop_step = step
        carried = record.held_offset is not None and record.drop_step < 0  # a dropped object's offset is no creep
        if step + max(1, round(1.0 / (CHECK_RATE_HZ * self.dt))) >= self.release_step and carried:
            record.slip_m = float(np.linalg.norm(self._offset_in_palm() - record.held_offset))

    def _offset_in_palm(self) -> np.ndarray:
        """Object frame origin in the palm frame (m)."""
        position, _ = object_pose(self.client, self.object_id)
        inverse = p.invertTransform(*self.scene.robot.palm_pose())
        local, _ = p.multiplyTransforms(inverse[0], inverse[1], position, (0, 0, 0, 1))
        return np.array(local)

    def outcome(self) -> tuple[str, str]:
        """The outcome and its reason, from the record and the object's final pose."""
        record = self.record
        task = self.scenario.task
        box = self.scene.box
        position, _ = object_pose(self.client, self.object_id)
        place = task.place_xy_m if task.place_xy_m is not None else box.spec.position_m[:2]
        record.place_error_m = float(math.hypot(position[0] - place[0], position[1] - place[1]))
        if record.lifted_step < 0:
            return "missed", (f"never lifted clear of the belt (lowest point rose at most "
                              f"{max(record.max_lift_m, 0.0) * 1000:.1f} mm, needed {task.lift_clear_m * 1000:.0f} mm)")
        if record.drop_step >= 0:
            return "dropped", f"no finger contact from t={record.drop_step * self.dt - DROP_GAP_S:.2f} s, before the release"
        if not box.contains(position, margin_m=-task.place_tolerance_m):
            return "misplaced", (f"released, but rests at ({position[0]:.3f}, {position[1]:.3f}, {position[2]:.3f}) m, "
                                 f"outside the box")
        return "success", f"in the box, {record.place_error_m * 1000:.0f} mm from the place point"


def _result(spec: TrialSpec, outcome: str, reason: str, record: _Record, draw: TrialDraw | None,
            scenario, wall_time_s: float) -> TrialResult:
    nan = math.nan
    lift = record.max_lift_m if math.isfinite(record.max_lift_m) else nan
    return TrialResult(
        trial=spec.trial, object=spec.object_name, seed=spec.seed, outcome=outcome,
        reason=reason.replace("\n", " "), grasp_time_s=record.grasp_time_s, lift_height_m=lift,
        slip_m=record.slip_m, place_error_m=record.place_error_m, peak_contact_force_n=record.peak_force_n,
        peak_inner_torque_nm=record.peak_torque_nm, first_mode_ratio=record.first_mode_ratio,
        sim_time_s=record.sim_time_s, wall_time_s=wall_time_s,
        lateral_offset_m=draw.lateral_offset_m if draw else nan,
        yaw_offset_rad=draw.yaw_offset_rad if draw else nan,
        mass_kg=draw.mass_kg if draw else nan, friction=draw.friction if draw else nan,
        belt_speed_m_s=draw.belt_speed_m_s if draw else nan,
        pressure_pa=record.pressure_pa,
    )
