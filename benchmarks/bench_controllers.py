"""Every controller against the goals of issue #12, and on every shipped case in both worlds.

Run: ``python benchmarks/bench_controllers.py`` (the four goals' tables, about 3 minutes) or
``python benchmarks/bench_controllers.py --matrix`` (8 controllers × 4 cases × 2 worlds at
``--t-end`` = 3 s, about 10 minutes); nothing else heavy at the same time. Every run is
:func:`hybridctl.results.comparison.compare` (the command ``hybridctl compare``), its figures
measured in the world the plant simulated
(:meth:`hybridctl.results.result.SimulationResult.world_metrics`), with the default gains unless a
row says otherwise.

- **Goal 1**, the paper case (:data:`hybridctl.scenarios.SCENARIOS` ``["paper"]``) with the
  sampled sensor at the simulation rate (``sensor="sampled"``: the previous 1e-4 s step's force),
  t ∈ [0.2 s, t_end] outside the crossing window |sin q1| < 0.1: the normal-force RMS error
  (goal ≤ 0.01 N) and max (the paper claims ≤ 0.001 N). Same as
  ``hybridctl compare paper --t-end 3`` with the sampled sensor.
- **Goal 2**, ur5-plane in the realistic world, t ≥ 1 s: tool-point max ≤ 1 mm, normal-force RMS
  ≤ 0.5 N, no time out of contact (``hybridctl compare ur5-plane --world realistic --t-end 3``).
- **Goal 3**, ur5-plane in the nominal world, t ≥ 1 s: tool-point max ≤ 0.2 mm and normal-force
  max ≤ 0.02 N, ahead of TSID (0.23 mm / 0.83 N, 0.020 N with an integral loop: issue #12); the
  defaults and the documented gain set :data:`hybridctl.controllers.task_space.RIGID_CONTACT`
  (``hybridctl compare ur5-plane --t-end 3``).
- **Goal 1, what limits it** (``--goals 1k``): ``hybrid-rc`` on goal 1's case at four K_I; an
  RMS error that scales as 1/K_I is the integral lagging the disturbance.
- **Goal 4** (``--matrix``): tool max [mm], force RMS [N] and time out of contact [s] of each
  run, or why it stopped (the divergence message's cause).
- **Issue 21, the paper's force** (``--goals 21d --t-end 10``): the paper's case in its groove
  with and without its joint disturbance.
- **Issue 21** (``--goals 21 --t-end 10``): the sampled-data law ``fnn-smc-sampled``, its
  ablation ``smc-sampled`` and the task-space laws on every shipped surface case in the
  realistic world, t ≥ 1 s: 0 s out of contact, tool RMS ≤ 0.4 mm, force RMS ≤ 0.05 N
  (``hybridctl compare NAME --world realistic --t-end 10``).
"""

from __future__ import annotations

import argparse
import logging
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from hybridctl import registry
from hybridctl.controllers.task_space import RIGID_CONTACT, TaskSpaceGains
from hybridctl.results.comparison import ComparisonRow, compare
from hybridctl.scenarios import SCENARIOS
from hybridctl.scenarios.base import Scenario
from hybridctl.world.components import world_from_option

CASES = ("ur5-plane", "panda-sphere", "z1-cylinder", "paper")
WORLDS = ("nominal", "realistic")
TASK_SPACE = tuple(
    name for name, entry in registry.CONTROLLERS.items() if entry.gains is TaskSpaceGains
)


def builder(
    case: str, t_end: float, gains: Mapping[str, Any] | None = None, **options: Any
) -> Callable[[str], Scenario]:
    """``build(controller)`` for :func:`~hybridctl.results.comparison.compare`: the shipped case
    with the controller's default gains, or ``gains`` over them."""

    def build(name: str) -> Scenario:
        scenario = SCENARIOS[case](controller=name, t_end=t_end, **options)
        if gains is not None:
            law = scenario.controller
            scenario.controller = registry.controller(
                name, law.constraint, law.reference, dict(gains)
            )
        return scenario

    return build


def stop_reason(message: str) -> str:
    """When and why a run stopped, one short cell: the time and the first likely cause (or the
    runaway quantity where no bound names one)."""
    head = message.split(":", 1)[0].replace("the simulation diverged at ", "")
    if "Likely cause: " in message:
        cause = message.split("Likely cause: ", 1)[1].split(",", 1)[0]
    else:
        cause = message.split(": ", 1)[1].split(".", 1)[0] if ": " in message else message
    return f"stopped {head}: {cause}"[:150]


def _rows(
    case: str, world: str, t_end: float, controllers: Sequence[str], **options: Any
) -> list[ComparisonRow]:
    t_from = 0.2 if case.startswith("paper") else 1.0
    chosen = world_from_option(world, case)
    return compare(
        builder(case, t_end, world=chosen, **options),
        controllers,
        t_from=t_from,
        world=chosen,
    )


def _table(headings: Sequence[str], lines: Sequence[Sequence[str]]) -> str:
    out = ["| " + " | ".join(headings) + " |", "|" + "---|" * len(headings)]
    out += ["| " + " | ".join(cells) + " |" for cells in lines]
    return "\n".join(out)


def _mark(ok: bool) -> str:
    return "yes" if ok else "no"


def goal_1(t_end: float) -> str:
    rows = _rows("paper", "nominal", t_end, list(registry.CONTROLLERS), sensor="sampled")
    lines = []
    for row in rows:
        if row.stopped is not None:
            lines.append([row.controller, stop_reason(row.stopped), "", "", "", ""])
            continue
        result = row.result
        assert result is not None
        rms = result.force_rms_error(0.2, 0.1)
        peak = result.force_tracking_error(0.2, 0.1)
        gains = result.metadata["controller"].get("gains", {})
        k_i = gains.get("k_i_force")
        lines.append(
            [
                row.controller,
                f"{rms:.4g}",
                f"{peak:.4g}",
                _mark(rms <= 0.01),
                _mark(peak <= 1e-3),
                "" if k_i is None else f"{float(k_i):.4g}",
            ]
        )
    headings = ["controller", "force RMS [N]", "force max [N]", "RMS ≤ 0.01 N",
                "max ≤ 0.001 N (paper)", "K_I used [1/s]"]  # fmt: skip
    return (
        f"### Goal 1: paper case, sampled sensor at dt = 1e-4 s, t ∈ [0.2, {t_end:g}] s, "
        "|sin q1| ≥ 0.1\n\n" + _table(headings, lines)
    )


def _task_lines(rows: Sequence[ComparisonRow], label: str, check: Callable[..., bool]) -> list:
    lines = []
    for row in rows:
        if row.stopped is not None:
            lines.append([row.controller, label, stop_reason(row.stopped), "", "", "", ""])
            continue
        m = row.metrics
        lines.append(
            [
                row.controller,
                label,
                f"{m['tool_error_max']:.4g}",
                f"{m['force_error_max']:.4g}",
                f"{m['force_error_rms']:.4g}",
                f"{m['out_of_contact']:.4g}",
                _mark(check(m)),
            ]
        )
    return lines


def goal_2(t_end: float) -> str:
    rows = _rows("ur5-plane", "realistic", t_end, list(registry.CONTROLLERS))

    def meets(m: Mapping[str, float]) -> bool:
        return bool(
            m["tool_error_max"] <= 1.0 and m["force_error_rms"] <= 0.5 and m["out_of_contact"] == 0
        )

    headings = ["controller", "gains", "tool max [mm]", "force max [N]", "force RMS [N]",
                "out of contact [s]", "goal"]  # fmt: skip
    return f"### Goal 2: ur5-plane, realistic world, t ∈ [1, {t_end:g}] s\n\n" + _table(
        headings, _task_lines(rows, "default", meets)
    )


def goal_3(t_end: float) -> str:
    def meets(m: Mapping[str, float]) -> bool:
        return bool(m["tool_error_max"] <= 0.2 and m["force_error_max"] <= 0.02)

    rows = _rows("ur5-plane", "nominal", t_end, list(registry.CONTROLLERS))
    lines = _task_lines(rows, "default", meets)
    rigid = compare(
        builder("ur5-plane", t_end, gains=RIGID_CONTACT),
        TASK_SPACE,
        t_from=1.0,
        world=world_from_option("nominal"),
    )
    lines += _task_lines(rigid, "RIGID_CONTACT", meets)
    lines.append(["TSID (issue #12)", "contact + normal + circle + posture", "0.23", "0.83",
                  "", "", "no"])  # fmt: skip
    lines.append(["TSID + integral on λ one step old", "(issue #12)", "0.23", "0.020", "", "",
                  "no"])  # fmt: skip
    headings = ["controller", "gains", "tool max [mm]", "force max [N]", "force RMS [N]",
                "out of contact [s]", "≤ 0.2 mm and ≤ 0.02 N"]  # fmt: skip
    return f"### Goal 3: ur5-plane, nominal world, t ∈ [1, {t_end:g}] s\n\n" + _table(
        headings, lines
    )


def matrix(t_end: float, cases: Sequence[str], worlds: Sequence[str]) -> str:
    controllers = list(registry.CONTROLLERS)
    blocks = []
    for world in worlds:
        cells: dict[str, list[str]] = {name: [] for name in controllers}
        for case in cases:
            started = time.perf_counter()
            for row in _rows(case, world, t_end, controllers):
                if row.stopped is not None:
                    cells[row.controller].append(stop_reason(row.stopped))
                else:
                    m = row.metrics
                    cells[row.controller].append(
                        f"{m['tool_error_max']:.3g} mm / {m['force_error_rms']:.3g} N / "
                        f"{m['out_of_contact']:.3g} s"
                    )
            logging.getLogger(__name__).info(
                "%s in %s: %.0f s", case, world, time.perf_counter() - started
            )
        blocks.append(
            f"### {world} world, t_end = {t_end:g} s (tool max / force RMS / out of contact)\n\n"
            + _table(["controller", *cases], [[name, *cells[name]] for name in controllers])
        )
    return "\n\n".join(blocks)


ISSUE_21_LAWS = ("fnn-smc-sampled", "smc-sampled", "hybrid-rc", "parallel-cs", "impedance")
"""The laws of issue 21's table: the sampled-data law, its ablation and the field's."""


def issue_21(t_end: float) -> str:
    """Issue 21's goals on each case of the realistic world (the paper's case in its groove,
    ``paper-realistic``: its position goal is the paper's own, joint 1 within 3e-3 rad, and its
    force RMS leaves out the crossings, σ_min(J_b) < 0.1 m/rad)."""
    lines = []
    for case in CASES:
        for row in _rows(case, "realistic", t_end, ISSUE_21_LAWS):
            if row.stopped is not None:
                lines.append([case, row.controller, stop_reason(row.stopped), "", "", "no"])
                continue
            m = row.metrics
            if case == "paper":
                assert row.result is not None
                position = float(row.result.joint_tracking_error(0.2)[0])
                cell, holds = f"{position:.3g} rad (joint 1, max)", position <= 3e-3
            else:
                cell, holds = f"{m['tool_error_rms']:.3g} mm", m["tool_error_rms"] <= 0.4
            meets = m["out_of_contact"] == 0.0 and holds and m["force_error_rms"] <= 0.05
            lines.append([case, row.controller, cell, f"{m['force_error_rms']:.3g}",
                          f"{m['out_of_contact']:.3g}", _mark(meets)])  # fmt: skip
    headings = ["case", "controller", "tool RMS (paper: joint 1)", "force RMS [N]",
                "out of contact [s]", "0 s, ≤ 0.4 mm (3e-3 rad), ≤ 0.05 N"]  # fmt: skip
    return f"### Issue 21: realistic world, t ∈ [1, {t_end:g}] s\n\n" + _table(headings, lines)


def paper_disturbance(t_end: float) -> str:
    """What limits the paper's force in its groove (``--goals 21d``): ``fnn-smc-sampled`` in
    ``paper-realistic`` with the paper's joint disturbance d(t) and without it, the joint-1 error
    and the normal-force RMS over t ≥ 0.2 s (the crossings left out)."""
    from hybridctl.plant import NoDisturbance

    world = world_from_option("realistic", "paper")
    lines = []
    for label, keep in (("d(t) = (3 sin 4πt, 2 sin 5πt) N·m", True), ("no disturbance", False)):

        def build(name: str, keep: bool = keep) -> Scenario:
            scenario = SCENARIOS["paper"](controller=name, t_end=t_end, world=world)
            if not keep:
                scenario.plant.disturbance = NoDisturbance(scenario.constraint.robot.nv)
            return scenario

        (row,) = compare(build, ["fnn-smc-sampled"], t_from=0.2, world=world)
        assert row.result is not None
        joint = float(row.result.joint_tracking_error(0.2)[0])
        lines.append([label, f"{joint:.3g}", f"{row.metrics['force_error_rms']:.3g}"])
    headings = ["paper's case, fnn-smc-sampled, paper-realistic", "joint 1 max [rad]",
                "force RMS [N]"]  # fmt: skip
    return f"### Issue 21, the paper's force, t ∈ [0.2, {t_end:g}] s\n\n" + _table(headings, lines)


KI_SWEEP = (1875.0, 3750.0, 7500.0, 12000.0)
"""K_I [1/s] of the goal-1 sweep (goal ``1k``)."""


def goal_1_sweep(t_end: float) -> str:
    """What limits goal 1: ``hybrid-rc`` on the paper case with the sampled sensor at K_I of
    :data:`KI_SWEEP` (K_I·T = 0.19–1.2 at T = 1e-4 s; the loop's bound is 1.5). An error that
    scales as 1/K_I (RMS·K_I constant) is the integral lagging the disturbance."""
    lines = []
    for k_i in KI_SWEEP:
        (row,) = _rows(
            "paper", "nominal", t_end, ["hybrid-rc"], sensor="sampled", gains={"k_i_force": k_i}
        )
        if row.stopped is not None:
            lines.append([f"{k_i:g}", f"{k_i * 1e-4:.3g}", stop_reason(row.stopped), ""])
            continue
        assert row.result is not None
        rms = row.result.force_rms_error(0.2, 0.1)
        lines.append([f"{k_i:g}", f"{k_i * 1e-4:.3g}", f"{rms:.4g}", f"{rms * k_i:.3g}"])
    headings = ["K_I [1/s]", "K_I·T [-]", "force RMS [N]", "RMS·K_I [N/s]"]
    return (
        f"### Goal 1, what limits it: hybrid-rc on the paper case, sampled sensor, t ∈ [0.2, "
        f"{t_end:g}] s\n\n" + _table(headings, lines)
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--matrix", action="store_true", help="every controller × case × world")
    parser.add_argument("--t-end", type=float, default=3.0, help="duration of each run [s]")
    parser.add_argument("--cases", default=",".join(CASES), help="cases of the matrix")
    parser.add_argument("--worlds", default=",".join(WORLDS), help="worlds of the matrix")
    parser.add_argument(
        "--goals",
        default="1,1k,2,3",
        help="which goals' tables (without --matrix): 1, 1k, 2, 3, 21, 21d",
    )
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR, format="%(levelname)s %(name)s: %(message)s")
    if args.matrix:
        print(matrix(args.t_end, args.cases.split(","), args.worlds.split(",")))
        return
    tables = {
        "1": goal_1,
        "1k": goal_1_sweep,
        "2": goal_2,
        "3": goal_3,
        "21": issue_21,
        "21d": paper_disturbance,
    }
    for goal in args.goals.split(","):
        print(tables[goal](args.t_end), end="\n\n", flush=True)


if __name__ == "__main__":
    main()
