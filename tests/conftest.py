"""Shared fixtures: robot models are loaded once per test session."""

from __future__ import annotations

import functools
import signal

import numpy as np
import pytest

import robots

PANDA_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")

# The arms of the test matrix: name -> load() keyword arguments.
ARMS = {
    "paper_2link": {},
    "ur5": {},
    "panda": {"locked_joints": PANDA_FINGERS},
    "z1": {"locked_joints": ("jointGripper",)},
}


@functools.cache
def load_arm(name: str) -> robots.Robot:
    """Load (once) one of the arms of the test matrix."""
    return robots.load(name, **ARMS.get(name, {}))


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)


@pytest.fixture(scope="session")
def ur5_fnn_smc_file(tmp_path_factory):
    """ur5-plane as a scenario file whose controller is the paper's law with the per-joint gains
    the file shipped with before the sampled-data law (tests/golden/recorded_controllers.toml):
    for tests of per-joint gain keys (lists, scales)."""
    from golden.compare import RECORDED_CONTROLLERS

    from hybridctl.scenarios import SCENARIO_FILES, load_spec
    from hybridctl.toml_file import toml_text

    spec = load_spec(SCENARIO_FILES["ur5-plane"])
    spec["controller"] = dict(RECORDED_CONTROLLERS["ur5-plane"])
    path = tmp_path_factory.mktemp("scenarios") / "ur5-plane.toml"
    path.write_text(toml_text(spec, "ur5-plane with the paper's law (tests)"))
    return path


def with_ctrl_c() -> None:
    """``preexec_fn`` of a subprocess that a test ends with SIGINT: Ctrl-C handled as at a
    terminal, even where the suite itself was started with SIGINT ignored (a background job of
    a shell without job control), which the subprocess would otherwise inherit."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.fixture
def python_sigint_handler():
    """Python's own SIGINT handler for the test, whatever the suite was started with."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)
