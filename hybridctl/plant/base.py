r"""The plant interface and the constrained-dynamics solve shared by the plants.

Every plant evaluates, at a state (t, q, v) and a :class:`~hybridctl.controllers.base.Command`,
the joint acceleration and the constraint force λ of

.. math:: M \ddot q + C \dot q + G + f(\dot q) + d(t) + J_Φ^T λ = τ,

λ in the paper's sign (``docs/design.md``): λ > 0 pushes Φ towards negative values.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from constraints import Constraint
from hybridctl.controllers.base import Command
from hybridctl.exceptions import InvalidParameterError
from hybridctl.hooks import friction_kernel
from hybridctl.plant.disturbance import NoDisturbance
from hybridctl.plant.friction import Friction, JointFriction
from hybridctl.step_inputs import PlantInputs, model_terms

__all__ = [
    "BILATERAL",
    "CompiledPlant",
    "ContactDescription",
    "OneSided",
    "Plant",
    "PlantEvaluation",
    "UnsupportedConstraintRows",
    "force_rows",
    "refuse_torque_rows",
    "torque_rows",
]


class UnsupportedConstraintRows(InvalidParameterError):
    """A plant (or a law) cannot hold some rows of a constraint (an orientation's, on a plant
    that models a surface's normal contact only): raised before the run.

    Attributes:
        component: what refuses (``ContactPlant``, ``CompliantPlant``, ``MujocoPlant``).
        constraint: the constraint's kind (``combined``, ``axis-alignment``, …).
        rows: the rows refused (indices into Φ).
        reason: why, and what would be accepted.
    """

    def __init__(self, component: str, constraint: str, rows: Any, reason: str) -> None:
        self.component = component
        self.constraint = constraint
        self.rows = tuple(int(i) for i in rows)
        self.reason = reason
        super().__init__(
            f"{component} cannot hold rows {list(self.rows)} of this {constraint} constraint: "
            f"{reason}"
        )


def force_rows(constraint: Constraint) -> np.ndarray:
    """The rows of a constraint whose λ is a force on a surface (int; all rows of a
    :class:`~constraints.SurfaceConstraint`), from :meth:`~constraints.Constraint.row_meanings`."""
    return _rows_of(constraint, "force")


def torque_rows(constraint: Constraint) -> np.ndarray:
    """The rows of a constraint whose λ is a torque about a frame's axis (an orientation's),
    from :meth:`~constraints.Constraint.row_meanings` (int)."""
    return _rows_of(constraint, "torque")


def refuse_torque_rows(
    constraint: Constraint,
    component: str,
    reason: str | Callable[[list[str]], str],
    error: type[UnsupportedConstraintRows] = UnsupportedConstraintRows,
) -> None:
    """Refuse a constraint with rows whose λ is a torque (:func:`torque_rows`), naming them.

    Args:
        constraint: the constraint to check.
        component: what refuses (``ContactPlant``, ``MujocoPlant``).
        reason: why, and what would be accepted; or a function of the refused rows' kinds
            (sorted, each once) that returns it.
        error: the :class:`UnsupportedConstraintRows` type to raise.

    Raises:
        UnsupportedConstraintRows: (``error``) the constraint has torque rows.
    """
    held = torque_rows(constraint).tolist()
    if held:
        if callable(reason):
            rows = constraint.row_meanings()
            reason = reason(sorted({rows[i].kind for i in held}))
        raise error(component, str(constraint.describe().get("kind")), held, reason)


def _rows_of(constraint: Constraint, quantity: str) -> np.ndarray:
    rows = constraint.row_meanings()
    return np.array([i for i, row in enumerate(rows) if row.quantity == quantity], dtype=int)


class OneSided(NamedTuple):
    """How the post-step correction treats a rigid contact that can let go."""

    active: bool
    """Whether the contact only pushes (else the correction is bilateral)."""
    restitution: float
    """e [-] of an impact."""
    side: float
    """s = ±1, the tool's side of the surface."""


BILATERAL = OneSided(False, 0.0, 1.0)
"""The correction of a bilateral constraint."""


class ContactDescription(NamedTuple):
    """What a plant's contact is along the normal, as a law that sizes its force loop on the
    contact that is simulated reads it (:mod:`hybridctl.controllers.contact_stability`)."""

    push_sign: np.ndarray
    """Per constraint (m,): the sign of λ that is a push where the contact only pushes (−s, s the
    tool's side), 0 where it holds both ways."""
    stiffness: float
    """k along the normal [N/m]; ``inf`` for a rigid contact."""
    damping: float
    """c along the normal [N·s/m] (0 for a rigid contact)."""
    force_delay: int = 0
    """Steps by which the plant's λ reaches even the ideal sensor late (0: solved with the
    command, the algebraic loop; 1 for MuJoCo, whose contact force is the previous step's)."""

    @property
    def one_sided(self) -> bool:
        """Whether some constraint only pushes."""
        return bool(np.any(self.push_sign != 0.0))

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable."""
        return {
            "push_sign": self.push_sign.tolist(),
            "stiffness": self.stiffness,
            "damping": self.damping,
            "force_delay": self.force_delay,
        }


class CompiledPlant(NamedTuple):
    """A plant's compiled form (see :func:`hybridctl.hooks.compiled_response`)."""

    dynamics: Any
    """The registered record of its dynamics."""
    friction: Any
    """Its joint friction's record (:func:`hybridctl.hooks.compiled_friction`)."""
    correction: bool
    """Whether the state is put back on the constraint after each step (:meth:`Plant.correct`)."""
    hold_independent: bool
    """Whether that correction moves only the dependent coordinates."""
    one_sided: OneSided = BILATERAL
    """How the correction treats a contact that can let go."""


class PlantEvaluation(NamedTuple):
    """The plant's response at one state."""

    a: np.ndarray
    """Joint acceleration q̈ (nv,) [rad/s²]."""
    lam: np.ndarray
    """Constraint force λ (m,) [N]."""
    tau: np.ndarray
    """Torque applied, τ₀ + T λ_meas (nv,) [N·m]."""
    friction: np.ndarray
    """f(q̇) (nv,) [N·m]."""
    disturbance: np.ndarray
    """d(t) (nv,) [N·m]."""
    phi: np.ndarray
    """Φ(q) (m,)."""
    sigma_min: float
    """σ_min(J_b), the conditioning of the constraint Jacobian (see constraints.nullspace)."""
    rank_deficient: bool
    """True where J_Φ has lost rank (λ is then the regularised solution)."""
    contact_force: np.ndarray
    """The force of the surfaces on the constrained point, −Σ λ_i ∇φ_i + F_t, in the world
    frame (3,) [N], friction included (zeros for a constraint without a point)."""
    in_contact: bool
    """Whether the surface touches the tool (always True for a bilateral constraint)."""


class Plant(ABC):
    """A constrained arm under friction and disturbance.

    Args:
        constraint: the constraint the arm is held on.
        friction: joint friction f(q̇) (nv,) [N·m], a callable; none by default. It runs
            compiled where its ``parameters(nv)`` returns a record linked to a kernel by
            :func:`hybridctl.hooks.compiled_friction` (as :class:`~hybridctl.plant.friction.
            JointFriction`'s does), else through ``friction(v)`` on the object path.
        disturbance: d(t), a callable returning (nv,) [N·m]; none by default.
    """

    kind: str = "plant"

    moving_surfaces: bool = False
    """Whether the plant holds a surface that moves (its dynamics read ∂Φ/∂t and the surfaces'
    material velocity of :class:`~hybridctl.step_inputs.PlantInputs`)."""

    def __init__(
        self,
        constraint: Constraint,
        friction: Friction | None = None,
        disturbance: Any = None,
    ) -> None:
        self.constraint = constraint
        self.robot = constraint.robot
        self.friction = JointFriction() if friction is None else friction
        self.disturbance = NoDisturbance(self.robot.nv) if disturbance is None else disturbance

    def contact_description(self) -> ContactDescription:
        """The contact along the normal: rigid and bilateral (the default)."""
        return ContactDescription(np.zeros(self.constraint.m), float("inf"), 0.0)

    def compiled_plant(self) -> CompiledPlant | None:
        """The plant's compiled form, or None where it has none (a friction without a compiled
        record, or a subclass that overrides :meth:`evaluate`); the default has none."""
        return None

    def _compiled_friction(self, owner: type) -> Any:
        """The friction's compiled record where this plant is ``owner``'s arithmetic and the
        friction has one: ``friction.parameters(nv)``, a record whose kernel is linked by
        :func:`hybridctl.hooks.compiled_friction`; else None (the object path, which calls
        ``friction(v)``)."""
        parameters = getattr(self.friction, "parameters", None)
        if type(self).evaluate is not owner.evaluate or not callable(parameters):  # type: ignore[attr-defined]
            return None
        record = parameters(self.robot.nv)
        try:
            friction_kernel(type(record))
        except KeyError:
            return None
        return record

    def plant_inputs(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        command: Command,
        lam_measured: np.ndarray | None,
    ) -> tuple[PlantInputs, float, bool]:
        """The :class:`~hybridctl.step_inputs.PlantInputs` of the compiled dynamics at (t, q, v),
        with σ_min(J_b) and the rank-loss flag (a time-dependent constraint evaluated at t)."""
        constraint = self.constraint
        constraint.set_time(t)
        model, info = model_terms(constraint, q, v)
        m, nv = constraint.m, self.robot.nv
        T = command.force_feedback
        return (
            PlantInputs(
                model,
                v,
                command.tau,
                np.zeros((nv, m)) if T is None else T,
                np.zeros(m) if lam_measured is None else lam_measured,
                lam_measured is None,
                self.friction(v),
                np.asarray(self.disturbance(t), dtype=float),
            ),
            info.sigma_min,
            bool(info.rank_deficient),
        )

    @staticmethod
    def evaluation(
        inputs: PlantInputs,
        response: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool],
        sigma_min: float,
        rank_deficient: bool,
    ) -> PlantEvaluation:
        """The :class:`PlantEvaluation` of a compiled response (q̈, λ, τ, F_t, contact) at
        ``inputs``, with the contact force −Σ λ_i ∇φ_i + F_t."""
        a, lam, tau, tangential, contact = response
        return PlantEvaluation(
            a,
            lam,
            tau,
            inputs.friction,
            inputs.disturbance,
            inputs.model.phi,
            sigma_min,
            rank_deficient,
            tangential - inputs.model.normals.T @ lam,
            bool(contact),
        )

    @abstractmethod
    def evaluate(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        command: Command,
        lam_measured: np.ndarray | None,
    ) -> PlantEvaluation:
        """q̈ and λ at (t, q, v).

        Args:
            lam_measured: the force the controller's feedback uses; None for the ideal sensor,
                in which case the command's force feedback and λ are solved together.
        """

    def check_step(self, dt: float, integrator: str) -> None:  # noqa: B027 - any step by default
        """Refuse a step or an integrator this plant cannot take (before the run); any by
        default."""

    def on(self, constraint: Constraint, friction: Friction | None) -> Plant:
        """The same plant (same settings and disturbance) holding another arm on another
        constraint: the true world's (:mod:`hybridctl.world`)."""
        raise InvalidParameterError(
            f"a {type(self).__name__} cannot be moved onto another arm or surface"
        )

    def correct(
        self, q: np.ndarray, v: np.ndarray, J_step: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Post-step correction of the state; none by default.

        Args:
            q, v: the state the step reached.
            J_step: J_Φ at the start of the step (m, nv): the normals the step's constraint
                force acted along, and so those of a correcting impulse.

        Returns:
            q, v and the constraint impulse Λ (m,) [N·s] the correction applied (None if none):
            the simulation adds Λ/dt to the step's logged λ, so that the logged signals satisfy
            the equation of motion with the velocity change the correction made.
        """
        return q, v, None

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description of the plant."""
        return {
            "kind": self.kind,
            "friction": self.friction.describe(),
            "disturbance": getattr(self.disturbance, "describe", lambda: repr(self.disturbance))(),
        }
