"""Errors raised by the Meshcat viewer (all under :class:`robots.exceptions.HybridControlError`).

Invalid numeric arguments (a negative frame rate, a zero force scale) raise
:class:`hybridctl.exceptions.InvalidParameterError` like the rest of the package; the classes here
are for what is specific to a viewer: its server process, its connection and its state.
"""

from __future__ import annotations

from collections.abc import Sequence

from robots.exceptions import HybridControlError

__all__ = ["ServerNotResponding", "ServerStartError", "ViewerError", "ViewerStateError"]


class ViewerError(HybridControlError):
    """Base class of the errors raised by :mod:`hybridctl.viewer`."""


class ServerStartError(ViewerError, RuntimeError):
    """The meshcat server subprocess exited, or did not print its URLs in time.

    Attributes:
        command: the command line that was run.
        returncode: its exit code, or None if it was still running (and has been ended).
        output: what it printed on stdout before failing.
    """

    def __init__(
        self, reason: str, *, command: Sequence[str], returncode: int | None, output: str
    ) -> None:
        self.command = list(command)
        self.returncode = returncode
        self.output = output
        detail = f"; its output was:\n{output}" if output.strip() else " (it printed nothing)"
        super().__init__(f"the meshcat server `{' '.join(self.command)}` {reason}{detail}")


class ServerNotResponding(ViewerError, TimeoutError):
    """The meshcat server did not answer a command within the viewer's response timeout."""


class ViewerStateError(ViewerError, RuntimeError):
    """A viewer method was called in a state that does not allow it (closed, nothing shown)."""
