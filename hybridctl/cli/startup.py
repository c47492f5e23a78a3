"""Ctrl-C while the ``hybridctl`` command is still starting.

Importing the library (numba, Pinocchio, numpy, its own modules) takes about 0.3 s before
:func:`hybridctl.cli.commands.main` runs and can catch anything. A Ctrl-C in that window would end
the process with the interpreter's traceback of whichever import it hit. When this process is the
command (the ``hybridctl`` script, or ``python -m hybridctl`` while its package is imported),
importing this module, the package's first line, calls :func:`guard_the_start`: Ctrl-C then
ends the process at once with the command's one line and exit code 130, until
:func:`hybridctl.cli.commands.main` gives it back to Python's own handler (:func:`end_of_the_start`)
as it begins. In any other process (a user's script, the tests) this does nothing.
"""

from __future__ import annotations

import os
import signal
import sys
from types import FrameType

__all__ = ["end_of_the_start", "guard_the_start", "is_the_command"]

INTERRUPTED_EXIT = 130
"""The exit code of a command interrupted by Ctrl-C (128 + SIGINT), as
:func:`hybridctl.cli.commands.main` returns it."""


def is_the_command() -> bool:
    """True in the process of the ``hybridctl`` script or of ``python -m hybridctl`` (whose
    ``sys.argv[0]`` is ``"-m"`` while the package is imported)."""
    started_by = sys.argv[0] if sys.argv else ""
    return started_by == "-m" or os.path.basename(started_by) == "hybridctl"


def _end_interrupted(signum: int, frame: FrameType | None) -> None:
    os.write(2, b"hybridctl: interrupted while starting; nothing was written\n")
    os._exit(INTERRUPTED_EXIT)


def guard_the_start() -> None:
    """In the command's process, end it with one line on Ctrl-C until :func:`end_of_the_start`."""
    if is_the_command() and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _end_interrupted)


def end_of_the_start() -> None:
    """Give Ctrl-C back to Python (a KeyboardInterrupt), if :func:`guard_the_start` took it."""
    if signal.getsignal(signal.SIGINT) is _end_interrupted:
        signal.signal(signal.SIGINT, signal.default_int_handler)


guard_the_start()
