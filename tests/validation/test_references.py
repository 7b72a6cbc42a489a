"""Hold the analytic references to published values, to linear theory and to each other."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scipy.integrate import quad
from scipy.special import fresnel

from softsim.physics.references import (
    CHAIN_PLACEMENTS,
    bending_curve,
    chain_geometry,
    chain_modes,
    chain_statics_tip,
    clamped_free_eigenvalue,
    cantilever_frequency_hz,
    damped_oscillator,
    damping_ratio_from_decrement,
    elastica_tip_load,
    elastica_tip_load_physical,
    logarithmic_decrement,
    uniform_bending_arc,
)


def tip_distance(curve_a, curve_b) -> float:
    """Distance between the tips of two planar curves."""
    return float(np.hypot(curve_a.tip_x_m - curve_b.tip_x_m, curve_a.tip_y_m - curve_b.tip_y_m))


# --- elastica -------------------------------------------------------------------------------


def test_elastica_matches_bisshopp_drucker_at_alpha_1():
    solution = elastica_tip_load(1.0)
    assert solution.tip_y_over_length == pytest.approx(0.30172, abs=1e-4)


@pytest.mark.parametrize("alpha", [1e-4, 1e-3])
def test_elastica_small_load_matches_linear_theory(alpha):
    solution = elastica_tip_load(alpha)
    assert solution.tip_y_over_length == pytest.approx(alpha / 3.0, rel=1e-3)
    assert solution.tip_angle_rad == pytest.approx(alpha / 2.0, rel=1e-3)


def test_elastica_is_inextensible_and_satisfies_its_boundary_conditions():
    solution = elastica_tip_load(3.0, n_points=2001)
    segment_lengths = np.hypot(np.diff(solution.x_m), np.diff(solution.y_m))
    # Chords of a curve are shorter than its arcs, by O(ds^2); the sum is the length to 1e-6.
    assert segment_lengths.sum() == pytest.approx(1.0, abs=1e-6)
    assert solution.theta_rad[0] == pytest.approx(0.0, abs=1e-10)
    assert (solution.x_m[0], solution.y_m[0]) == pytest.approx((0.0, 0.0), abs=1e-12)
    curvature_at_tip = np.gradient(solution.theta_rad, solution.s_m)[-1]
    assert curvature_at_tip == pytest.approx(0.0, abs=1e-3)


def test_elastica_energy_integral_holds():
    # First integral of theta'' = -alpha cos(theta): theta'(0)^2 / 2 = alpha sin(theta_tip).
    alpha = 2.0
    solution = elastica_tip_load(alpha, n_points=4001)
    root_curvature = np.gradient(solution.theta_rad, solution.s_m, edge_order=2)[0]
    assert root_curvature**2 / 2 == pytest.approx(alpha * np.sin(solution.tip_angle_rad), rel=1e-5)


def test_elastica_is_continuous_and_monotone_up_to_large_loads():
    alphas = np.concatenate([np.linspace(0.05, 10.0, 60), [30.0, 100.0, 300.0]])
    tips = np.array([elastica_tip_load(a, n_points=2).tip_y_over_length for a in alphas])
    angles = np.array([elastica_tip_load(a, n_points=2).tip_angle_rad for a in alphas])
    assert np.all(np.diff(tips) > 0)
    assert np.all(np.diff(angles) > 0)
    assert np.all(angles < np.pi / 2)
    # Large-load asymptote: the beam hangs along the load, x_tip -> sqrt(2 / alpha).
    assert elastica_tip_load(300.0, n_points=2).tip_x_over_length == pytest.approx(
        np.sqrt(2 / 300.0), rel=1e-2
    )


def test_elastica_negative_load_mirrors():
    up, down = elastica_tip_load(1.5), elastica_tip_load(-1.5)
    np.testing.assert_allclose(down.y_m, -up.y_m)
    np.testing.assert_allclose(down.x_m, up.x_m)


def test_elastica_physical_scaling():
    length_m, stiffness, force = 0.1, 5.06e-3, 0.506  # alpha = 1
    finger = elastica_tip_load_physical(length_m, stiffness, force)
    assert finger.alpha == pytest.approx(1.0)
    assert finger.tip_y_m == pytest.approx(0.1 * elastica_tip_load(1.0).tip_y_m)
    assert finger.tip_y_over_length == pytest.approx(elastica_tip_load(1.0).tip_y_m)


# --- uniform bending ------------------------------------------------------------------------


def test_arc_tip_formula_and_length():
    arc = uniform_bending_arc(0.1, 2.5, n_points=5001)
    assert arc.tip_x_m == pytest.approx(0.1 * np.sin(2.5) / 2.5, rel=1e-14)
    assert arc.tip_y_m == pytest.approx(0.1 * (1 - np.cos(2.5)) / 2.5, rel=1e-14)
    assert arc.tip_angle_rad == pytest.approx(2.5)
    radius = 0.1 / 2.5
    centre = np.array([0.0, radius])
    distances = np.hypot(arc.x_m - centre[0], arc.y_m - centre[1])
    np.testing.assert_allclose(distances, radius, rtol=1e-12)


def test_arc_straight_limit_has_no_singularity():
    straight = uniform_bending_arc(0.1, 0.0)
    np.testing.assert_allclose(straight.x_m, straight.s_m)
    np.testing.assert_allclose(straight.y_m, 0.0)
    tiny = uniform_bending_arc(0.1, 1e-9)
    assert tiny.tip_y_m == pytest.approx(0.1 * 1e-9 / 2, rel=1e-6)


# --- bending by a curvature profile ----------------------------------------------------------


@pytest.mark.parametrize("pieces", [1, 2, 7, 40])
def test_a_constant_profile_is_the_circular_arc(pieces):
    arc = uniform_bending_arc(0.09, 2.3)
    curve = bending_curve(0.09, 2.3, (0.7,) * pieces)
    for a, b in ((curve.x_m, arc.x_m), (curve.y_m, arc.y_m), (curve.theta_rad, arc.theta_rad)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-14)


def test_a_profile_integrates_the_piecewise_linear_tangent_angle_exactly():
    # theta(s) rises linearly over each piece by its share of the tip angle; x and y are the
    # integrals of its cosine and sine, here by quadrature with the corners as break points.
    length_m, tip_angle_rad = 0.09, 2.6
    profile = np.array([1.2, 1.2, 1.1, 1.0, 1.0, 0.9, 0.8, 0.8])
    corners_m = np.linspace(0.0, length_m, profile.size + 1)
    corner_angles = tip_angle_rad * np.append(0.0, np.cumsum(profile)) / profile.sum()

    def theta(s):
        return np.interp(s, corners_m, corner_angles)

    curve = bending_curve(length_m, tip_angle_rad, profile, n_points=37)
    np.testing.assert_allclose(curve.theta_rad, theta(curve.s_m), rtol=0, atol=1e-14)
    assert curve.tip_angle_rad == pytest.approx(tip_angle_rad, abs=1e-15)
    for s, x, y in zip(curve.s_m, curve.x_m, curve.y_m):
        breaks = corners_m[(corners_m > 0) & (corners_m < s)]
        expected_x = quad(lambda u: np.cos(theta(u)), 0.0, s, points=breaks, epsabs=1e-14)[0]
        expected_y = quad(lambda u: np.sin(theta(u)), 0.0, s, points=breaks, epsabs=1e-14)[0]
        assert (x, y) == pytest.approx((expected_x, expected_y), abs=1e-13)
    scaled = bending_curve(length_m, tip_angle_rad, 3.0 * profile, n_points=37)
    np.testing.assert_allclose(scaled.x_m, curve.x_m, atol=1e-16)


@pytest.mark.parametrize("pieces", [50, 400])
def test_a_linear_profile_tends_to_the_fresnel_curve(pieces):
    # Curvature growing linearly from the root: theta = phi (s/L)^2, x + i y = integral of
    # exp(i a s^2) with a = phi / L^2, i.e. sqrt(pi / 2a) (C + i S)(L sqrt(2a / pi)). Weights
    # i + 1/2 put theta exactly on that parabola at every corner; between corners the linear
    # interpolant is within phi / (4 N^2) of it, so the tip is within L phi / (4 N^2).
    length_m, tip_angle_rad = 0.1, 2.0
    curve = bending_curve(length_m, tip_angle_rad, np.arange(pieces) + 0.5, n_points=pieces + 1)
    np.testing.assert_allclose(curve.theta_rad, tip_angle_rad * (curve.s_m / length_m) ** 2,
                               rtol=0, atol=1e-14)
    a = tip_angle_rad / length_m**2
    fresnel_s, fresnel_c = fresnel(length_m * np.sqrt(2 * a / np.pi))
    scale = np.sqrt(np.pi / (2 * a))
    error = np.hypot(curve.tip_x_m - scale * fresnel_c, curve.tip_y_m - scale * fresnel_s)
    assert error < length_m * tip_angle_rad / (4 * pieces**2)


@pytest.mark.parametrize("profile", [(), (1.0, -0.5), (0.0, 0.0)])
def test_a_profile_without_positive_weight_is_refused(profile):
    with pytest.raises(ValueError, match="curvature_profile"):
        bending_curve(0.1, 1.0, profile)


# --- beam frequencies -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "mode, expected", [(1, 1.8751), (2, 4.6941), (3, 7.8548), (4, 10.9955), (5, 14.1372)]
)
def test_clamped_free_eigenvalues(mode, expected):
    beta_l = clamped_free_eigenvalue(mode)
    assert beta_l == pytest.approx(expected, abs=1e-4)
    assert np.cos(beta_l) * np.cosh(beta_l) == pytest.approx(-1.0, abs=1e-8)


def test_cantilever_frequency_formula():
    stiffness, mass_per_length, length_m = 5.06e-3, 0.297, 0.1
    expected = 1.8751**2 / (2 * np.pi) * np.sqrt(stiffness / (mass_per_length * length_m**4))
    assert cantilever_frequency_hz(stiffness, mass_per_length, length_m) == pytest.approx(
        expected, rel=1e-4
    )


def test_chain_modes_converge_to_euler_bernoulli():
    stiffness, mass_per_length, length_m = 5.06e-3, 0.297, 0.1
    errors = []
    for n in (10, 40):
        _, pieces = chain_geometry(length_m, n, "midpoint")
        masses = mass_per_length * pieces
        frequencies = chain_modes(length_m, stiffness, masses, masses * pieces**2 / 12, "midpoint")
        truth = [cantilever_frequency_hz(stiffness, mass_per_length, length_m, m) for m in (1, 2)]
        errors.append(np.abs(frequencies[:2] / truth - 1))
    assert np.all(errors[0] < 0.01)
    assert np.all(errors[1] < errors[0] / 8)  # second order


def test_chain_mode_of_single_pendulum_spring():
    # One joint at the root, one rigid piece: w^2 = k / (m (l/2)^2 + I).
    length_m, stiffness, mass, inertia = 0.1, 2e-3, 0.01, 1e-6
    (frequency,) = chain_modes(length_m, stiffness, [mass], [inertia], "ends")
    k = stiffness / length_m
    assert frequency == pytest.approx(
        np.sqrt(k / (mass * (length_m / 2) ** 2 + inertia)) / (2 * np.pi)
    )


# --- damped oscillator ----------------------------------------------------------------------


@pytest.mark.parametrize("damping_ratio", [0.0, 0.05, 0.3, 1.0, 2.0])
def test_damped_oscillator_satisfies_its_ode(damping_ratio):
    t = np.linspace(0, 2, 20001)
    frequency_hz = 3.0
    response = damped_oscillator(t, frequency_hz, damping_ratio, 0.01, 0.2)
    w_n = 2 * np.pi * frequency_hz
    acceleration = np.gradient(response.velocity_m_per_s, t, edge_order=2)
    residual = acceleration + 2 * damping_ratio * w_n * response.velocity_m_per_s
    residual += w_n**2 * response.displacement_m
    assert np.max(np.abs(residual[5:-5])) < 1e-4 * w_n**2 * 0.05
    np.testing.assert_allclose(
        np.gradient(response.displacement_m, t, edge_order=2)[5:-5],
        response.velocity_m_per_s[5:-5],
        atol=1e-5,
    )
    assert response.displacement_m[0] == pytest.approx(0.01)
    assert response.velocity_m_per_s[0] == pytest.approx(0.2)
    assert np.all(np.abs(response.displacement_m) <= response.envelope_m + 1e-15)


def test_logarithmic_decrement_matches_successive_peaks():
    damping_ratio = 0.08
    t = np.linspace(0, 3, 300001)
    x = damped_oscillator(t, 2.0, damping_ratio, 1.0).displacement_m
    peaks = np.flatnonzero((x[1:-1] > x[:-2]) & (x[1:-1] > x[2:])) + 1
    measured = np.log(x[peaks[0]] / x[peaks[1]])
    assert measured == pytest.approx(logarithmic_decrement(damping_ratio), rel=1e-6)
    assert damping_ratio_from_decrement(measured) == pytest.approx(damping_ratio, rel=1e-6)


@pytest.mark.parametrize("sample_hz", [120, 240])
@pytest.mark.parametrize("damping_ratio", [0.0, 0.02, 0.1, 0.3])
def test_free_vibration_estimate_recovers_an_exact_oscillator(sample_hz, damping_ratio):
    """The benches' estimate (softsim.bench.measurements), sampled at a solver step, with the
    rest position offset and over a record that is no whole number of cycles: the damped
    frequency and the ratio both to 1e-6 (counting crossings about the mean read ratio 0.1's
    frequency 1 % low)."""
    from softsim.bench.measurements import fitted_first_mode

    t = np.arange(1, int(1.37 * sample_hz) + 1) / sample_hz
    x = damped_oscillator(t, 7.3, damping_ratio, 1.0).displacement_m + 0.01
    frequency_hz, measured_ratio = fitted_first_mode(t, x)
    assert frequency_hz == pytest.approx(7.3 * math.sqrt(1 - damping_ratio**2), rel=1e-6)
    assert measured_ratio == pytest.approx(damping_ratio, rel=1e-6, abs=1e-9)


def test_a_signal_that_does_not_oscillate_has_no_fitted_mode():
    from softsim.bench.measurements import fitted_first_mode

    t = np.linspace(0, 1, 240)
    assert all(math.isnan(v) for v in fitted_first_mode(t, np.exp(-5 * t)))


# --- discrete chain statics -----------------------------------------------------------------


@pytest.mark.parametrize("n_segments", [5, 10, 20])
def test_chain_small_deflection_errors_match_design_claims(n_segments):
    alpha = 1e-5
    linear_tip = alpha / 3
    midpoint = chain_statics_tip(alpha, n_segments, "midpoint").tip_y_m / linear_tip - 1
    ends = chain_statics_tip(alpha, n_segments, "ends").tip_y_m / linear_tip - 1
    # Exact small-deflection sums: midpoint -1/(4 N^2); ends (N+1)(2N+1)/(2N^2) - 1 ~ 1.5/N.
    assert midpoint == pytest.approx(-1 / (4 * n_segments**2), rel=1e-3)
    assert ends == pytest.approx(1.5 / n_segments + 0.5 / n_segments**2, rel=1e-3)


def test_chain_geometry_conventions():
    joints, pieces = chain_geometry(1.0, 4, "midpoint")
    np.testing.assert_allclose(joints, [0.125, 0.375, 0.625, 0.875])
    np.testing.assert_allclose(pieces, [0.25, 0.25, 0.25, 0.125])
    joints, pieces = chain_geometry(1.0, 4, "ends")
    np.testing.assert_allclose(joints, [0.0, 0.25, 0.5, 0.75])
    np.testing.assert_allclose(pieces, [0.25] * 4)


@pytest.mark.parametrize("placement", CHAIN_PLACEMENTS)
def test_chain_curve_is_inextensible(placement):
    chain = chain_statics_tip(2.0, 8, placement)
    assert np.hypot(np.diff(chain.x_m), np.diff(chain.y_m)).sum() == pytest.approx(1.0)


def test_chain_converges_to_elastica_at_second_order_with_midpoint_joints():
    truth = elastica_tip_load(1.0)
    n_coarse, n_fine = 5, 40
    error_coarse = tip_distance(chain_statics_tip(1.0, n_coarse, "midpoint"), truth)
    error_fine = tip_distance(chain_statics_tip(1.0, n_fine, "midpoint"), truth)
    slope = np.log(error_fine / error_coarse) / np.log(n_fine / n_coarse)
    assert -2.3 < slope < -1.7


def test_chain_converges_at_first_order_with_end_joints():
    truth = elastica_tip_load(1.0)
    errors = [tip_distance(chain_statics_tip(1.0, n, "ends"), truth) for n in (5, 40)]
    slope = np.log(errors[1] / errors[0]) / np.log(8)
    assert -1.2 < slope < -0.8


@pytest.mark.parametrize("alpha, limit_percent", [(1.0, 0.1), (2.0, 0.2), (5.0, 0.35)])
def test_chain_n10_midpoint_tip_error_as_in_design_notes(alpha, limit_percent):
    # DESIGN.md: 0.08 / 0.15 / 0.29 % at alpha 1 / 2 / 5 for N = 10, midpoint joints.
    error = tip_distance(chain_statics_tip(alpha, 10, "midpoint"), elastica_tip_load(alpha))
    assert 100 * error < limit_percent


def test_chain_follows_elastica_at_large_load():
    error = tip_distance(chain_statics_tip(10.0, 40, "midpoint"), elastica_tip_load(10.0))
    assert error < 1e-3
