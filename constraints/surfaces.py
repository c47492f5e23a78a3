r"""Surfaces φ(x) = 0 of a point x in the world frame, with gradient and Hessian.

Every analytic surface is written so that \|∇φ\| = 1 on the surface: φ is then a length [m] near
the surface and its Lagrange multiplier a force [N] along the surface normal.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

import numpy as np

from constraints.exceptions import DegenerateSurface, InvalidSurface
from constraints.kernels import (
    CYLINDER,
    PLANE,
    SPHERE,
    SURFACE_PARAMETERS,
    surface_curvature,
    surface_gradient,
    surface_value,
)

__all__ = ["Cylinder", "ImplicitSurface", "Plane", "Sphere", "Surface", "surface_from_description"]


def _vector3(value: Any, what: str, unit: str = "m") -> np.ndarray:
    """``value`` as 3 finite floats (3,) [``unit``]; else InvalidSurface naming ``what``."""
    try:
        array = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        array = np.full(0, np.nan)
    if array.shape != (3,) or not np.isfinite(array).all():
        raise InvalidSurface(f"{what} must be 3 finite numbers [{unit}]; got {value!r}")
    return array


def _unit(value: Any, what: str) -> np.ndarray:
    array = _vector3(value, what)
    norm = float(np.linalg.norm(array))
    if norm < 1e-12:
        raise InvalidSurface(f"{what} must be a non-zero vector; got {value!r}")
    return array / norm


def _row(*parts: Any) -> np.ndarray:
    """A surface's parameter row for :mod:`constraints.kernels`, zero-padded."""
    row = np.zeros(SURFACE_PARAMETERS)
    values = np.concatenate([np.asarray(part, dtype=float).reshape(-1) for part in parts])
    row[: values.size] = values
    return row


def _positive(value: float, what: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = float("nan")
    if not np.isfinite(number) or number <= 0.0:
        raise InvalidSurface(f"{what} must be a finite positive number [m]; got {value!r}")
    return number


class Surface(ABC):
    """An implicit surface φ(x) = 0 in the world frame; x in [m]."""

    flat: bool = False
    """True when ∇²φ ≡ 0 (a plane): the curvature term of Φ̈ vanishes."""

    moving: bool = False
    """True for a surface that moves (:class:`~constraints.moving_surface.MovingSurface`)."""

    @abstractmethod
    def value(self, x: np.ndarray) -> float:
        """φ(x), zero on the surface."""

    @abstractmethod
    def gradient(self, x: np.ndarray) -> np.ndarray:
        """∇φ(x) (3,)."""

    @abstractmethod
    def hessian(self, x: np.ndarray) -> np.ndarray:
        """∇²φ(x) (3, 3), symmetric."""

    @abstractmethod
    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description (kind and parameters), for metadata and viewers."""

    def curvature(self, x: np.ndarray, xdot: np.ndarray) -> float:
        """ẋᵀ ∇²φ(x) ẋ, the surface's contribution to Φ̈ [1/s² times the units of φ]."""
        return float(xdot @ self.hessian(x) @ xdot)

    def compiled_form(self) -> tuple[int, np.ndarray] | None:
        """(kind, parameter row) of :mod:`constraints.kernels` for a surface with a compiled
        form, None for one evaluated in Python only."""
        return None

    def hessian_rate(self, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
        """d/dt ∇²φ(x(t)) = ∇³φ(x)[ẋ] (3, 3) [1/(m·s) times the units of φ/m], what the
        normal's acceleration needs (:func:`constraints.orientation_kernels.unit_normal`).

        Zero for a flat surface; otherwise central differences of :meth:`hessian` along the
        unit direction of ẋ (step 1e-5·max(1, ‖x‖) [m], scaled by ‖ẋ‖): accurate to ~1e-9 on an
        analytic Hessian, to the Hessian's own finite-difference noise otherwise.
        """
        xdot = np.asarray(xdot, dtype=float)
        speed = float(np.linalg.norm(xdot))
        if self.flat or speed == 0.0:
            return np.zeros((3, 3))
        x = np.asarray(x, dtype=float)
        step = 1e-5 * max(1.0, float(np.linalg.norm(x)))
        direction = (step / speed) * xdot
        return (self.hessian(x + direction) - self.hessian(x - direction)) * (speed / (2 * step))


class _CompiledSurface(Surface):
    """A surface whose φ, ∇φ and curvature are the compiled kernels of
    :mod:`constraints.kernels` (the simulation step evaluates the same functions)."""

    _kind: int
    _row: np.ndarray

    def value(self, x: np.ndarray) -> float:
        return float(surface_value(self._kind, self._row, np.asarray(x, dtype=float)))

    def gradient(self, x: np.ndarray) -> np.ndarray:
        return surface_gradient(self._kind, self._row, np.asarray(x, dtype=float))

    def curvature(self, x: np.ndarray, xdot: np.ndarray) -> float:
        return float(
            surface_curvature(
                self._kind, self._row, np.asarray(x, dtype=float), np.asarray(xdot, dtype=float)
            )
        )

    def compiled_form(self) -> tuple[int, np.ndarray]:
        return self._kind, self._row

    def hessian_rate(self, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
        """Zero: a plane's, a sphere's and a cylinder's Hessians are constant."""
        return np.zeros((3, 3))


class Plane(_CompiledSurface):
    r"""Plane through ``point`` with ``normal``: :math:`φ(x) = n̂ᵀ (x − p)`, the signed distance."""

    flat = True

    def __init__(self, point: Any, normal: Any) -> None:
        self.point = _vector3(point, "Plane point")
        self.normal = _unit(normal, "Plane normal")
        self._kind = PLANE
        self._row = _row(self.normal, [float(self.normal @ self.point)])
        self._zero_hessian = np.zeros((3, 3))

    def hessian(self, x: np.ndarray) -> np.ndarray:
        return self._zero_hessian

    def describe(self) -> dict[str, Any]:
        return {"kind": "plane", "point": self.point.tolist(), "normal": self.normal.tolist()}


class Sphere(_CompiledSurface):
    r"""Sphere: :math:`φ(x) = (‖x − c‖² − r²) / (2r)`, smooth everywhere, ‖∇φ‖ = 1 on it."""

    def __init__(self, center: Any, radius: float) -> None:
        self.center = _vector3(center, "Sphere center")
        self.radius = _positive(radius, "Sphere radius")
        self._kind = SPHERE
        self._row = _row(self.center, [self.radius])
        self._hessian = np.eye(3) / self.radius

    def hessian(self, x: np.ndarray) -> np.ndarray:
        return self._hessian

    def describe(self) -> dict[str, Any]:
        return {"kind": "sphere", "center": self.center.tolist(), "radius": self.radius}


class Cylinder(_CompiledSurface):
    r"""Infinite circular cylinder about the line through ``point`` along ``axis``.

    :math:`φ(x) = (‖P (x − p)‖² − r²) / (2r)` with :math:`P = I − â âᵀ`.
    """

    def __init__(self, point: Any, axis: Any, radius: float) -> None:
        self.point = _vector3(point, "Cylinder point")
        self.axis = _unit(axis, "Cylinder axis")
        self.radius = _positive(radius, "Cylinder radius")
        projector = np.eye(3) - np.outer(self.axis, self.axis)
        self._kind = CYLINDER
        self._row = _row(self.point, [self.radius], projector.reshape(-1))
        self._hessian = projector / self.radius

    def hessian(self, x: np.ndarray) -> np.ndarray:
        return self._hessian

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "cylinder",
            "point": self.point.tolist(),
            "axis": self.axis.tolist(),
            "radius": self.radius,
        }


class ImplicitSurface(Surface):
    """Any user surface φ(x) = 0, with its derivatives given or by finite differences.

    Args:
        fn: φ, a function of x (3,) [m] returning one number.
        gradient: ∇φ, optional, returning (3,); central differences of ``fn`` otherwise (step
            1e-6·max(1, ‖x‖)).
        hessian: ∇²φ, optional, returning (3, 3); central differences of the gradient otherwise
            (step 1e-5 when the gradient is analytic, 1e-4 on function values: both keep
            truncation and round-off errors near 1e-8).
        name: a label for metadata and viewers.
        bounds: ((xmin, ymin, zmin), (xmax, ymax, zmax)) [m], the region in which a viewer samples
            the surface; optional.

    Every evaluation is checked: φ must be one finite number, ∇φ three, ∇²φ a finite (3, 3)
    matrix (:class:`~constraints.exceptions.InvalidSurface` names the function and the point
    otherwise). On the first evaluation of the gradient the surface itself is checked:
    Newton steps along ∇φ from that point reach φ = 0, and if ∇φ has vanished there (below
    1e-6 of its norm at the start; φ = g² instead of g) the surface is degenerate — J_Φ would
    lose rank at every step — and :class:`~constraints.exceptions.DegenerateSurface` is raised.
    ``ImplicitSurface.from_expression`` builds one from text with exact derivatives.
    """

    expression: str | None = None
    """The text the surface was built from (:meth:`from_expression`), None for Python code."""

    def __init__(
        self,
        fn: Callable[[np.ndarray], float],
        gradient: Callable[[np.ndarray], np.ndarray] | None = None,
        hessian: Callable[[np.ndarray], np.ndarray] | None = None,
        *,
        name: str = "implicit",
        bounds: tuple[Any, Any] | None = None,
    ) -> None:
        for what, function in (("φ(x)", fn), ("gradient", gradient), ("hessian", hessian)):
            if function is not None and not callable(function):
                raise InvalidSurface(f"ImplicitSurface needs a callable {what}; got {function!r}")
        if fn is None:
            raise InvalidSurface("ImplicitSurface needs a callable φ(x); got None")
        self._fn = fn
        self._gradient = gradient
        self._hessian = hessian
        self.name = name
        self.bounds = (
            None
            if bounds is None
            else (_vector3(bounds[0], "bounds min"), _vector3(bounds[1], "bounds max"))
        )
        self._regularity_checked = False

    @classmethod
    def from_expression(
        cls, expression: str, *, name: str | None = None, bounds: tuple[Any, Any] | None = None
    ) -> ImplicitSurface:
        """φ written as text in x, y, z [m], e.g. ``"z - 0.3 - 0.5*x**2 - 0.2*y**2"``.

        Parsed safely (never evaluated as Python; see :mod:`constraints.expression` for what is
        allowed), differentiated exactly by sympy, compiled; :meth:`describe` keeps the text so
        that :func:`surface_from_description` rebuilds the surface.

        Raises:
            InvalidExpression: the text is not an allowed expression (the message says why).
        """
        from constraints.expression import compile_expression

        compiled = compile_expression(expression)
        surface = cls(
            compiled.value,
            compiled.gradient,
            compiled.hessian,
            name=expression if name is None else name,
            bounds=bounds,
        )
        surface.expression = expression
        surface.flat = compiled.flat
        return surface

    def _fail(self, what: str, x: np.ndarray, detail: str) -> InvalidSurface:
        return InvalidSurface(
            f"ImplicitSurface '{self.name}': {what} at x = {np.asarray(x).tolist()} {detail}"
        )

    def _user_array(
        self,
        fn: Callable[[np.ndarray], Any],
        x: np.ndarray,
        shape: tuple[int, ...],
        *,
        what: str,
        shaped: str,
        finite: tuple[str, str],
    ) -> np.ndarray:
        """``fn(x)`` (a user's derivative) as a float array of ``shape``, or InvalidSurface:
        ``what`` when it is no array of numbers, ``shaped`` (with its shape) when of another
        shape, ``finite[0]`` (with ``finite[1]`` and its entries) when not finite."""
        try:
            result = np.asarray(fn(x), dtype=float)
        except (TypeError, ValueError):
            raise self._fail(what, x, "") from None
        if result.shape != shape:
            raise self._fail(shaped, x, f"but returned shape {result.shape}")
        if not np.isfinite(result).all():
            raise self._fail(finite[0], x, f"{finite[1]} {result.tolist()}")
        return result

    def value(self, x: np.ndarray) -> float:
        raw = self._fn(x)
        if np.ndim(raw) != 0:
            raise self._fail(
                "φ(x) must return one number",
                x,
                f"but returned shape {np.shape(raw)}: "
                "give several surfaces as several ImplicitSurface objects",
            )
        try:
            result = float(raw)
        except (TypeError, ValueError):
            raise self._fail("φ(x) must return one number", x, f"but returned {raw!r}") from None
        if not np.isfinite(result):
            raise self._fail("φ(x) must be finite", x, f"but is {result}")
        return result

    def gradient(self, x: np.ndarray) -> np.ndarray:
        if self._gradient is not None:
            grad = self._user_array(
                self._gradient,
                x,
                (3,),
                what="the gradient must return 3 numbers",
                shaped="the gradient must return 3 numbers (∂φ/∂x, ∂φ/∂y, ∂φ/∂z)",
                finite=("the gradient must be finite", "but is"),
            )
        else:
            step = 1e-6 * max(1.0, float(np.linalg.norm(x)))
            grad = np.empty(3)
            for i in range(3):
                e = np.zeros(3)
                e[i] = step
                grad[i] = (self.value(x + e) - self.value(x - e)) / (2.0 * step)
        if not self._regularity_checked:
            self._check_regular(np.asarray(x, dtype=float), grad)
        return grad

    def _check_regular(self, x: np.ndarray, grad: np.ndarray) -> None:
        """Newton along ∇φ from x onto φ = 0; raise DegenerateSurface if ∇φ vanishes there."""
        self._regularity_checked = True  # before the evaluations below, which call gradient()
        start = float(np.linalg.norm(grad))
        phi = self.value(x)
        if start == 0.0:
            if phi == 0.0:
                raise self._degenerate(x, 0.0, 0.0)
            self._regularity_checked = False  # a critical point off the surface: check later
            return
        point, g, norm = x.copy(), grad, start
        try:
            for _ in range(200):
                step = (phi / (norm * norm)) * g
                point = point - step
                phi, g = self.value(point), self.gradient(point)
                norm = float(np.linalg.norm(g))
                moved = float(np.linalg.norm(step))
                if norm == 0.0 or moved <= 1e-15 * (1.0 + float(np.linalg.norm(point))):
                    break
            start_phi = abs(self.value(x))
        except InvalidSurface:  # Newton left φ's domain: nothing can be said from here
            return
        if norm <= 1e-6 * start and abs(phi) <= 1e-9 * max(1.0, start_phi):
            raise self._degenerate(point, norm, start)

    def _degenerate(self, point: np.ndarray, norm: float, start: float) -> DegenerateSurface:
        return DegenerateSurface(
            f"the gradient of ImplicitSurface '{self.name}' vanishes on its surface φ = 0: "
            f"‖∇φ‖ = {norm:.3g} at x = {np.round(point, 6).tolist()} on it (against {start:.3g} "
            "where it was first evaluated), so J_Φ = ∇φᵀ J_x would lose rank at every step. "
            "Write φ so that ∇φ ≠ 0 where φ = 0 (g(x), not g(x)**2 or |g(x)|**3)"
        )

    def hessian(self, x: np.ndarray) -> np.ndarray:
        if self._hessian is not None:
            return self._user_array(
                self._hessian,
                x,
                (3, 3),
                what="the Hessian must return a (3, 3) matrix",
                shaped="the Hessian must return a finite (3, 3) matrix",
                finite=("the Hessian must return a finite (3, 3) matrix", "but"),
            )
        scale = max(1.0, float(np.linalg.norm(x)))
        if self._gradient is not None:
            step = 1e-5 * scale
            columns = []
            for i in range(3):
                e = np.zeros(3)
                e[i] = step
                columns.append((self.gradient(x + e) - self.gradient(x - e)) / (2.0 * step))
            H = np.column_stack(columns)
        else:
            step = 1e-4 * scale
            H = np.empty((3, 3))
            f0 = self.value(x)
            for i in range(3):
                ei = np.zeros(3)
                ei[i] = step
                H[i, i] = (self.value(x + ei) - 2.0 * f0 + self.value(x - ei)) / step**2
                for j in range(i + 1, 3):
                    ej = np.zeros(3)
                    ej[j] = step
                    H[i, j] = H[j, i] = (
                        self.value(x + ei + ej)
                        - self.value(x + ei - ej)
                        - self.value(x - ei + ej)
                        + self.value(x - ei - ej)
                    ) / (4.0 * step**2)
        return 0.5 * (H + H.T)

    def describe(self) -> dict[str, Any]:
        description: dict[str, Any] = {"kind": "implicit", "name": self.name}
        if self.expression is not None:
            description["expression"] = self.expression
        if self.bounds is not None:
            description["bounds"] = [self.bounds[0].tolist(), self.bounds[1].tolist()]
        return description


def surface_from_description(description: dict[str, Any]) -> Surface:
    """Rebuild a surface from :meth:`Surface.describe`'s output: the analytic ones, and an
    ``ImplicitSurface`` built from an expression.

    Raises:
        InvalidSurface: for a user ``ImplicitSurface`` of Python functions (code, not data) or
            an unknown kind.
    """
    kind = description.get("kind")
    if kind == "plane":
        return Plane(description["point"], description["normal"])
    if kind == "sphere":
        return Sphere(description["center"], description["radius"])
    if kind == "cylinder":
        return Cylinder(description["point"], description["axis"], description["radius"])
    if kind == "implicit":
        if description.get("expression") is not None:
            return ImplicitSurface.from_expression(
                description["expression"],
                name=description.get("name"),
                bounds=description.get("bounds"),
            )
        raise InvalidSurface(
            f"the implicit surface '{description.get('name')}' is Python code and cannot be "
            "rebuilt from saved metadata: pass the constraint explicitly (or build it with "
            "ImplicitSurface.from_expression, which is saved as text)"
        )
    raise InvalidSurface(f"unknown surface kind {kind!r}; known: plane, sphere, cylinder, implicit")
