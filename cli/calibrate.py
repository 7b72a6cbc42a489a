"""``softsim calibrate``: fit the pressure-to-bending map to bench or FEM data."""

from __future__ import annotations

from pathlib import Path

import click

from softsim import __version__
from softsim.physics.bending_map import MODELS
from softsim.atomic_file import check_output_path, write_atomically
from softsim.physics.calibration import (
    CRITERIA,
    calibrate_csv,
    file_sha256,
    render_fit_plot,
    summary_table,
    write_calibration_file,
)


@click.command()
@click.argument("data", type=click.Path(path_type=Path, dir_okay=False))
@click.option(
    "--model",
    type=click.Choice((*MODELS, "best")),
    default="best",
    show_default=True,
    help="Bending model to fit, or 'best' to pick by the information criterion.",
)
@click.option(
    "--criterion",
    type=click.Choice(CRITERIA),
    default="aic",
    show_default=True,
    help="Information criterion used by --model best.",
)
@click.option(
    "-o",
    "--output",
    type=click.Path(path_type=Path, dir_okay=False),
    required=True,
    help="Calibration YAML to write (model, parameters, uncertainty, provenance).",
)
@click.option(
    "--plot",
    type=click.Path(path_type=Path, dir_okay=False),
    default=None,
    help="Also write a PNG of the fit over the data.",
)
def calibrate(data: Path, model: str, criterion: str, output: Path, plot: Path | None) -> None:
    """Fit tip bending angle vs channel pressure from DATA.csv and write a calibration file.

    DATA.csv needs a header with pressure_pa (or pressure_kpa) and tip_angle_rad (or
    tip_angle_deg). All models pass through the origin, so rows at zero pressure are left out
    of the fit and its statistics: they tell nothing about the parameters.
    """
    for path in (output, plot) if plot else (output,):
        check_output_path(path)
    calibration = calibrate_csv(data, model, criterion)
    result = calibration.result
    selection = f"--model {model}" + (f" --criterion {criterion}" if model == "best" else "")
    provenance = (
        f"softsim {__version__} calibrate {selection}; least squares on {result.n_points} points "
        f"at non-zero pressure of {data.name} (sha256 {file_sha256(data)})"
    )
    if calibration.data_notes:
        provenance += f"; data notes: {calibration.data_notes}"
    title = f"{data.name}: {result.model}"
    figure = (
        render_fit_plot(result, calibration.pressure_pa, calibration.tip_angle_rad, title)
        if plot
        else None
    )
    write_calibration_file(result, output, provenance, str(data))
    if figure is not None:
        write_atomically(plot, figure)
    click.echo(summary_table(calibration.candidates, result))
    click.echo(f"wrote {output}" + (f" and {plot}" if plot else ""))
