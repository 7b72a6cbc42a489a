"""The xacro route: a ``.urdf.xacro`` description processed by the xacro package to a tagged URDF.

A xacro description includes ``descriptions/softsim.xacro`` (its macros write the same links,
joints and ``softsim:`` tags as the YAML compiler) and passes these arguments in:

- ``pybullet_data``: the pybullet_data folder, for ``$(arg pybullet_data)/xarm/xarm6_robot.urdf``;
- ``softsim_xacro``: the path of the shipped ``softsim.xacro``, for ``xacro:include``.

After processing, ``<gazebo>``/``<transmission>`` elements are dropped and mesh filenames made
absolute, exactly as for a URDF arm in a YAML description. The compiler then checks the result
as it checks any URDF (:mod:`softsim.description.urdf_source`); its problems are reported at
the xacro file, the field path naming the element (xacro's output has no line of the file).
"""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path
from xml.etree import ElementTree as ET

import pybullet_data
import xacro

from softsim.description.arm import drop_simulator_elements, rewrite_mesh_filenames
from softsim.description.soft_tags import register_namespace
from softsim.errors import Location, SoftsimError

SOFTSIM_XACRO = Path(__file__).resolve().parents[2] / "descriptions" / "softsim.xacro"
_LINE_COLUMN = re.compile(r"line (\d+), column (\d+)")
_EXPRESSION = re.compile(r"when evaluating expression '([^']*)'")


def xacro_arguments() -> dict[str, str]:
    """The arguments every softsim xacro description receives."""
    return {"pybullet_data": pybullet_data.getDataPath(), "softsim_xacro": str(SOFTSIM_XACRO)}


def process_xacro(path: str | Path) -> str:
    """Run xacro on ``path`` and return the cleaned, tagged URDF text.

    A xacro error becomes a SoftsimError at ``path`` (with the line where xacro reports one).
    """
    path = Path(path)
    if not path.is_file():
        raise SoftsimError("file does not exist", Location(path))
    xacro.all_includes.clear()
    captured = io.StringIO()
    try:
        with contextlib.redirect_stdout(captured), contextlib.redirect_stderr(captured):
            document = xacro.process_file(str(path), mappings=xacro_arguments())
    except Exception as error:  # xacro raises many kinds: XacroException, XML errors, NameError
        raise _xacro_error(path, error, captured.getvalue()) from None
    register_namespace()
    robot = ET.fromstring(document.toxml())
    if robot.tag != "robot":
        raise SoftsimError(f"xacro produced <{robot.tag}>, not a <robot>", Location(path))
    drop_simulator_elements(robot)
    search_dirs = [path.parent] + [Path(p).parent for p in xacro.all_includes]
    missing = rewrite_mesh_filenames(robot, search_dirs, {})
    if missing:
        raise SoftsimError(f"mesh {missing[0]!r} not found", Location(path))
    ET.indent(robot)
    return ET.tostring(robot, encoding="unicode", xml_declaration=True) + "\n"


def _xacro_error(path: Path, error: Exception, output: str) -> SoftsimError:
    """A located SoftsimError for a xacro failure.

    XML syntax errors carry their line and column; for a failed ``${...}`` expression, the
    first place the expression appears in ``path`` is reported.
    """
    message = " ".join(str(error).split()) or type(error).__name__
    message = message.removeprefix("xacro: ")
    line = col = None
    found = _LINE_COLUMN.search(message) or _LINE_COLUMN.search(output)
    expression = _EXPRESSION.search(message)
    if found:
        line, col = int(found.group(1)), int(found.group(2)) + 1
    elif expression:
        line, col = _find_in_file(path, "${" + expression.group(1))
    return SoftsimError(message, Location(path, line, col), "xacro")


def _find_in_file(path: Path, text: str) -> tuple[int | None, int | None]:
    """1-based line and column of the first occurrence of ``text`` in ``path``, else Nones."""
    # only to locate xacro's error: a byte that is not UTF-8 must not hide it
    for number, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), start=1):
        column = line.find(text)
        if column >= 0:
            return number, column + 1
    return None, None
