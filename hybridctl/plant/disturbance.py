"""External disturbance torques d(t)."""

from __future__ import annotations

from typing import Any

import numpy as np

from hybridctl.exceptions import InvalidParameterError

__all__ = ["NoDisturbance", "PaperDisturbance", "SinusoidalDisturbance", "sample_disturbance"]


def sample_disturbance(disturbance: Any, times: np.ndarray, nv: int) -> np.ndarray:
    """d(t) of any disturbance at every time of ``times``: (N, nv) [N·m], by its ``sample``
    method where it has one, else one call per time."""
    sample = getattr(disturbance, "sample", None)
    table = sample(times) if sample is not None else [disturbance(float(t)) for t in times]
    table = np.asarray(table, dtype=float).reshape(len(times), -1)
    if table.shape[1] != nv:
        raise InvalidParameterError(
            f"the disturbance returns {table.shape[1]} torques; the arm has {nv} joints"
        )
    return table


class SinusoidalDisturbance:
    r"""d_i(t) = a_i sin(2π f_i t) [N·m].

    Args:
        amplitudes: a (nv,) [N·m].
        frequencies: f (nv,) [Hz].
    """

    def __init__(self, amplitudes: Any, frequencies: Any) -> None:
        self.amplitudes = np.asarray(amplitudes, dtype=float)
        self.frequencies = np.asarray(frequencies, dtype=float)
        self._omega = 2.0 * np.pi * self.frequencies

    def __call__(self, t: float) -> np.ndarray:
        return self.amplitudes * np.sin(self._omega * t)

    def sample(self, times: np.ndarray) -> np.ndarray:
        """d at every time of ``times`` (N,) [s]: (N, nv) [N·m]."""
        return self.amplitudes * np.sin(np.asarray(times)[:, None] * self._omega)

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "sinusoidal",
            "amplitudes": self.amplitudes.tolist(),
            "frequencies_hz": self.frequencies.tolist(),
        }


class PaperDisturbance(SinusoidalDisturbance):
    """The paper's d = [3 sin(4πt), 2 sin(5πt)] N·m (section 4.1)."""

    def __init__(self) -> None:
        super().__init__([3.0, 2.0], [2.0, 2.5])

    def describe(self) -> dict[str, Any]:
        return {"kind": "paper", "expression": "[3 sin(4πt), 2 sin(5πt)] N·m"}


class NoDisturbance:
    """d(t) = 0."""

    def __init__(self, nv: int) -> None:
        self._zero = np.zeros(nv)

    def __call__(self, t: float) -> np.ndarray:
        return self._zero

    def sample(self, times: np.ndarray) -> np.ndarray:
        """Zeros (N, nv)."""
        return np.zeros((len(times), self._zero.shape[0]))

    def describe(self) -> dict[str, Any]:
        return {"kind": "none"}
