"""A meshcat scene kept in this process and written as one self-contained HTML page, with no
meshcat server.

:class:`RecordedScene` is a meshcat *window*: ``meshcat.Visualizer(window=RecordedScene())``
sends it every command (``set_object``, ``set_property``, ``set_transform``, ``set_animation``,
``delete``), which it keeps in a scene tree exactly as meshcat's server keeps its own
(:mod:`meshcat.servers.tree`): a node's ``set_object`` replaces its object and clears its
properties, ``set_transform`` and ``set_animation`` replace, ``set_property`` appends,
``delete`` removes the node and everything under it (the whole tree at the root).

:meth:`RecordedScene.page` is the page the server's ``static_html()`` gives for that tree:
meshcat's viewer script inline, then each node's commands (object, properties, transform,
animation), nodes depth-first from the root. Drawing this way needs no subprocess, no sockets
and no round trip per command: the server process a replay started before cost more CPU than
the replay itself (``python benchmarks/bench_replay.py``).

Shared geometries. meshcat parses every ``set_object`` on its own, so a mesh drawn by several
nodes (a quadruped's four thighs) would be in the page once per node. The page holds the
triangles of each geometry (by its uuid) once, in the first node that draws it, walking the tree
as above; the other nodes' commands carry an empty placeholder geometry of the same uuid, named
:data:`SHARED_PLACEHOLDER`, which a script run after the commands replaces by the first node's
(one three.js ``BufferGeometry`` drawn by several meshes).
"""

from __future__ import annotations

import base64
import html
from importlib import resources
from typing import Any

import umsgpack
from meshcat.servers.tree import SceneTree, find_node, walk

__all__ = ["SHARED_PLACEHOLDER", "RecordedScene"]

_VIEWER_SCRIPT = ("viewer", "dist", "main.min.js")
"""meshcat's viewer (three.js and its command handler), in the meshcat package."""

SHARED_PLACEHOLDER = "hybridctl-shared"
"""Name of the empty geometry that stands for a geometry drawn by an earlier node."""

_SHARE_GEOMETRIES = """
(function () {
    var drawn = {}, waiting = [];
    viewer.scene.traverse(function (o) {
        if (!o.isMesh) return;
        if (o.geometry.name === "PLACEHOLDER") waiting.push(o);
        else if (!(o.geometry.uuid in drawn)) drawn[o.geometry.uuid] = o.geometry;
    });
    waiting.forEach(function (o) {
        var geometry = drawn[o.geometry.uuid];
        if (geometry !== undefined) o.geometry = geometry;
    });
    viewer.set_dirty();
})();
""".replace("PLACEHOLDER", SHARED_PLACEHOLDER)


class RecordedScene:
    """The scene tree that a meshcat visualizer draws into, and the static page of it."""

    def __init__(self) -> None:
        self._tree = SceneTree()

    def send(self, command: Any) -> None:
        """Apply one meshcat command (``meshcat.commands``) to the tree, packed as the
        browser reads it (msgpack of the command's ``lower()``)."""
        data = command.lower()
        kind = data["type"]
        path = [part for part in data["path"].split("/") if part]
        packed = umsgpack.packb(data)
        if kind == "delete":
            if not path:
                self._tree = SceneTree()
                return
            parent = find_node(self._tree, path[:-1])
            parent.pop(path[-1], None)
            return
        node = find_node(self._tree, path)
        if kind == "set_object":
            node.object = packed
            node.properties = []
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_animation":
            node.animation = packed
        else:
            raise ValueError(f"meshcat command {kind!r} cannot be recorded into a static page")

    def commands(self, *, share: bool = False) -> list[bytes]:
        """The packed commands that redraw the scene, in the static page's order; with
        ``share``, a geometry drawn by an earlier node replaced by a placeholder (see the
        module docstring)."""
        out: list[bytes] = []
        seen: set[str] = set()
        for node in walk(self._tree):
            if node.object is not None:
                out.append(_shared(node.object, seen) if share else node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                out.append(node.animation)
        return out

    def page(self, title: str, overlay: str = "") -> str:
        """The self-contained HTML page of the scene: it opens from disk, with no request.

        Args:
            title: the page's title.
            overlay: HTML put after the scene's script (its own ``<script>`` and ``<style>``
                elements; the global ``viewer`` is the meshcat viewer).
        """
        script = resources.files("meshcat").joinpath(*_VIEWER_SCRIPT).read_text(encoding="utf-8")
        encoded = ",\n".join(
            f'"{base64.b64encode(command).decode("ascii")}"'
            for command in self.commands(share=True)
        )
        return f"""<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<script>
{script}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
[{encoded}].forEach(function (command) {{
    var text = atob(command), bytes = new Uint8Array(text.length);
    for (var i = 0; i < text.length; i++) bytes[i] = text.charCodeAt(i);
    viewer.handle_command_bytearray(bytes);
}});
{_SHARE_GEOMETRIES}
</script>
{overlay}
</body>
</html>
"""


def _shared(packed: bytes, seen: set[str]) -> bytes:
    """A packed ``set_object`` whose geometries already in ``seen`` (uuids) are placeholders;
    the others are added to ``seen``."""
    data = umsgpack.unpackb(packed)
    geometries = data.get("object", {}).get("geometries") or []
    changed = False
    for index, geometry in enumerate(geometries):
        uuid = geometry.get("uuid")
        if uuid is None:
            continue
        if uuid in seen:
            geometries[index] = {
                "uuid": uuid,
                "type": "BufferGeometry",
                "name": SHARED_PLACEHOLDER,
                "data": {"attributes": {}},
            }
            changed = True
        else:
            seen.add(uuid)
    return umsgpack.packb(data) if changed else packed
