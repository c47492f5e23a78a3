"""The in-process scene of the replays (hybridctl.viewer.static_page) against meshcat's own
server: the same commands give the same static page's commands, in the same order."""

from __future__ import annotations

import base64
import re

import meshcat
import meshcat.geometry as mg
import numpy as np
import pytest
import umsgpack
from meshcat.animation import Animation

from hybridctl.viewer import MeshcatServer
from hybridctl.viewer.static_page import RecordedScene


class _Shapes:
    """Geometries and materials made once, so that both scenes share their uuids."""

    def __init__(self) -> None:
        self.box, self.ball = mg.Box([0.1, 0.2, 0.3]), mg.Sphere(0.05)
        self.red, self.grey = mg.MeshLambertMaterial(color=0xFF0000), mg.MeshPhongMaterial()


def _draw(vis: meshcat.Visualizer, shapes: _Shapes) -> None:
    """A scene that exercises every rule of the tree: replaced objects clear their properties,
    deleted subtrees, a transform replaced, an animation at the root."""
    vis["a/box"].set_object(shapes.box, shapes.grey)
    vis["a/box"].set_property("visible", False)
    vis["a/box"].set_object(shapes.box, shapes.red)  # clears "visible"
    vis["a/box"].set_property("color", [0.1, 0.2, 0.3, 1.0])
    vis["a/ball"].set_object(shapes.ball, shapes.grey)
    vis["a/ball"].set_transform(np.eye(4))
    vis["a/ball"].set_transform(np.diag([1.0, 2.0, 3.0, 1.0]))  # replaces the first
    vis["b/gone"].set_object(shapes.ball, shapes.grey)
    vis["b"].delete()
    vis["a"].set_property("visible", True)
    animation = Animation(default_framerate=10)
    with animation.at_frame(vis, 0) as frame:
        frame["a/ball"].set_transform(np.eye(4))
    with animation.at_frame(vis, 3) as frame:
        frame["a/ball"].set_transform(np.diag([2.0, 2.0, 2.0, 1.0]))
    vis.set_animation(animation, play=True, repetitions=1)


_UUID = re.compile(rb"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")


def _commands(page: str) -> list[bytes]:
    """The page's packed commands, each uuid renamed by its order of first appearance (meshcat
    gives every object it sends a fresh one)."""
    script = page.split("new MeshCat.Viewer", 1)[1]
    names: dict[bytes, bytes] = {}

    def rename(match: re.Match[bytes]) -> bytes:
        return names.setdefault(match.group(), b"%036d" % len(names))

    return [
        _UUID.sub(rename, base64.b64decode(text))
        for text in re.findall(r'(?:base64,|")([A-Za-z0-9+/]{16,}={0,2})', script)
    ]


def test_the_page_holds_what_meshcats_server_would_replay() -> None:
    shapes = _Shapes()
    recording = RecordedScene()
    _draw(meshcat.Visualizer(window=recording), shapes)
    ours = recording.page("test scene")
    with MeshcatServer() as server:
        vis = server.connect()
        _draw(vis, shapes)
        theirs = vis.static_html()
    assert _commands(ours) == _commands(theirs)
    kinds = [umsgpack.unpackb(command)["type"] for command in _commands(ours)]
    assert kinds[0] == "set_animation"  # at the root: replayed first, as by the server
    assert "<title>test scene</title>" in ours
    assert "delete" not in kinds  # a deleted node is simply absent


def test_the_tree_keeps_the_last_state_of_each_node() -> None:
    recording = RecordedScene()
    vis = meshcat.Visualizer(window=recording)
    _draw(vis, _Shapes())
    decoded = [umsgpack.unpackb(command) for command in recording.commands()]
    paths = [(item["type"], item["path"], item.get("property")) for item in decoded]
    assert ("set_property", "/meshcat/a/box", "visible") not in paths  # cleared by set_object
    assert ("set_property", "/meshcat/a/box", "color") in paths
    assert sum(1 for entry in paths if entry[:2] == ("set_transform", "/meshcat/a/ball")) == 1
    assert not any(path.startswith("/meshcat/b") for _, path, _ in paths)
    vis.delete()  # the visualizer's own node, with everything under it
    assert [umsgpack.unpackb(c)["type"] for c in recording.commands()] == ["set_animation"]


def test_a_command_a_page_cannot_hold_is_refused() -> None:
    class CaptureImage:
        def lower(self) -> dict[str, str]:
            return {"type": "capture_image", "path": ""}

    with pytest.raises(ValueError, match="capture_image"):
        RecordedScene().send(CaptureImage())


def test_a_geometry_drawn_by_several_nodes_is_in_the_page_once() -> None:
    """Two nodes drawing one geometry (a quadruped's thighs): its triangles in the first node's
    command only, the second's a placeholder of the same uuid that the page's script fills."""
    from hybridctl.viewer.static_page import SHARED_PLACEHOLDER

    recording = RecordedScene()
    vis = meshcat.Visualizer(window=recording)
    thigh = mg.TriangularMeshGeometry(np.random.default_rng(0).random((300, 3)), [[0, 1, 2]] * 99)
    vis["left"].set_object(thigh, mg.MeshPhongMaterial(color=0xFF0000))
    vis["right"].set_object(thigh, mg.MeshPhongMaterial(color=0x00FF00))
    vis["box"].set_object(mg.Box([0.1, 0.1, 0.1]))
    unshared = [umsgpack.unpackb(c) for c in recording.commands()]
    shared = [umsgpack.unpackb(c) for c in recording.commands(share=True)]
    geometries = {c["path"]: c["object"]["geometries"][0] for c in shared}
    left, right = geometries["/meshcat/left"], geometries["/meshcat/right"]
    assert left["uuid"] == right["uuid"] == thigh.uuid
    assert "position" in left["data"]["attributes"] and left.get("name") != SHARED_PLACEHOLDER
    assert right["name"] == SHARED_PLACEHOLDER and right["data"]["attributes"] == {}
    assert (
        geometries["/meshcat/box"]
        == {c["path"]: c for c in unshared}["/meshcat/box"]["object"]["geometries"][0]
    )
    script = recording.page("shared").split("new MeshCat.Viewer", 1)[1]
    assert script.count(base64.b64encode(recording.commands(share=True)[0]).decode()) == 1
    assert f'geometry.name === "{SHARED_PLACEHOLDER}"' in script  # what fills the placeholders
