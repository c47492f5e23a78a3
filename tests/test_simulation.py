"""One loop, two steppers: the compiled step and the object API run the same arithmetic; a
user's own Python components run through the same loop; every run owns its state."""

from __future__ import annotations

import collections
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest
from numba import njit

from hybridctl import (
    Hardware,
    InvalidParameterError,
    SimulationDiverged,
    SimulationOptions,
    simulate,
)
from hybridctl.controllers import Command, Controller, FNNSlidingModeController, FNNSMCGains
from hybridctl.plant import JointFriction, RigidPlant
from hybridctl.scenarios import get_scenario
from hybridctl.scenarios.paper import paper_constraint
from hybridctl.simulation import compiled_step
from hybridctl.simulation.steppers import CompiledStepper

SIGNALS = ("q", "v", "tau", "lam", "friction", "disturbance", "phi", "q_d", "lam_d")


def _run(scenario, stepper="auto"):
    return simulate(
        scenario.plant, scenario.controller, scenario.q0, scenario.v0,
        t_end=scenario.t_end, dt=scenario.dt, hardware=Hardware(sensor=scenario.sensor),
        options=SimulationOptions(stepper=stepper),
    )  # fmt: skip


def _assert_same(a, b, tolerance=0.0):
    for signal in SIGNALS:
        np.testing.assert_allclose(
            getattr(a, signal), getattr(b, signal), rtol=tolerance, atol=tolerance, err_msg=signal
        )
    np.testing.assert_array_equal(a.rank_deficient, b.rank_deficient)


@pytest.mark.parametrize("name, t_end", [("paper", 0.4), ("ur5-plane", 0.3)])
def test_compiled_and_object_steppers_agree(name, t_end):
    compiled = _run(get_scenario(name, t_end=t_end), stepper="compiled")
    objects = _run(get_scenario(name, t_end=t_end), stepper="object")
    assert (compiled.metadata["stepper"], objects.metadata["stepper"]) == ("compiled", "object")
    _assert_same(compiled, objects, 1e-12)


def test_running_the_same_objects_twice_gives_identical_logs():
    scenario = get_scenario("paper", t_end=0.3)
    first, second = _run(scenario), _run(scenario)
    _assert_same(first, second)


class _ScaledLaw(FNNSlidingModeController):
    """A subclass that overrides the arithmetic: its compiled form would not describe it."""

    def compute(self, t, state):
        command = super().compute(t, state)
        return command._replace(tau=0.5 * command.tau)


def test_a_subclass_that_overrides_compute_runs_through_its_own_code():
    scenario = get_scenario("paper", t_end=0.05)
    law = _ScaledLaw(scenario.constraint, scenario.controller.reference)
    result = simulate(scenario.plant, law, scenario.q0, t_end=0.05, dt=1e-4)
    assert result.metadata["stepper"] == "object"
    plain = _run(get_scenario("paper", t_end=0.05))
    assert np.abs(result.tau[1:] - plain.tau[1:]).max() > 1e-3


class _PythonPD(Controller):
    """A plain-Python law: joint PD towards the start plus the wall-normal force feedforward."""

    def __init__(self, constraint):
        self.constraint = constraint

    def compute(self, t, state):
        J = self.constraint.jacobian(state.q)
        tau = -20.0 * state.v + J.T @ np.array([5.0])
        return Command(tau)


def test_a_plain_python_controller_runs_in_the_same_loop():
    wall = paper_constraint()
    plant = RigidPlant(wall, JointFriction(0.5), formulation="reduced")
    q0 = wall.project(np.array([0.4, np.pi - 0.8]), hold_independent=True)
    result = simulate(plant, _PythonPD(wall), q0, t_end=0.05, dt=1e-4)
    assert result.metadata["stepper"] == "object"
    assert result.is_finite() and result.max_constraint_violation() < 1e-8
    with pytest.raises(InvalidParameterError, match="controller _PythonPD"):
        simulate(
            plant, _PythonPD(wall), q0, t_end=0.05, dt=1e-4,
            options=SimulationOptions(stepper="compiled"),
        )  # fmt: skip


def test_plant_and_controller_may_hold_different_models_of_the_same_arm():
    shared = get_scenario("paper", t_end=0.2)
    separate = get_scenario("paper", t_end=0.2)
    own_model = paper_constraint()
    separate.controller.constraint = own_model
    assert own_model is not separate.plant.constraint
    a, b = _run(shared), _run(separate)
    assert b.metadata["stepper"] == "compiled"
    _assert_same(a, b, 1e-12)


def test_an_fnn_blow_up_is_the_same_error_on_both_steppers():
    errors = []
    for stepper in ("compiled", "object"):
        scenario = get_scenario("paper", t_end=0.2)
        reference = scenario.controller.reference
        controller = FNNSlidingModeController(
            scenario.constraint, reference, FNNSMCGains.paper(gamma_w=1e308)
        )
        with pytest.raises(SimulationDiverged) as caught:
            simulate(
                scenario.plant, controller, scenario.q0, t_end=0.2, dt=1e-4,
                options=SimulationOptions(stepper=stepper),
            )  # fmt: skip
        errors.append(caught.value)
    assert type(errors[0]) is type(errors[1])
    assert (errors[0].step, str(errors[0])) == (errors[1].step, str(errors[1]))


def test_a_decimated_log_keeps_the_pairs_the_dynamics_residual_needs(tmp_path):
    result = _run(get_scenario("paper", t_end=0.3))
    small = result.decimated(50)
    assert len(small) < len(result) / 20
    full, kept = result.dynamics_residual(), small.dynamics_residual()
    assert kept.checked_steps == pytest.approx(full.checked_steps / 50, abs=2)
    assert kept.passes(1e-6) and kept.max_abs <= full.max_abs
    small.save(tmp_path / "small")
    result.save(tmp_path / "full")
    size = lambda folder: (tmp_path / folder / "result.npz").stat().st_size  # noqa: E731
    assert size("small") < size("full") / 20


def test_the_plant_may_be_another_robot_with_the_same_joints(tmp_path):
    """The plant on a copy of the URDF with 20 % heavier links, the controller on the nominal
    model: both steppers agree, and the run differs from the nominal plant's."""
    import robots
    from constraints import Plane, SurfaceConstraint
    from hybridctl.plant import PaperDisturbance
    from hybridctl.scenarios.paper import PAPER_FRICTION

    source = Path(robots.__file__).parent / "paper_2link" / "paper_2link.urdf"
    heavy = tmp_path / "heavy.urdf"
    heavy.write_text(source.read_text().replace('<mass value="1.0"/>', '<mass value="1.2"/>'))
    true_arm = robots.load(str(heavy), ee_frame="tip", gravity=[0.0, -9.8, 0.0])
    assert (
        true_arm.mass_matrix(np.array([0.3, 2.0]))[0, 0]
        > 1.1 * robots.load("paper_2link").mass_matrix(np.array([0.3, 2.0]))[0, 0]
    )
    true_wall = SurfaceConstraint(
        true_arm, Plane([0, 0, 0], [1, 0, 0]), independent_joints=["joint1"], branch_hint=[1, -2]
    )
    runs = {}
    for stepper in ("compiled", "object"):
        scenario = get_scenario("paper", t_end=0.2)
        plant = RigidPlant(true_wall, PAPER_FRICTION, PaperDisturbance(), formulation="reduced")
        runs[stepper] = simulate(
            plant, scenario.controller, scenario.q0, t_end=0.2, dt=1e-4,
            options=SimulationOptions(stepper=stepper),
        )  # fmt: skip
    _assert_same(runs["compiled"], runs["object"], 1e-12)
    nominal = _run(get_scenario("paper", t_end=0.2))
    assert np.abs(runs["compiled"].tau - nominal.tau).max() > 0.1


def test_a_ctrl_c_leaves_the_loop_with_the_time_it_reached():
    scenario = get_scenario("paper", t_end=0.2)

    def interrupt_after_50_ms(t, q, v, lam):
        if t > 0.05:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt) as caught:
        scenario.run(progress=False, observer=interrupt_after_50_ms)
    assert (caught.value.time, caught.value.step) == (pytest.approx(0.05), 500)


def test_a_ctrl_c_inside_a_chunk_of_compiled_steps_leaves_with_the_step_it_reached(monkeypatch):
    scenario = get_scenario("paper", t_end=0.5)
    robot = scenario.plant.robot
    passes = robot.compute_terms
    calls = []

    def interrupted_at_the_1234th(q, v):  # Pinocchio's passes open every step
        calls.append(None)
        if len(calls) == 1234:
            raise KeyboardInterrupt
        passes(q, v)

    monkeypatch.setattr(robot, "compute_terms", interrupted_at_the_1234th)
    with pytest.raises(KeyboardInterrupt) as caught:
        scenario.run(progress=False)
    assert caught.value.step == 1233  # not the chunk's first step (0) nor its last (1999)
    assert caught.value.time == pytest.approx(1233 * scenario.dt)


def test_a_step_that_asks_python_for_nothing_is_one_compiled_call(monkeypatch):
    calls = collections.Counter()
    resolve = CompiledStepper._entry

    def counted(self, name, *args):
        entry = resolve(self, name, *args)

        def call(*values):
            calls[name] += 1
            return entry(*values)

        return call

    monkeypatch.setattr(CompiledStepper, "_entry", counted)
    scenario = get_scenario("paper", t_end=0.2)
    result = scenario.run(progress=False)
    steps = len(result)
    assert calls["_advance"] == steps
    # settle asked for Python (a correction, an event of the basis) on the others' steps only
    handed_back = calls["_sense"]
    assert calls["_command"] == calls["_respond"] == handed_back < steps // 10
    assert calls["_settle"] == 0  # advance took settle on every step


class _Inner(NamedTuple):
    values: np.ndarray
    scale: float


class _Outer(NamedTuple):
    inner: _Inner
    out: np.ndarray


@njit
def _sum_and_write_through_borrowed_views(record):
    borrowed = compiled_step._borrowed(record)
    total = borrowed.inner.values.sum() * borrowed.inner.scale
    borrowed.out[0] = total
    return total


def test_borrowed_views_read_and_write_the_run_arrays():
    """The step's borrowed views (arrays without a memory owner) are views of the same memory:
    what compiled code reads and writes through them is the run's arrays."""
    record = _Outer(_Inner(np.arange(4.0), 2.0), np.zeros(1))
    assert _sum_and_write_through_borrowed_views(record) == 12.0
    assert record.out[0] == 12.0
    np.testing.assert_array_equal(record.inner.values, np.arange(4.0))
