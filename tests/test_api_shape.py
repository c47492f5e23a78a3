"""The shape of the library's API: no function takes more than :data:`MAX_PARAMETERS` arguments
(related options go into a small record instead, e.g. :class:`hybridctl.Hardware`)."""

from __future__ import annotations

import ast
from pathlib import Path

MAX_PARAMETERS = 10
"""Positional-only, positional and keyword-only parameters, ``self`` and ``cls`` excluded."""

PACKAGES = ("hybridctl", "constraints", "robots")
ROOT = Path(__file__).resolve().parent.parent


def parameter_count(function: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """The parameters a caller can name or place (``*args`` and ``**kwargs`` not counted)."""
    arguments = function.args
    names = [a.arg for a in (*arguments.posonlyargs, *arguments.args, *arguments.kwonlyargs)]
    return sum(name not in ("self", "cls") for name in names)


def too_long(path: Path) -> list[str]:
    """``path:line qualified.name (count)`` of each function in ``path`` beyond the limit."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                name = f"{prefix}{child.name}"
                count = parameter_count(child)
                if count > MAX_PARAMETERS:
                    where = path.relative_to(ROOT).as_posix()
                    found.append(f"{where}:{child.lineno} {name} ({count})")
                visit(child, f"{name}.")
            elif isinstance(child, ast.ClassDef):
                visit(child, f"{prefix}{child.name}.")
            else:
                visit(child, prefix)

    visit(tree, "")
    return found


def test_the_scan_counts_every_kind_of_parameter() -> None:
    source = "def f(a, /, b, *args, c, d=1, **kwargs): pass\nclass K:\n    def m(self, x): pass\n"
    tree = ast.parse(source)
    functions = [node for node in ast.walk(tree) if isinstance(node, ast.FunctionDef)]
    assert [parameter_count(f) for f in functions] == [4, 1]


def test_no_library_function_takes_more_than_ten_parameters() -> None:
    files = sorted(p for package in PACKAGES for p in (ROOT / package).rglob("*.py"))
    assert len(files) > 50  # the packages were found
    offenders = [line for path in files for line in too_long(path)]
    assert not offenders, (
        f"functions with more than {MAX_PARAMETERS} parameters (group related options into a "
        "frozen record):\n" + "\n".join(offenders)
    )
