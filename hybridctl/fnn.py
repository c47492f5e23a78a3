r"""Fuzzy neural network (FNN) approximator with Lyapunov-derived adaptive laws.

The network is the three-layer FNN of the paper's eqs. (13)-(15). For an input
:math:`x \in \mathbb{R}^{n_{in}}`, ``n_rules`` Gaussian rules and
:math:`y \in \mathbb{R}^{n_{out}}`:

.. math::

    \mu_{ij} = \exp\!\left(-\frac{(x_i - c_{ij})^2}{b_{ij}}\right)  \qquad (13)

    h_j = \frac{\prod_i \mu_{ij}}{\sum_k \prod_i \mu_{ik}}  \qquad (14)

    y = W^\top h  \qquad (15)

Note that, as in eq. (13), the width :math:`b_{ij}` divides the squared distance
directly (it is *not* squared), so :math:`b` has the units of :math:`x^2`.

The rule layer is evaluated in the log domain,
:math:`z_j = -\sum_i (x_i - c_{ij})^2 / b_{ij} \leq 0` and
:math:`h = \operatorname{softmax}(z)`, which is algebraically identical to eq. (14). The
maximum of :math:`z` is subtracted before exponentiation, so the largest term is exactly 1:
the normalisation never divides by zero, however far the input is from every centre (as long
as the squared distances do not overflow), and stays accurate to rounding.

Every formula is implemented once, in the compiled kernels of this module
(:func:`fnn_firing`, :func:`fnn_output`,
:func:`fnn_adaptation_rates`, their composition
:func:`fnn_output_and_rates` and :func:`fnn_euler_update`),
which the controller's compiled law calls directly. This module holds the network's state and
structure and validates them; the tests drive the kernels through a small network object
(``tests/fnn_network.py``) and compare them with an independent numpy reference
(``tests/reference_numpy.py``).

Shapes used throughout: ``W`` is ``(n_rules, n_outputs)``, ``c`` and ``b`` are
``(n_inputs, n_rules)``, ``h`` is ``(n_rules,)``.

Units: ``x`` and ``c`` share the input's units (e.g. rad, rad/s); ``b`` is in squared
input units; ``h`` is dimensionless; ``W`` and ``y`` share the output's units (e.g. N m).
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from hybridctl.exceptions import InvalidParameterError

__all__ = [
    "FNNState",
    "FNNStructure",
    "fnn_adaptation_rates",
    "fnn_euler_update",
    "fnn_firing",
    "fnn_output",
    "fnn_output_and_rates",
]

_FloatArray = NDArray[np.float64]


def _positive_int(name: str, value: object) -> int:
    """Return ``value`` as an ``int`` >= 1 or raise :class:`InvalidParameterError`."""
    if isinstance(value, bool):
        raise InvalidParameterError(f"{name} must be an integer >= 1; got the bool {value!r}")
    try:
        as_int = operator.index(value)  # type: ignore[arg-type]
    except TypeError:
        raise InvalidParameterError(
            f"{name} must be an integer >= 1; got {value!r} of type {type(value).__name__}"
        ) from None
    if as_int < 1:
        raise InvalidParameterError(f"{name} must be an integer >= 1; got {as_int}")
    return as_int


def _finite_float(name: str, value: object, *, low: float, strict: bool) -> float:
    """Return ``value`` as a finite float ``> low`` (``strict``) or ``>= low``."""
    try:
        as_float = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidParameterError(
            f"{name} must be a real scalar; got {value!r} of type {type(value).__name__}"
        ) from None
    ok = as_float > low if strict else as_float >= low
    if not (ok and math.isfinite(as_float)):
        relation = ">" if strict else ">="
        raise InvalidParameterError(f"{name} must be finite and {relation} {low}; got {as_float}")
    return as_float


def _float_array(name: str, value: object, ndim: int) -> _FloatArray:
    """Copy ``value`` into a C-contiguous float64 array with ``ndim`` dimensions."""
    try:
        arr = np.array(value, dtype=np.float64, order="C")
    except (TypeError, ValueError) as exc:
        raise InvalidParameterError(
            f"{name} must be a real-valued array with {ndim} dimension(s); could not convert: {exc}"
        ) from None
    if arr.ndim != ndim:
        raise InvalidParameterError(
            f"{name} must be a {ndim}-D array; got {arr.ndim}-D with shape {arr.shape}"
        )
    return arr


def _check_finite(name: str, arr: _FloatArray) -> None:
    """Raise :class:`InvalidParameterError` naming the first non-finite entry of ``arr``."""
    bad = ~np.isfinite(arr)
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InvalidParameterError(
            f"{name} must contain only finite values; got {arr[index]} at index {index}"
        )


@dataclass(frozen=True)
class FNNStructure:
    r"""Fixed hyper-structure of a fuzzy neural network.

    Attributes:
        n_inputs: Number of network inputs :math:`n_{in} \geq 1`.
        n_rules: Number of fuzzy rules (Gaussian membership functions per input) :math:`\geq 1`.
        n_outputs: Number of network outputs :math:`n_{out} \geq 1`.

    Raises:
        InvalidParameterError: If any field is not an integer >= 1.
    """

    n_inputs: int
    n_rules: int
    n_outputs: int

    def __post_init__(self) -> None:
        for name in ("n_inputs", "n_rules", "n_outputs"):
            object.__setattr__(self, name, _positive_int(name, getattr(self, name)))


@dataclass(eq=False)
class FNNState:
    """The explicit, mutable adaptive state :math:`(W, c, b)` of a fuzzy neural network.

    The constructor copies its inputs into C-contiguous float64 arrays and validates
    them. Assigning attributes afterwards is not validated; call :meth:`validate` after
    doing so.

    Attributes:
        W: Output weights, shape ``(n_rules, n_outputs)``, output units.
        c: Membership centres, shape ``(n_inputs, n_rules)``, input units.
        b: Membership widths of eq. (13), shape ``(n_inputs, n_rules)``, squared input
            units, strictly positive.

    Raises:
        InvalidParameterError: If an array has the wrong dimension or shape, contains a
            non-finite value, has no rule, if some width is not > 0, or if two rules have the
            same centres and widths (a degenerate rule base).
    """

    W: _FloatArray
    c: _FloatArray
    b: _FloatArray

    def __post_init__(self) -> None:
        self.W = _float_array("FNNState.W", self.W, 2)
        self.c = _float_array("FNNState.c", self.c, 2)
        self.b = _float_array("FNNState.b", self.b, 2)
        self.validate()

    @property
    def structure(self) -> FNNStructure:
        """FNNStructure: The structure implied by the array shapes."""
        return FNNStructure(
            n_inputs=self.c.shape[0], n_rules=self.c.shape[1], n_outputs=self.W.shape[1]
        )

    def validate(self) -> None:
        """Check the state's invariants (shapes, finiteness, ``b > 0``, distinct rules).

        Raises:
            InvalidParameterError: If an invariant is violated; the message names the field.
        """
        for name in ("W", "c", "b"):
            arr = getattr(self, name)
            if not isinstance(arr, np.ndarray) or arr.dtype != np.float64 or arr.ndim != 2:
                raise InvalidParameterError(
                    f"FNNState.{name} must be a 2-D float64 numpy array; got {arr!r}"
                )
        n_inputs, n_rules = self.c.shape
        if n_inputs < 1:
            raise InvalidParameterError(
                f"FNNState.c must have n_inputs >= 1 rows; got shape {self.c.shape}"
            )
        if n_rules < 1:
            raise InvalidParameterError(
                f"FNNState.c must have n_rules >= 1 columns; got shape {self.c.shape}"
            )
        if self.W.shape[0] != n_rules or self.W.shape[1] < 1:
            raise InvalidParameterError(
                f"FNNState.W must have shape (n_rules, n_outputs) = ({n_rules}, n_outputs >= 1)"
                f" to match c of shape {self.c.shape}; got {self.W.shape}"
            )
        if self.b.shape != self.c.shape:
            raise InvalidParameterError(
                f"FNNState.b must have the same shape as c, (n_inputs, n_rules) = "
                f"{self.c.shape}; got {self.b.shape}"
            )
        for name in ("W", "c", "b"):
            _check_finite(f"FNNState.{name}", getattr(self, name))
        if not (self.b > 0.0).all():
            i, k = np.unravel_index(int(np.argmin(self.b)), self.b.shape)
            raise InvalidParameterError(
                f"FNNState.b must be > 0 everywhere; got min {self.b[i, k]} at input {i}, rule {k}"
            )
        rules = np.vstack((self.c, self.b)).T
        _, first, counts = np.unique(rules, axis=0, return_index=True, return_counts=True)
        if (counts > 1).any():
            k = int(first[np.argmax(counts > 1)])
            twin = int(np.flatnonzero((rules == rules[k]).all(axis=1))[1])
            raise InvalidParameterError(
                f"FNNState: rules {k} and {twin} have the same centres and widths on every input "
                f"(c = {self.c[:, k].tolist()}), so the rule base is degenerate: they are one "
                "rule twice; give every rule its own centre"
            )

    def copy(self) -> FNNState:
        """Return an independent deep copy of the state."""
        return FNNState(W=self.W.copy(), c=self.c.copy(), b=self.b.copy())

    @classmethod
    def uniform_grid(
        cls,
        n_inputs: int,
        n_outputs: int,
        centres: ArrayLike,
        width: float,
        W0: float | ArrayLike = 0.0,
    ) -> FNNState:
        """Build a state whose inputs all share the same centres and a constant width.

        ``c[i, :] = centres`` and ``b[i, :] = width`` for every input ``i``; ``W = W0``.
        The paper's network is ``uniform_grid(2, 2, np.arange(-6, 7, 2), 2.0)``.

        Args:
            n_inputs: Number of inputs, >= 1.
            n_outputs: Number of outputs, >= 1.
            centres: 1-D array of length ``n_rules >= 1``, input units.
            width: Width ``b`` of eq. (13), > 0, squared input units.
            W0: Initial weights: a scalar or an array broadcastable to
                ``(n_rules, n_outputs)``, output units.

        Returns:
            FNNState: The new state.

        Raises:
            InvalidParameterError: On invalid sizes, centres, width or ``W0``.
        """
        n_in = _positive_int("n_inputs", n_inputs)
        n_out = _positive_int("n_outputs", n_outputs)
        centre_arr = _float_array("centres", centres, 1)
        n_rules = _positive_int("n_rules (length of centres)", centre_arr.size)
        _check_finite("centres", centre_arr)
        b_value = _finite_float("width", width, low=0.0, strict=True)
        try:
            W = np.broadcast_to(np.asarray(W0, dtype=np.float64), (n_rules, n_out))
        except ValueError:
            raise InvalidParameterError(
                f"W0 must be a scalar or broadcastable to (n_rules, n_outputs) = "
                f"({n_rules}, {n_out}); got shape {np.shape(W0)}"
            ) from None
        return cls(
            W=W.copy(),
            c=np.tile(centre_arr, (n_in, 1)),
            b=np.full((n_in, n_rules), b_value),
        )


@njit(cache=True)
def fnn_firing(x: np.ndarray, c: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """FNN rule layer (eqs. 13–14): firing strengths h (n_rules,) and r = (x − c)/b.

    h = softmax(z) with z_k = −Σ_i (x_i − c_ik)²/b_ik ≤ 0, shifted by max z (so h is finite
    however far x is from the centres, as long as the squared distances do not overflow);
    r (n_inputs, n_rules) is the scaled distance the adaptive laws use.
    """
    n_inputs, n_rules = c.shape
    z = np.empty(n_rules)
    r = np.empty((n_inputs, n_rules))
    for k in range(n_rules):
        acc = 0.0
        for i in range(n_inputs):
            d = x[i] - c[i, k]
            ratio = d / b[i, k]
            r[i, k] = ratio
            acc -= d * ratio
        z[k] = acc
    z_max = z.max()
    h = np.exp(z - z_max)
    h /= h.sum()
    return h, r


@njit(cache=True)
def fnn_output(W: np.ndarray, h: np.ndarray) -> np.ndarray:
    """FNN output (eq. 15): y = Wᵀh (n_outputs,), from the firing strengths h (n_rules,)."""
    n_rules, n_outputs = W.shape
    y = np.zeros(n_outputs)
    for k in range(n_rules):
        for j in range(n_outputs):
            y[j] += W[k, j] * h[k]
    return y


@njit(cache=True)
def fnn_adaptation_rates(
    h: np.ndarray,
    r: np.ndarray,
    sigma: np.ndarray,
    W: np.ndarray,
    gamma_w: float,
    gamma_c: float,
    gamma_b: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The FNN's adaptive laws (Ẇ, ċ, ḃ), from (h, r) of :func:`fnn_firing` and σ (n_outputs,).

    With u = Wσ and g_k = h_k (u_k − hᵀu): Ẇ = −γ_w h σᵀ, ċ_ik = −2 γ_c g_k r_ik,
    ḃ_ik = −γ_b g_k r_ik² (:meth:`hybridctl.fnn.FuzzyNeuralNetwork.adaptation_rates` derives
    them).
    """
    n_inputs, n_rules = r.shape
    n_outputs = W.shape[1]
    u = np.zeros(n_rules)
    for k in range(n_rules):
        for j in range(n_outputs):
            u[k] += W[k, j] * sigma[j]
    hu = 0.0
    for k in range(n_rules):
        hu += h[k] * u[k]
    W_dot = np.empty((n_rules, n_outputs))
    c_dot = np.empty((n_inputs, n_rules))
    b_dot = np.empty((n_inputs, n_rules))
    for k in range(n_rules):
        g = h[k] * (u[k] - hu)
        for j in range(n_outputs):
            W_dot[k, j] = -gamma_w * h[k] * sigma[j]
        for i in range(n_inputs):
            c_dot[i, k] = -2.0 * gamma_c * g * r[i, k]
            b_dot[i, k] = -gamma_b * g * r[i, k] * r[i, k]
    return W_dot, c_dot, b_dot


@njit(cache=True)
def fnn_output_and_rates(
    x: np.ndarray,
    sigma: np.ndarray,
    W: np.ndarray,
    c: np.ndarray,
    b: np.ndarray,
    gamma_w: float,
    gamma_c: float,
    gamma_b: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """FNN output y = Wᵀh(x) and the adaptive-law rates (Ẇ, ċ, ḃ) in one pass.

    The composition of :func:`fnn_firing`, :func:`fnn_output` and :func:`fnn_adaptation_rates`
    (the controller's inner loop; :meth:`hybridctl.fnn.FuzzyNeuralNetwork.output_and_rates` is
    its validated form).
    """
    h, r = fnn_firing(x, c, b)
    y = fnn_output(W, h)
    W_dot, c_dot, b_dot = fnn_adaptation_rates(h, r, sigma, W, gamma_w, gamma_c, gamma_b)
    return y, W_dot, c_dot, b_dot


@njit(cache=True)
def fnn_euler_update(
    W: np.ndarray,
    c: np.ndarray,
    b: np.ndarray,
    W_dot: np.ndarray,
    c_dot: np.ndarray,
    b_dot: np.ndarray,
    dt: float,
    min_width: float,
) -> bool:
    """In place: W += dt Ẇ, c += dt ċ, b = max(b + dt ḃ, min_width). Returns False on non-finite."""
    finite = True
    for k in range(W.shape[0]):
        for j in range(W.shape[1]):
            W[k, j] += dt * W_dot[k, j]
            finite &= np.isfinite(W[k, j])
    for i in range(c.shape[0]):
        for k in range(c.shape[1]):
            c[i, k] += dt * c_dot[i, k]
            b[i, k] = max(b[i, k] + dt * b_dot[i, k], min_width)
            finite &= np.isfinite(c[i, k]) and np.isfinite(b[i, k])
    return finite
