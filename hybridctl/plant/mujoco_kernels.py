r"""The MuJoCo plant's per-step arithmetic, compiled: what :class:`~hybridctl.plant.mujoco.
MujocoPlant`'s object API computes and the compiled MuJoCo step
(:mod:`hybridctl.simulation.mujoco_compiled_step`) computes, once each.

- :func:`surface_friction_force`: the library's Coulomb friction of the surfaces on the tool,
  applied between ``mj_step`` calls (:meth:`~hybridctl.plant.mujoco.MujocoPlant.surface_friction`);
- :func:`normal_multipliers`: λ in the project's sign from MuJoCo's normal forces
  (:meth:`~hybridctl.plant.mujoco.MujocoPlant.contact_force`);
- :func:`dry_friction_forces`: MuJoCo's ``frictionloss`` joint forces from its constraint rows
  (:meth:`~hybridctl.plant.mujoco.MujocoPlant.frictionloss_force`);
- :func:`read_joints`: Pinocchio's (q, v) of MuJoCo's (qpos, qvel), for an arm whose
  coordinates are not MuJoCo's in the same order (:class:`~hybridctl.plant.mujoco_model.
  StateMap`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from hybridctl.plant.mujoco_memory import MujocoMemory

__all__ = [
    "MujocoPlantRecord",
    "dry_friction_forces",
    "normal_multipliers",
    "read_joints",
    "surface_friction_force",
]


class MujocoPlantRecord(NamedTuple):
    """A MuJoCo plant and one run's ``MjData`` as compiled code steps them
    (:meth:`~hybridctl.plant.mujoco.MujocoPlant.compiled_record`)."""

    memory: MujocoMemory
    """The run's ``MjData`` in place."""
    tool: int
    """The tool sphere's geom id."""
    surfaces: np.ndarray
    """Each surface's geom id (m,) int64."""
    actuator_order: np.ndarray
    """Actuator j drives Pinocchio's velocity index ``actuator_order[j]`` (nu,) int64."""
    dof_of_v: np.ndarray
    """MuJoCo's dof of each velocity index (nv,) int64."""
    damping: np.ndarray
    """MuJoCo's joint damping b per velocity index (nv,) [N·m·s/rad]."""
    dry_friction: bool
    """Whether a joint has ``frictionloss`` (dry-friction constraint rows)."""
    friction_row: int
    """``mjCNSTR_FRICTION_DOF``: the type of a dry-friction row."""
    surface_friction: float
    """The library's Coulomb μ on the surfaces (0: none)."""
    slip_velocity: float
    """v_{s,0} of that friction [m/s]."""
    self_check: bool
    """Whether MuJoCo's forward–inverse comparison runs (and is kept)."""
    iterations: int
    """The constraint solver's iteration limit."""
    bad_state_warnings: np.ndarray
    """The ``mjtWarning`` values of a non-finite or huge qpos, qvel, qacc or ctrl (int64)."""
    shares_state: bool
    """Whether Pinocchio's (q, v) are MuJoCo's (qpos, qvel), element for element."""
    q_index: np.ndarray
    """The :class:`~hybridctl.plant.mujoco_model.StateMap`, for an arm whose coordinates are
    not MuJoCo's: start of each joint in q (k,) int64."""
    v_index: np.ndarray
    """Index of each joint in v (k,) int64."""
    qpos_index: np.ndarray
    """In qpos (k,) int64."""
    qvel_index: np.ndarray
    """In qvel (k,) int64."""
    continuous: np.ndarray
    """Whether each joint is (cos θ, sin θ) in q (k,) bool."""


@njit(cache=True)
def surface_friction_force(
    mu: float,
    dt: float,
    slip_velocity: float,
    v: np.ndarray,
    J_x: np.ndarray,
    M_inv: np.ndarray,
    normal_forces: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    r"""Coulomb's friction of the surfaces on the tool point, for each surface i with normal
    force N_i n̂_i (``normal_forces`` (m, 3) [N]) and the point's slip
    v_t = (I − n̂ n̂ᵀ) J_x v,

    .. math:: F = −\sum_i μ N_i \, v_t / \max(‖v_t‖, v_s), \qquad
              v_s = \max(v_{s,0},\; μ N_i\, dt\; \hat t^T J_x M^{-1} J_x^T \hat t)

    (``slip_velocity`` = v_{s,0} [m/s]; see :meth:`~hybridctl.plant.mujoco.MujocoPlant.
    surface_friction`). Returns (F (3,) [N], world frame; J_xᵀ F (nv,) [N·m]); zeros where
    μ = 0."""
    nv = v.shape[0]
    force = np.zeros(3)
    generalised = np.zeros(nv)
    if mu <= 0.0:
        return force, generalised
    velocity = np.zeros(3)
    for row in range(3):
        for j in range(nv):
            velocity[row] += J_x[row, j] * v[j]
    slip = np.empty(3)
    row_of_t = np.empty(nv)
    for i in range(normal_forces.shape[0]):
        push = normal_forces[i]
        normal = np.sqrt(push[0] * push[0] + push[1] * push[1] + push[2] * push[2])
        if normal == 0.0:
            continue
        along = 0.0
        for row in range(3):
            along += push[row] / normal * velocity[row]
        for row in range(3):
            slip[row] = velocity[row] - push[row] / normal * along
        speed = np.sqrt(slip[0] * slip[0] + slip[1] * slip[1] + slip[2] * slip[2])
        if speed == 0.0:
            continue
        for j in range(nv):  # J_xᵀ t̂
            row_of_t[j] = 0.0
            for row in range(3):
                row_of_t[j] += slip[row] / speed * J_x[row, j]
        inverse_mass = 0.0
        for a in range(nv):
            for b in range(nv):
                inverse_mass += row_of_t[a] * M_inv[a, b] * row_of_t[b]
        slip_floor = max(slip_velocity, mu * normal * dt * inverse_mass)
        for row in range(3):
            force[row] -= mu * normal * slip[row] / max(speed, slip_floor)
    for j in range(nv):
        for row in range(3):
            generalised[j] += J_x[row, j] * force[row]
    return force, generalised


@njit(cache=True)
def normal_multipliers(
    surface_normals: np.ndarray, gradients: np.ndarray, contacts: int, lam: np.ndarray
) -> None:
    r"""λ (m,) [N] in the project's sign, into ``lam``, of the surfaces' normal forces on the
    tool (``surface_normals`` (m, 3) [N], N_i n_i) at the constrained point, where ∇φ_i is
    ``gradients[i]`` (m, 3): λ_i = −(N_i n_i)·∇φ_i / ‖∇φ_i‖²; zeros without a contact."""
    for i in range(lam.shape[0]):
        if contacts == 0:
            lam[i] = 0.0
            continue
        along, square = 0.0, 0.0
        for row in range(3):
            along += surface_normals[i, row] * gradients[i, row]
            square += gradients[i, row] * gradients[i, row]
        lam[i] = -along / square


@njit(cache=True)
def dry_friction_forces(
    row_types: np.ndarray,
    row_ids: np.ndarray,
    row_forces: np.ndarray,
    friction_row: int,
    dof_of_v: np.ndarray,
    out: np.ndarray,
) -> None:
    """MuJoCo's dry-friction joint forces (nv,) [N·m] in Pinocchio's velocity order, added
    into ``out``: the forces of the constraint rows of type ``friction_row``
    (``mjCNSTR_FRICTION_DOF``), summed on their dof (``dof_of_v[i]``: MuJoCo's dof of velocity
    index i)."""
    for i in range(dof_of_v.shape[0]):
        dof = dof_of_v[i]
        for row in range(row_types.shape[0]):
            if row_types[row] == friction_row and row_ids[row] == dof:
                out[i] += row_forces[row]


@njit(cache=True)
def read_joints(
    q_index: np.ndarray,
    v_index: np.ndarray,
    qpos_index: np.ndarray,
    qvel_index: np.ndarray,
    continuous: np.ndarray,
    qpos: np.ndarray,
    qvel: np.ndarray,
    q: np.ndarray,
    v: np.ndarray,
) -> None:
    """q, v ← Pinocchio's coordinates of MuJoCo's qpos, qvel, joint by joint (a continuous
    joint's angle θ as (cos θ, sin θ)); the arithmetic of
    :meth:`~hybridctl.plant.mujoco_model.StateMap.from_mujoco`."""
    for joint in range(q_index.shape[0]):
        theta = qpos[qpos_index[joint]]
        if continuous[joint]:
            q[q_index[joint]] = np.cos(theta)
            q[q_index[joint] + 1] = np.sin(theta)
        else:
            q[q_index[joint]] = theta
        v[v_index[joint]] = qvel[qvel_index[joint]]
