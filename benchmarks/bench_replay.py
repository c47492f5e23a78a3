"""What the replay of a run costs, and what the meshcat server it no longer starts would cost.

Run: ``python benchmarks/bench_replay.py`` (after one ``hybridctl paper``, so that the kernels
are compiled). Simulates the paper's case for 10 s, then prints, best of 3: the wall and CPU
time of ``write_replay`` (the scene kept in this process, :mod:`hybridctl.viewer.static_page`),
and the wall time and CPU (of this process and of the server process) of starting a
:class:`~hybridctl.viewer.MeshcatServer`, connecting to it and closing it, which every replay
did before.

``python benchmarks/bench_replay.py --sizes [NAME[:CHAIN] ...]`` prints instead the size of the
replay of a 3 s synthetic run (61 frames: each joint moving from its neutral value by up to
about 0.3 rad, the tool on a horizontal plane) for each robot (by default ur5, z1, panda, anymal's
front-left leg and anymal_kinova's), with the visual meshes and the triangles drawn
(:data:`hybridctl.viewer.meshes.TRIANGLE_BUDGET` per mesh file).
"""

from __future__ import annotations

import argparse
import logging
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

SIZED = ("ur5", "z1", "panda", "anymal:LF_FOOT", "anymal_kinova:LF_FOOT")
"""Robots whose replay sizes ``--sizes`` prints by default."""


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _synthetic_run(robot):  # type: ignore[no-untyped-def]
    """61 samples over 3 s, every joint moving from neutral by 0.3 N(0, 1) rad, λ = −10 N."""
    from hybridctl.results.result import SimulationResult

    n, dt = 61, 0.05
    q0 = robot.neutral()
    q1 = q0 + 0.3 * np.random.default_rng(0).standard_normal(robot.nq)
    s = np.linspace(0.0, 1.0, n)[:, None]
    q = (1.0 - s) * q0 + s * q1
    lam, zeros = np.full((n, 1), -10.0), np.zeros((n, robot.nv))
    return SimulationResult(
        t=dt * np.arange(n), q=q, v=zeros, tau=zeros, lam=lam, lam_d=lam, q_d=q, v_d=zeros,
        friction=zeros, disturbance=zeros, phi=np.zeros((n, 1)), sigma_min=np.ones(n),
        rank_deficient=np.zeros(n, dtype=bool), contact_force=np.zeros((n, 3)),
        in_contact=np.ones(n, dtype=bool), impulse=np.zeros((n, 1)), metadata={"dt": dt},
    )  # fmt: skip


def sizes(specs: list[str]) -> None:
    """Print the replay size of each robot ``NAME[:CHAIN]``."""
    import robots
    from constraints import Plane, SurfaceConstraint
    from hybridctl.viewer import write_replay
    from hybridctl.viewer.meshes import TRIANGLE_BUDGET

    print(f"triangle budget: {TRIANGLE_BUDGET} per mesh file")
    for spec in specs:
        name, _, chain = spec.partition(":")
        robot = robots.load(name, chain=chain or None)
        tool = robot.frame_position(robot.neutral())
        constraint = SurfaceConstraint(robot, Plane(tool, [0.0, 0.0, 1.0]))
        files = {g.meshPath for g in robot.visual_model.geometryObjects}
        with tempfile.TemporaryDirectory() as folder:
            start = time.perf_counter()
            path = write_replay(_synthetic_run(robot), constraint, Path(folder) / "replay.html")
            seconds = time.perf_counter() - start
            size = path.stat().st_size
        print(
            f"{spec:24s} {size / 1e6:6.2f} MB  {len(robot.visual_model.geometryObjects):3d} "
            f"visual meshes from {len(files):3d} files, written in {seconds:.1f} s"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", nargs="*", default=None, metavar="NAME[:CHAIN]")
    args = parser.parse_args()
    logging.disable(logging.WARNING)
    if args.sizes is not None:
        sizes(args.sizes or list(SIZED))
        return
    from hybridctl.scenarios import get_scenario
    from hybridctl.viewer import MeshcatServer, write_replay

    scenario = get_scenario("paper")
    result = scenario.run(progress=False)
    replay, server = [], []
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(3):
            wall, cpu = time.perf_counter(), time.process_time()
            write_replay(result, scenario.constraint, Path(folder) / "replay.html")
            replay.append((time.perf_counter() - wall, time.process_time() - cpu))
    for _ in range(3):
        wall, cpu, children = time.perf_counter(), time.process_time(), _children_cpu()
        with MeshcatServer() as running:
            running.connect()
        server.append(
            (
                time.perf_counter() - wall,
                time.process_time() - cpu,
                _children_cpu() - children,
            )
        )
    wall, cpu = min(replay)
    print(f"write_replay, 10 s paper run: {wall:.3f} s wall, {cpu:.3f} s CPU")
    wall, cpu, child = min(server)
    print(
        f"a meshcat server started, connected to and closed: {wall:.3f} s wall, "
        f"{cpu:.3f} s CPU here + {child:.3f} s CPU in the server process"
    )


if __name__ == "__main__":
    main()
