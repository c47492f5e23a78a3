"""The controller interface: ``command = controller(t, state)``."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from hybridctl.exceptions import SimulationDiverged
from hybridctl.hooks import law_kernel
from hybridctl.references import ReferenceTable
from hybridctl.step_inputs import LawInputs, model_terms

if TYPE_CHECKING:
    from hybridctl.references import ReferenceSample

__all__ = [
    "NO_MEMORY",
    "Command",
    "CompiledController",
    "CompiledLaw",
    "Controller",
    "ControllerInput",
]

NO_MEMORY = np.zeros(0)
"""The memory of a law without state."""


class CompiledLaw(NamedTuple):
    """A controller's compiled form: its record and its mutable state record (see
    :func:`hybridctl.hooks.compiled_law`)."""

    law: Any
    """The fixed part (gains, indices), a registered NamedTuple."""
    memory: Any
    """The adaptive state, a NamedTuple of arrays updated in place."""


class ControllerInput(NamedTuple):
    """What a controller reads at time t."""

    q: np.ndarray
    """Measured configuration (nq,)."""
    v: np.ndarray
    """Measured velocity (nv,) [rad/s]."""
    lam: np.ndarray
    """Constraint force λ of the previous step (m,) [N] (zero before the first step)."""


class Command(NamedTuple):
    r"""A torque command that may depend affinely on the measured constraint force.

    The torque applied is :math:`τ = τ_0 + T\,λ_{meas}`. With the ideal sensor the plant solves
    λ and this τ together (the algebraic force loop of the paper, docs/paper-notes.md item 4);
    with the sampled sensor λ_meas is the last step's (filtered, noisy) force.
    """

    tau: np.ndarray
    """τ₀ (nv,) [N·m]: the torque at λ_meas = 0."""
    force_feedback: np.ndarray | None = None
    """T (nv, m): how the torque depends on λ_meas; None for a law without force feedback."""
    q_desired: np.ndarray | None = None
    """Desired configuration (nq,), logged."""
    v_desired: np.ndarray | None = None
    """Desired velocity (nv,), logged."""
    lam_desired: np.ndarray | None = None
    """Desired constraint force (m,) [N], logged."""

    def applied_torque(self, lam_measured: np.ndarray) -> np.ndarray:
        """τ₀ + T λ_meas (nv,)."""
        if self.force_feedback is None:
            return self.tau
        return self.tau + self.force_feedback @ lam_measured


class Controller(ABC):
    """A feedback law. Subclasses implement :meth:`compute`; adaptive state lives in the object.

    The controller is called once per control instant at increasing times; adaptive laws
    integrate their rates from one call to the next (explicit Euler over the elapsed time).

    A law with a compiled form returns it from :meth:`compiled_law`; the simulation then takes
    each step in compiled code, with the same arithmetic :meth:`compute` runs. A law without one
    (a user's own, or a subclass that overrides :meth:`compute`) runs through :meth:`compute`.
    """

    name: str = "controller"
    constraint: Any = None
    """The controller's model of the constraint (None for a law that has none)."""
    reference: Any = None
    """The controller's reference (None for a law that has none)."""
    task_space: bool = False
    """Whether the law commands the tool point through J_x⁺ (a kinematic singularity of the
    point then leaves it without authority)."""
    closes_force_loop: bool = False
    """Whether the law feeds the measured constraint force back (then a sampled sensor closes
    a loop whose stability depends on its delay)."""
    moving_surfaces: bool = False
    """Whether the law takes a time-dependent constraint (a surface that moves): its model's
    time terms (J̇_Φ v with them, ∂Φ/∂t) and a reference carried by the surface
    (docs/moving-surfaces.md); a run refuses a moving surface to a law without it. Every law of
    the library does (:class:`CompiledController`); a Python law of one's own says so."""

    @abstractmethod
    def compute(self, t: float, state: ControllerInput) -> Command:
        """The command at time t [s] for the measured state."""

    def __call__(self, t: float, state: ControllerInput) -> Command:
        return self.compute(t, state)

    def reset(self) -> None:  # noqa: B027 - stateless controllers have nothing to reset
        """Return to the initial adaptive state (every run starts here)."""

    def prepare_run(  # noqa: B027 - a law without run-sized gains has nothing to prepare
        self,
        *,
        dt: float,
        control_period: int,
        sensor: Any,
        timing: Any = None,
        contact: Any = None,
    ) -> None:
        """Size the gains that depend on the run, before its first step (the default: none).

        :func:`hybridctl.simulate` calls it once per run, before the gains are checked and the
        compiled law is taken; a law whose defaults follow the control period or the force
        loop's delay (:func:`hybridctl.controllers.sizing.size_for_run`) fills them here. Gains
        the user gave are never changed. The gains stay those of the last run prepared.

        Args:
            dt: the simulation step [s].
            control_period: T_c in simulation steps (T_c = ``control_period`` · dt [s]).
            sensor: the run's force sensor.
            timing: the run's :class:`~hybridctl.hardware.timing.ControlTiming`.
            contact: the plant's :class:`~hybridctl.plant.base.ContactDescription` (None: a
                rigid bilateral constraint).
        """

    def compiled_law(self) -> CompiledLaw | None:
        """The law's compiled form, or None where it has none (the default)."""
        return None

    def learned_output(self) -> np.ndarray:
        """The torque the law's FNN added at its last control call (p,) [N·m]: to Lᵀτ for
        ``fnn-smc-sampled`` (k,), to τ for the paper's FNN laws (nv,); empty for a law without
        one (the default). The run logs it (``SimulationResult.learned``); a law's description
        says which model the FNN completes (``"model"``: ``"nominal"``, or ``"none"`` for a law
        without a model term)."""
        return np.zeros(0)

    def _overrides_compute(self, owner: type) -> bool:
        """Whether a subclass replaced ``owner``'s arithmetic (then its compiled form, which
        is ``owner``'s, does not describe it)."""
        return type(self).compute is not owner.compute  # type: ignore[attr-defined]

    def reference_table(self, times: np.ndarray, nq: int, nv: int) -> ReferenceTable:
        """The reference on a run's time grid, as the compiled step reads it: the reference's
        own samples (a task-space law adds x_d, ẋ_d, ẍ_d)."""
        return self.reference.sample(times, nq, nv)

    def reference_sample(self, t: float) -> ReferenceSample:
        """The reference at t [s], as :meth:`compute` reads it (the row of
        :meth:`reference_table` at t)."""
        return self.reference.at(t)  # type: ignore[no-any-return]

    def law_inputs(self, t: float, state: ControllerInput, reference: ReferenceSample) -> LawInputs:
        """The :class:`~hybridctl.step_inputs.LawInputs` of the compiled law at (t, state): this
        controller's own constraint model evaluated at the measured state, and the reference."""
        constraint = self.constraint
        constraint.set_time(t)  # a time-dependent model is evaluated at t
        nq, nv = constraint.robot.nq, constraint.robot.nv
        unknown = np.full(3, np.nan)
        row = ReferenceTable(
            reference.q_a,
            reference.v_a,
            reference.a_a,
            reference.lam,
            np.full(nq, np.nan) if reference.q is None else reference.q,
            np.full(nv, np.nan) if reference.v is None else reference.v,
            unknown if reference.x is None else reference.x,
            unknown if reference.xdot is None else reference.xdot,
            unknown if reference.xddot is None else reference.xddot,
        )
        model = model_terms(constraint, state.q, state.v)[0]
        return LawInputs(float(t), state.q, state.v, np.asarray(state.lam, dtype=float), model, row)

    def command_from(
        self, kernel: Any, law: Any, memory: Any, t: float, state: ControllerInput
    ) -> Command:
        """The object API's command: the compiled law ``kernel(law, memory, inputs)`` (the one
        the compiled step calls) at (t, state) with :meth:`law_inputs` and the reference of
        :meth:`reference_sample`.

        Raises:
            SimulationDiverged: the law's adaptive state became non-finite.
        """
        if self.constraint is not None:
            self.constraint.set_time(t)
        reference = self.reference_sample(t)
        tau, force_feedback, finite = kernel(law, memory, self.law_inputs(t, state, reference))
        if not finite:
            raise self.diverged(t)
        return Command(tau, force_feedback, reference.q, reference.v, reference.lam)

    @staticmethod
    def diverged(t: float, step: int = -1) -> SimulationDiverged:
        """The error of a law whose adaptive state became non-finite at t [s]."""
        return SimulationDiverged(
            f"the controller's adaptive state became non-finite at t = {t:.4f} s: its "
            "adaptation gains are too high for the step (reduce γ_w, γ_c, γ_b or dt)",
            time=t,
            step=step,
        )

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description (name, gains) for result metadata."""
        return {"name": self.name}


class CompiledController(Controller):
    """A law with a compiled form: :meth:`law_record` describes it, :meth:`law_memory` holds its
    state, and the kernel that :func:`hybridctl.hooks.compiled_law` linked to the record's type
    computes its command, on the compiled stepper and in :meth:`compute` alike. A subclass that
    overrides :meth:`compute` runs through the object API instead (its arithmetic is then no
    longer the kernel's)."""

    moving_surfaces = True  # its kernel reads the model terms, the time terms among them

    @abstractmethod
    def law_record(self) -> Any:
        """The law's record: its gains and indices, a NamedTuple whose type names its kernel."""

    def law_memory(self) -> Any:
        """The law's mutable state record (:data:`NO_MEMORY` by default: no state)."""
        return NO_MEMORY

    def compiled_law(self) -> CompiledLaw | None:
        if type(self).compute is not CompiledController.compute:
            return None
        return CompiledLaw(self.law_record(), self.law_memory())

    def compute(self, t: float, state: ControllerInput) -> Command:
        record = self.law_record()
        kernel = law_kernel(type(record))
        return self.command_from(kernel, record, self.law_memory(), t, state)
