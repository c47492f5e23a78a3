"""External disturbance torques d(t)."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["NoDisturbance", "PaperDisturbance", "SinusoidalDisturbance"]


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

    def describe(self) -> dict[str, Any]:
        return {"kind": "none"}
