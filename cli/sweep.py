"""``softsim sweep``: run a design sweep (a scenario with fields varied) and write its tables and plots."""

from __future__ import annotations

import os
from pathlib import Path

import click

from softsim.sweep.executors import EXECUTORS, make_executor
from softsim.sweep.plots import point_label
from softsim.sweep.runner import run_sweep
from softsim.sweep.spec import load_sweep

RAY_LOCAL_CPUS = 2


@click.command("sweep")
@click.argument("sweep_path", metavar="SWEEP.yaml", type=click.Path(path_type=Path, dir_okay=False))
@click.option("--out", "-o", "out_dir", type=click.Path(path_type=Path, file_okay=False), default=None,
              help="Output folder (default: results/<sweep name>).")
@click.option("--executor", type=click.Choice(EXECUTORS), default="local", show_default=True,
              help="local: processes on this machine; ray: Ray tasks (pip install 'softsim[ray]').")
@click.option("--address", default=None, help="Ray cluster address (default: start a local Ray).")
@click.option("--workers", type=int, default=None,
              help=f"local: worker processes (default: CPU count); ray: CPUs of the local Ray (default {RAY_LOCAL_CPUS}).")
@click.option("--resume", is_flag=True, help="Complete a killed sweep in --out, keeping its rows.")
@click.option("--no-progress", is_flag=True, help="No progress bar on stderr.")
def sweep_command(sweep_path: Path, out_dir: Path | None, executor: str, address: str | None, workers: int | None,
                  resume: bool, no_progress: bool) -> None:
    """Run every point of SWEEP.yaml; write trials.csv, summary.csv, sweep.yaml and plots to --out.

    Every point is checked (paths, values, reach) before any trial runs.

    \b
    Examples:
      softsim sweep scenarios/sweep_segments.yaml --out results/sweep_segments
      softsim sweep scenarios/sweep_pressure.yaml --executor ray --workers 2
      softsim sweep scenarios/sweep_segments.yaml --out results/sweep_segments --resume
    """
    sweep = load_sweep(sweep_path)
    out_dir = out_dir or Path("results") / sweep.name
    if workers is None:
        workers = (os.cpu_count() or 1) if executor == "local" else RAY_LOCAL_CPUS
    with make_executor(executor, workers, address) as running:
        summary = run_sweep(sweep, out_dir, running, resume=resume, progress=not no_progress)
    for point in summary.points:
        row = point.pooled
        click.echo(f"point {point.point:>3} [{point_label(sweep.columns, point.values)}]: "
                   f"{row.successes}/{row.trials} success ({100 * row.success_rate:.0f} %, "
                   f"95 % CI {100 * row.ci_low:.0f}-{100 * row.ci_high:.0f} %), "
                   f"median {row.median_wall_time_s:.2f} s wall per trial")
    if summary.trials_retried:
        click.echo(f"{summary.trials_retried} trial(s) restarted after a worker died (see retry_reason)")
    click.echo(f"wrote {', '.join(str(path) for path in (summary.trials_csv, summary.summary_csv, *summary.plots))}")
