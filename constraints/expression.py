r"""Surfaces written as text: a safe parser to sympy, exact derivatives, compiled functions.

The text is parsed with Python's :mod:`ast` and translated node by node into sympy, so that
nothing in it is ever evaluated as Python: only the symbols ``x, y, z`` [m], numbers, the
constants ``pi`` and ``e``, the operators ``+ - * / **`` (``^`` is read as a power) and the
elementary functions of :data:`FUNCTIONS` are accepted. The gradient and Hessian are derived
symbolically and the three functions compiled with ``sympy.lambdify`` to Python's ``math``
module (a few µs per call on a 3-vector, with common subexpressions shared).
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from constraints.exceptions import InvalidExpression

__all__ = ["FUNCTIONS", "CompiledSurface", "compile_expression"]

MAX_LENGTH = 10_000
"""Longest expression accepted [characters]."""

FUNCTIONS = (
    "sin",
    "cos",
    "tan",
    "asin",
    "acos",
    "atan",
    "atan2",
    "sinh",
    "cosh",
    "tanh",
    "asinh",
    "acosh",
    "atanh",
    "exp",
    "log",
    "sqrt",
    "cbrt",
    "hypot",
    "abs",
)
"""Functions an expression may call (``atan2`` and ``hypot`` take two arguments)."""

_ALLOWED = "x, y, z, numbers, pi, e, + - * / ** (or ^), and " + ", ".join(FUNCTIONS)


class CompiledSurface(NamedTuple):
    """φ, ∇φ and ∇²φ of an expression, compiled."""

    value: Callable[[np.ndarray], float]
    gradient: Callable[[np.ndarray], np.ndarray]
    hessian: Callable[[np.ndarray], np.ndarray]
    flat: bool
    """The Hessian is identically zero (a plane)."""
    text: str
    """sympy's form of φ."""


def _sympy_functions() -> dict[str, tuple[Any, int]]:
    import sympy as sp

    def hypot(a: Any, b: Any) -> Any:
        return sp.sqrt(a**2 + b**2)

    table: dict[str, tuple[Any, int]] = {
        name: (getattr(sp, name), 1)
        for name in FUNCTIONS
        if name not in ("atan2", "hypot", "abs", "cbrt")
    }
    table.update(
        {"atan2": (sp.atan2, 2), "hypot": (hypot, 2), "abs": (sp.Abs, 1), "cbrt": (sp.cbrt, 1)}
    )
    return table


def _translate(expression: str) -> Any:
    """The sympy expression of the text, built node by node (never evaluated as Python)."""
    import sympy as sp

    if not isinstance(expression, str):
        raise InvalidExpression(repr(expression), "give φ(x, y, z) as a string")
    if len(expression) > MAX_LENGTH:
        raise InvalidExpression(expression[:40] + "…", f"longer than {MAX_LENGTH} characters")
    try:  # ^ is a power, with the power's precedence: replaced before Python parses the text
        tree = ast.parse(expression.strip().replace("^", "**"), mode="eval")
    except SyntaxError as error:
        raise InvalidExpression(
            expression, f"not a formula ({error.msg}); use {_ALLOWED}"
        ) from None
    except (RecursionError, MemoryError):
        raise InvalidExpression(expression[:40] + "…", "nested too deeply") from None
    symbols = {name: sp.Symbol(name, real=True) for name in ("x", "y", "z")}
    constants = {"pi": sp.pi, "e": sp.E}
    functions = _sympy_functions()
    binary = {
        ast.Add: lambda a, b: a + b,
        ast.Sub: lambda a, b: a - b,
        ast.Mult: lambda a, b: a * b,
        ast.Div: lambda a, b: a / b,
        ast.Pow: lambda a, b: a**b,
    }

    def visit(node: ast.AST) -> Any:
        if isinstance(node, ast.Expression):
            return visit(node.body)
        if isinstance(node, ast.BinOp) and type(node.op) in binary:
            return binary[type(node.op)](visit(node.left), visit(node.right))
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
            operand = visit(node.operand)
            return -operand if isinstance(node.op, ast.USub) else operand
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, int | float):
                raise InvalidExpression(expression, f"{node.value!r} is not a real number")
            if isinstance(node.value, float) and not math.isfinite(node.value):
                literal = ast.get_source_segment(expression, node) or repr(node.value)
                raise InvalidExpression(
                    expression, f"the number {literal} is not finite (beyond a float's range)"
                )
            return (
                sp.Integer(node.value) if isinstance(node.value, int) else sp.Float(node.value, 17)
            )
        if isinstance(node, ast.Name):
            if node.id in symbols:
                return symbols[node.id]
            if node.id in constants:
                return constants[node.id]
            raise InvalidExpression(
                expression, f"unknown name '{node.id}'; an expression may use {_ALLOWED}"
            )
        if isinstance(node, ast.Call):
            name = node.func.id if isinstance(node.func, ast.Name) else ast.unparse(node.func)
            if name not in functions:
                raise InvalidExpression(
                    expression, f"'{name}' is not an allowed function; allowed: {_ALLOWED}"
                )
            function, arity = functions[name]
            if node.keywords or len(node.args) != arity:
                raise InvalidExpression(expression, f"{name} takes {arity} positional argument(s)")
            return function(*(visit(argument) for argument in node.args))
        raise InvalidExpression(
            expression, f"'{ast.unparse(node)}' is not allowed; an expression may use {_ALLOWED}"
        )

    try:
        result = visit(tree)
    except RecursionError:
        raise InvalidExpression(expression[:40] + "…", "nested too deeply") from None
    if result.has(sp.I) or result.has(sp.zoo, sp.nan, sp.oo):
        raise InvalidExpression(expression, "φ is not a finite real function")
    if result.is_extended_real is False:
        raise InvalidExpression(
            expression,
            "φ is never real: it takes a root, logarithm or inverse function of a value outside "
            "its domain for every real x, y, z",
        )
    if not result.free_symbols & set(symbols.values()):
        raise InvalidExpression(
            expression, "φ does not depend on x, y or z: its zero set is empty or all of space"
        )
    return result, [symbols["x"], symbols["y"], symbols["z"]]


def compile_expression(expression: str) -> CompiledSurface:
    """Parse φ(x, y, z), derive ∇φ and ∇²φ exactly, compile the three.

    Raises:
        InvalidExpression: a syntax error, a name or function outside the allowed set, a
            constant φ, a φ with a kink; the message quotes the expression and says what is
            allowed.
    """
    import sympy as sp

    phi, xyz = _translate(expression)
    gradient = [sp.diff(phi, s) for s in xyz]
    hessian = [[sp.diff(g, s) for s in xyz] for g in gradient]
    kinks = (sp.sign, sp.DiracDelta, sp.Heaviside, sp.Derivative)
    if any(entry.has(*kinks) for row in hessian for entry in row):
        raise InvalidExpression(
            expression,
            "φ has a kink (an abs whose argument crosses 0): its gradient jumps there and its "
            "Hessian is not a function, and a constraint needs φ twice differentiable; smooth "
            "it, e.g. sqrt(u**2 + 1e-8) for abs(u)",
        )
    flat = all(sp.simplify(entry) == 0 for row in hessian for entry in row)
    value_fn = sp.lambdify(xyz, phi, modules="math")
    gradient_fn = sp.lambdify(xyz, gradient, modules="math", cse=True)
    hessian_fn = sp.lambdify(xyz, hessian, modules="math", cse=True)

    def guarded(function: Callable[..., Any], what: str) -> Callable[[np.ndarray], Any]:
        def evaluate(x: np.ndarray) -> Any:
            try:
                return function(*np.asarray(x, dtype=float).tolist())
            except (ValueError, ZeroDivisionError, OverflowError) as error:
                raise InvalidExpression(
                    expression, f"{what} is not defined at x = {np.asarray(x).tolist()} ({error})"
                ) from None

        return evaluate

    value = guarded(value_fn, "φ")
    grad = guarded(gradient_fn, "∇φ")
    hess = guarded(hessian_fn, "∇²φ")
    return CompiledSurface(
        lambda x: float(value(x)),
        lambda x: np.array(grad(x), dtype=float),
        lambda x: np.array(hess(x), dtype=float),
        flat,
        str(phi),
    )
