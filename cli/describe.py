"""Commands for robot descriptions: ``softsim compile``, ``softsim check``, ``softsim schema``."""

from __future__ import annotations

import json
from pathlib import Path

import click

from softsim.description.compiler import compile_file, write_urdf
from softsim.description.model import Description
from softsim.errors import Location, SoftsimError

_DESCRIPTION_SUFFIXES = (".urdf.xacro", ".xacro", ".yaml", ".yml", ".urdf")


def default_output_path(description: Path) -> Path:
    """``NAME.urdf`` in the current folder for a description file ``NAME.yaml`` / ``NAME.urdf.xacro``."""
    name = description.name
    for suffix in _DESCRIPTION_SUFFIXES:
        if name.endswith(suffix):
            name = name[: -len(suffix)]
            break
    return Path.cwd() / f"{name}.urdf"


@click.command("compile")
@click.argument("description", type=click.Path(path_type=Path, dir_okay=False))
@click.option(
    "-o", "--output", "output", type=click.Path(path_type=Path, dir_okay=False),
    help="Where to write the URDF (default: NAME.urdf in the current folder).",
)
def compile_command(description: Path, output: Path | None) -> None:
    """Compile a robot DESCRIPTION (YAML or .urdf.xacro) to one URDF with soft-joint tags.

    Nothing is written when the description has an error. What compiling changed from its
    inputs (an arm link's inertia that no body has, which pybullet would zero) is printed as a
    note on stderr, located as errors are (at its line where the file is YAML or URDF; a
    .urdf.xacro's at the file).

    \b
    Examples:
      softsim compile descriptions/pneunet3.yaml
      softsim compile descriptions/pneunet3.urdf.xacro -o build/pneunet3.urdf
    """
    compiled = compile_file(description)
    out_path = output or default_output_path(description)
    if out_path.resolve() == description.resolve():
        raise SoftsimError("the output would overwrite the description", Location(out_path))
    written = write_urdf(compiled, out_path)
    click.echo(f"wrote {written}")
    _report(compiled)


@click.command("check")
@click.argument("description", type=click.Path(path_type=Path, dir_okay=False))
def check_command(description: Path) -> None:
    """Validate a robot DESCRIPTION and print its summary, writing nothing; what compiling would
    change from its inputs is printed as a note on stderr.

    \b
    Example:
      softsim check descriptions/four_finger_xarm6.yaml
    """
    _report(compile_file(description))


def _report(compiled) -> None:
    """The compiled robot's summary on stdout, its notes on stderr."""
    click.echo(compiled.summary())
    for note in compiled.notes:
        click.echo(f"note: {note}", err=True)


@click.command("schema")
@click.option(
    "-o", "--output", "output", type=click.Path(path_type=Path, dir_okay=False),
    help="Write the schema to this file instead of stdout.",
)
def schema_command(output: Path | None) -> None:
    """Print the JSON Schema of the YAML description format (stdout holds only the JSON).

    \b
    Examples:
      softsim schema > description.schema.json
      softsim schema -o description.schema.json
    """
    text = json.dumps(Description.model_json_schema(), indent=2) + "\n"
    if output is None:
        click.echo(text, nl=False)
    else:
        try:
            output.write_text(text, encoding="utf-8")
        except OSError as error:
            raise SoftsimError(f"cannot write: {error}", Location(output)) from None
