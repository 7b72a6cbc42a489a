"""Least-squares calibration of the pressure-to-bending map from bench or FEM data.

Fits each model of ``bending_map`` (all through the origin) to (pressure, free tip angle)
pairs: the polynomials by linear least squares on pressure scaled to [0, 1] (so that P^5 at
60 kPa does not ruin the conditioning), the saturating curve by ``scipy.optimize.least_squares``
started from a grid search over p_0 (for fixed p_0 the best theta_max is linear). Parameter
uncertainty is the usual Gauss-Newton covariance s^2 (J^T J)^-1 with s^2 = RSS / (n - k).
Model selection uses the Gaussian-likelihood information criteria
AIC = n ln(RSS/n) + 2k and BIC = n ln(RSS/n) + k ln n. n counts the points at non-zero pressure
only: every model is 0 at P = 0 whatever its parameters, so a zero-pressure row tells nothing
about them and, counted, would lend an exact interpolation degrees of freedom it does not have.

CSV files are UTF-8 (a byte-order mark, as Excel's "CSV UTF-8" writes, is dropped) with a header
row naming ``pressure_pa`` or ``pressure_kpa`` and ``tip_angle_rad`` or ``tip_angle_deg``; other
columns are ignored, blank lines and lines starting with ``#`` are skipped, a cell may be quoted
(``"10"``), and every data row has as many cells as the header. Bad cells are reported as
``file:line:col`` with the 1-based character column.
"""

from __future__ import annotations

import hashlib
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from scipy.stats import t as student_t

from softsim.atomic_file import write_atomically
from softsim.errors import Location, SoftsimError
from softsim.physics.bending_map import MODELS, BendingMap, evaluate, parameter_count
from softsim.source import read_text

CRITERIA = ("aic", "bic")
PRESSURE_COLUMNS = {"pressure_pa": 1.0, "pressure_kpa": 1e3}
ANGLE_COLUMNS = {"tip_angle_rad": 1.0, "tip_angle_deg": np.pi / 180.0}
_P0_GRID_DECADES = (-2.0, 2.0)  # grid search for p_0 spans these decades around max pressure
_P0_BOUNDS_DECADES = (-4.0, 4.0)


@dataclass(frozen=True)
class FitResult:
    """A fitted pressure-to-bending map with its residuals and parameter uncertainty."""

    model: str
    parameters: tuple[float, ...]
    parameter_std: tuple[float, ...]
    residual_rms_rad: float
    residual_max_rad: float
    aic: float
    bic: float
    n_points: int  # the points fitted: those at non-zero pressure
    pressure_range_pa: tuple[float, float]

    @property
    def degrees_of_freedom(self) -> int:
        """Points fitted (at non-zero pressure) minus fitted parameters."""
        return self.n_points - len(self.parameters)

    def bending_map(self) -> BendingMap:
        """The fitted map, ready for the simulator."""
        return BendingMap(self.model, self.parameters)

    def confidence_interval(self, level: float = 0.95) -> tuple[tuple[float, float], ...]:
        """Two-sided Student-t confidence interval (low, high) of each parameter."""
        half_width = float(student_t.ppf(0.5 + level / 2.0, self.degrees_of_freedom))
        return tuple(
            (value - half_width * std, value + half_width * std)
            for value, std in zip(self.parameters, self.parameter_std)
        )


def read_calibration_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read (pressure_pa, tip_angle_rad) arrays from a calibration CSV, converting kPa / deg.

    Raises SoftsimError at ``file:line:col`` for a missing file, one that is not UTF-8, an empty
    file, missing or ambiguous columns, a row with fewer or more cells than the header, a cell
    that is not a finite number, or a negative pressure.
    """
    path = Path(path)
    rows = [
        (number, line)
        for number, line in enumerate(read_text(path).splitlines(), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not rows:
        raise SoftsimError("empty CSV: expected a header row and data rows", Location(path, 1, 1))
    header_line, header_text = rows[0]
    header = [name for name, _ in _split_cells(header_text)]
    pressure_index, pressure_scale = _find_column(header, PRESSURE_COLUMNS, path, header_line)
    angle_index, angle_scale = _find_column(header, ANGLE_COLUMNS, path, header_line)
    if len(rows) == 1:
        raise SoftsimError("no data rows after the header", Location(path, header_line, 1))

    pressure_pa, tip_angle_rad = [], []
    for line_number, line in rows[1:]:
        cells = _row_cells(line, len(header), path, line_number)
        pressure = _number_cell(cells, pressure_index, header, path, line_number)
        angle = _number_cell(cells, angle_index, header, path, line_number)
        if pressure < 0:
            raise SoftsimError(
                f"pressure must be >= 0, got {cells[pressure_index][0]!r}",
                Location(path, line_number, cells[pressure_index][1]),
                header[pressure_index],
            )
        pressure_pa.append(pressure * pressure_scale)
        tip_angle_rad.append(angle * angle_scale)
    return np.array(pressure_pa), np.array(tip_angle_rad)


def _split_cells(line: str) -> list[tuple[str, int]]:
    """Comma-separated cells of a line, stripped and unquoted (``"10"`` is ``10``), each with the
    1-based column where its text starts."""
    cells, start = [], 0
    for raw in line.split(","):
        stripped = raw.strip()
        column = start + len(raw) - len(raw.lstrip()) + 1
        if len(stripped) >= 2 and stripped[0] == stripped[-1] == '"':
            stripped, column = stripped[1:-1].strip(), column + 1
        cells.append((stripped, column))
        start += len(raw) + 1
    return cells


def _row_cells(line: str, header_cells: int, path: Path, line_number: int) -> list[tuple[str, int]]:
    """The cells of a data row, which must be as many as the header's; an error points at the end
    of a short row or at the first cell too many."""
    cells = _split_cells(line)
    if len(cells) != header_cells:
        column = len(line) + 1 if len(cells) < header_cells else cells[header_cells][1]
        raise SoftsimError(
            f"row has {len(cells)} cell{'s' if len(cells) > 1 else ''}, the header has {header_cells}",
            Location(path, line_number, column),
        )
    return cells


def _find_column(header, accepted: dict[str, float], path: Path, line: int) -> tuple[int, float]:
    """Index and SI scale factor of the one header column among ``accepted`` names."""
    found = [(i, name) for i, name in enumerate(header) if name in accepted]
    names = " or ".join(accepted)
    if not found:
        raise SoftsimError(
            f"missing column: expected {names} in header {','.join(header)!r}",
            Location(path, line, 1),
        )
    if len(found) > 1:
        raise SoftsimError(
            f"ambiguous columns: give exactly one of {names}", Location(path, line, 1)
        )
    index, name = found[0]
    return index, accepted[name]


def _number_cell(cells, index: int, header, path: Path, line_number: int) -> float:
    """The finite float in cell ``index`` of a data row, or a SoftsimError pointing at it."""
    text, column = cells[index]
    try:
        value = float(text)
    except ValueError:
        raise SoftsimError(
            f"not a number {text!r}", Location(path, line_number, column), header[index]
        ) from None
    if not np.isfinite(value):
        raise SoftsimError(
            f"not a finite number {text!r}", Location(path, line_number, column), header[index]
        )
    return value


def _information_criteria(rss: float, n: int, k: int, angle_scale: float) -> tuple[float, float]:
    """(AIC, BIC) of a Gaussian least-squares fit; RSS is floored at round-off level."""
    floor = n * (np.finfo(float).eps * max(angle_scale, 1e-300)) ** 2
    log_likelihood_term = n * np.log(max(rss, floor) / n)
    return log_likelihood_term + 2 * k, log_likelihood_term + k * np.log(n)


def _covariance_std(jacobian: np.ndarray, rss: float, dof: int) -> np.ndarray:
    """Standard errors sqrt(diag(s^2 (J^T J)^-1)); inf where J^T J is singular."""
    k = jacobian.shape[1]
    _, singular_values, vt = np.linalg.svd(jacobian, full_matrices=False)
    if singular_values[-1] <= singular_values[0] * k * np.finfo(float).eps:
        return np.full(k, np.inf)
    covariance = (vt.T / singular_values**2) @ vt * (rss / dof)
    return np.sqrt(np.diag(covariance))


def _fit_polynomial(pressure_pa, tip_angle_rad, degree: int, pressure_scale_pa: float):
    """Linear least squares of theta = sum c_k P^k; returns (parameters, std)."""
    scaled = pressure_pa / pressure_scale_pa
    design = scaled[:, None] ** np.arange(1, degree + 1)
    coefficients, *_ = np.linalg.lstsq(design, tip_angle_rad, rcond=None)
    # One refinement step against round-off (exact data should come back to ~1e-12).
    correction, *_ = np.linalg.lstsq(design, tip_angle_rad - design @ coefficients, rcond=None)
    coefficients = coefficients + correction
    residual = tip_angle_rad - design @ coefficients
    std = _covariance_std(design, float(residual @ residual), len(pressure_pa) - degree)
    unscale = pressure_scale_pa ** -np.arange(1, degree + 1.0)
    return coefficients * unscale, std * unscale


def _fit_saturating(pressure_pa, tip_angle_rad, pressure_scale_pa: float):
    """Nonlinear least squares of theta = theta_max (1 - exp(-P/p_0)); returns (params, std)."""
    scaled = pressure_pa / pressure_scale_pa

    def shape(p0_scaled):
        """The unit-amplitude curve 1 - exp(-P/p_0) at the scaled pressures."""
        return -np.expm1(-scaled / p0_scaled)

    def best_amplitude(p0_scaled):
        """theta_max minimising the residual for a fixed p_0 (linear least squares)."""
        basis = shape(p0_scaled)
        norm = basis @ basis
        return (basis @ tip_angle_rad) / norm if norm > 0 else 0.0

    def residual(params):
        """Model minus data (rad) for (theta_max, scaled p_0)."""
        return params[0] * shape(params[1]) - tip_angle_rad

    def jacobian(params):
        """d residual / d (theta_max, scaled p_0)."""
        theta_max, p0 = params
        d_theta_max = shape(p0)
        d_p0 = -theta_max * scaled / p0**2 * np.exp(-scaled / p0)
        return np.column_stack([d_theta_max, d_p0])

    grid = np.logspace(*_P0_GRID_DECADES, 81)
    costs = [np.sum(residual((best_amplitude(p0), p0)) ** 2) for p0 in grid]
    p0_start = grid[int(np.argmin(costs))]
    low, high = 10.0 ** np.array(_P0_BOUNDS_DECADES)
    solution = least_squares(
        residual,
        [best_amplitude(p0_start), p0_start],
        jac=jacobian,
        bounds=([-np.inf, low], [np.inf, high]),
        x_scale="jac",
        xtol=1e-15,
        ftol=1e-15,
        gtol=1e-15,
        max_nfev=2000,
    )
    theta_max, p0_scaled = solution.x
    rss = float(residual(solution.x) @ residual(solution.x))
    std = _covariance_std(jacobian(solution.x), rss, len(pressure_pa) - 2)
    scale = np.array([1.0, pressure_scale_pa])
    return np.array([theta_max, p0_scaled]) * scale, std * scale


def _check_data(pressure_pa, tip_angle_rad) -> tuple[np.ndarray, np.ndarray]:
    """Validated float arrays of equal length with finite values and non-negative pressure."""
    pressure = np.asarray(pressure_pa, dtype=float)
    angle = np.asarray(tip_angle_rad, dtype=float)
    if pressure.ndim != 1 or pressure.shape != angle.shape:
        raise SoftsimError("pressure and tip angle must be 1-D arrays of equal length")
    if not (np.all(np.isfinite(pressure)) and np.all(np.isfinite(angle))):
        raise SoftsimError("pressure and tip angle must be finite numbers")
    if np.any(pressure < 0):
        raise SoftsimError("pressure must be >= 0 Pa", field_path="pressure_pa")
    if pressure.size < 2:
        raise SoftsimError(f"need at least 2 data points, got {pressure.size}")
    return pressure, angle


def _supports(pressure: np.ndarray, model: str) -> str | None:
    """Why the data cannot support ``model`` (None when it can), counting only the points at
    non-zero pressure: a zero-pressure row is 0 under every model, whatever its parameters."""
    k = parameter_count(model)
    nonzero = pressure[pressure > 0]
    if nonzero.size < k + 1:
        zero_rows = pressure.size - nonzero.size
        unused = (f" ({zero_rows} row{'s' if zero_rows > 1 else ''} at zero pressure left out: "
                  "every model is 0 there, whatever its parameters)" if zero_rows else "")
        return (
            f"{model} has {k} parameter{'s' if k > 1 else ''}: it needs at least {k + 1} data "
            f"points at non-zero pressure (one more than parameters, to estimate uncertainty), "
            f"got {nonzero.size}{unused}"
        )
    distinct = np.unique(nonzero).size
    if distinct < k:
        return f"{model} needs at least {k} distinct non-zero pressures, got {distinct}"
    return None


def fit(pressure_pa, tip_angle_rad, model: str) -> FitResult:
    """Least-squares fit of one bending model (through the origin) to the data.

    The fit and its statistics rest on the points at non-zero pressure (rows at P = 0 add the
    same constant to every model's residual sum and no information); ``pressure_range_pa`` spans
    all the data. Raises SoftsimError (field ``model``) for an unknown model or one with too many
    parameters for the data.
    """
    pressure, angle = _check_data(pressure_pa, tip_angle_rad)
    if model not in MODELS:
        raise SoftsimError(
            f"unknown model {model!r}; expected one of {', '.join(MODELS)}", field_path="model"
        )
    reason = _supports(pressure, model)
    if reason:
        raise SoftsimError(reason, field_path="model")
    pressure_range_pa = (float(pressure.min()), float(pressure.max()))
    fitted = pressure > 0
    pressure, angle = pressure[fitted], angle[fitted]
    pressure_scale_pa = float(pressure.max())
    if model == "saturating":
        parameters, std = _fit_saturating(pressure, angle, pressure_scale_pa)
    else:
        degree = parameter_count(model)
        parameters, std = _fit_polynomial(pressure, angle, degree, pressure_scale_pa)
    residual = evaluate(model, parameters, pressure) - angle
    rss = float(residual @ residual)
    aic, bic = _information_criteria(
        rss, pressure.size, len(parameters), float(np.max(np.abs(angle)))
    )
    return FitResult(
        model=model,
        parameters=tuple(float(x) for x in parameters),
        parameter_std=tuple(float(x) for x in std),
        residual_rms_rad=float(np.sqrt(rss / pressure.size)),
        residual_max_rad=float(np.max(np.abs(residual))),
        aic=float(aic),
        bic=float(bic),
        n_points=int(pressure.size),
        pressure_range_pa=pressure_range_pa,
    )


def fit_all(pressure_pa, tip_angle_rad) -> dict[str, FitResult]:
    """Fit every model the data can support (more points at non-zero pressure than
    parameters), keyed by name."""
    pressure, angle = _check_data(pressure_pa, tip_angle_rad)
    supported = [model for model in MODELS if _supports(pressure, model) is None]
    if not supported:
        raise SoftsimError(_supports(pressure, "poly1"), field_path="model")
    return {model: fit(pressure, angle, model) for model in supported}


def select_best(candidates: dict[str, FitResult], criterion: str = "aic") -> FitResult:
    """The candidate with the lowest AIC or BIC (ties go to the fewer parameters)."""
    if criterion not in CRITERIA:
        raise SoftsimError(
            f"unknown criterion {criterion!r}; expected aic or bic", field_path="criterion"
        )
    return min(
        candidates.values(),
        key=lambda result: (getattr(result, criterion), len(result.parameters)),
    )


def fit_best(pressure_pa, tip_angle_rad, criterion: str = "aic") -> FitResult:
    """Fit every supported model and return the best by AIC (default) or BIC."""
    return select_best(fit_all(pressure_pa, tip_angle_rad), criterion)


def calibration_document(result: FitResult, provenance: str, source: str) -> dict:
    """The calibration file's content (``model`` and ``parameters`` first) as plain data."""
    return {
        "model": result.model,
        "parameters": list(result.parameters),
        "parameter_std": list(result.parameter_std),
        "parameter_ci95": [list(bounds) for bounds in result.confidence_interval(0.95)],
        "residual_rms_rad": result.residual_rms_rad,
        "residual_max_rad": result.residual_max_rad,
        "n_points": result.n_points,
        "aic": result.aic,
        "bic": result.bic,
        "pressure_range_pa": list(result.pressure_range_pa),
        "source_data": source,
        "provenance": provenance,
    }


def write_calibration_file(
    result: FitResult, path: str | Path, provenance: str, source: str
) -> None:
    """Write the calibration YAML atomically (temporary file in the same folder, then rename)."""
    from ruamel.yaml import YAML

    from ruamel.yaml.comments import CommentedSeq

    def flow(value):
        """Lists as one-line [a, b] sequences; everything else unchanged."""
        if not isinstance(value, list):
            return value
        sequence = CommentedSeq(flow(item) for item in value)
        sequence.fa.set_flow_style()
        return sequence

    yaml = YAML(typ="rt")  # round-trip dumper: keeps key order, model and parameters first
    yaml.width = 4096
    buffer = io.StringIO()
    document = calibration_document(result, provenance, source)
    yaml.dump({key: flow(value) for key, value in document.items()}, buffer)
    write_atomically(path, buffer.getvalue().encode())


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes (recorded in provenance so a fit names its exact data)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@dataclass(frozen=True)
class CsvCalibration:
    """The outcome of calibrating from a CSV file: the chosen fit and what it came from."""

    result: FitResult
    candidates: dict[str, FitResult]
    pressure_pa: np.ndarray
    tip_angle_rad: np.ndarray
    data_notes: str


def read_csv_notes(path: str | Path) -> str:
    """The ``#`` comment lines at the top of a CSV (its own provenance), joined by spaces."""
    notes = []
    for line in read_text(path).splitlines():
        if line.lstrip().startswith("#"):
            notes.append(line.lstrip().lstrip("#").strip())
        elif line.strip():
            break
    return " ".join(notes)


def calibrate_csv(path: str | Path, model: str = "best", criterion: str = "aic") -> CsvCalibration:
    """Read a calibration CSV and fit ``model`` (or the best by ``criterion`` for "best").

    Errors from the fit are re-raised pointing at the data file.
    """
    pressure, angle = read_calibration_csv(path)
    try:
        if model == "best":
            candidates = fit_all(pressure, angle)
            result = select_best(candidates, criterion)
        else:
            result = fit(pressure, angle, model)
            candidates = {model: result}
    except SoftsimError as error:
        raise SoftsimError(error.message, Location(path), error.field_path) from None
    return CsvCalibration(result, candidates, pressure, angle, read_csv_notes(path))


def summary_table(candidates: dict[str, FitResult], chosen: FitResult) -> str:
    """A short human-readable table of the fits (angles in deg, pressures in kPa)."""
    lines = [
        f"{'model':<11}{'k':>2}{'RMS deg':>10}{'max deg':>10}{'AIC':>11}{'BIC':>11}",
    ]
    for result in candidates.values():
        mark = "  <- chosen" if result is chosen else ""
        lines.append(
            f"{result.model:<11}{len(result.parameters):>2}"
            f"{np.degrees(result.residual_rms_rad):>10.3f}"
            f"{np.degrees(result.residual_max_rad):>10.3f}"
            f"{result.aic:>11.2f}{result.bic:>11.2f}{mark}"
        )
    lines.append("")
    lines.append(f"{chosen.model} parameters (value +- std, 95 % interval):")
    units = _parameter_units(chosen.model)
    for i, (value, std, (low, high)) in enumerate(
        zip(chosen.parameters, chosen.parameter_std, chosen.confidence_interval())
    ):
        lines.append(f"  p{i + 1} = {value:.6g} +- {std:.3g} {units[i]}  [{low:.6g}, {high:.6g}]")
    low_kpa, high_kpa = (p / 1e3 for p in chosen.pressure_range_pa)
    lines.append(f"  {chosen.n_points} points at non-zero pressure, {low_kpa:g}..{high_kpa:g} kPa")
    return "\n".join(lines)


def _parameter_units(model: str) -> list[str]:
    """Units of each parameter of ``model``, for people."""
    if model == "saturating":
        return ["rad (theta_max)", "Pa (p_0)"]
    return [f"rad/Pa^{k}" for k in range(1, parameter_count(model) + 1)]


def render_fit_plot(
    result: FitResult, pressure_pa: np.ndarray, tip_angle_rad: np.ndarray, title: str
) -> bytes:
    """PNG bytes of the fitted curve over the data (kPa and deg on the axes)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6.0, 4.0), dpi=120)
    FigureCanvasAgg(figure)
    axes = figure.add_subplot(1, 1, 1)
    smooth_pa = np.linspace(0.0, max(result.pressure_range_pa[1], 1.0), 300)
    axes.plot(pressure_pa / 1e3, np.degrees(tip_angle_rad), "o", ms=4, label="data")
    axes.plot(
        smooth_pa / 1e3,
        np.degrees(evaluate(result.model, result.parameters, smooth_pa)),
        "-",
        label=f"{result.model} fit (RMS {np.degrees(result.residual_rms_rad):.2f} deg)",
    )
    axes.set_xlabel("channel pressure (kPa)")
    axes.set_ylabel("free tip bending angle (deg)")
    axes.set_title(title)
    axes.grid(True, alpha=0.3)
    axes.legend()
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return buffer.getvalue()
