"""Locations of the project's assets (MJCF models, generated meshes, Foxglove layouts)."""

from __future__ import annotations

import os
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parents[1]
ASSETS = PROJECT_ROOT / "assets"
MJCF_DIR = ASSETS / "mjcf"
STL_DIR = ASSETS / "stl"
FOXGLOVE_DIR = ASSETS / "foxglove"

#: Environment variable naming a folder with the authors' CAD STL files.
CAD_MESHES_ENV = "IORAC_MJ_CAD_MESHES"


def cad_mesh_dir(explicit: str | os.PathLike | None = None) -> Path | None:
    """Folder of the authors' CAD meshes: the explicit argument, else $IORAC_MJ_CAD_MESHES."""
    value = explicit if explicit is not None else os.environ.get(CAD_MESHES_ENV)
    if value in (None, ""):
        return None
    return Path(value).expanduser()
