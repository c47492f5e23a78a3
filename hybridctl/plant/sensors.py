r"""Force sensing: what λ the controller's force feedback sees.

- :class:`IdealForceSensor`: the measurement is the current λ, solved *together* with the torque
  that depends on it. This is what the paper's algebraic law λ_r = λ_d − A_λ(λ − λ_d) needs; the
  loop then gives e_λ = δ / (1 + A_λ) (docs/paper-notes.md item 4).
- :class:`SampledForceSensor`: the measurement is the previous step's λ, optionally with a bias,
  white noise, a drift (a random walk of the bias), a resolution and a first-order low-pass
  filter :math:`y_k = y_{k-1} + α (λ_{k-1} + n_k − y_{k-1})`, α = dt / (τ_f + dt).
  With a one-sample delay the force loop is e_k = (1 − α − α A_λ) e_{k−1} + …: unstable for
  A_λ > 1 without filtering (α = 1), which is what the paper's A_λ = 10 does with a real sensor.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit

from constraints.linalg import assign
from hybridctl.exceptions import InvalidParameterError

__all__ = [
    "CompiledSensor",
    "ForceSensor",
    "IdealForceSensor",
    "SampledForceSensor",
    "SensorState",
    "filter_update",
    "sensor_sample",
]


class CompiledSensor(NamedTuple):
    """A force sensor as the compiled step runs it, for one run of n steps."""

    ideal: bool
    """The force feedback sees the λ being solved (the algebraic loop)."""
    alpha: float
    """Filter coefficient α = dt_s / (τ_f + dt_s) at the sensor's sampling period dt_s."""
    period: int
    """Steps between two samples (1: every simulation step)."""
    bias: np.ndarray
    """Added to every sample (m,) [N]."""
    noise: np.ndarray
    """The noise and drift added to the j-th sample (n, m) [N], drawn before the run from the
    seed."""
    resolution: float
    """The reading's step [N]: a sample is rounded to a multiple of it (0: exact)."""
    state: SensorState
    """The samples in flight and the filter's output, updated in place."""


class SensorState(NamedTuple):
    """A sampled sensor's memory: the last latency + 1 samples and the filtered measurement."""

    value: np.ndarray
    """The measurement the controller reads (m,) [N]."""
    buffer: np.ndarray
    """The samples in flight (latency + 1, m) [N], a ring."""
    samples: np.ndarray
    """(samples taken,) int64."""


@njit(cache=True)
def filter_update(value: np.ndarray, alpha: float, sample: np.ndarray) -> None:
    """In place: y ← y + α (sample − y)."""
    for i in range(value.shape[0]):
        value[i] = value[i] + alpha * (sample[i] - value[i])


@njit(cache=True)
def sensor_sample(state: SensorState, alpha: float, sample: np.ndarray, resolution: float) -> None:
    """Take sample j, rounded to a multiple of ``resolution`` [N] (0: exact); the filter sees
    sample j − latency (latency = the ring's length − 1), so that the measurement after sample j
    is the filter of the samples up to j − latency."""
    buffer, count = state.buffer, state.samples
    size = buffer.shape[0]
    j = count[0]
    if resolution > 0.0:
        for i in range(sample.shape[0]):
            buffer[j % size, i] = resolution * np.round(sample[i] / resolution)
    else:
        assign(buffer[j % size], sample)
    count[0] = j + 1
    if j + 1 >= size:
        filter_update(state.value, alpha, buffer[(j + 1 - size) % size])


def _sensor_state(m: int, latency: int) -> SensorState:
    return SensorState(np.zeros(m), np.zeros((latency + 1, m)), np.zeros(1, dtype=np.int64))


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
        return CompiledSensor(True, 1.0, 1, np.zeros(m), np.zeros((1, m)), 0.0, _sensor_state(m, 0))


class SampledForceSensor(ForceSensor):
    r"""A force sensor sampled every ``period`` steps, with latency, bias, drift, noise, a
    resolution and a filter.

    At step k ≥ 1 with (k − 1) mod p = 0 it takes sample j = (k − 1)/p of the force of the
    previous step, :math:`s_j = Q(λ_{k−1} + b + w_j + n_j)`, with n_j white noise of standard
    deviation σ_n, w_j the drift, a random walk :math:`w_j = w_{j−1} + σ_w \sqrt{dt_s}\, ξ_j`
    (w_0 = 0, ξ_j standard normal), and Q the rounding to a multiple of the resolution; the
    measurement is the first-order filter :math:`y ← y + α (s_{j−L} − y)` of the samples L
    (``latency``) samples old, α = dt_s/(τ_f + dt_s) with dt_s = p·dt. With the defaults (p = 1,
    L = 0, no bias) the controller sees the filtered force of the previous step.

    Args:
        noise_std: σ_n, standard deviation of additive white noise [N].
        filter_time_constant: τ_f of the first-order filter [s]; 0 for none.
        seed: seed of the noise generator.
        period: simulation steps between two samples.
        latency: samples between a sample and the filter seeing it.
        bias: added to every sample [N] (scalar or (m,)).
        drift: σ_w of the bias's random walk [N/√s]; 0 for none.
        resolution: the reading's step [N]; 0 for exact.
    """

    kind = "sampled"

    def __init__(
        self,
        noise_std: float = 0.0,
        filter_time_constant: float = 0.0,
        seed: int = 0,
        *,
        period: int = 1,
        latency: int = 0,
        bias: Any = 0.0,
        drift: float = 0.0,
        resolution: float = 0.0,
    ) -> None:
        for name, value, unit in (
            ("noise_std", noise_std, "N"),
            ("drift", drift, "N/√s"),
            ("resolution", resolution, "N"),
        ):
            if not (np.isfinite(value) and value >= 0):
                raise InvalidParameterError(f"{name} must be ≥ 0 [{unit}]; got {value}")
        if not (np.isfinite(filter_time_constant) and filter_time_constant >= 0):
            raise InvalidParameterError(
                f"filter_time_constant must be ≥ 0 [s]; got {filter_time_constant}"
            )
        for name, value in (("period", period), ("latency", latency)):
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
                raise InvalidParameterError(f"{name} must be an integer ≥ 0; got {value!r}")
        if period < 1:
            raise InvalidParameterError(f"period must be ≥ 1 step; got {period}")
        bias_array = np.atleast_1d(np.asarray(bias, dtype=float))
        if not np.isfinite(bias_array).all():
            raise InvalidParameterError(f"bias must be finite [N]; got {bias!r}")
        self.noise_std = float(noise_std)
        self.drift, self.resolution = float(drift), float(resolution)
        self.filter_time_constant = float(filter_time_constant)
        self.seed = int(seed)
        self.period, self.latency, self.bias = int(period), int(latency), bias_array
        self.alpha = 1.0
        self._state = _sensor_state(1, self.latency)
        self._bias = bias_array
        self._rng = np.random.default_rng(seed)
        self._drift_rng = np.random.default_rng([seed, 1])
        self._steps = 0
        self._walk = np.zeros(1)
        self._sample_dt = 0.0

    def reset(self, m: int, dt: float) -> None:
        self._state = _sensor_state(m, self.latency)
        try:
            self._bias = np.broadcast_to(self.bias, (m,)).astype(float)
        except ValueError:
            raise InvalidParameterError(
                f"bias must be a scalar or have {m} entries (one per constraint); "
                f"got {self.bias.tolist()}"
            ) from None
        self._rng = np.random.default_rng(self.seed)
        self._drift_rng = np.random.default_rng([self.seed, 1])
        self._steps = 0
        self._walk = np.zeros(m)
        sample_dt = self.period * dt
        self._sample_dt = sample_dt
        self.alpha = sample_dt / (self.filter_time_constant + sample_dt)

    def _errors(self, samples: int, m: int, first: bool) -> np.ndarray:
        """n_j + w_j for the next ``samples`` samples (samples, m) [N], ``first`` where they
        start with sample 0 (w_0 = 0); the noise and the drift's steps come from generators of
        their own, so that both paths draw the same values."""
        noise = (
            self._rng.normal(0.0, self.noise_std, (samples, m))
            if self.noise_std > 0
            else np.zeros((samples, m))
        )
        if self.drift > 0:
            size = self.drift * np.sqrt(self._sample_dt)
            steps = self._drift_rng.normal(0.0, size, (samples, m))
            if first:
                steps[0] = 0.0
            walk = self._walk + np.cumsum(steps, axis=0)
            self._walk = walk[-1].copy()
            noise = noise + walk
        return noise

    def measure(self) -> np.ndarray:
        return self._state.value

    def update(self, lam: np.ndarray) -> None:
        self._steps += 1
        if (self._steps - 1) % self.period:
            return
        sample = lam + self._bias + self._errors(1, lam.shape[0], self._steps == 1)[0]
        state = self._state
        value = state.value.copy()
        self._state = SensorState(value, state.buffer, state.samples)
        sensor_sample(self._state, self.alpha, sample, self.resolution)

    def compiled_sensor(self, n: int, m: int) -> CompiledSensor | None:
        if type(self) is not SampledForceSensor:
            return None
        noise = self._errors(n // self.period + 1, m, True)
        return CompiledSensor(
            False, self.alpha, self.period, self._bias, noise, self.resolution, self._state
        )

    def describe(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "noise_std": self.noise_std,
            "filter_time_constant": self.filter_time_constant,
            "seed": self.seed,
            "period_steps": self.period,
            "latency_samples": self.latency,
            "bias": self.bias.tolist(),
            "drift": self.drift,
            "resolution": self.resolution,
        }
