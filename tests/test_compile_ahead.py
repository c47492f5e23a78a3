"""A first run compiles the law's part of the step in a forked process
(hybridctl/simulation/compile_ahead.py): the process fills numba's disk cache, and the parent
then loads the function from it instead of compiling it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = """
import sys
sys.path.insert(0, sys.argv[1])
import numba
from hybridctl.simulation.compile_ahead import compile_in_child, wait_for
from probe_module import triple

signature = (numba.int64,)
pid = compile_in_child([(triple, signature)])
wait_for(pid)
again = compile_in_child([(triple, signature)])  # on disk now: nothing to fork
triple.compile(signature)
twice_in_memory = compile_in_child([(triple, signature)])
print(pid is not None, again, twice_in_memory, triple(4), sum(triple.stats.cache_hits.values()),
      sum(triple.stats.cache_misses.values()))
"""


def _run(script: str, folder: Path) -> str:
    """The output of ``script`` run with ``folder`` (its probe module) and its own cache."""
    return subprocess.run(
        [sys.executable, "-c", script, str(folder)],
        env=dict(os.environ, NUMBA_CACHE_DIR=str(folder / "cache")),
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    ).stdout


def test_the_forked_process_fills_the_cache_and_the_parent_loads_from_it(tmp_path: Path) -> None:
    (tmp_path / "probe_module.py").write_text(
        "from numba import njit\n\n@njit(cache=True)\ndef triple(x):\n    return 3 * x\n"
    )
    forked, again, in_memory, value, hits, misses = _run(SCRIPT, tmp_path).split()
    assert forked == "True" and again == "None" and in_memory == "None"
    assert (value, hits, misses) == ("12", "1", "0")  # loaded from the child's compilation


ORPHAN = """
import os, sys
sys.path.insert(0, sys.argv[1])
import numba
from hybridctl.simulation.compile_ahead import compile_in_child
from probe_module import slow

print(compile_in_child([(slow, (numba.float64,))]), flush=True)
os._exit(0)  # the parent ends while its child compiles
"""


def test_the_forked_process_dies_with_its_parent(tmp_path: Path) -> None:
    psutil = pytest.importorskip("psutil")
    body = "\n".join(f"    x = x * 1.0001 + {i}.0" for i in range(400))  # seconds to compile
    (tmp_path / "probe_module.py").write_text(
        f"from numba import njit\n\n@njit(cache=True)\ndef slow(x):\n{body}\n    return x\n"
    )
    child = int(_run(ORPHAN, tmp_path).split()[0])
    try:
        psutil.Process(child).wait(timeout=10)
    except psutil.NoSuchProcess:
        pass
    assert not psutil.pid_exists(child) or psutil.Process(child).status() == "zombie"
    assert not list((tmp_path / "cache").rglob("*.nbc"))  # killed before it saved anything
