"""The soft-joint solver: elastic joint forces and their integration, in step with pybullet.

Each soft DOF is a Hooke spring with a damper about its (pressure-dependent) rest position:
``tau = -k (q - q_rest(P)) - c qdot``. pybullet cannot integrate such stiff springs on light
silicone segments at a practical step (``../shared/DESIGN.md`` section 1), so the solver decides
how they are integrated. Integrators (``SolverSettings.integrator``):

- ``scaled`` (default): explicit spring torques handed to pybullet, with each finger's segment
  rotational inertia inflated just enough that the chain's highest mode fits the step
  (``w_max dt <= 1`` and a spectral radius of the step <= 1). pybullet's own contact then
  balances the true elastic force, so grasps get friction that scales with the real normal
  force. Statics are exact (inertia does not enter them); dynamics are slowed (the first
  bending frequency falls, stated by ``first_frequency_hz`` against the chain's own
  ``true_first_frequency_hz``).
- ``implicit``: linearly implicit in the solver's own system, (M + h C + h^2 K) dv = h f(q, v),
  q then advanced with the new velocity: the springs and dampers are taken implicitly in the
  velocity update, without backward Euler's h K v term, so the step adds no numerical damping
  (an undamped chain rings at constant amplitude) and runs the springs softened to
  K / (1 + h^2 K / M) (the first mode 2 % slow at 1/240 s). Contact-aware: each contact of a
  finger link (from the last step's collision query, its distance corrected by h Jn v) is a
  penalty row along its normal inside that solve, with an active set that drops pulling rows;
  pybullet is handed the torque landing it on the result. First order. Stable over the stability grid but for the undamped
  finger's full-pressure swing, and in most contacts, though not all: it diverged in one of
  five cylinder wraps, and its contact force is 12-21 % off in most (docs/solver.md). Since the
  solver carries the normal load, pybullet's friction sees only part of it (DESIGN.md section
  2), so grasps held by friction slip: use ``scaled`` for those.
- ``rk4``: the solver integrates the fingers itself with classical Runge-Kutta in
  commutator-free exponential form (CF4): the chain is written exactly as y' = G(y) [y; 1], and
  each of RK4's four stages advances the state by the matrix exponential of the stage
  generators, mass matrix and velocity-dependent bias re-evaluated at every stage. The stiff
  springs are never stepped explicitly, so a damped chain needs no substeps at any stiffness;
  an undamped one takes substeps until its stage errors cannot ring (``_rk4_substeps_needed``).
  On top, step doubling every ``RK4_CHECK_STEPS`` steps holds the local error to
  ``rk4_tolerance_rad``, raising or lowering the substeps as the motion asks.
  pybullet is handed a torque that lands it on the RK4 position, and the RK4 state is then
  written back. Accurate in free motion (true frequency, fourth order). That hand-over is
  fragile in contact (DESIGN.md section 2), so a finger that touches something takes the
  ``scaled`` scheme (its inertia and damping, pybullet's contact carrying the true elastic
  force) until it touches nothing again: rk4 in free motion, scaled in contact, finger by
  finger.
- ``euler``: explicit spring torques at the true inertia, the SoMo-style baseline; diverges
  wherever ``w_max dt`` is past 2, and the guard says so.
- ``rigid``: no compliance, the baseline a rigid gripper of the same geometry gives: every
  soft joint is a position servo to its rest angle. A scenario runs it with one segment per
  finger, its joint at the root (``scenarios/rigid_baseline.yaml``; more segments are refused,
  ``softsim.task.scenario``): each finger is one rigid jaw swinging by the calibrated bend, and
  where something blocks it, it stalls at the moment the soft finger's root exerts at full
  pressure held straight. A chain of such servos is not rigid in pybullet's iterative contact
  solve: on contact it folded into a zigzag (neighbouring joints at +0.24 and -0.22 rad) and
  missed every object.

The step order is written down once, in :meth:`SoftJointSolver.step`.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field

import numpy as np
import pybullet as p

from softsim.blas_threads import blas_scope
from softsim.errors import SoftsimError
from softsim.physics.actuation import ChannelBank
from softsim.physics.guard import Diverged, GuardLimits, check, check_finite
from softsim.physics.soft_joints import SoftJointTable, movable_joints

INTEGRATORS = ("scaled", "implicit", "rk4", "euler", "rigid")

# The implicit scheme's contact penalty (DESIGN.md section 2): stiff enough for 0.01 mm
# penetration with pybullet's own contact left on, damped to stop contact chatter.
CONTACT_STIFFNESS_N_M = 1e5
CONTACT_DAMPING_N_S_M = 10.0

# Highest mode times step allowed for the explicit scheme once inertia is scaled. 2 is the
# stability limit of the linear chain, but pybullet's step is not symplectic once the mass matrix
# depends on the pose: an undamped finger released from an 86 deg curl gained 90 % energy in
# 10 s at 1.5 and 6 % at 1.0, so 1.0 it is.
SCALED_OMEGA_DT = 1.0
# rk4: modes past this w h must be damped within a substep (see _rk4_substeps_needed).
RK4_OMEGA_DT = 5.0
# rk4: the local error is estimated by step doubling every this many steps (a quarter more work).
RK4_CHECK_STEPS = 8


@dataclass(frozen=True)
class SolverSettings:
    """How the soft joints are integrated; all times in seconds."""

    integrator: str = "scaled"
    dt_s: float = 1.0 / 240.0
    # Explicit schemes: pybullet steps per step (each dt_s / substeps). rk4: the least number of
    # internal substeps (more are taken where the stiffest mode needs them).
    substeps: int = 1
    # rk4: the local error allowed per step, max(|dq|, dt |dv|) in rad, estimated by step
    # doubling; the substeps double until it holds (up to rk4_max_substeps, past which the
    # step is reported diverged) and halve back where half would hold. inf: substeps fixed.
    rk4_tolerance_rad: float = 1e-3
    rk4_max_substeps: int = 4096
    guard: GuardLimits = field(default_factory=GuardLimits)

    def __post_init__(self) -> None:
        if self.integrator not in INTEGRATORS:
            raise SoftsimError(
                f"unknown integrator {self.integrator!r}; expected one of {', '.join(INTEGRATORS)}",
                field_path="integrator",
            )
        if not self.dt_s > 0:
            raise SoftsimError("must be > 0 s", field_path="dt_s")
        if self.substeps < 1:
            raise SoftsimError("must be >= 1", field_path="substeps")
        if not self.rk4_tolerance_rad > 0:
            raise SoftsimError("must be > 0 rad (inf keeps the substeps fixed)", field_path="rk4_tolerance_rad")


@dataclass(frozen=True)
class ExternalForce:
    """A constant force (N, world frame) on a link's centre of mass, e.g. a bench's tip load."""

    link: int
    force_n: tuple[float, float, float]


@dataclass(frozen=True)
class _Rk4Chain:
    """The soft DOFs rk4 integrates in a step (the fingers touching nothing) and their springs."""

    dofs: np.ndarray  # indices into the table's soft DOFs
    columns: np.ndarray  # the same DOFs among the body's movable joints
    names: list[str]
    stiffness: np.ndarray
    damping: np.ndarray
    blocks: list[tuple[np.ndarray, tuple]]  # per finger: its entries of the state [q, v, 1], np.ix_ of them


class SoftJointSolver:
    """Advances one pybullet body whose soft joints are listed in ``table``."""

    def __init__(self, physics_client: int, table: SoftJointTable, settings: SolverSettings):
        self.client = physics_client
        self.table = table
        self.settings = settings
        self.channels = ChannelBank(table)
        self.time_s = 0.0
        self.external_forces: list[ExternalForce] = []
        # implicit: (world normal toward the finger, N) of each contact row active in the last
        # step, the part of the contact force pybullet's own contact points do not report
        self.penalty_forces_n: list[tuple[np.ndarray, float]] = []
        self._body = table.body
        self._joints = table.joint_index.tolist()
        self._movable = movable_joints(physics_client, table.body)
        self._soft_columns = np.array([self._movable.index(j) for j in self._joints])
        _prepare_body(physics_client, table)
        self._loaded_inertia = {link: p.getDynamicsInfo(self._body, link, physicsClientId=physics_client)[2]
                                for link, _ in self._soft_links()}
        # pybullet's own step: the whole step for rk4, a substep for the explicit schemes.
        self.physics_dt_s = settings.dt_s / (1 if settings.integrator == "rk4" else settings.substeps)
        p.setPhysicsEngineParameter(fixedTimeStep=self.physics_dt_s, physicsClientId=physics_client)
        self.stiffness = table.stiffness
        mass = self._soft_mass_matrix()
        self.true_first_frequency_hz = _first_frequencies_hz(mass, table)  # Hz, the chain's own
        self.inertia_scale = np.ones(len(table.fingers))
        self.damping = np.diag(table.damping)  # N m s/rad, a matrix: scaled adds a mass part
        if settings.integrator in ("scaled", "rk4"):
            self._rotational = self._rotational_inertia_matrix()
            scale, damping, scaled_mass = self._scaled_inertia_and_damping(mass)
        if settings.integrator == "scaled":
            self.inertia_scale, self.damping, mass = scale, damping, scaled_mass
            for finger in range(len(table.fingers)):
                self._set_finger_inertia(finger, scale[finger])
        if settings.integrator == "rk4":  # the scaled scheme is its contact mode, finger by finger
            self._contact_inertia_scale, self._contact_damping = scale, damping
        self._in_contact = np.zeros(len(table.fingers), dtype=bool)
        self._inertia_diag = np.diag(mass).copy()
        self.first_frequency_hz = _first_frequencies_hz(mass, table)
        self.rk4_substeps = (
            max(settings.substeps, self._rk4_substeps_needed(mass)) if settings.integrator == "rk4" else 1
        )
        self._rk4_least_substeps = self.rk4_substeps
        self._rk4_chains: dict[bytes, _Rk4Chain] = {}  # by the DOFs integrated (the free fingers)
        self._rk4_steps = 0
        if settings.integrator == "rk4":
            import scipy.linalg  # noqa: F401  (its own OpenBLAS: loaded before the scope looks)
        # rk4 and implicit do linear algebra every step: on one BLAS thread (softsim.blas_threads)
        self._one_blas_thread = (blas_scope() if settings.integrator in ("rk4", "implicit")
                                 else contextlib.nullcontext)
        self._rigid_torque_cap = self._rigid_torque_caps()
        energy_bound = settings.guard.max_energy_j
        if not np.isfinite(energy_bound):
            energy_bound = 10.0 * 0.5 * float(np.sum(self.stiffness)) * math.pi**2
        self._guard_limits = GuardLimits(max_speed=settings.guard.max_speed, max_energy_j=energy_bound)
        self.sync()

    # --- state -----------------------------------------------------------------------------

    def sync(self) -> None:
        """Re-read the soft joints' state from pybullet (after anyone reset it)."""
        states = p.getJointStates(self._body, self._joints, physicsClientId=self.client)
        self.q = np.array([s[0] for s in states])
        self.v = np.array([s[1] for s in states])

    def elastic_torque(self) -> np.ndarray:
        """The spring part of the soft-joint torque at the present state (N m, N)."""
        return -self.stiffness * (self.q - self.channels.rest_angles())

    def energy_j(self) -> float:
        """Elastic plus (diagonal-inertia) kinetic energy of the soft DOFs, J."""
        stretch = self.q - self.channels.rest_angles()
        return 0.5 * float(stretch @ (self.stiffness * stretch) + self.v @ (self._inertia_diag * self.v))

    # --- the step ------------------------------------------------------------------------------

    def step(self) -> None:
        """Advance the world by one step of ``dt_s``.

        For ``scaled``, ``implicit``, ``euler`` and ``rigid``, pybullet takes ``substeps`` steps
        of ``dt_s / substeps``, each: (1) channel pressures move toward their commands; (2) the
        soft-joint torques (or servo targets) are set from the present state (``implicit``:
        from its contact-aware solve, external forces included); (3) external forces are
        applied (explicit schemes); (4) pybullet steps; (5) the state is read and checked.
        For ``rk4`` the solver integrates the free fingers over the whole step itself (its
        substeps are internal): (1) pressures; (2) exponential RK4 to the end of the step for
        every finger that touched nothing in the last step, the torque landing pybullet there
        set for them, and the ``scaled`` scheme's spring torque for the others; (3) pybullet
        steps once; (4) the RK4 state is written back for the fingers still touching nothing,
        a finger that touches something (or stops touching) switches scheme, and the state is
        read and checked.
        """
        if self.settings.integrator == "rk4":
            self.channels.advance(self.physics_dt_s)
            rest = self.channels.rest_angles()
            torque = -self.stiffness * (self.q - rest) - self._contact_damping @ self.v
            free = np.flatnonzero(~self._in_contact[self.table.finger_of])
            target = None
            if len(free):
                with self._one_blas_thread():
                    torque[free], target = self._rk4_handover(rest, free)
            self._set_torque(torque)
            p.stepSimulation(physicsClientId=self.client)
            self._finish_step(target)
            return
        for _ in range(self.settings.substeps):
            self.channels.advance(self.physics_dt_s)
            rest = self.channels.rest_angles()
            if self.settings.integrator == "implicit":  # external forces are in its solve
                with self._one_blas_thread():
                    torque = self._implicit_torque(rest)
                self._set_torque(torque)
            else:
                if self.settings.integrator == "rigid":
                    p.setJointMotorControlArray(
                        self._body, self._joints, p.POSITION_CONTROL, targetPositions=rest.tolist(),
                        forces=self._rigid_torque_cap, positionGains=[1.0] * len(self._joints),
                        physicsClientId=self.client,
                    )
                else:
                    self._set_torque(-self.stiffness * (self.q - rest) - self.damping @ self.v)
                for ext in self.external_forces:
                    _apply_force(self.client, self._body, ext)
            p.stepSimulation(physicsClientId=self.client)
            self._finish_step(None)

    def _set_torque(self, torque) -> None:
        p.setJointMotorControlArray(
            self._body, self._joints, p.TORQUE_CONTROL, forces=torque.tolist(),
            physicsClientId=self.client,
        )

    def _finish_step(self, target) -> None:
        """Write back rk4's own state and switch its fingers' schemes, advance the clock, read
        and check the state. ``target``: rk4's (DOFs, q, v) of the fingers it integrated."""
        if self.settings.integrator == "rk4":
            self._rk4_finish(target)
        self.time_s += self.physics_dt_s
        self.sync()
        check(self.q, self.v, self.energy_j(), self._guard_limits, self.table.names, self.time_s)

    def _rigid_torque_caps(self) -> list[float]:
        """Servo torque limits of the rigid baseline, N m per soft DOF.

        The root joint stalls at the torque the soft finger's root exerts at full pressure held
        straight (a scenario's rigid jaw has only that joint); every other joint of a bench's
        chain gets a hundred times that, which holds its arc in free motion but not in contact
        (the module docstring).
        """
        full_bend = self.table.bend_share * self.channels.tip_angles_at_max_rad()[self.table.channel_of]
        root_cap = self.stiffness * np.abs(full_bend)
        return np.where(self.table.segment == 0, root_cap, 100.0 * root_cap).tolist()

    def _fingers_in_contact(self) -> np.ndarray:
        """For each finger, whether any of its soft links is in contact after the last step."""
        touching = {c[3] for c in p.getContactPoints(bodyA=self._body, physicsClientId=self.client)}
        in_contact = np.zeros(len(self.table.fingers), dtype=bool)
        for link, finger in self._soft_links():
            in_contact[finger] |= link in touching
        return in_contact

    # --- rk4 -----------------------------------------------------------------------------------

    def _rk4_handover(self, rest, dofs):
        """Integrate the soft DOFs ``dofs`` (whole free fingers) over one step; the torque
        landing pybullet there, and (dofs, q, v) at the end of the step.

        With step doubling on, a step whose substeps blow up (to NaN or inf) is taken again with
        more, as is every ``RK4_CHECK_STEPS``-th step; with the substeps fixed
        (``rk4_tolerance_rad`` inf) a blow-up is the guard's divergence. A finite state past the
        guard's bounds is the guard's, after the step: a stiff undamped finger's true motion can
        pass its speed bound, and no substep count would change that."""
        chain = self._rk4_chain_of(dofs)
        full_q, full_v = self._full_state()
        if not math.isfinite(self.settings.rk4_tolerance_rad):
            step = self._rk4_integrate(chain, full_q, full_v, rest, self.rk4_substeps)
        else:
            step = self._rk4_try(chain, full_q, full_v, rest, self.rk4_substeps)
            if isinstance(step, Diverged) or self._rk4_steps % RK4_CHECK_STEPS == 0:
                step = self._rk4_adapt_substeps(chain, full_q, full_v, rest, step)
        self._rk4_steps += 1
        q, v, mass0, bias0 = step
        dt = self.settings.dt_s
        torque = mass0 @ (q - self.q[dofs] - dt * self.v[dofs]) / dt**2 + bias0
        return torque, (dofs, q, v)

    def _rk4_chain_of(self, dofs: np.ndarray) -> _Rk4Chain:
        """The chain of soft DOFs ``dofs`` (made once per set of free fingers)."""
        key = dofs.tobytes()
        if key not in self._rk4_chains:
            n = len(dofs)
            fingers = self.table.finger_of[dofs]
            entries = [np.concatenate([idx, n + idx, [2 * n]])
                       for idx in (np.flatnonzero(fingers == f) for f in np.unique(fingers))]
            blocks = [(block, np.ix_(block, block)) for block in entries]
            self._rk4_chains[key] = _Rk4Chain(
                dofs, self._soft_columns[dofs], [self.table.names[i] for i in dofs],
                self.stiffness[dofs], self.damping[np.ix_(dofs, dofs)], blocks)
        return self._rk4_chains[key]

    def _rk4_finish(self, target) -> None:
        """After pybullet's step: the RK4 state is written back for the fingers it integrated
        that still touch nothing (where pybullet's contact acted, the step it took stands:
        the RK4 state never saw the contact). A finger that has just touched something takes
        the ``scaled`` scheme's inertia (its joint momentum kept, so it slows rather than gains
        energy), one that has come free its true inertia back (its speeds kept)."""
        touching = self._fingers_in_contact()
        if target is not None:
            dofs, q, v = target
            keep = ~touching[self.table.finger_of[dofs]]
            if keep.any():
                p.resetJointStatesMultiDof(
                    self._body, [self._joints[i] for i in dofs[keep]],
                    targetValues=[[x] for x in q[keep]], targetVelocities=[[x] for x in v[keep]],
                    physicsClientId=self.client,
                )
        for finger in np.flatnonzero(touching != self._in_contact):
            self._switch_scheme(int(finger), bool(touching[finger]))
        self._in_contact = touching

    def _switch_scheme(self, finger: int, to_contact: bool) -> None:
        """Give a finger the scaled scheme's inertia (``to_contact``) or its true one back."""
        if not to_contact:
            self._set_finger_inertia(finger, 1.0)
            return
        self.sync()
        dofs = self.table.finger_dofs(finger)
        block = np.ix_(dofs, dofs)
        mass = self._soft_mass_matrix()[block]
        scale = self._contact_inertia_scale[finger]
        v = np.linalg.solve(mass + (scale - 1.0) * self._rotational[block], mass @ self.v[dofs])
        p.resetJointStatesMultiDof(
            self._body, [self._joints[i] for i in dofs], targetValues=[[x] for x in self.q[dofs]],
            targetVelocities=[[x] for x in v], physicsClientId=self.client,
        )
        self._set_finger_inertia(finger, scale)

    def _rk4_integrate(self, chain: _Rk4Chain, full_q, full_v, rest, substeps: int):
        """The present state of ``chain`` advanced by one step in ``substeps`` substeps, and M
        and bias at its start; raises Diverged at the first substep that blows up to NaN or inf."""
        h = self.settings.dt_s / substeps
        q, v = self.q[chain.dofs], self.v[chain.dofs]
        with np.errstate(over="ignore", invalid="ignore"):  # a blow-up is caught just below
            for sub in range(substeps):
                q, v, mass, bias = self._exponential_rk4_substep(chain, full_q, full_v, q, v, rest, h)
                if sub == 0:
                    mass0, bias0 = mass, bias
                check_finite(q, v, chain.names, self.time_s + (sub + 1) * h)
        return q, v, mass0, bias0

    def _rk4_try(self, chain: _Rk4Chain, full_q, full_v, rest, substeps: int):
        """:meth:`_rk4_integrate`, or the Diverged of the substep that blew up."""
        try:
            return self._rk4_integrate(chain, full_q, full_v, rest, substeps)
        except Diverged as blown_up:
            return blown_up

    def _rk4_adapt_substeps(self, chain: _Rk4Chain, full_q, full_v, rest, coarse):
        """Step doubling: the step taken again with twice the substeps estimates the local error
        of the coarse one (infinite if either blew up). The substeps double while it is past the
        tolerance, and halve (not below the count the modes need) while half of them would hold
        it (fourth order: half the substeps, 16x the error, and a margin of 2). Returns the
        finer step."""
        tolerance = self.settings.rk4_tolerance_rad
        least = self._rk4_least_substeps
        while True:
            fine = self._rk4_try(chain, full_q, full_v, rest, 2 * self.rk4_substeps)
            blown_up = next((s for s in (fine, coarse) if isinstance(s, Diverged)), None)
            if blown_up is not None:
                error = np.full(len(chain.dofs), np.inf)
            else:
                dt_dv = self.settings.dt_s * np.abs(coarse[1] - fine[1])
                error = np.maximum(np.abs(coarse[0] - fine[0]), dt_dv)
            if error.max() <= tolerance:
                break
            if 2 * self.rk4_substeps > self.settings.rk4_max_substeps:
                what = (f"local error {error.max():.2g} rad past the tolerance {tolerance:g}"
                        if blown_up is None else f"step blew up ({blown_up.reason})")
                joint = chain.names[int(np.argmax(error))] if blown_up is None else blown_up.joint
                raise Diverged(
                    f"rk4 {what} at {self.rk4_substeps} substeps per step; twice that is past the "
                    f"most allowed ({self.settings.rk4_max_substeps})", self.time_s, joint)
            self.rk4_substeps *= 2
            least = self.rk4_substeps  # just found too few: no halving back in this step
            coarse = fine
        if 32.0 * error.max() < tolerance and self.rk4_substeps // 2 >= least:
            self.rk4_substeps //= 2
        return fine

    def _exponential_rk4_substep(self, chain: _Rk4Chain, full_q, full_v, q, v, rest, h):
        """One substep of length ``h`` from (q, v); also M and bias at its start.

        The chain is written exactly as y' = G(y) [y; 1], G holding the springs, dampers and
        the mass matrix, bias (gravity, Coriolis), rest positions and external forces at y.
        Classical RK4's four stages, in commutator-free form (Celledoni, Marthinsen and Owren's
        CF4): each stage advances the state by the matrix exponential of a combination of the
        stage generators, re-evaluated at every stage, and RK4's weights 1/6, 1/3, 1/3, 1/6
        are split over two exponentials. Fourth order, and the stiff springs never meet an
        explicit step: a linear chain with frozen mass matrix is advanced exactly.
        """
        n = len(q)
        y0 = np.append(np.concatenate([q, v]), 1.0)
        g1, mass, bias = self._generator(chain, full_q, full_v, y0[:-1], rest)
        scale = _balancing_scale(g1)  # the stage generators differ little: one balancing serves all
        y2 = _expm_action_by_finger(chain.blocks, 0.5 * h * g1, scale, y0)
        g2 = self._generator(chain, full_q, full_v, y2[:-1], rest)[0]
        y3 = _expm_action_by_finger(chain.blocks, 0.5 * h * g2, scale, y0)
        g3 = self._generator(chain, full_q, full_v, y3[:-1], rest)[0]
        y4 = _expm_action_by_finger(chain.blocks, 0.5 * h * (2.0 * g3 - g1), scale, y2)
        g4 = self._generator(chain, full_q, full_v, y4[:-1], rest)[0]
        y1 = _expm_action_by_finger(chain.blocks, h * (g1 / 4 + g2 / 6 + g3 / 6 - g4 / 12), scale, y0)
        y1 = _expm_action_by_finger(chain.blocks, h * (-g1 / 12 + g2 / 6 + g3 / 6 + g4 / 4), scale, y1)
        return y1[:n], y1[n:2 * n], mass, bias

    def _generator(self, chain: _Rk4Chain, full_q, full_v, y, rest):
        """G with y' = G [y; 1] at the state y = (q, v) of ``chain``, the soft DOFs rk4
        integrates (whole fingers: the other fingers' motion does not enter theirs), the arm
        held still; M, bias."""
        n = len(chain.dofs)
        q, v = y[:n], y[n:]
        full_q = full_q.copy()
        full_v = full_v.copy()
        full_q[chain.columns] = q
        full_v[chain.columns] = v
        mass, bias = self._mass_and_bias(full_q, full_v, chain.columns)
        minv = np.linalg.inv(mass)
        g = np.zeros((2 * n + 1, 2 * n + 1))
        g[:2 * n, :2 * n] = _chain_rate(minv, chain.stiffness, chain.damping)
        external = self._external_torque(full_q)[chain.dofs]
        g[n:2 * n, 2 * n] = minv @ (chain.stiffness * rest[chain.dofs] + external - bias)
        return g, mass, bias

    def _mass_and_bias(self, full_q, full_v, cols):
        """The mass matrix block and the bias (gravity, Coriolis) of the DOFs at columns
        ``cols`` at a configuration, the arm's acceleration taken as zero."""
        mass = np.array(
            p.calculateMassMatrix(self._body, full_q.tolist(), physicsClientId=self.client)
        )[np.ix_(cols, cols)]
        bias = np.array(
            p.calculateInverseDynamics(
                self._body, full_q.tolist(), full_v.tolist(), [0.0] * len(full_q),
                physicsClientId=self.client,
            )
        )[cols]
        return mass, bias

    # --- implicit ------------------------------------------------------------------------------

    def _implicit_torque(self, rest) -> np.ndarray:
        """The implicit velocity update with contact penalty rows (module docstring: no h K v
        term, so no numerical damping); the torque landing pybullet on it."""
        h = self.physics_dt_s
        full_q, full_v = self._full_state()
        mass, bias = self._mass_and_bias(full_q, full_v, self._soft_columns)
        q, v = self.q, self.v
        matrix = mass + h * self.damping + h * h * np.diag(self.stiffness)
        rhs = h * (-self.stiffness * (q - rest) - self.damping @ v - bias
                   + self._external_torque(full_q))
        rows_full = self._contact_rows(full_q)
        rows = [(jn, depth) for jn, depth, _ in rows_full]
        active = np.ones(len(rows), dtype=bool)
        for _ in range(len(rows) + 1):  # active set: drop the rows that would pull
            a, b = matrix.copy(), rhs.copy()
            for (jn, depth), on in zip(rows, active):
                if on:
                    a += h * (h * CONTACT_STIFFNESS_N_M + CONTACT_DAMPING_N_S_M) * np.outer(jn, jn)
                    b -= h * (CONTACT_STIFFNESS_N_M * (depth + h * jn @ v)
                              + CONTACT_DAMPING_N_S_M * jn @ v) * jn
            dv = np.linalg.solve(a, b)
            v_new = v + dv
            pushing = np.array([-CONTACT_STIFFNESS_N_M * (depth + h * jn @ v_new)
                                - CONTACT_DAMPING_N_S_M * jn @ v_new > 0 for jn, depth in rows],
                               dtype=bool)
            if np.array_equal(pushing, active):
                break
            active = pushing
        self.penalty_forces_n = [
            (normal, float(-CONTACT_STIFFNESS_N_M * (depth + h * jn @ v_new)
                           - CONTACT_DAMPING_N_S_M * jn @ v_new))
            for (jn, depth, normal), on in zip(rows_full, active) if on
        ]
        return mass @ dv / h + bias

    def _contact_rows(self, full_q) -> list[tuple[np.ndarray, float, np.ndarray]]:
        """(normal Jacobian row over the soft DOFs, signed distance m, world normal) of each
        finger contact found by the last step's collision query (distance < 0 penetrates)."""
        soft_links = {link for link, _ in self._soft_links()}
        zeros = [0.0] * len(full_q)
        rows = []
        for contact in p.getContactPoints(bodyA=self._body, physicsClientId=self.client):
            link = contact[3]
            if link not in soft_links:
                continue
            state = p.getLinkState(self._body, link, physicsClientId=self.client)
            rotation = np.array(p.getMatrixFromQuaternion(state[1])).reshape(3, 3)
            local = rotation.T @ (np.array(contact[5]) - np.array(state[0]))
            linear, _ = p.calculateJacobian(self._body, link, local.tolist(), full_q.tolist(),
                                            zeros, zeros, physicsClientId=self.client)
            normal = np.array(contact[7])  # on B, pointing toward the finger
            rows.append((normal @ np.array(linear)[:, self._soft_columns], float(contact[8]), normal))
        return rows

    def _rk4_substeps_needed(self, mass) -> int:
        """Substeps per step for rk4. The exponentials take any mode that the damping quenches
        at any step, but a mode ringing faster than the stages can follow (w h > 5) feeds its
        error back through the stage-wise mass matrix and grows unless damped: measured, an
        undamped finger blows up at w_max h = 21 and holds at 5, a damped one holds at 1 substep
        up to w_max h = 55000. So the substep is the longest over which every mode faster than
        w h = 5 loses at least half its amplitude."""
        modes = np.linalg.eigvals(_chain_rate(np.linalg.inv(mass), self.stiffness, self.damping))
        dt = self.settings.dt_s
        for substeps in range(self.settings.substeps, 10**7):
            h = dt / substeps
            fast = np.abs(modes.imag) * h > RK4_OMEGA_DT
            if np.all(modes.real[fast] * h <= -math.log(2.0)):
                return substeps
        raise SoftsimError("rk4 cannot resolve this chain's highest mode; use scaled or implicit")

    def _external_torque(self, full_q) -> np.ndarray:
        """Generalised soft-joint torque J^T F of the external forces at configuration full_q."""
        total = np.zeros(len(self._joints))
        zeros = [0.0] * len(full_q)
        for ext in self.external_forces:
            linear, _ = p.calculateJacobian(
                self._body, ext.link, [0.0, 0.0, 0.0], full_q.tolist(), zeros, zeros,
                physicsClientId=self.client,
            )
            total += (np.array(linear).T @ np.array(ext.force_n))[self._soft_columns]
        return total

    # --- scaled --------------------------------------------------------------------------------

    def _scaled_inertia_and_damping(self, mass):
        """The scaled scheme: each finger's inertia factor, the damping matrix that goes with
        it, and the scaled mass matrix (N m s/rad, kg m^2)."""
        scale = np.ones(len(self.table.fingers))
        damping = np.diag(self.table.damping)
        for f in range(len(self.table.fingers)):
            dofs = self.table.finger_dofs(f)
            block = np.ix_(dofs, dofs)
            scale[f], damping[block] = _stable_inertia_scale(
                mass[block], self._rotational[block], self.stiffness[dofs], self.table.damping[dofs],
                self.physics_dt_s,
            )
        same = self.table.finger_of[:, None] == self.table.finger_of[None, :]
        excess = scale[self.table.finger_of] - 1.0
        scaled_mass = mass + self._rotational * np.where(same, excess[:, None], 0.0)
        return scale, damping, scaled_mass

    def _set_finger_inertia(self, finger: int, scale: float) -> None:
        """Give pybullet a finger's link inertias times ``scale`` (of the loaded ones)."""
        for link, f in self._soft_links():
            if f == finger:
                inertia = [x * scale for x in self._loaded_inertia[link]]
                p.changeDynamics(self._body, link, localInertiaDiagonal=inertia, physicsClientId=self.client)

    def _soft_links(self):
        """(link index, finger) of every link a soft joint moves directly."""
        return [(int(j), int(f)) for j, f in zip(self.table.joint_index, self.table.finger_of)]

    def _rotational_inertia_matrix(self) -> np.ndarray:
        """Soft-DOF mass matrix part due to the soft links' own rotational inertia."""
        full_q, _ = self._full_state()
        zeros = [0.0] * len(full_q)
        n = len(self._joints)
        result = np.zeros((n, n))
        for link, _ in self._soft_links():
            info = p.getDynamicsInfo(self._body, link, physicsClientId=self.client)
            state = p.getLinkState(self._body, link, computeForwardKinematics=True,
                                   physicsClientId=self.client)
            rotation = np.array(p.getMatrixFromQuaternion(state[1])).reshape(3, 3)
            _, angular = p.calculateJacobian(
                self._body, link, [0.0, 0.0, 0.0], full_q.tolist(), zeros, zeros,
                physicsClientId=self.client,
            )
            jw = np.array(angular)[:, self._soft_columns]
            result += jw.T @ rotation @ np.diag(info[2]) @ rotation.T @ jw
        return result

    # --- helpers -------------------------------------------------------------------------------

    def _full_state(self):
        states = p.getJointStates(self._body, self._movable, physicsClientId=self.client)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def _soft_mass_matrix(self) -> np.ndarray:
        """The soft-DOF block of the body's mass matrix at its present configuration.

        pybullet computes it from the inertias the body was loaded with (it caches its own
        model), which is what the scaled scheme needs as its starting point.
        """
        full_q, _ = self._full_state()
        mass = np.array(p.calculateMassMatrix(self._body, full_q.tolist(), physicsClientId=self.client))
        return mass[np.ix_(self._soft_columns, self._soft_columns)]


_STABLE_SCALES: dict[bytes, tuple[float, np.ndarray]] = {}
"""_stable_inertia_scale's answers in this process, by the exact bytes of its inputs."""
STABLE_SCALES_KEPT = 64
"""How many answers a process keeps (a few kB each): a sweep over many fingers in one worker
forgets its oldest instead of growing."""


def _stable_inertia_scale(mass, rot, stiffness, damping, dt):
    """:func:`_search_stable_inertia_scale`, remembered: every trial of a batch asks it the same
    question for the same finger (its search took 33 ms of a trial's 60 ms set-up)."""
    inputs = [np.asarray(x, dtype=float) for x in (mass, rot, stiffness, damping, [dt])]
    key = b"".join(str(x.shape).encode() + x.tobytes() for x in inputs)
    if key not in _STABLE_SCALES:
        if len(_STABLE_SCALES) >= STABLE_SCALES_KEPT:
            del _STABLE_SCALES[next(iter(_STABLE_SCALES))]  # the oldest: dicts keep insertion order
        _STABLE_SCALES[key] = _search_stable_inertia_scale(mass, rot, stiffness, damping, dt)
    scale, damping_matrix = _STABLE_SCALES[key]
    return scale, damping_matrix.copy()


def _search_stable_inertia_scale(mass, rot, stiffness, damping, dt):
    """Least rotational-inertia factor making one finger's explicit step stable with the
    damping it is handed; returns (factor, damping matrix).

    The dampers are made per-DOF implicit, ``c / (1 + dt c / m_ii)``, so a heavily damped high
    mode is stopped within a step instead of reversed. Stiffness-proportional damping damps a
    mode in proportion to its frequency, so the slowed first mode of a scaled finger would ring
    far longer than the real one: a mass-proportional part, ``alpha M``, gives it back the
    damping ratio it has at its true inertia, acting mostly on the low modes. The step must be
    stable with that part in: at 2 substeps per step the least factor without it left no room
    for it (the top-up, halved until stable, gave the first mode 0.069 for 0.1).
    """
    true_ratio, _ = _first_mode(mass, stiffness, np.diag(damping))

    def handed_over(scale):
        m = mass + (scale - 1.0) * rot
        c = np.diag(damping / (1.0 + dt * damping / np.diag(m)))
        ratio, omega = _first_mode(m, stiffness, c)
        return m, c + max(0.0, 2.0 * omega * (true_ratio - ratio)) * m

    def stable(scale):
        m, c = handed_over(scale)
        omega_max = math.sqrt(max(np.linalg.eigvals(np.linalg.solve(m, np.diag(stiffness))).real))
        if omega_max * dt > SCALED_OMEGA_DT:
            return False
        # Bending folds the chain and shrinks its translational inertia (the m r^2 terms); the
        # step must stay stable with that part halved, not only in the straight pose.
        folded = 0.5 * (mass - rot) + scale * rot
        return all(
            explicit_spectral_radius(x, stiffness, c, dt) <= 1.0 + 1e-9 for x in (m, folded)
        )

    if stable(1.0):
        return 1.0, handed_over(1.0)[1]
    lo, hi = 1.0, 2.0
    while not stable(hi):
        lo, hi = hi, hi * 4.0
        if hi > 1e12:
            raise SoftsimError("the scaled integrator finds no inertia factor that makes this finger stable at this "
                               "step (it inflates rotational inertia, which a stretch DOF's mode, set by mass, does "
                               "not feel): a smaller step, or the implicit or rk4 integrator")
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if stable(mid) else (mid, hi)
        if hi / lo < 1.001:
            break
    return hi, handed_over(hi)[1]


def _chain_rate(minv, stiffness, damping) -> np.ndarray:
    """A = [[0, I], [-M^-1 K, -M^-1 C]]: the linear chain as (q, v)' = A (q, v) about its rest."""
    n = len(stiffness)
    rate = np.zeros((2 * n, 2 * n))
    rate[:n, n:] = np.eye(n)
    rate[n:, :n] = -minv * stiffness[None, :]
    rate[n:, n:] = -minv @ damping
    return rate


def _first_mode(mass, stiffness, damping):
    """Damping ratio and angular frequency (rad/s) of a linear chain's first mode."""
    omega2, shapes = np.linalg.eig(np.linalg.solve(mass, np.diag(stiffness)))
    first = int(np.argmin(omega2.real))
    shape = shapes[:, first].real
    omega = math.sqrt(max(float(omega2[first].real), 0.0))
    ratio = float(shape @ damping @ shape) / (2.0 * omega * float(shape @ mass @ shape))
    return ratio, omega


def _lowest_omega(mass, stiffness) -> float:
    """Lowest natural angular frequency (rad/s) of a linear chain."""
    omega2 = np.linalg.eigvals(np.linalg.solve(mass, np.diag(stiffness))).real
    return math.sqrt(max(float(np.min(omega2)), 0.0))


def explicit_spectral_radius(mass, stiffness, damping, dt) -> float:
    """Spectral radius of pybullet's semi-implicit Euler step on the linear chain."""
    n = len(stiffness)
    minv = np.linalg.inv(mass)
    ident = np.eye(n)
    mk = minv * stiffness[None, :]
    mc = minv @ (np.diag(damping) if np.ndim(damping) == 1 else damping)
    step = np.block([[ident - dt * dt * mk, dt * (ident - dt * mc)], [-dt * mk, ident - dt * mc]])
    return float(np.max(np.abs(np.linalg.eigvals(step))))


def _first_frequencies_hz(mass, table: SoftJointTable) -> np.ndarray:
    """Lowest linearised natural frequency of each finger, Hz, with the inertia in use."""
    result = []
    for f in range(len(table.fingers)):
        dofs = table.finger_dofs(f)
        result.append(_lowest_omega(mass[np.ix_(dofs, dofs)], table.stiffness[dofs]) / (2 * math.pi))
    return np.array(result)


def _prepare_body(physics_client: int, table: SoftJointTable) -> None:
    """Make pybullet leave the soft joints to the solver (DESIGN.md section 4)."""
    joints = table.joint_index.tolist()
    p.setJointMotorControlArray(
        table.body, joints, p.VELOCITY_CONTROL, forces=[0.0] * len(joints),
        physicsClientId=physics_client,
    )
    for j in joints:
        p.changeDynamics(
            table.body, j, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
            maxJointVelocity=1e6, physicsClientId=physics_client,
        )


def _apply_force(physics_client: int, body: int, ext: ExternalForce) -> None:
    position = p.getLinkState(body, ext.link, computeForwardKinematics=True,
                              physicsClientId=physics_client)[0]
    p.applyExternalForce(body, ext.link, ext.force_n, position, p.WORLD_FRAME,
                         physicsClientId=physics_client)


def _balancing_scale(matrix: np.ndarray) -> np.ndarray:
    """The diagonal scaling d (powers of two) under which diag(d)^-1 matrix diag(d) is balanced
    (scipy's matrix_balance): a stiff chain's generator mixes rad/s and rad/s^2 entries many
    orders of magnitude apart, where plain scaling and squaring loses its accuracy. It does not
    change when the matrix is multiplied by a number. scipy is imported here and in
    :func:`_expm_action`, by rk4 alone: it is a third of the import time of a trial worker that
    never runs rk4."""
    from scipy.linalg import matrix_balance

    return matrix_balance(matrix, permute=False, separate=True)[1][0]


def _expm_action_by_finger(blocks: list[tuple[np.ndarray, tuple]], matrix: np.ndarray, scale: np.ndarray,
                           vector: np.ndarray) -> np.ndarray:
    """:func:`_expm_action` of a chain's generator, one finger's block at a time.

    The fingers hang from a palm held still, so nothing in the mass matrix, bias, springs or
    dampers couples two of them: the generator is block-diagonal but for the constant column
    every block shares, and its exponential is the blocks' own. Three 41-state exponentials
    (20 segments per finger) cost 0.58 ms against 3.07 ms for one of 121 states; three of 21
    states 0.22 against 0.47 ms (one BLAS thread)."""
    result = np.empty_like(vector)
    for block, square in blocks:
        result[block] = _expm_action(matrix[square], scale[block], vector[block])
    return result


def _expm_action(matrix: np.ndarray, scale: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """exp(matrix) @ vector, computed on the matrix balanced by ``scale`` (exact for any
    diagonal scaling, accurate for one that balances it: :func:`_balancing_scale`).

    A large chain taking short substeps (an undamped fine finger: a balanced norm of a few)
    gets the action alone, by truncated Taylor series (scipy's ``expm_multiply``, a few dozen
    products with the vector); otherwise the dense exponential is cheaper. Measured, one BLAS
    thread: 101 states at norm 4, 0.70 ms dense against 0.20 ms; 61 states, equal up to norm 8;
    21 states, dense always (0.03 against 0.14 ms)."""
    from scipy.linalg import expm
    from scipy.sparse.linalg import expm_multiply

    balanced = matrix * (scale[None, :] / scale[:, None])
    unscaled = vector / scale
    if np.abs(balanced).sum(axis=0).max() <= (len(vector) - 40) / 2:
        return scale * expm_multiply(balanced, unscaled)
    return scale * (expm(balanced) @ unscaled)
