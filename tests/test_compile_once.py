"""Each step function compiles once per run's types: no second specialisation for a literal or
an omitted argument, and ``compare`` shares its laws' compilations with a forked helper, each
law compiled by whichever process reaches it first (hybridctl/children.py::SharedWork, which
hybridctl/results/comparison.py and the first run's compile_ahead.py use)."""

from __future__ import annotations

import gc
import logging
import os
import subprocess
import sys
from pathlib import Path

from numba.core.registry import CPUDispatcher

from hybridctl.scenarios import get_scenario
from hybridctl.world import World

LIBRARY = ("constraints", "hybridctl", "robots")


def _specialised_for_a_constant(dispatcher: CPUDispatcher) -> bool:
    signatures = [tuple(str(argument) for argument in s) for s in dispatcher.signatures]
    constant = [s for s in signatures if any("Literal" in a or "omitted" in a for a in s)]
    return bool(constant) and len(signatures) > 1


def test_no_library_kernel_compiles_again_for_a_literal_or_an_omitted_argument() -> None:
    logging.disable(logging.WARNING)
    try:
        get_scenario("ur5-plane", t_end=0.01).run(progress=False)
        get_scenario("ur5-plane", t_end=0.01).run(progress=False, world=World.preset("realistic"))
    finally:
        logging.disable(logging.NOTSET)
    twice = sorted(
        f"{d.py_func.__module__}.{d.py_func.__name__}: {d.signatures}"
        for d in gc.get_objects()
        if issubclass(type(d), CPUDispatcher)  # type(): isinstance reads a dead weak proxy
        and (d.py_func.__module__ or "").startswith(LIBRARY)
        and _specialised_for_a_constant(d)
    )
    assert twice == []


SHARED = """
import os, sys, time
from hybridctl.children import SharedWork, fork_helper
from pathlib import Path

folder, record = Path(sys.argv[1]), Path(sys.argv[2])


def warm_up(scenario, world):  # stands for a law's compilation: 0.2 s, recorded per process
    start = time.monotonic()
    time.sleep(0.2)
    with open(record, "a") as out:
        out.write(f"{os.getpid()} {scenario} {start} {time.monotonic()}\\n")


names = [f"law{i}" for i in range(8)]
shared = SharedWork(folder, len(names))
helper = fork_helper(lambda: shared.help(lambda index: warm_up(names[index], None)))
assert helper is not None
for index, name in enumerate(names):
    shared.take(index, lambda name=name: warm_up(name, None))
os.waitpid(helper, 0)
print(os.getpid())
"""


def test_compare_s_helper_takes_the_laws_from_the_end_and_the_parent_waits_for_it(
    tmp_path: Path,
) -> None:
    record = tmp_path / "record"
    done = subprocess.run(
        [sys.executable, "-c", SHARED, str(tmp_path), str(record)],
        capture_output=True,
        text=True,
        timeout=120,
        env=dict(os.environ),
    )
    assert done.returncode == 0, done.stderr
    parent = done.stdout.split()[-1]
    rows = [line.split() for line in record.read_text().splitlines()]
    by_helper = {name: (float(a), float(b)) for pid, name, a, b in rows if pid != parent}
    by_parent = {name: (float(a), float(b)) for pid, name, a, b in rows if pid == parent}
    assert len(by_parent) == 8  # the parent warms every law up (a law the helper did, from cache)
    helped = sorted(int(name[3:]) for name in by_helper)
    assert helped and helped == list(range(8 - len(helped), 8))  # a run of laws from the end
    assert len(helped) < 8
    for name, (_, helper_end) in by_helper.items():
        assert by_parent[name][0] >= helper_end  # the parent waited for the helper's
