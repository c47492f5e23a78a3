"""A peer figure for the closed-loop step: MuJoCo + a Python sliding-mode law on the paper's arm.

Run: ``python benchmarks/mujoco_peer.py [--steps N]``. Prints µs per step (best of 3 runs).

The peer is the one issue 15 describes: the paper's arm (``robots.load("paper_2link")`` through
:func:`hybridctl.plant.mujoco_model.build_mjcf`: two hinges, point masses of 1 kg at the link
tips, l = 1 m, gravity −9.8 m/s² along y), its wall as a joint equality q2 = π − 2 q1
(``<equality><joint joint1="joint2" joint2="joint1" polycoef="π −2 0 0 0"/>``, MuJoCo's default
solref), the law computed in Python with numpy each step, and ``mj_step`` at dt = 1e-4 s:

.. math::

    e = q_1 − \\sin t, \\quad σ = \\dot q − L(\\cos t − k_1 e), \\quad
    τ = −k_d σ − k_r \\operatorname{sign}(σ) + J_Φ^T λ_d, \\quad λ_d = 10 \\sin t,

with L = (1, −2), J_Φ = ∂x_tip/∂q and the paper's gains k1 = 10 1/s, k_d = diag(200, 80)
N·m·s/rad, k_r = diag(20, 10) N·m. A step is: read qpos and qvel, compute τ, write ctrl,
``mj_step``. ``benchmarks/bench_steps.py`` may import :func:`mujoco_peer_us_per_step`.
"""

from __future__ import annotations

import argparse
import math
import time
import xml.etree.ElementTree as ET
from typing import Any

import numpy as np

import robots

DT = 1e-4
"""MuJoCo's time step [s]."""
K1 = 10.0
"""Sliding-surface slope [1/s]."""
K_D = np.array([200.0, 80.0])
"""Damping on σ [N·m·s/rad]."""
K_R = np.array([20.0, 10.0])
"""Switching gain [N·m]."""
L = np.array([1.0, -2.0])
"""Tangent basis of the wall q2 = π − 2 q1."""
FORCE_AMPLITUDE = 10.0
"""λ_d = 10 sin t [N]."""


def peer_mjcf() -> str:
    """The paper's arm as MJCF, with the wall as a joint equality instead of a contact."""
    from hybridctl.plant.mujoco_model import build_mjcf

    root = ET.fromstring(build_mjcf(robots.load("paper_2link"), dt=DT))
    equality = ET.SubElement(root, "equality")
    ET.SubElement(
        equality,
        "joint",
        {"joint1": "joint2", "joint2": "joint1", "polycoef": f"{math.pi!r} -2 0 0 0"},
    )
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


def _run(mujoco: Any, model: Any, data: Any, steps: int) -> float:
    """``steps`` closed-loop steps from the paper's start (q1, q2) = (0, π); seconds taken."""
    mujoco.mj_resetData(model, data)
    data.qpos[:] = (0.0, math.pi)
    qpos, qvel, ctrl = data.qpos, data.qvel, data.ctrl
    step, sin, cos, sign = mujoco.mj_step, math.sin, math.cos, np.sign
    start = time.perf_counter()
    for _ in range(steps):
        t = data.time
        q1, q12 = qpos[0], qpos[0] + qpos[1]
        e = q1 - sin(t)
        sigma = qvel - L * (cos(t) - K1 * e)
        s12 = sin(q12)
        J = np.array([-sin(q1) - s12, -s12])
        ctrl[:] = -K_D * sigma - K_R * sign(sigma) + J * (FORCE_AMPLITUDE * sin(t))
        step(model, data)
    return time.perf_counter() - start


def mujoco_peer_us_per_step(steps: int = 20000) -> float | None:
    """µs per closed-loop step of the MuJoCo peer (best of 3 runs of ``steps`` steps).

    Returns None, after printing why, when mujoco is not installed.
    """
    try:
        import mujoco
    except ImportError:
        print("MuJoCo peer skipped: mujoco is not installed (pip install 'hybridctl[mujoco]')")
        return None
    from hybridctl.plant.mujoco_model import compile_mjcf

    model = compile_mjcf(peer_mjcf())
    data = mujoco.MjData(model)
    _run(mujoco, model, data, min(steps, 1000))  # warm up
    best = min(_run(mujoco, model, data, steps) for _ in range(3))
    error = abs(float(data.qpos[0]) - math.sin(data.time))
    if not math.isfinite(error) or error > 0.1:
        raise RuntimeError(f"the MuJoCo peer does not track q_d1 = sin t: |e| = {error:.3g} rad")
    return best / steps * 1e6


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000, help="steps per run (default 20000)")
    args = parser.parse_args(argv)
    figure = mujoco_peer_us_per_step(args.steps)
    if figure is not None:
        import mujoco

        print(
            f"MuJoCo {mujoco.__version__} + Python sliding-mode loop, paper_2link, "
            f"dt = {DT:g} s, {args.steps} steps: {figure:.2f} µs per step (best of 3)"
        )


if __name__ == "__main__":
    main()
