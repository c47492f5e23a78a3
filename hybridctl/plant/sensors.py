r"""Force sensing: what λ the controller's force feedback sees.

- :class:`IdealForceSensor`: the measurement is the current λ, solved *together* with the torque
  that depends on it. This is what the paper's algebraic law λ_r = λ_d − A_λ(λ − λ_d) needs; the
  loop then gives e_λ = δ / (1 + A_λ) (docs/paper-notes.md item 4).
- :class:`SampledForceSensor`: the measurement is the previous step's λ, optionally with white
  noise and a first-order low-pass filter
  :math:`y_k = y_{k-1} + α (λ_{k-1} + n_k − y_{k-1})`, α = dt / (τ_f + dt).
  With a one-sample delay the force loop is e_k = (1 − α − α A_λ) e_{k−1} + …: unstable for
  A_λ > 1 without filtering (α = 1), which is what the paper's A_λ = 10 does with a real sensor.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit

from hybridctl.exceptions import InvalidParameterError

__all__ = [
    "CompiledSensor",
    "ForceSensor",
    "IdealForceSensor",
    "SampledForceSensor",
    "filter_update",
]


class CompiledSensor(NamedTuple):
    """A force sensor as the compiled step runs it, for one run of n steps."""

    ideal: bool
    """The force feedback sees the λ being solved (the algebraic loop)."""
    alpha: float
    """Filter coefficient α = dt / (τ_f + dt) (1: no filter)."""
    value: np.ndarray
    """The measurement (m,) [N], updated in place."""
    noise: np.ndarray
    """The noise added to the k-th sample (n, m) [N], drawn before the run from the seed."""


@njit(cache=True)
def filter_update(value: np.ndarray, alpha: float, sample: np.ndarray) -> None:
    """In place: y ← y + α (sample − y)."""
    for i in range(value.shape[0]):
        value[i] = value[i] + alpha * (sample[i] - value[i])


class ForceSensor:
    """Base class: :meth:`measure` returns λ_meas (m,) or None for the joint solve."""

    kind = "sensor"

    def reset(self, m: int, dt: float) -> None:
        """Prepare for a run with m constraint forces at step dt [s]."""

    def measure(self) -> np.ndarray | None:
        """The measurement available to the controller at this step."""
        return None

    def update(self, lam: np.ndarray) -> None:
        """Record the constraint force of the step just taken."""

    def compiled_sensor(self, n: int, m: int) -> CompiledSensor | None:
        """The sensor's compiled form for a run of n steps with m forces, after :meth:`reset`;
        None where it has none (the default: a user's own sensor runs in Python)."""
        return None

    def describe(self) -> dict[str, Any]:
        return {"kind": self.kind}


class IdealForceSensor(ForceSensor):
    """λ_meas = λ at the same instant, solved jointly with the torque."""

    kind = "ideal"

    def compiled_sensor(self, n: int, m: int) -> CompiledSensor | None:
        if type(self) is not IdealForceSensor:
            return None
        return CompiledSensor(True, 1.0, np.zeros(m), np.zeros((0, m)))


class SampledForceSensor(ForceSensor):
    """λ_meas = filtered λ of the previous step, plus optional noise.

    Args:
        noise_std: standard deviation of additive white noise [N].
        filter_time_constant: τ_f of the first-order filter [s]; 0 for none.
        seed: seed of the noise generator.
    """

    kind = "sampled"

    def __init__(
        self, noise_std: float = 0.0, filter_time_constant: float = 0.0, seed: int = 0
    ) -> None:
        if not (np.isfinite(noise_std) and noise_std >= 0):
            raise InvalidParameterError(f"noise_std must be ≥ 0 [N]; got {noise_std}")
        if not (np.isfinite(filter_time_constant) and filter_time_constant >= 0):
            raise InvalidParameterError(
                f"filter_time_constant must be ≥ 0 [s]; got {filter_time_constant}"
            )
        self.noise_std = float(noise_std)
        self.filter_time_constant = float(filter_time_constant)
        self.seed = int(seed)
        self.alpha = 1.0
        self._value = np.zeros(1)
        self._rng = np.random.default_rng(seed)

    def reset(self, m: int, dt: float) -> None:
        self._value = np.zeros(m)
        self._rng = np.random.default_rng(self.seed)
        self.alpha = dt / (self.filter_time_constant + dt)

    def measure(self) -> np.ndarray:
        return self._value

    def update(self, lam: np.ndarray) -> None:
        sample = lam
        if self.noise_std > 0:
            sample = lam + self._rng.normal(0.0, self.noise_std, lam.shape)
        value = self._value.copy()
        filter_update(value, self.alpha, sample)
        self._value = value

    def compiled_sensor(self, n: int, m: int) -> CompiledSensor | None:
        if type(self) is not SampledForceSensor:
            return None
        noise = (
            self._rng.normal(0.0, self.noise_std, (n, m))
            if self.noise_std > 0
            else np.zeros((n, m))
        )
        return CompiledSensor(False, self.alpha, self._value.copy(), noise)

    def describe(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "noise_std": self.noise_std,
            "filter_time_constant": self.filter_time_constant,
            "seed": self.seed,
        }
