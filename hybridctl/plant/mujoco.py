r"""MuJoCo as an independent plant: the arm, its tool sphere and the surfaces simulated
by MuJoCo's own contact solver and integrator, logged in the project's conventions.

The model is built from the plant's constraint and friction by
:func:`~hybridctl.plant.mujoco_model.build_mjcf` (MuJoCo's import of the robot's URDF, never
Pinocchio's model; ``contact_at_centre``: the tool sphere touches a surface exactly when the
constrained point is on φ = 0) and compiled once; the MJCF text is kept for the run folder
(:meth:`MujocoPlant.write_model` writes ``plant.xml``, which runs in MuJoCo's own viewer with the
same inputs). A run is stepped by :class:`~hybridctl.simulation.mujoco_stepper.MujocoStepper`
with ``mj_step`` at the run's dt (a law's compiled form between the steps where it has one,
:mod:`hybridctl.simulation.mujoco_compiled_step`; the per-step arithmetic of both ways is the
kernels of :mod:`hybridctl.plant.mujoco_kernels`, which this class's methods call);
:meth:`MujocoPlant.evaluate` gives MuJoCo's continuous-time response at one state
(``mj_forward``), for checks.

What the log holds for step k, at the state (q_k, v_k) the step starts from:

- τ_k = τ₀ + T λ_meas, applied to the actuators (``ctrl``), λ_meas the previous step's force
  (MuJoCo's contact force is the output of its solver for the torque applied, so the ideal
  sensor's algebraic loop cannot be closed: an ideal sensor is read as the previous step's
  force, as a sampled sensor without noise or filter);
- d(t_k) applied through ``qfrc_applied`` as −d (eq. (1) has +d on the left);
- λ_k, the surfaces' normal contact forces of the step in the project's sign (below);
- f_k, MuJoCo's joint friction of the step: ``damping`` b, which MuJoCo's Euler integrates
  implicitly (its force is −b v_{k+1}), and the ``frictionloss`` constraint forces (dry
  friction, solved with the contact) — logged as f = b v_{k+1} − (frictionloss forces), with
  f on the left of eq. (1);
- Φ(q_k), σ_min(J_b) and the rank-loss flag from the plant's constraint at q_k.

**Contact sign.** Eq. (1) is M q̈ + C q̇ + G + f + d + J_Φᵀ λ = τ: the surface acts on the tool
with −λ ∇φ. MuJoCo's contact pushes the tool out of the surface's solid with a normal force
N ≥ 0 along the contact normal n (from the surface to the tool); its λ is the multiplier of
that force along ∇φ at the constrained point x,

.. math:: λ_i = −\frac{(N_i n_i) \cdot ∇φ_i(x)}{‖∇φ_i(x)‖^2}.

For a surface solid on φ < 0 (the default: ∇φ points out of the solid, towards the tool) a
push is **λ = −N ≤ 0** on the surface (‖∇φ‖ = 1 there); for a plane solid on φ > 0 it is
λ = +N. A MuJoCo contact can only push: a commanded λ_d of the other sign (the shipped surface
scenarios' λ_d > 0, the paper's λ_d = 10 sin t when it changes sign) cannot be tracked; the
tool leaves the surface and λ = 0.

**Self-check.** The rigid plant's self-check, ``SimulationResult.dynamics_residual``, re-derives
eq. (1) from a Pinocchio model; here MuJoCo's physics is its own, so the plant's self-check is
MuJoCo's: its forward–inverse consistency (``mjENBL_FWDINV``). At every step MuJoCo runs its
inverse dynamics at the acceleration its forward solver found and reports the discrepancies of
the joint forces (``solver_fwdinv[0]`` [N·m]) and of the constraint forces
(``solver_fwdinv[1]`` [N]): both vanish when the contact solver converged to the soft
constraint's exact solution. The stepper keeps their maxima and the number of steps where the
solver ran out of iterations (:class:`MujocoSelfCheck`), stated in :meth:`MujocoPlant.describe`.

**MuJoCo's warnings** go to this module's logger (:func:`route_warnings_to_logging`, installed
by every plant): MuJoCo's own handler would print them and append them to ``MUJOCO_LOG.TXT`` in
the current directory, a file nobody asked the library to write.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal, NamedTuple

import mujoco
import numpy as np

from constraints import Constraint, SurfaceConstraint
from hybridctl.controllers.base import Command
from hybridctl.plant.base import ContactDescription, Plant, PlantEvaluation
from hybridctl.plant.friction import JointFriction
from hybridctl.plant.mujoco_kernels import (
    MujocoPlantRecord,
    dry_friction_forces,
    normal_multipliers,
    surface_friction_force,
)
from hybridctl.plant.mujoco_memory import mujoco_memory
from hybridctl.plant.mujoco_model import (
    SLIP_VELOCITY,
    ContactGeoms,
    ContactParameters,
    MjcfOptions,
    MujocoModelError,
    StateMap,
    ToolContactForce,
    build_mjcf,
    compile_mjcf,
    contact_geoms,
    matched_contact,
    refuse_orientation_rows,
    state_map,
    tool_contact_force,
)

__all__ = [
    "MODEL_FILE",
    "SELF_CHECK",
    "MujocoPlant",
    "MujocoSelfCheck",
    "route_warnings_to_logging",
]

logger = logging.getLogger(__name__)

MODEL_FILE = "plant.xml"
"""Name of the MJCF file :meth:`MujocoPlant.write_model` writes into a run folder."""

SELF_CHECK = (
    "MuJoCo's forward-inverse consistency (mjENBL_FWDINV): at every step mj_inverse at the "
    "acceleration the forward solver found; max |qfrc discrepancy| [N·m] and max |efc force "
    "discrepancy| [N] over the run, and the steps where the solver ran out of iterations"
)
"""What the plant's self-check is (recorded in :meth:`MujocoPlant.describe`)."""

_BAD_STATE_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADCTRL,
)


def _log_warning(message: str) -> None:
    logger.warning("MuJoCo: %s", message)


def route_warnings_to_logging() -> None:
    """MuJoCo's warnings (``mju_warning``: a bad state, a full contact buffer …) to this
    module's logger as warnings, through the bindings' ``mujoco.set_mju_user_warning``, instead
    of MuJoCo's default handler, which prints them and appends them to ``MUJOCO_LOG.TXT`` in the
    current directory. A handler installed before (the user's own) is left in place. MuJoCo
    still counts every warning in ``MjData.warning``, which the stepper reads."""
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_log_warning)


class MujocoSelfCheck(NamedTuple):
    """MuJoCo's own consistency over a run (see the module docstring)."""

    steps: int
    """Steps checked."""
    qfrc_discrepancy: float
    """max over the steps of ``solver_fwdinv[0]``, forward vs inverse joint forces [N·m]."""
    efc_discrepancy: float
    """max over the steps of ``solver_fwdinv[1]``, forward vs inverse constraint forces [N]."""
    unconverged_steps: int
    """Steps where the constraint solver used all its iterations."""

    def passes(self, tolerance: float = 1e-6) -> bool:
        """Both discrepancies below ``tolerance`` and the solver converged at every step."""
        return (
            self.qfrc_discrepancy <= tolerance
            and self.efc_discrepancy <= tolerance
            and self.unconverged_steps == 0
        )

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable figures."""
        return {
            "steps": self.steps,
            "qfrc_discrepancy": self.qfrc_discrepancy,
            "efc_discrepancy": self.efc_discrepancy,
            "unconverged_steps": self.unconverged_steps,
        }


class MujocoPlant(Plant):
    """The constrained arm simulated by MuJoCo (see the module docstring).

    Args:
        constraint: a :class:`~constraints.SurfaceConstraint` (its robot, frame, offset and
            surfaces: planes, spheres, cylinders).
        friction: joint friction, mapped per joint to MuJoCo's ``damping`` (viscous b, exact)
            and ``frictionloss`` (Coulomb f_c, as MuJoCo's dry-friction constraint: the joint
            sticks below f_c instead of the project's smooth f_c tanh(q̇ / v_s)); none by
            default.
        disturbance: d(t) (nv,) [N·m], applied through ``qfrc_applied``; none by default.
        dt: MuJoCo's time step [s]; a run at another dt rebuilds the model at the run's dt
            (:meth:`prepare`), so that the plant's dt is always the run's.
        tool_radius: radius of the tool sphere [m].
        contact: MuJoCo's contact parameters (:class:`ContactParameters`' defaults if None).
        solid_sides: per surface, ``"negative"`` (solid on φ < 0, the default) or
            ``"positive"`` (planes only).
        cylinder_half_length: half-length of a cylinder's geom [m].
        self_check: run MuJoCo's forward–inverse comparison at every step (it costs an
            inverse-dynamics evaluation per step).
        spring: (k [N/m], c [N·s/m]) where the contact is matched to a world's spring-damper
            (:meth:`matched`); None for MuJoCo's own stiff contact.

    Raises:
        MujocoModelError: the constraint is not on surfaces, the friction is not a
            :class:`~hybridctl.plant.friction.JointFriction`, or the model cannot be built.
        UnsupportedSurface: a surface without MuJoCo geometry.
    """

    kind = "mujoco"

    def __init__(
        self,
        constraint: SurfaceConstraint,
        friction: JointFriction | None = None,
        disturbance: Any = None,
        *,
        dt: float = 1e-3,
        tool_radius: float = 0.005,
        contact: ContactParameters | None = None,
        solid_sides: Sequence[Literal["negative", "positive"]] | None = None,
        cylinder_half_length: float = 5.0,
        self_check: bool = True,
        spring: tuple[float, float] | None = None,
    ) -> None:
        refuse_orientation_rows(constraint)
        if not isinstance(constraint, SurfaceConstraint):
            raise MujocoModelError(
                f"a MujocoPlant needs a SurfaceConstraint (a point on planes, spheres or "
                f"cylinders); got {type(constraint).__name__}"
            )
        if constraint.time_dependent:
            raise MujocoModelError(
                "a MujocoPlant's surfaces are geoms at rest, and this constraint's surfaces move "
                "(a MovingSurfaceConstraint): use the rigid, the compliant or a compliant "
                "contact plant"
            )
        if friction is not None and type(friction) is not JointFriction:
            raise MujocoModelError(
                f"a MujocoPlant maps a JointFriction to MuJoCo's damping and frictionloss; "
                f"{type(friction).__name__} has no MuJoCo form"
            )
        route_warnings_to_logging()
        super().__init__(constraint, friction, disturbance)
        self.constraint: SurfaceConstraint = constraint
        self.contact = ContactParameters() if contact is None else contact
        self.mjcf_options = MjcfOptions(
            tool_radius=float(tool_radius),
            solid_sides=solid_sides,
            cylinder_half_length=float(cylinder_half_length),
            contact_at_centre=True,
        )
        """How the model is built (:func:`~hybridctl.plant.mujoco_model.build_mjcf`): always
        MuJoCo's Euler and the contact at the tool's centre."""
        self.self_check = bool(self_check)
        self.spring = spring
        self.last_check: MujocoSelfCheck | None = None
        """The self-check of the last run on this plant: set by its stepper at the run's last
        step, None from the start of a run until then (and before any run)."""
        self._dt = math.nan
        self._xml = ""
        self._build(dt)
        self._scratch: mujoco.MjData | None = None

    # ---------------------------------------------------------------------------- the model
    def _build(self, dt: float) -> None:
        xml = build_mjcf(
            self.robot,
            self.constraint.surfaces,
            dt=dt,
            frame=self.constraint.frame,
            offset=self.constraint.offset,
            contact=self.contact,
            friction=self.friction,
            options=self.mjcf_options,
        )
        model = compile_mjcf(xml)
        if self.self_check:
            model.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_FWDINV)
        self._xml, self._model, self._dt = xml, model, float(dt)
        self._map: StateMap = state_map(self.robot, model)
        self._geoms: ContactGeoms = contact_geoms(model)
        order = self._map.qvel_index
        self._actuator_order = self._map.v_index  # actuator i drives v index v_index[i]
        self._dof_of_v = np.empty(self.robot.nv, dtype=int)
        self._dof_of_v[self._map.v_index] = order
        self._damping = model.dof_damping[self._dof_of_v].copy()
        self._has_frictionloss = bool(model.dof_frictionloss.any())
        self._scratch = None

    def prepare(self, dt: float) -> mujoco.MjModel:
        """The compiled model at time step ``dt`` [s], rebuilt if the plant had another one."""
        dt = float(dt)
        if not (math.isfinite(dt) and dt > 0.0):
            raise MujocoModelError(f"dt must be a finite positive time step [s]; got {dt!r}")
        if dt != self._dt:
            logger.info(
                "MuJoCo plant: model rebuilt at the run's dt = %g s (was %g s)", dt, self._dt
            )
            self._build(dt)
        return self._model

    @property
    def model(self) -> mujoco.MjModel:
        """The compiled model (read it; a run's state lives in its own ``MjData``)."""
        return self._model

    @property
    def xml(self) -> str:
        """The MJCF text the model was compiled from."""
        return self._xml

    @property
    def dt(self) -> float:
        """MuJoCo's time step [s]."""
        return self._dt

    @property
    def mapping(self) -> StateMap:
        """Pinocchio's (q, v) ↔ MuJoCo's (qpos, qvel)."""
        return self._map

    @property
    def geoms(self) -> ContactGeoms:
        """Geom ids of the tool and the surfaces."""
        return self._geoms

    def on(self, constraint: Constraint, friction: JointFriction | None) -> MujocoPlant:
        """The same MuJoCo plant (contact, tool sphere, self-check, disturbance) built on
        another arm and constraint: the true world's (:mod:`hybridctl.world`)."""
        return MujocoPlant(
            constraint,  # type: ignore[arg-type]
            friction,
            self.disturbance,
            dt=self._dt,
            tool_radius=self.mjcf_options.tool_radius,
            contact=self.contact,
            solid_sides=self.mjcf_options.solid_sides,
            cylinder_half_length=self.mjcf_options.cylinder_half_length,
            self_check=self.self_check,
            spring=self.spring,
        )

    def matched(self, stiffness: float, damping: float, friction: float) -> MujocoPlant:
        """This plant with its contact matched to the spring-damper F = k δ + c δ̇ (stiffness
        [N/m], damping [N·s/m]) and Coulomb's μ of a world
        (:func:`~hybridctl.plant.mujoco_model.matched_contact`; A_diag from this model's inverse
        weight of the tool's body)."""
        tool_body = int(self._model.geom_bodyid[self._geoms.tool])
        diag_approx = float(self._model.body_invweight0[tool_body, 0])
        contact = matched_contact(stiffness, damping, friction, diag_approx)
        return self.with_contact(contact, (float(stiffness), float(damping)))

    def with_contact(
        self, contact: ContactParameters, spring: tuple[float, float] | None = None
    ) -> MujocoPlant:
        """This plant with other contact parameters (``spring``: the (k, c) they match)."""
        return MujocoPlant(
            self.constraint,
            self.friction,
            self.disturbance,
            dt=self._dt,
            tool_radius=self.mjcf_options.tool_radius,
            contact=contact,
            solid_sides=self.mjcf_options.solid_sides,
            cylinder_half_length=self.mjcf_options.cylinder_half_length,
            self_check=self.self_check,
            spring=spring,
        )

    def write_model(self, folder: str | Path) -> Path:
        """Write the MJCF text into ``folder`` as :data:`MODEL_FILE`; returns its path."""
        path = Path(folder) / MODEL_FILE
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self._xml)
        return path

    # ------------------------------------------------------------------ one state in MuJoCo
    def new_data(self, q: np.ndarray, v: np.ndarray) -> mujoco.MjData:
        """A fresh ``MjData`` (a run's state) at Pinocchio's (q (nq,), v (nv,))."""
        data = mujoco.MjData(self._model)
        data.qpos[:], data.qvel[:] = self._map.to_mujoco(q, v)
        return data

    def read_state(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio's (q (nq,), v (nv,)) of ``data``."""
        return self._map.from_mujoco(data.qpos, data.qvel)

    def apply(
        self,
        data: mujoco.MjData,
        tau: np.ndarray,
        disturbance: np.ndarray,
        surface_friction: np.ndarray | None = None,
    ) -> None:
        """τ (nv,) [N·m] to the actuators, and −d (nv,) [N·m] with the generalised surface
        friction J_xᵀ F_t (:meth:`surface_friction`) to ``qfrc_applied``."""
        data.ctrl[:] = tau[self._actuator_order]
        applied = -disturbance if surface_friction is None else surface_friction - disturbance
        data.qfrc_applied[self._dof_of_v] = applied

    def surface_friction(
        self, v: np.ndarray, terms: Any, normal_forces: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        r"""Coulomb's friction of the surfaces on the tool, applied by the library where the
        contact's ``surface_friction`` μ > 0 (MuJoCo's contact is then frictionless,
        :func:`~hybridctl.plant.mujoco_model.matched_contact`).

        For each surface i with normal force N_i n̂_i (of the last step, ``normal_forces``
        (m, 3) [N]) and the tool point's slip v_t = (I − n̂ n̂ᵀ) J_x v,

        .. math:: F_i = −μ N_i \, v_t / \max(‖v_t‖, v_s), \qquad
                  v_s = \max(v_{s,0},\; μ N_i\, dt\; \hat t^T J_x M^{-1} J_x^T \hat t),

        Coulomb's force against the slip, viscous below v_s. It is applied explicitly over the
        next step, so v_s keeps that damper's step number μ N_i dt / (v_s m_t) ≤ 1 on the
        tangent's effective mass m_t (v_{s,0} = :data:`~hybridctl.plant.mujoco_model.
        SLIP_VELOCITY`).

        Args:
            v: the velocity (nv,) [rad/s]; terms: the plant constraint's terms at the state
                (J_x, M⁻¹).

        Returns:
            (F (3,) [N], the force on the tool in the world frame; J_xᵀ F (nv,) [N·m]).
        """
        J_x = terms.point_jacobian
        if J_x is None:
            return np.zeros(3), np.zeros(self.robot.nv)
        return surface_friction_force(  # type: ignore[no-any-return]
            self.contact.surface_friction,
            self._dt,
            SLIP_VELOCITY,
            np.ascontiguousarray(v, dtype=float),
            np.ascontiguousarray(J_x, dtype=float),
            np.ascontiguousarray(terms.M_inv, dtype=float),
            np.ascontiguousarray(normal_forces, dtype=float),
        )

    def contact_force(self, data: mujoco.MjData, q: np.ndarray) -> np.ndarray:
        """λ (m,) [N] of the contact forces in ``data`` (after ``mj_forward`` or ``mj_step``), in
        the project's sign, at the constrained point of q (the module docstring's formula)."""
        reading = tool_contact_force(self._model, data, self._geoms)
        if not reading.contacts:
            return np.zeros(self.constraint.m)
        x = self.constraint.point(q)
        gradients = np.array([surface.gradient(x) for surface in self.constraint.surfaces])
        lam = np.zeros(self.constraint.m)
        normal_multipliers(reading.surface_normals, gradients.reshape(-1, 3), reading.contacts, lam)
        return lam

    def tool_force(self, data: mujoco.MjData) -> ToolContactForce:
        """The contact force of the surfaces on the tool in ``data`` (world frame, friction
        included; :func:`~hybridctl.plant.mujoco_model.tool_contact_force`)."""
        return tool_contact_force(self._model, data, self._geoms)

    def frictionloss_force(self, data: mujoco.MjData) -> np.ndarray:
        """MuJoCo's dry-friction (``frictionloss``) joint forces in ``data`` (nv,) [N·m], as
        generalised forces on the arm (they oppose the motion)."""
        force = np.zeros(self.robot.nv)
        if self._has_frictionloss:
            dry_friction_forces(
                data.efc_type,
                data.efc_id,
                data.efc_force,
                int(mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF),
                self._dof_of_v,
                force,
            )
        return force

    # ----------------------------------------------------------------------- plant protocol
    def evaluate(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        command: Command,
        lam_measured: np.ndarray | None,
    ) -> PlantEvaluation:
        """MuJoCo's continuous-time response at (t, q, v) (``mj_forward`` on a scratch
        ``MjData``): q̈, λ and the friction of the explicit forces (f = b v − frictionloss
        forces); the library's surface friction at this state's normal force (a second
        ``mj_forward``), in the contact force. A run is stepped by ``mj_step`` instead
        (:class:`~hybridctl.simulation.mujoco_stepper.MujocoStepper`).

        Args:
            lam_measured: the force the command's feedback uses; None (the ideal sensor) is
                read as zero, since MuJoCo cannot solve the algebraic force loop.
        """
        if self._scratch is None:
            self._scratch = mujoco.MjData(self._model)
        data = self._scratch
        data.qpos[:], data.qvel[:] = self._map.to_mujoco(q, v)
        m = self.constraint.m
        tau = command.applied_torque(np.zeros(m) if lam_measured is None else lam_measured)
        disturbance = np.asarray(self.disturbance(t), dtype=float)
        self.apply(data, tau, disturbance)
        mujoco.mj_forward(self._model, data)
        terms = self.constraint.terms(q, v)
        surface_force = np.zeros(3)
        if self.contact.surface_friction > 0.0:  # at the normal force of this state
            surface_force, generalised = self.surface_friction(
                v, terms, self.tool_force(data).surface_normals
            )
            self.apply(data, tau, disturbance, generalised)
            mujoco.mj_forward(self._model, data)
        a = data.qacc[self._dof_of_v].copy()
        friction = self._damping * v - self.frictionloss_force(data)
        info = self.constraint.nullspace_info(q, terms.J)
        reading = self.tool_force(data)
        return PlantEvaluation(
            a,
            self.contact_force(data, q),
            tau,
            friction,
            disturbance,
            terms.phi,
            info.sigma_min,
            bool(info.rank_deficient),
            reading.force + surface_force,
            reading.contacts > 0,
        )

    def step_friction(self, data: mujoco.MjData, v_next: np.ndarray) -> np.ndarray:
        """f (nv,) [N·m] of the step ``mj_step`` just took into v_next: b v_{k+1} (MuJoCo's
        Euler integrates damping implicitly) minus the frictionloss constraint forces."""
        return self._damping * v_next - self.frictionloss_force(data)

    @staticmethod
    def bad_state_warnings(data: mujoco.MjData) -> int:
        """How many times MuJoCo found a non-finite or huge qpos, qvel, qacc or ctrl in ``data``
        (it then resets the state, or zeroes the controls, so a run must stop there)."""
        return int(sum(data.warning[int(w)].number for w in _BAD_STATE_WARNINGS))

    def compiled_record(self, data: mujoco.MjData) -> MujocoPlantRecord | None:
        """This plant and a run's ``data`` as the compiled MuJoCo step reads them
        (:mod:`hybridctl.simulation.mujoco_compiled_step`); None where compiled code cannot
        read this MuJoCo's ``mjData`` (:func:`~hybridctl.plant.mujoco_memory.data_layout`)."""
        memory = mujoco_memory(self._model, data)
        if memory is None:
            return None
        mapping = self._map
        shares_state = (
            mapping.nq == mapping.nqpos == mapping.nv == mapping.nqvel
            and not mapping.continuous.any()
            and np.array_equal(mapping.q_index, mapping.qpos_index)
            and np.array_equal(mapping.v_index, mapping.qvel_index)
            and np.array_equal(np.sort(mapping.v_index), np.arange(mapping.nv))
        )
        return MujocoPlantRecord(
            memory,
            int(self._geoms.tool),
            np.array(self._geoms.surfaces, dtype=np.int64),
            np.asarray(self._actuator_order, dtype=np.int64),
            np.asarray(self._dof_of_v, dtype=np.int64),
            np.ascontiguousarray(self._damping, dtype=float),
            self._has_frictionloss,
            int(mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF),
            float(self.contact.surface_friction),
            float(SLIP_VELOCITY),
            self.self_check,
            int(self._model.opt.iterations),
            np.array([int(w) for w in _BAD_STATE_WARNINGS], dtype=np.int64),
            bool(shares_state),
            np.asarray(mapping.q_index, dtype=np.int64),
            np.asarray(mapping.v_index, dtype=np.int64),
            np.asarray(mapping.qpos_index, dtype=np.int64),
            np.asarray(mapping.qvel_index, dtype=np.int64),
            np.asarray(mapping.continuous, dtype=np.bool_),
        )

    def contact_description(self) -> ContactDescription:
        """One-sided on every surface (MuJoCo's contact only pushes): a push is λ of sign −s,
        s = +1 where the solid is on φ < 0; MuJoCo's soft constraint is far stiffer than the
        force loop's bandwidth, so it counts as rigid (k = ∞); its force reaches the controller
        one step late (``force_delay`` = 1); a contact matched to a world's spring-damper
        (:meth:`matched`) has its k and c."""
        sides = self.mjcf_options.sides(self.constraint.m)
        push = np.array([-1.0 if side == "negative" else 1.0 for side in sides])
        stiffness, damping = (float("inf"), 0.0) if self.spring is None else self.spring
        return ContactDescription(push, stiffness, damping, force_delay=1)

    def describe(self) -> dict[str, Any]:
        return {
            **super().describe(),
            "engine": f"MuJoCo {mujoco.__version__}",
            "dt": self._dt,
            "integrator": "Euler (semi-implicit; joint damping implicit)",
            "tool_radius": self.mjcf_options.tool_radius,
            "contact": self.contact.describe(),
            "matched_spring": None if self.spring is None else list(self.spring),
            "solid_sides": list(self.mjcf_options.sides(self.constraint.m)),
            "cylinder_half_length": self.mjcf_options.cylinder_half_length,
            "contact_at_centre": self.mjcf_options.contact_at_centre,
            "model_file": MODEL_FILE,
            "force_measurement": (
                "the previous step's MuJoCo contact force (an ideal sensor included: MuJoCo "
                "cannot solve the algebraic force loop)"
            ),
            "lambda_sign": "λ_i = −(N_i n_i)·∇φ_i/‖∇φ_i‖²: a push is λ < 0 on a surface solid "
            "on φ < 0",
            "friction_mapping": "viscous → damping (exact), Coulomb → frictionloss (dry friction)",
            "self_check": {
                "method": SELF_CHECK if self.self_check else "off",
                "last_run": None if self.last_check is None else self.last_check.describe(),
            },
        }
