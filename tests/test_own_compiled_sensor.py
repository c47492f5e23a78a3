"""A force sensor of one's own, defined here, runs on the compiled stepper through the sensor hook
(:func:`hybridctl.hooks.compiled_sensor`): its record and kernel in one place, nothing edited in
the compiled step."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import pytest
from numba import njit

from hybridctl import Hardware, simulate
from hybridctl.hardware.sensors import ForceSensor, SampledForceSensor
from hybridctl.hooks import compiled_sensor, sensor_kernel
from hybridctl.scenarios import get_scenario
from hybridctl.simulation.options import SimulationOptions


class ScaledRecord(NamedTuple):
    gain: float
    value: np.ndarray


@compiled_sensor(ScaledRecord)
@njit
def scaled_reading(sensor, inputs):  # type: ignore[no-untyped-def]
    for i in range(sensor.value.shape[0]):
        sensor.value[i] = sensor.gain * inputs.lam[i]
    return sensor.value


class ScaledSensor(ForceSensor):
    """λ_meas = g λ of the last step: a miscalibrated sensor without noise."""

    kind = "scaled"

    def __init__(self, gain: float) -> None:
        self.gain = gain
        self._value = np.zeros(1)

    def reset(self, m: int, dt: float) -> None:
        self._value = np.zeros(m)

    def measure(self) -> np.ndarray:
        return self._value

    def update(self, lam: np.ndarray, contact: Any = None) -> None:
        self._value = self.gain * lam

    def compiled_sensor(self, n: int, m: int) -> tuple[Any, ...] | None:
        return ScaledRecord(self.gain, self._value)


def _run(sensor: ForceSensor, stepper: str) -> Any:
    scenario = get_scenario("ur5-plane", t_end=0.2)
    return simulate(
        scenario.plant,
        scenario.controller,
        scenario.q0,
        scenario.v0,
        t_end=scenario.t_end,
        dt=scenario.dt,
        hardware=Hardware(sensor=sensor),
        progress=False,
        options=SimulationOptions(stepper=stepper),
    )


@pytest.fixture(scope="module")
def compiled_half() -> Any:
    return _run(ScaledSensor(0.5), "compiled")  # raises where it had no compiled form


def test_the_sensor_runs_compiled_and_reads_what_its_kernel_says(compiled_half):
    lam, measured = compiled_half.lam[:, 0], compiled_half.lam_measured[:, 0]
    np.testing.assert_allclose(measured[1:], 0.5 * lam[:-1], rtol=0, atol=1e-12)
    assert np.abs(lam).max() > 1.0  # a force to read
    assert sensor_kernel(ScaledRecord) is scaled_reading


def test_its_object_api_gives_the_same_run(compiled_half):
    by_object = _run(ScaledSensor(0.5), "object")
    np.testing.assert_allclose(by_object.tau, compiled_half.tau, rtol=1e-9, atol=1e-8)


def test_at_gain_one_it_is_the_library_sampled_sensor_unfiltered(compiled_half):
    """An independent cross-check: the library's sampled sensor with its defaults (no noise, no
    filter, every step) reads λ of the last step too."""
    own, library = _run(ScaledSensor(1.0), "compiled"), _run(SampledForceSensor(), "compiled")
    np.testing.assert_allclose(own.tau, library.tau, rtol=0, atol=1e-12)
    assert np.abs(own.tau - compiled_half.tau).max() > 1e-3  # the gain matters
