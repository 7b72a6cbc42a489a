"""The stability grid: every integrator at the extremes of material, discretisation and step.

Each cell starts the finger from its static shape under a tip load (alpha = 0.5), releases it
and steps the channel to the cell's pressure, then runs for ``duration_s``. A cell is

- ``diverged`` when the guard stops it (with the guard's reason),
- ``inaccurate`` when it stays bounded but either runs the first bending mode more than 10 %
  off the chain's true frequency (the price of inertia scaling), or, where the true finger
  would have come to rest within the run (8 time constants of its first mode), the tip angle
  averaged over the last quarter is more than ``tolerance_deg`` from the calibrated free angle
  (statics do not depend on the integrator),
- ``stable`` otherwise,
- ``not run`` when ``rk4`` would need more than ``max_rk4_substeps`` substeps per step from the
  start (an undamped chain whose highest mode the step cannot follow; the reason gives the
  count); if its step doubling asks for more later, the guard reports it diverged.

Each cell also records the spectral radius of the naive explicit step (pybullet's own
integration of the linearised chain with springs and dampers as torques, true inertia): above 1,
theory says explicit springs (``euler``) must diverge there.

The grid varies one factor at a time around the realistic finger (E = 1 MPa, 10 segments,
1/240 s, damping ratio 0.1, density 1070 kg/m^3), plus the stiffest-lightest corner.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from softsim.bench.rig import FingerOverrides, FingerRig, finger_model
from softsim.physics.guard import Diverged
from softsim.physics.solver import INTEGRATORS, SolverSettings, explicit_spectral_radius


@dataclass(frozen=True)
class Cell:
    """One point of the grid (SI units)."""

    youngs_modulus_pa: float = 1e6
    segments: int = 10
    dt_s: float = 1 / 240
    damping_ratio: float = 0.1
    pressure_fraction: float = 1.0  # of the channel's maximum
    density_kg_m3: float = 1070.0


EXTREMES = {
    "youngs_modulus_pa": (1e4, 1e8),
    "segments": (2, 50),
    "dt_s": (1 / 60, 1 / 4000),
    "damping_ratio": (0.0, 1.0),
    "pressure_fraction": (0.0,),
    "density_kg_m3": (10.0, 1e5),
}


def grid() -> list[Cell]:
    """The realistic finger, each factor at its extremes with the others realistic, a corner."""
    base = Cell()
    cells = [base]
    for field, values in EXTREMES.items():
        cells += [replace(base, **{field: v}) for v in values]
    cells.append(CORNER)
    return cells


# The stiffest, finest, lightest, undamped finger: highest mode near 1.3e7 rad/s.
CORNER = Cell(youngs_modulus_pa=1e8, segments=50, damping_ratio=0.0, density_kg_m3=10.0)
# rk4 cells needing more substeps per step than this are reported, not run; by default the
# solver's own budget, so every cell runs (the corner needs 2612; it takes under a minute).
MAX_RK4_SUBSTEPS = SolverSettings.rk4_max_substeps


@dataclass(frozen=True)
class CellResult:
    integrator: str
    youngs_modulus_pa: float
    segments: int
    dt_s: float
    damping_ratio: float
    pressure_fraction: float
    density_kg_m3: float
    explicit_spectral_radius: float
    verdict: str
    reason: str
    substeps: int  # per step at the end of the run (rk4 adapts them)
    tip_angle_error_deg: float
    wall_s: float

    def as_dict(self) -> dict:
        return asdict(self)


def run_cell(description: Path, integrator: str, cell: Cell, duration_s: float = 3.0,
             tolerance_deg: float = 2.0, max_rk4_substeps: int = MAX_RK4_SUBSTEPS,
             rk4_tolerance_rad: float = SolverSettings.rk4_tolerance_rad) -> CellResult:
    """Run one cell of the grid and classify it."""
    model = cell_model(description, cell)
    settings = SolverSettings(integrator=integrator, dt_s=cell.dt_s, rk4_max_substeps=max_rk4_substeps,
                              rk4_tolerance_rad=rk4_tolerance_rad)
    start = time.perf_counter()
    verdict, reason, error_deg, substeps = "stable", "", math.nan, settings.substeps
    with FingerRig(model, SolverSettings(integrator="euler", dt_s=cell.dt_s)) as rig:
        radius = explicit_spectral_radius(rig.solver._soft_mass_matrix(), rig.solver.stiffness,
                                          rig.solver.damping, cell.dt_s)
    try:
        with FingerRig(model, settings) as rig:
            solver = rig.solver
            if integrator == "rk4" and solver.rk4_substeps > max_rk4_substeps:
                substeps = solver.rk4_substeps
                raise _NotRun(f"needs {substeps} rk4 substeps per step")
            pressure = cell.pressure_fraction * float(solver.channels.max_pressure_pa[0])
            rig.bend_statically(0.5 * model.bending_stiffness_nm2 / model.length_m**2)
            solver.channels.set_pressure([pressure])
            target = float(solver.channels.tip_angles_rad()[0])
            steps = max(4, round(duration_s / cell.dt_s))
            angles = []
            for k in range(steps):
                solver.step()
                substeps = solver.rk4_substeps if integrator == "rk4" else settings.substeps
                if k >= 3 * steps // 4:
                    angles.append(rig.tip_angle_rad())
            error_deg = math.degrees(abs(float(np.mean(angles)) - target))
            true_hz = float(solver.true_first_frequency_hz[0])
            ratio = float(solver.first_frequency_hz[0]) / true_hz
            settles = cell.damping_ratio * 2 * math.pi * true_hz * duration_s > 8.0
            if abs(ratio - 1.0) > 0.1:
                verdict, reason = "inaccurate", f"first mode at {ratio:.2f} x its true frequency"
            elif settles and error_deg > tolerance_deg:
                verdict, reason = "inaccurate", f"mean tip angle {error_deg:.2f} deg from rest"
    except Diverged as diverged:
        verdict, reason = "diverged", diverged.detail
        if integrator == "rk4":
            substeps = solver.rk4_substeps  # where its step doubling stood when it stopped
    except _NotRun as not_run:
        verdict, reason = "not run", str(not_run)
    return CellResult(integrator=integrator, **asdict(cell), explicit_spectral_radius=radius,
                      verdict=verdict, reason=reason, substeps=substeps,
                      tip_angle_error_deg=error_deg, wall_s=time.perf_counter() - start)


def cell_model(description: Path, cell: Cell):
    """The description's first finger with the cell's material, segments and damping."""
    return finger_model(description, overrides=FingerOverrides(
        segments=cell.segments, youngs_modulus_pa=cell.youngs_modulus_pa,
        density_kg_m3=cell.density_kg_m3, damping_ratio=cell.damping_ratio))


class _NotRun(Exception):
    """A cell past the substep budget."""


def run_grid(description: Path, integrators=INTEGRATORS, duration_s: float = 3.0,
             max_rk4_substeps: int = MAX_RK4_SUBSTEPS,
             rk4_tolerance_rad: float = SolverSettings.rk4_tolerance_rad) -> list[CellResult]:
    """Every integrator over the whole grid."""
    return [run_cell(description, i, cell, duration_s, max_rk4_substeps=max_rk4_substeps,
                     rk4_tolerance_rad=rk4_tolerance_rad)
            for i in integrators for cell in grid()]
