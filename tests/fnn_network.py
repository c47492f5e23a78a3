"""The paper's FNN (eqs. 13–15) as an object over an explicit :class:`~hybridctl.fnn.FNNState`,
for the tests: every method runs the library's compiled kernels (:mod:`hybridctl.fnn`), with
the validation and typed errors a caller of those kernels needs."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hybridctl.exceptions import InvalidParameterError
from hybridctl.fnn import (
    FNNState,
    FNNStructure,
    _check_finite,
    _finite_float,
    fnn_adaptation_rates,
    fnn_euler_update,
    fnn_firing,
    fnn_output,
    fnn_output_and_rates,
)

_FloatArray = NDArray[np.float64]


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
        """``(h, r)`` of :func:`~hybridctl.fnn.fnn_firing` at a validated input ``xa``.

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

        Computed by :func:`~hybridctl.fnn.fnn_firing`.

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

        Computed by :func:`~hybridctl.fnn.fnn_firing` and
        :func:`~hybridctl.fnn.fnn_output`.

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

        Computed by :func:`~hybridctl.fnn.fnn_firing` and
        :func:`~hybridctl.fnn.fnn_adaptation_rates`. The state is not modified; see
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

        Computed by :func:`~hybridctl.fnn.fnn_output_and_rates`, the kernel the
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
        eq. (13) requires. Computed by :func:`~hybridctl.fnn.fnn_euler_update` on copies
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
