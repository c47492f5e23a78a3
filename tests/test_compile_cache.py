"""The compiled kernels' cache is keyed on the sources (robots/compile_cache.py): an edit of a
function in one file reaches a kernel of another file that calls it, on the next run."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numba

from robots.compile_cache import OPTIMISATION_LEVEL, PACKAGES, cache_folder, source_hash

ROOT = Path(__file__).resolve().parent.parent

PROBE = """
import numpy as np
import robots.compile_cache
from constraints.kernels import particular_solution
print(robots.compile_cache.__file__)
J = np.array([[1.0, 2.0, 0.5], [0.0, 1.0, 3.0]])
print(particular_solution(J, np.array([3.0, 1.0]), np.array([1, 2]), False)[1])
"""
"""A kernel of constraints/kernels.py whose solve is constraints/linalg.py's."""


def _probe(source: Path, cache: Path) -> float:
    env = dict(os.environ, PYTHONPATH=str(source), NUMBA_CACHE_DIR=str(cache))
    done = subprocess.run(
        [sys.executable, "-c", PROBE],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        cwd=source,  # not the checkout: its packages would come first on sys.path
    )
    assert done.returncode == 0, done.stderr[-2000:]
    module, value = done.stdout.split()[-2:]
    assert Path(module).is_relative_to(source), module
    return float(value)


def test_an_edit_in_another_file_reaches_the_next_run(tmp_path):
    source = tmp_path / "src"
    for package in PACKAGES:
        shutil.copytree(ROOT / package, source / package, ignore=shutil.ignore_patterns("*.pyc"))
    cache = tmp_path / "cache"
    before = _probe(source, cache)
    assert _probe(source, cache) == before  # the second run loads the cache
    linalg = source / "constraints" / "linalg.py"
    text = linalg.read_text()
    start = text.index("def solve(")
    end = text.index("    return X\n", start)
    linalg.write_text(text[:end] + "    return 2.0 * X\n" + text[end + len("    return X\n") :])
    assert _probe(source, cache) == 2.0 * before
    assert len([p for p in cache.iterdir() if p.name.startswith("hybridctl-")]) == 2


def test_the_cache_folder_follows_the_sources_and_numba_uses_it(tmp_path):
    assert numba.config.CACHE_DIR == str(cache_folder())
    assert cache_folder().name.endswith(f"{source_hash()}-o{int(numba.config.OPT)}")
    for package in PACKAGES:
        shutil.copytree(ROOT / package, tmp_path / package, ignore=shutil.ignore_patterns("*.pyc"))
    assert source_hash(tmp_path) == source_hash()
    (tmp_path / "hybridctl" / "kernels.py").write_text("# edited\n", encoding="utf-8")
    assert source_hash(tmp_path) != source_hash()


def test_the_kernels_compile_at_the_library_s_optimisation_level_unless_numba_opt_is_set():
    probe = "import hybridctl, numba; print(int(numba.config.OPT))"
    environment = {k: v for k, v in os.environ.items() if k != "NUMBA_OPT"}
    default = subprocess.run(
        [sys.executable, "-c", probe], env=environment, capture_output=True, text=True, check=True
    )
    assert default.stdout.strip() == str(OPTIMISATION_LEVEL)
    given = subprocess.run(
        [sys.executable, "-c", probe],
        env={**environment, "NUMBA_OPT": "2"},
        capture_output=True,
        text=True,
        check=True,
    )
    assert given.stdout.strip() == "2"


RACE = """
import sys, time
import robots.compile_cache
from numba.core import caching
sys.path.insert(0, sys.argv[1])
if sys.argv[3] == "unlocked":
    caching.IndexDataCacheFile.save = caching.IndexDataCacheFile.save.__wrapped__
load = caching.IndexDataCacheFile._load_index

def slow_load(self):  # the race's window, widened: the index read, then a second's pause
    index = load(self)
    if sys.argv[2] != "check":
        time.sleep(1.0)
    return index

caching.IndexDataCacheFile._load_index = slow_load
from probe_module import twice
if sys.argv[2] == "check":
    stats = twice.stats
    print(twice(3), twice(3.5), sum(stats.cache_hits.values()), sum(stats.cache_misses.values()))
else:
    print(twice(3 if sys.argv[2] == "int" else 3.5))
"""
"""Compiles (or, with ``check``, loads) the two signatures of one cached function."""


def _race(tmp_path: Path, lock: str) -> str:
    folder = tmp_path / lock
    folder.mkdir()
    (folder / "probe_module.py").write_text(
        "from numba import njit\n\n@njit(cache=True)\ndef twice(x):\n    return 2 * x\n"
    )
    env = dict(os.environ, NUMBA_CACHE_DIR=str(folder / "cache"))
    command = [sys.executable, "-c", RACE, str(folder)]
    racing = [
        subprocess.Popen([*command, kind, lock], env=env, stdout=subprocess.PIPE, text=True)
        for kind in ("int", "float")
    ]
    assert [process.wait(timeout=300) for process in racing] == [0, 0]
    return subprocess.run(
        [*command, "check", lock], env=env, capture_output=True, text=True, check=True
    ).stdout


def test_two_processes_saving_one_function_at_once_both_keep_their_entry(tmp_path):
    # numba alone: both read the empty index, and the second write loses the first's entry
    # (or gives it the other's data file); with the save lock both entries load afterwards
    assert _race(tmp_path, "locked").split() == ["6", "7.0", "2", "0"]  # hits, misses
    unlocked = _race(tmp_path, "unlocked").split()
    assert unlocked[:2] == ["6", "7.0"] and int(unlocked[3]) > 0  # one had to compile again
