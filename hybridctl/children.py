"""Forked child processes that end with their parent.

A child forked for a run (an output worker drawing its figures or replay, a compilation ahead of
the step) must not outlive the process that forked it: killed outright (SIGKILL), the parent
cannot end them, and an orphan would go on writing a run that no longer exists.
:func:`die_with_parent` asks Linux to send the child SIGKILL when its parent ends
(``PR_SET_PDEATHSIG``, prctl(2)); elsewhere it does nothing, and the children keep watching
their parent's pid as they do anyway.
"""

from __future__ import annotations

import ctypes
import logging
import os
import signal
import sys
import threading
from collections.abc import Callable
from pathlib import Path

from filelock import FileLock, Timeout

__all__ = ["SharedWork", "die_with_parent", "end_child", "fork_helper"]

_PR_SET_PDEATHSIG = 1
"""prctl(2)'s option: the signal a process gets when its parent ends."""


def die_with_parent(parent: int) -> None:
    """In a forked child of ``parent`` (its pid): SIGKILL when the parent ends; and if it has
    ended already (before the request was made), end now."""
    if sys.platform == "linux":
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:
        os._exit(0)


def end_child(pid: int | None) -> None:
    """End a forked child (SIGKILL) and collect it; nothing for None or a child already
    collected."""
    if pid is None:
        return
    try:
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
    except (ProcessLookupError, ChildProcessError):
        pass


def fork_helper(work: Callable[[], None]) -> int | None:
    """Fork a child that does ``work`` (compiling kernels into the disk cache, say) and ends:
    it dies with its parent, Ctrl-C ends it at once, its log is silent (the parent's own work
    says what goes wrong) and it never raises. Returns its pid, or None where nothing was
    forked: off Linux, or in a process with other threads (a lock one of them holds would stay
    held in the child)."""
    if sys.platform != "linux" or threading.active_count() > 1:
        return None
    parent = os.getpid()
    pid = os.fork()
    if pid == 0:
        try:
            die_with_parent(parent)
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            logging.disable(logging.CRITICAL)
            work()
        finally:
            os._exit(0)
    return pid


class SharedWork:
    """Items of work a process shares with a helper it forks (:func:`fork_helper`), each done
    once, by whichever process reaches it first: the process takes them in order
    (:meth:`take`), the helper from the last one back (:meth:`help`) until it meets one the
    process holds or has done. Each item holds its file lock (:mod:`filelock`, in ``folder``)
    while it is done, so a process that reaches an item the other is doing waits for it; a
    helper that dies lets go of its lock with its process. What the second process to reach
    an item does is the caller's (loading a compiled kernel from the cache, say)."""

    def __init__(self, folder: Path, count: int) -> None:
        self._folder, self._count = folder, count

    def _lock(self, index: int) -> FileLock:
        return FileLock(self._folder / f"{index}.lock")

    def _done(self, index: int) -> Path:
        return self._folder / f"{index}.done"

    def take(self, index: int, work: Callable[[], None]) -> None:
        """This process's item ``index``: ``work()`` under its lock, after the helper's where
        the helper holds it."""
        with self._lock(index):
            work()
            self._done(index).touch()

    def help(self, work: Callable[[int], None]) -> None:
        """The helper's side: ``work(index)`` from the last item back."""
        for index in reversed(range(self._count)):
            lock = self._lock(index)
            try:
                lock.acquire(timeout=0)
            except Timeout:
                return
            try:
                if self._done(index).exists():
                    return
                work(index)
                self._done(index).touch()
            finally:
                lock.release()
