"""Re-render a video of a run from its MCAP log alone.

    python -m iorac_mj.replay LOG.mcap --video OUT.mp4 [--width 640 --height 480 --fps 30]
                              [--camera NAME] [--model MODEL.xml] [--shadows] [--reflections]
                              [--multisampling N] [--no-progress]
    python -m iorac_mj.replay LOG.mcap --rerun OUT.rrd [--model MODEL.xml]
    python -m iorac_mj.replay LOG.mcap --rerun-spawn [--model MODEL.xml]

``--rerun`` writes a Rerun recording of the log instead of a video, ``--rerun-spawn``
opens it in the Rerun viewer (:mod:`iorac_mj.logs.rerun_export`; needs the ``rerun`` extra);
exactly one of ``--video``, ``--rerun`` and ``--rerun-spawn`` is given.

How the poses are applied: the log's ``/tf`` holds world poses of every body. Rather than
writing body poses into ``MjData`` behind MuJoCo's back (geoms, sites, cameras, lights and
tendons would each need their own pose arithmetic), the generalized coordinates are solved
from the poses: a damped Gauss-Newton fit of ``qpos`` on MuJoCo's own kinematics
(``mj_kinematics`` + ``mj_jacBody``, steps through ``mj_integratePos``, warm-started from the
previous sample), then MuJoCo computes everything the renderer reads. The fit must reproduce
the logged poses (residual below ``--tolerance``, default 1e-6 m / rad): a log written by
another model, or by an edited one, fails there with a one-line error. Mocap bodies take
their logged pose directly. Frames between ``/tf`` samples interpolate ``qpos`` on the
configuration manifold (``mj_differentiatePos``/``mj_integratePos``).

The model is the one the log carries: its MJCF and mesh files are attachments of the log
(``model/model.xml``, ``model/meshes/...``), so a log copied to another machine replays
with nothing else. ``--model`` replaces it with an MJCF file; a log without attachments
(written before they existed) falls back to the file named in its metadata
(``model_path``). The model's body names must match the log's. Camera and anti-aliasing
default to those the run's ``--video`` used (the log's metadata).

Errors (missing or unreadable log, a file that is not an MCAP log, log from another model,
unknown camera, odd size, unwritable output or an output that is a folder) are one line on
stderr with exit code 2, found before anything is rendered, and no output file is left.
"""

from __future__ import annotations

import json
import os
import struct
import sys
from collections.abc import Sequence
from pathlib import Path

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from iorac_mj import render  # first: picks the headless GL backend before mujoco loads it
from iorac_mj.errors import UserError
from iorac_mj.logs import (  # noqa: E402
    METADATA_NAME,
    MODEL_FILES_PREFIX,
    TOPIC_TF,
    body_frame_names,
    model_name,
)
from iorac_mj.logs.bulk import MCAP_MAGIC  # noqa: E402
from iorac_mj.logs.model_archive import ModelArchive, compile_archive  # noqa: E402
from iorac_mj.paths import resolve_project_path  # noqa: E402
from iorac_mj.runtime import OneLineParser, positive_float, refuse_input_as_output, run_main  # noqa: E402


class PoseLog:
    """Body poses read from an MCAP log's ``/tf``, and the model the log carries.

    Attributes:
        metadata: the run metadata record (strings).
        times: [n] simulated times [s] (log time minus the epoch).
        frames: child frame names in /tf order.
        pos: [n, len(frames), 3] world positions [m].
        quat: [n, len(frames), 4] world orientations, MuJoCo order (w, x, y, z).
        model: the attached model (MJCF and files), ``None`` when the log has none.
    """

    def __init__(self, path: str | os.PathLike):
        from mcap.exceptions import McapError
        from mcap.reader import make_reader
        from mcap_protobuf.decoder import DecoderFactory

        path = Path(path)
        if not path.is_file():
            raise UserError(
                f"log {path} does not exist" if not path.exists() else f"log {path} is not a file"
            )
        try:
            with open(path, "rb") as f:
                head = f.read(len(MCAP_MAGIC))
                if head != MCAP_MAGIC:
                    raise UserError(f"{path} is not an MCAP file")
                f.seek(0)
                reader = make_reader(f, decoder_factories=[DecoderFactory()])
                metadata = {}
                for record in reader.iter_metadata():
                    if record.name == METADATA_NAME:
                        metadata = dict(record.metadata)
                if not metadata:
                    raise UserError(f"{path} is not an iorac_mj run log (no '{METADATA_NAME}' metadata)")
                epoch = int(metadata["epoch_ns"])
                self.model = self._attached_model(reader, metadata)
                times, pos, quat = [], [], []
                frames: list[str] | None = None
                for _, _, message, decoded in reader.iter_decoded_messages(topics=[TOPIC_TF]):
                    names = [tf.child_frame_id for tf in decoded.transforms]
                    if frames is None:
                        frames = names
                    elif names != frames:
                        raise UserError(f"{path}: /tf frames change during the log")
                    times.append((message.log_time - epoch) * 1e-9)
                    pos.append(
                        [(tf.translation.x, tf.translation.y, tf.translation.z) for tf in decoded.transforms]
                    )
                    quat.append(
                        [
                            (tf.rotation.w, tf.rotation.x, tf.rotation.y, tf.rotation.z)
                            for tf in decoded.transforms
                        ]
                    )
        except UserError:
            raise
        except (McapError, OSError, ValueError, KeyError, EOFError, struct.error) as exc:
            raise UserError(f"cannot read the log {path}: {type(exc).__name__}: {exc}") from None
        if not times:
            raise UserError(f"{path} has no /tf messages to replay")
        self.path = path
        self.metadata = metadata
        self.times = np.asarray(times)
        self.frames = frames or []
        self.pos = np.asarray(pos, dtype=float)
        self.quat = np.asarray(quat, dtype=float)

    @staticmethod
    def _attached_model(reader, metadata: dict[str, str]) -> ModelArchive | None:
        name = metadata.get("model_attachment", "")
        if not name:
            return None
        xml, files = None, {}
        for att in reader.iter_attachments():
            if att.name == name:
                xml = att.data.decode()
            elif att.name.startswith(MODEL_FILES_PREFIX):
                files[att.name[len(MODEL_FILES_PREFIX) :]] = bytes(att.data)
        return None if xml is None else ModelArchive(xml=xml, files=files)


def resolve_model(log: PoseLog, model: str | os.PathLike | None) -> tuple[mujoco.MjModel, str]:
    """Load the replay model (``--model``, else the model attached to the log, else the file
    its metadata names) and check that it is the model the log was written with (same body
    names). Returns the model and where it came from (for messages)."""
    meta = log.metadata
    if model is not None:
        path = Path(model)
        if not path.is_file():
            raise UserError(f"model {path} does not exist")
        source = str(path)
    elif log.model is not None:
        path, source = None, f"the model attached to {log.path.name}"
    else:
        named = meta.get("model_path", "")
        if not named:
            raise UserError(
                f"{log.path} carries no model and names no model file (model '{meta.get('model_name', '?')}'): "
                "pass --model"
            )
        path = resolve_project_path(named)
        if not path.is_file():
            raise UserError(
                f"{log.path} carries no model and its model file {path} does not exist: pass --model"
            )
        source = str(path)
    try:
        m = compile_archive(log.model) if path is None else mujoco.MjModel.from_xml_path(str(path))
    except Exception as exc:
        raise UserError(f"cannot load {source}: {str(exc).splitlines()[0]}") from None
    logged = json.loads(meta.get("body_names", "[]"))
    have = body_frame_names(m)
    if logged != have or log.frames != have[1:]:
        raise UserError(
            f"{log.path} was written with model '{meta.get('model_name', '?')}' (bodies "
            f"{', '.join(logged[1:])}), not with {source} ('{model_name(m)}', bodies {', '.join(have[1:])})"
        )
    return m, source


class QposFromPoses:
    """Generalized coordinates reproducing given world body poses (see the module doc)."""

    def __init__(self, model: mujoco.MjModel, max_iterations: int = 100, damping: float = 1e-9):
        self.model = model
        self.data = mujoco.MjData(model)
        self.max_iterations = max_iterations
        self.damping = damping
        bodies = np.arange(1, model.nbody)
        self.mocap = [(b, int(model.body_mocapid[b])) for b in bodies if model.body_mocapid[b] >= 0]
        self.fit_bodies = [int(b) for b in bodies if model.body_mocapid[b] < 0]
        self.qpos = model.qpos0.copy()
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))

    def _residual(self, pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
        d = self.data
        err = np.zeros(6 * len(self.fit_bodies))
        rot = np.zeros(3)
        for i, b in enumerate(self.fit_bodies):
            err[6 * i : 6 * i + 3] = pos[b - 1] - d.xpos[b]
            mujoco.mju_subQuat(rot, quat[b - 1], d.xquat[b])  # in the body frame
            err[6 * i + 3 : 6 * i + 6] = d.xmat[b].reshape(3, 3) @ rot
        return err

    def solve(self, pos: np.ndarray, quat: np.ndarray) -> tuple[np.ndarray, float]:
        """qpos for poses ``pos`` [nbody-1, 3], ``quat`` [nbody-1, 4] (w, x, y, z), and the
        largest remaining pose error [m or rad]."""
        m, d = self.model, self.data
        for b, mid in self.mocap:
            d.mocap_pos[mid] = pos[b - 1]
            d.mocap_quat[mid] = quat[b - 1]
        q = self.qpos.copy()
        jac = np.zeros((6 * len(self.fit_bodies), m.nv))
        err_max = np.inf
        for _ in range(self.max_iterations):
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            err = self._residual(pos, quat)
            err_max = float(np.max(np.abs(err))) if err.size else 0.0
            if err_max < 1e-12 or m.nv == 0:
                break
            for i, b in enumerate(self.fit_bodies):
                mujoco.mj_jacBody(m, d, self._jacp, self._jacr, b)
                jac[6 * i : 6 * i + 3] = self._jacp
                jac[6 * i + 3 : 6 * i + 6] = self._jacr
            jtj = jac.T @ jac + self.damping * np.eye(m.nv)
            dq = np.linalg.solve(jtj, jac.T @ err)
            mujoco.mj_integratePos(m, q, dq, 1.0)
            if np.max(np.abs(dq)) < 1e-13:
                break
        self.qpos = q
        return q.copy(), err_max


def replay_video(
    log_path: str | os.PathLike,
    video_path: str | os.PathLike,
    *,
    width: int = 640,
    height: int = 480,
    fps: float = 30.0,
    camera: str | None = None,
    free_camera: bool = False,
    model: str | os.PathLike | None = None,
    shadows: bool = False,
    reflections: bool = False,
    multisampling: int | None = None,
    tolerance: float = 1e-6,
    progress: bool = True,
) -> int:
    """Render ``log_path``'s run into ``video_path``; returns the number of frames.

    ``camera`` and ``multisampling`` default to the run's video settings (the log's
    metadata); ``free_camera`` uses MuJoCo's free camera instead. ``progress``: a progress
    bar on a terminal.
    """
    width, height = render.check_size(width, height)
    fps = render.check_fps(fps)
    if multisampling is not None:
        render.check_multisampling(multisampling)
    render.check_output_file(video_path, "video")
    log = PoseLog(log_path)
    m, model_file = resolve_model(log, model)
    if camera is None and not free_camera:
        camera = log.metadata.get("camera") or None
    if free_camera:
        camera = None
    if multisampling is None and log.metadata.get("multisampling"):
        multisampling = render.check_multisampling(int(log.metadata["multisampling"]))
    render.camera_id(m, camera)
    solver = QposFromPoses(m)
    qpos = np.zeros((len(log.times), m.nq))
    worst = 0.0
    for i in range(len(log.times)):
        qpos[i], err = solver.solve(log.pos[i], log.quat[i])
        worst = max(worst, err)
        if err > tolerance:
            raise UserError(
                f"the poses in {log.path} at t = {log.times[i]:.3f} s cannot be reproduced by {model_file} "
                f"(pose error {err:.2g} > {tolerance:g}): the log is from another model"
            )
    renderer = render.OffscreenRenderer(
        m,
        width=width,
        height=height,
        camera=camera,
        shadows=shadows,
        reflections=reflections,
        multisampling=multisampling,
    )
    writer = render.VideoWriter(video_path, width, height, fps)
    data = mujoco.MjData(m)
    try:
        t_end = log.times[-1]
        n_frames = int(np.floor(t_end * fps + 1e-9)) + 1
        dq = np.zeros(m.nv)
        from tqdm import tqdm

        bar = tqdm(
            total=n_frames,
            unit="frame",
            desc="replay",
            leave=False,
            disable=not (progress and sys.stderr.isatty()),
        )
        for j in range(n_frames):
            t = min(j / fps, t_end)
            k = int(np.searchsorted(log.times, t, side="right")) - 1
            k = min(max(k, 0), len(log.times) - 1)
            data.qpos[:] = qpos[k]
            if k + 1 < len(log.times) and t > log.times[k]:
                span = log.times[k + 1] - log.times[k]
                mujoco.mj_differentiatePos(m, dq, span, qpos[k], qpos[k + 1])
                mujoco.mj_integratePos(m, data.qpos, dq, t - log.times[k])
            for b, mid in solver.mocap:
                data.mocap_pos[mid] = log.pos[k, b - 1]
                data.mocap_quat[mid] = log.quat[k, b - 1]
            render.update_pose_quantities(m, data)
            writer.write(renderer.render(data))
            bar.update(1)
        bar.close()
        writer.close()
    except BaseException:
        writer.abort()
        raise
    finally:
        renderer.close()
    return n_frames


PROG = "replay"


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m iorac_mj.replay``: bad input is one line on stderr (exit code 2); Ctrl-C
    and SIGTERM stop it like an experiment (no partial video left; exit code 128 +
    signal)."""
    return run_main(_main, argv, prog=PROG)


def _main(argv: Sequence[str] | None = None) -> int:
    parser = OneLineParser(
        prog="python -m iorac_mj.replay",
        description="Render an MP4 of a run from its MCAP log (poses from /tf applied to the log's model).",
    )
    parser.add_argument("log", help="MCAP log written by an experiment (<out>/<controller>.mcap)")
    output = parser.add_mutually_exclusive_group(required=True)
    output.add_argument("--video", default=None, help="output MP4 file")
    output.add_argument(
        "--rerun", default=None, help="output Rerun recording (.rrd) instead of a video (the 'rerun' extra)"
    )
    output.add_argument(
        "--rerun-spawn",
        action="store_true",
        help="open the run in the Rerun viewer instead (the 'rerun' extra)",
    )
    parser.add_argument("--width", type=int, default=640, help="frame width [px], even (default 640)")
    parser.add_argument("--height", type=int, default=480, help="frame height [px], even (default 480)")
    parser.add_argument("--fps", type=float, default=30.0, help="frames per simulated second (default 30)")
    parser.add_argument(
        "--camera", default=None, help="camera name of the model (default: the camera of the run's --video)"
    )
    parser.add_argument("--free-camera", action="store_true", help="MuJoCo's free camera instead")
    parser.add_argument("--model", default=None, help="MJCF file to use instead of the model the log carries")
    parser.add_argument("--shadows", action="store_true", help="render shadows (slow on CPUs)")
    parser.add_argument("--reflections", action="store_true", help="render reflections (slow on CPUs)")
    parser.add_argument(
        "--multisampling",
        type=int,
        default=None,
        help="anti-aliasing samples (default: the run's --video setting, else the model's; "
        "0 is the fastest on CPUs)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--tolerance",
        type=positive_float,
        default=1e-6,
        help="largest accepted pose error when fitting the model to the log [m, rad]",
    )
    args = parser.parse_args(argv)
    inputs = [args.log, *([args.model] if args.model else [])]
    if args.video is None:
        from iorac_mj.logs.rerun_export import export_rerun

        if args.rerun is not None:
            refuse_input_as_output(args.rerun, inputs, "--rerun")
        counts = export_rerun(args.log, args.rerun, spawn=args.rerun_spawn, model=args.model)
        where = f"wrote {args.rerun}" if args.rerun else "sent to the Rerun viewer"
        print(
            f"{where} ({counts['tf_samples']} pose samples of {counts['bodies']} bodies, {counts['series']} series)"
        )
        return 0
    refuse_input_as_output(args.video, inputs, "--video")
    try:
        n = replay_video(
            args.log,
            args.video,
            width=args.width,
            height=args.height,
            fps=args.fps,
            camera=args.camera,
            free_camera=args.free_camera,
            model=args.model,
            shadows=args.shadows,
            reflections=args.reflections,
            multisampling=args.multisampling,
            tolerance=args.tolerance,
            progress=not args.no_progress,
        )
    except ValueError as exc:
        if isinstance(exc, UserError):
            raise
        raise UserError(str(exc)) from None
    print(f"wrote {args.video} ({n} frames, {args.width}x{args.height} at {args.fps:g} fps)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
