"""Meshes as the viewer draws them: decimated to the budget, kept close to the original surface,
small ones untouched, each file read once (no browser)."""

from __future__ import annotations

import meshcat.geometry as mg
import numpy as np
import pytest

import robots
from hybridctl.viewer.meshes import TRIANGLE_BUDGET, WholeMeshVisualizer, decimate, mesh_triangles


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
