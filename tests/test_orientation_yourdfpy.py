"""Orientation constraints held in a simulation, re-derived with yourdfpy's forward kinematics:
the pad of the UR5 flat on its table (the tool point on the plane, m = 1, and the tool's −z axis
along the normal, m = 2) on the rigid plant, checked on the logged q through the URDF alone, not
through Pinocchio or the constraint's own kernels (issue 26's goal: ≤ 1e-8 rad and ≤ 1e-9 m)."""

from __future__ import annotations

import numpy as np
import yourdfpy
from sine_reference import independent_sine

from constraints import AxisAlignment, CombinedConstraint, Plane, SurfaceConstraint
from hybridctl import simulate
from hybridctl.controllers import ComputedTorqueController
from hybridctl.plant import RigidPlant
from robots import load

TABLE_TOP = 0.389
"""The table's height [m] (ur5-plane's)."""


def test_a_pad_held_flat_on_the_table_is_flat_and_on_it_by_the_urdf_alone():
    arm = load("ur5")
    table = Plane([0.0, 0.0, TABLE_TOP], [0.0, 0.0, 1.0])
    pad = CombinedConstraint([SurfaceConstraint(arm, table), AxisAlignment(arm, None, "-z", table)])
    q = pad.project(np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0]))
    # a 10 N push, no torque about the held axes
    reference = independent_sine(pad, q, np.array([-10.0, 0.0, 0.0]))
    result = simulate(RigidPlant(pad), ComputedTorqueController(pad, reference), q, t_end=0.3,
                      dt=1e-3)  # fmt: skip
    urdf = yourdfpy.URDF.load(
        arm.source,
        load_meshes=False,
        build_collision_scene_graph=False,
        load_collision_meshes=False,
    )
    worst = np.zeros(2)  # |φ| [m], the pad axis's angle to the normal [rad]
    for q_k in result.q[::10]:
        urdf.update_cfg(dict(zip(arm.joint_names, arm.coordinates(q_k), strict=True)))
        tool = urdf.get_transform(frame_to=arm.ee_frame, frame_from=urdf.base_link)
        height, pad_axis = tool[2, 3] - TABLE_TOP, -tool[:3, 2]
        tilt = np.arctan2(np.linalg.norm(np.cross(pad_axis, table.normal)), pad_axis @ table.normal)
        worst = np.maximum(worst, [abs(height), tilt])
    assert worst[0] <= 1e-9 and worst[1] <= 1e-8, worst
    assert np.ptp(result.q, axis=0).max() > 0.01  # it moved, on the table and flat
