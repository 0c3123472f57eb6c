"""MCAP run logs that open in Foxglove: 3D scene, joint plots, control and estimate plots.

:class:`McapRecorder` is a recorder of :func:`iorac_mj.sim.simulate`. It writes one ``.mcap``
file per run with these topics (every message in protobuf encoding)::

    topic           schema                       rate
    /tf             foxglove.FrameTransforms     tf_rate (default 50 Hz): world -> every body
    /scene          foxglove.SceneUpdate         every scene_period (default 1 s): one
                                                 frame-locked entity per body with its visual
                                                 geoms, plus site markers
    /markers        foxglove.SceneUpdate         tf_rate, only with a ReferencePointMarker
    /joint_states   foxglove.JointStates         control rate: q, qd, effort = controller input
    /reference      foxglove.JointStates         control rate: r, rd, rdd
    /control        iorac_mj.ControlState        control rate: tracking error, feedback and
                                                 total input, disturbance, Lyapunov value
                                                 (when defined) and other controller extras
    /estimates      iorac_mj.ParameterEstimates  estimates_rate (default 50 Hz), only when the
                                                 controller has parameters
    /log            foxglove.Log                 start, options, warnings, end (error on failure)
    /interaction    iorac_mj.Wrench              tf_rate, only with a WrenchArrow (its topic):
                                                 force and moment in the site's frame
    /interaction/arrow  foxglove.SceneUpdate     tf_rate, the force as an arrow at the site

Units: SI (m, rad, s, N·m, kg). Frames: ``world`` is MuJoCo's world frame (z up); every body
frame is named after its MuJoCo body. Foxglove quaternions are (x, y, z, w) while MuJoCo's
are (w, x, y, z): the conversion happens here. A value that is not defined (a controller
without a Lyapunov function, an unknown true parameter value) is left out of its message
(explicit-presence protobuf fields), never NaN.

How it is written: the messages are encoded in batches, every ``batch_period`` simulated
seconds or sooner when a batch would exceed ``chunk_bytes``, from the run's recorded arrays
(those of the :class:`iorac_mj.sim.ArrayRecorder` that
:func:`iorac_mj.interfaces.share_arrays` hands over, else a private one), column by
column with NumPy (:mod:`iorac_mj.logs.bulk`); each batch is one MCAP chunk, compressed
(zstd) and appended by a background thread. Body poses are MuJoCo's kinematics of the
sampled ``qpos`` on a private ``MjData``.

Library choice: ``mcap`` + ``mcap-protobuf-support`` + ``foxglove-schemas-protobuf`` (not
foxglove-sdk): they are already dependencies of the project (the reader side, used by
tests and by :mod:`iorac_mj.replay`, is the same ``mcap`` package); the file's records are
``mcap.records`` written by :class:`iorac_mj.logs.bulk.BulkMcapWriter`, which puts nothing
in the file that was not given to it (no wall clock), so with a fixed epoch the same run
gives a byte-identical file; the custom schemas (``/control``, ``/estimates``) are protobuf
descriptors built here, so one ``mcap_protobuf.decoder.DecoderFactory`` decodes every
message.

Timestamps: ``epoch_ns`` (default 2024-01-01T00:00:00Z) plus the simulated time; log time,
publish time and the messages' own ``timestamp`` fields are all equal.

Meshes are exported as triangle lists from MuJoCo's *compiled* ``mesh_vert``/``mesh_face`` in
the geom's pose (MuJoCo re-centres meshes at compile time and moves that offset into the geom
pose, so the compiled data already is in the right frame; no STL up-axis question either).

The file is written under a unique temporary name in the target folder and renamed when the
run ends, also when it fails or is interrupted (then it holds every batch recorded so far
and its last ``/log`` message is an ERROR saying why), so a log either exists complete and
valid or not at all. Beside it :mod:`iorac_mj.layout` writes ``<name>.layout.json``, a
Foxglove layout made from what the log holds.

What a log carries besides its messages:

* the model actually simulated, as attachments: ``model/model.xml`` (the MJCF of the
  plant's :class:`mujoco.MjSpec`, :meth:`iorac_mj.interfaces.Plant.model_spec`, with full
  precision numbers) and the files it names (``model/meshes/...``), see
  :mod:`iorac_mj.logs.model_archive`; the metadata's ``model_check`` lists the model arrays
  that the attached MJCF does not reproduce (empty, or constants a robot sets after
  compiling, e.g. TAWE's constraint weights);
* the run metadata (record ``iorac_mj.run``): run and model name, body and coordinate
  names, time step, sample count, the options as JSON, the seed, the video's camera and
  anti-aliasing (replay's defaults), package versions (``versions``, JSON).
"""

import dataclasses
import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mcap
import mujoco
import numpy as np
from foxglove_schemas_protobuf.ArrowPrimitive_pb2 import ArrowPrimitive
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.JointState_pb2 import JointState
from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.SpherePrimitive_pb2 import SpherePrimitive
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf import timestamp_pb2
from mcap_protobuf.schema import build_file_descriptor_set

from iorac_mj import __version__
from iorac_mj.errors import ConfigError, UserError
from iorac_mj.logs.bulk import (
    BulkMcapWriter,
    MessageRecords,
    Rows,
    message_records,
    message_records_of,
    timestamp_rows,
)
from iorac_mj.logs.metadata import (
    MODEL_FILES_PREFIX,
    MODEL_XML_ATTACHMENT,
    json_default,
    package_versions,
    relative_to_project,
)
from iorac_mj.logs.model_archive import ModelArchive, archive_spec, compile_archive, model_differences
from iorac_mj.logs.scene import (
    ReferencePointMarker,
    SiteMarkers,
    WrenchArrow,
    body_frame_names,
    build_scene_entities,
    color_message,
    model_name,
    named_id,
)
from iorac_mj.logs.schemas import (
    DEFAULT_EPOCH_NS,
    LOG_LEVELS,
    METADATA_NAME,
    TOPIC_CONTROL,
    TOPIC_ESTIMATES,
    TOPIC_JOINT_STATES,
    TOPIC_LOG,
    TOPIC_MARKERS,
    TOPIC_REFERENCE,
    TOPIC_SCENE,
    TOPIC_TF,
    WORLD_FRAME,
    ControlState,
    NamedValue,
    ParameterEstimate,
    ParameterEstimates,
    Wrench,
)


# ---------------------------------------------------------------------------------------
# The recorder
# ---------------------------------------------------------------------------------------
def _every(rate_hz: float, timestep: float, what: str) -> int:
    if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
        raise ConfigError(f"{what} must be a positive number of Hz, got {rate_hz!r}")
    return max(1, int(round(1.0 / (rate_hz * timestep))))


# Order of the /log lines of one sample: those written before the sample, then those after.
_LOG_BEFORE, _LOG_AFTER = 0, 8


class _Batch:
    """The message records of one chunk: one part per topic, plus the /log lines queued
    (sorted into log order when written)."""

    def __init__(self, log_channel: int) -> None:
        self.parts: list[MessageRecords] = []
        self.log_channel = log_channel
        self.logs: list[tuple[int, int, int, bytes]] = []  # (order key, t_ns, seq, payload)

    def _records(self, logs: list[tuple[int, int, int, bytes]]) -> MessageRecords:
        logs = sorted(logs, key=lambda e: (e[0], e[2]))
        return message_records_of(
            self.log_channel, [e[1] for e in logs], [e[2] for e in logs], [e[3] for e in logs]
        )

    def write(self, writer: BulkMcapWriter) -> None:
        # lines written before a sample go first in the chunk, the others last: readers
        # order messages of equal time by their place in the file
        before = [e for e in self.logs if e[0] % 16 == _LOG_BEFORE]
        after = [e for e in self.logs if e[0] % 16 != _LOG_BEFORE]
        parts = ([self._records(before)] if before else []) + self.parts
        writer.write_chunk(parts + ([self._records(after)] if after else []))


def _num(cls: Any, field: str) -> int:
    """Protobuf field number of ``cls.field``."""
    return cls.DESCRIPTOR.fields_by_name[field].number


def _encode_vector(values: np.ndarray, names: Sequence[str], cls: Any) -> Rows:
    """A Vector3/Quaternion-like message of implicit-presence doubles (columns of ``values``
    in the order of ``names``)."""
    rows = Rows(values.shape[0])
    for i, name in sorted(enumerate(names), key=lambda p: _num(cls, p[1])):
        rows.double(_num(cls, name), values[:, i])
    return rows


@dataclass(frozen=True)
class LogSettings:
    """How a log is sampled and written (the same for every study; a study's own choices,
    its markers, model, camera, are :class:`McapRecorder`'s arguments).

    Attributes:
        tf_rate: rate of ``/tf`` and ``/markers`` [Hz]; rounded to a whole number of plant
            steps.
        scene_period: period of re-sending ``/scene`` [s] (so that seeking shows the scene).
        estimates_rate: rate of ``/estimates`` [Hz].
        state_rate: rate of ``/joint_states``, ``/reference`` and ``/control`` [Hz]; ``None``:
            every control tick. A lower rate keeps every n-th tick (smaller files for long runs).
        epoch_ns: Unix time [ns] of simulated time zero.
        geom_groups: geom groups drawn in ``/scene`` (MuJoCo shows 0-2 by default).
        compression: ``"zstd"``, ``"lz4"`` or ``"none"`` (chunk compression).
        scene_bytes_per_second: budget for re-sending ``/scene`` [bytes per simulated
            second]; a larger scene is re-sent less often (a WARNING in ``/log`` says so).
        batch_period: longest simulated time between batch writes [s].
        chunk_bytes: aim of a batch's size (one MCAP chunk, before compression) [bytes];
            after each batch the next one is made as long as that size allows, from the
            bytes per sample so far (deterministic: it depends on the messages only).

    Raises:
        ConfigError: a rate, period or size that is not a positive number, or an unknown
            compression.
    """

    tf_rate: float = 50.0
    scene_period: float = 1.0
    estimates_rate: float = 50.0
    state_rate: float | None = None
    epoch_ns: int = DEFAULT_EPOCH_NS
    geom_groups: tuple[int, ...] = (0, 1, 2)
    compression: str = "zstd"
    scene_bytes_per_second: float = 1e6
    batch_period: float = 10.0
    chunk_bytes: int = 4 << 20

    def __post_init__(self) -> None:
        for what, rate in (
            ("tf_rate", self.tf_rate),
            ("estimates_rate", self.estimates_rate),
            ("state_rate", self.state_rate),
        ):
            if rate is not None or what != "state_rate":
                _every(rate, 1.0, what)  # validates: a positive number of Hz
        if not (isinstance(self.scene_period, (int, float)) and self.scene_period > 0):
            raise ConfigError(f"scene_period must be a positive number of seconds, got {self.scene_period!r}")
        if not (isinstance(self.scene_bytes_per_second, (int, float)) and self.scene_bytes_per_second > 0):
            raise ConfigError(f"scene_bytes_per_second must be positive, got {self.scene_bytes_per_second!r}")
        period = self.batch_period
        if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0):
            raise ConfigError(f"batch_period must be a positive number of seconds, got {period!r}")
        if not (isinstance(self.chunk_bytes, int) and self.chunk_bytes > 0):
            raise ConfigError(f"chunk_bytes must be a positive number of bytes, got {self.chunk_bytes!r}")
        if self.compression not in COMPRESSIONS:
            raise ConfigError(f"compression must be one of {sorted(COMPRESSIONS)}, got {self.compression!r}")


#: chunk compression name → the MCAP writer's
COMPRESSIONS = {"zstd": "zstd", "lz4": "lz4", "none": ""}


class McapRecorder:
    """Recorder writing one MCAP file per run (see the module docstring for the topics).

    The messages are encoded in batches (every ``batch_period`` simulated seconds, shorter
    when the messages of that long would exceed ``chunk_bytes``, and when the run ends)
    from recorded arrays: those of an :class:`iorac_mj.sim.ArrayRecorder` listed before
    this recorder when :meth:`read_arrays_from` names one (see
    :func:`iorac_mj.interfaces.share_arrays`; then a sample costs this recorder a counter
    check, plus a copy of the generalized coordinates at the ``/tf`` rate and of the
    controller extras the array recorder does not keep, at the control rate), else of a
    private one. Beside the log a Foxglove layout for it is written
    (``<name>.layout.json``, :mod:`iorac_mj.layout`).

    Args:
        path: output file (``.mcap``); its folder must exist and be writable.
        settings: how the log is sampled and written (:class:`LogSettings`); keywords named
            as its fields (``batch_period=0.3``) replace single fields.
        markers: :class:`SiteMarkers`, :class:`ReferencePointMarker` and
            :class:`WrenchArrow` to draw.
        model_path: MJCF file of the plant's model, named in the metadata; its content is
            attached when the plant cannot give its spec (:meth:`Plant.model_spec`).
        reference_names: names of the reference coordinates (``/reference`` joint names);
            default: the measured coordinates' names when the reference has as many,
            else ``r0, r1, ...``. A reference with fewer coordinates than the measurement
            whose names are all measured coordinates (TAWE: q_RUD, q_FE of the 9) gets
            the tracking error ``q[name] - r[name]`` in ``/control``; otherwise the
            tracking error is ``q - r`` when the dimensions agree, else empty.
        camera, multisampling: the video's camera and anti-aliasing, written into the
            metadata as the defaults of :mod:`iorac_mj.replay`.
        layout: write the Foxglove layout beside the log.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        settings: LogSettings | None = None,
        markers: Sequence[SiteMarkers | ReferencePointMarker | WrenchArrow] | None = None,
        model_path: str | os.PathLike | None = None,
        reference_names: Sequence[str] | None = None,
        camera: str | None = None,
        multisampling: int | None = None,
        layout: bool = True,
        **setting: Any,
    ):
        self.path = Path(path)
        unknown = sorted(set(setting) - {f.name for f in dataclasses.fields(LogSettings)})
        if unknown:
            raise ConfigError(f"McapRecorder: unknown argument(s) {', '.join(unknown)}")
        if "geom_groups" in setting:
            setting["geom_groups"] = tuple(setting["geom_groups"])
        self.settings = dataclasses.replace(settings or LogSettings(), **setting)
        st = self.settings
        self.tf_rate = st.tf_rate
        self.estimates_rate = st.estimates_rate
        self.state_rate = st.state_rate
        self.scene_period = float(st.scene_period)
        self.scene_bytes_per_second = float(st.scene_bytes_per_second)
        self.batch_period = float(st.batch_period)
        self.chunk_bytes = st.chunk_bytes
        self.markers = list(markers or ())
        for mk in self.markers:
            if not isinstance(mk, (SiteMarkers, ReferencePointMarker, WrenchArrow)):
                raise ConfigError(
                    f"unknown marker {mk!r}: use SiteMarkers, ReferencePointMarker or WrenchArrow"
                )
        self.model_path = model_path
        self.epoch_ns = int(st.epoch_ns)
        self.geom_groups = tuple(st.geom_groups)
        self._compression = COMPRESSIONS[st.compression]
        self.reference_names = None if reference_names is None else [str(n) for n in reference_names]
        self.camera = camera
        self.multisampling = multisampling
        self.write_layout = bool(layout)
        #: the layout written beside the log (None until a run finished)
        self.layout_path: Path | None = None
        self._given_source: Any = None
        self._writer: BulkMcapWriter | None = None
        self._file = None
        self._tmp: Path | None = None
        self._pending_logs: list[tuple[int, str]] = []
        #: number of messages written per topic (for summaries and tests)
        self.message_counts: dict[str, int] = {}
        #: CPU time the last run's chunks took to compress and write [s] (a background
        #: thread: not part of the recorder's own calls)
        self.chunk_cpu_seconds = 0.0

    # -- public helpers ------------------------------------------------------------------
    def read_arrays_from(self, source: Any) -> None:
        """Encode the next run from ``source``'s arrays (an :class:`iorac_mj.sim.ArrayRecorder`
        recording every sample, listed before this recorder) instead of recording them here."""
        self._given_source = source

    def log(self, message: str, level: str = "warning") -> None:
        """Write a ``/log`` message at the current simulated time (e.g. an experiment's
        warning). ``level``: debug, info, warning or error."""
        if level not in LOG_LEVELS:
            raise ConfigError(f"log level must be one of {sorted(LOG_LEVELS)}, got {level!r}")
        if self._writer is None:
            self._pending_logs.append((LOG_LEVELS[level], message))
        else:
            self._queue_log(max(self._seen, 0), _LOG_AFTER, LOG_LEVELS[level], message)

    def validate(self, model: mujoco.MjModel) -> None:
        """Check the markers against a model before a run (raises ConfigError)."""
        build_scene_entities(model, self.geom_groups, [m for m in self.markers if isinstance(m, SiteMarkers)])
        for mk in self.markers:
            if isinstance(mk, (ReferencePointMarker, WrenchArrow)):
                named_id(model, mujoco.mjtObj.mjOBJ_SITE, mk.site, "site")

    def outputs(self) -> list[Path]:
        """The log and, once written, its layout."""
        return [self.path] + ([self.layout_path] if self.layout_path is not None else [])

    # -- Recorder protocol ---------------------------------------------------------------
    def start(self, info: Any) -> None:
        plant = info.plant
        self._plant = plant
        model: mujoco.MjModel = plant.model
        self._model = model
        h = float(info.timestep)
        self._h = h
        self._n = int(info.n_samples)
        self._tf_every = _every(self.tf_rate, h, "tf_rate")
        self._est_every = _every(self.estimates_rate, h, "estimates_rate")
        self._control_every = int(info.control_every)
        control_period = info.control_every * h
        self._state_every_ticks = (
            1
            if self.state_rate is None
            else max(1, int(round(_every(self.state_rate, h, "state_rate") * h / control_period)))
        )
        self._frames = body_frame_names(model)
        self._coord_names = [str(n) for n in info.coordinate_names]
        self._param_names = [str(n) for n in info.parameter_names]
        true = info.true_parameters
        if true is not None and len(true) != len(self._param_names):
            raise ConfigError(
                f"true_parameters has {len(true)} values but the controller has "
                f"{len(self._param_names)} parameters ({', '.join(self._param_names)})"
            )
        self._true = None if true is None else np.asarray(true, dtype=float)
        self._kin = mujoco.MjData(model)  # private: recorders leave the plant's data alone
        site_markers = [m for m in self.markers if isinstance(m, SiteMarkers)]
        ref_markers = [m for m in self.markers if isinstance(m, ReferencePointMarker)]
        entities, scene_warnings = build_scene_entities(model, self.geom_groups, site_markers)
        self._scene = SceneUpdate(entities=entities)
        # A scene of big CAD meshes re-sent every second would dominate the file: stretch
        # the period so that re-sending costs at most scene_bytes_per_second.
        scene_bytes = self._scene.ByteSize()
        period = max(self.scene_period, scene_bytes / self.scene_bytes_per_second)
        self._scene_every = max(1, int(round(period / h)))
        if period > self.scene_period:
            scene_warnings.append(
                f"the scene is {scene_bytes / 1e6:.1f} MB: re-sent every {self._scene_every * h:g} s "
                f"instead of every {self.scene_period:g} s"
            )
        self._ref_markers = []
        for mk in ref_markers:
            sid = named_id(model, mujoco.mjtObj.mjOBJ_SITE, mk.site, "site")
            self._ref_markers.append((mk, sid))
        self._wrench_arrows = [
            (mk, named_id(model, mujoco.mjtObj.mjOBJ_SITE, mk.site, "site"))
            for mk in self.markers
            if isinstance(mk, WrenchArrow)
        ]
        self._setup_sources(info)
        folder = self.path.parent
        if not folder.is_dir():
            raise UserError(f"cannot write the MCAP log {self.path}: folder {folder} does not exist")
        archive, model_lines = self._model_archive(plant, model)
        self._tmp = folder / f".{self.path.name}.{os.getpid()}-{id(self):x}.partial"  # unique per run
        try:
            self._file = open(self._tmp, "wb")
        except OSError as exc:
            raise UserError(f"cannot write the MCAP log {self.path}: {exc.strerror}") from None
        try:
            self._open_writer(info, model, archive)
            self._queue_log(
                0,
                _LOG_BEFORE,
                Log.INFO,
                (
                    f"run '{info.name}' started: model '{model_name(model)}', {info.n_samples} samples "
                    f"of {h:g} s, control every {info.control_every} steps, "
                    f"{len(self._coord_names)} coordinates ({', '.join(self._coord_names)})"
                ),
            )
            self._queue_log(
                0,
                _LOG_BEFORE,
                Log.INFO,
                "options: " + json.dumps(info.options, sort_keys=True, default=json_default),
            )
            for level, text in model_lines:
                self._queue_log(0, _LOG_BEFORE, level, text)
            for text in scene_warnings:
                self._queue_log(0, _LOG_BEFORE, Log.WARNING, text)
            for level, text in self._pending_logs:
                self._queue_log(0, _LOG_BEFORE, level, text)
            self._pending_logs.clear()
        except BaseException:
            self._abandon()
            raise

    def _setup_sources(self, info: Any) -> None:
        """Where the batches read from, and what this recorder copies itself."""
        from iorac_mj.sim import ArrayRecorder

        given = self._given_source
        self._given_source = None  # one run
        if given is not None and int(given.every) == 1:
            self._source, self._own = given, None
        else:  # standalone: record the arrays here
            self._own = ArrayRecorder()
            self._own.start(info)
            self._source = self._own
        n = self._n
        self._seen = -1
        self._flushed = 0  # samples [0, _flushed) are written
        self._batch_every = max(1, int(round(self.batch_period / self._h)))
        self._next_flush = self._batch_every
        self._next_tf = 0
        self._qpos = np.zeros((n // self._tf_every + 1, self._model.nq))
        nmocap = self._model.nmocap
        self._mocap_pos = np.zeros((n // self._tf_every + 1, nmocap, 3))
        self._mocap_quat = np.zeros((n // self._tf_every + 1, nmocap, 4))
        # WrenchArrow values at the /tf samples (None from the source: no message then)
        self._wrench = np.zeros((n // self._tf_every + 1, len(self._wrench_arrows), 6))
        self._wrench_ok = np.zeros((n // self._tf_every + 1, len(self._wrench_arrows)), bool)
        self._first_tick: int | None = None
        self._next_tick = n  # kept control ticks whose extras are copied here
        self._tick_stride = self._control_every * self._state_every_ticks
        self._extras: list[tuple[str, tuple[int, ...]]] = []  # numeric extras, first tick's order
        self._copied: dict[str, np.ndarray] = {}  # extras copied here, per kept tick
        self._copied_items: list[tuple[str, np.ndarray]] = []
        self._has_lyapunov = False
        self._error_index: np.ndarray | None = None
        self._next_event = 0
        self._seq: dict[str, int] = {}
        self._logs: _Batch | None = None  # the next chunk's /log lines (once the channels exist)
        self._broken = False

    def _model_archive(
        self, plant: Any, model: mujoco.MjModel
    ) -> tuple[ModelArchive | None, list[tuple[int, str]]]:
        """The plant's model as files, and /log lines saying what was attached."""
        self._model_check = ""
        spec = plant.model_spec()
        where = "the plant's spec"
        if spec is None and self.model_path is not None:
            spec = mujoco.MjSpec.from_file(str(self.model_path))
            where = f"{relative_to_project(Path(self.model_path))}"
        if spec is None:
            return None, [
                (Log.WARNING, "no model attached: the plant gave no spec and no model_path was given")
            ]
        try:
            archive = archive_spec(spec)
            compiled = compile_archive(archive)
        except (OSError, ValueError) as exc:
            text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            return None, [
                (Log.WARNING, f"no model attached: the MJCF of {where} cannot be exported ({text})")
            ]
        diff = model_differences(compiled, model)
        self._model_check = ", ".join(diff)
        lines = []
        if diff:
            lines.append(
                (
                    Log.INFO,
                    "the attached model compiles to the simulated one except "
                    f"{', '.join(diff)} (set after compiling, or another model)",
                )
            )
        return archive, lines

    def _open_writer(self, info: Any, model: mujoco.MjModel, archive: ModelArchive | None) -> None:
        w = BulkMcapWriter(self._file, compression=self._compression)
        w.start(profile="", library=f"iorac_mj {__version__} (mcap {mcap.__version__})")
        self._writer = w
        options = json.dumps(info.options, sort_keys=True, default=json_default)
        seed = info.options.get("seed") if isinstance(info.options, dict) else None
        meta = {
            "run_name": str(info.name),
            "model_name": model_name(model),
            "model_path": "" if self.model_path is None else relative_to_project(Path(self.model_path)),
            "model_attachment": MODEL_XML_ATTACHMENT if archive is not None else "",
            "model_check": self._model_check,
            "body_names": json.dumps(self._frames),
            "nq": str(model.nq),
            "timestep": repr(self._h),
            "n_samples": str(info.n_samples),
            "control_every": str(info.control_every),
            "coordinate_names": json.dumps(self._coord_names),
            "parameter_names": json.dumps(self._param_names),
            "epoch_ns": str(self.epoch_ns),
            "tf_period_steps": str(self._tf_every),
            "options": options,
            "seed": "" if seed is None else json.dumps(seed, default=json_default),
            "camera": self.camera or "",
            "multisampling": "" if self.multisampling is None else str(int(self.multisampling)),
            "versions": json.dumps(package_versions(), sort_keys=True),
            "iorac_mj_version": __version__,
            "mujoco_version": mujoco.__version__,
        }
        w.add_metadata(METADATA_NAME, meta)
        if archive is not None:
            w.add_attachment(
                MODEL_XML_ATTACHMENT,
                "application/xml",
                archive.xml.encode(),
                log_time=self.epoch_ns,
                create_time=self.epoch_ns,
            )
            for name, data in archive.files.items():
                media = "model/stl" if name.lower().endswith(".stl") else "application/octet-stream"
                w.add_attachment(
                    MODEL_FILES_PREFIX + name, media, data, log_time=self.epoch_ns, create_time=self.epoch_ns
                )
        topics = [
            (TOPIC_TF, FrameTransforms),
            (TOPIC_SCENE, SceneUpdate),
            (TOPIC_JOINT_STATES, JointStates),
            (TOPIC_REFERENCE, JointStates),
            (TOPIC_CONTROL, ControlState),
            (TOPIC_LOG, Log),
        ]
        if self._ref_markers:
            topics.append((TOPIC_MARKERS, SceneUpdate))
        if self._param_names:
            topics.append((TOPIC_ESTIMATES, ParameterEstimates))
        for mk, _ in self._wrench_arrows:
            topics += [(mk.topic, Wrench), (f"{mk.topic}/arrow", SceneUpdate)]
        schema_ids: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        for topic, cls in topics:
            name = cls.DESCRIPTOR.full_name
            if name not in schema_ids:
                schema_ids[name] = w.register_schema(
                    name, "protobuf", build_file_descriptor_set(cls).SerializeToString()
                )
            self._channels[topic] = w.register_channel(topic, "protobuf", schema_ids[name])
            self.message_counts[topic] = 0
        self._seq = {topic: 0 for topic in self._channels}
        self._logs = _Batch(self._channels[TOPIC_LOG])

    def record(self, sample: Any) -> None:
        # most samples: a counter check (the arrays are read in batches)
        if self._own is not None:
            self._own.record(sample)
        k = self._seen = sample.index
        if k >= self._next_event:
            self._event(sample)

    def _event(self, sample: Any) -> None:
        """The samples where this recorder has something to do: copy the coordinates of a
        /tf sample, the extras of a kept control tick, write a batch."""
        k = sample.index
        if self._first_tick is None and sample.control_tick:
            self._first_tick = k
            self._setup_extras(sample.extras)
        if k == self._next_tf:
            j = k // self._tf_every
            data = sample.plant.data
            self._qpos[j] = data.qpos
            if self._model.nmocap:
                self._mocap_pos[j] = data.mocap_pos
                self._mocap_quat[j] = data.mocap_quat
            for i, (mk, _) in enumerate(self._wrench_arrows):
                value = mk.source(sample)  # reads the plant now: it must be called at the sample
                if value is not None:
                    self._wrench[j, i] = value
                    self._wrench_ok[j, i] = True
            self._next_tf += self._tf_every
        if k == self._next_tick:
            if not sample.control_tick:
                raise ConfigError(f"sample {k} is not a control tick: the runner's ticks are not periodic")
            j = (k - self._first_tick) // self._tick_stride
            extras = sample.extras
            for name, buf in self._copied_items:
                buf[j] = extras[name]
            self._next_tick += self._tick_stride
        if k + 1 >= self._next_flush:
            lo = self._flushed
            size = self._flush(k + 1)
            # the next batch: as long as chunk_bytes allows at this batch's bytes per sample
            fit = int(self.chunk_bytes * (k + 1 - lo) / max(size, 1))
            self._next_flush = k + 1 + max(1, min(self._batch_every, fit))
        if self._first_tick is None:
            self._next_event = k + 1  # until the first tick is seen
        else:
            self._next_event = min(self._next_tf, self._next_tick, self._next_flush - 1)

    def _setup_extras(self, extras: dict[str, Any]) -> None:
        """The numeric extras of the first control tick (their names, shapes and order are
        the log's from then on); those the array source does not keep are copied here."""
        source_arrays = self._source.arrays
        n_kept = len(range(self._first_tick, self._n, self._tick_stride))
        for key, value in extras.items():
            if key == "lyapunov":
                self._has_lyapunov = True
                shape: tuple[int, ...] = ()
            else:
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    arr = np.asarray(value)
                    if arr.dtype.kind not in "biuf":
                        continue
                    shape = arr.shape
                else:
                    shape = ()
                self._extras.append((str(key), shape))
            if key not in source_arrays:
                self._copied[key] = np.full((n_kept,) + shape, np.nan)
        self._copied_items = list(self._copied.items())
        self._next_tick = self._first_tick if self._copied else self._n

    def finish(self, ok: bool, reason: str | None) -> None:
        if self._writer is None:
            return
        if self._broken:  # an error of this recorder: no log rather than a wrong one
            self._abandon()
            return
        try:
            last = self._seen if self._seen >= 0 else 0
            for text in self._mujoco_warnings():
                self._queue_log(last, _LOG_AFTER, Log.WARNING, text)
            if ok:
                self._queue_log(last, _LOG_AFTER, Log.INFO, "run finished")
            else:
                self._queue_log(last, _LOG_AFTER, Log.ERROR, f"run failed: {reason or 'unknown reason'}")
            self._flush(self._seen + 1, final=True)  # the last samples and the closing lines
            self._writer.close_pool()
            self.chunk_cpu_seconds = self._writer.chunk_cpu_seconds
            self._writer.finish()
            self._file.close()
            os.replace(self._tmp, self.path)
        except BaseException:
            self._abandon()
            raise
        finally:
            self._writer = None
            self._file = None
        if self.write_layout:
            from iorac_mj.layout import write_layout

            self.layout_path = write_layout(self.path)

    # -- writing -------------------------------------------------------------------------
    def _time_ns(self, k: int) -> int:
        return self.epoch_ns + int(round(k * self._h * 1e9))

    def _queue_log(self, k: int, slot: int, level: int, text: str) -> None:
        t_ns = self._sample_ns(k)
        stamp = timestamp_pb2.Timestamp(seconds=t_ns // 1_000_000_000, nanos=t_ns % 1_000_000_000)
        payload = Log(timestamp=stamp, level=level, message=text, name="iorac_mj").SerializeToString()
        self._logs.logs.append((k * 16 + slot, t_ns, self._seq[TOPIC_LOG], payload))
        self._seq[TOPIC_LOG] += 1
        self.message_counts[TOPIC_LOG] += 1

    def _sample_ns(self, k: int) -> int:
        """Log time of sample k: the recorded time when the sample is recorded."""
        t = self._source.arrays.get("t") if self._source is not None else None
        if t is not None and 0 <= k < min(len(t), max(self._source.count, 0)):
            return self.epoch_ns + int(round(float(t[k]) * 1e9))
        return self._time_ns(k)

    def _flush(self, upto: int, final: bool = False) -> int:
        """Encode and write the samples [flushed, upto) and the /log lines queued so far as
        one chunk (``final``: also when no sample is left); returns the bytes of the
        samples' messages."""
        lo = self._flushed
        if upto <= lo and not final:
            return 0
        try:
            batch = self._logs
            self._logs = _Batch(self._channels[TOPIC_LOG])
            if upto > lo:
                if self._source.count < upto:
                    raise ConfigError(
                        "the MCAP log reads the arrays of a recorder that has not recorded the sample yet: "
                        "list the ArrayRecorder before the McapRecorder"
                    )
                self._encode(lo, upto, batch)
                self._flushed = upto
            batch.write(self._writer)
            return sum(len(part.data) for part in batch.parts)
        except ConfigError:
            self._broken = True
            raise

    def _encode(self, lo: int, hi: int, batch: _Batch) -> None:
        arrays = self._source.arrays
        t_all = arrays["t"]
        if lo == 0:
            self._check_shapes(arrays)

        def stamps(idx: np.ndarray) -> np.ndarray:
            return self.epoch_ns + np.rint(t_all[idx] * 1e9).astype(np.int64)

        def add(topic: str, idx: np.ndarray, rows: Rows) -> None:
            seq = self._seq[topic] + np.arange(len(idx), dtype=np.int64)
            batch.parts.append(message_records(self._channels[topic], stamps(idx), seq, rows))
            self._seq[topic] += len(idx)
            self.message_counts[topic] += len(idx)

        def every(step: int, start: int = 0) -> np.ndarray:
            first = start + max(0, -(-(lo - start) // step)) * step
            return np.arange(first, hi, step, dtype=np.int64)

        # /scene (the prebuilt scene, restamped)
        scene_idx = every(self._scene_every)
        if len(scene_idx):
            payloads, times = [], stamps(scene_idx).tolist()
            for t_ns in times:
                for ent in self._scene.entities:
                    ent.timestamp.seconds, ent.timestamp.nanos = divmod(t_ns, 1_000_000_000)
                payloads.append(self._scene.SerializeToString())
            seq = self._seq[TOPIC_SCENE]
            batch.parts.append(
                message_records_of(self._channels[TOPIC_SCENE], times, range(seq, seq + len(times)), payloads)
            )
            self._seq[TOPIC_SCENE] += len(times)
            self.message_counts[TOPIC_SCENE] += len(times)
        # /tf and /markers
        tf_idx = every(self._tf_every)
        if len(tf_idx):
            add(TOPIC_TF, tf_idx, self._tf_rows(tf_idx, stamps(tf_idx)))
            for i, (mk, _) in enumerate(self._wrench_arrows):
                ok = self._wrench_ok[tf_idx // self._tf_every, i]
                if ok.any():
                    idx = tf_idx[ok]
                    add(mk.topic, idx, self._wrench_rows(i, idx, stamps(idx)))
                    add(f"{mk.topic}/arrow", idx, self._arrow_rows(i, idx, stamps(idx)))
            if self._ref_markers:
                add(TOPIC_MARKERS, tf_idx, self._marker_rows(tf_idx, stamps(tf_idx), arrays["ref"]))
        # control ticks
        if self._first_tick is not None:
            ticks = every(self._tick_stride, self._first_tick)
            if len(ticks):
                t_ns = stamps(ticks)
                add(TOPIC_JOINT_STATES, ticks, self._joint_rows(ticks, t_ns, arrays))
                add(TOPIC_REFERENCE, ticks, self._reference_rows(ticks, t_ns, arrays))
                add(TOPIC_CONTROL, ticks, self._control_rows(ticks, t_ns, arrays))
        # /estimates
        if self._param_names:
            est = every(self._est_every)
            if len(est):
                add(TOPIC_ESTIMATES, est, self._estimate_rows(est, stamps(est), arrays["p_hat"]))

    def _check_shapes(self, arrays: dict[str, np.ndarray]) -> None:
        n = len(self._coord_names)
        q = arrays["q"]
        if q.shape[1:] != (n,):
            raise ConfigError(
                f"the plant measures {q.shape[1] if q.ndim > 1 else 0} coordinates but names {n} "
                f"({', '.join(self._coord_names)})"
            )
        p = arrays["p_hat"]
        if self._param_names and p.shape[1:] != (len(self._param_names),):
            raise ConfigError(
                f"the controller reports {p.shape[1] if p.ndim > 1 else 0} estimates for "
                f"{len(self._param_names)} parameter names"
            )
        r_dim = arrays["ref"].shape[1]
        if self.reference_names is not None and len(self.reference_names) != r_dim:
            raise ConfigError(
                f"reference_names names {len(self.reference_names)} coordinates but the reference has {r_dim}"
            )
        names = self._ref_names(r_dim)
        self._error_index = (
            np.array([self._coord_names.index(x) for x in names])
            if r_dim != n and set(names) <= set(self._coord_names)
            else None
        )
        if self._ref_markers:
            r = np.asarray(arrays["ref"][0], dtype=float)
            for mk, _ in self._ref_markers:
                qpos = r if mk.to_qpos is None else np.asarray(mk.to_qpos(r), dtype=float)
                if qpos.shape != (self._model.nq,):
                    raise ConfigError(
                        f"ReferencePointMarker('{mk.site}'): the reference has {r.size} coordinates but "
                        f"the model has nq = {self._model.nq}; give to_qpos mapping r to qpos"
                    )

    # -- message layouts ----------------------------------------------------------------
    def _tf_rows(self, idx: np.ndarray, t_ns: np.ndarray) -> Rows:
        # The plant's xpos lags qpos by one step after mj_step: the poses are the kinematics
        # of the sampled qpos, computed on a private MjData.
        m, kin = self._model, self._kin
        rows_j = idx // self._tf_every
        nb = m.nbody
        xpos = np.empty((len(idx), nb, 3))
        xquat = np.empty((len(idx), nb, 4))
        sites = [sid for _, sid in self._wrench_arrows]
        self._site_pos = np.empty((len(idx), len(sites), 3))  # for the wrench arrows
        self._site_mat = np.empty((len(idx), len(sites), 9))
        for i, j in enumerate(rows_j.tolist()):
            kin.qpos[:] = self._qpos[j]
            if m.nmocap:
                kin.mocap_pos[:] = self._mocap_pos[j]
                kin.mocap_quat[:] = self._mocap_quat[j]
            mujoco.mj_kinematics(m, kin)
            xpos[i] = kin.xpos
            xquat[i] = kin.xquat
            if sites:
                self._site_pos[i] = kin.site_xpos[sites]
                self._site_mat[i] = kin.site_xmat[sites]
        self._site_rows = {int(k): i for i, k in enumerate(idx.tolist())}
        out = Rows(len(idx))
        f_ts, f_parent, f_child = (
            _num(FrameTransform, "timestamp"),
            _num(FrameTransform, "parent_frame_id"),
            _num(FrameTransform, "child_frame_id"),
        )
        f_tr, f_rot = _num(FrameTransform, "translation"), _num(FrameTransform, "rotation")
        quat_xyzw = xquat[:, :, [1, 2, 3, 0]]  # Foxglove order
        stamp = timestamp_rows(t_ns)  # the same in every transform
        for b, name in enumerate(self._frames[1:], start=1):
            tf = Rows(len(idx))
            tf.message(f_ts, stamp)
            tf.string(f_parent, WORLD_FRAME)
            tf.string(f_child, name)
            tf.message(f_tr, _encode_vector(xpos[:, b], ("x", "y", "z"), Vector3))
            tf.message(f_rot, _encode_vector(quat_xyzw[:, b], ("x", "y", "z", "w"), Quaternion))
            out.message(_num(FrameTransforms, "transforms"), tf)
        return out

    def _marker_rows(self, idx: np.ndarray, t_ns: np.ndarray, ref: np.ndarray) -> Rows:
        m, kin = self._model, self._kin
        n = len(idx)
        pos = np.empty((len(self._ref_markers), n, 3))
        for i, k in enumerate(idx.tolist()):
            r = np.asarray(ref[k], dtype=float)
            for mi, (mk, sid) in enumerate(self._ref_markers):
                kin.qpos[:] = r if mk.to_qpos is None else np.asarray(mk.to_qpos(r), dtype=float)
                mujoco.mj_kinematics(m, kin)
                pos[mi, i] = kin.site_xpos[sid]
        out = Rows(n)
        F = SceneEntity
        for mi, (mk, _) in enumerate(self._ref_markers):
            d = 2 * float(mk.radius)
            sphere = Rows(n)
            pose = Rows(n)
            pose.message(_num(Pose, "position"), _encode_vector(pos[mi], ("x", "y", "z"), Vector3))
            pose.constant_message(_num(Pose, "orientation"), Quaternion(w=1.0).SerializeToString())
            sphere.message(_num(SpherePrimitive, "pose"), pose)
            sphere.constant_message(_num(SpherePrimitive, "size"), Vector3(x=d, y=d, z=d).SerializeToString())
            sphere.constant_message(
                _num(SpherePrimitive, "color"), color_message(mk.rgba).SerializeToString()
            )
            ent = Rows(n)
            ent.timestamp(_num(F, "timestamp"), t_ns)
            ent.string(_num(F, "frame_id"), WORLD_FRAME)
            ent.string(_num(F, "id"), f"reference/{mk.site}")
            ent.message(_num(F, "spheres"), sphere)
            out.message(_num(SceneUpdate, "entities"), ent)
        return out

    def _wrench_rows(self, i: int, idx: np.ndarray, t_ns: np.ndarray) -> Rows:
        """:class:`WrenchArrow` ``i``'s :data:`Wrench` messages at the samples ``idx``."""
        mk, _ = self._wrench_arrows[i]
        w = self._wrench[idx // self._tf_every, i]
        out = Rows(len(idx))
        out.timestamp(_num(Wrench, "timestamp"), t_ns)
        out.string(_num(Wrench, "frame_id"), mk.site)
        for c, name in enumerate(f"{q}_{a}" for q in ("force", "moment") for a in "xyz"):
            out.double(_num(Wrench, name), w[:, c])
        return out

    def _arrow_rows(self, i: int, idx: np.ndarray, t_ns: np.ndarray) -> Rows:
        """The force of :class:`WrenchArrow` ``i`` as an arrow at its site (world frame); the
        site poses are those :meth:`_tf_rows` computed for these samples."""
        mk, _ = self._wrench_arrows[i]
        w = self._wrench[idx // self._tf_every, i]
        n = len(idx)
        pos = np.empty((n, 3))
        quat = np.empty((n, 4))  # x, y, z, w (Foxglove order)
        length = np.empty(n)
        for r, k in enumerate(idx.tolist()):
            row = self._site_rows[k]
            pos[r] = self._site_pos[row, i]
            force = self._site_mat[row, i].reshape(3, 3) @ w[r, :3]
            size = float(np.linalg.norm(force))
            q = np.array([1.0, 0.0, 0.0, 0.0])
            if size > 0:  # the rotation taking +x (the arrow's axis) onto the force
                axis = np.cross([1.0, 0.0, 0.0], force / size)
                angle = math.atan2(float(np.linalg.norm(axis)), float(force[0] / size))
                if np.linalg.norm(axis) > 1e-12:
                    q = np.r_[math.cos(angle / 2), math.sin(angle / 2) * axis / np.linalg.norm(axis)]
                elif force[0] < 0:
                    q = np.array([0.0, 0.0, 0.0, 1.0])
            quat[r] = q[[1, 2, 3, 0]]
            length[r] = mk.metres_per_newton * size
        A = ArrowPrimitive
        pose = Rows(n)
        pose.message(_num(Pose, "position"), _encode_vector(pos, ("x", "y", "z"), Vector3))
        pose.message(_num(Pose, "orientation"), _encode_vector(quat, ("x", "y", "z", "w"), Quaternion))
        arrow = Rows(n)
        arrow.message(_num(A, "pose"), pose)
        arrow.double(_num(A, "shaft_length"), 0.75 * length)
        arrow.double(_num(A, "shaft_diameter"), np.full(n, 0.004))
        arrow.double(_num(A, "head_length"), 0.25 * length)
        arrow.double(_num(A, "head_diameter"), np.full(n, 0.01))
        arrow.constant_message(_num(A, "color"), color_message(mk.rgba).SerializeToString())
        ent = Rows(n)
        ent.timestamp(_num(SceneEntity, "timestamp"), t_ns)
        ent.string(_num(SceneEntity, "frame_id"), WORLD_FRAME)
        ent.string(_num(SceneEntity, "id"), f"wrench/{mk.site}")
        ent.message(_num(SceneEntity, "arrows"), arrow)
        out = Rows(n)
        out.message(_num(SceneUpdate, "entities"), ent)
        return out

    def _joint_rows(self, idx: np.ndarray, t_ns: np.ndarray, arrays: dict[str, np.ndarray]) -> Rows:
        q, qd, u = arrays["q"][idx], arrays["qd"][idx], arrays["u"][idx]
        n = len(self._coord_names)
        with_effort = u.shape[1] == n
        out = Rows(len(idx))
        out.timestamp(_num(JointStates, "timestamp"), t_ns)
        for j, name in enumerate(self._coord_names):
            js = Rows(len(idx))
            js.string(_num(JointState, "name"), name)
            js.double(_num(JointState, "position"), q[:, j], present=True)
            js.double(_num(JointState, "velocity"), qd[:, j], present=True)
            if with_effort:
                js.double(_num(JointState, "effort"), u[:, j], present=True)
            out.message(_num(JointStates, "joints"), js)
        return out

    def _ref_names(self, dim: int) -> list[str]:
        if self.reference_names is not None:
            return self.reference_names
        if dim == len(self._coord_names):
            return self._coord_names
        return [f"r{j}" for j in range(dim)]

    def _reference_rows(self, idx: np.ndarray, t_ns: np.ndarray, arrays: dict[str, np.ndarray]) -> Rows:
        r, rd, rdd = arrays["ref"][idx], arrays["ref_d"][idx], arrays["ref_dd"][idx]
        out = Rows(len(idx))
        out.timestamp(_num(JointStates, "timestamp"), t_ns)
        for j, name in enumerate(self._ref_names(r.shape[1])):
            js = Rows(len(idx))
            js.string(_num(JointState, "name"), name)
            js.double(_num(JointState, "position"), r[:, j], present=True)
            js.double(_num(JointState, "velocity"), rd[:, j], present=True)
            js.double(_num(JointState, "acceleration"), rdd[:, j], present=True)
            out.message(_num(JointStates, "joints"), js)
        return out

    def _extra(self, name: str, idx: np.ndarray, arrays: dict[str, np.ndarray]) -> np.ndarray:
        """Values of a controller extra at the kept ticks ``idx``, one row per tick."""
        copied = self._copied.get(name)
        if copied is not None:
            values = copied[(idx - self._first_tick) // self._tick_stride]
        else:
            values = arrays[name][idx]
        return np.asarray(values, dtype=float).reshape(len(idx), -1)

    def _control_rows(self, idx: np.ndarray, t_ns: np.ndarray, arrays: dict[str, np.ndarray]) -> Rows:
        q, r = arrays["q"][idx], arrays["ref"][idx]
        F = ControlState
        m = len(idx)
        out = Rows(m)
        out.timestamp(_num(F, "timestamp"), t_ns)
        out.strings(_num(F, "joint_names"), self._coord_names)
        if r.shape[1] == q.shape[1]:
            error = q - r
        elif self._error_index is not None:  # the reference is a subset of the coordinates
            error = q[:, self._error_index] - r
        else:
            error = np.zeros((m, 0))
        out.packed_doubles(_num(F, "tracking_error"), error)
        out.packed_doubles(_num(F, "feedback_torque"), arrays["u_feedback"][idx])
        out.packed_doubles(_num(F, "input"), arrays["u"][idx])
        out.packed_doubles(_num(F, "disturbance"), arrays["disturbance"][idx])
        if self._has_lyapunov:
            v = self._extra("lyapunov", idx, arrays)[:, 0]
            out.double(_num(F, "lyapunov"), v, present=~np.isnan(v))
        for name, shape in self._extras:
            values = self._extra(name, idx, arrays)
            labels = [name] if shape == () else [f"{name}[{i}]" for i in range(values.shape[1])]
            for i, label in enumerate(labels):
                nv = Rows(m)
                nv.string(_num(NamedValue, "name"), label)
                nv.double(_num(NamedValue, "value"), values[:, i])
                out.message(_num(F, "diagnostics"), nv)
        return out

    def _estimate_rows(self, idx: np.ndarray, t_ns: np.ndarray, p_hat: np.ndarray) -> Rows:
        p = np.asarray(p_hat[idx], dtype=float)
        m = len(idx)
        out = Rows(m)
        out.timestamp(_num(ParameterEstimates, "timestamp"), t_ns)
        for i, name in enumerate(self._param_names):
            item = Rows(m)
            item.string(_num(ParameterEstimate, "name"), name)
            item.double(_num(ParameterEstimate, "estimate"), p[:, i])
            if self._true is not None and np.isfinite(self._true[i]):
                item.double(_num(ParameterEstimate, "true_value"), np.full(m, self._true[i]), present=True)
            out.message(_num(ParameterEstimates, "parameters"), item)
        return out

    def _mujoco_warnings(self) -> list[str]:
        return mujoco_warnings(self._plant.data)

    def _abandon(self) -> None:
        """Close and delete the temporary file (a log that cannot be completed)."""
        try:
            if self._writer is not None:
                try:
                    self._writer.close_pool()
                except Exception:  # its error is not the one to report
                    pass
            if self._file is not None:
                self._file.close()
        finally:
            self._writer = None
            self._file = None
            if self._tmp is not None and self._tmp.exists():
                self._tmp.unlink()


def mujoco_warnings(data: mujoco.MjData) -> list[str]:
    """One line per MuJoCo warning raised during the run (``MjData.warning`` counters)."""
    out = []
    for name, w in mujoco.mjtWarning.__members__.items():
        if name == "mjNWARNING":
            continue
        info = data.warning[int(w)]
        if info.number > 0:
            out.append(f"MuJoCo warning {name} raised {info.number} times (last info {info.lastinfo})")
    return out
