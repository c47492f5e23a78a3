r"""Joint friction: viscous plus smoothed Coulomb, per joint.

.. math:: f_i(\dot q_i) = b_i \dot q_i + f_{c,i} \tanh(\dot q_i / v_s)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol

import numpy as np
from numba import njit

from hybridctl.exceptions import InvalidParameterError
from hybridctl.hooks import compiled_friction

__all__ = ["Friction", "FrictionParameters", "JointFriction", "joint_friction"]


class Friction(Protocol):
    """A joint friction as a plant takes it: f(q̇) (nv,) [N·m] and its description. It runs
    compiled where it also has ``parameters(nv)``, a record whose kernel is linked by
    :func:`hybridctl.hooks.compiled_friction` (as :class:`JointFriction` has)."""

    def __call__(self, v: np.ndarray) -> np.ndarray: ...

    def describe(self) -> dict[str, Any]: ...


class FrictionParameters(NamedTuple):
    """Per-joint friction coefficients, as the compiled form reads them."""

    viscous: np.ndarray
    """b (nv,) [N·m·s/rad]."""
    coulomb: np.ndarray
    """f_c (nv,) [N·m]."""
    inverse_smoothing: float
    """1/v_s [s/rad]."""


@compiled_friction(FrictionParameters)
@njit(cache=True)
def joint_friction(parameters: FrictionParameters, v: np.ndarray) -> np.ndarray:
    """f(q̇) = b q̇ + f_c tanh(q̇ / v_s) (nv,) [N·m]."""
    viscous, coulomb, inverse = parameters.viscous, parameters.coulomb, parameters.inverse_smoothing
    f = np.empty(v.shape[0])
    for i in range(v.shape[0]):
        f[i] = viscous[i] * v[i] + coulomb[i] * np.tanh(v[i] * inverse)
    return f


@dataclass(frozen=True)
class JointFriction:
    """Viscous and smoothed Coulomb friction.

    Attributes:
        viscous: b (nv,) or scalar [N·m·s/rad].
        coulomb: f_c (nv,) or scalar [N·m].
        smoothing_velocity: v_s, the velocity over which the Coulomb term changes sign [rad/s].
    """

    viscous: Any = 0.0
    coulomb: Any = 0.0
    smoothing_velocity: float = 0.01
    _b: np.ndarray = field(init=False, repr=False, compare=False)
    _fc: np.ndarray = field(init=False, repr=False, compare=False)
    _zero: bool = field(init=False, repr=False, compare=False)
    _inverse_smoothing: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        b = np.atleast_1d(np.asarray(self.viscous, dtype=float))
        fc = np.atleast_1d(np.asarray(self.coulomb, dtype=float))
        for name, value in (("viscous", b), ("coulomb", fc)):
            if not np.isfinite(value).all() or (value < 0).any():
                raise InvalidParameterError(
                    f"friction {name} coefficients must be finite and ≥ 0; got {value}"
                )
        if not (np.isfinite(self.smoothing_velocity) and self.smoothing_velocity > 0):
            raise InvalidParameterError(
                f"smoothing_velocity must be > 0 [rad/s]; got {self.smoothing_velocity}"
            )
        object.__setattr__(self, "_b", b)
        object.__setattr__(self, "_fc", fc)
        object.__setattr__(self, "_zero", not (b.any() or fc.any()))
        object.__setattr__(self, "_inverse_smoothing", 1.0 / self.smoothing_velocity)

    @property
    def is_zero(self) -> bool:
        """True when both coefficients vanish."""
        return self._zero

    def parameters(self, nv: int) -> FrictionParameters:
        """The coefficients for an arm of nv joints (scalars broadcast), for compiled code."""
        try:
            viscous = np.broadcast_to(self._b, (nv,)).astype(float)
            coulomb = np.broadcast_to(self._fc, (nv,)).astype(float)
        except ValueError:
            raise InvalidParameterError(
                f"friction coefficients must be scalars or have {nv} entries (one per joint); "
                f"got viscous {self._b.tolist()}, coulomb {self._fc.tolist()}"
            ) from None
        return FrictionParameters(viscous, coulomb, self._inverse_smoothing)

    def __call__(self, v: np.ndarray) -> np.ndarray:
        """f(v) (nv,) [N·m]."""
        v = np.asarray(v, dtype=float)
        return joint_friction(self.parameters(v.shape[0]), v)

    def describe(self) -> dict[str, Any]:
        return {
            "viscous": self._b.tolist(),
            "coulomb": self._fc.tolist(),
            "smoothing_velocity": self.smoothing_velocity,
        }
