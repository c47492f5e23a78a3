"""A URDF's COLLADA meshes as the viewer draws them: triangles placed by the file's own nodes.

Pinocchio's ``MeshcatVisualizer`` hands a ``.dae`` file to three.js's ColladaLoader in the
browser, which draws example-robot-data's UR meshes apart: shoulder, elbow and wrist covers beside
their links and the forearm displaced, where the same arm's STL collision meshes are whole.
:func:`collada_mesh` reads the file in Python instead (trimesh, with pycollada, which yourdfpy
already needs), with every node's transform and the file's unit applied, and gives meshcat the
triangles with the file's colours per vertex where it has them. :class:`WholeMeshVisualizer` is
Pinocchio's visualizer with that loading of ``.dae`` files; STL and OBJ files load as before.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import meshcat.geometry as mg
import numpy as np
from pinocchio.visualize import MeshcatVisualizer

__all__ = ["WholeMeshVisualizer", "collada_mesh"]

logger = logging.getLogger(__name__)


def collada_mesh(path: str | Path) -> mg.Mesh | mg.TriangularMeshGeometry:
    """The triangles of a COLLADA file, in the frame its URDF geometry is placed in [m]: a
    meshcat ``Mesh`` with the file's colours per vertex, or the bare geometry (which Pinocchio
    colours with the URDF's material) where the file gives no colour per vertex.

    Raises:
        ValueError: the file holds no triangles (trimesh's own error for a file it cannot read).
    """
    import trimesh  # imported here: only a replay or a live view needs it

    mesh = trimesh.load(str(path), force="mesh")
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"the COLLADA file {path} holds no triangles")
    vertices = np.asarray(mesh.vertices, dtype=np.float32)
    faces = np.asarray(mesh.faces, dtype=np.uint32)
    colours = _vertex_colours(mesh, len(vertices))
    if colours is None:  # one colour for the whole mesh: the URDF's, as Pinocchio gives it
        return mg.TriangularMeshGeometry(vertices, faces)
    return mg.Mesh(
        mg.TriangularMeshGeometry(vertices, faces, color=colours),
        mg.MeshPhongMaterial(vertexColors=True),
    )


def _vertex_colours(mesh: Any, count: int) -> np.ndarray | None:
    """The file's colour of each of ``count`` vertices (count, 3) in [0, 1], or None where the
    file gives one colour or none (its materials as trimesh reads them)."""
    visual = mesh.visual
    as_colours = getattr(visual, "to_color", None)  # texture or material: colours per vertex
    rgba = np.asarray((visual if as_colours is None else as_colours()).vertex_colors, np.float32)
    if rgba.ndim != 2 or rgba.shape[0] != count or rgba.shape[1] < 3:
        return None
    return rgba[:, :3] / 255.0


class WholeMeshVisualizer(MeshcatVisualizer):  # type: ignore[misc]
    """Pinocchio's meshcat visualizer, with ``.dae`` meshes read by :func:`collada_mesh`."""

    def loadMeshFromFile(self, geometry_object: Any) -> Any:  # Pinocchio's name for it
        path = geometry_object.meshPath
        if Path(path).suffix.lower() != ".dae":
            return super().loadMeshFromFile(geometry_object)
        try:
            return collada_mesh(path)
        except ValueError as error:
            logger.warning("%s; drawn by Pinocchio's own COLLADA loading instead", error)
            return super().loadMeshFromFile(geometry_object)
