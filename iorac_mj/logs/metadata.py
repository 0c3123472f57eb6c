"""What a run log carries besides its messages: the names of the model's attachments, the
package versions that shape a run's numbers, and the JSON policy of the run options
(reproducible: never a memory address)."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import numpy as np

from iorac_mj import __version__

#: attachment names of a log's model: the MJCF and, under this folder, its files
MODEL_XML_ATTACHMENT = "model/model.xml"
MODEL_FILES_PREFIX = "model/"


def json_default(obj: Any) -> Any:
    """JSON for run options; never a memory address (the file must be reproducible)."""
    import dataclasses
    import re

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
    if isinstance(obj, (set, frozenset)):
        return sorted(obj, key=str)
    return re.sub(r" at 0x[0-9a-fA-F]+", "", str(obj))


def relative_to_project(path: Path) -> str:
    from iorac_mj.paths import project_relative

    return project_relative(path)


@functools.cache
def _versions() -> tuple[tuple[str, str], ...]:
    import platform
    from importlib.metadata import PackageNotFoundError, version

    out = [("python", platform.python_version()), ("iorac_mj", __version__)]
    for dist in ("mujoco", "numpy", "numba", "filterpy", "mcap", "protobuf", "zstandard"):
        try:
            out.append((dist, version(dist)))
        except PackageNotFoundError:
            out.append((dist, ""))
    return tuple(out)


def package_versions() -> dict[str, str]:
    """Versions of Python and of the packages that shape a run's numbers and its log."""
    return dict(_versions())
