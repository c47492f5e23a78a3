"""Load any URDF arm from a file path and slide its end effector along a line on a plane at 5 N."""

from __future__ import annotations

import numpy as np
from _common import finish, parser, posture

import robots
from hybridctl.scenarios import build_scenario


def main() -> None:
    options = parser(__doc__, duration=5.0)
    options.add_argument("urdf", help="path of a .urdf file")
    options.add_argument(
        "--frame", default=None, help="end-effector frame (default: the tip of the longest chain)"
    )
    args = options.parse_args()
    arm = robots.load(args.urdf, ee_frame=args.frame)
    start = posture(arm, 0.5)  # rad or m: away from the straight, singular configuration
    x0 = arm.frame_position(start)
    up = -arm.gravity / np.linalg.norm(arm.gravity)  # a horizontal plane through x0 …
    J = arm.frame_jacobian(start)
    if np.linalg.norm(up @ J) < 1e-3:  # … unless the point cannot move vertically (planar arm)
        up = np.linalg.svd(J)[0][:, 0]
    along = np.eye(3)[int(np.argmin(np.abs(up)))]  # a direction on the plane …
    along = along - (along @ up) * up
    along /= np.linalg.norm(along)
    if np.linalg.norm(along @ J) < 1e-3:  # … in which the point can move (not across a planar arm)
        along = np.linalg.svd((np.eye(3) - np.outer(up, up)) @ J)[0][:, 0]
    if along @ (x0 - arm.frame_position(start, arm.joint_names[0])) > 0:
        along = -along  # the stroke goes from x0 towards the base: it stays within reach
    spec = {
        "name": f"{arm.name}-plane",
        "description": f"{arm.name} ({arm.nv} joints): '{arm.ee_frame}' slides on a plane",
        "robot": {"model": args.urdf, "ee_frame": arm.ee_frame},
        "constraint": {
            "surfaces": [{"kind": "plane", "point": x0.tolist(), "normal": up.tolist()}]
        },
        "reference": {
            "kind": "line",
            "start": x0.tolist(),  # m
            "end": (x0 + 0.06 * along).tolist(),
            "period": 4.0,  # m, s
            "force": 5.0,
            "posture": start.tolist(),  # N, rad
        },
        "controller": {
            "name": "fnn-smc",
            "k1": 20.0,  # 1/s; k_d [N·m·s/rad] and k_r [N·m] left out: sized from the arm's
            # inertia along the reference (hybridctl.controllers.sizing)
            "A_lambda": 100.0,  # -
            "gamma_w": 100.0,
            "gamma_c": 0.0,
            "gamma_b": 0.0,
            "centres": [-1.0, -0.5, 0.0, 0.5, 1.0],
            "width": 0.2,  # rad/s, (rad/s)²
            "switching": "boundary-layer",
            "boundary_layer": 0.02,  # rad/s
        },
        "plant": {"kind": "rigid", "formulation": "reduced"},
        "simulation": {"dt": 5e-4},  # s
        "claims": {"t_from": min(1.0, args.duration / 2)},
    }
    finish(build_scenario(spec, t_end=args.duration), args)


if __name__ == "__main__":
    main()
