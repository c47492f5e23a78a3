r"""Contact with a surface that only pushes (rigid or compliant) or a compliant groove that holds
both ways, with Coulomb friction.

One surface (m = 1) and the tool on its side s = ±1 (:mod:`hybridctl.world.sign`): the
penetration is δ = −s φ(x) (> 0 inside the surface), its rate δ̇ = −s (J_Φ q̇ + ∂Φ/∂t) (∂Φ/∂t ≠ 0
on a surface that moves, with a compliant model), and the surface
pushes with F_n ≥ 0 along the outward normal, λ = −s F_n (eq. 1's sign: the surface acts on the
tool with −λ ∇φ). With the command τ = τ₀ + T λ_meas,

.. math:: M \ddot q + C\dot q + G + f + d + J_Φ^T λ = τ + J_x^T F_t .

**Rigid** (``"unilateral"``). Where the tool touches (δ ≥ −:data:`TOUCH_GAP` and δ̇ ≥
−:data:`TOUCH_RATE`), λ is the multiplier of the bilateral constraint (with Baumgarte terms, as
:class:`~hybridctl.plant.rigid.RigidPlant`'s ``"kkt"``); where holding the tool would need a
pull (s λ > 0) or the tool is off or leaving the surface, λ = 0 and the arm flies free under its
unconstrained dynamics. After a step that ends inside the surface (δ > the correction tolerance)
q is projected back onto φ = 0, and an approaching normal velocity u = δ̇ > 0 is reversed by an
impulse along the step's normal in the kinetic-energy metric,

.. math:: v^+ = v − (1 + e)\, M^{-1} J_0^T Λ_0, \qquad Λ_0 = (J_Φ M^{-1} J_0^T)^{-1} J_Φ v,

with J_Φ = J_0 the normal of the step (its start), so that the normal speed along it becomes
−e times what it was (restitution e ∈ [0, 1]; e = 0 an inelastic impact that ends in contact)
and the kinetic energy changes by −(1 − e²)/2 · (J_0 v)² / (J_0 M⁻¹ J_0ᵀ), never positive (the
normal at the reached state differs by O(dt); the next steps' drift terms hold the rest). The
impulse (1 + e) Λ_0 is logged, and Λ/dt enters λ and the contact force of the step, as the
post-step correction of the bilateral plant does.

**Compliant** (``"spring-damper"``, ``"hunt-crossley"``): F_n = max(0, k δ + c δ̇) or
max(0, k δ + c δ δ̇) for δ > 0, else 0 (no pull on separation); the state is never corrected.

**Groove** (``"groove"``): the tool runs in a slot whose walls are springs on both sides,
F_n = k δ + c δ̇ for every δ (a pull where F_n < 0: the far wall), always in contact; the
friction cone is μ |F_n|. It is the compliant counterpart of the bilateral constraint (the
paper's λ_d = 10 sin t pushes and pulls).

**Friction** (μ > 0). Over the step dt the tangential slip velocity of the tool point is
u_t = J_t v − T u (J_t: the two tangent rows of J_x; T u the tangential velocity of the
surface's material under the point, zero for a surface at rest). With q̈₀ the frictionless
response and G = J_t A J_tᵀ the step's tangential compliance (A = M⁻¹ for the compliant contact; the
constrained response M⁻¹ − B S⁻¹ J M⁻¹ of the rigid one), the trial slip is
u* = J_t (v + dt q̈₀) − T u. The friction impulse p (2,) [N·s] is

- *stick*, p = −G⁻¹ u*, where ‖p‖ ≤ μ F_n dt: the point does not slip (u_t⁺ = 0);
- *slip* otherwise, p = −σ û with û = u*/‖u*‖ and σ = min(μ F_n dt, ‖u*‖ / ûᵀGû): Coulomb's
  force μ F_n against the slip, never more than what stops it along û.

Either way the friction's work over the step, pᵀ(u* + u_t⁺)/2, is ≤ 0: it only dissipates. F_t =
p/dt (world frame) enters q̈ through A J_xᵀ F_t and, for the rigid contact, λ through
−S⁻¹ J M⁻¹ J_xᵀ F_t. The cone is bounded by the frictionless solve's F_n (one pass, no
iteration between the normal and tangential forces).

Friction makes the plant depend on its step: it is built for one dt and a run at another dt is
refused. Like the rigid plant, the step is semi-implicit Euler.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, NamedTuple

import numpy as np
from numba import njit

from constraints import Constraint, SurfaceConstraint
from constraints.constraint import IMPULSE_DAMPING
from constraints.linalg import (
    MINIMUM_NORM_DAMPING,
    assign,
    damped_minimum_norm,
    impulse_projection,
    mm,
    mv,
    solve_small,
)
from hybridctl.controllers.base import Command
from hybridctl.exceptions import InvalidParameterError
from hybridctl.hooks import compiled_response
from hybridctl.plant.base import (
    CompiledPlant,
    ContactDescription,
    OneSided,
    Plant,
    PlantEvaluation,
    refuse_torque_rows,
)
from hybridctl.plant.friction import Friction
from hybridctl.plant.rigid import constrained_dynamics
from hybridctl.step_inputs import PlantInputs

__all__ = [
    "CONTACT_MODELS",
    "TOUCH_GAP",
    "TOUCH_RATE",
    "ContactDynamics",
    "ContactLaw",
    "ContactPlant",
    "contact_response",
    "friction_impulse",
]

CONTACT_MODELS = {"unilateral": 0, "spring-damper": 1, "hunt-crossley": 2, "groove": 3}
"""The contact models and their codes in :class:`ContactDynamics`."""

TOUCH_GAP = 1e-6
"""δ [m] from which a rigid contact counts as touching (−TOUCH_GAP ≤ δ)."""

TOUCH_RATE = 1e-6
"""δ̇ [m/s] below which (δ̇ < −TOUCH_RATE) a touching tool is leaving the surface."""

FRICTION_PASSES = 4
"""Passes of the rigid contact's friction between its cone and the normal force it changes
(the coupling is a few per cent, so the cone holds to ~1e-6 after four)."""


class ContactDynamics(NamedTuple):
    """The contact's settings, as its compiled form reads them."""

    model: int
    """:data:`CONTACT_MODELS` code."""
    side: float
    """s = ±1: the side of the surface the tool is on."""
    stiffness: float
    """k [N/m] (compliant)."""
    damping: float
    """c [N·s/m] (spring-damper) or [N·s/m²] (Hunt–Crossley)."""
    friction: float
    """Coulomb's μ [-]."""
    restitution: float
    """e [-] (rigid)."""
    dt: float
    """The step the friction impulse acts over [s]."""
    baumgarte: tuple[float, float]
    """(α, β) [1/s] of the rigid contact's drift terms."""
    force_damping: float
    """ε of the damped solve at rank loss."""


@njit(cache=True)
def _tangent_basis(n: np.ndarray) -> np.ndarray:
    """Two unit vectors (2, 3) orthogonal to the unit vector n and to each other."""
    helper = np.zeros(3)
    helper[np.argmin(np.abs(n))] = 1.0
    t1 = helper - (helper @ n) * n
    t1 /= np.sqrt(t1 @ t1)
    t2 = np.array(
        [n[1] * t1[2] - n[2] * t1[1], n[2] * t1[0] - n[0] * t1[2], n[0] * t1[1] - n[1] * t1[0]]
    )
    basis = np.empty((2, 3))
    assign(basis[0], t1)
    assign(basis[1], t2)
    return basis


@njit(cache=True)
def friction_impulse(u: np.ndarray, G: np.ndarray, bound: float) -> np.ndarray:
    """The friction impulse p (k,) [N·s] for the trial slip u (k,) [m/s], the tangential
    compliance G (k, k) [m/(N·s²)·s] and the cone's bound μ F_n dt [N·s] (module docstring):
    the stick impulse −G⁻¹u where it fits, else −σ û."""
    k = u.shape[0]
    scale = 0.0
    for i in range(k):
        scale = max(scale, G[i, i])
    stick = -solve_small(G, u, 1e-9 * scale + 1e-300)
    if np.sqrt(stick @ stick) <= bound:
        return stick
    speed = np.sqrt(u @ u)
    if speed == 0.0:
        return np.zeros(k)
    direction = u / speed
    stiffness = direction @ mv(G, direction)
    sigma = bound if stiffness <= 0.0 else min(bound, speed / stiffness)
    return -sigma * direction


@compiled_response(ContactDynamics)
@njit(cache=True, inline="always")
def contact_response(
    plant: ContactDynamics, inputs: PlantInputs
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
    """q̈, λ, τ, F_t and the contact flag (module docstring)."""
    s = plant.side
    M_inv, J = inputs.model.M_inv, inputs.model.J
    tau0 = inputs.tau0 if inputs.ideal else inputs.tau0 + mv(inputs.T, inputs.lam_measured)
    penetration = -s * inputs.model.phi[0]
    rate = -s * (J[0] @ inputs.v + inputs.model.phi_t[0])
    lam = np.zeros(1)
    contact = False
    rigid = plant.model == 0
    if rigid and penetration >= -TOUCH_GAP and rate >= -TOUCH_RATE:
        a, lam_rigid, tau = constrained_dynamics(
            inputs, tau0, inputs.ideal, False, plant.baumgarte, plant.force_damping
        )
        if s * lam_rigid[0] <= 0.0:  # a push: the contact holds
            lam, contact = lam_rigid, True
    if plant.model == 3:  # the groove: both ways, always touching
        lam[0] = -s * (plant.stiffness * penetration + plant.damping * rate)
        contact = True
    elif not rigid and penetration > 0.0:
        if plant.model == 1:
            push = plant.stiffness * penetration + plant.damping * rate
        else:
            push = penetration * (plant.stiffness + plant.damping * rate)
        lam[0] = -s * max(push, 0.0)
        contact = True
    if not (rigid and contact):
        tau = tau0 + mv(inputs.T, lam) if inputs.ideal else tau0.copy()
        rhs = tau - inputs.model.bias - inputs.friction - inputs.disturbance
        a = mv(M_inv, rhs - J[0] * lam[0])
    tangential = np.zeros(3)
    normal_force = abs(lam[0])
    if plant.friction > 0.0 and contact and normal_force > 0.0:
        gradient = inputs.model.normals[0]
        basis = _tangent_basis(gradient / np.sqrt(gradient @ gradient))
        Jt = mm(basis, inputs.model.point_jacobian)  # (2, nv)
        response = mm(M_inv, Jt.T.copy())  # M⁻¹ J_tᵀ (nv, 2)
        coupling = np.zeros((1, 2))  # ∂λ/∂p · dt: S⁻¹ J M⁻¹ J_tᵀ (rigid)
        if rigid:
            W = J.T.copy() - inputs.T if inputs.ideal else J.T.copy()
            B = mm(M_inv, W)
            S = mm(J, B)
            for c in range(2):
                assign(coupling[:, c], solve_small(S, mv(J, response[:, c]), 0.0))
            response = response - mm(B, coupling)
        trial = mv(Jt, inputs.v + plant.dt * a) - mv(basis, inputs.model.surface_velocity[0])
        G = mm(Jt, response)
        lam_frictionless = lam.copy()
        p = np.zeros(2)
        for _ in range(FRICTION_PASSES if rigid else 1):
            cone = max(-s * lam[0], 0.0) if plant.model != 3 else abs(lam[0])
            p = friction_impulse(trial, G, plant.friction * cone * plant.dt)
            lam = lam_frictionless + mv(coupling, p) / plant.dt
        for j in range(3):
            tangential[j] = (p[0] * basis[0, j] + p[1] * basis[1, j]) / plant.dt
        a = a + mv(response, p) / plant.dt
        if rigid and inputs.ideal:
            tau = tau + mv(inputs.T, lam - lam_frictionless)
    return a, lam, tau, tangential, contact


@dataclass(frozen=True)
class ContactLaw:
    """How the tool and the surface touch (module docstring): the normal force's model and its
    parameters, and Coulomb's friction.

    Attributes:
        model: ``"unilateral"`` (rigid), ``"spring-damper"``, ``"hunt-crossley"`` (one-sided
            and compliant) or ``"groove"`` (compliant both ways).
        stiffness: k [N/m] (compliant models; > 0 there).
        damping: c [N·s/m] (spring-damper, groove) or [N·s/m²] (Hunt–Crossley).
        friction_coefficient: Coulomb's μ ≥ 0 at the contact [-].
        restitution: e ∈ [0, 1] of an impact (rigid) [-].

    Raises:
        InvalidParameterError: an unknown model, or a parameter out of its range (named, with
            the range).
    """

    model: Literal["unilateral", "spring-damper", "hunt-crossley", "groove"] = "unilateral"
    stiffness: float = 0.0
    damping: float = 0.0
    friction_coefficient: float = 0.0
    restitution: float = 0.0

    def __post_init__(self) -> None:
        if self.model not in CONTACT_MODELS:
            raise InvalidParameterError(
                f"contact model {self.model!r} is not one of {', '.join(CONTACT_MODELS)}"
            )
        stiffness, damping = self.stiffness, self.damping
        friction_coefficient, restitution = self.friction_coefficient, self.restitution
        checks = (
            ("stiffness", stiffness, stiffness > 0 or self.model == "unilateral", "> 0 [N/m]"),
            ("damping", damping, damping >= 0, "≥ 0"),
            ("friction_coefficient", friction_coefficient, friction_coefficient >= 0, "≥ 0"),
            ("restitution", restitution, 0 <= restitution <= 1, "in [0, 1]"),
        )
        for name, value, admitted, expected in checks:
            if not (np.isfinite(value) and admitted):
                raise InvalidParameterError(f"contact {name} must be {expected}; got {value!r}")
            object.__setattr__(self, name, float(value))

    @property
    def rigid(self) -> bool:
        """Whether the contact is rigid (its state is corrected after each step)."""
        return self.model == "unilateral"

    @property
    def one_sided(self) -> bool:
        """Whether the contact only pushes (every model but the groove)."""
        return self.model != "groove"


class ContactPlant(Plant):
    """A surface that only pushes, rigid or compliant, or a compliant groove, with Coulomb
    friction (module docstring).

    Args:
        constraint: one surface (m = 1) on the tool point; its φ is the signed distance [m].
        side: s = ±1, the side of the surface the tool is on
            (:func:`hybridctl.world.sign.tool_sides`).
        law: the contact's model, stiffness, damping, friction and restitution
            (:class:`ContactLaw`).
        dt: the simulation step the plant is built for [s] (the friction impulse's).
        friction, disturbance: the joints' friction and d(t) (:class:`~hybridctl.plant.base.Plant`).
        baumgarte: (α, β) [1/s] of the rigid contact's drift terms.
        force_damping: ε of the damped solve at rank loss.

    Raises:
        UnsupportedConstraintRows: rows that are not a surface's (an orientation held with the
            surface: a pad that lets go would also tip onto its edge, not modelled).
        InvalidParameterError: a constraint that is not one surface, a side that is not ±1, or
            dt ≤ 0 (a :class:`ContactLaw` checks its own parameters).
    """

    kind = "contact"

    def __init__(
        self,
        constraint: Constraint,
        side: float,
        law: ContactLaw,
        dt: float,
        *,
        friction: Friction | None = None,
        disturbance: Any = None,
        baumgarte: tuple[float, float] = (20.0, 20.0),
        force_damping: float = 1e-12,
    ) -> None:
        super().__init__(constraint, friction, disturbance)
        refuse_torque_rows(
            constraint,
            "ContactPlant",
            "they are an orientation's (torques about the tool's axes), not a surface's "
            "normal, and a contact that can let go would have to let a pad tip onto its edge "
            "once the torque exceeds its normal force times its radius, which this plant "
            "does not model; use the bilateral world (the rigid plant holds them), or the "
            "compliant plant with pad_radius for a pad's rocking",
        )
        if not isinstance(constraint, SurfaceConstraint) or constraint.m != 1:
            raise InvalidParameterError(
                "a contact that can let go is simulated on one surface of the tool point (a "
                f"SurfaceConstraint with m = 1); got {type(constraint).__name__} with m = "
                f"{constraint.m} (more surfaces would need a complementarity solve)"
            )
        if side not in (-1.0, 1.0):
            raise InvalidParameterError(f"side must be +1 or -1; got {side!r}")
        if not (np.isfinite(dt) and dt > 0):
            raise InvalidParameterError(f"contact dt must be > 0 [s]; got {dt!r}")
        self.side, self.law, self.dt = float(side), law, float(dt)
        self.baumgarte = (float(baumgarte[0]), float(baumgarte[1]))
        self.force_damping = float(force_damping)

    @property
    def rigid(self) -> bool:
        """Whether the contact is rigid (its state is corrected after each step)."""
        return self.law.rigid

    @property
    def moving_surfaces(self) -> bool:  # type: ignore[override]
        """A compliant contact holds a moving surface; the rigid one's correction and impact
        are of a surface at rest."""
        return not self.law.rigid

    def contact_description(self) -> ContactDescription:
        """A push is λ of sign −s where the contact is one-sided (0 for the groove); the law's k
        and c (k = ∞ where rigid)."""
        law = self.law
        stiffness = float("inf") if law.rigid else law.stiffness
        push_sign = -self.side if law.one_sided else 0.0
        return ContactDescription(np.array([push_sign]), stiffness, law.damping)

    def _dynamics(self) -> ContactDynamics:
        law = self.law
        return ContactDynamics(
            CONTACT_MODELS[law.model],
            self.side,
            law.stiffness,
            law.damping,
            law.friction_coefficient,
            law.restitution,
            self.dt,
            self.baumgarte,
            self.force_damping,
        )

    def compiled_plant(self) -> CompiledPlant | None:
        friction = self._compiled_friction(ContactPlant)
        if friction is None:
            return None
        return CompiledPlant(
            self._dynamics(),
            friction,
            self.rigid,
            False,
            OneSided(self.law.one_sided, self.law.restitution, self.side),
        )

    def evaluate(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        command: Command,
        lam_measured: np.ndarray | None,
    ) -> PlantEvaluation:
        inputs, sigma_min, rank_deficient = self.plant_inputs(t, q, v, command, lam_measured)
        response = contact_response(self._dynamics(), inputs)
        return self.evaluation(inputs, response, sigma_min, rank_deficient)

    def check_step(self, dt: float, integrator: str) -> None:
        """The contact's forces are set-valued (a contact that starts and stops, friction that
        sticks): refuse RK4, and a step other than the friction impulse's."""
        if integrator != "semi-implicit-euler":
            raise InvalidParameterError(
                f"a contact that can let go is stepped by semi-implicit Euler; got integrator "
                f"{integrator!r}"
            )
        if self.law.friction_coefficient > 0 and abs(dt - self.dt) > 1e-12 * self.dt:
            raise InvalidParameterError(
                f"this contact's friction is built for dt = {self.dt:g} s; the run has "
                f"dt = {dt:g} s (build the plant with the run's step)"
            )

    def on(self, constraint: Constraint, friction: Friction | None) -> ContactPlant:
        return ContactPlant(
            constraint,
            self.side,
            self.law,
            self.dt,
            friction=friction,
            disturbance=self.disturbance,
            baumgarte=self.baumgarte,
            force_damping=self.force_damping,
        )

    def correct(
        self,
        q: np.ndarray,
        v: np.ndarray,
        J_step: np.ndarray,
        tolerance: float = 1e-9,
        velocity_tolerance: float = 1e-6,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The rigid contact's post-step correction (module docstring): a state inside the
        surface (δ > ``tolerance`` [m]) is projected onto it, and a velocity that approaches
        along the step's normal J_0 (on the surface: where δ̇ > ``velocity_tolerance`` [m/s])
        is reversed by the impact impulse. Returns q, v and the impulse (None where none)."""
        if not self.rigid:
            return q, v, None
        constraint, s = self.constraint, self.side
        terms = constraint.terms(q, v)
        phi, J = terms.phi, terms.J
        penetration, rate = -s * phi[0], -s * float(J[0] @ v)
        if penetration > tolerance:
            for _ in range(3):
                if np.abs(phi).max() <= tolerance:
                    break
                q = self.robot.integrate(q, -damped_minimum_norm(J, phi, MINIMUM_NORM_DAMPING))
                phi, J = constraint.phi_and_jacobian(q)  # type: ignore[attr-defined]
            else:
                if np.abs(phi).max() > tolerance:
                    q = constraint.project(q, tolerance=tolerance)
                    J = constraint.jacobian(q)
            terms = constraint.terms(q, v)  # the impact in the corrected state's metric
        elif penetration <= -tolerance or rate <= velocity_tolerance:
            return q, v, None
        if -s * float(J_step[0] @ v) <= 0.0:
            return q, v, None
        v_stop, impulse = impulse_projection(terms.M_inv, J_step, J_step, v, IMPULSE_DAMPING)
        scale = 1.0 + self.law.restitution
        return q, v + scale * (v_stop - v), scale * impulse

    def describe(self) -> dict[str, Any]:
        law = self.law
        return {
            **super().describe(),
            "model": law.model,
            "side": self.side,
            "dt": self.dt,
            "stiffness": law.stiffness,
            "damping": law.damping,
            "friction_coefficient": law.friction_coefficient,
            "restitution": law.restitution,
            "baumgarte": list(self.baumgarte),
        }
