r"""Gains of the hybrid force/position laws, as frozen value objects with validation.

Each gain is declared once, with its unit, its size and its range (:class:`GainSpec`, in the
field's metadata). Its pydantic type (:meth:`GainSpec.annotation`, :mod:`hybridctl.validation`)
checks the dataclass, and the scenario schema (:mod:`hybridctl.scenarios.schema`) makes the
``[controller]`` table's keys of it, so that the Python API and the scenario files accept and
refuse the same values with the same words.

A numeric gain is a real number (``int`` or ``float``, numpy scalars and arrays included), never a
string: ``k_d = "20"`` is refused, as is ``True``.

Sized defaults. A gain whose spec is ``sized`` may be left at None, its default: the controller
then derives it from its arm and reference when it is built (the rule of
:mod:`hybridctl.controllers.sizing`). The paper's own numbers are :meth:`FNNSMCGains.paper`.

Step size. :meth:`FNNSMCGains.step_limit` and :meth:`ComputedTorqueGains.step_limit` estimate
the fastest mode of the closed loop's linear part at a configuration (:class:`StepLimit`) and
the largest step that the semi-implicit Euler integrator keeps stable for it.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, fields
from typing import Annotated, Any, Literal, NamedTuple

import numpy as np
from pydantic import AfterValidator, BeforeValidator, Field, TypeAdapter, ValidationError

from hybridctl.exceptions import InvalidParameterError
from hybridctl.validation import (
    Expect,
    Quantity,
    Refused,
    fault,
    is_number,
    number,
    per_item,
    plain_numbers,
)

__all__ = [
    "ComputedTorqueGains",
    "FNNSMCGains",
    "GainSpec",
    "StepLimit",
    "as_vector",
    "gain_specs",
    "is_number",
]

ITEMS = {"joint": "joint", "coordinate": "independent coordinate", "constraint": "constraint"}
"""What one entry of a per-joint, per-coordinate or per-constraint gain is for."""


def _distinct(values: tuple[float, ...]) -> tuple[float, ...]:
    """The first entry equal to an earlier one is refused: two equal centres are one rule."""
    for i, entry in enumerate(values):
        if entry in values[:i]:
            raise Refused(at=(i,), value=entry)
    return values


class GainSpec(NamedTuple):
    """What one gain accepts: its unit, size and range, or its choices.

    ``size`` is ``"scalar"``, ``"joint"`` (nv entries), ``"coordinate"`` (nv − m entries, the
    independent coordinates), ``"constraint"`` (m entries), ``"list"`` (a non-empty list of
    distinct numbers: the centres of a rule base, where two equal entries are one rule twice) or
    ``"choice"`` (one of ``choices``). A per-joint, per-coordinate or per-constraint gain also
    accepts a scalar (every entry) and a diagonal matrix (its diagonal). Its pydantic type is
    :meth:`annotation` (the scenario's ``[controller]`` keys are those).
    """

    unit: str
    """Unit, as written in messages (``"N·m·s/rad"``; ``"-"`` for none)."""
    size: str = "scalar"
    """``scalar``, ``joint``, ``coordinate``, ``constraint``, ``list`` or ``choice``."""
    positive: bool = False
    """True: > 0; False: ≥ 0 (``list`` gains: any finite number)."""
    choices: tuple[str, ...] = ()
    """The allowed strings of a ``choice`` gain."""
    sized: bool = False
    """True: None is allowed, meaning "sized from the arm when the controller is built"
    (:mod:`hybridctl.controllers.sizing`)."""

    def quantity(self) -> Quantity:
        """The gain's unit and range."""
        return Quantity(self.unit, gt=0.0) if self.positive else Quantity(self.unit, ge=0.0)

    def expected(self) -> str:
        """What the gain accepts, in words (for error messages)."""
        if self.size == "choice":
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.size == "list":
            return f"a non-empty list of distinct finite numbers [{self.unit}]"
        if self.size == "scalar":
            return self.quantity().a_number()
        return f"{self.quantity().a_number()} or a list of them (one per {ITEMS[self.size]})"

    def annotation(self) -> Any:
        """The gain's pydantic type (None allowed where it is ``sized``)."""
        words = self.expected()
        if self.size == "choice":
            kind: Any = Annotated[Literal[self.choices], Expect(words)]  # type: ignore[valid-type]
        elif self.size == "list":
            finite = Annotated[float, Field(allow_inf_nan=False)]
            kind = Annotated[
                tuple[finite, ...],
                Field(strict=False, min_length=1),
                BeforeValidator(plain_numbers),
                AfterValidator(_distinct),
                Expect(words),
            ]
        elif self.size == "scalar":
            quantity = self.quantity()
            kind = Annotated[float, number(self.unit, words, ge=quantity.ge, gt=quantity.gt)]
        else:
            entry = Annotated[float, self.quantity().field()]
            row = Annotated[tuple[entry, ...], Field(strict=False)]
            rows = Annotated[tuple[row, ...], Field(strict=False, min_length=1)]
            kind = Annotated[Any, per_item(self.quantity(), ITEMS[self.size], words, rows=rows)]
        return kind | None if self.sized else kind

    def check(self, name: str, value: Any) -> None:
        """Raise :class:`InvalidParameterError` naming ``name`` (and the entry) unless allowed."""
        try:
            _adapter(self).validate_python(value)
        except ValidationError as error:
            found = fault(error)
            where = "".join(f"[{i}]" for i in found.keys if isinstance(i, int))
            raise InvalidParameterError(
                f"{name}{where} = {found.value!r}: expected {self.expected()}"
            ) from None


@functools.cache
def _adapter(spec: GainSpec) -> TypeAdapter[Any]:
    return TypeAdapter(spec.annotation(), config={"strict": True})


def _gain(unit: str, size: str = "scalar", **spec: Any) -> dict[str, GainSpec]:
    """A dataclass field's metadata holding its :class:`GainSpec`."""
    return {"gain": GainSpec(unit, size, **spec)}


def gain_specs(gains: type) -> dict[str, GainSpec]:
    """The :class:`GainSpec` of each field of a gains dataclass, by name."""
    return {f.name: f.metadata["gain"] for f in fields(gains) if "gain" in f.metadata}


def _validate(gains: Any) -> None:
    for name, spec in gain_specs(type(gains)).items():
        spec.check(name, getattr(gains, name))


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


# ------------------------------------------------------------------------------- step size
STEP_BOUND = 2.0
r"""Bound on :math:`ω\,dt + \tfrac12 κ\,dt^2` for a stable semi-implicit Euler step
(:class:`StepLimit`)."""


class StepLimit(NamedTuple):
    r"""The fastest mode of a closed loop's linear part, and the step it allows.

    The mode is :math:`\ddot x + ω \dot x + κ x = 0` (damping rate ω [1/s], stiffness κ
    [1/s²]). The semi-implicit Euler step (v⁺ = v + dt a, x⁺ = x + dt v⁺) maps it by a matrix
    of determinant 1 − ω dt and trace 2 − ω dt − κ dt², which is stable (Jury) exactly when

    .. math:: ω\,dt + \tfrac12 κ\,dt^2 < 2,

    i.e. for dt < :attr:`largest_step`; for κ = 0 this is the familiar ω dt < 2 of explicit
    Euler on a decaying mode.
    """

    rate: float
    """ω [1/s]."""
    stiffness: float
    """κ [1/s²]."""
    source: str
    """Which gains and inertia make the mode (for messages)."""

    def step_number(self, dt: float) -> float:
        """ω dt + κ dt² / 2 [-] (stable below :data:`STEP_BOUND`)."""
        return self.rate * dt + 0.5 * self.stiffness * dt * dt

    @property
    def largest_step(self) -> float:
        """The dt [s] at which ω dt + κ dt² / 2 = 2 (inf for a mode with no rate)."""
        a, b = 0.5 * self.stiffness, self.rate
        if a <= 0.0:
            return STEP_BOUND / b if b > 0.0 else math.inf
        return (-b + math.sqrt(b * b + 4.0 * a * STEP_BOUND)) / (2.0 * a)

    def message(self, dt: float) -> str:
        """Why dt [s] is too large for this mode, one line."""
        return (
            f"dt = {dt:g} s is too large for the closed loop: {self.source} gives a mode of rate "
            f"ω = {self.rate:.4g} 1/s and stiffness κ = {self.stiffness:.4g} 1/s², so "
            f"ω·dt = {self.rate * dt:.4g} and ω·dt + κ·dt²/2 = {self.step_number(dt):.4g} ≥ "
            f"{STEP_BOUND:g}, beyond the stability bound of the semi-implicit Euler step (the run "
            f"may chatter, drift off its reference or diverge); take dt < "
            f"{self.largest_step:.3g} s or smaller gains"
        )


def _fastest(stiffness: np.ndarray, mass_matrix: np.ndarray) -> tuple[float, int]:
    """λ_max of K v = λ M v (K diagonal ≥ 0, M symmetric positive definite), and the joint that
    dominates its eigenvector (0-based)."""
    from scipy.linalg import eigh

    values, vectors = eigh(np.diag(stiffness), mass_matrix)
    return float(values[-1]), int(np.argmax(np.abs(vectors[:, -1])))


def _resolved(gains: Any, *names: str) -> None:
    """Raise unless the sized gains ``names`` have been given or sized (are not None)."""
    missing = [name for name in names if getattr(gains, name) is None]
    if missing:
        raise InvalidParameterError(
            f"{', '.join(missing)} of {type(gains).__name__} are left to be sized from the arm: "
            "build the controller (or call hybridctl.controllers.sizing.size_gains) first"
        )


@dataclass(frozen=True)
class FNNSMCGains:
    """Gains of the FNN sliding-mode law.

    k_d, k_r, A_lambda and gamma_w default to None: sized from the arm when the controller is
    built (:mod:`hybridctl.controllers.sizing`: k_d = ω_σ M̄_ii, k_r = 2 rad/s² · M̄_ii,
    A_λ = 0.5, γ_w = (ω_σ/2)² λ_min(M)).
    The other defaults, and every number of :meth:`paper`, are the paper's (section 4.1).

    Vector gains accept a scalar (same for every joint or coordinate), a vector or a diagonal
    matrix; they are sized when the controller is built (nv joints, k reduced coordinates,
    m constraints). Numbers are numbers: a string (``k_d="20"``) raises.

    Attributes:
        k1: sliding-surface slope per reduced coordinate [1/s] (paper: 10).
        k_d: damping on the joint-space sliding variable σ per joint [N·m·s/rad]
            (paper: diag(200, 80); None: sized).
        k_r: switching gain per joint [N·m] (paper: diag(20, 10); None: sized).
        A_lambda: force-error feedback per constraint [-] (paper: 10, for the ideal sensor;
            None: sized, 0.5, half the bound of a measurement one sample old).
        gamma_w: adaptation gain of the weights W [N·m per (rad/s)·s] (paper: 5000; None:
            sized, (ω_σ/2)² λ_min(M)).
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

    Raises:
        InvalidParameterError: a gain of the wrong type, not finite, or out of its range.
    """

    k1: Any = field(default=10.0, metadata=_gain("1/s", "coordinate"))
    k_d: Any = field(default=None, metadata=_gain("N·m·s/rad", "joint", sized=True))
    k_r: Any = field(default=None, metadata=_gain("N·m", "joint", sized=True))
    A_lambda: Any = field(default=None, metadata=_gain("-", "constraint", sized=True))
    gamma_w: float | None = field(default=None, metadata=_gain("N·m per (rad/s)·s", sized=True))
    gamma_c: float = field(default=50.0, metadata=_gain("rad/s per (rad/s)·s"))
    gamma_b: float = field(default=50.0, metadata=_gain("(rad/s)² per (rad/s)·s"))
    centres: tuple[float, ...] = field(
        default=(-6.0, -4.0, -2.0, 0.0, 2.0, 4.0, 6.0), metadata=_gain("rad/s", "list")
    )
    width: float = field(default=2.0, metadata=_gain("(rad/s)²", positive=True))
    switching: str = field(
        default="sign", metadata=_gain("-", "choice", choices=("sign", "boundary-layer"))
    )
    boundary_layer: float = field(default=0.05, metadata=_gain("rad/s", positive=True))
    fnn_input: str = field(
        default="sigma", metadata=_gain("-", "choice", choices=("sigma", "sigma-force"))
    )

    def __post_init__(self) -> None:
        _validate(self)

    @classmethod
    def paper(cls, **changes: Any) -> FNNSMCGains:
        """The paper's gains (section 4.1): k1 = 10, k_d = diag(200, 80), k_r = diag(20, 10),
        A_λ = 10, γ_w = 5000, γ_c = γ_b = 50, centres −6 … 6, width 2, sign switching; any
        field of ``changes`` replaces the paper's (e.g. ``paper(A_lambda=0.5)``)."""
        paper: dict[str, Any] = {
            "k_d": (200.0, 80.0),
            "k_r": (20.0, 10.0),
            "A_lambda": 10.0,
            "gamma_w": 5000.0,
        }
        return cls(**(paper | changes))

    def force_loop_gains(self) -> dict[str, tuple[Any, str]]:
        """The gains that close the force loop through the measurement, with their kind
        (:func:`hybridctl.controllers.stability.force_loop_bound`): A_λ, proportional."""
        return {"A_lambda": (self.A_lambda, "proportional")}

    def as_dict(self) -> dict[str, Any]:
        """JSON-serialisable gains."""
        return {
            f.name: np.asarray(getattr(self, f.name)).tolist()
            for f in fields(self)
            if f.name not in ("switching", "fnn_input")
        } | {"switching": self.switching, "fnn_input": self.fnn_input}

    def step_limit(self, mass_matrix: np.ndarray, viscous: Any = 0.0) -> StepLimit:
        r"""The fastest mode of the sliding-mode law's damping at a configuration.

        The law's linear part τ = −K_d σ with σ = ė + k_1 e (per joint, near the reference)
        acts on the arm M q̈ = τ − B q̇ as damping K_d + B and stiffness k_1 K_d. The estimate
        takes the largest rates of each on the mass matrix,

        .. math:: ω = λ_{max}(M^{-1}(K_d + B)), \qquad κ = \max(k_1)\, λ_{max}(M^{-1} K_d),

        (for a diagonal M, ω = max_i (k_{d,i} + b_i) / M_ii); the constraint only removes modes,
        so the constrained loop is no faster.

        Args:
            mass_matrix: M(q) (nv, nv) of the plant at the configuration (q0).
            viscous: the plant's viscous friction b, a scalar or (nv,) [N·m·s/rad].
        """
        _resolved(self, "k_d")
        nv = mass_matrix.shape[0]
        k_d = as_vector(self.k_d, nv, "k_d", "N·m·s/rad")
        b = np.broadcast_to(np.asarray(viscous, dtype=float), (nv,))
        rate, joint = _fastest(k_d + b, mass_matrix)
        k1 = float(np.max(np.asarray(self.k1, dtype=float)))
        stiffness = k1 * _fastest(k_d, mass_matrix)[0]
        i = joint + 1
        return StepLimit(
            rate,
            stiffness,
            f"the sliding-mode damping k_d = {k_d[joint]:.4g} N·m·s/rad (+ viscous "
            f"{b[joint]:.3g}) on M_{i}{i} = {mass_matrix[joint, joint]:.4g} at joint {i} "
            f"(slope k1 = {k1:.3g} 1/s)",
        )


@dataclass(frozen=True)
class ComputedTorqueGains:
    """Gains of the reduced-order computed-torque law with force feedforward and feedback.

    Every default is None: sized when the controller is built
    (:func:`hybridctl.controllers.sizing.computed_torque_gains`: k_p = ω_e², k_v = 2 ω_e with
    ω_e = 20 1/s at 1 kHz, i.e. 400 and 40; k_f = 0.5). :meth:`paper` gives the numbers this
    baseline has been run with on the paper's case.

    Attributes:
        k_p: position gain per reduced coordinate [1/s²].
        k_v: velocity gain per reduced coordinate [1/s].
        k_f: force-error feedback per constraint [-].

    Raises:
        InvalidParameterError: a gain of the wrong type, not finite, or negative.
    """

    k_p: Any = field(default=None, metadata=_gain("1/s²", "coordinate", sized=True))
    k_v: Any = field(default=None, metadata=_gain("1/s", "coordinate", sized=True))
    k_f: Any = field(default=None, metadata=_gain("-", "constraint", sized=True))

    def __post_init__(self) -> None:
        _validate(self)

    @classmethod
    def paper(cls, **changes: Any) -> ComputedTorqueGains:
        """The gains of this baseline on the paper's case (the paper has no computed-torque
        law; these were the library's defaults): k_p = 400 1/s², k_v = 40 1/s, k_f = 10 (the
        ideal sensor); any field of ``changes`` replaces them."""
        return cls(**({"k_p": 400.0, "k_v": 40.0, "k_f": 10.0} | changes))

    def force_loop_gains(self) -> dict[str, tuple[Any, str]]:
        """The gains that close the force loop through the measurement: k_f, proportional."""
        return {"k_f": (self.k_f, "proportional")}

    def as_dict(self) -> dict[str, Any]:
        """JSON-serialisable gains."""
        return {f.name: np.asarray(getattr(self, f.name)).tolist() for f in fields(self)}

    def step_limit(self, mass_matrix: np.ndarray, viscous: Any = 0.0) -> StepLimit:
        """The error dynamics ë + k_v ė + k_p e = 0 that the law imposes (the model cancels the
        inertia, so ``mass_matrix`` and ``viscous`` do not enter): ω = max k_v, κ = max k_p."""
        _resolved(self, "k_p", "k_v")
        k_v = float(np.max(np.asarray(self.k_v, dtype=float)))
        k_p = float(np.max(np.asarray(self.k_p, dtype=float)))
        return StepLimit(
            k_v, k_p, f"the computed-torque gains k_v = {k_v:.4g} 1/s, k_p = {k_p:.4g} 1/s²"
        )
