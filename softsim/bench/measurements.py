"""Measurements on the finger stand, each against its analytic reference.

Every function builds a fresh :class:`~softsim.bench.rig.FingerRig`, runs one experiment and
returns plain numbers (SI units), so the benches, the validation tests and users' own scripts
share one implementation.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np
import pybullet as p

from softsim.bench.rig import FingerModel, FingerRig
from softsim.errors import SoftsimError
from softsim.physics import references
from softsim.physics.solver import SolverSettings
from softsim.world.contact import PadContact


@dataclass(frozen=True)
class Deflection:
    """A finger at rest under a tip load or a pressure, and the reference shape's tip."""

    tip_position_m: tuple[float, float, float]
    tip_angle_rad: float
    length_m: float
    EI_Nm2: float
    alpha: float
    tip_force_n: float
    pressure_pa: float
    reference_tip_m: tuple[float, float]
    reference_tip_angle_rad: float
    tip_error_m: float
    shape_m: tuple[tuple[float, float], ...]  # root, joints, tip in the bending plane
    reference_shape_m: tuple[tuple[float, float], ...]
    settle_time_s: float | None  # None: still moving at max_time_s
    max_time_s: float
    wall_s: float
    integrator: str
    dt_s: float
    substeps: int
    segments: int

    def as_dict(self) -> dict:
        return asdict(self)


def deflection(model: FingerModel, settings: SolverSettings, tip_force_n: float = 0.0,
               pressure_pa: float = 0.0, max_time_s: float = 40.0) -> Deflection:
    """Load the finger by a tip force (N, +y) or bend it by pressure (Pa), and wait for rest
    (at most ``max_time_s`` of simulated time; ``settle_time_s`` None if it never came to rest).

    The reference is the elastica for a tip force and, for a pressure, the continuous finger
    bent through the calibrated tip angle with each segment's share of it as the channel's
    curvature profile gives it (a circular arc when uniform); the two are not combined.
    """
    length, ei = model.length_m, model.bending_stiffness_nm2
    alpha = tip_force_n * length**2 / ei
    with FingerRig(model, settings) as rig:
        most_pa = float(rig.solver.channels.max_pressure_pa[0])
        if pressure_pa > most_pa:  # the channel would clamp it: the arc compared would not be the one asked
            raise SoftsimError(f"{pressure_pa:g} Pa is above the channel's maximum of {most_pa:g} Pa",
                               field_path="--pressure")
        rig.set_tip_force(tip_force_n)
        rig.solver.channels.set_pressure([pressure_pa])
        start = time.perf_counter()
        settle = rig.settle(max_time_s)
        wall = time.perf_counter() - start
        tip = rig.tip_position_m()
        angle = rig.tip_angle_rad()
        shape = rig.centreline_m()
        if pressure_pa > 0:
            target = float(rig.solver.channels.tip_angles_rad()[0])
            table = rig.solver.table
            # the shares of the tip angle the compiler gave the segments' bend DOFs, root first
            profile = table.bend_share[[i for i, dof in enumerate(table.dofs) if dof == "bend"]]
            curve = references.bending_curve(length, target, profile)
            ref_angle = target
        else:
            curve = references.elastica_tip_load_physical(length, ei, tip_force_n)
            ref_angle = curve.tip_angle_rad
        ref_tip = (curve.tip_x_m, curve.tip_y_m)
    return Deflection(
        tip_position_m=tuple(float(x) for x in tip), tip_angle_rad=angle, length_m=length,
        EI_Nm2=ei, alpha=alpha, tip_force_n=tip_force_n, pressure_pa=pressure_pa,
        reference_tip_m=ref_tip, reference_tip_angle_rad=ref_angle,
        tip_error_m=float(math.hypot(tip[0] - ref_tip[0], tip[1] - ref_tip[1])),
        shape_m=tuple((float(x), float(y)) for x, y in shape),
        reference_shape_m=tuple((float(x), float(y)) for x, y in zip(curve.x_m, curve.y_m)),
        settle_time_s=settle, max_time_s=max_time_s, wall_s=wall, integrator=settings.integrator,
        dt_s=settings.dt_s, substeps=settings.substeps, segments=model.spec.segments,
    )


@dataclass(frozen=True)
class Vibration:
    """A small free bending vibration of the finger and the Euler-Bernoulli frequency."""

    frequency_hz: float  # damped, of the fitted first mode (fitted_first_mode)
    euler_bernoulli_hz: float
    predicted_hz: float  # the solver's linearised first mode with the inertia it uses
    damping_ratio: float  # of the fitted first mode
    time_s: np.ndarray
    tip_y_m: np.ndarray
    wall_s: float


def free_vibration(model: FingerModel, settings: SolverSettings, duration_s: float = 2.0,
                   tip_force_n: float | None = None) -> Vibration:
    """Release the finger from its small static deflection under a tip force; track the tip."""
    length, ei = model.length_m, model.bending_stiffness_nm2
    force = tip_force_n if tip_force_n is not None else 0.01 * ei / length**2
    with FingerRig(model, settings) as rig:
        rig.bend_statically(force)
        solver = rig.solver
        steps = max(1, round(duration_s / settings.dt_s))
        times, tip_y = np.empty(steps), np.empty(steps)
        start = time.perf_counter()
        for k in range(steps):
            solver.step()
            times[k] = solver.time_s
            tip_y[k] = rig.tip_position_m()[1]
        wall = time.perf_counter() - start
        predicted = float(solver.first_frequency_hz[0])
    frequency_hz, damping_ratio = fitted_first_mode(times, tip_y)
    return Vibration(
        frequency_hz=frequency_hz,
        euler_bernoulli_hz=references.cantilever_frequency_hz(ei, model.mass_per_length_kg_m, length),
        predicted_hz=predicted, damping_ratio=damping_ratio, time_s=times, tip_y_m=tip_y, wall_s=wall,
    )


def fitted_first_mode(time_s: np.ndarray, signal: np.ndarray) -> tuple[float, float]:
    """Damped frequency (Hz) and damping ratio of a free vibration: the least-squares fit of one
    damped mode, y = exp(-s t) (a cos w t + b sin w t) + c, to the record from half a period in
    (a, b, c solved linearly for each (w, s), so an offset of the rest position is c), started
    from the upward crossings' frequency. NaN, NaN when the signal does not oscillate (fewer than
    two crossings). The first half period is left out because a damped finger's higher modes,
    which a release from a static shape also starts, die out within it (their damping ratios
    grow with their frequency): fitted with them, ratio 0.1 read 0.1000 where the chain's first
    mode has 0.0998.

    Crossings alone, counted about the signal's mean, read a damped vibration's frequency 1 %
    low (ratio 0.1: the mean sits toward the side it starts on, which moves the late crossings),
    and an undamped one's by up to 0.07 % with the length of the record; the fit has neither
    bias. A slightly growing amplitude (round-off, or energy drift) reads as zero damping; the
    guard, not this estimate, is what catches real growth.
    """
    from scipy.optimize import least_squares

    t = np.asarray(time_s, float) - time_s[0]
    y = np.asarray(signal, float)
    guess_hz = _frequency_from_crossings(t, y)
    if not math.isfinite(guess_hz):
        return math.nan, math.nan
    later = t >= 0.5 / guess_hz
    t, y = t[later], y[later]
    scale = max(float(np.ptp(y)), np.finfo(float).tiny)

    def basis(w_rad_s: float, s_per_s: float) -> np.ndarray:
        decay = np.exp(-s_per_s * t)
        return np.column_stack([decay * np.cos(w_rad_s * t), decay * np.sin(w_rad_s * t), np.ones_like(t)])

    def residual(parameters: np.ndarray) -> np.ndarray:
        columns = basis(*parameters)
        return (columns @ np.linalg.lstsq(columns, y, rcond=None)[0] - y) / scale

    w0 = 2 * math.pi * guess_hz
    w, s = least_squares(residual, [w0, 0.0], x_scale=[w0, w0], xtol=1e-14, ftol=1e-14, gtol=1e-14).x
    damping_ratio = max(s, 0.0) / math.hypot(s, w)
    return abs(w) / (2 * math.pi), damping_ratio


def _frequency_from_crossings(time_s: np.ndarray, signal: np.ndarray) -> float:
    """Mean frequency (Hz) from the upward zero crossings of a signal about its mean (the fit's
    first guess)."""
    x = signal - np.mean(signal)
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    if len(up) < 2:
        return math.nan
    crossing = time_s[up] - x[up] * (time_s[up + 1] - time_s[up]) / (x[up + 1] - x[up])
    return (len(crossing) - 1) / (crossing[-1] - crossing[0])


@dataclass(frozen=True)
class Wrap:
    """A pressurised finger settled around a fixed frictionless cylinder."""

    net_force_n: tuple[float, float, float]  # the cylinder's push on the finger, summed
    force_magnitude_n: float
    max_penetration_m: float
    joint_jitter_rad: float  # largest standard deviation of a joint over the last second
    contact_count: int
    wall_s: float


def wrap_cylinder(model: FingerModel, settings: SolverSettings, radius_m: float = 0.01,
                  centre_x_m: float = 0.03, pressure_pa: float = 60e3, duration_s: float = 6.0,
                  link_damping_per_s: float = 0.0) -> Wrap:
    """Pressurise the finger against a fixed cylinder (axis along z, frictionless) and wait.

    The cylinder touches the finger's inner face at ``centre_x_m`` when straight. Forces
    (pybullet's contact points plus, for ``implicit``, the solver's own penalty rows; the only
    other body the finger touches is the cylinder) and penetration are averaged over the last
    second.
    ``link_damping_per_s`` adds pybullet's own link damping (mass-proportional, explicitly
    stable, no effect on statics): how the explicit-spring reference comes to rest.
    """
    with FingerRig(model, settings) as rig:
        client = rig.client
        shape = p.createCollisionShape(p.GEOM_CYLINDER, radius=radius_m, height=0.05,
                                       physicsClientId=client)
        inner_face_m = model.spec.thickness_m / 2
        cylinder = p.createMultiBody(0.0, shape, basePosition=[centre_x_m, inner_face_m + radius_m, 0.0],
                                     physicsClientId=client)
        p.changeDynamics(cylinder, -1, lateralFriction=0.0, physicsClientId=client)
        for j in rig.solver.table.joint_index:
            p.changeDynamics(rig.body, int(j), linearDamping=link_damping_per_s,
                             angularDamping=link_damping_per_s, physicsClientId=client)
        rig.solver.channels.command([pressure_pa])
        start = time.perf_counter()
        rig.run(duration_s - 1.0)
        forces, depths, angles = [], [], []
        for _ in range(max(1, round(1.0 / settings.dt_s))):
            rig.solver.step()
            contacts = p.getContactPoints(rig.body, cylinder, physicsClientId=client)
            penalty = sum((n * f for n, f in rig.solver.penalty_forces_n), np.zeros(3))
            forces.append(sum((np.array(c[7]) * c[9] for c in contacts), penalty))
            depths.append(max((-c[8] for c in contacts), default=0.0))
            angles.append(rig.solver.q.copy())
        wall = time.perf_counter() - start
    mean = np.mean(forces, axis=0)
    return Wrap(tuple(float(x) for x in mean), float(np.linalg.norm(mean)), float(np.max(depths)),
                float(np.max(np.std(angles, axis=0))), len(contacts), wall)


@dataclass(frozen=True)
class Pinch:
    """A box held by the gripper against gravity."""

    slip_m: float  # how far the box moved (any direction) while held
    max_friction_ratio: float  # friction force / (mu x normal force), worst contact and step
    mean_normal_force_n: float  # total over contacts
    contact_count: int


def pinch_box(model: FingerModel, settings: SolverSettings, box_mass_kg: float = 0.05,
              box_size_m: float = 0.03, friction: float = 0.5, pressure_pa: float = 30e3,
              grip_time_s: float = 3.0, hold_time_s: float = 10.0) -> Pinch:
    """The gripper (fixed palm, fingers down) closes on a box, then holds it for ``hold_time_s``.

    The box starts held in place (mass 0) while the fingers close, then gets its mass; slip is
    its displacement during the hold. ``friction`` is the coefficient of both the box and the fingers'
    contact (pybullet multiplies the two bodies' coefficients, so the finger links get 1), with
    the task's pad contact (friction anchors).
    """
    with FingerRig(model, settings, gravity_m_s2=9.81) as rig:
        client = rig.client
        half = box_size_m / 2
        shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=[half] * 3, physicsClientId=client)
        tip_z = -model.length_m
        box = p.createMultiBody(0.0, shape, basePosition=[0.0, 0.0, tip_z + half + 0.005],
                                physicsClientId=client)
        p.changeDynamics(box, -1, lateralFriction=friction, physicsClientId=client)
        PadContact(friction=1.0).apply(client, rig.body, (int(j) for j in rig.solver.table.joint_index))
        rig.solver.channels.command([pressure_pa] * len(rig.solver.channels.names))
        rig.run(grip_time_s)
        inertia = [box_mass_kg * box_size_m**2 / 6] * 3
        p.changeDynamics(box, -1, mass=box_mass_kg, localInertiaDiagonal=inertia,
                         physicsClientId=client)
        start = np.array(p.getBasePositionAndOrientation(box, physicsClientId=client)[0])
        worst, normals = 0.0, []
        for _ in range(round(hold_time_s / settings.dt_s)):
            rig.solver.step()
            contacts = p.getContactPoints(rig.body, box, physicsClientId=client)
            normals.append(sum(c[9] for c in contacts))
            for c in contacts:
                if c[9] > 1e-9:
                    worst = max(worst, math.hypot(c[10], c[12]) / (friction * c[9]))
        end = np.array(p.getBasePositionAndOrientation(box, physicsClientId=client)[0])
    return Pinch(float(np.linalg.norm(end - start)), worst, float(np.mean(normals)), len(contacts))
