"""TOML text of a nested mapping (a scenario's description), which :mod:`tomllib` reads back.

Tables become ``[a.b]`` sections, lists of tables ``[[a.b]]`` sections, tables inside lists
inline tables; strings are basic strings, floats keep every digit (``repr``), ``inf``/``nan``
are TOML's. None has no TOML form and is refused.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

from hybridctl.studies.errors import StudyError

__all__ = ["dumps"]

_BARE = re.compile(r"[A-Za-z0-9_-]+")


def _key(key: Any) -> str:
    text = str(key)
    return text if _BARE.fullmatch(text) else json.dumps(text, ensure_ascii=False)


def _is_table(value: Any) -> bool:
    return isinstance(value, Mapping)


def _is_table_list(value: Any) -> bool:
    return (
        isinstance(value, list | tuple)
        and bool(value)
        and all(isinstance(v, Mapping) for v in value)
    )


def _value(value: Any, where: str) -> str:
    if value is None:
        raise StudyError(f"{where}: None has no TOML form")
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        text = repr(value)
        return text if any(c in text for c in ".en") else f"{text}.0"
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, Mapping):
        items = ", ".join(f"{_key(k)} = {_value(v, f'{where}.{k}')}" for k, v in value.items())
        return "{ " + items + " }" if items else "{}"
    if isinstance(value, Sequence):
        return "[" + ", ".join(_value(v, where) for v in value) + "]"
    if hasattr(value, "item"):  # a numpy scalar
        return _value(value.item(), where)
    raise StudyError(f"{where}: {type(value).__name__} {value!r} has no TOML form")


def _table(
    lines: list[str], table: Mapping[str, Any], prefix: tuple[str, ...], array: bool
) -> None:
    name = ".".join(_key(p) for p in prefix)
    scalars = [(k, v) for k, v in table.items() if not (_is_table(v) or _is_table_list(v))]
    tables = [(k, v) for k, v in table.items() if _is_table(v)]
    lists = [(k, v) for k, v in table.items() if _is_table_list(v)]
    if prefix and (array or scalars or not (tables or lists)):
        if lines:
            lines.append("")
        lines.append(f"[[{name}]]" if array else f"[{name}]")
    for key, value in scalars:
        lines.append(f"{_key(key)} = {_value(value, name + '.' + str(key) if name else str(key))}")
    for key, value in tables:
        _table(lines, value, (*prefix, str(key)), False)
    for key, value in lists:
        for item in value:
            _table(lines, item, (*prefix, str(key)), True)


def dumps(mapping: Mapping[str, Any], header: str = "") -> str:
    """TOML text of ``mapping``, after ``header`` as ``#`` comment lines.

    Raises:
        StudyError: a value has no TOML form (None, an object).
    """
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    if lines:
        lines.append("")
    body: list[str] = []
    _table(body, mapping, (), False)
    return "\n".join(lines + body) + "\n"
