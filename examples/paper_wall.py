"""The paper's planar 2-link arm with its tip on the wall x = 0, under the FNN sliding-mode law."""

from __future__ import annotations

import numpy as np
from _common import finish, parser

import robots
from constraints import Plane, SurfaceConstraint
from hybridctl.controllers import FNNSlidingModeController, FNNSMCGains
from hybridctl.hardware import IdealForceSensor
from hybridctl.plant import JointFriction, PaperDisturbance, RigidPlant
from hybridctl.references import PaperReference
from hybridctl.scenarios import Scenario, paper_claims


def main() -> None:
    args = parser(__doc__, duration=10.0).parse_args()
    arm = robots.load("paper_2link")
    wall = SurfaceConstraint(
        arm,
        Plane(point=[0.0, 0.0, 0.0], normal=[1.0, 0.0, 0.0]),  # the wall x = 0 [m]
        independent_joints=["joint1"],
        branch_hint=[1.0, -2.0],  # the start q = (0, π) is where two branches cross
    )
    gains = FNNSMCGains(
        k1=10.0,  # 1/s
        k_d=(200.0, 80.0),  # N·m·s/rad
        k_r=(20.0, 10.0),  # N·m
        A_lambda=10.0,  # -
        gamma_w=5000.0,  # N·m/(rad/s)/s
        gamma_c=50.0,  # (rad/s)/(N·m)/s
        gamma_b=50.0,  # (rad/s)²/(N·m)/s
    )
    scenario = Scenario(
        name="paper-example",
        description=__doc__,
        constraint=wall,
        plant=RigidPlant(
            wall,
            JointFriction(viscous=0.5, coulomb=0.3),  # N·m·s/rad, N·m
            PaperDisturbance(),  # [3 sin 4πt, 2 sin 5πt] N·m
            formulation="reduced",
        ),
        controller=FNNSlidingModeController(wall, PaperReference(), gains),
        q0=np.array([0.0, np.pi]),  # rad
        v0=None,
        t_end=args.duration,
        dt=1e-4,  # s
        sensor=IdealForceSensor(),
        claims=paper_claims,
        rank_loss_window=0.1,  # m/rad
    )
    finish(scenario, args)


if __name__ == "__main__":
    main()
