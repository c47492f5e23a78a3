"""Cost of a MuJoCo plant step and of a closed-loop MuJoCo step, and its agreement with the rigid
plant over the first second.

Run: ``python benchmarks/bench_mujoco.py [--breakdown] [--agreement]``. Prints, for the
cross-validation cases of ``tests/test_mujoco_plant.py`` (the paper's arm pushed with 10 N on
its wall at dt = 1e-4 s, ur5-plane pushed with 10 N on its table at dt = 5e-4 s; stiff contact,
MuJoCo's time constant 2 dt; the FNN sliding-mode law with a boundary layer and A_λ = 0):

- ``mj_step``: µs per bare ``mj_step`` of the plant's model with the tool in contact and the
  torques of the run's first step held, with and without the self-check (MuJoCo's
  forward–inverse comparison), best of 3;
- ``closed loop``: µs per step of a whole 1 s run (``simulate`` on the MuJoCo plant: the law's
  compiled form with its reference table, ``mj_step``, the contact force in the project's sign,
  Φ and σ_min from the constraint, the log; the set-up and the reference table included), best
  of 3, with and without the self-check;
- ``ur5-plane hybrid-rc``: the shipped scenario on its MuJoCo plant (self-check on), the law's
  compiled form called between ``mj_step``s (:mod:`hybridctl.simulation.mujoco_compiled_step`):
  ``mj_step``, µs per bare ``mj_step`` of that plant as above; ``step``, µs per closed-loop step
  (the wall time of ``simulate``'s loop over its steps, timed around its private ``_loop``:
  everything a step does and nothing else; an observer would add its own call), best of 5 runs of
  ``--duration`` (and ``mj_step`` best of 5: on a shared machine the best of several is the
  figure that load disturbs least); their ratio (issue 23's goal: ≤ 3); ``run``, µs per step
  of the whole ``simulate`` (its set-up and the controller's reference table included) and
  the table alone per sample; with ``--breakdown``, the step's parts timed in place at a
  state of the run (Pinocchio's two passes, the fused compiled call, ``mj_step``) and the rest
  (Python);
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

from hybridctl import Hardware
from hybridctl.plant import PaperDisturbance, RigidPlant
from hybridctl.plant.mujoco import MujocoPlant
from hybridctl.results.result import SimulationResult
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


class LoopClock:
    """The wall time of the loop of the runs made while it is entered: ``simulate``'s own
    ``_loop`` (every step, nothing else) wrapped by a timer."""

    def __init__(self) -> None:
        self.seconds, self.steps = 0.0, 0

    def __enter__(self) -> LoopClock:
        from hybridctl.simulation import loop

        self._loop, self._module = loop._loop, loop

        def timed(stepper: Any, setup: Any, *args: Any) -> None:
            start = time.perf_counter()
            try:
                self._loop(stepper, setup, *args)
            finally:
                self.seconds, self.steps = time.perf_counter() - start, setup.steps

        loop._loop = timed  # type: ignore[assignment]
        return self

    def __exit__(self, *exc: object) -> None:
        self._module._loop = self._loop  # type: ignore[assignment]

    def per_step_us(self) -> float:
        return self.seconds / self.steps * 1e6


def hybrid_rc(t_end: float) -> Any:
    """ur5-plane with hybrid-rc on its MuJoCo plant, as shipped."""
    from hybridctl.scenarios import get_scenario

    return get_scenario("ur5-plane", controller="hybrid-rc", plant="mujoco", t_end=t_end)


def hybrid_rc_run(scenario: Any, t_end: float) -> SimulationResult:
    return simulate(
        scenario.plant, scenario.controller, scenario.q0, scenario.v0, t_end=t_end,
        dt=scenario.dt, hardware=Hardware(sensor=scenario.sensor), progress=False,
    )  # fmt: skip


def hybrid_rc_figures(t_end: float, runs: int = 5) -> dict[str, float]:
    """µs: bare ``mj_step``, the closed-loop step, the whole run per step, the reference table
    per sample (the module docstring)."""
    scenario = hybrid_rc(t_end)
    plant = scenario.plant
    first = hybrid_rc_run(scenario, scenario.dt)  # compiled or loaded, the first torque
    best_bare = np.inf
    for _ in range(runs):
        data = plant.new_data(first.q[0], first.v[0])
        plant.apply(data, first.tau[0], np.zeros(plant.robot.nv))
        start = time.perf_counter()
        for _ in range(5000):
            mujoco.mj_step(plant.model, data)
        best_bare = min(best_bare, (time.perf_counter() - start) / 5000 * 1e6)
    best_step, best_run = np.inf, np.inf
    for _ in range(runs):
        with LoopClock() as clock:
            start = time.perf_counter()
            result = hybrid_rc_run(scenario, t_end)
            best_run = min(best_run, (time.perf_counter() - start) / len(result.t) * 1e6)
        best_step = min(best_step, clock.per_step_us())
    controller, robot = scenario.controller, plant.robot
    start = time.perf_counter()
    controller.reference_table(result.t, robot.nq, robot.nv)
    table = (time.perf_counter() - start) / len(result.t) * 1e6
    return {"mj_step": best_bare, "step": best_step, "run": best_run, "table": table}


def hybrid_rc_breakdown(t_end: float, repeats: int = 20000) -> dict[str, float]:
    """µs of the parts of a step, each timed in place ``repeats`` times at the run's last
    state (best of 5): Pinocchio's passes, the fused compiled call (step k's log and step
    k + 1 up to ``mj_step``), ``mj_step`` from a copy of the state each time, and the compiled
    parts one call each."""
    import copy
    import timeit

    from hybridctl.simulation import mujoco_stepper

    made: list[Any] = []
    original = mujoco_stepper.MujocoStepper.__init__

    def remember(self: Any, *args: Any) -> None:
        original(self, *args)
        made.append(self)

    mujoco_stepper.MujocoStepper.__init__ = remember  # type: ignore[method-assign]
    try:
        scenario = hybrid_rc(t_end)
        result = hybrid_rc_run(scenario, t_end)
    finally:
        mujoco_stepper.MujocoStepper.__init__ = original  # type: ignore[method-assign]
    stepper = made[-1]
    if not stepper.compiled:
        raise SystemExit("--breakdown: the run was not compiled")
    k = len(result.t) - 2
    model, data = stepper._model, stepper._data
    saved = copy.copy(data)

    def step_from_saved() -> None:
        mujoco.mj_copyData(data, model, saved)
        mujoco.mj_step(model, data)

    run, law, form = stepper._run, stepper._controller_form, stepper._form
    parts = {
        "pinocchio": lambda: stepper._robot.compute_terms(stepper._q, stepper._v),
        "compiled": lambda: stepper._finish_and_prepare(stepper._handle, k, False),
        "mj_copyData + mj_step": step_from_saved,
        "mj_copyData": lambda: mujoco.mj_copyData(data, model, saved),
        "settle": lambda: stepper._settle(run, k + 1, False, False),
        "command": lambda: stepper._command(run, law, k + 1),
        "apply": lambda: stepper._apply(run, form, k + 1),
        "record": lambda: stepper._record(run, form, k, False),
    }
    return {
        name: min(timeit.repeat(part, number=repeats, repeat=5)) / repeats * 1e6
        for name, part in parts.items()
    }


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
    parser.add_argument(
        "--breakdown", action="store_true", help="also time the parts of a hybrid-rc step"
    )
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
    figures = hybrid_rc_figures(args.duration)
    print(
        f"{'ur5-plane hybrid-rc':12s} dt = 0.0005 s  mj_step {figures['mj_step']:6.2f}  "
        f"step {figures['step']:6.2f}  ratio {figures['step'] / figures['mj_step']:4.2f}  "
        f"(whole run {figures['run']:6.2f} per step, of which the reference table "
        f"{figures['table']:5.2f})"
    )
    if args.breakdown:
        parts = hybrid_rc_breakdown(args.duration)
        mj_step = parts["mj_copyData + mj_step"] - parts["mj_copyData"]
        rest = figures["step"] - parts["pinocchio"] - parts["compiled"] - mj_step
        print(
            f"  a step: Pinocchio's passes {parts['pinocchio']:.2f}, compiled (log of k, "
            f"settle, command, apply of k + 1) {parts['compiled']:.2f}, mj_step {mj_step:.2f}, "
            f"Python and the rest {rest:.2f}; the compiled parts called one by one (each with "
            f"its call from Python): settle {parts['settle']:.2f}, command (the law) "
            f"{parts['command']:.2f}, apply {parts['apply']:.2f}, record {parts['record']:.2f}"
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
