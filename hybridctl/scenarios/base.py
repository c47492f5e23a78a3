"""A scenario: what one run needs (plant, controller, initial state, timing), and its claims."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from constraints import Constraint
from hybridctl.controllers.base import Controller
from hybridctl.exceptions import SimulationDiverged
from hybridctl.hardware import Hardware
from hybridctl.hardware.sensors import ForceSensor
from hybridctl.plant.base import Plant
from hybridctl.results.result import SimulationResult
from hybridctl.simulation import SimulationOptions, simulate

if TYPE_CHECKING:
    from hybridctl.world.spec import World

__all__ = ["Claim", "Scenario"]


def _nominal_world() -> World:
    """The idealised world; :mod:`hybridctl.world` (pydantic, the world's specs, slow to
    import) is imported only for a run given a world."""
    from hybridctl.world.spec import World

    return World.preset("nominal")


logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Claim:
    """One line of a claims table: what is claimed, what the run measured, whether it holds."""

    name: str
    """Short label."""
    claimed: str
    """The claim as stated (by the paper or the scenario)."""
    measured: float
    """What this run measured."""
    unit: str
    """Unit of ``measured``."""
    holds: bool | None
    """True/False against the claim; None for a figure reported without a claim."""
    note: str = ""
    """How it was measured (window, exclusions)."""
    verdict: str = ""
    """What the table says in place of yes / NO / — (``"at the limit"`` for a saturated
    torque, which neither holds nor fails)."""
    kind: str = ""
    """What it measures, for the advice after a run (:mod:`hybridctl.results.advice`): ``"tool"``,
    ``"force"``, ``"constraint"``, ``"orientation"``, ``"torque"``, ``"contact"`` (time out of
    contact), or empty."""


def finite_claim(result: Any) -> Claim:
    """Every logged signal of ``result`` finite, beside the count of rank-loss steps."""
    return Claim(
        "finite",
        "no NaN",
        float(result.rank_deficient.sum()),
        "rank-loss steps",
        bool(result.is_finite()),
        "every logged signal finite",
    )


def residual_claim(residual: Any) -> Claim:
    """Eq. (1) re-derived from the logged torques (a :meth:`~hybridctl.results.result.
    SimulationResult.dynamics_residual`) to 1e-6 relative."""
    return Claim(
        "dynamics residual",
        "eq. (1) holds",
        residual.relative,
        "relative",
        residual.passes(1e-6),
        f"{residual.skipped_rank_deficient} rank-loss steps left out",
    )


@dataclass
class Scenario:
    """A runnable case.

    Attributes:
        name: scenario name (``paper``, ``ur5-plane`` …).
        description: one sentence.
        constraint: the plant's constraint (the controller holds its own model).
        plant: the plant.
        controller: the feedback law.
        q0, v0: initial state.
        t_end, dt: duration and step [s].
        sensor: force sensor.
        integrator: integrator name.
        claims: function of the result returning the claims table.
        settings: JSON-serialisable choices (friction, plant kind …) for the metadata.
        rank_loss_window: σ_min(J_b) below which figures shade (and force metrics leave out)
            samples near rank loss; None when the scenario has none.
    """

    name: str
    description: str
    constraint: Constraint
    plant: Plant
    controller: Controller
    q0: np.ndarray
    v0: np.ndarray | None
    t_end: float
    dt: float
    sensor: ForceSensor
    integrator: str = "semi-implicit-euler"
    claims: Callable[[SimulationResult], list[Claim]] = field(default=lambda result: [])
    settings: dict[str, Any] = field(default_factory=dict)
    rank_loss_window: float | None = None
    world: World | None = None
    """The world the plant simulates (a scenario file's ``[world]``); None: the idealised one."""
    sides: np.ndarray | None = None
    """The tool's side s_i = ±1 of each surface (:mod:`hybridctl.world.sign`), read from the
    scenario's posture; None: read at q0."""

    def run(
        self,
        progress: bool | None = None,
        observer: Any = None,
        *,
        world: World | None = None,
        folder: str | Path | None = None,
    ) -> SimulationResult:
        """Simulate the scenario; the wall-clock time goes into the metadata.

        Args:
            progress: progress bar (see :func:`hybridctl.simulate`).
            observer: ``observer(t, q, v, λ)`` after every step (see :func:`hybridctl.simulate`).
            world: the world the plant simulates (:mod:`hybridctl.world`): the plant on the true
                arm and surfaces, the world's hardware (force sensor, encoders, actuators,
                control rate); the controller keeps its nominal model. None: the scenario's
                own :attr:`world`; the ``nominal`` world: the scenario's own plant and sensor.
            folder: where the true arm's ``plant.urdf`` is written (the run's output folder).
        """
        start = time.perf_counter()
        plant, q0, hardware = self.plant, self.q0, Hardware(sensor=self.sensor)
        metadata: dict[str, Any] = {"scenario": self.name, "settings": self.settings}
        world = self.world if world is None else world
        if world is not None and world != _nominal_world():
            from hybridctl.world.components import world_run
            from hybridctl.world.sign import tool_sides

            setup = world_run(world, self.plant, self.q0, self.dt, folder, self.sides)
            self._warn_of_pulls(setup.plant)
            plant, q0, hardware = setup.plant, setup.q0, setup.hardware
            metadata["world"] = setup.true.describe()
            metadata["contact_sides"] = (
                tool_sides(self.constraint, self.q0) if self.sides is None else self.sides
            ).tolist()
            metadata["nominal_robot"] = self.constraint.robot.describe()
            metadata["nominal_constraint"] = self.constraint.describe()
        result = simulate(
            plant,
            self.controller,
            q0,
            self.v0,
            t_end=self.t_end,
            dt=self.dt,
            hardware=hardware,
            observer=observer,
            progress=progress,
            options=SimulationOptions(integrator=self.integrator, metadata=metadata),
        )
        result.metadata["wall_time_s"] = time.perf_counter() - start
        result.plant_constraint = plant.constraint
        result.plant = plant
        logger.info(
            "%s: %d steps in %.2f s", self.name, len(result), result.metadata["wall_time_s"]
        )
        return result

    def warm_up(self, world: World | None = None) -> None:
        """Two steps of the scenario (in ``world``, as :meth:`run`), so that what its arm, law,
        plant and sensor compile is compiled, or loaded from numba's disk cache, before a run
        that is timed (a comparison's) or that runs in other processes (a study's workers). A
        run that stops there is left for the real run to report."""
        try:
            replace(self, t_end=2 * self.dt).run(progress=False, world=world)
        except SimulationDiverged:
            logger.debug("the warm-up of %s stopped; its run will say why", self.name)

    def _warn_of_pulls(self, plant: Plant) -> None:
        """Warn, before the run, where the desired force would need the surface to pull (a
        contact that can let go cannot: the tool will leave it); nothing for a contact that
        holds both ways."""
        push_sign = plant.contact_description().push_sign
        if not np.any(push_sign):
            return
        steps = max(2, round(self.t_end / max(self.dt, 1e-3)) + 1)
        times = np.linspace(0.0, self.t_end, min(steps, 2001))
        pulls = [t for t in times if np.any(push_sign * self.controller.reference.at(t).lam < 0.0)]
        if pulls:
            logger.warning(
                "%s: the desired force pulls the tool (λ_d of the side that only pushes) over "
                "%.0f %% of the run, from t = %.3g s: a surface that can let go cannot pull, so "
                "the tool will lift off there",
                self.name,
                100.0 * len(pulls) / len(times),
                pulls[0],
            )
