"""MuJoCo as an independent plant: the sign of its force, its step protocol, its self-check, and
the cross-validation against the rigid plant (issue 15).

Cross-validation cases (the rigid plant with the ideal sensor against MuJoCo with stiff
contact, the same controller object, reset by each run):

- Which force. A MuJoCo contact can only push; the shipped surface scenarios command λ_d > 0,
  which with eq. (1) (the surface acts on the tool with −λ∇φ) is a surface that *pulls* the
  tool, and the paper's λ_d = 10 sin t changes sign. The cases below command a push: the paper's
  arm with λ_d = −10 N on its wall x = 0 (∇φ = +x points out of the wall, towards the arm), and
  ur5-plane as shipped (its ``force`` is the table's push on the tool: λ_d = −10 N, ∇φ = +z).
- The paper's arm follows q_d1 = π/6 + 0.5 sin t instead of sin t (an ``IndependentTrajectory``):
  the paper's start q1 = 0 is a rank loss of J_Φ (the wall force makes no joint torque, the
  rigid λ is the regularised multiplier, MuJoCo's is 0), so the comparison starts where both
  plants' forces are physical (σ_min(J_b) = sin q1 ≥ 0.5 throughout).
- The law is the paper's FNN sliding mode with a boundary layer (0.05 rad/s, the shipped
  ``fnn-smc-bl``) and A_λ = 0: the force enters as the feedforward J_Φᵀ λ_d. With sign(σ)
  the chattering torque (k_r = 20 N·m switched every step) makes the rigid λ change sign,
  which a contact cannot follow (the tool bounces: 0.2 rad apart in 0.5 s); and a force
  feedback A_λ > 0 would be closed through different sensors on the two plants (MuJoCo's
  force is the previous step's), so that the comparison would not measure the plants alone.

The differences left are MuJoCo's soft contact (penetration of ~1e-9–1e-6 m whose spring
dynamics lag the rigid multiplier by ~2 time constants of solref) and, for ur5-plane, MuJoCo's
dry friction (``frictionloss``) against the project's smooth Coulomb law f_c tanh(q̇/v_s): the
UR5's joints start from rest and move slowly under the ramped circle, so they stick in MuJoCo
where they creep in the smooth law; with viscous friction only the two plants agree about 50
times closer in q and 90 times in λ. The figures over the first second are printed by
``python benchmarks/bench_mujoco.py --agreement``.

At t = 0 the tool touches with a gap of ±1e-16 m: MuJoCo includes the contact from the first
step that penetrates, so the first one or two samples carry the impulse of stopping the tool;
the force RMS is taken from t = 0.05 s (25 contact time constants on the paper's arm).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("mujoco", reason="mujoco is not installed (pip install 'hybridctl[mujoco]')")

import mujoco
from golden.compare import RECORDED_CONTROLLERS

import robots
from constraints import JointSpaceConstraint, Plane, SurfaceConstraint
from hybridctl import Hardware, simulate
from hybridctl.controllers import FNNSlidingModeController, FNNSMCGains
from hybridctl.controllers.base import Command, Controller, ControllerInput
from hybridctl.controllers.open_loop import OpenLoopController
from hybridctl.exceptions import InvalidParameterError, SimulationDiverged
from hybridctl.hardware import IdealForceSensor, SampledForceSensor
from hybridctl.plant import JointFriction, PaperDisturbance, RigidPlant
from hybridctl.plant.mujoco import MODEL_FILE, SELF_CHECK, MujocoPlant
from hybridctl.plant.mujoco_model import (
    ContactParameters,
    MujocoModelError,
    compile_mjcf,
)
from hybridctl.references import IndependentTrajectory
from hybridctl.scenarios import SCENARIO_FILES, build_scenario, load_spec
from hybridctl.scenarios.paper import PAPER_FRICTION, paper_constraint
from hybridctl.simulation.mujoco_stepper import MujocoStepper

PUSH = -10.0
"""λ_d [N] of the cross-validation cases: a push on a surface whose ∇φ points to the tool."""
FORCE_WINDOW = 0.05
"""The force RMS is taken over t ≥ this [s] (after the touch-down impulse, module docstring)."""


def stiff_contact(dt: float) -> ContactParameters:
    """The stiffest MuJoCo contact at step dt: time constant 2 dt (MuJoCo's floor), critically
    damped, impedance 0.999–0.9999 within 1 mm."""
    return ContactParameters(solref=(2.0 * dt, 1.0), solimp=(0.999, 0.9999, 1e-3))


def force_rms(a, b) -> float:
    late = a.t >= FORCE_WINDOW
    return float(np.sqrt(np.mean((a.lam[late] - b.lam[late]) ** 2)))


# ------------------------------------------------------------------------------ the cases
def paper_case() -> tuple[SurfaceConstraint, Controller, np.ndarray]:
    """The paper's arm and wall, pushed with 10 N, q_d1 = π/6 + 0.5 sin t (module docstring)."""
    wall = paper_constraint()
    start, amplitude = np.pi / 6, 0.5
    q0 = np.array([start, np.pi - 2.0 * start])
    reference = IndependentTrajectory(
        lambda t: start + amplitude * np.sin(t),
        lambda t: amplitude * np.cos(t),
        lambda t: -amplitude * np.sin(t),
        PUSH,
        constraint=wall,
        start=q0,
    )
    gains = FNNSMCGains.paper(A_lambda=0.0, switching="boundary-layer", boundary_layer=0.05)
    return wall, FNNSlidingModeController(wall, reference, gains), q0


@pytest.fixture(scope="module")
def paper_runs():
    """(rigid, MuJoCo) runs of the paper case over 0.3 s at dt = 1e-4 s, and the MuJoCo plant."""
    dt, t_end = 1e-4, 0.3
    wall, controller, q0 = paper_case()
    rigid = RigidPlant(wall, PAPER_FRICTION, PaperDisturbance(), formulation="reduced")
    plant = MujocoPlant(wall, PAPER_FRICTION, PaperDisturbance(), dt=dt, contact=stiff_contact(dt))
    return (
        simulate(rigid, controller, q0, t_end=t_end, dt=dt),
        simulate(plant, controller, q0, t_end=t_end, dt=dt),
        plant,
    )


def ur5_case(coulomb: float | None = None, t_end: float = 0.4):
    """ur5-plane (its force a push) with the paper's law at A_λ = 0 (the gains the file shipped
    with, tests/golden/recorded_controllers.toml), over t_end [s]; ``coulomb`` replaces the spec's
    Coulomb friction when given."""
    spec = load_spec(SCENARIO_FILES["ur5-plane"])
    spec["controller"] = dict(RECORDED_CONTROLLERS["ur5-plane"], A_lambda=0.0)  # the paper's law
    if coulomb is not None:
        spec["plant"]["friction"] = {**spec["plant"]["friction"], "coulomb": coulomb}
    return build_scenario(spec, t_end=t_end)


def assert_eq1_holds_on_our_model(run, constraint) -> None:
    """Eq. (1) re-derived by our Pinocchio model on MuJoCo's logged τ, λ, f, d holds to 1e-10
    relative: the signs of λ (−N), f (b v⁺ − frictionloss) and d (−d applied) are the
    project's, and MuJoCo's arm is Pinocchio's (a cross-check, not the plant's self-check)."""
    residual = run.dynamics_residual(constraint)
    assert residual.checked_steps == len(run.t) - 1
    assert residual.relative < 1e-10


# ------------------------------------------------------------------------ cross-validation
def test_paper_arm_agrees_with_the_rigid_plant(paper_runs):
    """Over 0.3 s: joints within 1e-5 rad (measured 5.6e-7 rad, the same over 1 s), normal
    force within 5e-3 N RMS after 0.05 s (measured 2.4e-4 N; 1.2e-4 N over 1 s), the contact
    never lost; MuJoCo's self-check passes and eq. (1) holds on its logs."""
    rigid, soft, plant = paper_runs
    assert np.abs(soft.q - rigid.q).max() < 1e-5
    assert np.abs(soft.v - rigid.v).max() < 1e-3
    assert force_rms(soft, rigid) < 5e-3
    assert (soft.lam[1:] < 0.0).all()  # pushing throughout (λ < 0: ∇φ points to the tool)
    assert np.abs(soft.phi).max() < 1e-6  # MuJoCo's penetration [m]
    assert plant.last_check is not None and plant.last_check.passes(1e-8)
    assert_eq1_holds_on_our_model(soft, plant.constraint)


@pytest.mark.parametrize("case", ["shipped friction", "viscous only"])
def test_ur5_plane_agrees_with_the_rigid_plant(case):
    """Over 0.4 s (dt = 5e-4 s), force RMS after 0.05 s. Shipped friction (Coulomb 0.3 N·m):
    joints within 1e-3 rad (measured 3.4e-4 rad, the same over 1 s), force within 0.5 N
    (measured 0.16 N; 0.10 N over 1 s): MuJoCo's dry friction sticks where the smooth law
    creeps. Viscous only: 3e-5 rad (measured 7.3e-6) and 5e-3 N (measured 1.7e-3; 1.0e-3 over
    1 s): what is left is the soft contact. Eq. (1) holds on MuJoCo's logs."""
    scenario = ur5_case(None if case == "shipped friction" else 0.0)
    plant = MujocoPlant(
        scenario.constraint, scenario.plant.friction, dt=scenario.dt, contact=stiff_contact(5e-4)
    )
    soft = simulate(
        plant,
        scenario.controller,
        scenario.q0,
        t_end=scenario.t_end,
        dt=scenario.dt,
        hardware=Hardware(sensor=scenario.sensor),
    )
    rigid = scenario.run()
    bound_q, bound_force = (1e-3, 0.5) if case == "shipped friction" else (3e-5, 5e-3)
    assert np.abs(soft.q - rigid.q).max() < bound_q
    assert force_rms(soft, rigid) < bound_force
    assert (soft.lam[2:] < 0.0).all()
    assert np.abs(soft.phi).max() < 1e-5
    assert_eq1_holds_on_our_model(soft, scenario.constraint)


def test_self_check_is_mujocos_forward_inverse_consistency():
    wall, controller, q0 = paper_case()
    plant = MujocoPlant(wall, PAPER_FRICTION, PaperDisturbance(), dt=1e-4)
    assert plant.describe()["self_check"] == {"method": SELF_CHECK, "last_run": None}
    run = simulate(plant, controller, q0, t_end=0.02, dt=1e-4)
    check = plant.last_check
    assert check is not None and check.steps == len(run.t)
    assert check.passes(1e-8) and check.unconverged_steps == 0
    recorded = run.metadata["plant"]["self_check"]
    assert recorded["method"] == SELF_CHECK and "FWDINV" in recorded["method"]
    assert recorded["last_run"] == check.describe()
    assert plant.model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_FWDINV
    json.dumps(run.metadata)
    quiet = MujocoPlant(wall, dt=1e-4, self_check=False)
    assert not quiet.model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_FWDINV
    assert quiet.describe()["self_check"] == {"method": "off", "last_run": None}


def test_two_runs_of_the_same_objects_give_the_same_log():
    """The run owns its state (a fresh MjData, the controller and sensor reset)."""
    wall, controller, q0 = paper_case()
    plant = MujocoPlant(wall, PAPER_FRICTION, PaperDisturbance(), dt=1e-4)
    first, second = (simulate(plant, controller, q0, t_end=0.01, dt=1e-4) for _ in "ab")
    for name in ("q", "v", "tau", "lam", "friction", "disturbance", "phi"):
        assert np.array_equal(getattr(first, name), getattr(second, name)), name


# ------------------------------------------------------------------------ the contact sign
def _held_on_plane(normal_sign: float, push: float, side: str, t_end: float = 0.1):
    """The paper's arm at rest at q = (0.5, −1) with its tip on the plane y = y_tip (normal
    ±y), held by constant torques G(q) − J_xᵀ (push · e_y): the surface must carry ``push`` N
    of the tip's weight (push > 0: pressed down onto a surface below)."""
    arm = robots.load("paper_2link")
    q = np.array([0.5, -1.0])
    plane = Plane(arm.frame_position(q), [0.0, normal_sign, 0.0])
    constraint = SurfaceConstraint(arm, plane)
    tau = arm.gravity_torques(q) - arm.frame_jacobian(q).T @ np.array([0.0, push, 0.0])
    plant = MujocoPlant(
        constraint,
        JointFriction(viscous=2.0),
        dt=1e-4,
        contact=stiff_contact(1e-4),
        solid_sides=[side],  # type: ignore[list-item]
    )
    controller = OpenLoopController(2, lambda t: tau)
    return simulate(plant, controller, q, t_end=t_end, dt=1e-4), constraint, controller, q


def test_a_push_is_negative_lambda_where_grad_phi_points_to_the_tool():
    """A surface below the tip with ∇φ = +y (out of its solid, towards the tool) carrying 5 N:
    MuJoCo's push N = 5 N is logged as λ = −5 N, as the rigid plant's multiplier."""
    soft, constraint, controller, q = _held_on_plane(+1.0, 5.0, "negative")
    assert soft.lam[-1, 0] == pytest.approx(-5.0, rel=1e-3)
    rigid = simulate(RigidPlant(constraint), controller, q, t_end=0.01, dt=1e-4)
    assert rigid.lam[-1, 0] == pytest.approx(-5.0, rel=1e-6)


def test_the_same_push_on_a_plane_solid_on_its_positive_side_is_positive_lambda():
    """The same table described with ∇φ = −y (its solid on φ > 0): the push is λ = +5 N."""
    soft, _, _, _ = _held_on_plane(-1.0, 5.0, "positive")
    assert soft.lam[-1, 0] == pytest.approx(5.0, rel=1e-3)


def test_a_contact_cannot_pull():
    """Torques that would need the surface to pull (λ = +5 N on ∇φ = +y): the tool lifts off,
    λ = 0 and Φ > 0, where the rigid plant would log the pulling multiplier."""
    soft, _, _, _ = _held_on_plane(+1.0, -5.0, "negative", t_end=0.05)
    assert not soft.lam[1:].any()
    assert soft.phi[-1, 0] > 1e-4


# ---------------------------------------------------------------------- the step protocol
class _Recorder(Controller):
    """τ₀ = G(q) − J_xᵀ (5 e_y) with force feedback T = J_xᵀ e_y: records what it was given."""

    def __init__(self, constraint: SurfaceConstraint) -> None:
        self.constraint = constraint
        self.inputs: list[np.ndarray] = []

    def reset(self) -> None:
        self.inputs = []

    def compute(self, t: float, state: ControllerInput) -> Command:
        self.inputs.append(state.lam.copy())
        arm = self.constraint.robot
        J = arm.frame_jacobian(state.q)
        tau0 = arm.gravity_torques(state.q) - J.T @ np.array([0.0, 5.0, 0.0])
        return Command(tau0, 0.1 * J.T[:, 1:2], lam_desired=np.array([PUSH]))


@pytest.mark.parametrize("sensor", [IdealForceSensor(), SampledForceSensor()])
def test_the_feedback_sees_the_previous_steps_contact_force(sensor):
    """τ_k = τ₀ + T λ_(k−1) and ControllerInput.lam = λ_(k−1), for the ideal sensor too (MuJoCo
    cannot solve the algebraic loop)."""
    arm = robots.load("paper_2link")
    q = np.array([0.5, -1.0])
    constraint = SurfaceConstraint(arm, Plane(arm.frame_position(q), [0.0, 1.0, 0.0]))
    plant = MujocoPlant(constraint, JointFriction(viscous=2.0), dt=1e-4)
    controller = _Recorder(constraint)
    run = simulate(plant, controller, q, t_end=0.02, dt=1e-4, hardware=Hardware(sensor=sensor))
    seen = np.array(controller.inputs)
    assert np.array_equal(seen[1:], run.lam[:-1]) and not seen[0].any()
    for k in (1, 50, len(run.t) - 1):
        J = arm.frame_jacobian(run.q[k])
        tau0 = arm.gravity_torques(run.q[k]) - J.T @ np.array([0.0, 5.0, 0.0])
        assert np.allclose(run.tau[k], tau0 + 0.1 * J.T[:, 1] * run.lam[k - 1, 0], atol=1e-12)
    assert (run.lam_d == PUSH).all() and np.isnan(run.q_d).all()


def test_disturbance_goes_to_qfrc_applied_and_tau_to_the_actuators():
    wall = paper_constraint()
    plant = MujocoPlant(wall, disturbance=PaperDisturbance(), dt=1e-4)
    data = plant.new_data(np.array([0.5, np.pi - 1.0]), np.zeros(2))
    plant.apply(data, np.array([1.0, 2.0]), np.array([3.0, 4.0]))
    assert np.array_equal(data.ctrl, [1.0, 2.0])
    assert np.array_equal(data.qfrc_applied, [-3.0, -4.0])


def test_a_runaway_and_a_non_finite_torque_are_reported(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # where MuJoCo's own warning handler would write MUJOCO_LOG.TXT
    wall, _, q0 = paper_case()
    plant = MujocoPlant(wall, dt=1e-4)
    with pytest.raises(SimulationDiverged, match="diverged"):
        simulate(plant, OpenLoopController(2, lambda t: np.full(2, 1e9)), q0, t_end=0.1, dt=1e-4)
    with pytest.raises(SimulationDiverged, match="non-finite") as caught:
        simulate(plant, OpenLoopController(2, lambda t: np.full(2, np.nan)), q0, t_end=0.1, dt=1e-4)
    assert caught.value.step == 0
    # a finite torque MuJoCo refuses (beyond its 1e10): it zeroes the controls, the run stops
    with pytest.raises(SimulationDiverged, match="non-finite velocity") as caught:
        simulate(plant, OpenLoopController(2, lambda t: np.full(2, 1e11)), q0, t_end=0.1, dt=1e-4)
    assert caught.value.step == 0
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()  # MuJoCo's warning went to logging


# -------------------------------------------------------------------------- the model file
def test_plant_xml_is_the_model_and_follows_the_runs_dt(tmp_path):
    wall, controller, q0 = paper_case()
    plant = MujocoPlant(wall, PAPER_FRICTION, dt=1e-3, tool_radius=0.01)
    run = simulate(plant, controller, q0, t_end=0.002, dt=1e-4)
    assert plant.dt == 1e-4 and run.metadata["plant"]["dt"] == 1e-4  # rebuilt at the run's dt
    path = plant.write_model(tmp_path / "run")
    assert path == tmp_path / "run" / MODEL_FILE and path.read_text() == plant.xml
    model = compile_mjcf(path.read_text())
    assert model.opt.timestep == 1e-4 and model.npair == 1
    assert np.array_equal(model.dof_damping, plant.model.dof_damping)
    described = plant.describe()
    assert described["tool_radius"] == 0.01 and described["model_file"] == MODEL_FILE
    assert described["contact"] == ContactParameters().describe()


def test_refusals_name_what_is_wrong():
    arm = robots.load("paper_2link")
    with pytest.raises(MujocoModelError, match="SurfaceConstraint"):
        MujocoPlant(JointSpaceConstraint(arm, lambda q: q[:1], lambda q: np.array([[1.0, 0.0]])))
    wall, controller, q0 = paper_case()
    with pytest.raises(MujocoModelError, match="no MuJoCo form"):
        MujocoPlant(wall, friction=lambda v: v)  # type: ignore[arg-type]
    rigid = RigidPlant(wall)
    from hybridctl.hardware.encoders import Encoders
    from hybridctl.hardware.timing import ControlTiming
    from hybridctl.simulation.log import SimulationLog
    from hybridctl.simulation.loop import RunSetup

    setup = RunSetup(
        rigid,
        controller,
        IdealForceSensor(),
        "rk4",
        1e-4,
        2,
        np.zeros(2),
        q0,
        np.zeros(2),
        (1e3, 1e10),
        (1e-9, 1e-6),
        None,
        ControlTiming(),
        1,
        None,
        Encoders(),
    )
    log = SimulationLog.allocate(2, 2, 2, 1)
    with pytest.raises(InvalidParameterError, match="MujocoPlant"):
        MujocoStepper(setup, log)
    with pytest.raises(InvalidParameterError, match="semi-implicit"):
        MujocoStepper(setup._replace(plant=MujocoPlant(wall, dt=1e-4)), log)


def test_the_mujoco_plant_takes_the_same_sampled_data_control():
    """1 kHz control with a sampled force sensor and torque limits: τ held over each period of
    10 steps and never beyond its limit, as on the rigid plant."""
    from hybridctl.hardware import SampledForceSensor
    from hybridctl.hardware.actuators import Actuators
    from hybridctl.hardware.timing import ControlTiming

    dt = 1e-4
    wall, controller, q0 = paper_case()
    plant = MujocoPlant(wall, PAPER_FRICTION, PaperDisturbance(), dt=dt, contact=stiff_contact(dt))
    limit = np.array([30.0, 12.0])
    hardware = Hardware(
        SampledForceSensor(period=10),
        actuators=Actuators(torque_limit=limit),
        control=ControlTiming(rate=1000.0),
    )
    result = simulate(plant, controller, q0, t_end=0.03, dt=dt, hardware=hardware)
    blocks = result.tau[:300].reshape(-1, 10, 2)
    np.testing.assert_array_equal(blocks, np.repeat(blocks[:, :1], 10, axis=1))
    assert (np.abs(result.tau) <= limit).all()
    assert result.metadata["control"]["period_steps"] == 10


def test_a_mujoco_plant_runs_in_a_world_of_its_own(tmp_path):
    """In a world, the MuJoCo plant is rebuilt on the true arm (plant.urdf) like the rigid one."""
    from hybridctl.scenarios import get_scenario
    from hybridctl.world import World

    scenario = get_scenario("ur5-plane", t_end=0.02, plant="mujoco")
    world = World.from_table({"arm": {"mass_scale": 1.1}, "surface": {"offset": 0.001}})
    result = scenario.run(progress=False, world=world, folder=tmp_path)
    assert result.metadata["stepper"] == "mujoco"
    assert result.metadata["robot"]["source"].endswith("plant.urdf")
    assert result.metadata["world"]["drawn"]["mass_scale"][0] == 1.1
    assert result.is_finite()


def _world_mujoco_plant(table):
    from hybridctl.scenarios import get_scenario
    from hybridctl.world import World
    from hybridctl.world.components import world_run

    scenario = get_scenario("ur5-plane", t_end=0.1, plant="mujoco")
    setup = world_run(World.from_table(table), scenario.plant, scenario.q0, scenario.dt)
    return setup.plant, setup.q0


def test_a_matched_contact_sinks_by_force_over_the_worlds_stiffness():
    """MuJoCo's contact matched to k = 1e5 N/m: a 10 N push held at rest sinks 0.1 mm, as the
    compliant plant's spring does (MuJoCo's own stiff contact: 1e-7 m)."""
    plant, q = _world_mujoco_plant(
        {"preset": "realistic", "arm": {"mass_scale": 1.0}, "surface": {"offset": 0.0},
         "contact": {"friction": 0.0}}
    )  # fmt: skip
    assert plant.contact_description().stiffness == 1e5
    robot, v = plant.constraint.robot, np.zeros(plant.constraint.robot.nv)
    data = plant.new_data(q, v)
    for _ in range(4000):  # gravity compensation, a 10 N push down, joint damping: it settles
        qk, vk = plant.read_state(data)
        _, J_x = robot.point_position_and_jacobian(qk)
        tau = robot.gravity_torques(qk) + J_x.T @ np.array([0.0, 0.0, -10.0]) - 5.0 * vk
        plant.apply(data, tau, np.zeros(robot.nv))
        mujoco.mj_step(plant.model, data)
    qk, _ = plant.read_state(data)
    assert -plant.constraint.phi(qk)[0] == pytest.approx(10.0 / 1e5, rel=0.01)
    assert plant.contact_force(data, qk)[0] == pytest.approx(-10.0, rel=1e-3)


def test_a_worlds_torque_limits_clamp_what_mujoco_is_given(tmp_path):
    """`realistic` limits every joint to its URDF effort: the MuJoCo plant gets the clamped
    command, as the others do (the world's actuators act before any plant)."""
    from hybridctl.scenarios import get_scenario
    from hybridctl.world import World

    world = World.from_table(
        {"actuators": {"torque_limit": [5.0] * 6}, "sensors": {"force": {"latency": 1}}}
    )
    scenario = get_scenario("ur5-plane", t_end=0.05, plant="mujoco")
    result = scenario.run(progress=False, world=world, folder=tmp_path)
    assert np.abs(result.tau).max() == pytest.approx(5.0)  # gravity alone needs more


def test_mujoco_cannot_be_a_groove():
    from hybridctl.world import WorldError

    with pytest.raises(WorldError, match=r"^world\.contact\.model: MuJoCo's contact only pushes"):
        _world_mujoco_plant({"preset": "realistic", "contact": {"model": "groove"}})


def test_the_compliant_plant_and_mujoco_agree_on_the_contact_force_in_one_world():
    """ur5-plane, hybrid-rc, 3 s in `realistic` (μ = 0.2): the same world on the compliant plant
    and on MuJoCo with its contact matched and the world's friction applied by the library.
    Their normal forces differ by ≤ 5 % RMS (measured 0.5 %), and so do their sliding frictions
    over μ F_n (measured 1.00 and 1.00)."""
    from hybridctl.scenarios import get_scenario
    from hybridctl.world.components import world_from_option

    world = world_from_option("realistic")
    forces, frictions = [], []
    for plant in (None, "mujoco"):
        scenario = get_scenario("ur5-plane", controller="hybrid-rc", plant=plant, t_end=3.0,
                                world=world)  # fmt: skip
        result = scenario.run(progress=False, world=world)
        assert result.time_out_of_contact(0.01) == 0.0
        normal = result.contact_force @ np.array([0.0, 0.0, 1.0])
        tangential = np.linalg.norm(result.contact_force[:, :2], axis=1)
        late = result.t >= 1.0
        frictions.append(tangential[late].mean() / (0.2 * normal[late].mean()))
        forces.append(normal)
        # the logged friction on the tool opposes the tool's own slip, re-derived from the log
        constraint = result.plant.constraint
        J = constraint.robot.point_jacobians_along(result.q, constraint.frame, constraint.offset)
        slip = np.einsum("kij,kj->ki", J, result.v)[:, :2]
        sliding = late & (np.linalg.norm(slip, axis=1) > 1e-2)
        assert np.einsum("ki,ki->k", result.contact_force[sliding, :2], slip[sliding]).max() < 0
    compliant, engine = forces
    difference = np.sqrt(np.mean((engine - compliant) ** 2)) / np.sqrt(np.mean(compliant**2))
    assert difference <= 0.05
    assert frictions[1] == pytest.approx(frictions[0], rel=0.05)  # MuJoCo's own: 0.63 of it


def test_the_library_s_surface_friction_opposes_the_slip_at_mu_times_the_normal_force():
    """A matched contact is frictionless in MuJoCo (condim 1) and carries the world's μ: the
    friction is −μ N v̂_t once the slip is fast, along the surface only, a damper below v_s, and
    nothing without a push; J_xᵀ F is its generalised force."""
    plant, q = _world_mujoco_plant({"preset": "realistic", "contact": {"friction": 0.3}})
    assert plant.contact.condim == 1 and plant.contact.surface_friction == 0.3
    robot = plant.constraint.robot
    rng = np.random.default_rng(4)
    v = rng.normal(size=robot.nv)
    terms = plant.constraint.terms(q, v)
    push = np.array([[0.0, 0.0, 12.0]])  # 12 N up, out of the table
    force, generalised = plant.surface_friction(v, terms, push)
    slip = terms.point_jacobian @ v
    slip[2] = 0.0
    assert np.linalg.norm(slip) > 0.05  # fast: Coulomb's constant force
    np.testing.assert_allclose(force, -0.3 * 12.0 * slip / np.linalg.norm(slip), rtol=1e-12)
    np.testing.assert_allclose(generalised, terms.point_jacobian.T @ force, rtol=1e-12)
    slow, _ = plant.surface_friction(1e-5 * v, terms, push)  # below v_s: viscous, smaller
    assert 0.0 < np.linalg.norm(slow) < 0.3 * 12.0 * 0.1
    assert slow @ slip < 0.0
    none, _ = plant.surface_friction(v, terms, np.zeros((1, 3)))
    assert not none.any()
