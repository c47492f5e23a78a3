"""When each compilation of a first run runs, and on which process.

Run: ``python benchmarks/compile_timeline.py [scenario]`` (``ur5-plane`` by default; a minute
or so). With an empty numba cache (a temporary ``NUMBA_CACHE_DIR``, set before numba is
imported) it builds the scenario and runs it for 0.01 s, and prints one line per job that
:func:`hybridctl.simulation.compile_ahead.compile_shared` compiled or loaded: the process (``P``
the run, ``H`` the helper it forked), the start and end [s since the script started], the
duration and the function. Jobs of 0.0 s were loaded from the cache the other process had
just written. Also printed: when the build and the run ended. What compiles outside
``compile_shared`` (a kernel called from Python before it is listed there) shows as a gap
between two jobs of the run.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import os
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

START = time.time()


def main() -> None:
    options = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    options.add_argument("scenario", nargs="?", default="ur5-plane")
    scenario_name = options.parse_args().scenario
    with tempfile.TemporaryDirectory(prefix="hybridctl-timeline-") as folder:
        os.environ["NUMBA_CACHE_DIR"] = str(Path(folder) / "cache")
        journal = Path(folder) / "jobs.jsonl"
        journal.touch()

        import hybridctl.simulation.compile_ahead as compile_ahead

        locked = compile_ahead.compile_lock
        root = os.getpid()

        @contextlib.contextmanager
        def timed(dispatcher: Any, signature: tuple[Any, ...]) -> Iterator[None]:
            with locked(dispatcher, signature):
                began = time.time()
                yield
                entry = {
                    "process": "P" if os.getpid() == root else "H",
                    "job": dispatcher.py_func.__name__,
                    "start": began - START,
                    "end": time.time() - START,
                }
                with journal.open("a") as stream:
                    stream.write(json.dumps(entry) + "\n")

        compile_ahead.compile_lock = timed
        logging.disable(logging.WARNING)
        from hybridctl.scenarios import get_scenario

        scenario = get_scenario(scenario_name, t_end=0.01)
        built = time.time() - START
        scenario.run(progress=False)
        ran = time.time() - START
        entries = [json.loads(line) for line in journal.read_text().splitlines()]
    print(f"{'process':<8} {'start':>6} {'end':>6} {'[s]':>5}  function")
    for entry in sorted(entries, key=lambda item: item["start"]):
        seconds = entry["end"] - entry["start"]
        print(
            f"{entry['process']:<8} {entry['start']:6.1f} {entry['end']:6.1f} {seconds:5.1f}  "
            f"{entry['job']}"
        )
    print(f"built at {built:.1f} s, run ended at {ran:.1f} s")


if __name__ == "__main__":
    main()
