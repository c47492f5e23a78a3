"""Meshcat viewer: offline HTML replays and a live view, for a robot on its constraint.

Not imported by :mod:`hybridctl`: the core never needs meshcat's server or a browser.

* :func:`write_replay` / :func:`replay_directory`: one self-contained HTML file per run.
* :class:`LiveViewer`: a browser view driven from Python, with its own server process.
* :class:`ConstraintScene` (:mod:`~hybridctl.viewer.scene`), :class:`SceneStyle`: what both draw
  (robot, surfaces, trail, target, contact-force arrow) and how it looks; the shapes are in
  :mod:`~hybridctl.viewer.geometry`, the camera in :mod:`~hybridctl.viewer.framing`.
* :class:`MeshcatServer` (:mod:`~hybridctl.viewer.server`): the server process.
"""

import warnings

with warnings.catch_warnings():
    # meshcat 0.3.2 imports zmq.eventloop.ioloop, deprecated since pyzmq 17 (harmless).
    warnings.filterwarnings(
        "ignore", message="zmq.eventloop.ioloop is deprecated", category=DeprecationWarning
    )
    import meshcat.servers.zmqserver  # noqa: F401

from hybridctl.viewer.errors import (
    ServerNotResponding,
    ServerStartError,
    ViewerError,
    ViewerStateError,
)
from hybridctl.viewer.framing import WorkingArea, working_area
from hybridctl.viewer.geometry import ContactForce, contact_forces
from hybridctl.viewer.live import LiveViewer
from hybridctl.viewer.replay import (
    FrameSchedule,
    frame_schedule,
    replay_directory,
    write_replay,
)
from hybridctl.viewer.scene import ConstraintScene
from hybridctl.viewer.server import MeshcatServer
from hybridctl.viewer.style import SceneStyle

__all__ = [
    "ConstraintScene",
    "ContactForce",
    "FrameSchedule",
    "LiveViewer",
    "MeshcatServer",
    "SceneStyle",
    "ServerNotResponding",
    "ServerStartError",
    "ViewerError",
    "ViewerStateError",
    "WorkingArea",
    "contact_forces",
    "frame_schedule",
    "replay_directory",
    "working_area",
    "write_replay",
]
