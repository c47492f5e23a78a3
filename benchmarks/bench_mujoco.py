"""Cost of a MuJoCo plant step and of a closed-loop MuJoCo step, and its agreement with the rigid
plant over the first second.

Run: ``python benchmarks/bench_mujoco.py [--agreement]``. Prints, for the cross-validation cases
of ``tests/test_mujoco_plant.py`` (the paper's arm pushed with 10 N on its wall at dt = 1e-4 s,
ur5-plane pushed with 10 N on its table at dt = 5e-4 s; stiff contact, MuJoCo's time constant
2 dt; the FNN sliding-mode law with a boundary layer and A_λ = 0):

- ``mj_step``: µs per bare ``mj_step`` of the plant's model with the tool in contact and the
  torques of the run's first step held, with and without the self-check (MuJoCo's
  forward–inverse comparison), best of 3;
- ``closed loop``: µs per step of a whole 1 s run (``simulate`` on the MuJoCo plant: the law
  through its object API with its reference, ``mj_step``, the contact force in the project's
  sign, Φ and σ_min from the constraint, the log), best of 3, with and without the self-check;
- with ``--agreement``: over 1 s, the largest joint difference to the rigid plant (ideal sensor)
  [rad] and the RMS difference of the normal force after 0.05 s [N]; ur5-plane with its shipped
  friction (Coulomb 0.3 N·m) and with viscous friction only;
- with ``--world``: ur5-plane with ``hybrid-rc`` over 3 s in ``realistic``, on the compliant
  plant and on MuJoCo with its contact matched to the world's (k, c, μ), with μ = 0.2 and μ = 0:
  the normal force's RMS difference relative to its RMS, the mean penetration at the 10 N
  set-point (t ≥ 1 s) of each, each one's mean sliding friction over μ F_n and its time out of
  contact; ``--scenario`` and ``--controller`` choose another case (ur5-plane and
  hybrid-rc by default).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import mujoco
import numpy as np

from hybridctl.plant import PaperDisturbance, RigidPlant
from hybridctl.plant.mujoco import MujocoPlant
from hybridctl.result import SimulationResult
from hybridctl.scenarios.paper import PAPER_FRICTION
from hybridctl.simulation import simulate

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_mujoco_plant import FORCE_WINDOW, paper_case, stiff_contact, ur5_case

T_END = 1.0
"""Duration of the closed-loop and agreement runs [s]."""


class Case(NamedTuple):
    name: str
    plant: Callable[[bool], MujocoPlant]
    """The MuJoCo plant, with or without the self-check."""
    controller: Any
    q0: np.ndarray
    dt: float
    rigid: Callable[[], SimulationResult]
    """The same case on the rigid plant."""


def paper(t_end: float) -> Case:
    wall, controller, q0 = paper_case()

    def plant(self_check: bool) -> MujocoPlant:
        return MujocoPlant(
            wall,
            PAPER_FRICTION,
            PaperDisturbance(),
            dt=1e-4,
            contact=stiff_contact(1e-4),
            self_check=self_check,
        )

    def rigid() -> SimulationResult:
        rigid_plant = RigidPlant(wall, PAPER_FRICTION, PaperDisturbance(), formulation="reduced")
        return simulate(rigid_plant, controller, q0, t_end=t_end, dt=1e-4)

    return Case("paper_2link", plant, controller, q0, 1e-4, rigid)


def ur5(t_end: float, coulomb: float | None = None) -> Case:
    scenario = ur5_case(coulomb, t_end)

    def plant(self_check: bool) -> MujocoPlant:
        return MujocoPlant(
            scenario.constraint,
            scenario.plant.friction,
            dt=scenario.dt,
            contact=stiff_contact(scenario.dt),
            self_check=self_check,
        )

    name = "ur5-plane" + ("" if coulomb is None else f" (Coulomb {coulomb:g} N·m)")
    return Case(name, plant, scenario.controller, scenario.q0, scenario.dt, scenario.run)


def mj_step_us(case: Case, self_check: bool, steps: int = 5000) -> float:
    """µs per bare ``mj_step`` with the first step's torques held, best of 3."""
    plant = case.plant(self_check)
    run = simulate(plant, case.controller, case.q0, t_end=case.dt, dt=case.dt)
    model, best = plant.model, np.inf
    for _ in range(3):
        data = plant.new_data(case.q0, np.zeros(plant.robot.nv))
        plant.apply(data, run.tau[0], np.zeros(plant.robot.nv))
        start = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        best = min(best, time.perf_counter() - start)
    return best / steps * 1e6


def closed_loop_us(case: Case, self_check: bool, t_end: float, runs: int = 3) -> float:
    """µs per step of a whole closed-loop run, best of ``runs``."""
    plant, best = case.plant(self_check), np.inf
    for _ in range(runs):
        start = time.perf_counter()
        result = simulate(plant, case.controller, case.q0, t_end=t_end, dt=case.dt)
        best = min(best, time.perf_counter() - start)
    return best / len(result.t) * 1e6


def agreement(case: Case, t_end: float) -> tuple[float, float]:
    """(max |q_mujoco − q_rigid| [rad], RMS of λ_mujoco − λ_rigid for t ≥ 0.05 s [N])."""
    soft = simulate(case.plant(True), case.controller, case.q0, t_end=t_end, dt=case.dt)
    rigid = case.rigid()
    late = soft.t >= FORCE_WINDOW
    rms = float(np.sqrt(np.mean((soft.lam[late] - rigid.lam[late]) ** 2)))
    return float(np.abs(soft.q - rigid.q).max()), rms


def world_agreement(
    friction: float, t_end: float = 3.0, scenario_name: str = "ur5-plane", controller: str = ""
) -> str:
    """One line of ``--world`` (the module docstring): ``scenario_name`` with ``controller``
    (hybrid-rc where none is named)."""
    from hybridctl.scenarios import get_scenario
    from hybridctl.world import World

    world = World.from_table({"preset": "realistic", "contact": {"friction": friction}})
    runs = {}
    for plant in (None, "mujoco"):
        scenario = get_scenario(
            scenario_name,
            controller=controller or "hybrid-rc",
            plant=plant,
            t_end=t_end,
            world=world,
        )
        runs[plant or "compliant"] = scenario.run(progress=False, world=world)
    # the surfaces' φ are distances (|∇φ| = 1): the normal push is |λ|, the rest of F friction
    normals = {name: np.abs(run.lam[:, 0]) for name, run in runs.items()}
    late = runs["compliant"].t >= 1.0
    difference = np.sqrt(np.mean((normals["mujoco"] - normals["compliant"]) ** 2))
    relative = difference / np.sqrt(np.mean(normals["compliant"] ** 2))
    cells = [f"μ = {friction:g}: normal force RMS difference {100 * relative:.2f} %"]
    for name, run in runs.items():
        total = np.linalg.norm(run.contact_force[late], axis=1)
        tangential = np.sqrt(np.maximum(total**2 - normals[name][late] ** 2, 0.0))
        ratio = tangential.mean() / (friction * normals[name][late].mean()) if friction else 0.0
        cells.append(
            f"{name}: penetration {1e6 * float(np.mean(-run.phi[late, 0])):.1f} µm, "
            f"friction/μF_n {ratio:.2f}, out of contact {run.time_out_of_contact(0.01):g} s"
        )
    return "; ".join(cells)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--agreement", action="store_true", help="also compare with the rigid plant over 1 s"
    )
    parser.add_argument("--duration", type=float, default=T_END, help="run length [s] (1)")
    parser.add_argument(
        "--world", action="store_true", help="only the compliant plant against matched MuJoCo"
    )
    parser.add_argument("--scenario", default="ur5-plane", help="with --world (ur5-plane)")
    parser.add_argument("--controller", default="", help="with --world (hybrid-rc)")
    args = parser.parse_args(argv)
    if args.world:
        case = {"scenario_name": args.scenario, "controller": args.controller}
        for friction in (0.2, 0.0):
            print(world_agreement(friction, **case))
        return
    print(f"MuJoCo {mujoco.__version__}; µs per step (best of 3)")
    for case in (paper(args.duration), ur5(args.duration)):
        bare = [mj_step_us(case, check) for check in (False, True)]
        loop = [closed_loop_us(case, check, args.duration) for check in (False, True)]
        print(
            f"{case.name:12s} dt = {case.dt:g} s  mj_step {bare[0]:6.2f} (self-check "
            f"{bare[1]:6.2f})  closed loop {loop[0]:7.1f} (self-check {loop[1]:7.1f})"
        )
    if args.agreement:
        print(f"agreement with the rigid plant over {args.duration:g} s")
        for case in (paper(args.duration), ur5(args.duration), ur5(args.duration, 0.0)):
            joints, force = agreement(case, args.duration)
            print(
                f"{case.name:30s} max |Δq| = {joints:.2e} rad   "
                f"λ RMS (t ≥ {FORCE_WINDOW:g} s) = {force:.2e} N"
            )


if __name__ == "__main__":
    main()
