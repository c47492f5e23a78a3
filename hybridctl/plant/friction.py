r"""Joint friction: viscous plus smoothed Coulomb, per joint.

.. math:: f_i(\dot q_i) = b_i \dot q_i + f_{c,i} \tanh(\dot q_i / v_s)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hybridctl.exceptions import InvalidParameterError

__all__ = ["JointFriction"]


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

    def __call__(self, v: np.ndarray) -> np.ndarray:
        """f(v) (nv,) [N·m]."""
        return self._b * v + self._fc * np.tanh(v * self._inverse_smoothing)

    def describe(self) -> dict[str, Any]:
        return {
            "viscous": self._b.tolist(),
            "coulomb": self._fc.tolist(),
            "smoothing_velocity": self.smoothing_velocity,
        }
