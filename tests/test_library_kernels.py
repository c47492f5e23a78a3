"""What a first run compiles before its scenario is built (hybridctl/simulation/
library_kernels.py) is what the build and the step then call: the kernels a scenario's build
calls from Python, for the types it calls them with, and the run's parts for a template run
whose types are every run's."""

from __future__ import annotations

import json
import subprocess
import sys

import numba
import pytest

from hybridctl.scenarios import SCENARIOS, get_scenario
from hybridctl.simulation import compiled_step
from hybridctl.simulation.compiled_setup import template_run_fields
from hybridctl.simulation.library_kernels import ORIENTATION_KERNELS, SURFACE_KERNELS
from hybridctl.world import World

RECORD = """
import json, logging, sys
logging.disable(logging.WARNING)
from numba.core.dispatcher import Dispatcher
import hybridctl.scenarios.spec as spec

spec.compile_library_kernels = lambda **_: None  # only the build's own calls compile
calls = []
compile_for_args = Dispatcher._compile_for_args


def recorded(self, *args, **kws):
    calls.append((self.py_func.__module__, self.py_func.__qualname__,
                  str(tuple(self.typeof_pyval(a) for a in args))))
    return compile_for_args(self, *args, **kws)


Dispatcher._compile_for_args = recorded
from hybridctl.scenarios import get_scenario

found = {}
for name in sys.argv[1:]:
    del calls[:]
    rows = get_scenario(name, t_end=0.1).constraint.row_meanings()
    library = [c for c in calls if c[0].split(".")[0] in ("robots", "constraints", "hybridctl")]
    found[name] = {"orientation": any(r.quantity == "torque" for r in rows), "calls": library}
print(json.dumps(found))
"""


def _named(jobs) -> set[tuple[str, str, str]]:
    return {
        (kernel.py_func.__module__, kernel.py_func.__qualname__, str(signature))
        for kernel, signature in jobs
    }


@pytest.fixture(scope="module")
def build_calls() -> dict[str, tuple[bool, set[tuple[str, str, str]]]]:
    """Each shipped scenario's build: whether its constraint has orientation rows, and the
    library's kernels it called from Python with the types, where the call needed a compiled
    entry (every first call in a fresh process on a warm cache)."""
    names = [name for name in SCENARIOS if name not in ("paper", "paper-push")]
    out = subprocess.run(
        [sys.executable, "-c", RECORD, *names],
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    ).stdout
    return {
        name: (built["orientation"], {tuple(call) for call in built["calls"]})
        for name, built in json.loads(out).items()
    }


def test_every_kernel_a_build_calls_is_compiled_ahead_for_its_types(build_calls) -> None:
    """A build without orientation rows calls only the surface kernels."""
    assert sum(not orientation for orientation, _ in build_calls.values()) >= 4
    assert sum(orientation for orientation, _ in build_calls.values()) >= 2
    for name, (orientation, calls) in build_calls.items():
        ahead = _named(SURFACE_KERNELS) | (_named(ORIENTATION_KERNELS) if orientation else set())
        assert calls <= ahead, f"{name}: not compiled ahead: {calls - ahead}"


def test_every_kernel_compiled_ahead_is_one_a_build_calls(build_calls) -> None:
    """No entry compiles for nothing: each is called by some shipped build."""
    called = set().union(*(calls for _, calls in build_calls.values()))
    assert _named(SURFACE_KERNELS) | _named(ORIENTATION_KERNELS) <= called


def test_every_run_has_the_template_s_types(monkeypatch) -> None:
    """What compiles before the build for the template run (its constructor, ``command``,
    ``advance``) is
    what every run calls: a run's fields have the template's numba types, whatever the arm,
    the constraint, the law, the world and the encoders (the controller's own model)."""
    built = []
    construct = compiled_step.new_run

    def recorded(fields):
        built.append(tuple(numba.typeof(field) for field in fields))
        return construct(fields)

    monkeypatch.setattr(compiled_step, "new_run", recorded)
    for name, world in (("paper", None), ("ur5-plane", "realistic"), ("ur5-probe", None)):
        scenario = get_scenario(name, t_end=0.002)
        scenario.run(progress=False, world=None if world is None else World.preset(world))
    template = tuple(numba.typeof(field) for field in template_run_fields())
    assert len(built) == 3 and all(types == template for types in built)
    _, constructor, command, advance = compiled_step.run_jobs(template_run_fields())
    assert constructor[1] in compiled_step._make_run.overloads
    assert command[1] in compiled_step.command.overloads
    assert list(compiled_step.advance.overloads) == [advance[1]]  # one for the three runs
