"""Shared fixtures: robot models are loaded once per test session; a session on several xdist
workers first compiles the kernels into numba's cache, two halves at once (warm_kernels.py)."""

from __future__ import annotations

import functools
import os
import subprocess
import sys
from pathlib import Path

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


def pytest_configure(config: pytest.Config) -> None:
    """On the xdist controller of a session with several workers: warm the kernel cache with
    both halves of :mod:`warm_kernels` in parallel before the workers start (a warm cache makes
    this a few seconds)."""
    workers = getattr(config.option, "numprocesses", None)
    if hasattr(config, "workerinput") or not workers or workers == 1:
        return
    script = Path(__file__).with_name("warm_kernels.py")
    root = str(config.rootpath)  # the copy of the packages the tests import, and its cache
    environment = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([root, os.environ.get("PYTHONPATH", "")]),
    }
    halves = [
        subprocess.Popen(
            [sys.executable, str(script), half],
            cwd=root,
            env=environment,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        for half in ("paper", "worlds")
    ]
    for process in halves:
        process.wait()
