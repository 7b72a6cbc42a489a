"""``softsim report``: the HTML (and Markdown) report of a results folder."""

from __future__ import annotations

from pathlib import Path

import click


@click.command("report")
@click.argument("results_dir", type=click.Path(path_type=Path, file_okay=False, exists=True))
@click.option("--markdown", is_flag=True, help="Also write report.md (images linked, not embedded).")
@click.option("--gif", is_flag=True, help="Also render an animated GIF of the chosen trial (slower).")
@click.option("--baseline", "baseline_dir", type=click.Path(path_type=Path, file_okay=False, exists=True),
              help="Results folder to compare with, e.g. the rigid-gripper baseline (default: RESULTS_DIR/rigid "
                   "if present); each is named by its scenario's robot.integrator.")
@click.option("--trial", type=int, help="Logged trial shown in the inner-force and snapshot sections: only "
                                        "logs/TRIAL.mcap is read (default: the first readable log).")
@click.option("--bench", "bench_dir", type=click.Path(path_type=Path, file_okay=False),
              help="Folder of bench CSVs (default: RESULTS_DIR/../bench).")
@click.option("--no-snapshots", is_flag=True, help="Skip re-running the trial for its snapshots.")
def report_command(results_dir: Path, markdown: bool, gif: bool, baseline_dir: Path | None, trial: int | None,
                   bench_dir: Path | None, no_snapshots: bool) -> None:
    """Write RESULTS_DIR/report.html (self-contained) and the PNGs it uses, removing the report
    files of an earlier run that this one does not write.

    Success per object with 95 % Wilson intervals (and a baseline's), outcomes, the
    calibration curve, inner force over a logged trial, phase snapshots and the bench trade-off.
    """
    from softsim.report.document import build_report

    files = build_report(results_dir, baseline_dir=baseline_dir, markdown=markdown, gif=gif, trial=trial,
                         bench_dir=bench_dir, snapshots=not no_snapshots)
    click.echo(f"wrote {files.html}" + (f" and {files.markdown}" if files.markdown else "")
               + f" ({len(files.images)} images)", err=True)
