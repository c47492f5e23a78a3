"""A UR5 runs a circle on a surface of your own: a saddle z = z0 + c (x² − y²), in plain Python."""

from __future__ import annotations

import numpy as np
from _common import finish, parser

from constraints import ImplicitSurface
from hybridctl.scenarios import SCENARIO_FILES, build_scenario, load_spec

CENTER = np.array([0.35, 0.11, 0.389])  # m: the saddle point
CURVATURE = 2.0  # 1/m


def saddle(x: np.ndarray) -> float:
    """φ(x) = z − z0 − c ((x − x0)² − (y − y0)²) [m]; its Hessian comes by finite differences."""
    d = x - CENTER
    return float(d[2] - CURVATURE * (d[0] ** 2 - d[1] ** 2))


def saddle_gradient(x: np.ndarray) -> np.ndarray:
    d = x - CENTER
    return np.array([-2.0 * CURVATURE * d[0], 2.0 * CURVATURE * d[1], 1.0])


def main() -> None:
    args = parser(__doc__, duration=10.0).parse_args()
    spec = load_spec(SCENARIO_FILES["ur5-plane"])  # gains with units are in the file
    spec["name"] = "custom-saddle"
    spec["description"] = __doc__
    spec["constraint"]["surfaces"] = [
        ImplicitSurface(
            saddle,
            saddle_gradient,
            name="saddle",
            bounds=(
                CENTER - 0.15 * np.array([1.0, 1.0, 1 / 3]),
                CENTER + 0.15 * np.array([1.0, 1.0, 1 / 3]),
            ),
        )
    ]
    spec["reference"]["center"] = CENTER.tolist()
    spec["reference"]["normal"] = [0.0, 0.0, 1.0]
    spec["claims"] = {"t_from": 1.0, "position_mm": 2.0, "force_N": 1.0, "phi_m": 1e-6}
    finish(build_scenario(spec, t_end=args.duration), args)


if __name__ == "__main__":
    main()
