"""What a batch's rows depend on beyond the scenario's text, as one sha256.

A results folder's record (``scenario.yaml``, ``sweep.yaml``) names the description and object
files by path; ``--resume`` must not keep rows made from other contents behind the same paths
(a description edited between the kill and the resume), nor rows of another softsim. The
fingerprint covers the compiled robot (description, its calibration and arm), each object's URDF
with the mesh files it names, softsim's own code and data, and pybullet's version. It is written
as the record's first line and compared on resume.
"""

from __future__ import annotations

import functools
import hashlib
import re
from importlib import metadata
from pathlib import Path

PREFIX = "# inputs sha256 "
"""How the fingerprint line of a record starts."""
PACKAGE_DIR = Path(__file__).resolve().parent.parent
MESH_FILE = re.compile(rb'filename="([^"]+)"')


def fingerprint_line(scenarios) -> str:
    """The record's first line for a batch of these scenarios (one for a run, a sweep's points)."""
    digest = hashlib.sha256(_code_digest())
    for scenario in scenarios:
        digest.update(_scenario_inputs_digest(scenario))
    return f"{PREFIX}{digest.hexdigest()}: robot, objects, softsim and pybullet; --resume needs the same\n"


def _scenario_inputs_digest(scenario) -> bytes:
    from softsim.task.trial import object_spec
    from softsim.world.scene import compile_robot

    digest = hashlib.sha256(compile_robot(scenario.robot).urdf_text.encode())
    for entry in scenario.objects:
        urdf = object_spec(entry).urdf_path
        digest.update(_file_with_meshes_digest(urdf))
    return digest.digest()


def _file_with_meshes_digest(urdf: Path) -> bytes:
    """An object URDF's bytes and those of every file it names (paths relative to its folder)."""
    text = urdf.read_bytes()
    digest = hashlib.sha256(text)
    for name in MESH_FILE.findall(text):
        mesh = urdf.parent / name.decode(errors="replace")
        digest.update(mesh.read_bytes() if mesh.is_file() else b"missing " + name)
    return digest.digest()


@functools.lru_cache(maxsize=1)
def _code_digest() -> bytes:
    """softsim's Python files and shipped data, by path inside the package, and pybullet's version."""
    digest = hashlib.sha256(metadata.version("pybullet").encode())
    for path in sorted(PACKAGE_DIR.rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts and path.suffix != ".pyc":
            digest.update(path.relative_to(PACKAGE_DIR).as_posix().encode())
            digest.update(path.read_bytes())
    return digest.digest()
