"""Meshes as the viewer draws them: decimated to the budget, kept close to the original surface,
small ones untouched, each file read once (no browser)."""

from __future__ import annotations

import os
import shutil

import meshcat.geometry as mg
import numpy as np
import pytest

import robots
from hybridctl.viewer.meshes import (
    TRIANGLE_BUDGET,
    WholeMeshVisualizer,
    decimate,
    mesh_triangles,
    read_ahead,
)


def _sphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    ball = trimesh.creation.icosphere(subdivisions=subdivisions, radius=0.1)
    return np.asarray(ball.vertices), np.asarray(ball.faces)


def test_a_mesh_within_the_budget_is_left_as_it_is() -> None:
    vertices, faces = _sphere(3)  # 1 280 triangles
    colours = np.random.default_rng(0).random(vertices.shape)
    kept, kept_faces, kept_colours = decimate(vertices, faces, 2000, colours)
    np.testing.assert_array_equal(kept, vertices.astype(np.float32))
    np.testing.assert_array_equal(kept_faces, faces)
    np.testing.assert_array_equal(kept_colours, colours.astype(np.float32))


def test_decimation_keeps_the_budget_and_the_surface() -> None:
    """A 0.1 m ball of 20 480 triangles, its vertices repeated per face as CAD exports do, down
    to 2 000: the vertices stay within 1 mm of the sphere and still cover all of it."""
    vertices, faces = _sphere(5)
    soup = vertices[faces].reshape(-1, 3)  # three vertices of its own for every face
    colours = np.where(soup[:, :1] > 0.0, [1.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    small, small_faces, small_colours = decimate(
        soup, np.arange(len(soup)).reshape(-1, 3), 2000, colours
    )
    assert 1500 < len(small_faces) <= 2000
    assert small_faces.max() < len(small) and small_colours is not None
    np.testing.assert_allclose(np.linalg.norm(small, axis=1), 0.1, atol=1e-3)
    directions = small / np.linalg.norm(small, axis=1, keepdims=True)
    assert (directions @ np.eye(3)).max(axis=0).min() > 0.99  # no side of the ball lost
    red = small_colours[:, 0] > 0.5
    assert (small[red, 0] > -2e-3).all() and (small[~red, 0] < 2e-3).all()


def test_anymal_s_foot_is_read_although_its_materials_are_broken() -> None:
    """pycollada drops the node of anymal_foot.dae (a texture surface it names is missing): it is
    read again without materials, its node's 1e-3 scale applied: the lower leg and foot, 36 cm
    long (not 360 m), 6 cm across."""
    leg = robots.load("anymal", chain="LF_FOOT")
    foot = next(g.meshPath for g in leg.visual_model.geometryObjects if "foot" in g.meshPath)
    vertices, faces, _ = mesh_triangles(foot)
    assert len(faces) > 100
    extent = vertices.max(axis=0) - vertices.min(axis=0)
    assert 0.2 < extent.max() < 0.5 and 0.02 < extent.min() < 0.1, extent


def test_each_mesh_file_is_read_once_and_decimated_to_the_budget() -> None:
    leg = robots.load("anymal", chain="LF_FOOT")
    viewer = WholeMeshVisualizer(leg.model, None, leg.visual_model)
    meshes = [g for g in leg.visual_model.geometryObjects if g.meshPath.endswith(".dae")]
    drawn = {g.name: viewer.loadMeshFromFile(g) for g in meshes}
    by_file: dict[str, set[int]] = {}
    for g in meshes:
        by_file.setdefault(g.meshPath, set()).add(id(drawn[g.name]))
    assert all(len(objects) == 1 for objects in by_file.values())
    assert max(len(names) for names in _names_by_file(meshes).values()) == 4  # the thighs
    for mesh in drawn.values():
        geometry = mesh.geometry if isinstance(mesh, mg.Mesh) else mesh
        assert isinstance(geometry, mg.TriangularMeshGeometry)
        assert len(geometry.faces) <= TRIANGLE_BUDGET


def _names_by_file(meshes: list) -> dict[str, list[str]]:
    names: dict[str, list[str]] = {}
    for g in meshes:
        names.setdefault(g.meshPath, []).append(g.name)
    return names


@pytest.mark.parametrize("budget", [3, 0])
def test_a_budget_below_a_tetrahedron_is_refused(budget: int) -> None:
    vertices, faces = _sphere(1)
    with pytest.raises(ValueError, match="at least 4"):
        decimate(vertices, faces, budget)


def test_a_mesh_file_is_read_once_per_version_and_its_arrays_are_read_only(tmp_path) -> None:
    import trimesh

    path = tmp_path / "ball.stl"
    trimesh.creation.icosphere(subdivisions=2, radius=0.1).export(path)
    first = mesh_triangles(path)
    assert mesh_triangles(path) is first  # the same file: not read again
    assert not first[0].flags.writeable and not first[1].flags.writeable
    trimesh.creation.icosphere(subdivisions=1, radius=0.2).export(path)
    stamp = path.stat().st_mtime_ns + 10**9
    os.utime(path, ns=(stamp, stamp))  # another version, even within the clock's resolution
    again = mesh_triangles(path)
    assert len(again[1]) == 80 != len(first[1])
    np.testing.assert_allclose(np.linalg.norm(again[0], axis=1), 0.2)
    path.unlink()
    with pytest.raises(ValueError, match="cannot be read"):
        mesh_triangles(path)


def test_the_meshes_read_ahead_are_the_ones_the_replay_draws(tmp_path, monkeypatch) -> None:
    """A run's replay worker reads the arm's meshes while the run simulates
    (:func:`read_ahead`); drawing the arm afterwards reads no file again."""
    import trimesh

    folder = tmp_path / "meshes"
    arm = robots.load("ur5")
    paths = sorted({g.meshPath for g in arm.visual_model.geometryObjects})
    shutil.copytree(os.path.dirname(paths[0]), folder)  # files no other test has read
    for geometry in arm.visual_model.geometryObjects:
        geometry.meshPath = str(folder / os.path.basename(geometry.meshPath))
    reads = []
    load = trimesh.load
    monkeypatch.setattr(trimesh, "load", lambda *a, **k: reads.append(a[0]) or load(*a, **k))
    read_ahead(arm)
    assert sorted(reads) == sorted({g.meshPath for g in arm.visual_model.geometryObjects})
    assert len(reads) == 7
    reads.clear()
    viewer = WholeMeshVisualizer(arm.model, None, arm.visual_model)
    for geometry in arm.visual_model.geometryObjects:
        viewer.loadMeshFromFile(geometry)
    assert reads == []
