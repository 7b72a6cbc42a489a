"""Pressure-to-bending maps: channel pressure (Pa) -> free tip bending angle of a finger (rad).

A map is a named model with its parameters. Every model passes through the origin (no pressure,
no bending), as a PneuNet finger does:

- ``polyN`` (N = 1..5): theta = sum_k c_k P^k, k = 1..N; parameters (c_1, ..., c_N) in rad/Pa^k.
- ``saturating``: theta = theta_max (1 - exp(-P / p_0)); parameters (theta_max rad, p_0 Pa).

Calibration files (written by ``softsim calibrate``, referenced from descriptions) are YAML
validated by :class:`CalibrationFile`: ``model`` and ``parameters`` are the map; the other fields
``softsim calibrate`` writes (residuals, uncertainty, provenance) are for people, and any other
field is an error (a misspelt ``paramters`` must not pass unnoticed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import Field, ValidationInfo, field_validator

from softsim.source import StrictModel, load_model

MAX_POLY_DEGREE = 5


def parameter_count(model: str) -> int:
    """How many parameters a model name takes; raises ValueError for an unknown model."""
    if model == "saturating":
        return 2
    if model.startswith("poly") and model[4:].isdigit() and 1 <= int(model[4:]) <= MAX_POLY_DEGREE:
        return int(model[4:])
    raise ValueError(
        f"unknown bending model {model!r}; expected poly1..poly{MAX_POLY_DEGREE} or saturating"
    )


MODELS = tuple(f"poly{n}" for n in range(1, MAX_POLY_DEGREE + 1)) + ("saturating",)


def evaluate(model: str, parameters, pressure_pa):
    """Tip bending angle (rad) of ``model`` with ``parameters`` at ``pressure_pa`` (array ok)."""
    if isinstance(pressure_pa, (float, int)):  # the solver's per-step call: plain floats
        if model == "saturating":
            theta_max, p0 = parameters
            return theta_max * -math.expm1(-pressure_pa / p0)
        return sum(c * pressure_pa ** (k + 1) for k, c in enumerate(parameters))
    p = np.asarray(pressure_pa, dtype=float)
    c = np.asarray(parameters, dtype=float)
    if model == "saturating":
        theta_max, p0 = c
        return theta_max * -np.expm1(-p / p0)
    powers = np.arange(1, len(c) + 1)
    return np.sum(c * p[..., None] ** powers, axis=-1)


@dataclass(frozen=True)
class BendingMap:
    """A validated pressure-to-bending map."""

    model: str
    parameters: tuple[float, ...]

    def __post_init__(self) -> None:
        expected = parameter_count(self.model)
        if len(self.parameters) != expected:
            raise ValueError(
                f"model {self.model} takes {expected} parameters, got {len(self.parameters)}"
            )
        if not all(np.isfinite(self.parameters)):
            raise ValueError("parameters must be finite numbers")
        if self.model == "saturating" and self.parameters[1] <= 0:
            raise ValueError("saturating model: p_0 must be > 0 Pa")

    def tip_angle_rad(self, pressure_pa):
        """Free tip bending angle (rad) at ``pressure_pa`` (scalar or array)."""
        return evaluate(self.model, self.parameters, pressure_pa)


class BendingMapFields(StrictModel):
    """A pressure-to-bending map as an input file writes it: a model name and its parameters."""

    model: str = Field(description=f"Bending model: one of {', '.join(MODELS)}.")
    parameters: tuple[float, ...] = Field(
        description="Model parameters (polyN: c_1..c_N in rad/Pa^k; saturating: theta_max rad, p_0 Pa)."
    )

    @field_validator("model")
    @classmethod
    def _known_model(cls, model: str) -> str:
        parameter_count(model)
        return model

    @field_validator("parameters")
    @classmethod
    def _fit_the_model(cls, parameters: tuple[float, ...], info: ValidationInfo) -> tuple[float, ...]:
        if "model" in info.data:  # absent when the model itself was refused
            BendingMap(info.data["model"], parameters)
        return parameters

    def bending_map(self) -> BendingMap:
        """The validated map."""
        return BendingMap(self.model, self.parameters)


Uncertain = Annotated[float, Field(allow_inf_nan=True)]
"""A standard error or interval bound: infinite when the data cannot pin the parameter down."""


class CalibrationFile(BendingMapFields):
    """A calibration file as ``softsim calibrate`` writes it; only ``model`` and ``parameters``
    are read by the simulator (see docs/calibration.md for the meaning of the rest)."""

    parameter_std: tuple[Uncertain, ...] | None = Field(None, description="Standard errors of the parameters.")
    parameter_ci95: tuple[tuple[Uncertain, Uncertain], ...] | None = Field(
        None, description="95 % confidence interval (low, high) of each parameter.")
    residual_rms_rad: float | None = Field(None, ge=0, description="RMS fit residual (rad).")
    residual_max_rad: float | None = Field(None, ge=0, description="Largest fit residual (rad).")
    n_points: int | None = Field(None, ge=0, description="Data points fitted.")
    aic: float | None = Field(None, description="Akaike information criterion of the fit.")
    bic: float | None = Field(None, description="Bayesian information criterion of the fit.")
    pressure_range_pa: tuple[float, float] | None = Field(None, description="Pressures the data spans (Pa).")
    source_data: str | None = Field(None, description="The data file the fit was made from.")
    provenance: str | None = Field(None, description="How the file was made.")


def load_calibration_file(path: str | Path) -> BendingMap:
    """The bending map of a calibration YAML file; any problem is a SoftsimError at its
    ``file:line:col``."""
    return load_model(CalibrationFile, path).bending_map()
