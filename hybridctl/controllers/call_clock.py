"""The time of an adaptive law's last call, which its next call integrates over.

A law keeps it in its memory record as ``last_call`` (1,) [s], NaN before the first call
(:func:`no_call`), so that one number says both when the last call was and whether there was
one.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["called_before", "no_call", "record_call", "since_last_call"]


def no_call() -> np.ndarray:
    """A ``last_call`` before the first call (1,)."""
    return np.full(1, np.nan)


@njit(cache=True, inline="always")
def called_before(last_call: np.ndarray) -> bool:
    """Whether the law was called before."""
    return not math.isnan(last_call[0])


@njit(cache=True, inline="always")
def since_last_call(last_call: np.ndarray, t: float) -> float:
    """h = t − t_last [s] since the last call; 0 before the first one or at the same time."""
    if math.isnan(last_call[0]):
        return 0.0
    return max(t - last_call[0], 0.0)


@njit(cache=True, inline="always")
def record_call(last_call: np.ndarray, t: float) -> None:
    """The law was called at t [s]."""
    last_call[0] = t
