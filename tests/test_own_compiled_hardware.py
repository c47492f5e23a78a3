"""Actuators and a joint friction of one's own, defined here, run on the compiled stepper through
their hooks (:func:`hybridctl.hooks.compiled_actuators`, :func:`hybridctl.hooks.
compiled_friction`): each one's record and kernel in one place, nothing edited in the compiled
step."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import pytest
from numba import njit

from hybridctl import Hardware, simulate
from hybridctl.hardware.actuators import Actuators
from hybridctl.hardware.sensors import SampledForceSensor
from hybridctl.hooks import actuator_kernel, compiled_actuators, compiled_friction, friction_kernel
from hybridctl.plant.friction import JointFriction
from hybridctl.plant.rigid import RigidPlant
from hybridctl.scenarios import get_scenario
from hybridctl.simulation.options import SimulationOptions


class TorqueConstant(NamedTuple):
    gain: float


@compiled_actuators(TorqueConstant)
@njit
def scaled_torque(actuators, command):  # type: ignore[no-untyped-def]
    return actuators.gain * command


class MiscalibratedActuators:
    """τ = g τ_cmd: drives whose torque constant is off by the factor g."""

    def __init__(self, gain: float) -> None:
        self.gain = gain

    def state(self, robot: Any, dt: float) -> TorqueConstant:
        return TorqueConstant(self.gain)

    def describe(self, robot: Any) -> dict[str, Any]:
        return {"gain": self.gain}


class StribeckRecord(NamedTuple):
    coulomb: float
    static: float
    stribeck_velocity: float
    smoothing: float


@compiled_friction(StribeckRecord)
@njit
def stribeck_torque(friction, v):  # type: ignore[no-untyped-def]
    f = np.empty(v.shape[0])
    for i in range(v.shape[0]):
        level = friction.coulomb + (friction.static - friction.coulomb) * np.exp(
            -((v[i] / friction.stribeck_velocity) ** 2)
        )
        f[i] = level * np.tanh(v[i] / friction.smoothing)
    return f


class StribeckFriction:
    """f(q̇) = (f_c + (f_s − f_c) exp(−(q̇/v_s)²)) tanh(q̇/ε) on every joint [N·m]."""

    def __init__(self, coulomb: float, static: float, stribeck_velocity: float) -> None:
        self.record = StribeckRecord(coulomb, static, stribeck_velocity, 1e-3)

    def parameters(self, nv: int) -> StribeckRecord:
        return self.record

    def __call__(self, v: np.ndarray) -> np.ndarray:
        return stribeck_torque(self.record, np.asarray(v, dtype=float))

    def describe(self) -> dict[str, Any]:
        return self.record._asdict()


def _run(stepper: str, actuators: Any = None, friction: Any = None) -> Any:
    scenario = get_scenario("ur5-plane", t_end=0.2)
    plant = scenario.plant
    if friction is not None:
        plant = RigidPlant(plant.constraint, friction=friction)
    return simulate(
        plant,
        scenario.controller,
        scenario.q0,
        scenario.v0,
        t_end=scenario.t_end,
        dt=scenario.dt,
        hardware=Hardware(sensor=SampledForceSensor(), actuators=actuators),
        progress=False,
        options=SimulationOptions(stepper=stepper),
    )


@pytest.fixture(scope="module")
def weak_drives() -> Any:
    return _run("compiled", actuators=MiscalibratedActuators(0.8))  # raises without a form


@pytest.fixture(scope="module")
def stribeck() -> Any:
    return _run("compiled", friction=StribeckFriction(0.5, 0.8, 0.05))


def test_the_actuators_run_compiled_and_apply_what_their_kernel_says(weak_drives):
    assert actuator_kernel(TorqueConstant) is scaled_torque
    exact = _run("compiled", actuators=MiscalibratedActuators(1.0))
    library = _run("compiled", actuators=Actuators(torque_limit=None))
    np.testing.assert_allclose(exact.tau, library.tau, rtol=0, atol=1e-12)
    assert np.abs(weak_drives.tau - exact.tau).max() > 1e-2  # the gain acts
    # the law's command is τ/g: the same torque each step, reached through weaker drives
    by_object = _run("object", actuators=MiscalibratedActuators(0.8))
    np.testing.assert_allclose(by_object.tau, weak_drives.tau, rtol=1e-9, atol=1e-8)


def test_the_friction_runs_compiled_and_is_logged_as_its_kernel_says(stribeck):
    assert friction_kernel(StribeckRecord) is stribeck_torque
    record = StribeckFriction(0.5, 0.8, 0.05).record
    np.testing.assert_allclose(
        stribeck.friction, [stribeck_torque(record, v) for v in stribeck.v], rtol=0, atol=1e-12
    )
    assert np.abs(stribeck.friction).max() > 0.1  # a friction that acts
    by_object = _run("object", friction=StribeckFriction(0.5, 0.8, 0.05))
    np.testing.assert_allclose(by_object.tau, stribeck.tau, rtol=1e-9, atol=1e-8)
    np.testing.assert_allclose(by_object.friction, stribeck.friction, rtol=1e-9, atol=1e-8)


def test_the_library_s_friction_is_the_same_through_the_hook():
    """An independent cross-check: JointFriction's record goes through the same hook, and its
    logged friction is b q̇ + f_c tanh(q̇ / v_s) evaluated here in numpy."""
    friction = JointFriction(viscous=0.3, coulomb=0.4, smoothing_velocity=0.02)
    result = _run("compiled", friction=friction)
    expected = 0.3 * result.v + 0.4 * np.tanh(result.v / 0.02)
    np.testing.assert_allclose(result.friction, expected, rtol=0, atol=1e-12)
