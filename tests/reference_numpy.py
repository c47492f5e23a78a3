r"""The independent numpy reference of the FNN kernels: tests only, never imported by the library.

The library implements each formula once, in the compiled kernels of ``hybridctl/fnn.py``
(``fnn_firing``, ``fnn_output``, ``fnn_adaptation_rates``, ``fnn_output_and_rates``,
``fnn_euler_update``), which both ``tests/fnn_network.py``'s ``FuzzyNeuralNetwork`` and the
controller's compiled law call. This module writes the same mathematics out again in plain, readable
numpy, by a different route where one exists, so that ``tests/test_fnn.py`` can compare the two:

* :func:`firing_direct`: eqs. (13)-(14) literally, a product of Gaussians over their sum (exact
  while the products are representable, 0/0 far from every centre);
* :func:`firing`: the same rule layer as a log-domain softmax (valid everywhere);
* :func:`output`: eq. (15), :math:`y = W^\top h`;
* :func:`firing_jacobians`: the full tensors :math:`\partial h/\partial c` and
  :math:`\partial h/\partial b` (the kernels never build them);
* :func:`adaptation_rates`: the adaptive laws as printed, :math:`\dot W = -\gamma_w h \sigma^\top`,
  :math:`\dot c = -\gamma_c (\partial h/\partial c)^\top W \sigma`,
  :math:`\dot b = -\gamma_b (\partial h/\partial b)^\top W \sigma`, contracted with the full
  Jacobians (the kernels use a closed form of the contraction);
* :func:`euler_update`: one explicit Euler step with the width projection :math:`b \geq b_{min}`.

Shapes: ``x`` (n_inputs,), ``sigma`` (n_outputs,), ``W`` (n_rules, n_outputs), ``c`` and ``b``
(n_inputs, n_rules), ``h`` (n_rules,).
"""

from __future__ import annotations

import numpy as np


def firing_direct(x: np.ndarray, c: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Eqs. (13)-(14) written out literally: the product of exponentials over their sum."""
    mu = np.exp(-((x[:, None] - c) ** 2) / b)  # (13), (n_inputs, n_rules)
    p = np.prod(mu, axis=0)
    return p / np.sum(p)  # (14)


def log_rule_products(x: np.ndarray, c: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``z_k = log prod_i mu_ik = -sum_i (x_i - c_ik)^2 / b_ik``, shape (n_rules,)."""
    return -np.sum((x[:, None] - c) ** 2 / b, axis=0)


def firing(x: np.ndarray, c: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Eq. (14) as ``softmax(z)``, shifted by ``max z`` so that it holds far from every centre."""
    z = log_rule_products(x, c, b)
    e = np.exp(z - np.max(z))
    return e / np.sum(e)


def output(x: np.ndarray, W: np.ndarray, c: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Eq. (15): ``y = W^T h(x)``, shape (n_outputs,)."""
    return W.T @ firing(x, c, b)


def firing_jacobians(
    x: np.ndarray, c: np.ndarray, b: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""``(h, dh_dc, dh_db)``, with ``dh_dc[j, i, k]`` = :math:`\partial h_j/\partial c_{ik}`.

    .. math::

        \frac{\partial h_j}{\partial z_k} = h_j(\delta_{jk} - h_k), \quad
        \frac{\partial z_k}{\partial c_{ik}} = \frac{2(x_i - c_{ik})}{b_{ik}}, \quad
        \frac{\partial z_k}{\partial b_{ik}} = \frac{(x_i - c_{ik})^2}{b_{ik}^2},

    and :math:`z_k` depends only on column :math:`k` of ``c`` and ``b``. Both tensors have shape
    (n_rules, n_inputs, n_rules).
    """
    h = firing(x, c, b)
    dh_dz = np.diag(h) - np.outer(h, h)  # [j, k]
    dz_dc = 2.0 * (x[:, None] - c) / b  # [i, k]
    dz_db = (x[:, None] - c) ** 2 / b**2  # [i, k]
    dh_dc = np.einsum("jk,ik->jik", dh_dz, dz_dc)
    dh_db = np.einsum("jk,ik->jik", dh_dz, dz_db)
    return h, dh_dc, dh_db


def adaptation_rates(
    x: np.ndarray,
    sigma: np.ndarray,
    W: np.ndarray,
    c: np.ndarray,
    b: np.ndarray,
    gamma_w: float,
    gamma_c: float,
    gamma_b: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The adaptive laws ``(W_dot, c_dot, b_dot)``, contracted with the full Jacobians."""
    h, dh_dc, dh_db = firing_jacobians(x, c, b)
    u = W @ sigma  # (n_rules,)
    W_dot = -gamma_w * np.outer(h, sigma)
    c_dot = -gamma_c * np.einsum("jik,j->ik", dh_dc, u)
    b_dot = -gamma_b * np.einsum("jik,j->ik", dh_db, u)
    return W_dot, c_dot, b_dot


def euler_update(
    W: np.ndarray,
    c: np.ndarray,
    b: np.ndarray,
    rates: tuple[np.ndarray, np.ndarray, np.ndarray],
    dt: float,
    min_width: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """New ``(W, c, b)`` after one Euler step, the widths projected onto ``b >= min_width``."""
    W_dot, c_dot, b_dot = rates
    return W + dt * W_dot, c + dt * c_dot, np.maximum(b + dt * b_dot, min_width)
