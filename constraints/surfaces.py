r"""Surfaces φ(x) = 0 of a point x in the world frame, with gradient and Hessian.

Every analytic surface is written so that \|∇φ\| = 1 on the surface: φ is then a length [m] near
the surface and its Lagrange multiplier a force [N] along the surface normal.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

import numpy as np

from constraints.exceptions import InvalidSurface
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


def _vector3(value: Any, what: str) -> np.ndarray:
    array = np.asarray(value, dtype=float).reshape(-1)
    if array.shape != (3,) or not np.isfinite(array).all():
        raise InvalidSurface(f"{what} must be 3 finite numbers; got {value!r}")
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
    number = float(value)
    if not np.isfinite(number) or number <= 0.0:
        raise InvalidSurface(f"{what} must be a finite positive number [m]; got {value!r}")
    return number


class Surface(ABC):
    """An implicit surface φ(x) = 0 in the world frame; x in [m]."""

    flat: bool = False
    """True when ∇²φ ≡ 0 (a plane): the curvature term of Φ̈ vanishes."""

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
        fn: φ, a function of x (3,) [m] returning a float.
        gradient: ∇φ, optional; central differences of ``fn`` otherwise (step 1e-6·max(1, ‖x‖)).
        hessian: ∇²φ, optional; central differences of the gradient otherwise (step 1e-5 when
            the gradient is analytic, 1e-4 on function values: both keep truncation and
            round-off errors near 1e-8).
        name: a label for metadata and viewers.
        bounds: ((xmin, ymin, zmin), (xmax, ymax, zmax)) [m], the region in which a viewer samples
            the surface; optional.
    """

    def __init__(
        self,
        fn: Callable[[np.ndarray], float],
        gradient: Callable[[np.ndarray], np.ndarray] | None = None,
        hessian: Callable[[np.ndarray], np.ndarray] | None = None,
        *,
        name: str = "implicit",
        bounds: tuple[Any, Any] | None = None,
    ) -> None:
        if not callable(fn):
            raise InvalidSurface(f"ImplicitSurface needs a callable φ(x); got {fn!r}")
        self._fn = fn
        self._gradient = gradient
        self._hessian = hessian
        self.name = name
        self.bounds = (
            None
            if bounds is None
            else (_vector3(bounds[0], "bounds min"), _vector3(bounds[1], "bounds max"))
        )

    def value(self, x: np.ndarray) -> float:
        result = float(self._fn(x))
        if not np.isfinite(result):
            raise InvalidSurface(f"ImplicitSurface '{self.name}' returned {result} at x = {x}")
        return result

    def gradient(self, x: np.ndarray) -> np.ndarray:
        if self._gradient is not None:
            return np.asarray(self._gradient(x), dtype=float)
        step = 1e-6 * max(1.0, float(np.linalg.norm(x)))
        grad = np.empty(3)
        for i in range(3):
            e = np.zeros(3)
            e[i] = step
            grad[i] = (self.value(x + e) - self.value(x - e)) / (2.0 * step)
        return grad

    def hessian(self, x: np.ndarray) -> np.ndarray:
        if self._hessian is not None:
            return np.asarray(self._hessian(x), dtype=float)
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
        if self.bounds is not None:
            description["bounds"] = [self.bounds[0].tolist(), self.bounds[1].tolist()]
        return description


def surface_from_description(description: dict[str, Any]) -> Surface:
    """Rebuild an analytic surface from :meth:`Surface.describe`'s output.

    Raises:
        InvalidSurface: for a user ``ImplicitSurface`` (its function is Python code, not data) or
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
        raise InvalidSurface(
            f"the implicit surface '{description.get('name')}' is Python code and cannot be "
            "rebuilt from saved metadata: pass the constraint explicitly"
        )
    raise InvalidSurface(f"unknown surface kind {kind!r}; known: plane, sphere, cylinder")
