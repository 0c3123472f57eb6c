"""Mesh primitives and binary STL I/O (iorac_mj.assets.meshes).

Checks are analytic: closed-form volumes and extents, a hand-counted edge rule, and the
STL byte layout from the format definition (80-byte header, uint32 count, 50 bytes per
triangle)."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from iorac_mj.assets import meshes as M
from iorac_mj.errors import UserError


def _outward_from(mesh: M.TriMesh, inside_point) -> bool:
    """For a convex (star-shaped) mesh: every face normal points away from an interior point."""
    tri = mesh.vertices[mesh.faces]
    centroids = tri.mean(axis=1)
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return bool(np.all(np.einsum("ij,ij->i", normals, centroids - np.asarray(inside_point)) > 0))


def test_box_is_closed_outward_with_exact_bounds_and_volume():
    mesh = M.box((0.3, 0.2, 0.1), center=(1.0, -2.0, 0.5))
    assert M.is_watertight(mesh)
    assert _outward_from(mesh, (1.0, -2.0, 0.5))
    np.testing.assert_allclose(mesh.bounds(), [[0.85, -2.1, 0.45], [1.15, -1.9, 0.55]], atol=1e-15)
    assert mesh.signed_volume() == pytest.approx(0.3 * 0.2 * 0.1, rel=1e-12)


@pytest.mark.parametrize("segments", [3, 8, 24])
def test_cylinder_volume_and_bounds(segments):
    p0, p1, r = np.array([0.0, 0.0, -0.1]), np.array([0.0, 0.0, 0.4]), 0.05
    mesh = M.cylinder(p0, p1, r, segments=segments)
    assert M.is_watertight(mesh)
    assert _outward_from(mesh, (0, 0, 0.15))
    # inscribed regular polygon: area = n/2 r^2 sin(2 pi / n)
    area = segments / 2 * r**2 * np.sin(2 * np.pi / segments)
    assert mesh.signed_volume() == pytest.approx(area * 0.5, rel=1e-12)
    b = mesh.bounds()
    assert b[0, 2] == pytest.approx(-0.1) and b[1, 2] == pytest.approx(0.4)
    assert np.all(np.abs(b[:, :2]) <= r + 1e-15)


def test_oblique_cylinder_keeps_its_axis_and_radius():
    p0, p1, r = np.array([0.1, 0.2, 0.3]), np.array([-0.2, 0.5, 0.1]), 0.03
    mesh = M.cylinder(p0, p1, r, segments=16)
    assert M.is_watertight(mesh)
    assert _outward_from(mesh, (p0 + p1) / 2)
    axis = (p1 - p0) / np.linalg.norm(p1 - p0)
    rel = mesh.vertices - p0
    s = rel @ axis
    radial = np.linalg.norm(rel - s[:, None] * axis, axis=1)
    assert s.min() == pytest.approx(0.0, abs=1e-15)
    assert s.max() == pytest.approx(np.linalg.norm(p1 - p0), rel=1e-14)
    assert radial.max() == pytest.approx(r, rel=1e-14)


def test_capsule_extent_and_volume_approach_the_analytic_shape():
    p0, p1, r = np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.3, 0.0]), 0.04
    mesh = M.capsule(p0, p1, r, segments=96, rings=24)
    assert M.is_watertight(mesh)
    assert _outward_from(mesh, (0, 0.15, 0))
    b = mesh.bounds()
    assert b[0, 1] == pytest.approx(-r, rel=1e-12) and b[1, 1] == pytest.approx(0.3 + r, rel=1e-12)
    exact = np.pi * r**2 * 0.3 + 4 / 3 * np.pi * r**3
    assert mesh.signed_volume() == pytest.approx(exact, rel=5e-3)
    assert mesh.signed_volume() < exact  # inscribed polyhedron


def test_sphere_volume_converges_and_is_outward():
    mesh = M.sphere((0.5, 0.5, 0.5), 0.2, segments=128, rings=64)
    assert M.is_watertight(mesh)
    assert _outward_from(mesh, (0.5, 0.5, 0.5))
    assert mesh.signed_volume() == pytest.approx(4 / 3 * np.pi * 0.2**3, rel=2e-3)
    np.testing.assert_allclose(np.linalg.norm(mesh.vertices - 0.5, axis=1), 0.2, rtol=1e-14)


def test_watertight_rejects_open_flipped_and_duplicated_faces():
    closed = M.box((1, 1, 1))
    assert M.is_watertight(closed)
    assert not M.is_watertight(M.TriMesh(closed.vertices, closed.faces[1:]))  # a hole
    flipped = closed.faces.copy()
    flipped[0] = flipped[0, ::-1]
    assert not M.is_watertight(M.TriMesh(closed.vertices, flipped))  # inconsistent orientation
    doubled = np.vstack([closed.faces, closed.faces[:1]])
    assert not M.is_watertight(M.TriMesh(closed.vertices, doubled))  # edge shared by three faces
    assert not M.is_watertight(M.TriMesh(closed.vertices, np.zeros((0, 3), int)))


def test_merge_keeps_components_closed_and_volumes_additive():
    a = M.box((1, 1, 1))
    b = M.sphere((3, 0, 0), 0.5)
    both = M.merge([a, b])
    assert M.is_watertight(both)
    assert len(both.vertices) == len(a.vertices) + len(b.vertices)
    assert both.signed_volume() == pytest.approx(a.signed_volume() + b.signed_volume(), rel=1e-12)
    np.testing.assert_allclose(both.bounds(), [[-0.5, -0.5, -0.5], [3.5, 0.5, 0.5]], atol=1e-15)


def test_stl_round_trip_layout_and_determinism(tmp_path):
    mesh = M.merge([M.capsule((0, 0, 0), (0.1, 0.2, 0.0), 0.02), M.box((0.05, 0.05, 0.05), (0.3, 0, 0))])
    path = M.write_stl(tmp_path / "part.stl", mesh, scale=1000.0, header="test part")
    raw = path.read_bytes()
    assert raw[:9] == b"test part"
    assert struct.unpack_from("<I", raw, 80)[0] == len(mesh.faces)
    assert len(raw) == 84 + 50 * len(mesh.faces)
    # first triangle: normal then three float32 vertices, from the format definition
    first = np.frombuffer(raw, "<f4", count=12, offset=84).reshape(4, 3)
    np.testing.assert_allclose(first[1:], mesh.vertices[mesh.faces[0]] * 1000.0, rtol=1e-6)
    tri = mesh.vertices[mesh.faces[0]]
    n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
    np.testing.assert_allclose(first[0], n / np.linalg.norm(n), atol=1e-6)

    back = M.read_stl(path)
    assert len(back.vertices) == len(mesh.vertices)  # duplicates merged
    assert len(back.faces) == len(mesh.faces)
    assert M.is_watertight(back)
    np.testing.assert_allclose(back.bounds(), mesh.bounds() * 1000.0, rtol=1e-6)
    assert back.signed_volume() == pytest.approx(mesh.signed_volume() * 1e9, rel=1e-5)

    again = M.write_stl(tmp_path / "again.stl", mesh, scale=1000.0, header="test part")
    assert again.read_bytes() == raw
    assert not list(tmp_path.glob("*.tmp"))


def test_read_stl_errors_name_the_file(tmp_path):
    with pytest.raises(UserError, match="missing.stl"):
        M.read_stl(tmp_path / "missing.stl")
    bad = tmp_path / "ascii.stl"
    bad.write_text("solid x\n" + " " * 100 + "\nendsolid x\n")
    with pytest.raises(UserError, match="ascii.stl.*not a binary STL"):
        M.read_stl(bad)


def test_primitive_arguments_are_checked():
    with pytest.raises(ValueError, match="box.size"):
        M.box((1, 0, 1))
    with pytest.raises(ValueError, match="coincide"):
        M.cylinder((0, 0, 0), (0, 0, 0), 1.0)
    with pytest.raises(ValueError, match="radius"):
        M.capsule((0, 0, 0), (0, 0, 1), -1.0)


def test_cli_writes_every_robot_mesh_module(tmp_path):
    written = M.generate(tmp_path)
    for robot in M.ROBOTS:
        built = M.robot_meshes(robot)
        if built is None:
            continue
        for name, mesh in built.items():
            path = tmp_path / f"{name}.stl"
            assert path in written
            back = M.read_stl(path)
            assert M.is_watertight(back)
            np.testing.assert_allclose(back.bounds(), mesh.bounds(), atol=1e-6)
