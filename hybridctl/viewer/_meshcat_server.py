"""Entry point of the meshcat server that :class:`~hybridctl.viewer.MeshcatServer` starts.

``python -m meshcat.servers.zmqserver`` (meshcat 0.3.2) binds its ZeroMQ socket to 127.0.0.1 but
its web server to every interface (0.0.0.0 and ::), and its command line has no option to change
that. This module runs the same server (meshcat's own ``ZMQWebSocketBridge``, unchanged) with
the web server bound to 127.0.0.1 only, and prints the same two lines on stdout::

    zmq_url=tcp://127.0.0.1:6000
    web_url=http://127.0.0.1:7000/static/

With ``--parent-pid`` it also ends itself within about 0.5 s once that process has gone (a client
killed with SIGKILL would otherwise leave an orphaned server behind).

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

from meshcat.servers.zmqserver import ZMQWebSocketBridge

LOOPBACK = "127.0.0.1"
"""The only address the web server listens on."""

PARENT_POLL_PERIOD = 0.5
"""Period [s] at which the server checks that its parent process is alive."""


class LoopbackBridge(ZMQWebSocketBridge):  # type: ignore[misc]
    """meshcat's ZeroMQ-to-WebSocket bridge with its web server listening on 127.0.0.1 only."""

    def make_app(self) -> Any:
        app = super().make_app()
        listen = app.listen

        def listen_on_loopback(port: int, **kwargs: Any) -> Any:
            return listen(port, address=LOOPBACK, **kwargs)

        # meshcat's constructor calls app.listen(port) while it looks for a free port.
        app.listen = listen_on_loopback
        return app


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
    args = parser.parse_args(argv)
    if args.parent_pid is not None:
        # Watched from the start: a parent that dies while the bridge is still being built
        # must not leave a server that starts up afterwards, orphaned.
        threading.Thread(target=_exit_when_orphaned, args=(args.parent_pid,), daemon=True).start()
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
