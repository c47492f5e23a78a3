"""What a warm run cannot start faster than, on this machine: the parts of a warm
``hybridctl run ur5-plane --t-end 1 --no-replay -q`` that do not depend on this library's
code, each timed on its own (median of ``--repeat`` runs, in fresh processes).

Run: ``python benchmarks/start_floor.py [--repeat N]`` (after one run, so that the kernels are
compiled). Prints [s]:

- the interpreter's start and exit (``python -c pass``);
- the imports of the stack the run needs (numpy, numba, Pinocchio, pydantic), beside the
  library's own (``import hybridctl.cli.commands``);
- numba's start-up: the first kernel loaded from the disk cache, which builds numba's typing
  and target registries (and imports ``scipy.linalg``, numba's BLAS);
- the rest of the run's kernels loaded from the cache, and the 2000 steps themselves;
- one figure drawn by a warm drawer (pyplot imported, a first figure drawn), which a run of
  three figures on two drawers waits for at least twice after its last step.

The sum of the interpreter, the imports, numba's start-up, the kernels, the steps and two
figures is the least a warm run of this command takes here, with no set-up of its own (no
inverse kinematics, no checks) and no overhead. ``benchmarks/profile_command.py`` shows where
the run's own time goes.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import textwrap
import time

PROBES = {
    "interpreter": "pass",
    "stack imports": "import numpy, numba, pinocchio, pydantic",
    "library imports": "import hybridctl.cli.commands",
    "numba start-up": """
        import numpy as np
        import hybridctl
        from constraints.linalg import assign
        START = time.perf_counter()
        assign(np.zeros(1), np.zeros(1))
        print(time.perf_counter() - START)
    """,
    "kernels and steps": """
        import numpy as np
        from constraints.linalg import assign
        from hybridctl.scenarios import get_scenario
        assign(np.zeros(1), np.zeros(1))
        scenario = get_scenario("ur5-plane", t_end=1.0)
        START = time.perf_counter()
        scenario.run(progress=False)
        first = time.perf_counter() - START
        START = time.perf_counter()
        scenario.run(progress=False)
        print(first, time.perf_counter() - START)
    """,
    "one figure": """
        from hybridctl.results import report
        from hybridctl.scenarios import get_scenario
        scenario = get_scenario("ur5-plane", t_end=1.0)
        result = scenario.run(progress=False)
        figures = report.scenario_figures(scenario, result)
        report.load_pyplot()
        report.warm_up_drawing()
        times = []
        for figure in figures:
            START = time.perf_counter()
            figure.draw(Path(tempfile.mkdtemp()) / figure.name)
            times.append(time.perf_counter() - START)
        print(*times)
    """,
}
"""What each probe runs: one statement, timed from outside (the whole process), or a script that
prints the times it measured itself ("kernels and steps": the first run, whose steps load the
kernels, then a second one)."""


def _probe(code: str) -> list[float]:
    """The probe's times [s]: a one-line statement's whole process, else what it printed."""
    if "\n" not in code:
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True)
        return [time.perf_counter() - start]
    preamble = "import tempfile, time\nfrom pathlib import Path\n"
    done = subprocess.run(
        [sys.executable, "-c", preamble + textwrap.dedent(code)],
        capture_output=True,
        text=True,
        check=True,
    )
    return [float(value) for value in done.stdout.split()]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=5, help="fresh processes per probe")
    repeat = parser.parse_args().repeat
    print(f"median of {repeat} fresh processes [s] (imports: beyond the interpreter's)")
    interpreter = 0.0
    for name, code in PROBES.items():
        runs = [_probe(code) for _ in range(repeat)]
        medians = [statistics.median(values) for values in zip(*runs, strict=True)]
        if name == "interpreter":
            interpreter = medians[0]
        elif "\n" not in code:
            medians = [medians[0] - interpreter]
        print(f"  {name:<18} " + "  ".join(f"{value:6.3f}" for value in medians))


if __name__ == "__main__":
    main()
