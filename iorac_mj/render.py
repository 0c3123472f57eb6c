"""Offscreen rendering of a MuJoCo model (``mujoco.Renderer``) and MP4 videos of runs.

* GL backend: MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` when ``mujoco`` is first
  imported. :func:`ensure_gl_backend` keeps a value the user set; otherwise, on Linux without
  a display (no ``DISPLAY``/``WAYLAND_DISPLAY``), it selects EGL (headless, Mesa llvmpipe on
  CPUs or the GPU driver), and OSMesa when EGL cannot be loaded. Importing this module sets
  ``MUJOCO_GL`` when mujoco is not imported yet; when it already is (``iorac_mj.sim`` imports
  it), the backend class MuJoCo's renderer uses is switched before the first renderer is made.
* :class:`OffscreenRenderer`: RGB frames of a model at a given size, from a named camera or
  MuJoCo's default free camera; shadows and reflections are options (off by default: they
  are slow on CPUs, ``benchmarks/recorders.py`` measures them). No overlay is drawn
  (``mujoco.Renderer`` draws none).
* :class:`VideoRecorder`: a recorder of :func:`iorac_mj.sim.simulate` that renders frames at
  the video rate during the run (not every step) and writes an H.264/yuv420p MP4 through
  imageio-ffmpeg, under a temporary name in the target folder, renamed when done. A run
  that fails still gets its video up to the failure (useful to see a divergence).
"""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path
from typing import Any

from iorac_mj.environment import check_gl_platform
from iorac_mj.errors import ConfigError, UserError


def _wanted_backend() -> str | None:
    """The backend we choose when the user did not: egl when headless Linux, else None."""
    if os.environ.get("MUJOCO_GL"):
        return None
    if platform.system() != "Linux":
        return None
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return None
    return "egl"


_AUTO_BACKEND = _wanted_backend()
if _AUTO_BACKEND is not None and "mujoco" not in sys.modules:
    os.environ["MUJOCO_GL"] = _AUTO_BACKEND

import imageio_ffmpeg  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402


def ensure_gl_backend() -> str:
    """Make sure ``mujoco.Renderer`` will create a context that works here.

    Returns:
        the backend in use: ``egl`` or ``osmesa`` when chosen here, else the user's
        ``MUJOCO_GL`` (or ``glfw`` with a display).

    Raises:
        UserError: neither EGL nor OSMesa can be loaded on a headless machine.
    """
    check_gl_platform()
    from mujoco.rendering.classic import gl_context

    if _AUTO_BACKEND is None:  # the user chose MUJOCO_GL, or there is a display
        return os.environ.get("MUJOCO_GL") or "glfw"
    module = getattr(getattr(gl_context, "GLContext", None), "__module__", "") or ""
    for name in ("egl", "osmesa"):
        if module.startswith(f"mujoco.{name}"):
            return name
    errors = []
    for name in ("egl", "osmesa"):
        platform_before = os.environ.get("PYOPENGL_PLATFORM")
        try:
            if name == "egl":
                from mujoco.egl import GLContext
            else:
                from mujoco.osmesa import GLContext
        except Exception as exc:  # missing libEGL / libOSMesa
            errors.append(f"{name}: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}")
            if platform_before is None and "OpenGL" not in sys.modules:
                os.environ.pop("PYOPENGL_PLATFORM", None)  # let the next backend set its own
            continue
        gl_context.GLContext = GLContext
        os.environ["MUJOCO_GL"] = name
        if name == "osmesa":
            print("iorac_mj.render: EGL is not available here, rendering with OSMesa (slow)", file=sys.stderr)
        return name
    raise UserError(
        "offscreen rendering needs EGL or OSMesa and neither loads here ("
        + "; ".join(errors)
        + "): install libegl1 (or libosmesa6), or set MUJOCO_GL"
    )


def check_size(width: Any, height: Any) -> tuple[int, int]:
    """Validate a video size: positive even integers (H.264 with yuv420p needs even sizes)."""
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
            raise ConfigError(f"video {name} must be a positive integer number of pixels, got {value!r}")
        if value % 2:
            raise ConfigError(f"video {name} must be even for H.264/yuv420p, got {value}")
        if value > 8192:
            raise ConfigError(f"video {name} {value} is larger than 8192 pixels")
    return int(width), int(height)


def camera_id(model: mujoco.MjModel, camera: str | None) -> int:
    """MuJoCo camera id of ``camera`` (-1: the default free camera for ``None``)."""
    if camera is None:
        return -1
    cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    if cid < 0:
        names = [
            mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) or f"#{i}" for i in range(model.ncam)
        ]
        known = ", ".join(names) if names else "none"
        raise ConfigError(f"unknown camera '{camera}' (the model's cameras: {known})")
    return cid


def update_pose_quantities(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Everything rendering reads that depends on ``qpos`` (and mocap poses): body, geom,
    site poses, camera and light poses, tendon paths; no dynamics."""
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    mujoco.mj_camlight(model, data)
    if model.ntendon:
        mujoco.mj_tendon(model, data)


def check_multisampling(samples: Any) -> int:
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or not 0 <= samples <= 16:
        raise ConfigError(f"multisampling must be an integer number of samples in [0, 16], got {samples!r}")
    return int(samples)


class OffscreenRenderer:
    """RGB frames of ``model`` (uint8, [height, width, 3]).

    The model's offscreen buffer (``vis.global_.offwidth/offheight``) is raised when the
    requested size exceeds it, and ``multisampling`` (anti-aliasing samples, when given)
    replaces ``vis.quality.offsamples``: visual settings only, the dynamics are unchanged.
    On CPUs (llvmpipe) ``multisampling=0`` renders faster than MuJoCo's default 4.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        *,
        width: int = 640,
        height: int = 480,
        camera: str | None = None,
        shadows: bool = False,
        reflections: bool = False,
        multisampling: int | None = None,
    ):
        width, height = check_size(width, height)
        self.model = model
        self.camera = camera_id(model, camera)
        glob = model.vis.global_
        glob.offwidth = max(int(glob.offwidth), width)
        glob.offheight = max(int(glob.offheight), height)
        if multisampling is not None:
            model.vis.quality.offsamples = check_multisampling(multisampling)
        ensure_gl_backend()
        try:
            self._renderer = mujoco.Renderer(model, height=height, width=width)
        except Exception as exc:
            raise UserError(
                f"cannot create an offscreen renderer ({os.environ.get('MUJOCO_GL', 'glfw')}): "
                f"{str(exc).splitlines()[0]}"
            ) from None
        flags = self._renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(shadows)
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = bool(reflections)
        self.width, self.height = width, height

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """Picture of ``data`` as it is (its pose quantities must be up to date)."""
        self._renderer.update_scene(data, camera=self.camera)
        return self._renderer.render()

    def close(self) -> None:
        self._renderer.close()


def check_output_file(path: str | os.PathLike, what: str = "file") -> Path:
    """Fail (one-line UserError) unless ``path`` can be written as a file: its folder exists
    and is writable, and it is not itself a folder."""
    path = Path(path)
    folder = path.parent
    if path.is_dir():
        raise UserError(f"cannot write the {what} {path}: it is a folder")
    if not folder.is_dir():
        raise UserError(f"cannot write the {what} {path}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise UserError(f"cannot write the {what} {path}: folder {folder} is not writable")
    import tempfile

    try:  # the permission bits do not tell it all (/proc, a read-only mount, root)
        fd, probe = tempfile.mkstemp(prefix=f".{path.name}.probe", dir=folder)
    except OSError as exc:
        raise UserError(f"cannot write the {what} {path}: {exc.strerror or exc}") from None
    os.close(fd)
    os.unlink(probe)
    return path


_FFMPEG_CHECKED: set[str] = set()


def check_ffmpeg() -> str:
    """The ffmpeg executable imageio-ffmpeg uses (``IMAGEIO_FFMPEG_EXE`` or its own),
    checked once per process to start and answer ``-version``; else a one-line
    UserError (found before a run, so no failed run's files are left)."""
    import subprocess

    try:
        exe = imageio_ffmpeg.get_ffmpeg_exe()
    except Exception as exc:  # RuntimeError: no ffmpeg found
        raise UserError(f"--video needs ffmpeg: {str(exc).splitlines()[0] if str(exc) else exc}") from None
    if exe in _FFMPEG_CHECKED:
        return exe
    try:
        done = subprocess.run([exe, "-version"], capture_output=True, timeout=30)
    except (OSError, subprocess.SubprocessError) as exc:
        raise UserError(f"--video: cannot run ffmpeg {exe} ({exc})") from None
    if done.returncode != 0 or b"ffmpeg" not in done.stdout.lower():
        raise UserError(
            f"--video: {exe} is not a working ffmpeg (`{exe} -version` failed); set IMAGEIO_FFMPEG_EXE"
        )
    _FFMPEG_CHECKED.add(exe)
    return exe


class VideoWriter:
    """An MP4 (H.264, yuv420p) written through imageio-ffmpeg under a temporary (unique) name
    in the target folder; :meth:`close` renames it into place, :meth:`abort` deletes it."""

    def __init__(self, path: str | os.PathLike, width: int, height: int, fps: float):
        self.path = check_output_file(path, "video")
        folder = self.path.parent
        self.tmp = folder / f".{self.path.name}.{os.getpid()}-{id(self):x}.partial"  # unique per run
        self.frames = 0
        self._gen = imageio_ffmpeg.write_frames(
            str(self.tmp),
            (width, height),
            fps=fps,
            codec="libx264",
            pix_fmt_in="rgb24",
            pix_fmt_out="yuv420p",
            macro_block_size=2,
            quality=None,
            ffmpeg_log_level="error",
            output_params=["-f", "mp4", "-crf", "20", "-preset", "veryfast"],
        )
        try:
            self._gen.send(None)  # starts ffmpeg
        except Exception as exc:
            self.abort()
            raise UserError(f"cannot start ffmpeg for {self.path}: {exc}") from None

    def write(self, frame: np.ndarray) -> None:
        try:
            self._gen.send(np.ascontiguousarray(frame))
        except OSError as exc:  # ffmpeg ended (a full disk, the file gone): its own lines say why
            self.abort()
            raise UserError(f"ffmpeg stopped writing {self.path} ({exc.strerror or exc})") from None
        self.frames += 1

    def close(self) -> None:
        """Finish the file and move it into place."""
        try:
            self._gen.close()
        except Exception as exc:
            self.abort()
            raise UserError(f"ffmpeg failed writing {self.path}: {str(exc).splitlines()[0]}") from None
        if not self.tmp.is_file():  # ffmpeg ended without an error and without a file
            raise UserError(f"ffmpeg wrote no video for {self.path}")
        os.replace(self.tmp, self.path)

    def abort(self) -> None:
        try:
            self._gen.close()
        except Exception:
            pass
        if self.tmp.exists():
            self.tmp.unlink()


def check_fps(fps: Any) -> float:
    if (
        isinstance(fps, bool)
        or not isinstance(fps, (int, float))
        or not np.isfinite(fps)
        or not 0 < fps <= 240
    ):
        raise ConfigError(f"video fps must be a number in (0, 240], got {fps!r}")
    return float(fps)


class VideoRecorder:
    """Recorder rendering the plant at ``fps`` into an MP4.

    Frame ``j`` shows the sample nearest to ``t = j / fps`` (a run of duration ``T`` gives
    ``floor(T * fps) + 1`` frames). The picture is rendered from a private ``MjData`` holding
    the sampled ``qpos`` (the plant's own pose quantities lag one step behind after
    ``mj_step``).

    Args:
        path: output ``.mp4``; its folder must exist and be writable.
        width, height: frame size [pixels], even.
        fps: frames per second of simulated time.
        camera: a camera name of the model, or ``None`` for MuJoCo's default free camera.
        shadows, reflections: MuJoCo render flags (slow on CPUs).
        multisampling: anti-aliasing samples (None: the model's ``offsamples``, MuJoCo's
            default 4; 0 is the fastest on CPUs).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        width: int = 640,
        height: int = 480,
        fps: float = 30.0,
        camera: str | None = None,
        shadows: bool = False,
        reflections: bool = False,
        multisampling: int | None = None,
    ):
        self.path = Path(path)
        self.width, self.height = check_size(width, height)
        self.fps = check_fps(fps)
        self.camera = camera
        self.shadows, self.reflections = bool(shadows), bool(reflections)
        self.multisampling = None if multisampling is None else check_multisampling(multisampling)
        check_gl_platform()  # before the run: a backend that cannot start leaves no log behind
        check_ffmpeg()
        self._writer: VideoWriter | None = None
        self._renderer: OffscreenRenderer | None = None
        #: frames written so far in this run
        self.frames = 0

    def validate(self, model: mujoco.MjModel) -> None:
        """Check the options against a model before a run (raises ConfigError)."""
        camera_id(model, self.camera)

    def outputs(self) -> list[Path]:
        """The video."""
        return [self.path]

    def start(self, info: Any) -> None:
        model = info.plant.model
        self.validate(model)
        self._model = model
        self._h = float(info.timestep)
        self._data = mujoco.MjData(model)
        self._next_frame = 0
        self._next_index = 0
        self.frames = 0
        self._renderer = OffscreenRenderer(
            model,
            width=self.width,
            height=self.height,
            camera=self.camera,
            shadows=self.shadows,
            reflections=self.reflections,
            multisampling=self.multisampling,
        )
        try:
            self._writer = VideoWriter(self.path, self.width, self.height, self.fps)
        except BaseException:
            self._renderer.close()
            self._renderer = None
            raise

    def _frame_index(self, j: int) -> int:
        return int(round(j / (self.fps * self._h)))

    def record(self, sample: Any) -> None:
        if sample.index < self._next_index:
            return
        src, data = sample.plant.data, self._data
        data.qpos[:] = src.qpos
        if self._model.nmocap:
            data.mocap_pos[:] = src.mocap_pos
            data.mocap_quat[:] = src.mocap_quat
        update_pose_quantities(self._model, data)
        frame = self._renderer.render(data)
        while self._next_index <= sample.index:  # fps above the sample rate repeats frames
            self._writer.write(frame)
            self.frames += 1
            self._next_frame += 1
            self._next_index = self._frame_index(self._next_frame)

    def finish(self, ok: bool, reason: str | None) -> None:
        try:
            if self._writer is not None:
                self._writer.close()
        finally:
            self._writer = None
            if self._renderer is not None:
                self._renderer.close()
                self._renderer = None


def read_video(path: str | os.PathLike) -> tuple[np.ndarray, dict]:
    """Decode an MP4 with imageio-ffmpeg: frames [n, height, width, 3] uint8 and the meta."""
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    w, h = meta["size"]
    frames = [np.frombuffer(buf, dtype=np.uint8).reshape(h, w, 3) for buf in gen]
    return np.stack(frames) if frames else np.zeros((0, h, w, 3), np.uint8), meta
