"""Shared fixtures: robot models are loaded once per test session."""

from __future__ import annotations

import functools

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
