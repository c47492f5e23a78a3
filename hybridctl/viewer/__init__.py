"""Meshcat viewer: offline HTML replays and a live view, for a robot on its constraint.

Not imported by :mod:`hybridctl`: the core never needs meshcat's server or a browser.

* :func:`write_replay` / :func:`replay_directory`: one self-contained HTML file per run.
* :class:`LiveViewer`: a browser view driven from Python, with its own server process.
* :class:`ConstraintScene` (:mod:`~hybridctl.viewer.scene`), :class:`SceneStyle`: what both draw
  (robot, surfaces, desired path, followed trail, target, contact-force arrow) and how it looks;
  the shapes are in :mod:`~hybridctl.viewer.geometry`, the camera in
  :mod:`~hybridctl.viewer.framing` (the same for a replay and a live view), the meshes in
  :mod:`~hybridctl.viewer.meshes` (decimated, each file once), the time, force and legend shown
  over the view in :mod:`~hybridctl.viewer.overlay`.
* :class:`MeshcatServer` (:mod:`~hybridctl.viewer.server`): the server process of the live view;
  the replays draw into :class:`RecordedScene` (:mod:`~hybridctl.viewer.static_page`), a scene
  kept in the process, and need none.

The names are loaded on first use (PEP 562): drawing needs ``pinocchio.visualize``, whose import
takes most of a second, while starting a server does not.
"""

from __future__ import annotations

import importlib
import warnings
from typing import Any

_EXPORTS = {
    "ConstraintScene": "scene",
    "ContactForce": "geometry",
    "FrameSchedule": "replay",
    "LiveViewer": "live",
    "MeshcatServer": "server",
    "RecordedScene": "static_page",
    "SceneStyle": "style",
    "ServerNotResponding": "exceptions",
    "ServerStartError": "exceptions",
    "ViewerError": "exceptions",
    "ViewerStateError": "exceptions",
    "WorkingArea": "framing",
    "contact_forces": "geometry",
    "frame_schedule": "replay",
    "replay_constraints": "replay",
    "replay_directory": "saved_run",
    "working_area": "framing",
    "write_replay": "replay",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'hybridctl.viewer' has no attribute {name!r}")
    with warnings.catch_warnings():
        # meshcat 0.3.2 imports zmq.eventloop.ioloop, deprecated since pyzmq 17 (harmless).
        warnings.filterwarnings(
            "ignore", message="zmq.eventloop.ioloop is deprecated", category=DeprecationWarning
        )
        module = importlib.import_module(f"hybridctl.viewer.{_EXPORTS[name]}")
    return getattr(module, name)
