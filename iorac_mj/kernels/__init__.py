"""Compiled per-tick kernels (numba, ``njit(cache=True)``) of the controller-side models.

Each kernel is a plain loop over float64 arrays; MuJoCo stays the source of the kinematics
(Jacobians, poses, their derivatives) that the kernels take as inputs. The readable NumPy
versions live in the tests as the oracle each kernel is checked against.

The cache rule. numba keys a cached kernel on its own file only: a kernel that calls a
kernel of another file would keep a stale copy of the callee after the callee's file
changed. So every kernel of this package is cached in one folder named after a digest of
all the package's kernel sources (:data:`SOURCES_DIGEST`): any change to any kernel file
makes a new folder, and every kernel is compiled again from the current sources. Kernels
may therefore call kernels of other files (the quaternion kernels of :mod:`.rotations`,
the LU solve of :mod:`.tawe_reduced`). The folder is
``<root>/iorac_mj-kernels-<digest>``, ``<root>`` being ``NUMBA_CACHE_DIR`` when set, else
the user's cache folder (``$XDG_CACHE_HOME/numba`` or ``~/.cache/numba``), else (neither
writable) a folder in the system's temporary folder (:mod:`iorac_mj.environment` sets
``NUMBA_CACHE_DIR`` to it). The kernel modules are imported here, with numba's cache
folder set for their decoration only: other numba code of the process keeps its own.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba

_FOLDER = Path(__file__).resolve().parent
#: the kernel modules, imported (and so decorated, which fixes their cache folder) here
MODULES = (
    "rotations",
    "iorac_chain",
    "projection",
    "bmflc_regressor",
    "tawe_reduced",
    "tawe_wrist",
    "tawe_model",
    "wki_ekf",
    "wki_noise",
    "wam_control",
    "wam_ekf",
)


def sources_digest(folder: str | os.PathLike = _FOLDER) -> str:
    """A digest (16 hex digits) of the names and bytes of every ``*.py`` file in ``folder``."""
    folder = Path(folder)
    digest = hashlib.sha256()
    for name in sorted(p.name for p in folder.glob("*.py")):
        digest.update(name.encode() + b"\0" + (folder / name).read_bytes() + b"\0")
    return digest.hexdigest()[:16]


#: digest of every kernel source of the package (names and bytes)
SOURCES_DIGEST = sources_digest()


def cache_folder() -> str:
    """The folder numba caches this package's kernels in (see the module docstring)."""
    root = os.environ.get("NUMBA_CACHE_DIR")
    if not root:
        home = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        root = os.path.join(home, "numba")
    return os.path.join(root, f"iorac_mj-kernels-{SOURCES_DIGEST}")


def _import_kernels() -> None:
    import importlib

    before = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = cache_folder()
    try:
        for name in MODULES:
            importlib.import_module(f"{__name__}.{name}")
    finally:
        numba.config.CACHE_DIR = before


_import_kernels()
