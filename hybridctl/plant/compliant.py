r"""A compliant surface: a stiff spring-damper along the constraint direction.

.. math:: λ = k\,Φ(q, t) + c\,\dot Φ, \quad \dot Φ = J_Φ(q)\,\dot q + ∂Φ/∂t, \qquad
          M\ddot q + C\dot q + G + f + d + J_Φ^T λ = τ

(∂Φ/∂t ≠ 0 on a surface that moves, :class:`~constraints.MovingSurfaceConstraint`).

λ is a state-dependent force and Φ = 0 holds only approximately, with a penetration of order
λ/k — what a real wall does. The spring is bilateral, like the rigid constraint (the paper's
λ_d = 10 sin t changes sign). As k grows (with c = 2ζ√(k m_eff)) λ tends to the rigid multiplier.

**A flat pad's rocking** (the rows of an :class:`~constraints.AxisAlignment` that holds the
pad's axis along the normal of a surface its point is on, with no tilt: a
:class:`~constraints.CombinedConstraint` of a pad held flat). The pad is a disc of radius a on
a Winkler layer: the normal stiffness k [N/m] and damping c [N·s/m] spread evenly over its area
πa², k/(πa²) per unit area. A tilt θ about an axis in the disc compresses the layer by θ y at
the distance y from the axis, and gives the torque ∫ (k/(πa²)) θ y² dA = k θ a²/4, so

.. math:: k_θ = k\,a^2/4 \;[N·m/rad], \qquad c_θ = c\,a^2/4 \;[N·m·s/rad],

the rocking stiffness and damping of each of the two rows (λ_i = k_θ Φ_i + c_θ Φ̇_i, Φ_i the
angle to first order; with a Winkler layer the relation stays linear while the disc stays
pressed everywhere, |θ| a ≤ δ, i.e. |λ_θ| ≤ λ_n a/4). A frictionless layer exerts no torque
about the normal, so a twist about it (a :class:`~constraints.SurfaceOrientation`, a
:class:`~constraints.FixedOrientation`), a fixed axis or a tilted pad are not modelled: they are
refused (:class:`~hybridctl.plant.base.UnsupportedConstraintRows`) unless the stiffness and
damping are given per row (m,), in each row's own units (then the default damping is
2√(k_i · 1) in kg or kg·m²).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit

from constraints import AxisAlignment, CombinedConstraint, Constraint
from constraints.linalg import mv
from hybridctl.controllers.base import Command
from hybridctl.exceptions import InvalidParameterError
from hybridctl.hooks import compiled_response
from hybridctl.plant.base import (
    CompiledPlant,
    ContactDescription,
    Plant,
    PlantEvaluation,
    UnsupportedConstraintRows,
    force_rows,
    torque_rows,
)
from hybridctl.plant.friction import Friction
from hybridctl.step_inputs import PlantInputs

__all__ = ["CompliantDynamics", "CompliantPlant", "compliant_response", "rocking_rows"]


class CompliantDynamics(NamedTuple):
    """The contact's spring and damper, as the compiled form reads them."""

    stiffness: np.ndarray
    """k (m,) [N/m]."""
    damping: np.ndarray
    """c (m,) [N·s/m]."""


@compiled_response(CompliantDynamics)
@njit(cache=True, inline="always")
def compliant_response(
    plant: CompliantDynamics, inputs: PlantInputs
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
    """λ = k Φ + c Φ̇ (Φ̇ = J_Φ v + ∂Φ/∂t), τ = τ₀ + T λ_meas (λ_meas = λ with the ideal sensor)
    and q̈ = M⁻¹(τ − C v − G − f − d − J_Φᵀ λ); no tangential force, and (bilateral) in
    contact."""
    J = inputs.model.J
    rate = mv(J, inputs.v) + inputs.model.phi_t
    lam = plant.stiffness * inputs.model.phi + plant.damping * rate
    tau = inputs.tau0 + mv(inputs.T, lam if inputs.ideal else inputs.lam_measured)
    rhs = tau - inputs.model.bias - inputs.friction - inputs.disturbance - mv(J.T.copy(), lam)
    return mv(inputs.model.M_inv, rhs), lam, tau, np.zeros(3), True


UNIT_MASS = 1.0
"""The effective mass [kg] the default damping is critical for."""


def rocking_rows(constraint: Constraint) -> dict[int, int]:
    """The rows of a flat pad's rocking (the module docstring), each with the row of the
    surface it rocks on: {row: surface row}, for the constraint's torque rows (its other rows,
    a surface's or a joint-space constraint's, keep the stiffness given).

    Raises:
        UnsupportedConstraintRows: a torque row that is not a pad's rocking on a surface of the
            point (a twist, a fixed axis, a tilted pad, an orientation without a surface of
            the point).
    """
    rows = constraint.row_meanings()
    others = torque_rows(constraint).tolist()
    if not others:
        return {}
    point, surface_rows = None, []
    parts: tuple[Constraint, ...] = (constraint,)
    if isinstance(constraint, CombinedConstraint):
        point, parts = constraint.point_surfaces(), constraint.parts
        surface_rows = constraint.point_rows.tolist()
    surfaces = [] if point is None else [s.describe() for s in point.surfaces]
    pairs: dict[int, int] = {}
    for i in others:
        part = parts[rows[i].part]
        on_point = (
            isinstance(part, AxisAlignment)
            and point is not None
            and part.tilt == 0.0
            and part.frame == point.frame
            and _same_point(part.offset, point.offset)
            and part.surface.describe() in surfaces
        )
        if not on_point:
            refused = [j for j in others if rows[j].part == rows[i].part]
            raise UnsupportedConstraintRows(
                "CompliantPlant",
                str(constraint.describe().get("kind")),
                refused,
                f"they are a {rows[i].kind} part, and the compliant plant models only a flat "
                "pad's rocking on a surface its point is held on (an AxisAlignment without tilt, "
                "at the point, on one of its surfaces, in a CombinedConstraint): a "
                "frictionless pad has no stiffness about the normal. Give stiffness and damping "
                "per row (m,) in each row's units, or use the rigid plant",
            )
        pairs[i] = surface_rows[surfaces.index(part.surface.describe())]  # type: ignore[attr-defined]
    return pairs


def _same_point(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    """Whether two offsets (None: the frame origin) are the same point of the frame."""
    return bool(np.array_equal(np.zeros(3) if a is None else a, np.zeros(3) if b is None else b))


class CompliantPlant(Plant):
    """Spring-damper contact.

    Args:
        constraint: the constraint whose Φ is the penetration [m] (and, for a pad held flat,
            the pad's tilt [rad]: the module docstring).
        stiffness: k (scalar or (m,)) [N/m]; a scalar is the surfaces' normal stiffness, from
            which a pad's rocking stiffness k a²/4 [N·m/rad] follows; (m,) is per row, in each
            row's units, as given.
        damping: c (scalar or (m,)) [N·s/m]; None: critically damped for a 1 kg effective mass,
            c = 2 √(k · 1 kg) (:data:`UNIT_MASS`); a pad's rocking c a²/4 [N·m·s/rad] likewise.
        friction, disturbance: see :class:`~hybridctl.plant.base.Plant`.
        pad_radius: a [m], the radius of the pad whose rocking the orientation rows are
            (needed, with a scalar stiffness, for a constraint with such rows).

    Raises:
        InvalidParameterError: a stiffness or damping that is not finite and ≥ 0 (> 0 for the
            stiffness), or a pad radius that is not > 0.
        UnsupportedConstraintRows: an orientation's rows (torques) with a scalar stiffness
            and no pad radius, or that are not a flat pad's rocking (:func:`rocking_rows`).
    """

    kind = "compliant"
    moving_surfaces = True

    def __init__(
        self,
        constraint: Constraint,
        stiffness: Any = 1e5,
        damping: Any = None,
        friction: Friction | None = None,
        disturbance: Any = None,
        *,
        pad_radius: float | None = None,
    ) -> None:
        super().__init__(constraint, friction, disturbance)
        m = constraint.m
        self.pad_radius = None if pad_radius is None else float(pad_radius)
        if self.pad_radius is not None and not (
            np.isfinite(self.pad_radius) and self.pad_radius > 0
        ):
            raise InvalidParameterError(f"pad_radius must be > 0 [m]; got {pad_radius!r}")
        per_row = np.ndim(stiffness) == 1 and np.size(stiffness) == m and m > 1
        self.stiffness = np.broadcast_to(np.asarray(stiffness, dtype=float), (m,)).copy()
        if damping is None:
            damping = 2.0 * np.sqrt(np.maximum(self.stiffness, 0.0) * UNIT_MASS)
        self.damping = np.broadcast_to(np.asarray(damping, dtype=float), (m,)).copy()
        self.rocking: dict[int, int] = {}
        """The rows of a pad's rocking, each with its surface's row (empty with per-row
        stiffness, or for surfaces alone)."""
        if not per_row:
            self.rocking = self._pad_rows(constraint)
            for row, surface in self.rocking.items():
                share = self.pad_radius**2 / 4.0  # type: ignore[operator]
                self.stiffness[row] = share * self.stiffness[surface]
                self.damping[row] = share * self.damping[surface]
        for name, value in (("stiffness", self.stiffness), ("damping", self.damping)):
            if not np.isfinite(value).all() or (value < 0).any():
                raise InvalidParameterError(f"contact {name} must be finite and ≥ 0; got {value}")
        if not (self.stiffness > 0).all():
            raise InvalidParameterError(
                f"contact stiffness must be > 0 [N/m]; got {self.stiffness}"
            )

    def _pad_rows(self, constraint: Constraint) -> dict[int, int]:
        pairs = rocking_rows(constraint)
        if pairs and self.pad_radius is None:
            raise UnsupportedConstraintRows(
                "CompliantPlant",
                str(constraint.describe().get("kind")),
                sorted(pairs),
                "their rocking stiffness k a²/4 needs the pad's radius a: give pad_radius [m] "
                "(or stiffness and damping per row, (m,), in each row's units)",
            )
        return pairs

    def compiled_plant(self) -> CompiledPlant | None:
        friction = self._compiled_friction(CompliantPlant)
        if friction is None:
            return None
        return CompiledPlant(
            CompliantDynamics(self.stiffness, self.damping), friction, False, False
        )

    def on(self, constraint: Constraint, friction: Friction | None) -> CompliantPlant:
        moved = CompliantPlant(
            constraint,
            self.stiffness,
            self.damping,
            friction,
            self.disturbance,
            pad_radius=self.pad_radius,
        )
        moved.rocking = dict(self.rocking)
        return moved

    def evaluate(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        command: Command,
        lam_measured: np.ndarray | None,
    ) -> PlantEvaluation:
        inputs, sigma_min, rank_deficient = self.plant_inputs(t, q, v, command, lam_measured)
        response = compliant_response(CompliantDynamics(self.stiffness, self.damping), inputs)
        return self.evaluation(inputs, response, sigma_min, rank_deficient)

    def contact_description(self) -> ContactDescription:
        """Compliant both ways: the stiffest surface's k and the least damped one's c (every
        row's where no row is a surface's)."""
        m = self.constraint.m
        rows = force_rows(self.constraint)
        if len(rows) == 0:
            rows = np.arange(m)
        return ContactDescription(
            np.zeros(m), float(self.stiffness[rows].max()), float(self.damping[rows].min())
        )

    def describe(self) -> dict[str, Any]:
        return {
            **super().describe(),
            "stiffness": self.stiffness.tolist(),
            "damping": self.damping.tolist(),
            "pad_radius": self.pad_radius,
            "rocking_rows": sorted(self.rocking),
        }
