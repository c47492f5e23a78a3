"""Reading the library's TOML files (scenarios, worlds, studies), one way for all of them."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["UnreadableToml", "read_toml"]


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
