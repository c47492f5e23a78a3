"""A pad held flat on ur5-plane's table (the point on the plane, m = 1, and the pad's axis along
its normal, m = 2) in every part that runs it: each law of the registry on the rigid plant, the
compliant plant's rocking pad, the plants that refuse it by name, a tilted true world, the
rebuilt constraint's dynamics residual, the orientation figure and the replay's axis arrows."""

from __future__ import annotations

import base64
import re

import numpy as np
import pytest
from sine_reference import independent_sine

from constraints import (
    AxisAlignment,
    CombinedConstraint,
    Constraint,
    FixedOrientation,
    Plane,
    SurfaceConstraint,
)
from hybridctl import SimulationResult, registry, simulate
from hybridctl.controllers.task_space import TaskSpaceGains
from hybridctl.exceptions import InvalidParameterError
from hybridctl.plant import CompliantPlant, RigidPlant
from hybridctl.plant.base import UnsupportedConstraintRows
from hybridctl.plant.contact import ContactLaw, ContactPlant
from hybridctl.references import IndependentTrajectory
from hybridctl.scenarios import get_scenario
from hybridctl.world import World, WorldError, realise
from hybridctl.world.components import world_run
from hybridctl.world.surface import rotation

POSTURE = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
"""ur5-plane's posture [rad]: tool0's z axis points down into the table."""
PUSH = np.array([-10.0, 0.0, 0.0])
"""λ_d: the table pushes the pad up with 10 N [N], no torque about its axes [N·m, N·m]."""
T_END, DT = 0.3, 1e-3


class Pad:
    """The ur5-plane arm and table, the pad constraint, a start on it and a reference."""

    def __init__(self) -> None:
        scenario = get_scenario("ur5-plane", t_end=T_END)
        self.arm = scenario.constraint.robot
        (self.table,) = scenario.constraint.surfaces
        self.constraint = self.on(self.table)
        self.q0 = self.constraint.project(POSTURE)
        self.constraint.nullspace(self.q0)  # partitions the coordinates here, off rank loss

    def on(self, table: Plane) -> CombinedConstraint:
        return CombinedConstraint(
            [
                SurfaceConstraint(self.arm, table, "tool0"),
                AxisAlignment(self.arm, "tool0", "-z", table),
            ]
        )

    def reference(
        self, force: np.ndarray = PUSH, constraint: Constraint | None = None
    ) -> IndependentTrajectory:
        """:func:`~sine_reference.independent_sine` on the constraint (the pad's by default)."""
        return independent_sine(
            self.constraint if constraint is None else constraint, self.q0, force
        )

    def run(self, law: str, plant=None, force: np.ndarray = PUSH) -> SimulationResult:
        controller = registry.controller(law, self.constraint, self.reference(force))
        plant = RigidPlant(self.constraint) if plant is None else plant
        return simulate(plant, controller, self.q0, t_end=T_END, dt=DT)


@pytest.fixture(scope="module")
def pad() -> Pad:
    return Pad()


@pytest.fixture(scope="module")
def rigid_run(pad: Pad) -> SimulationResult:
    return pad.run("computed-torque")


# -------------------------------------------------------------------------------- the laws
@pytest.mark.parametrize("law", list(registry.CONTROLLERS))
def test_every_law_holds_the_pad_flat_on_the_rigid_table(pad: Pad, law: str) -> None:
    """Every law runs it: the reduced-order ones through Φ, J_Φ, L; the task-space ones with
    the axis's rows as task rows whose λ_d is zero torque."""
    result = pad.run(law)
    assert result.is_finite() and result.metadata["stepper"] == "compiled"
    assert result.max_constraint_violation() <= 1e-6  # the point [m] and the axis [rad]
    assert np.abs(result.phi[:, 1:]).max() <= 1e-6
    late = result.t >= 0.15
    assert np.abs(result.lam[late, 0] - PUSH[0]).max() <= 1.0  # the paper's law's own error
    assert np.abs(result.lam[late, 1:]).max() <= 0.1  # N·m
    assert result.torque_rows().tolist() == [1, 2]


@pytest.mark.parametrize("law", ["hybrid-rc", "parallel-cs", "impedance"])
def test_the_task_space_laws_command_the_torques_about_the_held_axes(pad: Pad, law: str) -> None:
    """The held rows are force-controlled: on a rigid contact their λ follows λ_d."""
    torque = np.array([-10.0, 0.2, -0.1])
    result = pad.run(law, force=torque)
    np.testing.assert_allclose(result.lam[-20:], np.tile(torque, (20, 1)), atol=1e-4)


@pytest.mark.parametrize("law", list(registry.CONTROLLERS))
def test_the_axis_alone_runs_or_is_refused_before_the_run(pad: Pad, law: str) -> None:
    """The pad's axis without its point (m = 2): the reduced-order laws hold it; a task-space
    law, which tracks a point on its surfaces, refuses it when it is built."""
    axis = AxisAlignment(pad.arm, "tool0", "-z", pad.table)
    reference = pad.reference(np.zeros(2), axis)
    if registry.CONTROLLERS[law].gains is TaskSpaceGains:
        with pytest.raises(InvalidParameterError, match="holds no point on a surface"):
            registry.controller(law, axis, reference)
        return
    controller = registry.controller(law, axis, reference)
    result = simulate(RigidPlant(axis), controller, pad.q0, t_end=0.1, dt=DT)
    assert result.is_finite() and result.max_constraint_violation() <= 1e-6
    assert np.abs(result.lam[result.t >= 0.05]).max() <= 0.1  # N·m, after the PI's first steps


# ------------------------------------------------------------------------------- the plants
def test_a_winkler_disc_rocks_with_k_a_squared_over_four() -> None:
    """The rocking stiffness of the compliant plant, integrated numerically: a disc of radius a
    on a layer of k/(πa²) per area, tilted by θ, makes the torque k θ a²/4."""
    k, a, theta = 1e5, 0.02, 1e-3
    r = np.sqrt((np.arange(400) + 0.5) / 400) * a  # equal-area rings
    angles = (np.arange(360) + 0.5) * 2 * np.pi / 360
    y = (r[:, None] * np.sin(angles[None, :])).ravel()
    area = np.pi * a * a / y.size
    torque = np.sum(k / (np.pi * a * a) * theta * y * y * area)
    assert torque == pytest.approx(k * theta * a * a / 4, rel=1e-4)


def test_the_compliant_plant_rocks_the_pad_on_its_radius(pad: Pad) -> None:
    plant = CompliantPlant(pad.constraint, 1e5, pad_radius=0.02)
    np.testing.assert_allclose(plant.stiffness, [1e5, 10.0, 10.0])  # N/m, N·m/rad, N·m/rad
    np.testing.assert_allclose(plant.damping[1:], plant.damping[0] * 0.02**2 / 4)
    result = pad.run("computed-torque", plant)
    assert result.metadata["stepper"] == "compiled"
    assert result.is_finite() and result.dynamics_residual().passes(1e-6)
    assert np.abs(result.phi[:, 1:]).max() <= 1e-3  # rad: the pad rocks, a little
    rates = np.array(
        [pad.constraint.jacobian(q) @ v for q, v in zip(result.q, result.v, strict=True)]
    )
    spring = plant.stiffness * result.phi + plant.damping * rates
    np.testing.assert_allclose(result.lam, spring, rtol=0, atol=1e-9)
    assert plant.on(pad.constraint, None).rocking == {1: 0, 2: 0}


def test_the_plants_that_cannot_hold_the_axis_refuse_it_by_name(pad: Pad) -> None:
    with pytest.raises(UnsupportedConstraintRows, match="pad_radius") as no_radius:
        CompliantPlant(pad.constraint, 1e5)
    assert no_radius.value.component == "CompliantPlant" and no_radius.value.rows == (1, 2)
    twist = CombinedConstraint(
        [
            SurfaceConstraint(pad.arm, pad.table, "tool0"),
            FixedOrientation(pad.arm, "tool0", pad.arm.frame_placement(pad.q0, "tool0")[:3, :3]),
        ]
    )
    with pytest.raises(UnsupportedConstraintRows, match="no stiffness about the normal"):
        CompliantPlant(twist, 1e5, pad_radius=0.02)
    CompliantPlant(twist, [1e5, 10.0, 10.0, 1.0])  # per row, in each row's units: as given
    law = ContactLaw("spring-damper", stiffness=1e5, damping=600.0)
    with pytest.raises(UnsupportedConstraintRows, match="tip onto its edge") as contact:
        ContactPlant(pad.constraint, 1.0, law, DT)
    assert contact.value.component == "ContactPlant"
    unilateral = World.from_table({"contact": {"model": "unilateral"}})
    with pytest.raises(WorldError, match="not a surface's"):
        world_run(unilateral, RigidPlant(pad.constraint), pad.q0, DT)


def test_mujoco_refuses_the_axis_by_name(pad: Pad) -> None:
    pytest.importorskip("mujoco")
    from hybridctl.plant.mujoco import MujocoPlant
    from hybridctl.plant.mujoco_model import (
        MujocoModelError,
        UnsupportedOrientation,
        refuse_orientation_rows,
    )

    with pytest.raises(UnsupportedOrientation, match="axis-alignment rows") as refused:
        refuse_orientation_rows(pad.constraint)
    assert isinstance(refused.value, UnsupportedConstraintRows) and refused.value.rows == (1, 2)
    refuse_orientation_rows(pad.constraint.parts[0])  # the surface alone: nothing to refuse
    with pytest.raises(UnsupportedOrientation, match=r"MujocoPlant cannot hold rows \[1, 2\]"):
        MujocoPlant(pad.constraint)  # named before the constraint's type is
    assert issubclass(UnsupportedOrientation, MujocoModelError)


# -------------------------------------------------------------------------------- the world
def test_a_tilted_true_table_turns_the_axis_target_with_it(pad: Pad) -> None:
    tilt = 0.05
    world = World.from_table({"surface": {"tilt": tilt}})
    true = realise(world, pad.constraint, q=pad.q0)
    point, axis = true.constraint.parts
    normal = rotation(np.array([1.0, 0.0, 0.0]), tilt) @ [0.0, 0.0, 1.0]
    np.testing.assert_allclose(point.surfaces[0].normal, normal, atol=1e-15)
    assert axis.surface is point.surfaces[0]  # one moved table, read by both parts
    q = true.constraint.project(pad.q0)
    held = axis.held_direction(q)
    np.testing.assert_allclose(held.target, normal, atol=1e-12)
    np.testing.assert_allclose(held.held, normal, atol=1e-9)
    # the nominal start is off the true axis by the tilt: |Φ| = 2 tan(θ/2) at that q
    start = true.constraint.phi(true.robot.check_configuration(pad.q0))
    assert np.linalg.norm(start[1:]) == pytest.approx(2 * np.tan(tilt / 2), rel=1e-6)
    run = world_run(world, RigidPlant(pad.constraint), pad.q0, DT)
    controller = registry.controller("computed-torque", pad.constraint, pad.reference())
    result = simulate(run.plant, controller, run.q0, t_end=0.1, dt=DT, hardware=run.hardware)
    assert result.is_finite() and result.max_constraint_violation() <= 1e-6
    assert np.abs(result.lam[-1, 1:]).max() > 1e-3  # the law's flat model meets a tilted pad


# -------------------------------------------------------------- logs, results, figure, replay
def test_the_saved_run_rebuilds_its_constraint_and_names_its_torque_rows(
    rigid_run: SimulationResult, tmp_path
) -> None:
    rigid_run.save(tmp_path)
    loaded = SimulationResult.load(tmp_path)
    assert isinstance(loaded.rebuild_constraint(), CombinedConstraint)
    assert isinstance(loaded.rebuild_nominal_constraint(), CombinedConstraint)
    assert loaded.dynamics_residual().passes(1e-6)
    rows = loaded.metadata["constraint_rows"]
    assert [row["quantity"] for row in rows] == ["force", "torque", "torque"]
    assert [row["unit"] for row in rows] == ["N", "N·m", "N·m"]
    # axis "-z": (c₁, c₂, e) = (x, −y, −z) of tool0; row 1 turns about −c₂ = y, row 2 about x
    assert [row["axis"] for row in rows[1:]] == [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]


def test_the_row_axes_are_the_first_order_turns(pad: Pad) -> None:
    """J_Φ,i = (R a_i)ᵀ J_ω on the constraint (J_ω by differences of the frame's rotation)."""
    arm, q = pad.arm, pad.q0
    R = arm.frame_placement(q, "tool0")[:3, :3]
    J_omega = np.empty((3, arm.nv))
    for k in range(arm.nv):
        step = np.zeros(arm.nv)
        step[k] = 1e-6
        plus = arm.frame_placement(arm.integrate(q, step), "tool0")[:3, :3]
        minus = arm.frame_placement(arm.integrate(q, -step), "tool0")[:3, :3]
        W = (plus - minus) @ R.T / 2e-6
        J_omega[:, k] = [W[2, 1], W[0, 2], W[1, 0]]
    axis = pad.constraint.parts[1]
    axes = np.array([row.axis for row in axis.row_meanings()])
    np.testing.assert_allclose(axis.jacobian(q), (R @ axes.T).T @ J_omega, atol=1e-8)


def test_the_orientation_figure_is_written(rigid_run: SimulationResult, tmp_path) -> None:
    from hybridctl.results.report import plot_orientation

    path = plot_orientation(rigid_run, tmp_path / "fig5_orientation.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000


def test_the_replay_draws_the_table_the_force_and_the_axis_arrows(
    pad: Pad, rigid_run: SimulationResult, tmp_path
) -> None:
    from hybridctl.viewer.geometry import direction_arrow
    from hybridctl.viewer.replay import write_replay

    page = write_replay(rigid_run, pad.constraint, tmp_path / "replay.html", fps=10)
    script = page.read_text().split("new MeshCat.Viewer", 1)[1]
    packed = b"".join(
        base64.b64decode(text)
        for text in re.findall(r'(?:base64,|")([A-Za-z0-9+/]{16,}={0,2})', script)
    )
    for node in (b"surfaces/0", b"force/0/shaft", b"axes/0/held/shaft", b"axes/0/target/head"):
        assert node in packed, node
    held = pad.constraint.parts[1].held_direction(pad.q0)
    shaft, head = direction_arrow(held.point, 0.1 * held.target, 0.002)
    along = held.point + 0.1 * held.target
    assert np.linalg.norm(np.cross(shaft.position - held.point, held.target)) < 1e-12
    assert np.linalg.norm(head.position - held.point) < np.linalg.norm(along - held.point)
