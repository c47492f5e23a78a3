"""examples/own_compiled_controller.py: a user's law of ten lines runs on the compiled stepper,
and its object API runs the same kernel."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from hybridctl import simulate
from hybridctl.hooks import law_kernel
from hybridctl.simulation.options import SimulationOptions

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

import own_compiled_controller as example


def _run(stepper: str):
    scenario = example.scenario(0.2)
    return simulate(
        scenario.plant,
        scenario.controller,
        scenario.q0,
        scenario.v0,
        t_end=scenario.t_end,
        dt=scenario.dt,
        progress=False,
        options=SimulationOptions(stepper=stepper),
    )


def test_the_example_law_runs_compiled_and_holds_the_surface():
    compiled = _run("compiled")  # raises where a component has no compiled form
    error = np.linalg.norm(compiled.q - compiled.q_d, axis=1).max()
    assert error < 5e-3  # rad: the PD at ω = 30 rad/s tracks the circle
    assert np.abs(compiled.lam[:, 0] - compiled.lam_d[:, 0]).max() < 0.5
    assert law_kernel(example.JointPDLaw) is example.joint_pd_command


def test_its_object_api_runs_the_same_kernel():
    compiled, by_object = _run("compiled"), _run("object")
    np.testing.assert_allclose(by_object.tau, compiled.tau, rtol=0, atol=1e-8)


def test_a_record_without_a_kernel_names_the_decorator():
    from typing import NamedTuple

    class Unlinked(NamedTuple):
        k: float

    with pytest.raises(KeyError, match=r"decorate its kernel with @compiled_law\(Unlinked\)"):
        law_kernel(Unlinked)


def test_a_law_of_ones_own_leaves_the_shared_cache_readable_by_every_process(tmp_path):
    """numba rebuilds every type of a compiled function's cache index when it reads it: an entry
    for the example's record in the step's shared index would make every process that cannot
    import the example fail (ModuleNotFoundError). The step's parts for such a law compile in
    the process; only the example's own kernel is cached, in its own folder."""
    import subprocess

    from robots.compile_cache import cache_folder

    _run("compiled")
    indexes = [path for path in cache_folder().rglob("*.nbi") if "examples_" not in str(path)]
    assert indexes, "the step's parts were not cached"
    assert not [path for path in indexes if b"own_compiled_controller" in path.read_bytes()]
    script = (
        "from hybridctl.scenarios import get_scenario;"
        "get_scenario('ur5-plane', t_end=0.01).run(progress=False)"
    )
    completed = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=600, cwd=tmp_path
    )
    assert completed.returncode == 0, completed.stderr[-2000:]
