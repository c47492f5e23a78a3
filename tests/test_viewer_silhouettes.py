"""The viewer draws each mesh family where the robot's collision meshes are (Chromium silhouettes).

For each mesh format and family the listed robots use, the robot's visual meshes are drawn as the
replays draw them (:class:`~hybridctl.viewer.scene.ConstraintScene`: COLLADA read with its nodes,
meshes decimated to the triangle budget, files shared), and, separately, its collision meshes read
by another route (trimesh in the test, placed by Pinocchio's collision placements), at the same q
and the same camera, on a plain white background, every mesh painted with an unlit flat colour (one
per link). The robot-vs-background masks of the two pictures must overlap (IoU) above a threshold
chosen from measurement; moving the largest visual part by 3 cm across the view must bring the IoU
below it.

Measured at 320 × 240 px (whole-robot IoU at the test's q; at a second q; with the largest part
moved by 3 cm), on Debian's chromium 156 with SwiftShader:

=====================  =================================  ==================  ===============
family                 robot                              IoU (two q)         part moved 3 cm
=====================  =================================  ==================  ===============
COLLADA, node frames   ur5 (collision: STL)               0.995, 0.996        0.835
COLLADA, no node       z1 (its two STL collision links)   0.999, 1.000        0.644
COLLADA, node frames   panda (collision: coarser STL)     0.937, 0.965        0.854
STL                    talos_arm (collision: STL)         0.994, 0.980        0.908
OBJ                    solo8, one leg (same OBJ files)    1.000, 1.000        0.882
=====================  =================================  ==================  ===============

Hence :data:`THRESHOLD` 0.95, and 0.92 for the Panda, whose collision meshes are hulls visibly
fatter than its visual meshes. Only links that have both a visual and a collision mesh file are
compared (primitive collision shapes, a cylinder for a Z1 link, are not meshes of the link).
"""

from __future__ import annotations

import functools
import io
import itertools
from pathlib import Path
from typing import Any

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
import pytest
from test_viewer import ARTIFACTS, TIMEOUT_MS, browser  # noqa: F401 (a fixture)

import robots
from hybridctl.viewer.framing import WorkingArea
from hybridctl.viewer.scene import ConstraintScene
from hybridctl.viewer.static_page import RecordedScene
from hybridctl.viewer.style import SceneStyle
from robots.loading import available_models

THRESHOLD = 0.95
"""Least whole-robot IoU of the visual and collision silhouettes (see the module docstring)."""

DISPLACEMENT = 0.03
"""How far the largest visual part is moved across the view [m]."""

WHITE = (1.0, 1.0, 1.0)
PALETTE = np.array([c for c in itertools.product((0.0, 0.5, 1.0), repeat=3) if c != WHITE])
"""One flat colour per link (26), none of them the background's."""

MESH_FILES = (".dae", ".stl", ".obj")

_models = functools.cache(available_models)
"""Every loadable model (builds each once: about a second)."""


def _configuration(robot: robots.Robot) -> np.ndarray:
    """A fixed configuration away from the neutral one (each joint moved by up to 1 rad)."""
    rng = np.random.default_rng(0)
    step = np.clip(0.5 * rng.standard_normal(robot.nv), -1.0, 1.0)
    return robot.integrate(robot.neutral(), step, check=False)


def _silhouette_page(name: str, chain: str | None) -> tuple[str, dict[str, int], dict[str, int]]:
    """The page with the robot's visual meshes (``/meshcat/robot``, as a replay draws them)
    and its collision meshes (``/meshcat/reference``), and the link index (a palette colour)
    of each node of either, -1 for a visual mesh whose link has no collision mesh."""
    robot = robots.load(name, chain=chain)
    entry = _models()[name]
    collision = pin.buildGeomFromUrdf(
        robot.model,
        str(entry.urdf),
        pin.GeometryType.COLLISION,
        package_dirs=[str(p) for p in entry.package_dirs],
    )

    def meshes(model: pin.GeometryModel) -> dict[str, Any]:
        return {g.name: g for g in model.geometryObjects if g.meshPath.lower().endswith(MESH_FILES)}

    visual, reference = meshes(robot.visual_model), meshes(collision)
    links = sorted(
        {g.parentFrame for g in visual.values()} & {g.parentFrame for g in reference.values()}
    )
    assert links, f"{name}: no link has both a visual and a collision mesh"
    q = _configuration(robot)
    data, placements = robot.model.createData(), collision.createData()
    pin.forwardKinematics(robot.model, data, q)
    pin.updateGeometryPlacements(robot.model, data, collision, placements)

    import trimesh

    recording = RecordedScene()
    vis = meshcat.Visualizer(window=recording)
    scene = ConstraintScene(vis, robot, SceneStyle(background=(WHITE, WHITE)))
    points = []
    for geometry in reference.values():
        if geometry.parentFrame not in links:
            continue
        mesh = trimesh.load(geometry.meshPath, force="mesh")
        vertices = np.asarray(mesh.vertices) * geometry.meshScale
        T = placements.oMg[collision.getGeometryId(geometry.name)].homogeneous
        points.append(vertices @ T[:3, :3].T + T[:3, 3])
        node = vis["reference"][geometry.name]
        node.set_object(mg.TriangularMeshGeometry(vertices, mesh.faces), mg.MeshBasicMaterial())
        node.set_transform(T)
    cloud = np.vstack(points)
    center = 0.5 * (cloud.min(axis=0) + cloud.max(axis=0))
    radius = float(np.linalg.norm(cloud - center, axis=1).max())
    scene.frame(WorkingArea(center, 0.8 * radius, None, center))  # the meshes fill the view
    scene.update(q)
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)

    def link(geometry: Any) -> int:
        return links.index(geometry.parentFrame) if geometry.parentFrame in links else -1

    return (
        recording.page(f"{name} silhouettes"),
        {n: link(g) for n, g in visual.items()},
        {n: link(g) for n, g in reference.items() if g.parentFrame in links},
    )


PAINT = """([visual, reference, palette]) => {
    viewer.gui.domElement.style.display = "none";
    const root = viewer.scene_tree.children.meshcat, THREE = MeshCat.THREE;
    const paint = (node, index) => {
        node.object.visible = index >= 0;
        if (index < 0) return;
        const flat = new THREE.MeshBasicMaterial({color: new THREE.Color(...palette[index])});
        node.object.traverse((o) => { if (o.isMesh) o.material = flat; });
    };
    for (const [name, i] of Object.entries(visual)) paint(root.children.robot.children.visuals.children[name], i);
    for (const [name, i] of Object.entries(reference)) paint(root.children.reference.children[name], i);
    root.children.target.object.visible = false;
}"""  # noqa: E501

SHOW = """(robot) => {
    const root = viewer.scene_tree.children.meshcat;
    root.children.robot.object.visible = robot;
    root.children.reference.object.visible = !robot;
    viewer.set_dirty();
}"""

MOVE = """([names, offset]) => {
    const visuals = viewer.scene_tree.children.meshcat.children.robot.children.visuals;
    for (const name of names) visuals.children[name].object.position.add(
        new MeshCat.THREE.Vector3(...offset));
    viewer.set_dirty();
}"""

SCREEN_RIGHT = """() => {
    const THREE = MeshCat.THREE, m = viewer.camera.matrixWorld.elements;
    const right = new THREE.Vector3(m[0], m[1], m[2]);
    const root = viewer.scene_tree.children.meshcat.object;
    const turn = root.getWorldQuaternion(new THREE.Quaternion()).invert();
    return right.applyQuaternion(turn).toArray();
}"""
"""The screen's right, in the frame of ``/meshcat`` (the robot's world frame)."""


def _links(page: Any, count: int) -> np.ndarray:
    """The link shown at each pixel (H, W): its palette index, −1 for the background."""
    from PIL import Image

    page.wait_for_function("() => !viewer.needs_render", timeout=TIMEOUT_MS)
    pixels = np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB"), float) / 255.0
    colours = np.vstack([np.array(WHITE)[None], PALETTE[:count]])
    distance = np.linalg.norm(pixels[:, :, None, :] - colours[None, None], axis=3)
    return distance.argmin(axis=2) - 1


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


@pytest.mark.browser
@pytest.mark.parametrize(
    "name, chain, threshold",
    [
        pytest.param("ur5", None, THRESHOLD, id="ur5-collada"),
        pytest.param("z1", None, THRESHOLD, id="z1-collada-without-node-transforms"),
        pytest.param("panda", None, 0.92, id="panda-collada"),
        pytest.param("talos_arm", None, THRESHOLD, id="talos_arm-stl"),
        pytest.param("solo8", "FL_FOOT", THRESHOLD, id="solo8-obj"),
    ],
)
def test_visual_meshes_cover_the_collision_meshes_and_a_moved_part_does_not(
    browser: Any,  # noqa: F811 (the fixture)
    tmp_path: Path,
    name: str,
    chain: str | None,
    threshold: float,
) -> None:
    html, visual, reference = _silhouette_page(name, chain)
    count = max(reference.values()) + 1
    path = tmp_path / f"{name}.html"
    path.write_text(html, encoding="utf-8")
    page = browser.new_page(viewport={"width": 320, "height": 240})
    page.set_default_timeout(TIMEOUT_MS)
    try:
        page.goto(path.as_uri(), timeout=TIMEOUT_MS)
        page.wait_for_function(
            "() => typeof viewer !== 'undefined' && viewer.scene_tree.children.meshcat"
            " !== undefined && viewer.scene_tree.children.meshcat.children.reference"
            " !== undefined",
            timeout=TIMEOUT_MS,
        )
        page.evaluate(PAINT, [visual, reference, PALETTE.tolist()])
        page.evaluate(SHOW, False)
        collision = _links(page, count)
        page.evaluate(SHOW, True)
        drawn = _links(page, count)
        iou = _iou(drawn >= 0, collision >= 0)
        ARTIFACTS.mkdir(exist_ok=True)
        from PIL import Image

        Image.fromarray(
            np.concatenate([drawn + 1, collision + 1], axis=1).astype(np.uint8) * 9
        ).save(ARTIFACTS / f"viewer-silhouettes-{name}.png")
        assert (collision >= 0).sum() > 2000, f"{name}: the robot is too small in the view"
        assert iou >= threshold, f"{name}: visual and collision silhouettes overlap {iou:.3f}"

        sizes = {i: int((collision == i).sum()) for i in set(reference.values())}
        largest = max(sizes, key=sizes.__getitem__)
        moved = [n for n, i in visual.items() if i == largest]
        offset = DISPLACEMENT * np.asarray(page.evaluate(SCREEN_RIGHT))
        page.evaluate(MOVE, [moved, offset.tolist()])
        displaced = _iou(_links(page, count) >= 0, collision >= 0)
        print(f"{name}: IoU {iou:.3f}; {moved} moved: {displaced:.3f}")  # with -s: the figures
        assert displaced < threshold, (
            f"{name}: {moved} moved by {100 * DISPLACEMENT:g} cm, and the silhouettes still "
            f"overlap {displaced:.3f} (correctly placed: {iou:.3f})"
        )
    finally:
        page.close()
