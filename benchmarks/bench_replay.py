"""What the replay of a run costs, and what the meshcat server it no longer starts would cost.

Run: ``python benchmarks/bench_replay.py`` (after one ``hybridctl paper``, so that the kernels
are compiled). Simulates the paper's case for 10 s, then prints, best of 3: the wall and CPU
time of ``write_replay`` (the scene kept in this process, :mod:`hybridctl.viewer.static_page`),
and the wall time and CPU (of this process and of the server process) of starting a
:class:`~hybridctl.viewer.MeshcatServer`, connecting to it and closing it, which every replay
did before.
"""

from __future__ import annotations

import logging
import resource
import tempfile
import time
from pathlib import Path


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def main() -> None:
    logging.disable(logging.WARNING)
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
