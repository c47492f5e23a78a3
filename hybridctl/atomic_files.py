"""Files written whole or not at all: each to a temporary name beside it, renamed into place."""

from __future__ import annotations

import contextlib
import os
import uuid
from collections.abc import Iterator
from pathlib import Path

__all__ = ["TEMPORARY_PATTERN", "replacing"]

TEMPORARY_PATTERN = ".*.tmp-*"
"""The glob of the temporary files :func:`replacing` writes (``.<stem>.tmp-<pid>-<id><suffix>``),
left behind only by a process that was killed while writing."""


@contextlib.contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """A temporary name beside ``path`` (same folder and suffix) to write to. When the block
    ends without an error it is renamed to ``path`` (:func:`os.replace`, atomic on one file
    system), so that a reader sees the old file or the new one, never a truncated one; on an
    error it is removed and ``path`` is left as it was. Unique per process and call, so threads
    and processes may write beside each other."""
    path = Path(path)
    temporary = path.with_name(
        f".{path.stem}.tmp-{os.getpid()}-{uuid.uuid4().hex[:6]}{path.suffix}"
    )
    try:
        yield temporary
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)
