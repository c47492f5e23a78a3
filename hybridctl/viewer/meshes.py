"""A URDF's meshes as the viewer draws them: triangles placed by the file's own nodes, decimated
to a budget, each file read once.

COLLADA. Pinocchio's ``MeshcatVisualizer`` hands a ``.dae`` file to three.js's ColladaLoader in
the browser, which draws example-robot-data's UR meshes apart: shoulder, elbow and wrist covers
beside their links and the forearm displaced, where the same arm's STL collision meshes are whole.
:func:`collada_mesh` reads the file in Python instead (trimesh, with pycollada, which yourdfpy
already needs), with every node's transform and the file's unit applied, and gives meshcat the
triangles with the file's colours per vertex where it has them. A file whose materials pycollada
cannot resolve (anymal's foot names a texture surface that is not in the file, and pycollada then
drops the node that uses it) is read again without its materials.

Size. A replay holds every mesh it draws, base64-encoded: 24 to 32 bytes per triangle (float32
vertices, about half as many as triangles, uint32 indices, float32 colours where the file has
colours per vertex), and example-robot-data's CAD exports carry far more
triangles than a view of the whole arm can show (anymal's base 125 000, a Z1 link 56 000).
A mesh of more than :data:`TRIANGLE_BUDGET` triangles is decimated to that many by quadric edge
collapse (:func:`decimate`, the ``fast-simplification`` package, which trimesh's
``simplify_quadric_decimation`` calls too); smaller meshes are left as they are (an STL or OBJ file
of at most that many triangles is still sent as the file, and read by three.js).

Sharing. :class:`WholeMeshVisualizer` reads each file once and gives every geometry object that
names it the same meshcat geometry (the same uuid); the replay page then holds its triangles
once (:mod:`~hybridctl.viewer.static_page`): the four legs of a quadruped share their meshes.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path
from typing import Any

import meshcat.geometry as mg
import numpy as np
from pinocchio.visualize import MeshcatVisualizer

__all__ = [
    "TRIANGLE_BUDGET",
    "WholeMeshVisualizer",
    "collada_mesh",
    "decimate",
    "mesh_triangles",
    "read_ahead",
]

logger = logging.getLogger(__name__)

TRIANGLE_BUDGET = 10_000
"""Most triangles the viewer draws of one mesh file. Chosen from sizes: a mesh at the budget costs
0.24 to 0.32 MB of a replay, so that the 7 distinct mesh files of anymal (one leg moving) make
about 2.3 MB of a 3.3 MB page, and the 9 of a Z1 arm about 2.1 MB of 3.0 MB
(``python benchmarks/bench_replay.py --sizes``); a link seen whole in a view of the arm shows no
difference at this count (a UR5's links have 1 700 to 29 000 triangles)."""

_MERGE_DECIMALS = 7
"""Vertices closer than about 1e-7 m [m] are one vertex before decimation: CAD exports repeat a
vertex for each face (and normal) that meets there, and an edge between two copies is a seam the
decimation cannot collapse across."""

_READ_HERE = (".dae", ".stl", ".obj")
"""Mesh files this module reads (:func:`mesh_triangles`); Pinocchio's visualizer reads others."""


def decimate(
    vertices: np.ndarray,
    faces: np.ndarray,
    budget: int = TRIANGLE_BUDGET,
    colours: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """A mesh of at most ``budget`` triangles, by quadric edge collapse, or the mesh itself.

    A mesh with at most ``budget`` triangles is returned unchanged. Otherwise its coincident
    vertices are merged (to about 1e-7 m) and ``fast_simplification.simplify`` collapses edges
    until ``budget`` triangles remain, each collapse placing the new vertex where the sum of the
    squared distances to the planes of the faces around it is least (Garland and Heckbert's
    quadric error). Each new vertex takes the colour of the nearest vertex of the original mesh.

    Args:
        vertices: (V, 3) [m].
        faces: (F, 3) vertex indices.
        budget: most triangles kept (≥ 4).
        colours: (V, 3) RGB in [0, 1] per vertex, or None.

    Returns:
        vertices (V', 3) float32 [m], faces (F', 3) uint32 with F' ≤ budget, and the colours
        (V', 3) float32 of the new vertices (None without ``colours``).
    """
    if budget < 4:
        raise ValueError(f"a triangle budget must be at least 4; got {budget}")
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if len(faces) <= budget:
        kept = None if colours is None else np.asarray(colours, dtype=np.float32)
        return vertices.astype(np.float32), faces.astype(np.uint32), kept
    import fast_simplification  # imported here: only a replay or a live view needs it
    from trimesh.grouping import unique_rows

    first, inverse = unique_rows(vertices, digits=_MERGE_DECIMALS)
    merged = vertices[first]
    indexed = inverse.reshape(-1)[faces]
    whole = (
        (indexed[:, 0] != indexed[:, 1])
        & (indexed[:, 1] != indexed[:, 2])
        & (indexed[:, 0] != indexed[:, 2])
    )
    indexed = indexed[whole]
    if len(indexed) > budget:
        points, triangles = fast_simplification.simplify(
            merged, indexed.astype(np.int32), target_count=budget
        )
    else:
        points, triangles = merged, indexed
    new_colours = None
    if colours is not None:
        from scipy.spatial import cKDTree

        _, nearest = cKDTree(vertices).query(points)
        new_colours = np.asarray(colours, dtype=np.float32)[nearest]
    return (
        np.asarray(points, dtype=np.float32),
        np.asarray(triangles, dtype=np.uint32),
        new_colours,
    )


def _geometry(
    vertices: np.ndarray, faces: np.ndarray, colours: np.ndarray | None
) -> mg.Mesh | mg.TriangularMeshGeometry:
    if colours is None:  # no colour in the file: the URDF's, as Pinocchio gives it
        return mg.TriangularMeshGeometry(vertices, faces)
    if len(colours) and (colours == colours[0]).all():  # one colour: the material's
        rgb = np.clip(np.round(colours[0] * 255.0), 0, 255).astype(int)
        return mg.Mesh(
            mg.TriangularMeshGeometry(vertices, faces),
            mg.MeshPhongMaterial(color=int(rgb[0]) << 16 | int(rgb[1]) << 8 | int(rgb[2])),
        )
    return mg.Mesh(
        mg.TriangularMeshGeometry(vertices, faces, color=colours),
        mg.MeshPhongMaterial(vertexColors=True),
    )


def mesh_triangles(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The triangles of a mesh file (COLLADA with its nodes and unit applied, STL, OBJ), in the
    frame its URDF geometry is placed in: vertices (V, 3) [m], faces (F, 3), and the file's
    colours (V, 3) in [0, 1] per vertex, or None where it gives one colour or none.

    Each version of a file (its path, size and modification time) is read once per process
    (:func:`read_ahead` reads a robot's while its run simulates); the arrays are read-only.

    Raises:
        ValueError: the file holds no triangles (also trimesh's own error for a file it cannot
            read).
    """
    try:
        status = Path(path).stat()
    except OSError as error:
        raise ValueError(f"the mesh file {path} cannot be read ({error.strerror})") from None
    version = (str(Path(path).resolve()), status.st_size, status.st_mtime_ns)
    read = _TRIANGLES.get(version)
    if read is None:
        read = _TRIANGLES[version] = _read_triangles(Path(path))
    return read


_TRIANGLES: dict[tuple[str, int, int], tuple[np.ndarray, np.ndarray, np.ndarray | None]] = {}
"""What :func:`mesh_triangles` read, by file version."""


def _read_triangles(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    import trimesh  # imported here: only a replay or a live view needs it

    mesh: Any = trimesh.load(str(path), force="mesh")
    if path.suffix.lower() == ".dae" and _is_empty(mesh):
        mesh = _collada_without_materials(path)
    if _is_empty(mesh):
        raise ValueError(f"the mesh file {path} holds no triangles")
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    colours = _vertex_colours(mesh, len(vertices))
    for array in (vertices, faces, colours):
        if array is not None:
            array.setflags(write=False)
    return vertices, faces, colours


def read_ahead(robot: Any) -> None:
    """Load ``robot``'s visual model and read the mesh files a replay draws
    (:func:`mesh_triangles`): about 0.9 s for a UR5, which a run's replay worker spends while
    the run simulates instead of after it. A file that cannot be read is left for the replay
    to say."""
    for geometry in robot.visual_model.geometryObjects:
        path = Path(geometry.meshPath)
        if path.suffix.lower() in _READ_HERE and path.is_file():
            try:
                mesh_triangles(path)
            except ValueError:
                logger.debug("%s not read ahead: the replay says why", path)


def _is_empty(mesh: Any) -> bool:
    faces = getattr(mesh, "faces", None)
    return faces is None or len(faces) == 0


_BOUND_MATERIALS = re.compile(r"<bind_material>.*?</bind_material>", re.DOTALL)


def _collada_without_materials(path: Path) -> Any:
    """The file read with its ``<bind_material>`` elements left out: pycollada drops a node whose
    material it cannot resolve (a texture surface missing), with the triangles under it."""
    import io

    import trimesh

    text = _BOUND_MATERIALS.sub("", path.read_text(encoding="utf-8", errors="replace"))
    logger.debug("%s: materials left out, pycollada could not resolve them", path)
    return trimesh.load(io.BytesIO(text.encode("utf-8")), file_type="dae", force="mesh")


def collada_mesh(
    path: str | Path, budget: int = TRIANGLE_BUDGET
) -> mg.Mesh | mg.TriangularMeshGeometry:
    """The triangles of a COLLADA file, in the frame its URDF geometry is placed in [m],
    decimated to ``budget`` triangles (:func:`decimate`): a meshcat ``Mesh`` with the file's
    colours per vertex, or the bare geometry (which Pinocchio colours with the URDF's material)
    where the file gives no colour per vertex.

    Raises:
        ValueError: the file holds no triangles (trimesh's own error for a file it cannot read).
    """
    vertices, faces, colours = mesh_triangles(path)
    return _geometry(*decimate(vertices, faces, budget, colours))


def _vertex_colours(mesh: Any, count: int) -> np.ndarray | None:
    """The file's colour of each of ``count`` vertices (count, 3) in [0, 1], or None where the
    file gives one colour or none (its materials as trimesh reads them)."""
    visual = getattr(mesh, "visual", None)
    if visual is None or getattr(visual, "kind", None) is None:
        return None
    as_colours = getattr(visual, "to_color", None)  # texture or material: colours per vertex
    rgba = np.asarray((visual if as_colours is None else as_colours()).vertex_colors, np.float32)
    if rgba.ndim != 2 or rgba.shape[0] != count or rgba.shape[1] < 3:
        return None
    return rgba[:, :3] / 255.0


class WholeMeshVisualizer(MeshcatVisualizer):  # type: ignore[misc]
    """Pinocchio's meshcat visualizer, with mesh files read as this module says: COLLADA by
    :func:`collada_mesh`, STL and OBJ files of more than ``budget`` triangles decimated (smaller
    ones sent as they are), each file read once and its geometry shared by every geometry object
    that names it.

    Args:
        budget: most triangles drawn of one mesh file (:data:`TRIANGLE_BUDGET`).
        *args, **kwargs: Pinocchio's ``MeshcatVisualizer(model, collision_model, visual_model)``.
    """

    def __init__(self, *args: Any, budget: int = TRIANGLE_BUDGET, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._budget = budget
        self._read: dict[str, Any] = {}

    def loadMeshFromFile(self, geometry_object: Any) -> Any:  # Pinocchio's name for it
        path = geometry_object.meshPath
        if path in self._read:
            return self._read[path]
        suffix = Path(path).suffix.lower()
        if suffix not in _READ_HERE:
            return super().loadMeshFromFile(geometry_object)
        try:
            vertices, faces, colours = mesh_triangles(path)
        except ValueError as error:
            logger.warning("%s; drawn by Pinocchio's own mesh loading instead", error)
            return super().loadMeshFromFile(geometry_object)
        if suffix != ".dae" and len(faces) <= self._budget:
            drawn = super().loadMeshFromFile(geometry_object)  # small: the file as it is
        else:
            if len(faces) > self._budget:
                logger.debug("%s: %d triangles decimated to %d", path, len(faces), self._budget)
            drawn = _geometry(*decimate(vertices, faces, self._budget, colours))
        self._read[path] = drawn
        return drawn
