r"""Default gains sized to the arm and the control rate: one documented rule for every law.

**The rule.** The scales come from the controller's own model, sampled along its reference at
:data:`SAMPLE_TIMES` (the start and ten more instants over its first second:
:func:`reference_configurations`), and from the control period T [s]
(:data:`DEFAULT_CONTROL_PERIOD` = 1 ms, a real arm's rate, when it is not given):

- **joint inertia** :math:`\bar M_{ii} = \max_k M_{ii}(q_k)` [kg·m² or kg], per joint;
- **effective mass along each constraint normal**
  :math:`\bar m_j = \max_k 1 / (J_Φ M^{-1} J_Φ^T)_{jj}(q_k)` [kg], and along each world axis of
  the constrained point, :math:`1 / (e_i^T J_x M^{-1} J_x^T e_i)` (∞ where the point cannot move);
  a sample at a rank loss of J (where that mass is unbounded) is left out of the maximum;
- **bandwidths**: a rate :math:`ω_σ = \min(50, 0.05 / T)` [1/s] for the sliding variable (ω_σ T ≤
  0.05, forty times inside the bound ω T < 2 of :class:`~hybridctl.controllers.gains.StepLimit`),
  an error-dynamics bandwidth :math:`ω_e = \min(20, 0.02 / T)` [1/s] for computed torque, and
  a task-space bandwidth :math:`ω_x = \min(60, 0.04 / T)` [1/s] for the task-space laws
  (``hybrid-rc``, ``parallel-cs``, ``impedance``: 40 1/s at 1 kHz, 60 1/s at 2 kHz and above).

From them (:func:`sliding_mode_gains`, :func:`computed_torque_gains`, :func:`force_gain`):

- sliding mode (``fnn-smc``, ``fnn-smc-bl``, ``smc``): :math:`k_{d,i} = ω_σ \bar M_{ii}`
  [N·m·s/rad], then scaled down if needed so that the fastest mode of the samples,
  max_k λ_max(M_k⁻¹ K_d), times T stays ≤ :data:`STEP_FRACTION` · 2 = 0.1 (the coupling between
  joints can make it faster than ω_σ); :math:`k_{r,i} = ρ \bar M_{ii}` with ρ = 2 rad/s²
  [N·m] (a switching torque that accelerates each joint by at most ρ); the FNN's weight
  adaptation γ_w = (ω_σ / 2)² min_k λ_min(M_k) [N·m per (rad/s)·s]: its weights integrate σ
  (ẏ = −γ_w ‖h‖² σ with ‖h‖ ≤ 1, the rules' firing strengths summing to 1), a stiffness of at most
  γ_w / λ_min(M) on the σ mode, held at ω_σ² / 4 so that the mode stays (critically) damped
  by k_d; γ_c, γ_b, the centres and the width keep the paper's numbers;
- computed torque: k_v = 2 ζ ω_e, k_p = ω_e² (ζ = 1, critically damped): 40 1/s and 400 1/s² at
  1 kHz, the former defaults;
- the force loops closed through the law's state (:mod:`hybridctl.controllers.force_loop`):
  K_I T_c a fraction of the discrete bound on g = K_I T_c of the loop on the contact the plant
  simulates, at the run's loop delay n, K_P and filter: on a rigid contact
  :data:`RIGID_FRACTION` = ½ of the rigid bound (:func:`force_loop_integral_gain`, the fastest
  decay at n = 1); on a compliant one :data:`COMPLIANT_FRACTION` = 0.3 of the bound of the
  sampled mass–spring–damper along the normal (:func:`contact_integral_gain`,
  :mod:`hybridctl.controllers.contact_stability`: the realistic world's contact halves the
  bound, and the rigid rule's g sits at a spectral radius of 0.91–0.93 there). The laws size it
  when a run starts (``prepare_run``: the run's T_c,
  :func:`~hybridctl.controllers.stability.state_loop_delay` and the plant's
  ``contact_description()``), before that for T_c = 1 ms, n = 1 and a rigid contact;
- force feedback: :data:`FORCE_MARGIN` = ½ of the discrete bound of the force loop for a
  measurement one sample old (:func:`hybridctl.controllers.stability.force_loop_bound`): a
  proportional gain (A_λ, k_f) of 0.5, an integral gain of 1 per sample (bound 2). This is the
  real sensor's case; with the ideal sensor any A_λ ≥ 0 is stable and a larger one rejects
  more of the disturbance (the paper's 10, the shipped scenarios' 100).

The paper's own numbers are not this rule's: :meth:`~hybridctl.controllers.gains.FNNSMCGains.paper`.

**For other laws.** :func:`task_space_scales` returns the sampled scales (joint inertia,
constraint-normal and point masses, both bandwidths, T) for a law to derive its own gains from:
e.g. an impedance's stiffness K_x = m̄ ω_e² and damping D_x = 2 ζ m̄ ω_e along each axis, a
force loop's gains from :func:`force_gain`.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from typing import Any, NamedTuple

import numpy as np

from hybridctl.controllers.force_loop import ForceLoopGains
from hybridctl.controllers.gains import STEP_BOUND, ComputedTorqueGains, FNNSMCGains
from hybridctl.controllers.stability import force_loop_bound, loop_delay, state_loop_delay

__all__ = [
    "COMPLIANT_FRACTION",
    "DEFAULT_CONTROL_PERIOD",
    "ERROR_BANDWIDTH",
    "FORCE_MARGIN",
    "IDEAL_SENSOR_FORCE_GAIN",
    "RIGID_FRACTION",
    "SAMPLE_TIMES",
    "SIGMA_RATE",
    "STEP_FRACTION",
    "SWITCHING_ACCELERATION",
    "TASK_SPACE_BANDWIDTH",
    "SizedForRun",
    "TaskSpaceScales",
    "algebraic_force_gain",
    "computed_torque_gains",
    "contact_integral_gain",
    "error_bandwidth",
    "force_gain",
    "force_loop_integral_gain",
    "normal_mass",
    "reference_configurations",
    "sigma_rate",
    "size_for_run",
    "size_gains",
    "sliding_mode_gains",
    "task_space_bandwidth",
    "task_space_scales",
]

DEFAULT_CONTROL_PERIOD = 1e-3
"""T [s] assumed when the control period is not given (a real arm's 1 kHz)."""

SAMPLE_TIMES = tuple(0.1 * i for i in range(11))
"""Where the reference is sampled [s]: its start and ten instants over its first second."""

SIGMA_RATE = (50.0, 0.05)
"""(cap [1/s], ω T): the sliding variable's rate ω_σ = min(50, 0.05 / T)."""

ERROR_BANDWIDTH = (20.0, 0.02)
"""(cap [1/s], ω T): the error dynamics' bandwidth ω_e = min(20, 0.02 / T)."""

STEP_FRACTION = 0.05
"""The sized fastest mode keeps ω T ≤ this fraction of the step bound 2 (ω T ≤ 0.1)."""

SWITCHING_ACCELERATION = 2.0
"""ρ [rad/s²]: the switching gain k_r,i = ρ M̄_ii."""

FORCE_MARGIN = 0.5
"""Force-feedback gains are this fraction of their discrete stability bound."""

IDEAL_SENSOR_FORCE_GAIN = 100.0
"""A_λ [-] of the paper's algebraic force feedback where the run's sensor is ideal (the loop
solved jointly, stable for every A_λ ≥ 0: e_λ = δ/(1 + A_λ), 1 % of δ left); through a delayed
measurement it is sized at :data:`FORCE_MARGIN` of its bound instead (0.5)."""

RIGID_FRACTION = 0.5
"""K_I T_c as a fraction of its discrete bound on a rigid contact (the fastest decay at a delay
of one period)."""

COMPLIANT_FRACTION = 0.3
"""K_I T_c as a fraction of its discrete bound on a compliant contact (near the fastest decay
of the sampled mass–spring–damper loop: docs/controllers.md)."""

TASK_SPACE_BANDWIDTH = (60.0, 0.04)
"""(cap [1/s], ω T): the task-space laws' error bandwidth ω_x = min(60, 0.04 / T)."""


class TaskSpaceScales(NamedTuple):
    """The arm's scales along its reference, and the rule's bandwidths (the module docstring)."""

    joint_inertia: np.ndarray
    """M̄_ii, the largest diagonal of M over the samples (nv,) [kg·m² or kg]."""
    normal_mass: np.ndarray
    """m̄_j = max 1/(J_Φ M⁻¹ J_Φᵀ)_jj, the effective mass along each constraint normal (m,)
    [kg] (of the constraint's own units when Φ is not a distance)."""
    point_mass: np.ndarray | None
    """The largest 1/(e_iᵀ J_x M⁻¹ J_xᵀ e_i) along the world axes x, y, z of the constrained
    point (3,) [kg] (∞ along an axis the point cannot move in); None for a constraint without a
    point."""
    sigma_rate: float
    """ω_σ [1/s] (sliding-mode laws)."""
    bandwidth: float
    """ω_e [1/s] (laws that cancel the inertia: computed torque, impedance, task space)."""
    control_period: float
    """T [s] the bandwidths were chosen for."""


def _period(control_period: float | None) -> float:
    period = DEFAULT_CONTROL_PERIOD if control_period is None else float(control_period)
    if not (math.isfinite(period) and period > 0.0):
        from hybridctl.exceptions import InvalidParameterError

        raise InvalidParameterError(f"control_period must be > 0 [s]; got {control_period!r}")
    return period


def sigma_rate(control_period: float | None = None) -> float:
    """ω_σ = min(50, 0.05 / T) [1/s] for a control period T [s] (1 ms when None)."""
    cap, fraction = SIGMA_RATE
    return min(cap, fraction / _period(control_period))


def error_bandwidth(control_period: float | None = None) -> float:
    """ω_e = min(20, 0.02 / T) [1/s] for a control period T [s] (1 ms when None)."""
    cap, fraction = ERROR_BANDWIDTH
    return min(cap, fraction / _period(control_period))


def task_space_bandwidth(control_period: float | None = None) -> float:
    """ω_x = min(60, 0.04 / T) [1/s] for a control period T [s] (1 ms when None): the
    task-space laws' ω (K_P = ω², K_D = 2ζω)."""
    cap, fraction = TASK_SPACE_BANDWIDTH
    return min(cap, fraction / _period(control_period))


def force_loop_integral_gain(
    k_p: float,
    control_period: float | None = None,
    delay: int = 1,
    alpha: float = 1.0,
    fraction: float = 0.5,
) -> float:
    """K_I [1/s] of a force loop closed through the law's state on a rigid contact, by the rule:
    K_I T_c = ``fraction`` · g_max(n, K_P, α) (:data:`RIGID_FRACTION` by default), g_max the
    discrete bound of
    :func:`~hybridctl.controllers.stability.force_loop_bound` (``kind="integral"``).

    Args:
        k_p: the loop's proportional gain K_P [-] (the largest entry).
        control_period: T_c [s] (:data:`DEFAULT_CONTROL_PERIOD` when None).
        delay: the loop delay n ≥ 1 [control periods]
            (:func:`~hybridctl.controllers.stability.state_loop_delay`).
        alpha: the filter coefficient per control period (1: none).
        fraction: the fraction of the bound [-], in (0, 1).

    Raises:
        InvalidParameterError: a fraction outside (0, 1), or a K_P unstable on its own.
    """
    if not (math.isfinite(fraction) and 0.0 < fraction < 1.0):
        from hybridctl.exceptions import InvalidParameterError

        raise InvalidParameterError(
            f"force_loop_fraction must be in (0, 1) (the fraction of the force loop's stability "
            f"bound that K_I·T_c is sized at); got {fraction!r}"
        )
    period = _period(control_period)
    bound = force_loop_bound(max(int(delay), 1), "integral", alpha=alpha, k_p=k_p)
    return fraction * bound / period


NEAR_SINGULAR_MASS = 10.0
"""A sampled configuration whose normal mass exceeds this multiple of the median along the
reference is near a rank loss of J_Φ (the normal force moves the arm there hardly at all, and
no force loop can be held): :func:`normal_mass` leaves it out."""


def normal_mass(constraint: Any, reference: Any, times: Any = SAMPLE_TIMES) -> float:
    """m_n [kg]: the arm's effective mass along the constraint normals, 1 / λ_min(J_Φ M⁻¹ J_Φᵀ)
    of the controller's model (the heaviest direction: the slowest mode of the force loop on a
    compliant contact), the heaviest along the reference's samples at ``times`` [s] (the force
    loop's discrete bound falls as m_n grows), leaving out those near a rank loss
    (:data:`NEAR_SINGULAR_MASS`; the paper's folded start, where m_n is infinite)."""
    robot = constraint.robot
    masses = []
    for q in reference_configurations(constraint, reference, times):
        J = constraint.jacobian(q)
        mobility = np.linalg.eigvalsh(J @ np.linalg.solve(robot.mass_matrix(q), J.T)).min()
        masses.append(1.0 / mobility if mobility > 0.0 else math.inf)
    masses = np.asarray(masses)
    median = float(np.median(masses))
    regular = masses[masses <= NEAR_SINGULAR_MASS * median] if math.isfinite(median) else masses
    return float(regular.max()) if regular.size else median


def contact_integral_gain(
    contact: Any,
    mass: float,
    k_p: float,
    control_period: float,
    delay: int,
    *,
    alpha: float = 1.0,
    normal_damping: float = 0.0,
    fraction: float | None = None,
) -> tuple[float, float]:
    """K_I [1/s] of a force loop on the contact the plant simulates, and the bound on g = K_I T
    it was sized against: ``fraction`` (:data:`RIGID_FRACTION` on a rigid contact,
    :data:`COMPLIANT_FRACTION` on a compliant one, when None) of the discrete bound of
    :func:`~hybridctl.controllers.contact_stability.contact_loop_bound` (the rigid loop's
    :func:`~hybridctl.controllers.stability.force_loop_bound` where k = ∞ or no contact is
    given).

    Args:
        contact: the plant's :class:`~hybridctl.plant.base.ContactDescription` (None: rigid).
        mass: m_n along the normal [kg] (:func:`normal_mass`).
        k_p: K_P [-]; control_period: T [s]; delay: n ≥ 1; alpha: the filter's α.
        normal_damping: the law's active normal damping D_n [N·s/m].
    """
    from hybridctl.controllers.contact_stability import NormalContact, contact_loop_bound

    stiffness = math.inf if contact is None else float(contact.stiffness)
    damping = 0.0 if contact is None else float(contact.damping)
    if fraction is None:
        fraction = RIGID_FRACTION if math.isinf(stiffness) else COMPLIANT_FRACTION
    bound = contact_loop_bound(
        NormalContact(stiffness, damping, mass),
        control_period,
        max(int(delay), 1),
        k_p,
        alpha=alpha,
        normal_damping=normal_damping,
    )
    return fraction * bound / control_period, bound


def algebraic_force_gain(sensor: Any, dt: float, timing: Any = None, plant_delay: int = 0) -> float:
    """A_λ [-] of the paper's algebraic force feedback for a run's sensor:
    :data:`IDEAL_SENSOR_FORCE_GAIN` for the ideal sensor on a plant that solves λ with the
    command (loop delay 0), else :func:`force_gain` at the run's delay and filter (½ of the
    bound, 0.5 without filter); ``plant_delay`` is the plant's own
    (:attr:`~hybridctl.plant.base.ContactDescription.force_delay`)."""
    delay, alpha = loop_delay(sensor, dt, timing)
    delay = max(delay, int(plant_delay))
    if delay == 0:
        return IDEAL_SENSOR_FORCE_GAIN
    return force_gain(delay, "proportional", alpha=alpha)


def force_gain(delay: int = 1, kind: str = "proportional", *, alpha: float = 1.0) -> float:
    """:data:`FORCE_MARGIN` of the force loop's discrete bound [-] (the loop delay ``delay`` in
    samples, filter α: :func:`~hybridctl.controllers.stability.force_loop_bound`); 0.5 for a
    proportional gain and 1 for an integral gain per sample at delay 1; for delay 0 (the ideal
    sensor, no bound) the delay-1 value."""
    bound = force_loop_bound(max(delay, 1), kind, alpha=alpha)
    return FORCE_MARGIN * bound


def reference_configurations(
    constraint: Any, reference: Any, times: Any = SAMPLE_TIMES
) -> np.ndarray:
    """The configurations of ``reference`` at ``times`` [s] (K, nq) on the controller's model.

    The reference is sampled on a shallow copy (a reference that warm-starts from its last
    sample keeps its own state); a sample without a configuration (a reference of the
    independent coordinates only) is completed from the robot's neutral configuration with the
    independent coordinates set (close enough for the inertia it is used for).
    """
    robot = constraint.robot
    grid = np.asarray(times, dtype=float)
    table = copy.copy(reference).sample(grid, robot.nq, robot.nv)
    configurations = np.array(table.q, dtype=float)
    independent = constraint.independent_indices
    for k in range(grid.shape[0]):
        if not np.isfinite(configurations[k]).all():
            configurations[k] = robot.with_coordinates(
                robot.neutral(), independent, np.asarray(table.q_a[k], dtype=float)
            )
    return configurations


def task_space_scales(
    constraint: Any,
    reference: Any,
    control_period: float | None = None,
    *,
    times: Any = SAMPLE_TIMES,
) -> TaskSpaceScales:
    """The arm's inertia scales along the reference and the rule's bandwidths.

    Args:
        constraint: the controller's model of the constraint (its robot's M, J_Φ).
        reference: the controller's reference.
        control_period: T [s]; :data:`DEFAULT_CONTROL_PERIOD` when None.
        times: where the reference is sampled [s].
    """
    robot = constraint.robot
    frame = getattr(constraint, "frame", None)
    inertia = np.zeros(robot.nv)
    normal, point = [], []
    for q in reference_configurations(constraint, reference, times):
        M = robot.mass_matrix(q)
        inertia = np.maximum(inertia, np.diag(M))
        J = np.atleast_2d(constraint.jacobian(q))
        normal.append(np.einsum("ij,ji->i", J, np.linalg.solve(M, J.T)))
        if frame is not None:
            _, J_x = robot.point_position_and_jacobian(
                q, frame, getattr(constraint, "offset", None)
            )
            point.append(np.einsum("ij,ji->i", J_x, np.linalg.solve(M, J_x.T)))
    period = _period(control_period)
    return TaskSpaceScales(
        inertia,
        _largest_mass(np.array(normal)),
        _largest_mass(np.array(point)) if point else None,
        sigma_rate(period),
        error_bandwidth(period),
        period,
    )


def _largest_mass(mobility: np.ndarray) -> np.ndarray:
    """max_k 1 / mobility[k, i] per column of (K, n) → (n,), over the samples where the
    mobility is regular: a sample below 1e-9 of its column's largest (a rank loss of J, where
    the effective mass is unbounded) is left out; ∞ for a column that is (numerically) zero at
    every sample, 1e-12 of the largest of all (an axis the point cannot move along)."""
    overall = max(float(np.max(np.abs(mobility))), 1e-300)
    masses = np.full(mobility.shape[1], np.inf)
    for i in range(mobility.shape[1]):
        column = mobility[:, i]
        top = float(column.max())
        if top > 1e-12 * overall:
            masses[i] = float(np.max(1.0 / column[column > 1e-9 * top]))
    return masses


def sliding_mode_gains(
    constraint: Any,
    reference: Any,
    control_period: float | None = None,
    *,
    times: Any = SAMPLE_TIMES,
) -> dict[str, Any]:
    """k_d [N·m·s/rad] and k_r [N·m] per joint, A_λ [-] and γ_w, by the rule (module docstring).

    Returns:
        ``{"k_d": (nv,), "k_r": (nv,), "A_lambda": float, "gamma_w": float}``.
    """
    period = _period(control_period)
    rate = sigma_rate(period)
    configurations = reference_configurations(constraint, reference, times)
    robot = constraint.robot
    masses = [robot.mass_matrix(q) for q in configurations]
    inertia = np.max([np.diag(M) for M in masses], axis=0)
    k_d = rate * inertia
    lightest = min(float(np.linalg.eigvalsh(M)[0]) for M in masses)
    fastest = max(_fastest_rate(k_d, M) for M in masses)
    allowed = STEP_FRACTION * STEP_BOUND / period
    if fastest > allowed:
        k_d = k_d * (allowed / fastest)
    return {
        "k_d": k_d,
        "k_r": SWITCHING_ACCELERATION * inertia,
        "A_lambda": force_gain(1, "proportional"),
        "gamma_w": 0.25 * rate * rate * lightest,
    }


def _fastest_rate(damping: np.ndarray, mass_matrix: np.ndarray) -> float:
    """λ_max(M⁻¹ K_d) [1/s] (K_d diagonal ≥ 0)."""
    from scipy.linalg import eigh

    return float(eigh(np.diag(damping), mass_matrix, eigvals_only=True)[-1])


def computed_torque_gains(control_period: float | None = None) -> dict[str, float]:
    """k_p = ω_e² [1/s²], k_v = 2 ω_e [1/s] (critically damped) and k_f [-] by the rule (the
    inertia is cancelled by the model: no arm scale enters)."""
    omega = error_bandwidth(control_period)
    return {"k_p": omega * omega, "k_v": 2.0 * omega, "k_f": force_gain(1, "proportional")}


FORCE_LOOP_SIZED = ("k_i_force",)
"""The force loop's fields sized by :func:`force_loop_integral_gain`."""


def size_gains(
    gains: Any,
    constraint: Any,
    reference: Any,
    control_period: float | None = None,
    *,
    delay: int = 1,
    sensor_alpha: float = 1.0,
) -> Any:
    """``gains`` with every field left at None (the "sized" default) set by the rule.

    Args:
        gains: a :class:`~hybridctl.controllers.gains.FNNSMCGains` (and its force-loop
            variant), a :class:`~hybridctl.controllers.gains.ComputedTorqueGains` or a
            :class:`~hybridctl.controllers.task_space.TaskSpaceGains`.
        constraint, reference: the controller's model and reference.
        control_period: T [s]; :data:`DEFAULT_CONTROL_PERIOD` when None.
        delay: the force loop's delay n ≥ 1 [control periods] (a law with a force loop).
        sensor_alpha: the sensor filter's coefficient per control period (1: none).

    Returns:
        The same type, with no None left (the same object when nothing was None).
    """
    missing = [
        f.name
        for f in dataclasses.fields(gains)
        if getattr(gains, f.name) is None and f.name not in RESOLVED_AT_RUN
    ]
    if not missing:
        return gains
    sized: dict[str, Any] = {}
    if isinstance(gains, FNNSMCGains):
        if {"k_d", "k_r", "gamma_w"} & set(missing):
            sized = sliding_mode_gains(constraint, reference, control_period)
        else:
            sized = {"A_lambda": force_gain(1, "proportional")}
    elif isinstance(gains, ComputedTorqueGains):
        sized = computed_torque_gains(control_period)
    elif not {"omega", *FORCE_LOOP_SIZED} >= set(missing):
        raise TypeError(f"no sizing rule for {', '.join(missing)} of {type(gains).__name__}")
    if "omega" in missing:
        sized["omega"] = task_space_bandwidth(control_period)
    if "k_i_force" in missing:
        period = _period(control_period)
        k_p = float(np.max(np.asarray(gains.k_p_force, dtype=float)))
        fraction = gains.force_loop_fraction
        sized["k_i_force"] = force_loop_integral_gain(
            k_p,
            period,
            delay,
            gains.filter_alpha(period, sensor_alpha),
            RIGID_FRACTION if fraction is None else float(fraction),
        )
    values = {name: _as_field(sized[name]) for name in missing}
    return dataclasses.replace(gains, **values)


RESOLVED_AT_RUN = ("force_loop_fraction", "preload", "contact_threshold")
"""Fields left at None that the run resolves from its contact and sensor, not the sizing rule:
the fraction of the force loop's bound (rigid or compliant), the force channel's pre-load and
contact threshold (:class:`~hybridctl.controllers.force_channel.ForceChannelGains`)."""

RUN_SIZED = ("omega", "k_i_force")
"""The sized fields that depend on the run (its control period and the force loop's delay):
re-sized by :func:`size_for_run` when the user left them at None."""


def size_for_run(
    gains: Any,
    given: Any,
    constraint: Any,
    reference: Any,
    *,
    dt: float,
    control_period: int,
    sensor: Any,
    timing: Any = None,
    contact: Any = None,
) -> tuple[Any, dict[str, Any]]:
    """``gains`` with the run-dependent fields the user left at None in ``given``
    (:data:`RUN_SIZED`) sized for this run; every other field as it is. K_I is sized on the
    contact the plant simulates (:func:`contact_integral_gain`).

    Args:
        gains: the controller's current gains (sized fields already resolved).
        given: the gains the user gave (None where a field is to be sized).
        constraint, reference: the controller's model and reference.
        dt: the simulation step [s].
        control_period: T_c in simulation steps (T_c = ``control_period`` · dt).
        sensor: the run's force sensor.
        timing: the run's :class:`~hybridctl.hardware.timing.ControlTiming` (None: every
            step).
        contact: the plant's :class:`~hybridctl.plant.base.ContactDescription` (None: rigid).

    Returns:
        (the gains, what they were sized for: ``control_period_s`` [s], ``loop_delay`` [control
        periods], ``alpha`` [-] and the ``sized`` field names).
    """
    names = [n for n in RUN_SIZED if hasattr(given, n) and getattr(given, n) is None]
    period = float(dt) * int(control_period)
    delay, alpha = state_loop_delay(sensor, dt, timing)
    record = {"control_period_s": period, "loop_delay": delay, "alpha": alpha, "sized": names}
    if not names:
        return gains, record
    cleared = dataclasses.replace(gains, **{name: None for name in names})
    sized = size_gains(cleared, constraint, reference, period, delay=delay, sensor_alpha=alpha)
    if "k_i_force" in names:
        mass = normal_mass(constraint, reference)
        k_i, bound = contact_integral_gain(
            contact,
            mass,
            float(np.max(np.asarray(sized.k_p_force, dtype=float))),
            period,
            delay,
            alpha=sized.filter_alpha(period, alpha),
            normal_damping=mass * float(getattr(sized, "damping_rate", 0.0)),
            fraction=sized.force_loop_fraction,
        )
        sized = dataclasses.replace(sized, k_i_force=_as_field(k_i))
        record |= {"normal_mass_kg": mass, "k_i_bound_per_period": bound}
    record["contact"] = None if contact is None else contact.describe()
    return sized, record


def _as_field(value: Any) -> Any:
    """A tuple of floats for a vector, a float for a scalar (the dataclasses' own form)."""
    array = np.asarray(value, dtype=float)
    return float(array) if array.ndim == 0 else tuple(float(x) for x in array)


class SizedForRun:
    """Mixin of the controllers whose force loop is sized at the start of each run: their
    ``prepare_run`` sizes the gains left at None (:func:`size_for_run`) and rebuilds the force
    loop's record from them (``self._force``, read by the compiled law).

    The controller holds ``gains`` (current), ``_given_gains`` (as the user gave them),
    ``constraint``, ``reference`` and ``_sized_for`` (what the last run sized them for).
    """

    gains: Any
    _given_gains: Any
    constraint: Any
    reference: Any
    _sized_for: dict[str, Any] | None
    _force: Any

    def prepare_run(
        self,
        *,
        dt: float,
        control_period: int,
        sensor: Any,
        timing: Any = None,
        contact: Any = None,
    ) -> None:
        """The gains left at None sized for this run's T_c, force-loop delay and contact
        (:func:`size_for_run`), the force channel for its contact and sensor; the compiled
        record follows."""
        self.gains, self._sized_for = size_for_run(
            self.gains,
            self._given_gains,
            self.constraint,
            self.reference,
            dt=dt,
            control_period=control_period,
            sensor=sensor,
            timing=timing,
            contact=contact,
        )
        loop = ForceLoopGains.of(self.gains).law(self.constraint.m)
        self._force, sized = self.gains.channel(
            loop, contact, sensor, self.constraint.m, normal_mass(self.constraint, self.reference)
        )
        self._sized_for["channel"] = sized
