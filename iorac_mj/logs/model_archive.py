"""A model as self-contained files: the MJCF of an :class:`mujoco.MjSpec` with its mesh,
texture and height-field files, for storing in a run log and compiling again elsewhere.

:func:`archive_spec` writes the MJCF with ``MjSpec.to_xml`` and collects every file the
spec references under a relative name (``meshes/<file>``, ``textures/<file>``, ...); the
XML names the files by those names, so ``mujoco.MjModel.from_xml_string(xml, files)``
compiles it with nothing else on disk (:func:`compile_archive`).

Two details make the XML reproduce the compiled numbers:

* MuJoCo writes numbers with 6 significant digits by default; the export switches its XML
  writer to the shortest text that reads back as the same double (MuJoCo's
  ``_mjPRIVATE__set_xml_precision(0)``, exported by libmujoco for this purpose and used
  by MuJoCo's own tests). Where the symbol is missing the default precision is used and
  :func:`model_differences` reports what moved.
* MuJoCo's writer leaves ``mass`` and ``density`` out of ``<default>`` classes, so a geom
  class setting ``mass="0"`` (a visual-only geom) would give the geoms back their
  default density. The export resets those two class values to MuJoCo's own defaults, so
  every geom writes its value itself.

:func:`model_differences` compiles the archive and lists the model arrays that differ from
the simulated model (e.g. constants a robot package changes after compiling).
"""

from __future__ import annotations

import ctypes
import glob
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

__all__ = ["ModelArchive", "archive_spec", "compile_archive", "model_differences"]

#: relative tolerance of :func:`model_differences` (the compiler's own re-centring of mesh
#: frames reproduces to ~1e-15)
MODEL_RTOL = 1e-12


@dataclass(frozen=True)
class ModelArchive:
    """A model as files.

    Attributes:
        xml: the MJCF text; it names ``files`` by their keys.
        files: relative file name -> content (meshes, textures, height fields).
    """

    xml: str
    files: dict[str, bytes]


def _libmujoco() -> ctypes.CDLL | None:
    paths = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))
    paths += sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco*.dylib")))
    paths += sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "mujoco*.dll")))
    for path in paths:
        try:
            return ctypes.CDLL(path)
        except OSError:
            continue
    return None


class _ExactXmlNumbers:
    """Within the block, MuJoCo's XML writer prints each number as the shortest text that
    reads back as the same double (a no-op where libmujoco lacks the setting)."""

    def __enter__(self) -> _ExactXmlNumbers:
        lib = _libmujoco()
        self._get = getattr(lib, "_mjPRIVATE__get_xml_precision", None) if lib else None
        self._set = getattr(lib, "_mjPRIVATE__set_xml_precision", None) if lib else None
        self._before = None
        if self._get is not None and self._set is not None:
            self._before = int(self._get())
            self._set(0)
        return self

    def __exit__(self, *exc) -> None:
        if self._before is not None:
            self._set(self._before)


def _resolve(spec: mujoco.MjSpec, folder: str, file: str) -> Path:
    path = Path(file)
    if path.is_absolute():
        return path
    base = (
        Path(folder)
        if folder and Path(folder).is_absolute()
        else Path(spec.modelfiledir or ".") / (folder or "")
    )
    return base / path


def archive_spec(spec: mujoco.MjSpec) -> ModelArchive:
    """The MJCF of ``spec`` and every file it references (``spec`` is left unchanged).

    Raises:
        OSError: a referenced file cannot be read.
        ValueError: the spec does not compile (``to_xml`` compiles it).
    """
    out = spec.copy()
    files: dict[str, bytes] = {}
    in_memory = dict(spec.assets or {})

    def take(kind: str, element, folder: str) -> None:
        name = element.file
        if not name:
            return
        data = in_memory.get(name)
        if data is None:
            data = _resolve(spec, folder, name).read_bytes()
        key = f"{kind}/{Path(name).name}"
        if key in files and files[key] != data:  # two files of one name in other folders
            key = f"{kind}/{element.name or len(files)}_{Path(name).name}"
        files[key] = bytes(data)
        element.file = key

    for mesh in out.meshes:
        take("meshes", mesh, spec.meshdir)
    for texture in out.textures:
        take("textures", texture, spec.texturedir)
    for hfield in out.hfields:
        take("hfields", hfield, spec.meshdir)
    for skin in out.skins:
        take("skins", skin, spec.meshdir)
    out.meshdir = ""
    out.texturedir = ""
    # MuJoCo's writer drops mass/density of default classes: let every geom write its own
    for cls in {id(g.classname): g.classname for g in out.geoms}.values():
        cls.geom.mass = float("nan")
        cls.geom.density = 1000.0
    out.assets = dict(files)
    with _ExactXmlNumbers():
        xml = out.to_xml()
    return ModelArchive(xml=xml, files=files)


def compile_archive(archive: ModelArchive) -> mujoco.MjModel:
    """Compile an archive with nothing but its own files.

    Raises:
        ValueError: MuJoCo's compiler error.
    """
    return mujoco.MjModel.from_xml_string(archive.xml, dict(archive.files))


def _model_arrays(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    arrays: dict[str, np.ndarray] = {}
    for prefix, obj in (("", model), ("opt.", model.opt)):
        for name in dir(obj):
            if name.startswith("_"):
                continue
            try:
                value = getattr(obj, name)
            except Exception:  # a property that needs something the model lacks
                continue
            if isinstance(value, np.ndarray) or (prefix and isinstance(value, (int, float))):
                arrays[prefix + name] = np.atleast_1d(np.asarray(value))
    return arrays


def model_differences(archive_model: mujoco.MjModel, model: mujoco.MjModel) -> list[str]:
    """Names of the model arrays that differ between the two (shape, or values beyond
    :data:`MODEL_RTOL` relative); path and name buffers are not compared."""
    a, b = _model_arrays(archive_model), _model_arrays(model)
    skip = {"names", "paths", "mesh_pathadr", "hfield_pathadr", "skin_pathadr", "tex_pathadr"}
    out = []
    for name in sorted(set(a) | set(b)):
        if name in skip:
            continue
        x, y = a.get(name), b.get(name)
        if x is None or y is None or x.shape != y.shape:
            out.append(name)
        elif x.dtype.kind in "fc":
            if not np.allclose(x, y, rtol=MODEL_RTOL, atol=MODEL_RTOL, equal_nan=True):
                out.append(name)
        elif not np.array_equal(x, y):
            out.append(name)
    return out
