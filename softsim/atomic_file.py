"""Writing output files so that a failure or a kill never leaves one half-written."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from softsim.errors import Location, SoftsimError


def check_output_path(path: str | Path) -> Path:
    """The output path, or a SoftsimError when it is a folder or a file stands where one of its
    folders would be. Missing folders are fine: :func:`write_atomically` makes them, as
    ``softsim run --out`` does."""
    path = Path(path)
    if path.is_dir():
        raise SoftsimError("output path is a folder", Location(path))
    blocking = _file_in_the_way(path.parent)
    if blocking is not None:
        raise SoftsimError(f"cannot make the output folder: {blocking} is a file", Location(path))
    return path


def check_output_folder(path: str | Path) -> Path:
    """The output folder, or a SoftsimError when a file stands where it or one of its folders
    would be: checked before any work, so a bench does not run for minutes and then fail."""
    path = Path(path)
    blocking = _file_in_the_way(path)
    if blocking is not None:
        raise SoftsimError(f"cannot make the output folder: {blocking} is a file", Location(path), "--out")
    return path


def _file_in_the_way(folder: Path) -> Path | None:
    """The file standing where ``folder`` or one of its parents would be, if any (the nearest
    existing one of them is what decides)."""
    existing = next((candidate for candidate in (folder, *folder.parents) if candidate.exists()), None)
    return existing if existing is not None and not existing.is_dir() else None


def make_output_folder(path: str | Path) -> Path:
    """Make the output folder (and its parents), or raise a SoftsimError saying why it cannot be
    made (a file standing where a folder would be, no permission)."""
    path = check_output_folder(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise SoftsimError(f"cannot make the output folder: {error.strerror}", Location(path), "--out") from None
    return path


def write_atomically(path: str | Path, content: bytes) -> Path:
    """Replace ``path`` with ``content`` via a temporary file in its folder and a rename (the
    folder made first if missing)."""
    path = check_output_path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as error:
        raise SoftsimError(f"cannot write here: {error}", Location(path)) from None
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(content)
        os.chmod(temporary, 0o644)
        os.replace(temporary, path)
    except OSError as error:
        Path(temporary).unlink(missing_ok=True)
        raise SoftsimError(f"cannot write the file: {error}", Location(path)) from None
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path
