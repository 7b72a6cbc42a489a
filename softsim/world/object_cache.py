"""Where softsim keeps what it derives from a user's object files: convex decompositions of
meshes (``softsim.world.mesh_import``) and one-link copies of URDFs (``softsim.world.rigid_urdf``),
each entry in a folder named by the digest of what it was made from."""

from __future__ import annotations

import os
from pathlib import Path

CACHE_DIR_ENV_VAR = "SOFTSIM_CACHE_DIR"
"""Environment variable that overrides the object cache directory."""
DEFAULT_CACHE_DIR = Path("~/.cache/softsim/meshes")
"""Where decomposed user meshes and one-link copies of user URDFs are kept unless
SOFTSIM_CACHE_DIR or an argument says otherwise."""


def default_cache_dir() -> Path:
    """The object cache directory: $SOFTSIM_CACHE_DIR if set, else ~/.cache/softsim/meshes."""
    override = os.environ.get(CACHE_DIR_ENV_VAR)
    return Path(override).expanduser() if override else DEFAULT_CACHE_DIR.expanduser()


def cache_entry(digest: str, cache_dir: Path | None = None) -> Path:
    """The folder of one cache entry, named by the SHA-256 hex digest of what it was made from."""
    return Path(cache_dir if cache_dir is not None else default_cache_dir()) / digest[:32]
