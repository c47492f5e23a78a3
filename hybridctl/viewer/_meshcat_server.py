"""Entry point of the meshcat server that :class:`~hybridctl.viewer.MeshcatServer` starts.

``python -m meshcat.servers.zmqserver`` (meshcat 0.3.2) binds its ZeroMQ socket to 127.0.0.1 but
its web server to every interface (0.0.0.0 and ::), and its command line has no option to change
that. This module runs the same server (meshcat's own ``ZMQWebSocketBridge``, unchanged) with
the web server bound to 127.0.0.1 only, and prints the same two lines on stdout::

    zmq_url=tcp://127.0.0.1:6000
    web_url=http://127.0.0.1:7000/static/

With ``--parent-pid`` it also ends itself within about 0.5 s once that process has gone (a client
killed with SIGKILL would otherwise leave an orphaned server behind); ``--all-interfaces`` makes
the web server listen on every interface, as meshcat's own does.

Two more differences from meshcat's server:

* the viewer page (``/static/``) is meshcat's ``index.html`` with the overlay of
  :mod:`hybridctl.viewer.overlay` (time, forces, legend) added; every other file is meshcat's;
* a ``set_property`` replaces the node's earlier value of the same property in the scene the
  server keeps for new pages, where meshcat's server appends every one: a live view that sets a
  readout or a visibility at each frame would otherwise make the server's memory, and what a
  page opened later receives, grow with the length of the run.

Run ``python -m hybridctl.viewer._meshcat_server --help`` for the options.
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

import tornado.web
import umsgpack
from meshcat.servers.tree import find_node
from meshcat.servers.zmqserver import (
    VIEWER_HTML,
    VIEWER_ROOT,
    StaticFileHandlerNoCache,
    WebSocketHandler,
    ZMQWebSocketBridge,
)

from hybridctl.viewer.overlay import LIVE_OVERLAY

LOOPBACK = "127.0.0.1"
"""The only address the web server listens on (unless ``--all-interfaces``)."""

PARENT_POLL_PERIOD = 0.5
"""Period [s] at which the server checks that its parent process is alive."""


def live_page() -> str:
    """meshcat's viewer page with the overlay of :mod:`hybridctl.viewer.overlay` added."""
    with open(os.path.join(VIEWER_ROOT, VIEWER_HTML), encoding="utf-8") as file:
        page = file.read()
    head, end, tail = page.rpartition("</body>")
    return f"{head}{LIVE_OVERLAY}{end}{tail}" if end else page + LIVE_OVERLAY


class LivePageHandler(tornado.web.RequestHandler):  # type: ignore[misc]
    """Serves :func:`live_page` (never cached, as meshcat's static files)."""

    def get(self) -> None:
        self.set_header("Content-Type", "text/html; charset=utf-8")
        self.set_header("Cache-Control", "no-store, no-cache, must-revalidate, max-age=0")
        self.write(live_page())


def _property_name(packed: bytes) -> Any:
    return umsgpack.unpackb(packed).get("property")


class LoopbackBridge(ZMQWebSocketBridge):  # type: ignore[misc]
    """meshcat's ZeroMQ-to-WebSocket bridge with its web server listening on 127.0.0.1 only
    (class attribute :attr:`address`), its page carrying the overlay, and one value kept per
    property (see the module docstring)."""

    address: str | None = LOOPBACK
    """Address the web server listens on; None: every interface."""

    def make_app(self) -> Any:
        # meshcat's two routes, after the page with the overlay (tornado takes the first match)
        app = tornado.web.Application(
            [
                (r"/static/(?:index\.html)?", LivePageHandler),
                (
                    r"/static/(.*)",
                    StaticFileHandlerNoCache,
                    {"path": VIEWER_ROOT, "default_filename": VIEWER_HTML},
                ),
                (r"/", WebSocketHandler, {"bridge": self}),
            ]
        )
        listen = app.listen
        address = self.address

        def listen_on(port: int, **kwargs: Any) -> Any:
            if address is None:
                return listen(port, **kwargs)
            return listen(port, address=address, **kwargs)

        # meshcat's constructor calls app.listen(port) while it looks for a free port.
        app.listen = listen_on  # type: ignore[method-assign,assignment]
        return app

    def handle_zmq(self, frames: list[bytes]) -> None:
        if len(frames) == 3 and frames[0] == b"set_property":
            path = [part for part in frames[1].decode("utf-8").split("/") if part]
            name = _property_name(frames[2])
            node = find_node(self.tree, path)
            node.properties = [p for p in node.properties if _property_name(p) != name]
        super().handle_zmq(frames)


def _exit_when_orphaned(parent_pid: int) -> None:
    while True:
        time.sleep(PARENT_POLL_PERIOD)
        if os.getppid() != parent_pid:
            os._exit(0)


def main(argv: Sequence[str] | None = None) -> None:
    """Start the bridge, print its URLs on stdout and serve until ended by a signal."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--zmq-url", default=None, help="ZeroMQ URL to bind (a free port if unset)")
    parser.add_argument(
        "--parent-pid",
        type=int,
        default=None,
        help="exit when this process is no longer the parent",
    )
    parser.add_argument(
        "--all-interfaces",
        action="store_true",
        help="serve the web page on every interface, not only on 127.0.0.1",
    )
    args = parser.parse_args(argv)
    if args.parent_pid is not None:
        # Watched from the start: a parent that dies while the bridge is still being built
        # must not leave a server that starts up afterwards, orphaned.
        threading.Thread(target=_exit_when_orphaned, args=(args.parent_pid,), daemon=True).start()
    if args.all_interfaces:
        LoopbackBridge.address = None
    bridge = LoopbackBridge(zmq_url=args.zmq_url, host=LOOPBACK)
    # The two lines below are the protocol the parent reads, not diagnostics.
    sys.stdout.write(f"zmq_url={bridge.zmq_url}\nweb_url={bridge.web_url}\n")
    sys.stdout.flush()
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
