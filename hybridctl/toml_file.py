"""The library's TOML files (scenarios, worlds, studies): read one way for all of them
(:mod:`tomllib`), and written with ``tomli-w``."""

from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import tomli_w

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["UnreadableToml", "UnwritableToml", "read_toml", "toml_text"]


class UnreadableToml(ValueError):
    """A file that is not UTF-8 text or not valid TOML; the message names the file and why.
    Each caller raises it again as its own typed error (ScenarioError, WorldError, StudyError)."""


def read_toml(path: Path) -> dict[str, Any]:
    """The table of the TOML file at ``path``.

    Raises:
        UnreadableToml: the file is not UTF-8 text (a binary file) or not valid TOML.
    """
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as error:
        raise UnreadableToml(
            f"'{path}' is not a text file (not UTF-8 at byte {error.start})"
        ) from None
    except tomllib.TOMLDecodeError as error:
        raise UnreadableToml(f"'{path}' is not valid TOML: {error}") from None


class UnwritableToml(ValueError):
    """A value with no TOML form (None, an object); the message names its key path."""


def _plain(value: Any, where: str) -> Any:
    """``value`` with tuples as lists and numpy scalars as Python numbers, the forms
    ``tomli-w`` writes."""
    if value is None:
        raise UnwritableToml(f"{where}: None has no TOML form")
    if isinstance(value, Mapping):
        return {str(k): _plain(v, f"{where}.{k}" if where else str(k)) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v, where) for v in value]
    if hasattr(value, "item") and not isinstance(value, str):  # a numpy scalar
        return value.item()
    return value


def toml_text(mapping: Mapping[str, Any], header: str = "") -> str:
    """TOML text of ``mapping`` (which :func:`read_toml` reads back as it is), after ``header``
    as ``#`` comment lines.

    Raises:
        UnwritableToml: a value has no TOML form (None, an object).
    """
    comments = "".join(f"# {line}".rstrip() + "\n" for line in header.splitlines())
    try:
        body = tomli_w.dumps(_plain(mapping, ""))
    except TypeError as error:
        raise UnwritableToml(f"a value has no TOML form: {error}") from None
    return comments + ("\n" if comments else "") + body
