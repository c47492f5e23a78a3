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

Every formula is implemented once, in the compiled kernels of :mod:`hybridctl.kernels`
(:func:`~hybridctl.kernels.fnn_firing`, :func:`~hybridctl.kernels.fnn_output`,
:func:`~hybridctl.kernels.fnn_adaptation_rates`, their composition
:func:`~hybridctl.kernels.fnn_output_and_rates` and :func:`~hybridctl.kernels.fnn_euler_update`),
which the controller's compiled law calls directly. This module holds the network's state and
structure, validates inputs and raises typed errors, and calls those kernels; the tests compare
them with an independent numpy reference (``tests/reference_numpy.py``).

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
from numpy.typing import ArrayLike, NDArray

from hybridctl.exceptions import InvalidParameterError
from hybridctl.kernels import (
    fnn_adaptation_rates,
    fnn_euler_update,
    fnn_firing,
    fnn_output,
    fnn_output_and_rates,
)

__all__ = ["FNNState", "FNNStructure", "FuzzyNeuralNetwork"]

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
            non-finite value, has no rule, or if some width is not > 0.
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
        """Check the state's invariants (shapes, finiteness, ``b > 0``).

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


class FuzzyNeuralNetwork:
    """Fuzzy neural network of eqs. (13)-(15) operating on an explicit :class:`FNNState`.

    The network keeps a reference to ``state`` (no copy): :meth:`apply_rates` updates
    that object, and changes made to it are seen by the network. Use
    :meth:`FNNState.copy` for snapshots.

    Args:
        state: The adaptive state; the structure is inferred from its shapes.

    Raises:
        InvalidParameterError: If ``state`` is not a valid :class:`FNNState`.
    """

    def __init__(self, state: FNNState) -> None:
        if not isinstance(state, FNNState):
            raise InvalidParameterError(f"state must be an FNNState; got {type(state).__name__}")
        state.validate()
        self._state = state
        self._structure = state.structure
        self._x_shape = (self._structure.n_inputs,)
        self._sigma_shape = (self._structure.n_outputs,)

    @property
    def state(self) -> FNNState:
        """FNNState: The (live, mutable) adaptive state."""
        return self._state

    @property
    def structure(self) -> FNNStructure:
        """FNNStructure: The fixed structure of the network."""
        return self._structure

    @property
    def n_inputs(self) -> int:
        """int: Number of inputs."""
        return self._structure.n_inputs

    @property
    def n_rules(self) -> int:
        """int: Number of rules."""
        return self._structure.n_rules

    @property
    def n_outputs(self) -> int:
        """int: Number of outputs."""
        return self._structure.n_outputs

    # ------------------------------------------------------------------ validation
    def _input(self, x: ArrayLike) -> _FloatArray:
        """Return ``x`` as a finite C-contiguous float64 array of shape ``(n_inputs,)``."""
        try:
            xa = np.array(x, dtype=np.float64, order="C")
        except (TypeError, ValueError):
            raise InvalidParameterError(
                f"x must be a real array of shape (n_inputs,) = {self._x_shape}; got {x!r}"
            ) from None
        if xa.shape != self._x_shape:
            raise InvalidParameterError(
                f"x must have shape (n_inputs,) = {self._x_shape}; got {xa.shape}"
            )
        _check_finite("x", xa)
        return xa

    def _sigma(self, sigma: ArrayLike) -> _FloatArray:
        """Return ``sigma`` as a finite C-contiguous float64 array of shape ``(n_outputs,)``."""
        try:
            sig = np.array(sigma, dtype=np.float64, order="C")
        except (TypeError, ValueError):
            raise InvalidParameterError(
                f"sigma must be a real array of shape (n_outputs,) = {self._sigma_shape}; "
                f"got {sigma!r}"
            ) from None
        if sig.shape != self._sigma_shape:
            raise InvalidParameterError(
                f"sigma must have shape (n_outputs,) = {self._sigma_shape}; got {sig.shape}"
            )
        _check_finite("sigma", sig)
        return sig

    @staticmethod
    def _gains(gamma_w: float, gamma_c: float, gamma_b: float) -> tuple[float, float, float]:
        """Return the adaptation gains as finite floats >= 0."""
        return (
            _finite_float("gamma_w", gamma_w, low=0.0, strict=False),
            _finite_float("gamma_c", gamma_c, low=0.0, strict=False),
            _finite_float("gamma_b", gamma_b, low=0.0, strict=False),
        )

    def _rule_layer(self, xa: _FloatArray) -> tuple[_FloatArray, _FloatArray]:
        """``(h, r)`` of :func:`~hybridctl.kernels.fnn_firing` at a validated input ``xa``.

        Raises:
            InvalidParameterError: If the squared distance of ``xa`` to every centre overflows.
        """
        state = self._state
        h, r = fnn_firing(xa, state.c, state.b)
        if not np.isfinite(h).all():  # every z_k = -inf: exp(z - max z) is NaN
            raise InvalidParameterError(
                f"x = {xa} is so far from every centre that the squared distance "
                "overflows; x must be within about 1e150 of the centres"
            )
        return h, r

    @staticmethod
    def _check_rates(
        rates: tuple[_FloatArray, _FloatArray, _FloatArray], xa: _FloatArray, sig: _FloatArray
    ) -> None:
        """Raise :class:`InvalidParameterError` if an adaptation rate overflowed."""
        for name, rate in zip(("W_dot", "c_dot", "b_dot"), rates, strict=True):
            if not np.isfinite(rate).all():
                raise InvalidParameterError(
                    f"the adaptation rate {name} overflows at x = {xa}, sigma = {sig}: "
                    "W @ sigma or (x - c) / b exceeds the float range"
                )

    # ------------------------------------------------------------------ evaluation
    def firing(self, x: ArrayLike) -> _FloatArray:
        r"""Normalised rule firing strengths of eq. (14).

        .. math::

            h_j = \frac{\prod_i \mu_{ij}}{\sum_k \prod_i \mu_{ik}}
                = \operatorname{softmax}(z)_j, \qquad
            z_j = -\sum_i \frac{(x_i - c_{ij})^2}{b_{ij}}

        Computed by :func:`~hybridctl.kernels.fnn_firing`.

        Args:
            x: Input, shape ``(n_inputs,)``, input units.

        Returns:
            np.ndarray: ``h``, shape ``(n_rules,)``, entries in ``[0, 1]`` summing to 1.

        Raises:
            InvalidParameterError: If ``x`` has the wrong shape, is not finite, or is so far
                from every centre that the squared distance overflows.
        """
        return self._rule_layer(self._input(x))[0]

    def output(self, x: ArrayLike) -> _FloatArray:
        r"""Network output of eq. (15), :math:`y = W^\top h(x)`.

        Computed by :func:`~hybridctl.kernels.fnn_firing` and
        :func:`~hybridctl.kernels.fnn_output`.

        Args:
            x: Input, shape ``(n_inputs,)``, input units.

        Returns:
            np.ndarray: ``y``, shape ``(n_outputs,)``, output units.

        Raises:
            InvalidParameterError: If ``x`` has the wrong shape, is not finite, or is so far
                from every centre that the squared distance overflows.
        """
        h, _ = self._rule_layer(self._input(x))
        return fnn_output(self._state.W, h)

    # ------------------------------------------------------------------ adaptation
    def adaptation_rates(
        self,
        x: ArrayLike,
        sigma: ArrayLike,
        gamma_w: float,
        gamma_c: float,
        gamma_b: float,
    ) -> tuple[_FloatArray, _FloatArray, _FloatArray]:
        r"""Adaptive laws for ``W``, ``c`` and ``b`` derived from a Lyapunov function.

        The laws are

        .. math::

            \dot{\hat W} = -\Gamma_w \hat h \sigma^\top, \qquad
            \dot{\hat c} = -\Gamma_c \left(\frac{\partial \hat h}{\partial c}\right)^{\!\top}
                \hat W \sigma, \qquad
            \dot{\hat b} = -\Gamma_b \left(\frac{\partial \hat h}{\partial b}\right)^{\!\top}
                \hat W \sigma

        with :math:`\Gamma = \gamma I` (the paper uses :math:`\gamma_w = 5000`,
        :math:`\gamma_c = \gamma_b = 50`).

        Derivation: take
        :math:`V = \tfrac12 \sigma^\top M_L \sigma
        + \tfrac12 \operatorname{tr}(\tilde W^\top \Gamma_w^{-1} \tilde W)
        + \tfrac12 \tilde c^\top \Gamma_c^{-1} \tilde c
        + \tfrac12 \tilde b^\top \Gamma_b^{-1} \tilde b` with
        :math:`\tilde W = W^* - \hat W`, :math:`\tilde c = \hat c - c^*`,
        :math:`\tilde b = \hat b - b^*`, and the torque
        :math:`\tau = \hat W^\top \hat h - k_d \sigma - \dots`, so that the closed loop
        contains :math:`M_L \dot\sigma = \hat W^\top \hat h - W^{*\top} h^* - k_d\sigma
        + \dots`. A first-order expansion
        :math:`\hat h - h^* \approx h_c \tilde c + h_b \tilde b` gives the cross term

        .. math::

            \sigma^\top(\hat W^\top \hat h - W^{*\top} h^*) \approx
            -\sigma^\top \tilde W^\top \hat h
            + \sigma^\top \hat W^\top (h_c \tilde c + h_b \tilde b),

        while, with the laws above (:math:`\dot{\tilde W} = -\dot{\hat W}`),
        :math:`\operatorname{tr}(\tilde W^\top \Gamma_w^{-1} \dot{\tilde W})
        = \sigma^\top \tilde W^\top \hat h` and
        :math:`\tilde c^\top \Gamma_c^{-1} \dot{\hat c}
        = -\sigma^\top \hat W^\top h_c \tilde c` (likewise for ``b``), so the cross term
        cancels and :math:`\dot V = -k_d \sigma^\top \sigma + \dots \leq 0`.

        With :math:`z_k = -\sum_i (x_i - c_{ik})^2 / b_{ik}` and
        :math:`h = \operatorname{softmax}(z)`,
        :math:`\partial h_j / \partial z_k = h_j(\delta_{jk} - h_k)`,
        :math:`\partial z_k / \partial c_{ik} = 2(x_i - c_{ik}) / b_{ik}` and
        :math:`\partial z_k / \partial b_{ik} = (x_i - c_{ik})^2 / b_{ik}^2`, and
        :math:`z_k` depends only on column :math:`k` of ``c`` and ``b``. The contraction is
        therefore computed in closed form, without building the Jacobian tensors: with
        :math:`u = \hat W \sigma`,
        :math:`\sum_j u_j \partial h_j / \partial z_k = h_k (u_k - h^\top u)`, so

        .. math::

            \dot c_{ik} = -\gamma_c\, h_k (u_k - h^\top u)\, \frac{2 (x_i - c_{ik})}{b_{ik}},
            \qquad
            \dot b_{ik} = -\gamma_b\, h_k (u_k - h^\top u)\,
                \frac{(x_i - c_{ik})^2}{b_{ik}^2}.

        Computed by :func:`~hybridctl.kernels.fnn_firing` and
        :func:`~hybridctl.kernels.fnn_adaptation_rates`. The state is not modified; see
        :meth:`apply_rates`.

        Args:
            x: Network input, shape ``(n_inputs,)``, input units.
            sigma: Joint-space sliding variable :math:`\sigma`, shape ``(n_outputs,)``.
            gamma_w: Adaptation gain :math:`\gamma_w \geq 0` for ``W``.
            gamma_c: Adaptation gain :math:`\gamma_c \geq 0` for ``c`` (0 freezes ``c``).
            gamma_b: Adaptation gain :math:`\gamma_b \geq 0` for ``b`` (0 freezes ``b``).

        Returns:
            tuple[np.ndarray, np.ndarray, np.ndarray]: ``(W_dot, c_dot, b_dot)`` of shapes
            ``(n_rules, n_outputs)``, ``(n_inputs, n_rules)`` and ``(n_inputs, n_rules)``,
            in state units per unit time.

        Raises:
            InvalidParameterError: If a shape is wrong, ``x`` or ``sigma`` is not finite,
                a gain is negative or not finite, or a rate overflows.
        """
        gains = self._gains(gamma_w, gamma_c, gamma_b)
        xa = self._input(x)
        sig = self._sigma(sigma)
        h, r = self._rule_layer(xa)
        rates = fnn_adaptation_rates(h, r, sig, self._state.W, *gains)
        self._check_rates(rates, xa, sig)
        return rates

    def output_and_rates(
        self,
        x: ArrayLike,
        sigma: ArrayLike,
        gamma_w: float,
        gamma_c: float,
        gamma_b: float,
    ) -> tuple[_FloatArray, tuple[_FloatArray, _FloatArray, _FloatArray]]:
        """:meth:`output` and :meth:`adaptation_rates` at once.

        Computed by :func:`~hybridctl.kernels.fnn_output_and_rates`, the kernel the
        controller's compiled law calls.

        Args:
            x: Network input, shape ``(n_inputs,)``, input units.
            sigma: Joint-space sliding variable, shape ``(n_outputs,)``.
            gamma_w: Adaptation gain >= 0 for ``W``.
            gamma_c: Adaptation gain >= 0 for ``c``.
            gamma_b: Adaptation gain >= 0 for ``b``.

        Returns:
            tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]: ``y`` of shape
            ``(n_outputs,)`` and the rates ``(W_dot, c_dot, b_dot)`` of
            :meth:`adaptation_rates`.

        Raises:
            InvalidParameterError: As :meth:`output` and :meth:`adaptation_rates`.
        """
        gains = self._gains(gamma_w, gamma_c, gamma_b)
        xa = self._input(x)
        sig = self._sigma(sigma)
        state = self._state
        y, W_dot, c_dot, b_dot = fnn_output_and_rates(xa, sig, state.W, state.c, state.b, *gains)
        if not np.isfinite(y).all():
            self._rule_layer(xa)  # raises: h is NaN only when every squared distance overflows
        self._check_rates((W_dot, c_dot, b_dot), xa, sig)
        return y, (W_dot, c_dot, b_dot)

    def apply_rates(
        self,
        rates: tuple[ArrayLike, ArrayLike, ArrayLike],
        dt: float,
        min_width: float = 1e-6,
    ) -> None:
        r"""Advance the state by one explicit Euler step of the adaptive laws.

        .. math::

            W \leftarrow W + \Delta t\, \dot W, \quad
            c \leftarrow c + \Delta t\, \dot c, \quad
            b \leftarrow \max(b + \Delta t\, \dot b,\ b_{min})

        The element-wise clipping at ``min_width`` is the projection of the adaptive law
        onto the set :math:`b \geq b_{min}`; it keeps every width strictly positive, as
        eq. (13) requires. Computed by :func:`~hybridctl.kernels.fnn_euler_update` on copies
        of the arrays; the state's attributes are then rebound to them, so on error the state
        is left unchanged.

        Args:
            rates: ``(W_dot, c_dot, b_dot)`` as returned by :meth:`adaptation_rates`.
            dt: Time step :math:`\Delta t > 0`, same time unit as the rates.
            min_width: Lower bound :math:`b_{min} > 0` of the widths, squared input units.

        Raises:
            InvalidParameterError: If ``dt`` or ``min_width`` is not finite and > 0, if
                ``rates`` do not have the state's shapes, or if the update is not finite.
        """
        step = _finite_float("dt", dt, low=0.0, strict=True)
        b_min = _finite_float("min_width", min_width, low=0.0, strict=True)
        try:
            n_rates = len(rates)
        except TypeError:
            n_rates = -1
        if n_rates != 3:
            raise InvalidParameterError(
                f"rates must be a tuple (W_dot, c_dot, b_dot) of 3 arrays; got {rates!r}"
            )
        state = self._state
        arrays = []
        for name, rate, current in zip(
            ("W_dot", "c_dot", "b_dot"), rates, (state.W, state.c, state.b), strict=True
        ):
            try:
                rate_arr = np.array(rate, dtype=np.float64, order="C")
            except (TypeError, ValueError):
                raise InvalidParameterError(
                    f"rates {name} must be a real array of shape {current.shape}; got {rate!r}"
                ) from None
            if rate_arr.shape != current.shape:
                raise InvalidParameterError(
                    f"rates {name} must have shape {current.shape}; got {rate_arr.shape}"
                )
            arrays.append(rate_arr)
        W, c, b = state.W.copy(), state.c.copy(), state.b.copy()
        if not fnn_euler_update(W, c, b, arrays[0], arrays[1], arrays[2], step, b_min):
            for name, updated in (("W_dot", W), ("c_dot", c), ("b_dot", b)):
                _check_finite(f"the Euler update from {name}", updated)
        state.W, state.c, state.b = W, c, b
