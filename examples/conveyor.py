"""A UR5 wipes a circle at 10 N on a conveyor belt, a plane moving at 0.1 m/s along itself."""

# The belt is the table of ur5-plane carried by a Translation: the circle is drawn in the belt's
# own coordinates and moves with it (CarriedPathReference), the rigid plant holds the moving
# constraint Φ(q, t) = 0 with its time terms, and the run takes the object stepper (a moving
# surface has no compiled form). --fixed runs the same circle on the belt at rest.

from __future__ import annotations

import argparse
from typing import Any

import numpy as np
from _common import finish, parser

import robots
from constraints import MovingSurface, MovingSurfaceConstraint, Plane, SurfaceConstraint
from constraints.motion import Translation
from hybridctl import registry
from hybridctl.hardware import IdealForceSensor
from hybridctl.plant import JointFriction, RigidPlant
from hybridctl.references import CarriedPathReference, TaskSpaceReference, circle_path
from hybridctl.scenarios import Scenario
from hybridctl.scenarios.spec import task_space_claims

BELT_SPEED = 0.1
"""The belt's speed [m/s], along −y (its tangent)."""

BELT_START = 0.5
"""The belt starts from rest and reaches its speed in this time [s] (the arm starts at rest)."""

FORCE = 10.0
"""The belt pushes the tool with 10 N, up [N] (λ_d = −10 N: ∇φ points to the tool)."""

POSTURE = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
"""The redundancy target and IK start [rad] (ur5-plane's)."""

LAWS: dict[str, dict[str, Any]] = {
    "fnn-smc": {
        "k1": 20.0,
        "k_d": [40.0, 40.0, 20.0, 5.0, 5.0, 2.0],
        "switching": "boundary-layer",
    },
    "hybrid-rc": {},
}
"""The laws that take a moving surface, with their gains ([1/s], [N·m·s/rad]; hybrid-rc's are
sized for the arm and the run)."""


def conveyor(
    law: str = "fnn-smc", *, t_end: float = 3.0, moving: bool = True, rise: float = 0.0
) -> Scenario:
    """The conveyor scenario: ``law`` wipes a circle (r = 8 cm, 4 s per turn) drawn on the belt
    at 10 N for ``t_end`` [s], on the moving belt (at speed after 0.5 s; rising along its normal
    at ``rise`` [m/s] as well, a belt that also lifts its parts) or (``moving=False``) on the
    belt at rest."""
    arm = robots.load("ur5")
    belt = Plane([0.0, 0.0, 0.389], [0.0, 0.0, 1.0])  # m: ur5-plane's table top
    circle = circle_path([0.35, 0.11 + 0.5 * BELT_SPEED * t_end, 0.389], 0.08, [0, 0, 1], 4.0)
    options = {"t_end": t_end, "posture": POSTURE, "force_ramp": 0.5}
    if moving:
        surface = MovingSurface(belt, Translation([0.0, -BELT_SPEED, rise], ramp=BELT_START))
        constraint: SurfaceConstraint = MovingSurfaceConstraint(arm, surface, "tool0")
        reference: TaskSpaceReference = CarriedPathReference(constraint, circle, -FORCE, **options)
    else:
        constraint = SurfaceConstraint(arm, belt, "tool0")
        reference = TaskSpaceReference(constraint, circle, -FORCE, **options)
    plant = RigidPlant(constraint, JointFriction(viscous=0.5, coulomb=0.3))
    controller = registry.controller(law, constraint, reference, LAWS[law])
    sample = reference.at(0.0)
    bounds = {"t_from": min(1.0, 0.5 * t_end), "position_mm": 1.0, "force_N": 0.5, "phi_m": 1e-6}
    return Scenario(
        name=f"conveyor-{law}" if moving else f"conveyor-{law}-at-rest",
        description=(
            f"UR5 and {law}: a circle wiped at {FORCE:g} N on a belt moving at "
            f"{BELT_SPEED if moving else 0.0:g} m/s"
        ),
        constraint=constraint,
        plant=plant,
        controller=controller,
        q0=sample.q,
        v0=sample.v,
        t_end=t_end,
        dt=5e-4,
        sensor=IdealForceSensor(),
        claims=lambda result: task_space_claims(result, reference, constraint, bounds),
        settings={"belt_speed": BELT_SPEED if moving else 0.0, "law": law},
    )


def main() -> None:
    options: argparse.ArgumentParser = parser(__doc__, duration=3.0)
    options.add_argument("--law", choices=sorted(LAWS), default="fnn-smc")
    options.add_argument("--fixed", action="store_true", help="the belt at rest")
    options.add_argument("--rise", type=float, default=0.0, help="the belt's rise [m/s]")
    args = options.parse_args()
    finish(conveyor(args.law, t_end=args.duration, moving=not args.fixed, rise=args.rise), args)


if __name__ == "__main__":
    main()
