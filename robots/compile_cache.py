"""Where the compiled kernels of ``robots``, ``constraints`` and ``hybridctl`` are cached: one
folder per content hash of all their sources, so that the cache cannot serve old code.

numba's own cache (``cache=True``) checks each function against its own file's timestamp only:
a kernel that calls or inlines a function of another file keeps serving the machine code of that
function's old version after an edit of the other file. Every package of this library imports
this module first (before any kernel is decorated), and it points numba's cache at

    ``$NUMBA_CACHE_DIR/hybridctl-<hash>`` (where the variable is set), else
    ``~/.cache/hybridctl/numba/<hash>`` (``$XDG_CACHE_HOME`` respected),

``<hash>`` a BLAKE2b digest of every ``.py`` file of the three packages (names and contents,
about 200 files, a few ms at import) and numba's optimisation level. Any edit starts a new
folder: the next run compiles once and caches again (``tests/test_compile_cache.py`` edits a
kernel in a copy and sees the edit).

It also sets numba's (LLVM's) optimisation level to :data:`OPTIMISATION_LEVEL` where
``NUMBA_OPT`` is not set. The kernels work on arrays of a few entries, and a step's cost is
Pinocchio's passes and the calls between them: level 1 compiles a first run about a quarter
faster than numba's default 3, and its steps cost the same (``docs/design.md``).

And it makes numba's cache safe for processes that compile at the same time (two test
workers, a study's workers, the step's parts compiled in parallel). numba saves an entry by
reading the function's index, choosing the first unused data-file number and writing the index
back; two processes saving two signatures of one function at once can choose the same file, and
the index then serves one signature the other's machine code. Each save holds a file lock on
its cache folder (:func:`serialise_cache_saves`, ``tests/test_compile_cache.py``).
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
from pathlib import Path
from typing import Any

import numba
from filelock import FileLock

__all__ = [
    "OPTIMISATION_LEVEL",
    "PACKAGES",
    "cache_folder",
    "serialise_cache_saves",
    "source_hash",
]

logger = logging.getLogger(__name__)

PACKAGES = ("robots", "constraints", "hybridctl")
"""The packages whose compiled code shares the cache (and whose sources key it)."""

OPTIMISATION_LEVEL = 1
"""numba's optimisation level (``NUMBA_OPT``) unless the environment sets one."""


def source_hash(root: Path | None = None) -> str:
    """The digest (16 hex digits) of every ``.py`` file of :data:`PACKAGES` under ``root`` (the
    folder that holds them; this installation's when None)."""
    root = Path(__file__).resolve().parent.parent if root is None else root
    digest = hashlib.blake2b(digest_size=8)
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            digest.update(path.relative_to(root).as_posix().encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def cache_folder() -> Path:
    """The cache folder of this installation's sources (the module docstring)."""
    key = f"{source_hash()}-o{os.environ.get('NUMBA_OPT', '3')}"
    given = os.environ.get("NUMBA_CACHE_DIR")
    if given:
        return Path(given) / f"hybridctl-{key}"
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "hybridctl" / "numba" / key


SAVE_LOCK = ".hybridctl-save.lock"
"""The lock file, in each cache folder, that numba's saves into that folder hold."""


def serialise_cache_saves() -> bool:
    """Make every save into numba's on-disk cache hold :data:`SAVE_LOCK` of its folder (the
    module docstring). Returns False, and leaves numba as it is, where numba's cache is not
    built as this expects (``numba.core.caching.IndexDataCacheFile.save``)."""
    try:
        from numba.core.caching import IndexDataCacheFile

        save = IndexDataCacheFile.save
    except (ImportError, AttributeError):
        logger.debug("numba's cache has no IndexDataCacheFile.save: its saves are not locked")
        return False
    if getattr(save, "serialised", False):
        return True

    @functools.wraps(save)
    def locked_save(self: Any, key: Any, data: Any) -> None:
        with FileLock(os.path.join(self._cache_path, SAVE_LOCK)):
            save(self, key, data)

    locked_save.serialised = True  # type: ignore[attr-defined]
    IndexDataCacheFile.save = locked_save
    return True


serialise_cache_saves()
if "NUMBA_OPT" not in os.environ:
    os.environ["NUMBA_OPT"] = str(OPTIMISATION_LEVEL)  # and so in every worker this starts
    numba.config.reload_config()
numba.config.CACHE_DIR = str(cache_folder())
