"""Your own controller, compiled: a joint-space PD with the model's feed-forward on ur5-plane."""

# The law is a record (its gains), a kernel that the compiled step calls with the model's terms at
# the measured state (hybridctl.step_inputs.LawInputs), and a controller that builds the record;
# docs/controllers.md ("Your own compiled controller") explains each part.

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import numpy as np
from _common import finish, parser
from numba import njit

from hybridctl.controllers.base import CompiledController
from hybridctl.hooks import compiled_law
from hybridctl.scenarios import get_scenario


class JointPDLaw(NamedTuple):
    k_p: float  # ω² [1/s²]
    k_d: float  # 2ζω [1/s]


@compiled_law(JointPDLaw)
@njit(cache=True)
def joint_pd_command(law: JointPDLaw, memory: Any, inputs: Any) -> Any:
    """τ = M (k_p (q_d − q) + k_d (q̇_d − q̇)) + C q̇ + G + J_Φᵀ λ_d, and no force feedback."""
    a = law.k_p * (inputs.reference.q - inputs.q) + law.k_d * (inputs.reference.v - inputs.v)
    tau = inputs.model.M @ a + inputs.model.bias + inputs.model.J.T @ inputs.reference.lam
    return tau, np.zeros((tau.shape[0], inputs.lam.shape[0])), bool(np.isfinite(tau).all())


class JointPDController(CompiledController):
    name = "joint-pd"

    def __init__(self, constraint: Any, reference: Any, omega: float = 30.0) -> None:
        self.constraint, self.reference = constraint, reference
        self.omega = omega  # [rad/s], critically damped

    def law_record(self) -> JointPDLaw:
        return JointPDLaw(self.omega**2, 2.0 * self.omega)


def scenario(duration: float) -> Any:
    """ur5-plane with the joint PD in place of its own law."""
    base = get_scenario("ur5-plane", t_end=duration)
    controller = JointPDController(base.controller.constraint, base.controller.reference)
    return dataclasses.replace(base, controller=controller)


def main() -> None:
    args = parser(__doc__, duration=4.0).parse_args()
    finish(scenario(args.duration), args)


if __name__ == "__main__":
    main()
