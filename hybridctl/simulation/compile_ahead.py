"""A first run compiles the step's parts on both cores: the law's part in a forked process.

The compiled step is functions that compile apart (:mod:`hybridctl.simulation.compiled_step`):
``settle`` for the constraint, ``sense`` for the sensor, ``command`` for the law, ``respond``
for the plant, ``measure_joints`` for the encoders. On a first
run none of them is in numba's disk cache, and compiling them one after the other is most of
the run's wall time. :func:`compile_in_child` forks a process that compiles one of them into the
cache while this one compiles the others; the stepper waits for it (:func:`wait_for`) before
loading that function from the cache. numba's cache is safe for processes that save at the same
time (:func:`robots.compile_cache.serialise_cache_saves`).

Nothing is forked where it would not help or might not be safe: a function already compiled in
this process or on disk, a platform other than Linux, a process with other threads (a lock one
of them holds would stay held in the child), or a numba whose cache is not built as expected.
The child dies with its parent (:func:`hybridctl.children.die_with_parent`) and never raises:
should it fail, the parent compiles the function itself, as without it.
"""

from __future__ import annotations

import logging
import os
from typing import Any

from hybridctl.children import end_child, fork_helper

__all__ = ["compile_in_child", "compiled", "wait_for"]

logger = logging.getLogger(__name__)


def _in_disk_cache(dispatcher: Any, signature: tuple[Any, ...]) -> bool:
    """Whether numba's disk cache holds ``dispatcher`` compiled for ``signature`` (True where
    that cannot be told: then nothing is forked)."""
    try:
        cache = dispatcher._cache
        key = cache._index_key(signature, dispatcher.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception:  # another numba's internals: do as without the child
        logger.debug("cannot read numba's cache index of %s", dispatcher.py_func.__name__)
        return True


def compiled(dispatcher: Any, signature: tuple[Any, ...]) -> bool:
    """Whether ``dispatcher`` is compiled for ``signature`` in this process or on disk (True
    where that cannot be told)."""
    return signature in dispatcher.overloads or _in_disk_cache(dispatcher, signature)


def compile_in_child(jobs: list[tuple[Any, tuple[Any, ...]]]) -> int | None:
    """Fork a process that compiles each (dispatcher, signature of numba types) of ``jobs``
    not compiled yet into the disk cache, in turn (:func:`hybridctl.children.fork_helper`);
    its pid, or None where nothing was forked (the module docstring)."""
    missing = [(dispatcher, signature) for dispatcher, signature in jobs if not compiled(
        dispatcher, signature)]  # fmt: skip
    if not missing:
        return None

    def compile_them() -> None:
        for dispatcher, signature in missing:
            dispatcher.compile(signature)

    pid = fork_helper(compile_them)
    if pid is not None:
        names = ", ".join(dispatcher.py_func.__name__ for dispatcher, _ in missing)
        logger.debug("compiling %s in process %d", names, pid)
    return pid


def wait_for(pid: int | None) -> None:
    """Wait for the process :func:`compile_in_child` forked (nothing for None); interrupted
    (Ctrl-C), end it first."""
    if pid is None:
        return
    try:
        os.waitpid(pid, 0)
    except ChildProcessError:  # already collected
        pass
    except BaseException:
        end_child(pid)
        raise
