"""Gains of the hybrid force/position laws, as frozen value objects with validation."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from hybridctl.exceptions import InvalidParameterError

__all__ = ["ComputedTorqueGains", "FNNSMCGains", "as_vector"]


def as_vector(value: Any, n: int, name: str, unit: str) -> np.ndarray:
    """A gain as a vector of n finite entries ≥ 0 (a scalar or the diagonal of a matrix)."""
    array = np.asarray(value, dtype=float)
    if array.ndim == 2:
        if array.shape != (n, n) or np.abs(array - np.diag(np.diag(array))).max() > 0:
            raise InvalidParameterError(
                f"{name} must be a scalar, a vector of {n} or a diagonal {n}×{n} matrix [{unit}]; "
                f"got shape {array.shape}"
            )
        array = np.diag(array)
    try:
        vector = np.broadcast_to(array, (n,)).astype(float)
    except ValueError:
        raise InvalidParameterError(
            f"{name} must be a scalar or have {n} entries [{unit}]; got {value!r}"
        ) from None
    if not np.isfinite(vector).all() or (vector < 0).any():
        raise InvalidParameterError(f"{name} must be finite and ≥ 0 [{unit}]; got {value!r}")
    return vector


def _check_scalars(gains: Any, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(gains, name)
        if not (np.isfinite(value) and value >= 0):
            raise InvalidParameterError(f"{name} must be finite and ≥ 0; got {value!r}")


@dataclass(frozen=True)
class FNNSMCGains:
    """Gains of the FNN sliding-mode law; the defaults are the paper's (section 4.1).

    Vector gains accept a scalar (same for every joint or coordinate), a vector or a diagonal
    matrix; they are sized when the controller is built (nv joints, k reduced coordinates,
    m constraints).

    Attributes:
        k1: sliding-surface slope per reduced coordinate [1/s] (paper: 10).
        k_d: damping on the joint-space sliding variable σ per joint [N·m·s/rad]
            (paper: diag(200, 80)).
        k_r: switching gain per joint [N·m] (paper: diag(20, 10)).
        A_lambda: force-error feedback per constraint [-] (paper: 10).
        gamma_w: adaptation gain of the weights W [N·m per (rad/s)·s] (paper: 5000).
        gamma_c: adaptation gain of the centres c (paper: 50).
        gamma_b: adaptation gain of the widths b (paper: 50).
        centres: centres of the Gaussian rules, the same for every input [rad/s]
            (paper: −6, −4, …, 6).
        width: width b of eq. (13) [(rad/s)²] (paper: 2).
        switching: ``"sign"`` (as printed) or ``"boundary-layer"`` (sat(σ/φ)).
        boundary_layer: φ of the boundary layer [rad/s].
        fnn_input: ``"sigma"`` (default: the joint-space sliding variable σ = L s, the paper's
            S_L as used in its eq. 23; see the module docstring) or ``"sigma-force"`` (σ and the
            force error of the previous step).
    """

    k1: Any = 10.0
    k_d: Any = (200.0, 80.0)
    k_r: Any = (20.0, 10.0)
    A_lambda: Any = 10.0
    gamma_w: float = 5000.0
    gamma_c: float = 50.0
    gamma_b: float = 50.0
    centres: tuple[float, ...] = (-6.0, -4.0, -2.0, 0.0, 2.0, 4.0, 6.0)
    width: float = 2.0
    switching: str = "sign"
    boundary_layer: float = 0.05
    fnn_input: str = "sigma"

    def __post_init__(self) -> None:
        _check_scalars(self, ("gamma_w", "gamma_c", "gamma_b"))
        if not (np.isfinite(self.width) and self.width > 0):
            raise InvalidParameterError(f"width must be > 0 [(rad/s)²]; got {self.width!r}")
        if not (np.isfinite(self.boundary_layer) and self.boundary_layer > 0):
            raise InvalidParameterError(
                f"boundary_layer must be > 0 [rad/s]; got {self.boundary_layer!r}"
            )
        centres = np.asarray(self.centres, dtype=float)
        if centres.ndim != 1 or centres.size < 1 or not np.isfinite(centres).all():
            raise InvalidParameterError(
                f"centres must be a non-empty finite list; got {self.centres!r}"
            )
        if self.switching not in ("sign", "boundary-layer"):
            raise InvalidParameterError(
                f"switching must be 'sign' or 'boundary-layer'; got {self.switching!r}"
            )
        if self.fnn_input not in ("sigma", "sigma-force"):
            raise InvalidParameterError(
                f"fnn_input must be 'sigma' or 'sigma-force'; got {self.fnn_input!r}"
            )
        for name in ("k1", "k_d", "k_r", "A_lambda"):
            value = np.asarray(getattr(self, name), dtype=float)
            if not np.isfinite(value).all() or (value < 0).any():
                raise InvalidParameterError(f"{name} must be finite and ≥ 0; got {value!r}")

    def as_dict(self) -> dict[str, Any]:
        """JSON-serialisable gains."""
        return {
            f.name: np.asarray(getattr(self, f.name)).tolist()
            for f in fields(self)
            if f.name not in ("switching", "fnn_input")
        } | {"switching": self.switching, "fnn_input": self.fnn_input}


@dataclass(frozen=True)
class ComputedTorqueGains:
    """Gains of the reduced-order computed-torque law with force feedforward and feedback.

    Attributes:
        k_p: position gain per reduced coordinate [1/s²].
        k_v: velocity gain per reduced coordinate [1/s].
        k_f: force-error feedback per constraint [-].
    """

    k_p: Any = 400.0
    k_v: Any = 40.0
    k_f: Any = 10.0

    def __post_init__(self) -> None:
        for name in ("k_p", "k_v", "k_f"):
            value = np.asarray(getattr(self, name), dtype=float)
            if not np.isfinite(value).all() or (value < 0).any():
                raise InvalidParameterError(f"{name} must be finite and ≥ 0; got {value!r}")

    def as_dict(self) -> dict[str, Any]:
        """JSON-serialisable gains."""
        return {f.name: np.asarray(getattr(self, f.name)).tolist() for f in fields(self)}
