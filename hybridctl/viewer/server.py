"""A meshcat server subprocess owned by one Python object, and clients connected to it.

meshcat's own launcher (``meshcat.Visualizer()`` without a URL) never reads the server's stderr,
so the server stops answering once the pipe fills (about 530 page loads), and a client killed with
SIGKILL leaves it running. :class:`MeshcatServer` starts the server itself with stderr sent to
``/dev/null``, reads stdout on a thread (the two URL lines, then anything else into the log), and
ends the process by its pid in :meth:`MeshcatServer.close`, which also runs at interpreter exit.

It runs :mod:`hybridctl.viewer._meshcat_server`, meshcat's server with its web port bound to
127.0.0.1 (``python -m meshcat.servers.zmqserver`` binds it to every interface and has no option
against that), its page carrying the viewer's overlay (time, forces, legend) and its scene
keeping one value per property; ``loopback_only=False`` binds the web port to every interface.

Fork trap (meshcat 0.3.2): every client's socket comes from one ZeroMQ context that meshcat makes
when it is imported (the class attribute ``meshcat.visualizer.ViewerWindow.context``). A forked
child inherits that context without the I/O threads behind it, so once the parent has used it (a
live viewer is open), a ``meshcat.Visualizer`` made in the child waits forever for its first
answer. This module gives meshcat a fresh context in every child forked after it is imported
(:func:`os.register_at_fork`); the inherited one is kept, unused, so that it is never destroyed
from the child.
"""

from __future__ import annotations

import atexit
import contextlib
import io
import logging
import os
import queue
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType
from typing import IO

import meshcat
import zmq

from hybridctl.exceptions import InvalidParameterError
from hybridctl.viewer.exceptions import ServerNotResponding, ServerStartError, ViewerStateError

__all__ = ["MeshcatServer", "translate_timeouts"]

logger = logging.getLogger(__name__)

_PACKAGE_ROOT = str(Path(__file__).resolve().parents[2])
"""Folder that holds the ``hybridctl`` package, put on the server's PYTHONPATH."""

_INHERITED_CONTEXTS: list[zmq.Context[zmq.Socket[bytes]]] = []
"""ZeroMQ contexts of the parent processes, held (and never used) in a forked child."""


def _fresh_zmq_context_after_fork() -> None:
    """In a forked child: a ZeroMQ context of its own for meshcat's clients (see above)."""
    window = meshcat.visualizer.ViewerWindow
    _INHERITED_CONTEXTS.append(window.context)
    window.context = zmq.Context()


os.register_at_fork(after_in_child=_fresh_zmq_context_after_fork)


def _positive(value: float, what: str) -> float:
    number = float(value)
    if not number > 0.0 or number == float("inf"):
        raise InvalidParameterError(f"{what} must be a finite positive number [s]; got {value!r}")
    return number


def _read_lines(stream: IO[bytes], lines: queue.Queue[str | None], pid: int) -> None:
    """Forward the server's stdout: into the queue (for the URLs), then into the log."""
    for raw in iter(stream.readline, b""):
        line = raw.decode("utf-8", errors="replace").rstrip("\n")
        lines.put(line)
        logger.debug("meshcat server %d: %s", pid, line)
    lines.put(None)


@contextlib.contextmanager
def translate_timeouts(what: str, timeout: float) -> Iterator[None]:
    """Turn a ZeroMQ timeout inside the block into :class:`ServerNotResponding`."""
    try:
        yield
    except zmq.Again:
        raise ServerNotResponding(
            f"the meshcat server did not answer within {timeout:g} s while {what}; "
            "it has probably died (start a new viewer)"
        ) from None


class MeshcatServer:
    """A meshcat server subprocess, started on construction and ended by :meth:`close`.

    Args:
        loopback_only: serve the web page on 127.0.0.1 only; False: on every interface, as
            meshcat's own server does. Either way the server is meshcat's code, started through
            :mod:`hybridctl.viewer._meshcat_server`, which also exits when this process dies.
        start_timeout: how long to wait for the server to print its URLs [s].
        response_timeout: how long a client waits for any answer of the server [s] (drawing a
            10 MB mesh scene or building the static HTML takes a few seconds).

    Raises:
        ServerStartError: the process exited or printed no URLs within ``start_timeout``; the
            process has been ended and the error carries its output.

    Use it as a context manager, or call :meth:`close`; either way, no process is left behind.
    """

    def __init__(
        self,
        *,
        loopback_only: bool = True,
        start_timeout: float = 10.0,
        response_timeout: float = 60.0,
    ) -> None:
        self._start_timeout = _positive(start_timeout, "start_timeout")
        self._response_timeout = _positive(response_timeout, "response_timeout")
        self._command = [sys.executable, "-u", "-m", "hybridctl.viewer._meshcat_server"]
        self._command += ["--parent-pid", str(os.getpid())]
        if not loopback_only:
            self._command.append("--all-interfaces")
        self.loopback_only = loopback_only
        """Whether the web server listens on 127.0.0.1 only."""
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(
            [_PACKAGE_ROOT, *filter(None, env.get("PYTHONPATH", "").split(os.pathsep))]
        )
        self._clients: list[meshcat.Visualizer] = []
        self._closed = False
        self._owner_pid = os.getpid()
        self._process = subprocess.Popen(
            self._command,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            env=env,
            start_new_session=True,
        )
        atexit.register(self.close)
        stdout = self._process.stdout
        if stdout is None:  # pragma: no cover - Popen always makes the pipe asked for
            raise ViewerStateError("the server's stdout pipe was not created")
        self._lines: queue.Queue[str | None] = queue.Queue()
        self._reader = threading.Thread(
            target=_read_lines,
            args=(stdout, self._lines, self._process.pid),
            name=f"meshcat-server-{self._process.pid}-stdout",
            daemon=True,
        )
        self._reader.start()
        try:
            self._zmq_url, self._web_url = self._wait_for_urls()
        except BaseException:
            self.close()
            raise
        logger.info(
            "meshcat server %d started: zmq %s, web %s", self.pid, self._zmq_url, self._web_url
        )

    def _wait_for_urls(self) -> tuple[str, str]:
        deadline = time.monotonic() + self._start_timeout
        urls: dict[str, str] = {}
        output: list[str] = []
        while len(urls) < 2:
            try:
                line = self._lines.get(timeout=max(deadline - time.monotonic(), 0.0))
            except queue.Empty:
                raise self._start_error(
                    f"printed no URLs within {self._start_timeout:g} s", output
                ) from None
            if line is None:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    self._process.wait(timeout=1.0)
                raise self._start_error(
                    f"exited with code {self._process.poll()} before printing its URLs", output
                )
            output.append(line)
            key, _, value = line.partition("=")
            if key in ("zmq_url", "web_url") and value.strip():
                urls[key] = value.strip()
        return urls["zmq_url"], urls["web_url"]

    def _start_error(self, reason: str, output: list[str]) -> ServerStartError:
        return ServerStartError(
            reason, command=self._command, returncode=self._process.poll(), output="\n".join(output)
        )

    # ------------------------------------------------------------------------------ properties
    @property
    def pid(self) -> int:
        """Process id of the server."""
        return int(self._process.pid)

    @property
    def zmq_url(self) -> str:
        """ZeroMQ URL clients send commands to, e.g. ``tcp://127.0.0.1:6000``."""
        return self._zmq_url

    @property
    def web_url(self) -> str:
        """URL of the viewer page, e.g. ``http://127.0.0.1:7000/static/``."""
        return self._web_url

    @property
    def response_timeout(self) -> float:
        """How long a client waits for an answer of the server [s]."""
        return self._response_timeout

    @property
    def running(self) -> bool:
        """True while the server process is alive (also asked from a forked child process)."""
        if self._closed:
            return False
        if os.getpid() == self._owner_pid:
            return self._process.poll() is None
        try:  # a forked child shares the server but is not its parent: ask by pid
            os.kill(self._process.pid, 0)
        except ProcessLookupError:
            return False
        return True

    # -------------------------------------------------------------------------------- clients
    def connect(self) -> meshcat.Visualizer:
        """A new ``meshcat.Visualizer`` on this server, its scene cleared (``delete()``).

        The client's socket gives up after :attr:`response_timeout`: a dead server then raises
        :class:`~hybridctl.viewer.exceptions.ServerNotResponding` instead of blocking forever (wrap
        calls in :func:`translate_timeouts`). meshcat's greeting on stdout is swallowed.

        Raises:
            ViewerStateError: the server has been closed or has died.
            ServerNotResponding: the server did not answer.
        """
        if not self.running:
            raise ViewerStateError(
                f"the meshcat server {self.pid} is not running (closed, or exited with code "
                f"{self._process.poll()}); start a new one"
            )
        with contextlib.redirect_stdout(io.StringIO()):
            # Visualizer(zmq_url=...) prints the web URL and asks the server for it.
            vis = meshcat.Visualizer(zmq_url=self._zmq_url)
        socket = vis.window.zmq_socket
        milliseconds = int(self._response_timeout * 1000)
        socket.setsockopt(zmq.RCVTIMEO, milliseconds)
        socket.setsockopt(zmq.SNDTIMEO, milliseconds)
        socket.setsockopt(zmq.LINGER, 0)
        with translate_timeouts("clearing the scene", self._response_timeout):
            vis.delete()
        self._clients.append(vis)
        return vis

    # -------------------------------------------------------------------------------- closing
    def close(self, timeout: float = 3.0) -> None:
        """End the server by its pid: SIGTERM, then SIGKILL after ``timeout`` [s]; idempotent.

        In a forked child holding a copy of this object, only marks the copy closed: the server
        belongs to the process that started it.
        """
        if self._closed:
            return
        self._closed = True
        atexit.unregister(self.close)
        if os.getpid() != self._owner_pid:
            # A forked copy of this object: the server, its pipe and the sockets belong to the
            # process that started it, which ends them.
            self._clients.clear()
            return
        for vis in self._clients:
            with contextlib.suppress(Exception):
                vis.window.zmq_socket.close(linger=0)
        self._clients.clear()
        process = self._process
        if process.poll() is None:
            process.terminate()
            try:
                process.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                logger.warning(
                    "meshcat server %d ignored SIGTERM for %.1f s; killing it", process.pid, timeout
                )
                process.kill()
                process.wait()
        self._reader.join(timeout=1.0)  # the pipe is at its end once the process is gone
        if process.stdout is not None:
            process.stdout.close()
        logger.info("meshcat server %d ended (exit code %s)", process.pid, process.returncode)

    def __enter__(self) -> MeshcatServer:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "running" if self.running else "closed"
        return (
            f"MeshcatServer(pid={self.pid}, web_url={getattr(self, '_web_url', None)!r}, {state})"
        )
