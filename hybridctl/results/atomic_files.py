"""Files written whole or not at all, each carrying the identity of the run whose folder it is in.

Each file is written to a temporary name beside it, then renamed into place (:func:`replacing`).

A run's output folder (:class:`hybridctl.results.outputs.OutputFolder`) has an identity, its *run
id* (a uuid4 hex made when the folder is claimed, kept in ``metadata.json`` as ``run_id``). While a
process writes for a run (:func:`writing_for`: the process holding the folder, and the workers it
forks meanwhile), every file :func:`replacing` writes into that folder is stamped with the run id
before its rename (:func:`stamp_identity`), and renamed only if the folder still belongs to that
run; otherwise it is not written, and the refusal is logged and raised (:class:`OutputError`).
So a file whose identity (:func:`read_identity`) differs from the folder's was not written by
the run the folder holds.

The identity in each format (the same run id, 32 hexadecimal digits):

* ``.json``: the field ``"run_id"`` of the top-level object;
* ``.npz``: the entry ``run_id``, a 0-d string array (``numpy.load(path)["run_id"]``);
* ``.png``: a ``tEXt`` chunk ``hybridctl-run-id`` right after ``IHDR`` (the chunk
  ``savefig(metadata={...})`` writes; ``PIL.Image.open(path).text``);
* ``.html``: ``<meta name="hybridctl-run-id" content="…">`` first in ``<head>``;
* ``.xml``, ``.urdf``: ``<!-- hybridctl-run-id: … -->`` after the XML declaration;
* ``.md``: the same comment as the first line; ``.csv``: a first line ``# hybridctl-run-id: …``.
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import os
import re
import struct
import uuid
import zipfile
import zlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import NamedTuple

import numpy as np

from hybridctl.exceptions import OutputError

__all__ = [
    "IDENTITY_KEY",
    "RUN_ID_FIELD",
    "TEMPORARY_PATTERN",
    "new_run_id",
    "read_identity",
    "replacing",
    "stamp_identity",
    "writing_for",
]

logger = logging.getLogger(__name__)

TEMPORARY_PATTERN = ".*.tmp-*"
"""The glob of the temporary files :func:`replacing` writes (``.<stem>.tmp-<pid>-<id><suffix>``),
left behind only by a process that was killed while writing."""

RUN_ID_FIELD = "run_id"
"""Name of the run id in ``metadata.json`` and every JSON output, and of its entry in a ``.npz``."""

IDENTITY_KEY = "hybridctl-run-id"
"""Name of the run id in a PNG ``tEXt`` chunk and in the comment or ``<meta>`` of a text file."""

_HEAD_BYTES = 4096
"""How far into a text file its stamp is looked for (it is written at the start)."""

_TEXT_STAMP = re.compile(
    re.escape(IDENTITY_KEY).encode() + rb'(?::\s*|"\s+content=")([0-9A-Za-z_-]+)'
)
"""The stamp of a text format; group 1 is the run id."""

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def new_run_id() -> str:
    """A new run identity: 32 hexadecimal digits (uuid4)."""
    return uuid.uuid4().hex


# ---------------------------------------------------------------------------- per format
def _stamp_json(data: bytes, run_id: str, path: Path) -> bytes:
    try:
        payload = json.loads(data)
    except ValueError as error:
        raise OutputError(f"{path} cannot be stamped: it is not JSON ({error})") from None
    if not isinstance(payload, dict):
        raise OutputError(f"{path} cannot be stamped: it holds no JSON object")
    payload[RUN_ID_FIELD] = run_id
    return json.dumps(payload, indent=2, ensure_ascii=False).encode("utf-8")


def _read_json(data: bytes, path: Path) -> str | None:
    try:
        payload = json.loads(data)
    except ValueError as error:
        raise OutputError(f"{path} cannot be read, it is not JSON ({error})") from None
    value = payload.get(RUN_ID_FIELD) if isinstance(payload, dict) else None
    return None if value is None else str(value)


def _png_chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def _png_chunks(data: bytes, path: Path) -> Iterator[tuple[bytes, bytes, bytes]]:
    """(type, body, whole chunk) of each chunk of a PNG file."""
    if not data.startswith(_PNG_SIGNATURE):
        raise OutputError(f"{path} cannot be read, it is not a PNG image")
    offset = len(_PNG_SIGNATURE)
    while offset + 12 <= len(data):
        (length,) = struct.unpack(">I", data[offset : offset + 4])
        end = offset + 12 + length
        if end > len(data):
            raise OutputError(f"{path} cannot be read, it is a truncated PNG image")
        yield data[offset + 4 : offset + 8], data[offset + 8 : end - 4], data[offset:end]
        offset = end


def _is_png_stamp(kind: bytes, body: bytes) -> bool:
    return kind == b"tEXt" and body.startswith(IDENTITY_KEY.encode() + b"\0")


def _stamp_png(data: bytes, run_id: str, path: Path) -> bytes:
    chunks = [(kind, chunk) for kind, body, chunk in _png_chunks(data, path)
              if not _is_png_stamp(kind, body)]  # fmt: skip
    if not chunks or chunks[0][0] != b"IHDR":
        raise OutputError(f"{path} cannot be stamped: its first chunk is not IHDR")
    stamp = _png_chunk(b"tEXt", IDENTITY_KEY.encode() + b"\0" + run_id.encode("latin-1"))
    return _PNG_SIGNATURE + chunks[0][1] + stamp + b"".join(chunk for _, chunk in chunks[1:])


def _read_png(data: bytes, path: Path) -> str | None:
    for kind, body, _ in _png_chunks(data, path):
        if _is_png_stamp(kind, body):
            return body.partition(b"\0")[2].decode("latin-1")
        if kind == b"IDAT":
            return None
    return None


def _text_stamper(template: str, after: re.Pattern[bytes] | None) -> Callable[..., bytes]:
    """A stamp of a text format: ``template`` (with ``{}`` for the run id) inserted after the
    first match of ``after`` in the file's head (at the start when None or not found); a stamp
    already there has its run id replaced."""

    def stamp(data: bytes, run_id: str, path: Path) -> bytes:
        found = _TEXT_STAMP.search(data, 0, _HEAD_BYTES)
        if found is not None:
            return data[: found.start(1)] + run_id.encode() + data[found.end(1) :]
        anchor = None if after is None else after.search(data, 0, _HEAD_BYTES)
        at = 0 if anchor is None else anchor.end()
        return data[:at] + template.format(run_id).encode() + data[at:]

    return stamp


def _read_text(data: bytes, path: Path) -> str | None:
    found = _TEXT_STAMP.search(data, 0, _HEAD_BYTES)
    return None if found is None else found.group(1).decode()


_XML_STAMP = _text_stamper("<!-- " + IDENTITY_KEY + ": {} -->\n", re.compile(rb"^<\?xml.*?\?>\s*"))


class _Format(NamedTuple):
    """How a run id is written into, and read from, the bytes of one file format."""

    stamp: Callable[[bytes, str, Path], bytes]
    read: Callable[[bytes, Path], str | None]


_FORMATS: dict[str, _Format] = {
    ".json": _Format(_stamp_json, _read_json),
    ".png": _Format(_stamp_png, _read_png),
    ".html": _Format(
        _text_stamper(
            '<meta name="' + IDENTITY_KEY + '" content="{}">',
            re.compile(rb"<head[^>]*>(?:\s*<meta\s+charset=[^>]*>)?", re.I),
        ),
        _read_text,
    ),
    ".xml": _Format(_XML_STAMP, _read_text),
    ".urdf": _Format(_XML_STAMP, _read_text),
    ".md": _Format(_text_stamper("<!-- " + IDENTITY_KEY + ": {} -->\n", None), _read_text),
    ".csv": _Format(_text_stamper("# " + IDENTITY_KEY + ": {}\n", None), _read_text),
}
"""The formats stamped on their bytes in memory (``.npz`` is stamped by adding an entry to the
archive, which is not read whole)."""

_NPZ_ENTRY = RUN_ID_FIELD + ".npy"


def _stamp_npz(path: Path, run_id: str) -> None:
    entry = io.BytesIO()
    np.lib.format.write_array(entry, np.array(run_id), allow_pickle=False)
    try:
        with zipfile.ZipFile(path) as archive:
            stamped = _NPZ_ENTRY in archive.namelist()
        if stamped:  # replaced: the archive is copied without its old entry
            copy = path.with_name(path.name + ".restamp")
            try:
                with zipfile.ZipFile(path) as source, zipfile.ZipFile(copy, "w") as target:
                    for info in source.infolist():
                        if info.filename != _NPZ_ENTRY:
                            target.writestr(info, source.read(info))
                os.replace(copy, path)
            finally:
                copy.unlink(missing_ok=True)
        with zipfile.ZipFile(path, "a") as archive:
            archive.writestr(_NPZ_ENTRY, entry.getvalue())
    except (OSError, zipfile.BadZipFile) as error:
        raise OutputError(f"{path} cannot be stamped ({type(error).__name__}: {error})") from None


def _read_npz(path: Path) -> str | None:
    try:
        with zipfile.ZipFile(path) as archive:
            if _NPZ_ENTRY not in archive.namelist():
                return None
            with archive.open(_NPZ_ENTRY) as stream:
                return str(np.lib.format.read_array(stream, allow_pickle=False))
    except (OSError, ValueError, zipfile.BadZipFile) as error:
        raise OutputError(
            f"{path} cannot be read, it is truncated or corrupt ({type(error).__name__}: {error})"
        ) from None


def _format_of(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix != ".npz" and suffix not in _FORMATS:
        known = ", ".join(sorted([*_FORMATS, ".npz"]))
        raise OutputError(
            f"{path} cannot carry a run id: no stamp is defined for {suffix or 'no suffix'} "
            f"files (only for {known}; hybridctl.results.atomic_files)"
        )
    return suffix


def stamp_identity(path: str | Path, run_id: str) -> None:
    """Write ``run_id`` into the file ``path`` (in place; see the module docstring for each
    format), replacing the run id it carried; nothing is written if it carries ``run_id``.

    Raises:
        OutputError: the file cannot be read or written, is not of its suffix's format, or
            its suffix has no stamp.
    """
    path = Path(path)
    suffix = _format_of(path)
    if read_identity(path) == run_id:
        return
    if suffix == ".npz":
        _stamp_npz(path, run_id)
        return
    try:
        path.write_bytes(_FORMATS[suffix].stamp(path.read_bytes(), run_id, path))
    except OSError as error:
        raise OutputError(f"{path} cannot be stamped ({error.strerror or error})") from None


def read_identity(path: str | Path) -> str | None:
    """The run id the file ``path`` carries (:func:`stamp_identity`), or None if it carries
    none.

    Raises:
        OutputError: the file cannot be read or is not of its suffix's format (a truncated
            archive or image, text that is not JSON), or its suffix has no stamp.
    """
    path = Path(path)
    suffix = _format_of(path)
    if suffix == ".npz":
        return _read_npz(path)
    form = _FORMATS[suffix]
    try:
        with path.open("rb") as stream:  # a text format's stamp is in its head
            data = stream.read(_HEAD_BYTES if form.read is _read_text else -1)
    except OSError as error:
        raise OutputError(f"{path} cannot be read ({error.strerror or error})") from None
    return form.read(data, path)


# ------------------------------------------------------------------------- who may write
class _RunWriter(NamedTuple):
    run_id: str
    refusal: Callable[[], str | None]
    """Why the folder no longer belongs to the run (a sentence), or None while it does."""


_RUN_FOLDERS: dict[Path, _RunWriter] = {}
"""The folders this process writes for a run, by resolved path (inherited by forked children)."""


@contextlib.contextmanager
def writing_for(
    folder: str | Path, run_id: str, refusal: Callable[[], str | None]
) -> Iterator[None]:
    """Within the block (and in the processes forked in it), every file :func:`replacing`
    writes directly into ``folder`` is stamped with ``run_id``, then renamed into place only if
    ``refusal()`` is None; else it is not written and OutputError is raised with that reason.

    ``refusal`` is asked just before each rename: whether the folder is still the run's (its
    claim names ``run_id``), so that a process that has outlived its run writes nothing into
    the folder of the next one.
    """
    key = Path(folder).resolve()
    previous = _RUN_FOLDERS.get(key)
    _RUN_FOLDERS[key] = _RunWriter(run_id, refusal)
    try:
        yield
    finally:
        if previous is None:
            _RUN_FOLDERS.pop(key, None)
        else:
            _RUN_FOLDERS[key] = previous


@contextlib.contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """A temporary name beside ``path`` (same folder and suffix) to write to. When the block
    ends without an error it is renamed to ``path`` (:func:`os.replace`, atomic on one file
    system), so that a reader sees the old file or the new one, never a truncated one; on an
    error it is removed and ``path`` is left as it was. Unique per process and call, so threads
    and processes may write beside each other.

    In a folder written for a run (:func:`writing_for`) the file is stamped with the run id
    before the rename, and the rename is refused if the folder no longer belongs to the run.

    Raises:
        OutputError: the folder no longer belongs to the run this process writes for (the
            message names the file and the runs); or the file cannot be stamped.
    """
    path = Path(path)
    temporary = path.with_name(
        f".{path.stem}.tmp-{os.getpid()}-{uuid.uuid4().hex[:6]}{path.suffix}"
    )
    writer = _RUN_FOLDERS.get(path.parent.resolve()) if _RUN_FOLDERS else None
    if writer is not None:
        _format_of(path)  # refused before anything is written
    try:
        yield temporary
        if writer is not None:
            try:
                stamp_identity(temporary, writer.run_id)
            except OutputError as error:
                raise OutputError(f"{path} not written, it cannot be stamped: {error}") from None
            reason = writer.refusal()
            if reason is not None:
                logger.error("%s not written by run %s: %s", path, writer.run_id, reason)
                raise OutputError(f"{path} not written by run {writer.run_id}: {reason}")
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)
