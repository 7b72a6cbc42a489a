"""Analytic reference answers that the simulator is held against.

Pure functions in SI units, computed from the governing equations (never numbers copied from a
run). Benches and ``tests/validation/`` compare softsim's soft-joint chain with them:

- ``elastica_tip_load``: large-deflection cantilever under a fixed-direction tip force (the
  elastica), solved by shooting; ``elastica_tip_load_physical`` scales it to a finger.
- ``bending_curve``: a finger bent by pressure, its rest curvature spread over its segments by
  the channel's curvature profile; ``uniform_bending_arc``, the uniform profile, is a circular
  arc.
- ``cantilever_frequency_hz``: Euler-Bernoulli clamped-free bending frequencies.
- ``damped_oscillator``, ``logarithmic_decrement``, ``damping_ratio_from_decrement``: the free
  response of a linear damped oscillator.
- ``chain_statics_tip``, ``chain_modes``: the exact statics and linearised natural frequencies of
  the *discrete* model itself (N rigid segments joined by torsional springs k = EI/ds), which
  separate discretisation error from time-integration error.

Geometry convention: the beam is clamped at the origin along +x and bends in the x-y plane; the
tip force points along +y (perpendicular to the unbent beam and fixed in direction).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import eigh
from scipy.optimize import brentq, root

_ODE_TOLERANCE = 1e-12
_EQUILIBRIUM_TOLERANCE = 1e-11  # max |dU/dq| / k (rad) accepted as static equilibrium
CHAIN_PLACEMENTS = ("midpoint", "ends")


@dataclass(frozen=True)
class PlanarCurve:
    """A planar beam centreline: arc length s (m), position (x, y) (m), tangent angle (rad)."""

    s_m: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    theta_rad: np.ndarray

    @property
    def tip_x_m(self) -> float:
        """Tip x position (m)."""
        return float(self.x_m[-1])

    @property
    def tip_y_m(self) -> float:
        """Tip y position (m)."""
        return float(self.y_m[-1])

    @property
    def tip_angle_rad(self) -> float:
        """Tangent angle at the tip (rad), measured from +x towards +y."""
        return float(self.theta_rad[-1])


@dataclass(frozen=True)
class ElasticaSolution(PlanarCurve):
    """The elastica of a cantilever under a fixed-direction tip load ``alpha = P L^2 / EI``."""

    alpha: float
    length_m: float

    @property
    def tip_x_over_length(self) -> float:
        """Tip x position divided by the beam length."""
        return self.tip_x_m / self.length_m

    @property
    def tip_y_over_length(self) -> float:
        """Tip deflection (along the load) divided by the beam length."""
        return self.tip_y_m / self.length_m


def _elastica_rhs(alpha: float):
    """Right-hand side of theta'' = -alpha cos(theta), x' = cos(theta), y' = sin(theta)."""

    def rhs(_s, state):
        """d/ds of (theta, theta', x, y)."""
        theta, curvature = state[0], state[1]
        return [curvature, -alpha * np.cos(theta), np.cos(theta), np.sin(theta)]

    return rhs


def _root_crossing_length(alpha: float, tip_angle_rad: float, max_length: float) -> float:
    """Arc length from the tip back to where theta first reaches 0, for a given tip angle.

    Integrates from the free tip (theta = tip angle, theta' = 0) towards the root. Returns
    ``max_length`` when theta does not reach 0 within it.
    """

    def reaches_zero(_s, state):
        """Event: theta crosses 0."""
        return state[0]

    reaches_zero.terminal = True
    reaches_zero.direction = -1
    solution = solve_ivp(
        _elastica_rhs(alpha),
        (0.0, -max_length),
        [tip_angle_rad, 0.0, 0.0, 0.0],
        method="DOP853",
        rtol=_ODE_TOLERANCE,
        atol=_ODE_TOLERANCE,
        events=reaches_zero,
    )
    if solution.t_events[0].size == 0:
        return max_length
    return float(-solution.t_events[0][0])


def elastica_tip_load(alpha: float, n_points: int = 201) -> ElasticaSolution:
    """Solve the unit-length elastica under a fixed-direction tip load along +y.

    theta'' = -alpha cos(theta) on s in [0, 1], theta(0) = 0 (clamped along +x), theta'(1) = 0
    (free tip), with alpha = P L^2 / EI. Shooting from the tip: for a trial tip angle phi the
    arc length back to theta = 0 grows monotonically from 0 (phi -> 0) to infinity
    (phi -> pi/2), so brentq finds the unique phi where it equals 1. That is the fundamental
    (inflection-free) branch, continuous from alpha = 0; it is robust for alpha up to ~1e3
    (the tip angle is then within 1e-13 of pi/2).
    Negative alpha mirrors the solution in y. Returns the curve at ``n_points`` equally spaced
    arc lengths; x, y and s are in units of L (``length_m`` = 1).
    """
    if not np.isfinite(alpha):
        raise ValueError(f"alpha must be finite, got {alpha}")
    if n_points < 2:
        raise ValueError(f"n_points must be >= 2, got {n_points}")
    sign = 1.0 if alpha >= 0 else -1.0
    magnitude = abs(float(alpha))
    s = np.linspace(0.0, 1.0, n_points)
    if magnitude == 0.0:
        zeros = np.zeros(n_points)
        return ElasticaSolution(s, s.copy(), zeros, zeros.copy(), alpha=float(alpha), length_m=1.0)

    max_length = 2.0
    tip_angle = brentq(
        lambda phi: _root_crossing_length(magnitude, phi, max_length) - 1.0,
        1e-3 * min(magnitude, 1.0) / 2.0,
        np.pi / 2.0 - 1e-14,
        xtol=1e-15,
        rtol=4 * np.finfo(float).eps,
    )
    curve = solve_ivp(
        _elastica_rhs(magnitude),
        (1.0, 0.0),
        [tip_angle, 0.0, 0.0, 0.0],
        method="DOP853",
        rtol=_ODE_TOLERANCE,
        atol=_ODE_TOLERANCE,
        t_eval=s[::-1],
    )
    theta = curve.y[0][::-1]
    # The backward pass gives positions relative to the tip; shift so the root is at the origin.
    x = curve.y[2][::-1] - curve.y[2][-1]
    y = curve.y[3][::-1] - curve.y[3][-1]
    return ElasticaSolution(s, x, sign * y, sign * theta, alpha=float(alpha), length_m=1.0)


def elastica_tip_load_physical(
    length_m: float, bending_stiffness_n_m2: float, tip_force_n: float, n_points: int = 201
) -> ElasticaSolution:
    """The elastica of a finger of length L (m), stiffness EI (N m^2), tip force P (N) along +y.

    Scales the unit solution of ``elastica_tip_load(P L^2 / EI)``; positions come back in m.
    """
    if length_m <= 0 or bending_stiffness_n_m2 <= 0:
        raise ValueError("length_m and bending_stiffness_n_m2 must be > 0")
    unit = elastica_tip_load(tip_force_n * length_m**2 / bending_stiffness_n_m2, n_points)
    return ElasticaSolution(
        unit.s_m * length_m,
        unit.x_m * length_m,
        unit.y_m * length_m,
        unit.theta_rad,
        alpha=unit.alpha,
        length_m=float(length_m),
    )


def uniform_bending_arc(length_m: float, tip_angle_rad: float, n_points: int = 101) -> PlanarCurve:
    """A beam of length L bent uniformly through ``tip_angle_rad``: a circular arc, the constant
    curvature profile of ``bending_curve``."""
    return bending_curve(length_m, tip_angle_rad, (1.0,), n_points)


def bending_curve(length_m: float, tip_angle_rad: float, curvature_profile=(1.0,),
                  n_points: int = 101) -> PlanarCurve:
    """A beam of length L bent through ``tip_angle_rad`` in all, its curvature constant on each
    of N equal pieces and in proportion to ``curvature_profile`` (N weights >= 0, as a
    description's channel gives them; one weight: a circular arc).

    Piece i bends uniformly through phi_i = tip angle w_i / sum(w), so theta(s) is piecewise
    linear and each piece is a circular arc; x = integral of cos theta, y = integral of sin theta,
    exactly, arc by arc. Clamped at the origin along +x, bending towards +y for positive angles.
    """
    if length_m <= 0:
        raise ValueError(f"length_m must be > 0, got {length_m}")
    if n_points < 2:
        raise ValueError(f"n_points must be >= 2, got {n_points}")
    weights = np.asarray(curvature_profile, dtype=float)
    if weights.ndim != 1 or weights.size < 1 or np.any(weights < 0) or not weights.sum() > 0:
        raise ValueError(
            f"curvature_profile must be weights >= 0, not all 0, got {curvature_profile}")
    piece_m = length_m / weights.size
    piece_bend_rad = tip_angle_rad * weights / weights.sum()
    start_angle_rad = np.concatenate([[0.0], np.cumsum(piece_bend_rad)[:-1]])
    chords = _rotated(_arc_offset(piece_m, piece_bend_rad), start_angle_rad)
    start_xy = np.concatenate([[[0.0, 0.0]], np.cumsum(chords, axis=0)[:-1]])
    s = np.linspace(0.0, length_m, n_points)
    piece = np.minimum((s / piece_m).astype(int), weights.size - 1)
    along_m = s - piece * piece_m
    bend = piece_bend_rad[piece] * along_m / piece_m
    xy = start_xy[piece] + _rotated(_arc_offset(along_m, bend), start_angle_rad[piece])
    return PlanarCurve(s, xy[:, 0], xy[:, 1], start_angle_rad[piece] + bend)


def _arc_offset(length_m, bend_rad) -> np.ndarray:
    """End point (x, y) of a circular arc of ``length_m`` from the origin along +x, bent through
    ``bend_rad`` towards +y: L (sin t / t, (1 - cos t) / t), with sinc so that t -> 0 needs no
    special case. Broadcasts; returns shape (..., 2)."""
    # sin(t)/t = sinc(t/pi); (1 - cos t)/t = sin(t/2) sinc(t/(2 pi)).
    x = length_m * np.sinc(bend_rad / np.pi)
    y = length_m * np.sin(bend_rad / 2.0) * np.sinc(bend_rad / (2.0 * np.pi))
    return np.stack(np.broadcast_arrays(x, y), axis=-1)


def _rotated(xy: np.ndarray, angle_rad) -> np.ndarray:
    """Vectors (..., 2) rotated by ``angle_rad`` (broadcast) about the origin."""
    cos, sin = np.cos(angle_rad), np.sin(angle_rad)
    x, y = xy[..., 0], xy[..., 1]
    return np.stack([cos * x - sin * y, sin * x + cos * y], axis=-1)


def clamped_free_eigenvalue(mode: int) -> float:
    """beta_n L of a clamped-free Euler-Bernoulli beam: the n-th root of cos(x) cosh(x) = -1.

    Solved by brentq near the asymptote (n - 1/2) pi, in the overflow-free form
    cos(x) + 1/cosh(x) = 0 (1.8751, 4.6941, 7.8548, ...).
    """
    if mode < 1:
        raise ValueError(f"mode must be >= 1, got {mode}")
    guess = (mode - 0.5) * np.pi
    return brentq(lambda x: np.cos(x) + 1.0 / np.cosh(x), guess - 0.5, guess + 0.5, xtol=1e-15)


def cantilever_frequency_hz(
    bending_stiffness_n_m2: float, mass_per_length_kg_per_m: float, length_m: float, mode: int = 1
) -> float:
    """Natural frequency (Hz) of bending mode ``mode`` of a clamped-free Euler-Bernoulli beam.

    f_n = (beta_n L)^2 / (2 pi L^2) sqrt(EI / (rho A)).
    """
    if bending_stiffness_n_m2 <= 0 or mass_per_length_kg_per_m <= 0 or length_m <= 0:
        raise ValueError("stiffness, mass per length and length must all be > 0")
    beta_l = clamped_free_eigenvalue(mode)
    return (
        beta_l**2
        / (2.0 * np.pi * length_m**2)
        * np.sqrt(bending_stiffness_n_m2 / mass_per_length_kg_per_m)
    )


@dataclass(frozen=True)
class DampedResponse:
    """Free response of a linear damped oscillator sampled at ``time_s``.

    ``envelope_m`` bounds |displacement|: A exp(-zeta w_n t) when underdamped; for zeta >= 1
    (no oscillation) it is |displacement| itself.
    """

    time_s: np.ndarray
    displacement_m: np.ndarray
    velocity_m_per_s: np.ndarray
    envelope_m: np.ndarray


def damped_oscillator(
    time_s,
    natural_frequency_hz: float,
    damping_ratio: float,
    initial_displacement_m: float,
    initial_velocity_m_per_s: float = 0.0,
) -> DampedResponse:
    """Exact free response of x'' + 2 zeta w_n x' + w_n^2 x = 0 from (x0, v0) at t = 0.

    Units are nominal: a rotational oscillator gives rad and rad/s in the same fields.
    Handles under-, critically and overdamped cases (damping_ratio >= 0).
    """
    if natural_frequency_hz <= 0:
        raise ValueError(f"natural_frequency_hz must be > 0, got {natural_frequency_hz}")
    if damping_ratio < 0:
        raise ValueError(f"damping_ratio must be >= 0, got {damping_ratio}")
    t = np.asarray(time_s, dtype=float)
    w_n = 2.0 * np.pi * natural_frequency_hz
    x0, v0 = float(initial_displacement_m), float(initial_velocity_m_per_s)
    decay = np.exp(-damping_ratio * w_n * t)
    if damping_ratio < 1.0:
        w_d = w_n * np.sqrt(1.0 - damping_ratio**2)
        b = (v0 + damping_ratio * w_n * x0) / w_d
        cos, sin = np.cos(w_d * t), np.sin(w_d * t)
        x = decay * (x0 * cos + b * sin)
        decay_rate = damping_ratio * w_n
        v = decay * ((b * w_d - decay_rate * x0) * cos - (x0 * w_d + decay_rate * b) * sin)
        envelope = np.hypot(x0, b) * decay
    elif damping_ratio == 1.0:
        b = v0 + w_n * x0
        x = decay * (x0 + b * t)
        v = decay * (b - w_n * (x0 + b * t))
        envelope = np.abs(x)
    else:
        root_term = w_n * np.sqrt(damping_ratio**2 - 1.0)
        r1, r2 = -damping_ratio * w_n + root_term, -damping_ratio * w_n - root_term
        c1 = (v0 - r2 * x0) / (r1 - r2)
        c2 = x0 - c1
        x = c1 * np.exp(r1 * t) + c2 * np.exp(r2 * t)
        v = c1 * r1 * np.exp(r1 * t) + c2 * r2 * np.exp(r2 * t)
        envelope = np.abs(x)
    return DampedResponse(t, x, v, envelope)


def logarithmic_decrement(damping_ratio: float) -> float:
    """Log of the ratio of successive peaks of a free vibration: 2 pi z / sqrt(1 - z^2)."""
    if not 0 <= damping_ratio < 1:
        raise ValueError(f"damping_ratio must be in [0, 1), got {damping_ratio}")
    return 2.0 * np.pi * damping_ratio / np.sqrt(1.0 - damping_ratio**2)


def damping_ratio_from_decrement(decrement: float) -> float:
    """Damping ratio from a measured logarithmic decrement: delta / sqrt(4 pi^2 + delta^2)."""
    if decrement < 0:
        raise ValueError(f"decrement must be >= 0, got {decrement}")
    return decrement / np.sqrt(4.0 * np.pi**2 + decrement**2)


def chain_geometry(length_m: float, n_segments: int, placement: str):
    """Joint positions and rigid piece lengths (m) of the discrete chain.

    ds = L / N. ``midpoint``: joints at (i + 1/2) ds, i = 0..N-1, so a rigid root piece of
    ds/2, N-1 pieces of ds and a last piece of ds/2. ``ends``: joints at i ds, N pieces of ds.
    Returns (joint_x_m of shape (N,), moving_piece_lengths_m of shape (N,)): piece j is the one
    that starts at joint j.
    """
    if placement not in CHAIN_PLACEMENTS:
        raise ValueError(f"placement must be one of {CHAIN_PLACEMENTS}, got {placement!r}")
    if n_segments < 1:
        raise ValueError(f"n_segments must be >= 1, got {n_segments}")
    ds = length_m / n_segments
    offset = 0.5 if placement == "midpoint" else 0.0
    joint_x = (np.arange(n_segments) + offset) * ds
    piece_lengths = np.diff(np.append(joint_x, length_m))
    return joint_x, piece_lengths


def _chain_equilibrium_residual(q, load_per_stiffness_per_m, piece_lengths):
    """Gradient of the chain's potential energy (divided by k) and its Hessian.

    U / k = sum q_i^2 / 2 - (P / k) y_tip, y_tip = sum_j l_j sin(phi_j), phi_j = sum_{i<=j} q_i.
    """
    phi = np.cumsum(q)
    moment_arm = np.cumsum((piece_lengths * np.cos(phi))[::-1])[::-1]
    gradient = q - load_per_stiffness_per_m * moment_arm
    lateral = np.cumsum((piece_lengths * np.sin(phi))[::-1])[::-1]
    index = np.arange(len(q))
    hessian = np.eye(len(q)) + load_per_stiffness_per_m * lateral[np.maximum.outer(index, index)]
    return gradient, hessian


def chain_statics_tip(
    alpha: float, n_segments: int, placement: str = "midpoint", max_load_step: float = 0.5
) -> PlanarCurve:
    """Exact static equilibrium of the unit-length discrete chain under a fixed-direction tip load.

    N rigid segments (ds = 1/N) joined by torsional springs k = EI/ds, clamped at the origin
    along +x, tip force along +y with alpha = P L^2 / EI (see ``chain_geometry`` for where the
    joints sit). The nonlinear equilibrium k q_i = P (x_tip - x_joint_i) is solved by Newton's
    method (scipy.optimize.root with the analytic Hessian), stepping the load up from 0 in steps
    of at most ``max_load_step`` so that it stays on the fundamental branch. Returns the chain's
    corner points (root, joints, tip) with the tangent angle of the piece leaving each point.
    """
    joint_x, piece_lengths = chain_geometry(1.0, n_segments, placement)
    ds = 1.0 / n_segments
    alpha_per_k = alpha * ds  # P / k in 1/m, with EI = L = 1
    q = np.zeros(n_segments)
    n_steps = max(1, int(np.ceil(abs(alpha) / max_load_step)))
    for load in np.linspace(alpha_per_k / n_steps, alpha_per_k, n_steps):
        solution = root(
            _chain_equilibrium_residual,
            q,
            args=(load, piece_lengths),
            jac=True,
            method="hybr",
            options={"xtol": 1e-13},
        )
        # hybr may stop at "no further improvement" at round-off level; judge by the residual.
        if not np.max(np.abs(solution.fun)) < _EQUILIBRIUM_TOLERANCE:
            raise RuntimeError(f"chain equilibrium did not converge: {solution.message}")
        q = solution.x
    phi = np.cumsum(q)
    root_piece = joint_x[0]
    x = np.concatenate([[0.0, root_piece], root_piece + np.cumsum(piece_lengths * np.cos(phi))])
    y = np.concatenate([[0.0, 0.0], np.cumsum(piece_lengths * np.sin(phi))])
    theta = np.concatenate([[0.0], phi, [phi[-1]]])
    s = np.concatenate([[0.0], joint_x, [1.0]])
    if root_piece == 0.0:  # ends placement: the first joint sits at the root
        x, y, theta, s = x[1:], y[1:], theta[1:], s[1:]
    return PlanarCurve(s, x, y, theta)


def chain_modes(
    length_m: float,
    bending_stiffness_n_m2: float,
    piece_masses_kg,
    piece_inertias_kg_m2,
    placement: str = "midpoint",
) -> np.ndarray:
    """Linearised natural frequencies (Hz, ascending) of the discrete chain about straight.

    The chain has N = len(piece_masses_kg) joints with k = EI/ds (ds = L/N) placed as in
    ``chain_geometry``; moving piece j starts at joint j, has mass m_j with its centre of mass at
    its geometric middle and rotational inertia I_j about that centre (e.g. m l^2 / 12 for a
    slender piece). The clamped root piece carries no dynamics. Solves K v = w^2 M(0) v.
    """
    masses = np.asarray(piece_masses_kg, dtype=float)
    inertias = np.asarray(piece_inertias_kg_m2, dtype=float)
    if masses.ndim != 1 or masses.shape != inertias.shape or masses.size < 1:
        raise ValueError("piece_masses_kg and piece_inertias_kg_m2 must be equal-length 1-D arrays")
    n = masses.size
    joint_x, piece_lengths = chain_geometry(length_m, n, placement)
    centre_x = joint_x + piece_lengths / 2.0
    upstream = np.tril(np.ones((n, n)))  # upstream[j, i] = 1 when joint i moves piece j
    lever = upstream * (centre_x[:, None] - joint_x[None, :])
    mass_matrix = lever.T @ (masses[:, None] * lever) + upstream.T @ (inertias[:, None] * upstream)
    stiffness = bending_stiffness_n_m2 / (length_m / n) * np.eye(n)
    omega_squared = eigh(stiffness, mass_matrix, eigvals_only=True)
    return np.sqrt(omega_squared) / (2.0 * np.pi)
