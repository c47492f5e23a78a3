"""Compile the kernels a test session needs into numba's on-disk cache, one half per process.

``python tests/warm_kernels.py paper`` runs every registered controller for a few steps of the
paper's case (the compiled step of each law on the rigid plant); ``... worlds`` runs each on
ur5-plane in the realistic and a unilateral world (the contact plant, the encoders, the
controller's own model). ``conftest.pytest_configure`` starts both at once before the xdist
workers start, so that the two cores compile different kernels instead of both compiling the
same ones when their first tests meet them; the tests then load them from the cache. A run that
fails here is the tests' business: this script only warms.
"""

from __future__ import annotations

import logging
import sys

from hybridctl import registry
from hybridctl.exceptions import HybridControlError
from hybridctl.scenarios import SCENARIOS
from hybridctl.world import World

WORLDS = ({"preset": "realistic"}, {"contact": {"model": "unilateral", "friction": 0.2}})
"""The worlds of the ``worlds`` half."""


def warm(half: str) -> None:
    """Run every controller briefly in the cases of ``half`` (``paper`` or ``worlds``)."""
    logging.disable(logging.WARNING)
    for name in registry.CONTROLLERS:
        if half == "paper":
            runs = [
                (SCENARIOS["paper"](t_end=3e-4, controller=name, sensor=sensor), None)
                for sensor in ("ideal", "sampled")
            ]
        else:
            scenario = SCENARIOS["ur5-plane"](t_end=3e-3, controller=name)
            runs = [(scenario, World.from_table(table)) for table in WORLDS]
        for scenario, world in runs:
            try:
                scenario.run(progress=False, world=world)
            except HybridControlError:
                continue


if __name__ == "__main__":
    warm(sys.argv[1])
