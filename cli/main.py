"""The ``softsim`` command: a click group whose subcommands live one area per module.

softsim's own error type is mapped to exit code 2 here, in one place, so no command prints a
traceback for bad input.

A subcommand's module is imported only when that command runs (or when the group's help lists
them all): together they import scipy.stats, matplotlib and the benches, 2.1 s before any work,
where ``softsim run`` needs 0.6 s of it.
"""

from __future__ import annotations

import importlib
import signal
import sys

import click

from softsim import __version__
from softsim.errors import Diverged, SoftsimError
from softsim.blas_threads import one_blas_thread

one_blas_thread()  # before any command imports numpy

COMMANDS = {
    "compile": "softsim.cli.describe:compile_command",
    "check": "softsim.cli.describe:check_command",
    "schema": "softsim.cli.describe:schema_command",
    "calibrate": "softsim.cli.calibrate:calibrate",
    "run": "softsim.cli.run:run",
    "sweep": "softsim.cli.sweep:sweep_command",
    "report": "softsim.cli.report:report_command",
    "view": "softsim.cli.view:view_command",
    "bench": "softsim.cli.bench:bench",
}
"""Each subcommand's name and where it lives (``module:attribute``)."""


class SoftsimGroup(click.Group):
    """A click group that imports a subcommand's module on first use and turns a SoftsimError
    into ``file:line:col: field: message``, exit 2. A run that diverges outside a batch (a bench
    of one finger: a batch records it as a trial outcome) says how, when and where, exit 2: the
    settings asked for cannot be simulated."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in COMMANDS:
            return None
        module, attribute = COMMANDS[name].split(":")
        return getattr(importlib.import_module(module), attribute)

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except SoftsimError as error:
            click.echo(f"error: {error}", err=True)
            sys.exit(2)
        except Diverged as diverged:
            click.echo(f"error: the simulation {diverged}; a smaller --dt, more --substeps or "
                       "another --integrator may hold it", err=True)
            sys.exit(2)
        except KeyboardInterrupt:  # Ctrl-C, or SIGTERM (main): a batch's finished rows are on disk
            resumable = ctx.invoked_subcommand in ("run", "sweep")
            click.echo("\ninterrupted" + (": every finished trial is kept in trials.csv, and the same command "
                                            "with --resume completes the batch" if resumable else ""), err=True)
            sys.exit(130)


@click.group(cls=SoftsimGroup)
@click.version_option(__version__, prog_name="softsim")
def cli() -> None:
    """softsim: simulate a 6-DOF arm with a soft pneumatic gripper on pick-and-place tasks.

    Describe the robot once in YAML (or xacro), compile it to a URDF with soft-joint tags, run
    batches of conveyor pick-and-place trials on pybullet, sweep designs, report, and bench.
    """


def main() -> None:
    """Console-script entry point. SIGTERM (a scheduler, ``timeout``, ``kill``) ends a command as
    Ctrl-C does, so its worker processes are stopped too, not left running."""
    signal.signal(signal.SIGTERM, _interrupt)
    cli(prog_name="softsim")


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


if __name__ == "__main__":
    main()
