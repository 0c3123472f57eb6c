"""A run's MCAP log as a Rerun recording (``.rrd``), viewable with the free Rerun viewer.

    python -m iorac_mj.replay LOG.mcap --rerun OUT.rrd     # write a recording
    python -m iorac_mj.replay LOG.mcap --rerun-spawn       # open it in the Rerun viewer

Works from the log alone, like :mod:`iorac_mj.replay`: the scene is the model the log
carries (or ``--model``), the motion is the log's ``/tf``. What the recording holds (one
timeline ``time``: simulated time [s], the log time minus the run's epoch)::

    entity                                  from                 archetype
    world/<body>                            /tf                  Transform3D (world pose, per sample)
    world/<body>/<geom>                     the model            Mesh3D / Boxes3D / Ellipsoids3D /
                                                                 Capsules3D / Cylinders3D (static,
                                                                 in the geom's pose in the body)
    world/<body>/markers[/edges]            /scene               Points3D / LineStrips3D (the site
                                                                 markers the Foxglove scene draws)
    world/reference/<site>                  /markers             Points3D (per sample)
    world/<wrench topic>/arrow              <topic>/arrow        Arrows3D (force at the site, world)
    joint_states/{position,velocity,effort}/<joint>              Scalars
    reference/{position,velocity,acceleration}/<coordinate>      Scalars
    control/{tracking_error,feedback_torque,input,disturbance}/<name>, control/lyapunov,
    control/diagnostics/<extra>             /control             Scalars (EKF, tremor and other
                                                                 controller extras)
    estimates/<parameter>/{estimate,true_value}  /estimates      Scalars
    <wrench topic>/{force,moment}/{x,y,z}   /interaction         Scalars (in the site's frame)
    log                                     /log                 TextLog
    run                                     metadata             TextDocument (and the recording
                                                                 property ``run``)

Element names that are not plain (``x_hat[0]``) become path-safe (``x_hat_0_``); every
series carries its label (:class:`rerun.SeriesLines` ``names``). Fields are taken when the
topic's first message has them (as :mod:`iorac_mj.layout` does). The default blueprint is
the Foxglove layout's: the 3D scene above the log on the left (the camera aimed as the
layout's, :func:`eye_for`), tabs *Tracking*, *Estimates*, *Diagnostics*, *Interaction* and
*Run* (the metadata) on the right, with the same plot titles; Rerun's side panels start
collapsed.

Geometry: MuJoCo's compiled model, as the Foxglove scene: the visual geoms (groups 0-2,
alpha > 0), meshes from ``mesh_vert``/``mesh_face`` (flat-shaded: one normal per face),
each geom's colour as MuJoCo renders it (:func:`iorac_mj.logs.scene.geom_rgba`; a textured
material tints by its texture's mean colour), capsules as Rerun capsules (not a cylinder and
two spheres). Poses are stored by Rerun in single precision (translations and quaternions
are float32: ~1e-7 relative); scalars are doubles.

Reproducibility: the recording id is derived from the log's run metadata (a UUID5), no
wall-clock timeline is written (``send_columns`` only) and the recording's start time is
the run's epoch, so converting a log twice gives the same content (entities, times,
values). The bytes differ: Rerun stamps every chunk and row with a time-based unique id
(TUID) and gives the blueprint a random id.

The file is written under a temporary name in the target folder and renamed when complete;
on any failure it is deleted (no partial ``.rrd``). The rerun-sdk package is optional
(``pip install -e ".[rerun]"``) and imported only here.
"""

from __future__ import annotations

import json
import os
import re
import struct
import tempfile
import uuid
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from iorac_mj.errors import UserError
from iorac_mj.logs.scene import body_frame_names, geom_rgba
from iorac_mj.logs.schemas import (
    TOPIC_CONTROL,
    TOPIC_ESTIMATES,
    TOPIC_JOINT_STATES,
    TOPIC_LOG,
    TOPIC_MARKERS,
    TOPIC_REFERENCE,
    TOPIC_SCENE,
    diagnostic_plots,
)

__all__ = ["RERUN_EXTRA_HINT", "RunSeries", "export_rerun", "import_rerun", "read_run_series", "safe_name"]

#: the install line named when rerun-sdk is missing
RERUN_EXTRA_HINT = 'pip install -e ".[rerun]"'
#: Rerun application id of every recording written here
APPLICATION_ID = "iorac_mj"
#: name of the simulated-time timeline
TIMELINE = "time"
#: estimates per plot (as the Foxglove layout)
ESTIMATES_PER_PLOT = 12
#: namespace of the recording ids (UUID5 of the run metadata)
_RECORDING_NAMESPACE = uuid.UUID("5b0f3c52-8a8e-4d33-9a43-6f1d5f0e2b61")
_G = mujoco.mjtGeom
#: Foxglove Log levels -> Rerun TextLog levels
_LOG_LEVELS = {0: "TRACE", 1: "DEBUG", 2: "INFO", 3: "WARN", 4: "ERROR", 5: "CRITICAL"}


def import_rerun() -> Any:
    """The ``rerun`` module, or a one-line :class:`UserError` naming the extra to install."""
    try:
        import rerun
        import rerun.blueprint  # noqa: F401
    except ImportError:
        raise UserError(f"--rerun needs the rerun-sdk package: {RERUN_EXTRA_HINT}") from None
    return rerun


def safe_name(name: str) -> str:
    """``name`` as one entity-path part: characters other than letters, digits, ``_``,
    ``-`` and ``.`` become ``_`` (``x_hat[0]`` -> ``x_hat_0_``)."""
    return re.sub(r"[^A-Za-z0-9_.\-]", "_", name) or "_"


@dataclass
class Series:
    """Samples of one topic field: ``times_ns`` [n] log times [ns], ``values`` [n, k] and
    the ``names`` of the k elements."""

    times_ns: np.ndarray
    values: np.ndarray
    names: list[str]


@dataclass
class RunSeries:
    """What a log holds besides ``/tf``, decoded into arrays (see the module doc).

    Attributes:
        fields: (topic, field) -> :class:`Series` (``("/control", "lyapunov")`` has one
            element and only the samples where it is defined).
        diagnostics: the controller extras' labels in ``/control`` order.
        estimates: parameter name -> (estimate series, true-value series or None).
        wrenches: wrench topic -> (force series, moment series, frame id).
        arrows: wrench topic -> (times [ns], origins [n, 3], vectors [n, 3], rgba).
        reference_points: marker id -> (times [ns], positions [n, 3], radius [m], rgba).
        logs: (times [ns], levels, texts) of ``/log``.
        scene_markers: body frame -> (points [p, 3], radii [p], rgba [p, 4], edges [e, 2, 3])
            in the body frame (the ``/scene`` spheres at sites and its lines).
    """

    fields: dict[tuple[str, str], Series] = field(default_factory=dict)
    diagnostics: list[str] = field(default_factory=list)
    estimates: dict[str, tuple[Series, Series | None]] = field(default_factory=dict)
    wrenches: dict[str, tuple[Series, Series, str]] = field(default_factory=dict)
    arrows: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, tuple[float, ...]]] = field(
        default_factory=dict
    )
    reference_points: dict[str, tuple[np.ndarray, np.ndarray, float, tuple[float, ...]]] = field(
        default_factory=dict
    )
    logs: tuple[list[int], list[str], list[str]] = field(default_factory=lambda: ([], [], []))
    scene_markers: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = field(
        default_factory=dict
    )


def _quat_rotate_x(quat_xyzw: np.ndarray, length: np.ndarray) -> np.ndarray:
    """``length`` times the x axis rotated by each quaternion (x, y, z, w) [n, 3]."""
    out = np.empty((len(length), 3))
    mat = np.empty(9)
    for i, (x, y, z, w) in enumerate(quat_xyzw):
        mujoco.mju_quat2Mat(mat, np.array([w, x, y, z]))
        out[i] = mat.reshape(3, 3)[:, 0] * length[i]
    return out


def _scene_markers(model: mujoco.MjModel, scene: Any) -> dict[str, tuple[np.ndarray, ...]]:
    """The marker spheres (those at a site of their body) and lines of a ``/scene`` message."""
    frames = body_frame_names(model)
    sites: dict[str, list[np.ndarray]] = {}
    for s in range(model.nsite):
        sites.setdefault(frames[int(model.site_bodyid[s])], []).append(model.site_pos[s])
    out = {}
    for ent in scene.entities:
        at = np.asarray(sites.get(ent.frame_id, []), dtype=float).reshape(-1, 3)
        points, radii, colors = [], [], []
        for sph in ent.spheres:
            p = np.array([sph.pose.position.x, sph.pose.position.y, sph.pose.position.z])
            if len(at) and np.min(np.max(np.abs(at - p), axis=1)) < 1e-9:
                points.append(p)
                radii.append(0.5 * sph.size.x)
                colors.append((sph.color.r, sph.color.g, sph.color.b, sph.color.a))
        edges = []
        for line in ent.lines:
            pts = np.array([(pt.x, pt.y, pt.z) for pt in line.points]).reshape(-1, 3)
            idx = list(line.indices) or list(range(len(pts)))
            edges += [pts[[idx[i], idx[i + 1]]] for i in range(0, len(idx) - 1, 2)]
            if line.color.a > 0 and not colors:
                colors.append((line.color.r, line.color.g, line.color.b, line.color.a))
        if points or edges:
            out[ent.frame_id] = (
                np.array(points).reshape(-1, 3),
                np.array(radii),
                np.array(colors).reshape(-1, 4),
                np.array(edges).reshape(-1, 2, 3),
            )
    return out


def read_run_series(path: str | os.PathLike, model: mujoco.MjModel) -> RunSeries:
    """Decode every topic of the log at ``path`` that the recording shows, except ``/tf``
    (:class:`iorac_mj.replay.PoseLog` reads that); ``model`` is the log's model.

    Raises:
        UserError: the log cannot be read.
    """
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    out = RunSeries()
    raw: dict[str, list[tuple[int, Any]]] = {}
    try:
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            schemas = (
                {ch.topic: summary.schemas[ch.schema_id].name for ch in summary.channels.values()}
                if summary is not None
                else {}
            )
            wanted = [
                t
                for t, s in schemas.items()
                if t in (TOPIC_JOINT_STATES, TOPIC_REFERENCE, TOPIC_CONTROL, TOPIC_ESTIMATES, TOPIC_LOG)
                or s == "iorac_mj.Wrench"
                or t == TOPIC_MARKERS
                or (t.endswith("/arrow") and schemas.get(t[: -len("/arrow")]) == "iorac_mj.Wrench")
            ]
            for _, channel, message, decoded in reader.iter_decoded_messages(
                topics=wanted, log_time_order=True
            ):
                raw.setdefault(channel.topic, []).append((message.log_time, decoded))
            if TOPIC_SCENE in schemas:
                for _, _, _, decoded in reader.iter_decoded_messages(topics=[TOPIC_SCENE]):
                    out.scene_markers = _scene_markers(model, decoded)
                    break
    except UserError:
        raise
    except (McapError, OSError, ValueError, KeyError, EOFError, struct.error) as exc:
        raise UserError(f"cannot read the log {path}: {type(exc).__name__}: {exc}") from None

    def times(topic: str) -> np.ndarray:
        return np.array([t for t, _ in raw[topic]], dtype=np.int64)

    for topic, fields in (
        (TOPIC_JOINT_STATES, ("position", "velocity", "effort")),
        (TOPIC_REFERENCE, ("position", "velocity", "acceleration")),
    ):
        if topic not in raw:
            continue
        first = raw[topic][0][1]
        names = [j.name for j in first.joints]
        for name in fields:
            if first.joints and all(j.HasField(name) for j in first.joints):
                values = np.array([[getattr(j, name) for j in m.joints] for _, m in raw[topic]], dtype=float)
                out.fields[(topic, name)] = Series(times(topic), values.reshape(len(raw[topic]), -1), names)
    if TOPIC_CONTROL in raw:
        msgs = raw[TOPIC_CONTROL]
        first = msgs[0][1]
        joints = list(first.joint_names)
        for name in ("tracking_error", "feedback_torque", "input", "disturbance"):
            k = len(getattr(first, name))
            if not k:
                continue
            values = np.array([list(getattr(m, name)) for _, m in msgs], dtype=float).reshape(len(msgs), k)
            labels = joints if len(joints) == k else [str(i) for i in range(k)]
            if name == "tracking_error" and len(joints) != k:
                ref = out.fields.get((TOPIC_REFERENCE, "position"))
                labels = ref.names if ref is not None and len(ref.names) == k else labels
            out.fields[(TOPIC_CONTROL, name)] = Series(times(TOPIC_CONTROL), values, labels)
        has = np.array([m.HasField("lyapunov") for _, m in msgs])
        if has.any():
            v = np.array([m.lyapunov for _, m in msgs], dtype=float)[has]
            out.fields[(TOPIC_CONTROL, "lyapunov")] = Series(times(TOPIC_CONTROL)[has], v[:, None], ["V"])
        out.diagnostics = [d.name for d in first.diagnostics]
        if out.diagnostics:
            values = np.array([[d.value for d in m.diagnostics] for _, m in msgs], dtype=float)
            out.fields[(TOPIC_CONTROL, "diagnostics")] = Series(
                times(TOPIC_CONTROL), values.reshape(len(msgs), -1), out.diagnostics
            )
    if TOPIC_ESTIMATES in raw:
        msgs = raw[TOPIC_ESTIMATES]
        t = times(TOPIC_ESTIMATES)
        est = np.array([[p.estimate for p in m.parameters] for _, m in msgs], dtype=float)
        for i, p in enumerate(msgs[0][1].parameters):
            true = None
            if p.HasField("true_value"):
                true = Series(
                    t, np.array([[m.parameters[i].true_value] for _, m in msgs]), [f"{p.name} true"]
                )
            out.estimates[p.name] = (Series(t, est[:, i : i + 1], [p.name]), true)
    for topic, msgs in raw.items():
        if schemas.get(topic) == "iorac_mj.Wrench":
            t = times(topic)
            force = np.array([(m.force_x, m.force_y, m.force_z) for _, m in msgs], dtype=float)
            moment = np.array([(m.moment_x, m.moment_y, m.moment_z) for _, m in msgs], dtype=float)
            out.wrenches[topic] = (
                Series(t, force, ["force x", "force y", "force z"]),
                Series(t, moment, ["moment x", "moment y", "moment z"]),
                msgs[0][1].frame_id,
            )
        elif topic.endswith("/arrow"):
            arrows = [(t, m.entities[0].arrows[0]) for t, m in msgs if m.entities and m.entities[0].arrows]
            if not arrows:
                continue
            origins = np.array([(a.pose.position.x, a.pose.position.y, a.pose.position.z) for _, a in arrows])
            quats = np.array(
                [
                    (a.pose.orientation.x, a.pose.orientation.y, a.pose.orientation.z, a.pose.orientation.w)
                    for _, a in arrows
                ]
            )
            length = np.array([a.shaft_length + a.head_length for _, a in arrows])
            c = arrows[0][1].color
            out.arrows[topic[: -len("/arrow")]] = (
                np.array([t for t, _ in arrows], dtype=np.int64),
                origins,
                _quat_rotate_x(quats, length),
                (c.r, c.g, c.b, c.a),
            )
    if TOPIC_MARKERS in raw:
        points: dict[str, list[tuple[int, tuple[float, float, float]]]] = {}
        style: dict[str, tuple[float, tuple[float, ...]]] = {}
        for t, m in raw[TOPIC_MARKERS]:
            for ent in m.entities:
                if ent.spheres:
                    s = ent.spheres[0]
                    points.setdefault(ent.id, []).append(
                        (t, (s.pose.position.x, s.pose.position.y, s.pose.position.z))
                    )
                    style[ent.id] = (0.5 * s.size.x, (s.color.r, s.color.g, s.color.b, s.color.a))
        for mid, rows in points.items():
            out.reference_points[mid] = (
                np.array([t for t, _ in rows], dtype=np.int64),
                np.array([p for _, p in rows], dtype=float),
                *style[mid],
            )
    if TOPIC_LOG in raw:
        out.logs = (
            [t for t, _ in raw[TOPIC_LOG]],
            [_LOG_LEVELS.get(int(m.level), "INFO") for _, m in raw[TOPIC_LOG]],
            [m.message for _, m in raw[TOPIC_LOG]],
        )
    return out


# ---------------------------------------------------------------------------------------
# Model -> Rerun geometry
# ---------------------------------------------------------------------------------------
def _material_rgba(model: mujoco.MjModel, geom: int) -> np.ndarray:
    """:func:`geom_rgba`, tinted by the mean colour of a textured material's texture."""
    rgba = geom_rgba(model, geom)
    mat = int(model.geom_matid[geom])
    if mat < 0 or not np.allclose(model.geom_rgba[geom], (0.5, 0.5, 0.5, 1.0)):
        return rgba
    tex = int(np.atleast_1d(model.mat_texid[mat])[int(mujoco.mjtTextureRole.mjTEXROLE_RGB)])
    if tex >= 0 and int(model.tex_nchannel[tex]) >= 3:
        n = int(model.tex_height[tex] * model.tex_width[tex] * model.tex_nchannel[tex])
        data = model.tex_data[model.tex_adr[tex] : model.tex_adr[tex] + n]
        mean = data.reshape(-1, int(model.tex_nchannel[tex]))[:, :3].mean(axis=0) / 255.0
        rgba = rgba.copy()
        rgba[:3] *= mean
    return rgba


def geom_archetype(rr: Any, model: mujoco.MjModel, geom: int, plane_half_extent: float = 1.0) -> Any | None:
    """The Rerun archetype drawing one geom in its own frame (``None`` for height fields
    and SDFs); the geom's pose in its body is a separate :class:`rerun.Transform3D`."""
    gtype = int(model.geom_type[geom])
    size = model.geom_size[geom]
    color = [_material_rgba(model, geom)]
    if gtype == _G.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=color, fill_mode="solid")
    if gtype == _G.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size[:3]], colors=color, fill_mode="solid")
    if gtype == _G.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size[:3]], colors=color, fill_mode="solid")
    if gtype == _G.mjGEOM_PLANE:  # MuJoCo draws a zero-size plane as infinite: a finite patch
        hx, hy = float(size[0]) or plane_half_extent, float(size[1]) or plane_half_extent
        return rr.Boxes3D(
            half_sizes=[[hx, hy, 5e-4]], centers=[[0, 0, -5e-4]], colors=color, fill_mode="solid"
        )
    if gtype == _G.mjGEOM_CAPSULE:  # Rerun's capsule runs from z = 0 to z = length
        r, half = float(size[0]), float(size[1])
        return rr.Capsules3D(lengths=[2 * half], radii=[r], translations=[[0, 0, -half]], colors=color)
    if gtype == _G.mjGEOM_CYLINDER:
        return rr.Cylinders3D(
            lengths=[2 * float(size[1])], radii=[float(size[0])], colors=color, fill_mode="solid"
        )
    if gtype == _G.mjGEOM_MESH:
        mesh = int(model.geom_dataid[geom])
        v0, nv = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        f0, nf = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
        verts = model.mesh_vert[v0 : v0 + nv].astype(float)
        tri = verts[model.mesh_face[f0 : f0 + nf]]  # [nf, 3, 3]: flat shading, one normal per face
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
        return rr.Mesh3D(
            vertex_positions=tri.reshape(-1, 3),
            vertex_normals=np.repeat(normal, 3, axis=0),
            albedo_factor=color[0],
        )
    return None


def _xyzw(quat_wxyz: np.ndarray) -> np.ndarray:
    return np.asarray(quat_wxyz, dtype=float)[..., [1, 2, 3, 0]]


# ---------------------------------------------------------------------------------------
# Blueprint (the Foxglove layout's arrangement)
# ---------------------------------------------------------------------------------------
def _field_paths(series: RunSeries, topic: str, name: str, only: Sequence[str] | None = None) -> list[str]:
    s = series.fields.get((topic, name))
    if s is None:
        return []
    return [f"/{topic.strip('/')}/{name}/{safe_name(n)}" for n in s.names if only is None or n in only]


def _grid(rrb: Any, views: list[Any], name: str) -> Any:
    return rrb.Grid(*views, grid_columns=1 if len(views) <= 3 else 2, name=name)


def eye_for(body_positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Camera position and look target [m, world] of the Foxglove layout's 3D panel: at
    the centre of the bodies' bounding box, from 3 times its largest side (at least
    0.2 m) away, 60 deg from the vertical and 45 deg about it."""
    lo, hi = body_positions.min(axis=0), body_positions.max(axis=0)
    target = 0.5 * (lo + hi)
    distance = 3.0 * max(float(np.max(hi - lo)), 0.2)
    phi, theta = np.radians(60.0), np.radians(45.0)
    direction = np.array([np.sin(phi) * np.cos(theta), np.sin(phi) * np.sin(theta), np.cos(phi)])
    return target + distance * direction, target


def blueprint_for(rr: Any, series: RunSeries, body_positions: np.ndarray | None = None) -> Any:
    """Rerun blueprint laid out as :func:`iorac_mj.layout.layout_for_log`'s Foxglove layout;
    ``body_positions`` [nbody-1, 3] (world, m: the first /tf sample) aim the 3D view."""
    rrb = rr.blueprint

    def plot(title: str, paths: list[str]) -> Any:
        return rrb.TimeSeriesView(origin="/", contents=paths, name=title)

    tracking = []
    joints = series.fields.get((TOPIC_JOINT_STATES, "position"))
    refs = series.fields.get((TOPIC_REFERENCE, "position"))
    jn, rn = (joints.names if joints else []), (refs.names if refs else [])
    matched = [n for n in rn if n in jn]
    if jn or rn:
        q = _field_paths(series, TOPIC_JOINT_STATES, "position", matched or None)
        tracking.append(
            plot(
                "Joint angles q and reference r [rad]", q + _field_paths(series, TOPIC_REFERENCE, "position")
            )
        )
        rest = [n for n in jn if n not in matched] if matched else []
        if rest:
            tracking.append(
                plot(
                    "Measured coordinates without a reference [rad]",
                    _field_paths(series, TOPIC_JOINT_STATES, "position", rest),
                )
            )
    for name, title in (
        ("tracking_error", "Tracking error [rad]"),
        ("feedback_torque", "Feedback torque [N m]"),
        ("input", "Controller input u [N m]"),
    ):
        if (TOPIC_CONTROL, name) in series.fields:
            tracking.append(plot(title, [f"/control/{name}/**"]))
    if (TOPIC_CONTROL, "lyapunov") in series.fields:
        tracking.append(plot("Lyapunov value", ["/control/lyapunov"]))
    estimates = []
    names = list(series.estimates)
    if names:
        n_plots = -(-len(names) // ESTIMATES_PER_PLOT)
        per_plot = -(-len(names) // n_plots)
        for start in range(0, len(names), per_plot):
            part = names[start : start + per_plot]
            title = f"Parameter estimates {start + 1}-{start + len(part)} of {len(names)}"
            if any(series.estimates[n][1] is not None for n in part):
                title += " and true values"
            estimates.append(plot(title, [f"/estimates/{safe_name(n)}/**" for n in part]))
    labels = list(series.diagnostics)
    separate_error = (TOPIC_CONTROL, "tracking_error") in series.fields
    diagnostics = [
        plot(title, [f"/control/diagnostics/{safe_name(labels[i])}" for i in indices])
        for title, _, indices in diagnostic_plots(labels, tracking_error_plotted=separate_error)
    ]
    interaction = []
    for topic, (_, _, frame) in series.wrenches.items():
        for quantity, unit in (("force", "N"), ("moment", "N m")):
            interaction.append(
                plot(
                    f"{topic}: {quantity} in the frame of {frame or 'its site'} [{unit}]",
                    [f"/{topic.strip('/')}/{quantity}/**"],
                )
            )
    tabs = [
        _grid(rrb, views, title)
        for title, views in (
            ("Tracking", tracking),
            ("Estimates", estimates),
            ("Diagnostics", diagnostics),
            ("Interaction", interaction),
        )
        if views
    ]
    tabs.append(rrb.TextDocumentView(origin="/run", name="Run"))
    eye = None
    if body_positions is not None and len(body_positions):
        position, target = eye_for(np.asarray(body_positions, dtype=float))
        eye = rrb.EyeControls3D(kind="Orbital", position=position, look_target=target, eye_up=[0.0, 0.0, 1.0])
    left = rrb.Vertical(
        rrb.Spatial3DView(origin="/world", name="3D scene", eye_controls=eye),
        rrb.TextLogView(origin="/log", name="/log"),
        row_shares=[3, 1],
    )
    # the side panels start collapsed (as Foxglove's): the layout gets the window
    return rrb.Blueprint(
        rrb.Horizontal(left, rrb.Tabs(*tabs, active_tab=0), column_shares=[1, 1]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed"),
    )


# ---------------------------------------------------------------------------------------
# The recording
# ---------------------------------------------------------------------------------------
def recording_id_for(metadata: dict[str, str]) -> str:
    """The recording id of a log: a UUID5 of its run metadata (sorted JSON)."""
    return str(uuid.uuid5(_RECORDING_NAMESPACE, json.dumps(metadata, sort_keys=True)))


def _metadata_markdown(metadata: dict[str, str]) -> str:
    lines = [f"# Run {metadata.get('run_name', '?')} of model {metadata.get('model_name', '?')}", ""]
    lines += ["| key | value |", "|---|---|"]
    for key in sorted(metadata):
        if key in ("options", "versions"):
            continue
        value = str(metadata[key]).replace("|", "\\|").replace("\n", " ")
        lines.append(f"| {key} | {value} |")
    for key in ("options", "versions"):
        if metadata.get(key):
            try:
                text = json.dumps(json.loads(metadata[key]), indent=2, sort_keys=True)
            except ValueError:
                text = metadata[key]
            lines += ["", f"## {key}", "", "```json", text, "```"]
    return "\n".join(lines) + "\n"


def log_recording(rec: Any, rr: Any, pose_log: Any, model: mujoco.MjModel, series: RunSeries) -> None:
    """Log everything of a run into the recording stream ``rec`` (see the module doc)."""
    meta = pose_log.metadata
    epoch = int(meta["epoch_ns"])

    def time_column(t_ns: np.ndarray) -> Any:
        return rr.TimeColumn(
            TIMELINE, duration=(np.asarray(t_ns, dtype=np.int64) - epoch).astype("timedelta64[ns]")
        )

    def scalars(path: str, s: Series, j: int, label: str) -> None:
        rec.send_columns(
            path, indexes=[time_column(s.times_ns)], columns=rr.Scalars.columns(scalars=s.values[:, j])
        )
        rec.log(path, rr.SeriesLines(names=[label]), static=True)

    rec.send_recording_name(meta.get("run_name", "run"))
    rec.send_recording_start_time_nanos(epoch)
    rec.send_property("run", rr.AnyValues(**{k: str(v) for k, v in sorted(meta.items())}))
    rec.log("/run", rr.TextDocument(_metadata_markdown(meta), media_type=rr.MediaType.MARKDOWN), static=True)
    rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    # the scene: every body's world pose per /tf sample, its geoms fixed in it
    frames = body_frame_names(model)
    tf_t = epoch + np.rint(pose_log.times * 1e9).astype(np.int64)
    tf_time = time_column(tf_t)
    for b in range(1, model.nbody):
        path = f"/world/{safe_name(frames[b])}"
        rec.send_columns(
            path,
            indexes=[tf_time],
            columns=rr.Transform3D.columns(
                translation=pose_log.pos[:, b - 1], quaternion=_xyzw(pose_log.quat[:, b - 1])
            ),
        )
    for g in range(model.ngeom):
        if int(model.geom_group[g]) not in (0, 1, 2) or geom_rgba(model, g)[3] <= 0:
            continue
        shape = geom_archetype(rr, model, g)
        if shape is None:
            continue
        body = int(model.geom_bodyid[g])
        gname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
        path = (
            f"/world/{safe_name(frames[body])}/{safe_name(gname)}" if body else f"/world/{safe_name(gname)}"
        )
        rec.log(
            path,
            rr.Transform3D(translation=model.geom_pos[g], quaternion=_xyzw(model.geom_quat[g])),
            static=True,
        )
        rec.log(path, shape, static=True)
    for frame, (points, radii, colors, edges) in series.scene_markers.items():
        base = f"/world/{safe_name(frame)}/markers" if frame != frames[0] else "/world/markers"
        if len(points):
            rec.log(base, rr.Points3D(points, radii=radii, colors=colors), static=True)
        if len(edges):
            color = colors[:1] if len(colors) else None
            rec.log(f"{base}/edges", rr.LineStrips3D(list(edges), radii=0.001, colors=color), static=True)
    for mid, (t, pos, radius, rgba) in series.reference_points.items():
        path = f"/world/{'/'.join(safe_name(p) for p in mid.split('/'))}"
        rec.send_columns(path, indexes=[time_column(t)], columns=rr.Points3D.columns(positions=pos))
        rec.log(path, rr.Points3D.from_fields(radii=[radius], colors=[rgba]), static=True)
    for topic, (t, origins, vectors, rgba) in series.arrows.items():
        path = f"/world/{topic.strip('/')}/arrow"
        rec.send_columns(
            path, indexes=[time_column(t)], columns=rr.Arrows3D.columns(origins=origins, vectors=vectors)
        )
        rec.log(path, rr.Arrows3D.from_fields(colors=[rgba], radii=[0.002]), static=True)
    # time series
    for (topic, name), s in series.fields.items():
        base = f"/{topic.strip('/')}"
        if name == "lyapunov":
            scalars(f"{base}/lyapunov", s, 0, "V")
            continue
        for j, element in enumerate(s.names):
            label = element if topic != TOPIC_REFERENCE else f"{element} reference"
            if topic == TOPIC_CONTROL and name != "diagnostics":
                label = f"{name} {element}"
            scalars(f"{base}/{name}/{safe_name(element)}", s, j, label)
    for pname, (est, true) in series.estimates.items():
        scalars(f"/estimates/{safe_name(pname)}/estimate", est, 0, pname)
        if true is not None:
            scalars(f"/estimates/{safe_name(pname)}/true_value", true, 0, f"{pname} true")
    for topic, (force, moment, _) in series.wrenches.items():
        for quantity, s in (("force", force), ("moment", moment)):
            for j, c in enumerate("xyz"):
                scalars(f"/{topic.strip('/')}/{quantity}/{c}", s, j, f"{quantity} {c}")
    t_log, levels, texts = series.logs
    if t_log:
        rec.send_columns(
            "/log",
            indexes=[time_column(np.array(t_log, dtype=np.int64))],
            columns=rr.TextLog.columns(text=texts, level=levels),
        )


def check_rerun_output(log_path: str | os.PathLike, rrd_path: str | os.PathLike) -> Path:
    """Fail (one-line :class:`UserError`) unless ``rrd_path`` can be written: not the log
    itself, not a folder, in an existing writable folder."""
    out, log = Path(rrd_path), Path(log_path)
    same = out.resolve() == log.resolve()
    if not same and out.exists() and log.exists():
        same = os.path.samefile(out, log)
    if same:
        raise UserError(f"--rerun {out} is the input log itself: give another output file")
    if out.is_dir():
        raise UserError(f"cannot write the recording {out}: it is a folder")
    if not out.parent.is_dir():
        raise UserError(f"cannot write the recording {out}: folder {out.parent} does not exist")
    if not os.access(out.parent, os.W_OK | os.X_OK):
        raise UserError(f"cannot write the recording {out}: folder {out.parent} is not writable")
    return out


def export_rerun(
    log_path: str | os.PathLike,
    rrd_path: str | os.PathLike | None = None,
    *,
    spawn: bool = False,
    model: str | os.PathLike | None = None,
) -> dict[str, int]:
    """Convert the log at ``log_path`` into a Rerun recording written to ``rrd_path``
    (atomically), and/or streamed to a spawned Rerun viewer (``spawn``). ``model``: an MJCF
    file instead of the model the log carries. Returns counts: ``tf_samples``,
    ``bodies``, ``series`` (scalar entities).

    Raises:
        UserError: rerun-sdk missing, bad log, bad output path (found before writing).
    """
    from iorac_mj.replay import PoseLog, resolve_model

    if (rrd_path is None) == (not spawn):
        raise UserError("export_rerun: give either an output file or spawn=True")
    if rrd_path is not None:
        rrd_path = check_rerun_output(log_path, rrd_path)
    rr = import_rerun()
    pose_log = PoseLog(log_path)
    m, _ = resolve_model(pose_log, model)
    series = read_run_series(log_path, m)
    blueprint = blueprint_for(rr, series, pose_log.pos[0])
    rec = rr.RecordingStream(
        APPLICATION_ID, recording_id=recording_id_for(pose_log.metadata), send_properties=False
    )
    tmp: Path | None = None
    try:
        if rrd_path is not None:
            fd, name = tempfile.mkstemp(prefix=f".{rrd_path.name}.", suffix=".partial", dir=rrd_path.parent)
            os.close(fd)
            tmp = Path(name)
            rec.save(tmp, default_blueprint=blueprint)
        else:
            rec.spawn(default_blueprint=blueprint)
        log_recording(rec, rr, pose_log, m, series)
        rec.flush()
        rec.disconnect()
        if tmp is not None:
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
            os.replace(tmp, rrd_path)
            tmp = None
    finally:
        if tmp is not None:
            try:
                rec.disconnect()
            finally:
                tmp.unlink(missing_ok=True)
    n_series = sum(len(s.names) for s in series.fields.values()) + sum(
        1 + (t is not None) for _, t in series.estimates.values()
    )
    n_series += 6 * len(series.wrenches)
    return {"tf_samples": len(pose_log.times), "bodies": m.nbody - 1, "series": n_series}
