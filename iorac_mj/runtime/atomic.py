"""Atomic writers: a unique temporary name in the target's folder, then ``os.replace``, so
every file a run leaves is complete."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

try:  # POSIX only; elsewhere a folder is not locked
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None  # type: ignore[assignment]


# ---------------------------------------------------------------------------------------
# Atomic writers
# ---------------------------------------------------------------------------------------
def write_atomic(path: Path, write: Callable[[Path], None], suffix: str = "") -> Path:
    """``write(tmp)`` to a unique temporary file beside ``path``, then ``os.replace`` it onto
    ``path`` with the umask's permissions (the temporary is removed when ``write`` fails)."""
    path = Path(path)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.tmp", suffix=suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; outputs are ordinary files
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def write_npz_atomic(path: str | os.PathLike, **arrays: Any) -> Path:
    """An ``.npz`` (readable by ``np.load``) written to a temporary name, then renamed.

    Unlike ``np.savez`` the zip entries carry a fixed timestamp, so identical arrays give
    a bit-identical file (determinism checks compare bytes).
    """
    import zipfile

    def write(tmp: Path) -> None:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
            for key, value in arrays.items():
                info = zipfile.ZipInfo(f"{key}.npy", date_time=(1980, 1, 1, 0, 0, 0))
                info.external_attr = 0o644 << 16
                with zf.open(info, "w", force_zip64=True) as fh:
                    np.lib.format.write_array(fh, np.asanyarray(value), allow_pickle=False)

    return write_atomic(Path(path), write)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def write_json_atomic(path: str | os.PathLike, obj: Any) -> Path:
    """Strict JSON (RFC 8259: no NaN or Infinity; write undefined values as ``None``, e.g.
    with :func:`iorac_mj.scenarios.metrics.strict_document`), written atomically.

    Raises:
        ValueError: ``obj`` holds a NaN or an infinity.
    """
    text = json.dumps(obj, indent=2, default=_json_default, allow_nan=False) + "\n"
    return write_atomic(Path(path), lambda tmp: tmp.write_text(text))


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """A text file written to a unique temporary name beside it, then renamed."""
    return write_atomic(Path(path), lambda tmp: tmp.write_text(text))


def save_figure_atomic(fig, path: str | os.PathLike, dpi: int = 110) -> Path:
    """``fig.savefig`` to a temporary name, then rename; closes the figure."""
    import matplotlib.pyplot as plt

    path = Path(path)

    def write(tmp: Path) -> None:
        fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png")

    try:
        return write_atomic(path, write, suffix=path.suffix)
    finally:
        plt.close(fig)
