"""``softsim run``: run a scenario's batch of pick-and-place trials and write the result tables."""

from __future__ import annotations

from pathlib import Path

import click

from softsim.task.batch import run_batch
from softsim.task.scenario import load_scenario, with_overrides
from softsim.task.trial import OUTCOMES


@click.command("run")
@click.argument("scenario_path", metavar="SCENARIO.yaml", type=click.Path(path_type=Path, dir_okay=False))
@click.option("--trials", type=int, default=None, help="Trials per object (default: the scenario's).")
@click.option("--seed", type=int, default=None, help="Batch seed (default: the scenario's).")
@click.option("--workers", type=int, default=1, show_default=True, help="Worker processes.")
@click.option("--out", "-o", "out_dir", type=click.Path(path_type=Path, file_okay=False), default=None,
              help="Output folder (default: results/<scenario name>).")
@click.option("--resume", is_flag=True, help="Complete a killed batch in --out, keeping its rows.")
@click.option("--no-log", is_flag=True, help="Write no MCAP logs.")
@click.option("--no-progress", is_flag=True, help="No progress bar on stderr.")
def run(scenario_path: Path, trials: int | None, seed: int | None, workers: int, out_dir: Path | None,
        resume: bool, no_log: bool, no_progress: bool) -> None:
    """Run the trials of SCENARIO.yaml; write trials.csv, summary.csv and scenario.yaml to --out.

    The scenario is checked completely (objects, reach, waypoints) before any trial runs.

    \b
    Examples:
      softsim run scenarios/conveyor_pick_place.yaml --workers 2 --out results/default
      softsim run scenarios/quick.yaml --trials 2 --no-log
    """
    scenario = with_overrides(load_scenario(scenario_path), trials, seed)
    out_dir = out_dir or Path("results") / scenario.name
    summary = run_batch(scenario, out_dir, workers=workers, resume=resume, progress=not no_progress, logs=not no_log)
    for row in summary.objects:
        failures = ", ".join(f"{getattr(row, name)} {name}" for name in OUTCOMES[1:] if getattr(row, name))
        click.echo(f"{row.object:>16}: {row.successes}/{row.trials} success "
                   f"({100 * row.success_rate:.0f} %, 95 % CI {100 * row.ci_low:.0f}-{100 * row.ci_high:.0f} %)"
                   + (f"; {failures}" if failures else ""))
    if summary.trials_resumed:
        click.echo(f"resumed: {summary.trials_resumed} trial(s) kept from the earlier run, {summary.trials_run} run now")
    if summary.trials_retried:
        click.echo(f"{summary.trials_retried} trial(s) restarted after their worker process died")
    click.echo(f"wrote {summary.trials_csv} and {summary.summary_csv}")
