"""The soft-joint solver held to analytic answers: elastica, arc, beam frequency, order, guard."""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from softsim.bench.measurements import deflection, free_vibration, pinch_box, wrap_cylinder
from softsim.bench.rig import FingerOverrides, FingerRig, finger_model, gripper_model
from softsim.physics import references
from softsim.errors import SoftsimError
from softsim.physics.guard import Diverged, GuardLimits
from softsim.physics.solver import SolverSettings

DESCRIPTION = Path(__file__).resolve().parents[2] / "descriptions" / "pneunet3.yaml"
DEFAULT = SolverSettings()  # the default integrator at its default step


@pytest.fixture(scope="module")
def finger():
    return finger_model(DESCRIPTION)


@pytest.mark.parametrize("alpha", [0.5, 1.0, 2.0, 5.0])
def test_tip_load_matches_elastica_within_one_percent(finger, alpha):
    force = alpha * finger.bending_stiffness_nm2 / finger.length_m**2
    result = deflection(finger, DEFAULT, tip_force_n=force)
    assert result.settle_time_s is not None, "the finger must come to rest"
    assert result.tip_error_m < 0.01 * finger.length_m
    assert DEFAULT.dt_s == pytest.approx(1 / 240) and finger.spec.segments == 10


@pytest.mark.parametrize("alpha", [2e-6, 2e-3])
def test_a_light_tip_load_settles_where_the_chain_itself_rests(finger, alpha):
    """The rest test is relative to how far the finger moved: under a load 1e-5 of the statics
    test's, it stopped at 93 % of the deflection when it asked for an absolute 1e-5 rad/s."""
    force = alpha * finger.bending_stiffness_nm2 / finger.length_m**2
    result = deflection(finger, DEFAULT, tip_force_n=force)
    exact = references.chain_statics_tip(alpha, finger.spec.segments)   # the discrete chain, unit length
    assert result.tip_position_m[1] == pytest.approx(exact.y_m[-1] * finger.length_m, rel=1e-4)


def test_tip_error_falls_as_one_over_n_squared():
    """The discretisation error of the simulated tip, with rk4 (true dynamics, settles fast).

    The default reaches the same equilibrium (statics do not depend on inertia) but its scaled
    inertia grows about as N^2, so at 20 segments it needs over a minute of simulated time to
    come to rest; the test above holds it to the elastica at its default 10 segments.
    """
    alpha = 1.0
    errors = []
    segments = (5, 10, 20)
    for n in segments:
        model = finger_model(DESCRIPTION, overrides=FingerOverrides(segments=n))
        force = alpha * model.bending_stiffness_nm2 / model.length_m**2
        result = deflection(model, SolverSettings(integrator="rk4"), tip_force_n=force)
        errors.append(result.tip_error_m)
    slope = np.polyfit(np.log(segments), np.log(errors), 1)[0]
    assert -2.3 < slope < -1.7, (errors, slope)


@pytest.mark.parametrize("pressure_pa", [5e3, 20e3, 40e3, 60e3])
def test_free_finger_settles_at_the_calibrated_angle(finger, pressure_pa):
    result = deflection(finger, DEFAULT, pressure_pa=pressure_pa)
    assert abs(math.degrees(result.tip_angle_rad - result.reference_tip_angle_rad)) < 0.5
    # and the shape is the circular arc, to the chain's own discretisation error
    assert result.tip_error_m < 0.01 * finger.length_m


@pytest.mark.parametrize("pressure_pa", [20e3, 40e3, 60e3])
def test_free_finger_with_a_curvature_profile_settles_on_the_profiles_shape(pressure_pa):
    # four_finger_xarm6's finger 1 is on pair_b, whose profile bends the root segments 1.5x the
    # tip's: against the uniform arc its tip was 8.6 % of L off at 40 kPa
    model = finger_model(DESCRIPTION.with_name("four_finger_xarm6.yaml"), 1)
    result = deflection(model, DEFAULT, pressure_pa=pressure_pa)
    assert result.settle_time_s is not None
    assert abs(math.degrees(result.tip_angle_rad - result.reference_tip_angle_rad)) < 0.5
    assert result.tip_error_m < 0.01 * model.length_m


def test_pressure_is_limited_to_the_channel_maximum(finger):
    with FingerRig(finger) as rig:
        channels = rig.solver.channels
        channels.set_pressure([1e9])
        assert channels.pressure_pa[0] == channels.max_pressure_pa[0]
        channels.set_pressure([-5.0])
        assert channels.pressure_pa[0] == 0.0


def test_pressure_lag_is_first_order(finger):
    with FingerRig(finger) as rig:
        channels = rig.solver.channels
        lag = rig.solver.table.channels[0].lag_s
        channels.command([30e3])
        rig.run(lag)
        assert channels.pressure_pa[0] == pytest.approx(30e3 * (1 - math.exp(-1)), rel=1e-6)


def test_rk4_first_frequency_within_three_percent_of_euler_bernoulli():
    model = finger_model(DESCRIPTION, overrides=FingerOverrides(damping_ratio=0.0))
    vibration = free_vibration(model, SolverSettings(integrator="rk4"), duration_s=1.5)
    assert vibration.frequency_hz == pytest.approx(vibration.euler_bernoulli_hz, rel=0.03)


def test_scaled_first_frequency_is_the_one_it_states():
    """The default trades dynamics for stability and says by how much: measured = stated."""
    model = finger_model(DESCRIPTION, overrides=FingerOverrides(damping_ratio=0.0))
    vibration = free_vibration(model, DEFAULT, duration_s=2.0)
    assert vibration.frequency_hz == pytest.approx(vibration.predicted_hz, rel=0.01)
    assert vibration.frequency_hz < vibration.euler_bernoulli_hz


@pytest.mark.parametrize("settings", [DEFAULT, SolverSettings(substeps=2), SolverSettings(integrator="rk4")],
                         ids=["default", "default x2", "rk4"])
def test_free_vibration_decays_at_the_damping_ratio_the_description_gives(finger, settings):
    """The description's damping ratio is the first mode's (stiffness-proportional dampers,
    and the scaled scheme's mass-proportional top-up for its slowed mode, which its inertia
    factor leaves room for): a released finger's swings decay at it."""
    vibration = free_vibration(finger, settings, duration_s=1.5)
    assert vibration.damping_ratio == pytest.approx(finger.spec.damping.ratio, rel=0.03)


def _released_finger_trajectory(settings: SolverSettings, duration_s: float):
    """Joint angles after releasing the undamped finger from a curl, as the solver runs it."""
    model = finger_model(DESCRIPTION, overrides=FingerOverrides(damping_ratio=0.0))
    with FingerRig(model, settings) as rig:
        _curl(rig)
        rig.run(duration_s)
        return rig.solver.q.copy()


def _curl(rig: FingerRig) -> None:
    """Start from the static shape under a tip load of alpha = 0.5."""
    rig.bend_statically(0.5 * rig.model.bending_stiffness_nm2 / rig.model.length_m**2)


def _reference_trajectory(duration_s: float) -> np.ndarray:
    """The same chain integrated by scipy's DOP853 to round-off (the solver's own dynamics)."""
    model = finger_model(DESCRIPTION, overrides=FingerOverrides(damping_ratio=0.0))
    with FingerRig(model, SolverSettings(integrator="rk4")) as rig:
        _curl(rig)
        solver = rig.solver
        full_q, full_v = solver._full_state()
        rest = solver.channels.rest_angles()
        y0 = np.concatenate([solver.q, solver.v])
        chain = solver._rk4_chain_of(np.arange(len(solver.q)))
        solution = solve_ivp(lambda t, y: solver._generator(chain, full_q, full_v, y, rest)[0][:-1]
                             @ np.append(y, 1.0),
                             (0.0, duration_s), y0, method="DOP853", rtol=1e-12, atol=1e-14)
        return solution.y[: len(solver.q), -1]


def test_rk4_is_fourth_order_euler_and_implicit_first_order():
    duration = 0.05
    reference = _reference_trajectory(duration)
    dt = 1 / 240

    def error(integrator, substeps):  # rk4 at fixed substeps: no step doubling
        settings = SolverSettings(integrator=integrator, dt_s=dt, substeps=substeps,
                                  rk4_tolerance_rad=math.inf)
        return np.max(np.abs(_released_finger_trajectory(settings, duration) - reference))

    rk4 = [error("rk4", k) for k in (8, 16, 32)]
    rk4_orders = np.log2(np.array(rk4[:-1]) / np.array(rk4[1:]))
    assert np.all(rk4_orders >= 3.5), (rk4, rk4_orders)
    # First-order schemes: the error at a fixed time of an oscillation wobbles with its phase
    # from one halving to the next, so the order is the slope fitted over four halvings.
    substeps = np.array([24, 48, 96, 192, 384])
    for integrator in ("euler", "implicit"):
        errors = [error(integrator, int(k)) for k in substeps]
        order = np.polyfit(np.log(1.0 / substeps), np.log(errors), 1)[0]  # error ~ h^order
        assert 0.7 < order < 1.5, (integrator, errors, order)


@pytest.mark.parametrize("guard, reasons", [
    (GuardLimits(), ("joint speed", "non-finite")),
    (GuardLimits(max_speed=math.inf), ("finger energy",)),  # more than ten times the energy of
])                                                          # every joint bent by pi: no input gives it
def test_euler_diverges_at_1_240_and_the_guard_says_where(finger, guard, reasons):
    """Explicit springs at the true inertia: w_max dt = 21 is far past the limit of 2. With the
    speed bound lifted, the same blow-up is caught by its energy growing with no input."""
    with FingerRig(finger, SolverSettings(integrator="euler", guard=guard)) as rig:
        rig.solver.channels.set_pressure([30e3])
        with pytest.raises(Diverged) as caught:
            rig.run(1.0)
    assert any(reason in caught.value.reason for reason in reasons), caught.value.reason
    assert caught.value.joint.startswith(finger.name)
    assert 0 < caught.value.time_s < 1.0


def test_guard_reports_non_finite_state(finger):
    with FingerRig(finger) as rig:
        rig.solver.external_forces.clear()
        rig.set_tip_force(math.nan)
        with pytest.raises(Diverged) as caught:
            rig.run(0.1)
    assert "non-finite" in caught.value.reason


def test_default_is_stable_at_the_extremes_of_its_own_step(finger):
    """Stiffest and lightest corner of the grid, undamped, full pressure: stays bounded."""
    model = finger_model(DESCRIPTION, overrides=FingerOverrides(
        youngs_modulus_pa=1e8, segments=50, damping_ratio=0.0, density_kg_m3=100.0))
    with FingerRig(model, DEFAULT) as rig:
        rig.solver.channels.set_pressure([60e3])
        rig.run(1.0)
        assert np.all(np.isfinite(rig.solver.q))
    assert references.uniform_bending_arc(0.1, 0.0).tip_x_m == pytest.approx(0.1)


# (radius m, where it touches the straight finger m, pressure Pa): the default wrap, a larger
# cylinder nearer the root, a thin one near the tip at lower pressure
CYLINDERS = [(0.01, 0.03, 60e3), (0.02, 0.03, 60e3), (0.005, 0.06, 40e3)]


@functools.cache
def _cylinder_reference_n(radius_m: float, centre_x_m: float, pressure_pa: float) -> float:
    """Explicit springs at 1/4080 s around the cylinder (true inertia; pybullet's own
    mass-proportional link damping brings them to rest without touching statics), N."""
    undamped = finger_model(DESCRIPTION, overrides=FingerOverrides(damping_ratio=0.0))
    return wrap_cylinder(undamped, SolverSettings(integrator="euler", substeps=17), radius_m, centre_x_m,
                         pressure_pa, duration_s=5.0, link_damping_per_s=5.0).force_magnitude_n


@pytest.mark.parametrize("cylinder", CYLINDERS, ids=["default", "large", "thin"])
@pytest.mark.parametrize("integrator", ["scaled", "rk4"])
def test_finger_wraps_a_cylinder_like_explicit_springs_at_1_4000(finger, integrator, cylinder):
    """The default, and rk4 (whose fingers take the scaled scheme while they touch
    something), at 1/240 s against explicit springs at 1/4080 s."""
    wrap = wrap_cylinder(finger, SolverSettings(integrator=integrator), *cylinder)
    assert wrap.max_penetration_m < 1e-4
    assert wrap.joint_jitter_rad < 1e-5
    assert wrap.contact_count >= 2  # the curl touches at two segments or more
    assert wrap.force_magnitude_n == pytest.approx(_cylinder_reference_n(*cylinder), rel=0.02)


def test_implicit_settles_in_contact_at_1_240_without_jitter(finger):
    """The contact-aware implicit solve: stable around the cylinder at the default step. (Its
    net force differs from the explicit reference: see docs/solver.md.)"""
    wrap = wrap_cylinder(finger, SolverSettings(integrator="implicit"))
    assert wrap.max_penetration_m < 1e-4
    assert wrap.joint_jitter_rad < 1e-6
    assert wrap.force_magnitude_n > 0


@pytest.mark.parametrize("integrator", ["scaled", "rk4"])
def test_two_fingers_hold_a_50_g_box_for_10_s_by_friction_alone(integrator):
    gripper = gripper_model(DESCRIPTION.parent / "two_finger_dh.yaml")
    settings = SolverSettings(integrator=integrator)
    held = pinch_box(gripper, settings, box_mass_kg=0.05, pressure_pa=20e3, hold_time_s=10.0)
    assert held.contact_count >= 2
    assert held.slip_m < 1e-3
    assert held.max_friction_ratio <= 1.0 + 1e-9  # never more than mu times the normal force


def test_friction_stays_in_the_coulomb_cone_where_the_grasp_is_at_its_limit():
    """At 12 kPa the pinch's friction reaches mu N: pybullet's cone friction (its default, which
    softsim keeps) holds it there, where pyramid friction (``enableConeFriction=0``, 8.6 % cheaper
    a step) lets it reach 1.15 mu N."""
    gripper = gripper_model(DESCRIPTION.parent / "two_finger_dh.yaml")
    held = pinch_box(gripper, DEFAULT, box_mass_kg=0.05, pressure_pa=12e3, hold_time_s=10.0)
    assert held.max_friction_ratio == pytest.approx(1.0, abs=1e-6)
    assert held.slip_m < 1e-3


def test_default_never_diverges_over_the_extreme_grid():
    from softsim.bench.stability import grid, run_cell

    results = [run_cell(DESCRIPTION, "scaled", cell, duration_s=1.0) for cell in grid()]
    assert [r.reason for r in results if r.verdict == "diverged"] == []


def test_euler_diverges_exactly_where_the_explicit_step_is_unstable():
    """Theory: explicit springs and dampers are stable iff the step's spectral radius <= 1."""
    from softsim.bench.stability import grid, run_cell

    for cell in grid():
        result = run_cell(DESCRIPTION, "euler", cell, duration_s=0.5)
        unstable = result.explicit_spectral_radius > 1.0 + 1e-9
        assert (result.verdict == "diverged") == unstable, result
        if unstable:
            assert "joint" in result.reason or "energy" in result.reason or "non-finite" in result.reason


def test_rk4_at_1_240_holds_every_damped_cell_at_one_substep():
    """The exponential stages take the stiff springs at any step: every damped cell of the
    grid at 1/240 s (E up to 1e8 Pa, 50 segments, segments 100x lighter) runs at one substep
    per step without diverging, its step doubling off. Undamped chains need substeps (see
    docs/solver.md)."""
    from softsim.bench.stability import cell_model, grid, run_cell

    damped = [c for c in grid() if c.dt_s == pytest.approx(1 / 240) and c.damping_ratio > 0]
    for cell in damped:
        with FingerRig(cell_model(DESCRIPTION, cell), SolverSettings(integrator="rk4")) as rig:
            assert rig.solver.rk4_substeps == 1, cell
    results = [run_cell(DESCRIPTION, "rk4", cell, duration_s=0.25, rk4_tolerance_rad=math.inf)
               for cell in damped]
    assert [r.reason for r in results if r.verdict == "diverged"] == []
    assert {r.substeps for r in results} == {1}


def _released_undamped_finger(settings: SolverSettings, duration_s: float) -> int:
    """The undamped realistic finger of the grid: released from its curl, stepped to full
    pressure, run for ``duration_s``; returns the substeps per step it ended at."""
    from softsim.bench.stability import Cell, cell_model

    with FingerRig(cell_model(DESCRIPTION, Cell(damping_ratio=0.0)), settings) as rig:
        _curl(rig)
        rig.solver.channels.set_pressure([float(rig.solver.channels.max_pressure_pa[0])])
        rig.run(duration_s)
        return rig.solver.rk4_substeps


def test_rk4_step_doubling_holds_the_undamped_finger_that_fixed_substeps_lose():
    """Undamped, the chain whips its light tip around chaotically; at the substeps its modes
    ask for (w_max h <= 5) the stage errors add up until it blows up within a second. Step
    doubling sees the local error and raises the substeps until it holds."""
    fixed = SolverSettings(integrator="rk4", rk4_tolerance_rad=math.inf)
    with pytest.raises(Diverged):
        _released_undamped_finger(fixed, 1.0)
    assert _released_undamped_finger(SolverSettings(integrator="rk4"), 0.6) > 5


def test_rk4_past_its_substep_budget_is_reported_diverged_with_the_reason():
    capped = SolverSettings(integrator="rk4", rk4_max_substeps=8)
    with pytest.raises(Diverged, match=r"rk4 local error .* past the tolerance .* most allowed \(8\)"):
        _released_undamped_finger(capped, 0.1)


def test_rk4_tolerance_must_be_positive():
    with pytest.raises(SoftsimError, match="must be > 0 rad"):
        SolverSettings(integrator="rk4", rk4_tolerance_rad=0.0)


def _stiff_light_undamped_finger_rig(settings: SolverSettings) -> FingerRig:
    """E = 1e7 Pa, density 10 kg/m^3, undamped: rk4's modes ask for 141 substeps per step."""
    from softsim.bench.stability import Cell, cell_model

    cell = Cell(youngs_modulus_pa=1e7, damping_ratio=0.0, density_kg_m3=10.0)
    return FingerRig(cell_model(DESCRIPTION, cell), settings)


def test_rk4_blowing_up_inside_a_step_is_reported_diverged_not_a_crash():
    """Held to 10 substeps, the step blows up to inf within its substeps; that is a divergence
    with its time and joint (it was a ValueError from the next substep's matrix balancing)."""
    fixed = SolverSettings(integrator="rk4", rk4_tolerance_rad=math.inf)
    with _stiff_light_undamped_finger_rig(fixed) as rig:
        rig.solver.rk4_substeps = 10
        rig.solver.channels.set_pressure([float(rig.solver.channels.max_pressure_pa[0])])
        with pytest.raises(Diverged, match=r"non-finite joint state .* at t=0\.00[0-3]"):
            rig.solver.step()


def test_rk4_step_doubling_takes_over_a_step_that_blew_up():
    """With step doubling on, the blown-up step is an infinite error estimate: the substeps
    double until the budget, and the report says so."""
    settings = SolverSettings(integrator="rk4", rk4_max_substeps=64)
    with _stiff_light_undamped_finger_rig(settings) as rig:
        rig.solver.rk4_substeps = 10
        rig.solver.channels.set_pressure([float(rig.solver.channels.max_pressure_pa[0])])
        with pytest.raises(Diverged, match=r"rk4 step blew up \(non-finite .*\) at 40 substeps per step; "
                                           r"twice that is past the most allowed \(64\)"):
            rig.solver.step()


@pytest.mark.parametrize("segments, damping_ratio", [(50, 0.0), (10, 0.1)])
def test_rk4_exponential_action_equals_the_dense_exponential(segments, damping_ratio):
    """rk4 applies each exponential to its vector alone on a large chain taking short
    substeps, and forms the dense exponential otherwise; both equal scipy's expm of the
    unbalanced generator at a substep the modes ask for."""
    from scipy.linalg import expm

    from softsim.bench.stability import Cell, cell_model
    from softsim.physics.solver import _balancing_scale, _expm_action

    cell = Cell(segments=segments, damping_ratio=damping_ratio)
    with FingerRig(cell_model(DESCRIPTION, cell), SolverSettings(integrator="rk4")) as rig:
        solver = rig.solver
        full_q, full_v = solver._full_state()
        y = np.append(np.concatenate([solver.q, solver.v]), 1.0)
        chain = solver._rk4_chain_of(np.arange(len(solver.q)))
        generator = solver._generator(chain, full_q, full_v, y[:-1], solver.channels.rest_angles() + 0.3)[0]
        h = solver.settings.dt_s / solver.rk4_substeps
    y = np.random.default_rng(0).normal(size=len(y))
    y[-1] = 1.0
    expected = expm(h * generator) @ y
    got = _expm_action(h * generator, _balancing_scale(generator), y)
    assert np.abs(got - expected).max() <= 1e-9 * np.abs(expected).max()


def test_rk4_exponential_by_finger_equals_the_whole_chains():
    """The fingers share no mass-matrix, bias or spring entry, so one finger's block at a time
    gives the whole chain's exponential (the gripper's two fingers at once)."""
    from softsim.physics.solver import _balancing_scale, _expm_action, _expm_action_by_finger

    gripper = gripper_model(DESCRIPTION.parent / "two_finger_dh.yaml")
    with FingerRig(gripper, SolverSettings(integrator="rk4")) as rig:
        solver = rig.solver
        solver.channels.set_pressure([20e3] * len(solver.channels.max_pressure_pa))
        chain = solver._rk4_chain_of(np.arange(len(solver.q)))
        full_q, full_v = solver._full_state()
        y = np.append(np.concatenate([solver.q + 0.1, solver.v - 0.2]), 1.0)
        generator = solver._generator(chain, full_q, full_v, y[:-1], solver.channels.rest_angles())[0]
    assert len(chain.blocks) == 2
    for finger, other in ((0, 1), (1, 0)):  # no entry couples the two fingers
        assert not generator[np.ix_(chain.blocks[finger][0][:-1], chain.blocks[other][0][:-1])].any()
    h = solver.settings.dt_s / solver.rk4_substeps
    scale = _balancing_scale(generator)
    whole = _expm_action(h * generator, scale, y)
    by_finger = _expm_action_by_finger(chain.blocks, h * generator, scale, y)
    assert np.abs(by_finger - whole).max() <= 1e-9 * np.abs(whole).max()
    assert by_finger[-1] == 1.0


def test_rk4_finger_takes_the_scaled_inertia_while_it_touches_and_its_own_once_free(finger):
    """rk4 integrates a finger only while it touches nothing; pressed against a cylinder its
    links carry the scaled scheme's inertia (pybullet's contact carries it stably), and once
    the cylinder is gone they have their own again."""
    import pybullet as p

    with FingerRig(finger, SolverSettings(integrator="rk4")) as rig:
        link = int(rig.solver.table.joint_index[-1])
        loaded = np.array(p.getDynamicsInfo(rig.body, link, physicsClientId=rig.client)[2])
        shape = p.createCollisionShape(p.GEOM_CYLINDER, radius=0.01, height=0.05, physicsClientId=rig.client)
        cylinder = p.createMultiBody(0.0, shape, basePosition=[0.03, finger.spec.thickness_m / 2 + 0.01, 0.0],
                                     physicsClientId=rig.client)
        rig.solver.channels.command([60e3])
        rig.run(2.0)
        pressed = np.array(p.getDynamicsInfo(rig.body, link, physicsClientId=rig.client)[2])
        assert pressed == pytest.approx(rig.solver._contact_inertia_scale[0] * loaded)
        assert rig.solver._contact_inertia_scale[0] > 10
        p.removeBody(cylinder, physicsClientId=rig.client)
        rig.run(0.5)
        free = np.array(p.getDynamicsInfo(rig.body, link, physicsClientId=rig.client)[2])
        assert free == pytest.approx(loaded)
        assert rig.tip_angle_rad() == pytest.approx(float(rig.solver.channels.tip_angles_rad()[0]), abs=0.05)


def test_remembered_inertia_scales_equal_the_search_and_stay_bounded(monkeypatch):
    """The scaled scheme's inertia factor is remembered per finger and step, and a process
    running many fingers keeps only the latest few answers."""
    from softsim.physics import solver as solver_module

    monkeypatch.setattr(solver_module, "_STABLE_SCALES", {})
    mass = np.array([[2e-6, 5e-7], [5e-7, 1e-6]])
    rot = np.diag([1e-7, 1e-7])
    stiffness = np.array([0.3, 0.2])
    damping = np.array([1e-4, 1e-4])
    for k in range(solver_module.STABLE_SCALES_KEPT + 5):
        dt = 1 / (200 + k)
        scale, c = solver_module._stable_inertia_scale(mass, rot, stiffness, damping, dt)
        expected_scale, expected_c = solver_module._search_stable_inertia_scale(mass, rot, stiffness, damping, dt)
        assert scale == expected_scale and np.array_equal(c, expected_c)
        assert len(solver_module._STABLE_SCALES) <= solver_module.STABLE_SCALES_KEPT
    assert scale > 1.0  # the stiff light chain needs scaling at these steps


def test_a_chain_ringing_at_the_rest_windows_own_period_is_not_at_rest():
    """The rest test compared the positions a window apart; a ringing at the window's period
    (the slowest mode the window is made from) comes back each window, and the 40-segment finger
    was called at rest 7 um from its rest. The spread over the window is what it holds now."""
    from softsim.bench.rig import RestDetector

    dt, period = 1 / 240, 0.5
    detector = RestDetector(np.zeros(2), dt, period)
    t = np.arange(1, 4 * round(period / dt)) * dt
    ringing = [np.array([1.0, 1.0]) + 1e-3 * math.cos(2 * math.pi * time / period) for time in t]
    assert not any(detector.still(q) for q in ringing)
    settled = RestDetector(np.zeros(2), dt, period)
    assert any(settled.still(np.array([1.0, 1.0])) for _ in t)
