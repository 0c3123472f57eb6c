"""A MuJoCo model as a Foxglove scene (``/scene``): one frame-locked entity per body with
its visual geoms as Foxglove primitives (meshes as triangle lists of MuJoCo's compiled
vertices, in the geom's pose), and the markers a study asks for (sites, the reference
point, a wrench arrow)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3

from iorac_mj.errors import ConfigError
from iorac_mj.logs.schemas import WORLD_FRAME

_G = mujoco.mjtGeom
_SPHERE, _ELLIPSOID, _BOX, _PLANE = (
    int(_G.mjGEOM_SPHERE),
    int(_G.mjGEOM_ELLIPSOID),
    int(_G.mjGEOM_BOX),
    int(_G.mjGEOM_PLANE),
)
_CYLINDER, _CAPSULE, _MESH = int(_G.mjGEOM_CYLINDER), int(_G.mjGEOM_CAPSULE), int(_G.mjGEOM_MESH)


# ---------------------------------------------------------------------------------------
# Markers
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SiteMarkers:
    """Spheres at named MuJoCo sites (fixed in their bodies, so sent with ``/scene``), e.g.
    the load-tetrahedron vertices.

    Attributes:
        sites: site names of the plant's model.
        radius: sphere radius [m].
        rgba: colour, components in [0, 1].
        connect: also draw every edge between the sites (all must be on one body).
    """

    sites: Sequence[str]
    radius: float = 0.008
    rgba: tuple[float, float, float, float] = (1.0, 0.55, 0.0, 1.0)
    connect: bool = False


@dataclass(frozen=True)
class ReferencePointMarker:
    """A sphere where ``site`` would be if the joints followed the reference (``/markers``).

    Attributes:
        site: site name of the plant's model (e.g. the end point).
        to_qpos: map from reference coordinates ``r`` to MuJoCo ``qpos``; identity when
            omitted (then ``len(r)`` must equal ``model.nq``).
        radius: sphere radius [m].
        rgba: colour.
    """

    site: str
    to_qpos: Callable[[np.ndarray], np.ndarray] | None = None
    radius: float = 0.012
    rgba: tuple[float, float, float, float] = (0.1, 0.8, 0.2, 0.8)


@dataclass(frozen=True)
class WrenchArrow:
    """A wrench at a site, logged on ``topic`` (:data:`Wrench` message: force and moment in
    the site's frame) and drawn as an arrow of the force at the site on ``topic + "/arrow"``
    (world frame), every ``/tf`` tick, e.g. TAWE's interaction wrench on the hand.

    Attributes:
        site: site name of the plant's model; the wrench is in its frame.
        source: ``sample -> (6,)`` force [N], moment [N m] in the site's frame, or None
            (nothing written for that sample).
        topic: the wrench's topic.
        metres_per_newton: arrow length per newton [m/N].
        rgba: arrow colour.
    """

    site: str
    source: Callable[[Any], np.ndarray | None]
    topic: str = "/interaction"
    metres_per_newton: float = 0.02
    rgba: tuple[float, float, float, float] = (0.9, 0.1, 0.6, 1.0)


# ---------------------------------------------------------------------------------------
# Model -> Foxglove scene
# ---------------------------------------------------------------------------------------
def body_frame_names(model: mujoco.MjModel) -> list[str]:
    """Frame name of every body (body 0 is ``world``); unnamed bodies get ``body<id>``."""
    names = []
    for b in range(model.nbody):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b)
        names.append(WORLD_FRAME if b == 0 else (name or f"body{b}"))
    return names


def model_name(model: mujoco.MjModel) -> str:
    """The model's ``<mujoco model="...">`` name."""
    raw = bytes(model.names)
    return raw[: raw.index(b"\0")].decode()


def geom_rgba(model: mujoco.MjModel, geom: int) -> np.ndarray:
    """The colour MuJoCo renders a geom with: its material's rgba unless the geom sets a
    non-default rgba of its own (same rule as MuJoCo's visualizer)."""
    rgba = model.geom_rgba[geom]
    mat = model.geom_matid[geom]
    if mat >= 0 and np.allclose(rgba, (0.5, 0.5, 0.5, 1.0)):
        return model.mat_rgba[mat].copy()
    return rgba.copy()


def pose_message(pos: Sequence[float], quat_wxyz: Sequence[float]) -> Pose:
    w, x, y, z = (float(v) for v in quat_wxyz)
    px, py, pz = (float(v) for v in pos)
    return Pose(position=Vector3(x=px, y=py, z=pz), orientation=Quaternion(x=x, y=y, z=z, w=w))


def color_message(rgba: Sequence[float]) -> Color:
    r, g, b, a = (float(v) for v in rgba)
    return Color(r=r, g=g, b=b, a=a)


def _offset_along_z(pos: np.ndarray, quat: np.ndarray, dz: float) -> np.ndarray:
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, quat)
    return pos + mat.reshape(3, 3)[:, 2] * dz


def add_geom(entity: SceneEntity, model: mujoco.MjModel, geom: int, plane_half_extent: float = 1.0) -> bool:
    """Append the Foxglove primitive(s) of one geom, in its pose in the body frame.

    Returns False for geom types without a Foxglove counterpart (height fields, SDFs).
    """
    gtype = int(model.geom_type[geom])
    size = model.geom_size[geom]
    pos, quat = model.geom_pos[geom], model.geom_quat[geom]
    color = color_message(geom_rgba(model, geom))
    pose = pose_message(pos, quat)
    if gtype == _SPHERE:
        d = 2 * float(size[0])
        entity.spheres.add(pose=pose, size=Vector3(x=d, y=d, z=d), color=color)
    elif gtype == _ELLIPSOID:
        sx, sy, sz = (2 * float(s) for s in size)
        entity.spheres.add(pose=pose, size=Vector3(x=sx, y=sy, z=sz), color=color)
    elif gtype == _BOX:
        sx, sy, sz = (2 * float(s) for s in size)
        entity.cubes.add(pose=pose, size=Vector3(x=sx, y=sy, z=sz), color=color)
    elif gtype == _PLANE:
        # MuJoCo draws a zero-size plane as infinite; show a finite patch of it
        hx = float(size[0]) or plane_half_extent
        hy = float(size[1]) or plane_half_extent
        entity.cubes.add(pose=pose, size=Vector3(x=2 * hx, y=2 * hy, z=1e-3), color=color)
    elif gtype in (_CYLINDER, _CAPSULE):
        r, half = float(size[0]), float(size[1])  # axis: the geom's local z
        entity.cylinders.add(
            pose=pose,
            size=Vector3(x=2 * r, y=2 * r, z=2 * half),
            bottom_scale=1.0,
            top_scale=1.0,
            color=color,
        )
        if gtype == _CAPSULE:  # Foxglove has no capsule: cylinder + two caps
            for sign in (-1.0, 1.0):
                cap = _offset_along_z(pos, quat, sign * half)
                entity.spheres.add(
                    pose=pose_message(cap, quat), size=Vector3(x=2 * r, y=2 * r, z=2 * r), color=color
                )
    elif gtype == _MESH:
        mesh = model.geom_dataid[geom]
        v0, nv = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        f0, nf = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
        verts = model.mesh_vert[v0 : v0 + nv].tolist()
        faces = model.mesh_face[f0 : f0 + nf].ravel().tolist()
        tri = entity.triangles.add(pose=pose, color=color)
        tri.points.extend(Point3(x=x, y=y, z=z) for x, y, z in verts)
        tri.indices.extend(faces)
    else:
        return False
    return True


def build_scene_entities(
    model: mujoco.MjModel,
    geom_groups: Sequence[int] = (0, 1, 2),
    site_markers: Sequence[SiteMarkers] = (),
    plane_half_extent: float = 1.0,
) -> tuple[list[SceneEntity], list[str]]:
    """One frame-locked entity per body (``id = frame_id = body frame name``) holding the
    visual geoms (group in ``geom_groups``, alpha > 0) and the site markers of that body.

    Returns:
        the entities (bodies without anything visible are left out) and warnings.
    """
    frames = body_frame_names(model)
    entities: dict[int, SceneEntity] = {}
    warnings: list[str] = []

    def entity_of(body: int) -> SceneEntity:
        ent = entities.get(body)
        if ent is None:
            ent = SceneEntity(frame_id=frames[body], id=frames[body], frame_locked=True)
            entities[body] = ent
        return ent

    groups = set(int(g) for g in geom_groups)
    for g in range(model.ngeom):
        if int(model.geom_group[g]) not in groups or geom_rgba(model, g)[3] <= 0:
            continue
        body = int(model.geom_bodyid[g])
        if not add_geom(entity_of(body), model, g, plane_half_extent):
            gname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
            warnings.append(
                f"geom '{gname}' of type {mujoco.mjtGeom(model.geom_type[g]).name} is not "
                "drawn in the Foxglove scene"
            )
    for markers in site_markers:
        ids = [named_id(model, mujoco.mjtObj.mjOBJ_SITE, s, "site") for s in markers.sites]
        bodies = {int(model.site_bodyid[i]) for i in ids}
        if markers.connect and len(bodies) > 1:
            raise ConfigError(
                f"SiteMarkers(connect=True): sites {list(markers.sites)} are on several bodies; "
                "edges can only join sites of one body"
            )
        d = 2 * float(markers.radius)
        for i in ids:
            entity_of(int(model.site_bodyid[i])).spheres.add(
                pose=pose_message(model.site_pos[i], (1, 0, 0, 0)),
                size=Vector3(x=d, y=d, z=d),
                color=color_message(markers.rgba),
            )
        if markers.connect and len(ids) > 1:
            pts = [Point3(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in model.site_pos[ids]]
            pairs = [(a, b) for a in range(len(ids)) for b in range(a + 1, len(ids))]
            entity_of(bodies.pop()).lines.add(
                type=LinePrimitive.LINE_LIST,
                pose=pose_message((0, 0, 0), (1, 0, 0, 0)),
                thickness=0.002,
                scale_invariant=False,
                points=pts,
                indices=[i for pair in pairs for i in pair],
                color=color_message(markers.rgba),
            )
    return [entities[b] for b in sorted(entities)], warnings


def named_id(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str, what: str) -> int:
    i = mujoco.mj_name2id(model, obj, name)
    if i < 0:
        raise ConfigError(f"the model '{model_name(model)}' has no {what} named '{name}'")
    return i
