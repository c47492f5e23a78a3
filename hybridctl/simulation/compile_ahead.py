"""A first run compiles the step's parts on both cores, each part once.

The compiled step is functions that compile apart (:mod:`hybridctl.simulation.compiled_step`):
``settle`` for the constraint, ``sense`` for the sensor, ``command`` and ``respond``, the
constraint's geometry, the law's entry and kernel and the plant's kernel (the last four called
through their address, :mod:`hybridctl.address_calls`). On a first run none of them is in
numba's disk cache, and compiling them one after the other is most of the run's wall time.
:func:`compile_shared` forks a process that takes them from the last one back, while this one
takes them in order (:class:`hybridctl.children.SharedWork`): each part compiles under its own
file lock, on whichever process reaches it first, and the other loads it from the cache
(numba's cache is safe for processes that save at the same time:
:func:`robots.compile_cache.serialise_cache_saves`). Each compilation also holds a lock of its
own in the cache (:func:`compile_lock`), so that other processes of the machine that need the
same part at the same time (two test workers, a study's workers) wait for it and load it too.
The costs differ by ten times and from one case to the next (the paper's law compiles in 4 s,
the UR5's in 12 s, the geometry in 12 s), so no fixed split balances the two cores; taking them
from both ends does.

Nothing is forked where it would not help or might not be safe: fewer than two parts to
compile, a platform other than Linux, a process with other threads (a lock one of them holds
would stay held in the child), or a numba whose cache is not built as expected. The child dies
with its parent (:func:`hybridctl.children.die_with_parent`) and never raises: should it fail,
this process compiles what it left, as without it.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from filelock import FileLock

from hybridctl.children import SharedWork, end_child, fork_helper

__all__ = ["compile_lock", "compile_shared", "compiled"]

logger = logging.getLogger(__name__)

Job = tuple[Any, tuple[Any, ...]]
"""A (dispatcher, signature of numba types) to compile."""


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


def compile_lock(dispatcher: Any, signature: tuple[Any, ...]) -> Any:
    """The file lock a compilation of ``dispatcher`` for ``signature`` holds, in its folder of
    numba's disk cache: shared by every process of the machine that compiles into that cache (a
    run and its helper, two test workers, a study's workers, two commands), so that one that
    reaches a job another is compiling waits, then loads that one's entry from the cache
    instead of compiling the job again. A null context where the cache's folder cannot be read
    (another numba's internals)."""
    try:
        folder = Path(dispatcher._cache._cache_path)
    except AttributeError:
        logger.debug("no cache folder for %s: it compiles unlocked", dispatcher.py_func.__name__)
        return contextlib.nullcontext()
    digest = hashlib.blake2b(repr(signature).encode(), digest_size=8).hexdigest()
    folder.mkdir(parents=True, exist_ok=True)
    return FileLock(folder / f"{dispatcher.py_func.__qualname__}-{digest}.compile.lock")


def compile_shared(jobs: list[Job], notice: Callable[[], None], notice_after: float = 2.0) -> None:
    """Compile (or load) every job not compiled yet, on both cores where there are two or more
    (the module docstring): returns when this process has them all. ``notice`` is called once
    if that lasts more than ``notice_after`` seconds (a cached job loads in a fraction of a
    second)."""
    missing = [(dispatcher, signature) for dispatcher, signature in jobs if not compiled(
        dispatcher, signature)]  # fmt: skip
    if not missing:
        return

    def compile_one(index: int) -> None:
        dispatcher, signature = missing[index]
        with compile_lock(dispatcher, signature):
            dispatcher.compile(signature)

    with tempfile.TemporaryDirectory(prefix="hybridctl-compile-") as folder:
        shared = SharedWork(Path(folder), len(missing))
        child = fork_helper(lambda: shared.help(compile_one)) if len(missing) > 1 else None
        if child is not None:
            names = ", ".join(dispatcher.py_func.__name__ for dispatcher, _ in missing)
            logger.debug("compiling %s with process %d", names, child)
        timer = threading.Timer(notice_after, notice)  # after the fork: a thread forbids it
        timer.daemon = True
        timer.start()
        try:
            for index in range(len(missing)):
                shared.take(index, lambda index=index: compile_one(index))
            if child is not None:
                os.waitpid(child, 0)  # it has returned or is returning: every job is done
        except BaseException:
            end_child(child)
            raise
        finally:
            timer.cancel()
            timer.join()  # its thread holds ``notice`` (a stepper's method) until it ends
