r"""The paper's canonical case (section 4): planar 2-link arm, tip on the wall x = 0.

- arm ``paper_2link`` (point masses, l = 1 m, m = 1 kg, g = 9.8 m/s² along −y);
- constraint Φ(q) = l1 cos q1 + l2 cos(q1 + q2) = 0, independent joint q1, branch
  q2 = π − 2 q1 (``branch_hint = [1, −2]``: the start q = (0, π) is where the branches cross);
- reference q_d1 = sin t, λ_d = 10 sin t; initial state (q1, q̇1) = (0, 0);
- disturbance d = [3 sin 4πt, 2 sin 5πt] N·m;
- friction (not given by the paper; our choice): viscous 0.5 N·m·s/rad plus Coulomb 0.3 N·m
  smoothed over 0.01 rad/s, on both joints;
- gains: the paper's (:meth:`~hybridctl.controllers.gains.FNNSMCGains.paper`; a law whose gains
  have a ``paper()`` gets those, any other is sized from the arm: :func:`paper_gains`).

The plant is rigid in the ``"reduced"`` formulation by default, which keeps the motion on the
paper's branch through every crossing of q1 = 0 (see :mod:`hybridctl.plant.rigid`).

**In a world** (``paper --world realistic``: the ``paper-realistic`` groove of
:mod:`hybridctl.world.presets`), on another plant and for ``paper-push`` the default law is
``fnn-smc-sampled``, sized to the run (the paper's printed gains are for the idealised
reproduction), and the controller's model holds its tangent basis over the band
σ_min(J_b) < :data:`HOLD_BAND` around the fold: a plant that lets the tool off Φ = 0 puts the
measured state a little off the branch, and there J_b's ratio, of two numbers that both vanish
at the fold, no longer says which branch the arm is on.

**paper-push** is the one-sided variant: the wall pushes the tool with F_d = 15 + 10 sin t > 0
(λ_d = −F_d: the tool is on the side ∇φ = +x points to, :mod:`hybridctl.world.sign`), which a
wall that can let go (``paper-wall``) can follow away from the fold. At the fold itself no wall
can push: there x ≈ q1 (q2 − π) + (q2 − π)²/2 ≥ 0 for q1 = 0, so the tip cannot press into the
wall at all, and contact opens for a moment at each crossing.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import MISSING, fields
from typing import TYPE_CHECKING, Any

import numpy as np

import robots
from constraints import Plane, SurfaceConstraint
from hybridctl import registry
from hybridctl.exceptions import InvalidParameterError, ScenarioError
from hybridctl.plant import JointFriction, PaperDisturbance
from hybridctl.references import PaperReference
from hybridctl.results.result import SimulationResult
from hybridctl.scenarios.base import Claim, Scenario, residual_claim

if TYPE_CHECKING:
    from hybridctl.world.spec import World

__all__ = [
    "CLAIMS_FROM",
    "HOLD_BAND",
    "PAPER_FRICTION",
    "PUSH_OFFSET",
    "RANK_LOSS_WINDOW",
    "paper_claims",
    "paper_constraint",
    "paper_gains",
    "paper_scenario",
]

logger = logging.getLogger(__name__)

PAPER_FRICTION = JointFriction(viscous=0.5, coulomb=0.3, smoothing_velocity=0.01)
"""Friction of the canonical case (the paper gives none): 0.5 N·m·s/rad + 0.3 N·m tanh(q̇/0.01)."""

RANK_LOSS_WINDOW = 0.1
"""Force metrics leave out samples with σ_min(J_b) = |sin q1| below this [m/rad] (|q1| < 0.1 rad
around each crossing, where λ grows like 1/|sin q1|: docs/paper-notes.md item 3), and also give
the full figure."""


HOLD_BAND = 0.03
"""σ_min(J_b) [m/rad] below which the controller's model holds its tangent basis in a world or on
a plant other than the rigid one (module docstring): some ten times the branch error of a
compliant run there (1e-3 rad of q2), so that |q1| ≲ 0.015 rad around each crossing."""

PUSH_OFFSET = 15.0
"""F_0 [N] of paper-push's F_d = F_0 + 10 sin t, a push at every instant."""


def paper_constraint(rank_tolerance: float = 1e-6) -> SurfaceConstraint:
    """The wall x = 0 on the tip of ``paper_2link``, independent joint q1, on the paper's branch;
    σ_min(J_b) below ``rank_tolerance`` [m/rad] counts as rank loss (:data:`HOLD_BAND` beyond
    the reproduction)."""
    arm = robots.load("paper_2link")
    return SurfaceConstraint(
        arm,
        Plane([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
        independent_joints=["joint1"],
        branch_hint=[1.0, -2.0],
        rank_tolerance=rank_tolerance,
    )


def paper_gains(controller: str) -> dict[str, Any]:
    """The gains of ``controller`` on the paper's case, as a table of settings: the fields where
    its gains' ``paper()`` (:meth:`~hybridctl.controllers.gains.FNNSMCGains.paper`,
    :meth:`~hybridctl.controllers.gains.ComputedTorqueGains.paper`) differ from the type's
    defaults; empty (every gain sized from the arm) for a law without one."""
    gains = registry.CONTROLLERS[controller].gains
    paper = getattr(gains, "paper", None)
    if paper is None:
        return {}
    chosen = paper()
    return {
        f.name: getattr(chosen, f.name)
        for f in fields(chosen)
        if f.default is MISSING or getattr(chosen, f.name) != f.default
    }


def paper_scenario(
    *,
    controller: str | None = None,
    plant: str = "rigid",
    sensor: str = "ideal",
    t_end: float = 10.0,
    dt: float = 1e-4,
    stiffness: float = 1e6,
    world: Mapping[str, Any] | World | None = None,
    push: bool = False,
) -> Scenario:
    """Build the canonical case.

    Args:
        controller: a name of :data:`hybridctl.registry.CONTROLLERS`, with the paper's gains
            (:func:`paper_gains`); None: ``fnn-smc`` (the paper's law) for the reproduction (the
            rigid plant in the idealised world), ``fnn-smc-sampled`` for anything else
            (another plant, a world, ``paper-push``).
        plant: ``"rigid"``, ``"compliant"`` (a spring-damper wall of ``stiffness`` [N/m],
            critically damped for a 1 kg tip) or ``"mujoco"`` (MuJoCo's contact, which only
            pushes: the paper's λ_d = 10 sin t pulls half of the time).
        sensor: ``"ideal"`` (force loop solved jointly) or ``"sampled"`` (previous step's λ).
        t_end, dt: duration and step [s].
        world: the world the plant simulates (a ``[world]`` table or a
            :class:`~hybridctl.world.World`); the idealised one when None.
        push: the one-sided variant ``paper-push`` (F_d = 15 + 10 sin t, module docstring).
    """
    chosen_world = _world(world)
    idealised = plant == "rigid" and (chosen_world is None or chosen_world == _nominal())
    if controller is None:
        controller = "fnn-smc" if idealised and not push else "fnn-smc-sampled"
    wall = paper_constraint(1e-6 if idealised else HOLD_BAND)
    reference = (
        PaperReference(force_amplitude=-10.0, force_offset=-PUSH_OFFSET)
        if push
        else PaperReference()
    )
    settings = {
        "rigid": {"formulation": "reduced"},
        "compliant": {"stiffness": stiffness},
        "mujoco": {"dt": dt},
    }.get(plant, {})
    try:
        plant_object = registry.plant(plant, wall, PAPER_FRICTION, PaperDisturbance(), settings)
        gains = paper_gains(controller) if controller in registry.CONTROLLERS else None
        controller_object = registry.controller(controller, wall, reference, gains)
        sensor_object = registry.sensor(sensor)
    except InvalidParameterError as error:
        raise ScenarioError(f"paper scenario: {error}") from None
    return Scenario(
        name="paper-push" if push else "paper",
        description=(
            "the paper's arm pushed by its wall with F_d = 15 + 10 sin t N (one-sided variant)"
            if push
            else "Wang & Sun's planar 2-link arm with its tip on the wall x = 0 (section 4)"
        ),
        constraint=wall,
        plant=plant_object,
        controller=controller_object,
        q0=np.array([0.0, np.pi]),
        v0=None,
        t_end=t_end,
        dt=dt,
        sensor=sensor_object,
        claims=paper_claims,
        settings={
            "controller": controller,
            "plant": plant,
            "sensor": sensor,
            "friction": PAPER_FRICTION.describe(),
            "rank_loss_window": RANK_LOSS_WINDOW,
        },
        rank_loss_window=RANK_LOSS_WINDOW,
        world=chosen_world,
    )


CLAIMS_FROM = 0.2
"""Start of the paper's claims window [s] (its figures' errors after the initial transient)."""


def _crossings(result: SimulationResult) -> int:
    q1 = result.q[:, 0]
    return int(np.count_nonzero(np.diff(np.sign(q1[q1 != 0.0]))))


def paper_claims(result: SimulationResult) -> list[Claim]:
    """The paper's claims against this run (section 4.2 and the abstract), after
    :data:`CLAIMS_FROM`; over the whole run where it ends before that (logged at INFO: the
    table says the window)."""
    t_from = CLAIMS_FROM
    if result.t[-1] <= CLAIMS_FROM:
        logger.info(
            "the run ends at %g s, before the claims window (t ≥ %g s): its claims are measured "
            "over the whole run",
            result.t[-1],
            CLAIMS_FROM,
        )
        t_from = 0.0
    position = result.joint_tracking_error(t_from)
    velocity = result.joint_velocity_error(t_from)
    window = result.window(t_from, RANK_LOSS_WINDOW)
    excluded = 100.0 * (1.0 - window.sum() / max(1, (result.t >= t_from).sum()))
    force_windowed = result.force_tracking_error(t_from, RANK_LOSS_WINDOW)
    force_all = result.force_tracking_error(t_from)
    residual = result.dynamics_residual()
    window_note = (
        f"t ≥ {t_from:g} s, leaving out σ_min(J_b) < {RANK_LOSS_WINDOW} m/rad "
        f"(|q1| < {np.arcsin(RANK_LOSS_WINDOW):.3f} rad at each crossing, "
        f"{excluded:.1f} % of samples)"
    )
    windowed = bool(window.any())
    if not windowed:
        window_note = f"no sample in the window (NaN): {window_note}"
        force_windowed = float("nan")
    force_rms = result.force_rms_error(t_from, RANK_LOSS_WINDOW) if windowed else float("nan")
    return [
        Claim(
            "joint 1 angle error",
            "≤ 0.003 rad after 0.2 s",
            float(position[0]),
            "rad",
            bool(position[0] <= 3e-3),
            f"max |q1 − q_d1|, t ≥ {t_from:g} s",
        ),
        Claim(
            "joint 2 angle error",
            "≤ 0.003 rad (each joint)",
            float(position[1]),
            "rad",
            bool(position[1] <= 3e-3),
            f"max |q2 − q_d2|, t ≥ {t_from:g} s (q2 = π − 2 q1)",
        ),
        Claim(
            "joint 1 velocity error",
            "tracked well (no figure given)",
            float(velocity[0]),
            "rad/s",
            None,
            f"max |q̇1 − q̇_d1|, t ≥ {t_from:g} s",
        ),
        Claim(
            "force error (windowed)",
            "≤ 0.001 N after 0.2 s",
            force_windowed,
            "N",
            bool(force_windowed <= 1e-3) if windowed else None,
            "max |λ − λ_d|, " + window_note,
        ),
        Claim(
            "force error (all samples)",
            "≤ 0.001 N after 0.2 s",
            force_all,
            "N",
            bool(force_all <= 1e-3),
            f"max |λ − λ_d|, t ≥ {t_from:g} s, nothing left out",
        ),
        Claim(
            "force RMS error (windowed)",
            "—",
            force_rms,
            "N",
            None,
            window_note,
        ),
        Claim(
            "finite through q1 = 0",
            "stable (Lyapunov)",
            float(_crossings(result)),
            "crossings",
            bool(result.is_finite()),
            "every logged signal finite",
        ),
        Claim(
            "constraint violation",
            "Φ = 0",
            result.max_constraint_violation(),
            "m",
            bool(result.max_constraint_violation() <= 1e-8),
            "max |Φ(q)|",
        ),
        residual_claim(residual),
    ]


def _nominal() -> World:
    from hybridctl.world.spec import World

    return World()


def _world(world: Mapping[str, Any] | World | None) -> World | None:
    """A world given as a table (a scenario file's ``[world]``) made a :class:`World`."""
    if world is None:
        return None
    from hybridctl.world.spec import World

    return world if isinstance(world, World) else World.from_table(world)
