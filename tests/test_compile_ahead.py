"""A first run compiles the step's parts on both cores (hybridctl/simulation/compile_ahead.py):
a forked process takes the jobs from the last one back while the run takes them in order, each
job compiles once, and the process that did not compile it loads it from numba's disk cache."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

BODY = "\n".join(f"    x = x * 1.0001 + {i}.0" for i in range(400))  # seconds to compile
PROBE = f"""from numba import njit

@njit(cache=True)
def slow_a(x):
{BODY}
    return x

@njit(cache=True)
def slow_b(x):
{BODY}
    return x + 1.0
"""

SCRIPT = """
import sys
sys.path.insert(0, sys.argv[1])
import numba
from hybridctl.simulation.compile_ahead import compile_shared
from probe_module import slow_a, slow_b

signature = (numba.float64,)
compile_shared([(slow_a, signature), (slow_b, signature)], lambda: print("notice"), 0.2)
compile_shared([(slow_a, signature), (slow_b, signature)], lambda: print("again"), 0.0)
for f in (slow_a, slow_b):
    print(f.__name__, sum(f.stats.cache_hits.values()), sum(f.stats.cache_misses.values()))
print(slow_b(0.0) - slow_a(0.0))
"""


def _probe(folder: Path) -> dict[str, str]:
    (folder / "probe_module.py").write_text(PROBE)
    return dict(os.environ, NUMBA_CACHE_DIR=str(folder / "cache"))


def test_each_job_compiles_once_and_the_other_process_loads_it(tmp_path: Path) -> None:
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(tmp_path)],
        env=_probe(tmp_path),
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    ).stdout.split("\n")
    assert out[:4] == ["notice", "slow_a 0 1", "slow_b 1 0", "1.0"]  # b: the child's, loaded


TOGETHER = """
import sys, time
from pathlib import Path
sys.path.insert(0, sys.argv[1])
import numba
from hybridctl.simulation.compile_ahead import compile_shared
from probe_module import slow_a

ready = Path(sys.argv[1]) / f"ready-{sys.argv[2]}"
ready.touch()
while len(list(Path(sys.argv[1]).glob("ready-*"))) < 2:  # both start compiling at once
    time.sleep(0.001)
compile_shared([(slow_a, (numba.float64,))], lambda: None)
print(sum(slow_a.stats.cache_hits.values()), sum(slow_a.stats.cache_misses.values()))
"""


def test_two_processes_that_need_one_job_at_once_compile_it_once(tmp_path: Path) -> None:
    """Two runs (two test workers, a study's workers) that reach one job at the same time: one
    compiles it, the other waits for it and loads it from the cache."""
    runs = [
        subprocess.Popen(
            [sys.executable, "-c", TOGETHER, str(tmp_path), str(number)],
            env=_probe(tmp_path),
            stdout=subprocess.PIPE,
            text=True,
        )
        for number in range(2)
    ]
    counts = sorted(run.communicate(timeout=300)[0].split() for run in runs)
    assert all(run.returncode == 0 for run in runs)
    assert counts == [["0", "1"], ["1", "0"]]  # (hits, misses): one compiled, one loaded


ORPHAN = """
import logging, sys
sys.path.insert(0, sys.argv[1])
logging.basicConfig(level=logging.DEBUG, stream=sys.stderr)
import numba
from hybridctl.simulation.compile_ahead import compile_shared
from probe_module import slow_a, slow_b

compile_shared([(slow_a, (numba.float64,)), (slow_b, (numba.float64,))], lambda: None)
"""


def test_the_forked_process_dies_with_its_parent(tmp_path: Path) -> None:
    psutil = pytest.importorskip("psutil")
    run = subprocess.Popen(
        [sys.executable, "-c", ORPHAN, str(tmp_path)],
        env=_probe(tmp_path),
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        for line in run.stderr:  # type: ignore[union-attr]
            if "with process" in line:
                child = int(line.split("with process")[1].split()[0])
                break
        run.send_signal(signal.SIGKILL)  # the parent ends while both compile
    finally:
        run.wait(timeout=60)
    try:
        psutil.Process(child).wait(timeout=10)
    except psutil.NoSuchProcess:
        pass
    assert not psutil.pid_exists(child) or psutil.Process(child).status() == "zombie"
    assert not list((tmp_path / "cache").rglob("*.nbc"))  # killed before it saved anything
