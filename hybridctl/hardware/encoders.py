r"""Joint encoders: the configuration and velocity the controller reads.

At each control instant t_j (period T_c) each joint angle θ_i (q_i, or atan2(sin, cos) of a
continuous joint) is read as

.. math:: θ_{m,i} = Δ \operatorname{round}(θ_i / Δ) + n_{j,i}, \qquad Δ = 2π / N_{counts},

(Δ = 0: exact), n white noise of standard deviation σ [rad] drawn from the seed, and the velocity
is estimated from successive readings by a first-order-filtered backward difference,

.. math:: \hat v ← \hat v + α\left(\frac{θ_{m}(t_j) − θ_{m}(t_{j−1})}{T_c} − \hat v\right),
    \qquad α = T_c / (τ_v + T_c),

(the difference of a continuous joint taken in (−π, π]); the first reading's velocity is the
run's known initial velocity v₀. Exact encoders (no resolution, no noise, no velocity filter)
read q and v as they are. A prismatic joint is read in steps of the same Δ [m].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from constraints.linalg import assign
from hybridctl.exceptions import InvalidParameterError
from hybridctl.hooks import compiled_encoders
from hybridctl.validation import is_integer
from robots.robot import JointLayout

__all__ = ["EncoderState", "Encoders", "fresh_memory", "read_encoders"]


class EncoderState(NamedTuple):
    """The encoders of one run, as compiled code reads and updates them."""

    step: float
    """Δ [rad] (0: exact positions)."""
    alpha: float
    """α of the velocity filter (1: the raw difference)."""
    period: float
    """T_c [s]."""
    exact: bool
    """Whether q and v are read as they are."""
    noise: np.ndarray
    """The noise of reading j (n_readings, nv) [rad]."""
    angles: np.ndarray
    """The last reading's angles (nv,) [rad]."""
    velocity: np.ndarray
    """The velocity estimate (nv,) [rad/s]."""
    readings: np.ndarray
    """(readings taken,) int64."""


def fresh_memory(memory: Any) -> Any:
    """A copy of a tangent basis's branch history (a TangentMemory), for a controller that
    reads the plant's constraint at the encoders' states: its own history from the same start."""
    return type(memory)(*(np.copy(array) for array in memory))


@compiled_encoders(EncoderState)
@njit(cache=True)
def read_encoders(
    state: EncoderState,
    layout: JointLayout,
    q: np.ndarray,
    v: np.ndarray,
    q_measured: np.ndarray,
    v_measured: np.ndarray,
) -> None:
    """Take one reading of the true (q, v) into (q_measured, v_measured), in place (module
    docstring)."""
    if state.exact:
        assign(q_measured, q)
        assign(v_measured, v)
        return
    j = state.readings[0]
    first = j == 0
    for joint in range(layout.kinds.shape[0]):
        i, k = layout.q_start[joint], layout.v_start[joint]
        continuous = layout.kinds[joint] == 1
        angle = np.arctan2(q[i + 1], q[i]) if continuous else q[i]
        if state.step > 0.0:
            angle = state.step * np.round(angle / state.step)
        angle += state.noise[j, k]
        if continuous:
            q_measured[i], q_measured[i + 1] = np.cos(angle), np.sin(angle)
        else:
            q_measured[i] = angle
        if first:
            state.velocity[k] = v[k]
        else:
            change = angle - state.angles[k]
            if continuous:
                change = np.arctan2(np.sin(change), np.cos(change))
            raw = change / state.period
            state.velocity[k] += state.alpha * (raw - state.velocity[k])
        state.angles[k] = angle
        v_measured[k] = state.velocity[k]
    state.readings[0] = j + 1


@dataclass(frozen=True)
class Encoders:
    """Joint encoders (module docstring).

    Attributes:
        resolution: counts per turn N_counts (> 0); None: exact positions.
        noise: standard deviation σ of each reading [rad] (≥ 0).
        velocity_filter: τ_v of the velocity estimate's filter [s] (≥ 0; 0: the raw difference).
        seed: seeds the noise.
    """

    resolution: int | None = None
    noise: float = 0.0
    velocity_filter: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.resolution is not None and (
            not is_integer(self.resolution) or self.resolution <= 0
        ):
            raise InvalidParameterError(
                f"encoder resolution must be a whole number of counts per turn > 0, or None "
                f"(exact); got {self.resolution!r}"
            )
        for name in ("noise", "velocity_filter"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InvalidParameterError(f"encoder {name} must be ≥ 0; got {value!r}")

    @property
    def exact(self) -> bool:
        """Whether q and v are read as they are (no resolution, no noise, no velocity filter;
        a filter alone differentiates the exact angles and filters the difference)."""
        return self.resolution is None and self.noise == 0.0 and self.velocity_filter == 0.0

    def state(self, nv: int, readings: int, period: float) -> EncoderState:
        """A fresh :class:`EncoderState` for a run of ``readings`` control instants of period
        T_c = ``period`` [s] on nv joints."""
        step = 0.0 if self.resolution is None else 2.0 * np.pi / self.resolution
        rng = np.random.default_rng(self.seed)
        noise = (
            rng.normal(0.0, self.noise, (readings, nv))
            if self.noise > 0
            else np.zeros((max(readings, 1), nv))
        )
        return EncoderState(
            step,
            period / (self.velocity_filter + period),
            float(period),
            self.exact,
            noise,
            np.zeros(nv),
            np.zeros(nv),
            np.zeros(1, dtype=np.int64),
        )

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable."""
        return {
            "resolution": self.resolution,
            "step_rad": None if self.resolution is None else 2.0 * np.pi / self.resolution,
            "noise": self.noise,
            "velocity_filter": self.velocity_filter,
            "seed": self.seed,
        }
