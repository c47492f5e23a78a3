"""Force-sensor and control presets (hybridctl.world.presets): composed into a world by name,
and reproduced by the measured force signal of a run, read back from result.npz."""

from __future__ import annotations

import numpy as np
import pytest

from hybridctl.results.outputs import run_scenario
from hybridctl.results.result import SimulationResult
from hybridctl.scenarios import get_scenario
from hybridctl.world import World, WorldError
from hybridctl.world.components import world_from_option
from hybridctl.world.presets import CONTROL_PRESETS, SENSOR_PRESETS


def test_a_component_named_in_a_table_or_after_a_plus_replaces_its_section():
    by_table = World.from_table(
        {"preset": "realistic", "sensors": {"force": "robotiq-ft300"}, "control": "ur-rtde"}
    )
    by_option = world_from_option("realistic+robotiq-ft300+ur-rtde")
    assert by_table == by_option
    force = by_table.sensors.force
    assert (force.rate, force.noise, force.drift, force.resolution) == (100.0, 0.1, 0.11, 0.1)
    assert (by_table.control.rate, by_table.control.delay) == (500.0, 1)
    assert by_table.contact == World.preset("realistic").contact  # the rest is realistic's
    with pytest.raises(WorldError, match=r"^--world: 'ft300' in .* allowed after '\+': ati"):
        world_from_option("realistic+ft300")
    with pytest.raises(WorldError, match=r"^world\.control: 'rtde' is not a preset"):
        World.from_table({"control": "rtde"})


@pytest.mark.parametrize("name", list(SENSOR_PRESETS))
def test_every_sensor_preset_is_a_complete_valid_section(name):
    world = World.from_table({"sensors": {"force": name}})
    assert world.sensors.force.model_dump() == dict(SENSOR_PRESETS[name])


@pytest.mark.parametrize("name", list(CONTROL_PRESETS))
def test_every_control_preset_is_a_valid_section(name):
    assert World.from_table({"control": name}).control.model_dump() == dict(CONTROL_PRESETS[name])


@pytest.fixture(scope="module")
def ur_sensor_run(tmp_path_factory):
    """ur5-plane for 1 s in realistic with UR's built-in sensor (500 Hz, latency 1, 0.5 N
    noise, 2.5 N bias, 0.05 N/√s drift, 0.1 N resolution), read back from result.npz."""
    folder = tmp_path_factory.mktemp("ur-sensor")
    world = world_from_option("realistic+ur-e-series")
    scenario = get_scenario("ur5-plane", t_end=1.0, world=world)
    run_scenario(scenario, folder, replay=False, progress=False, world=world)
    return SimulationResult.load(folder), world.sensors.force


def test_the_measured_force_reproduces_its_preset(ur_sensor_run):
    result, preset = ur_sensor_run
    period = round(1.0 / (preset.rate * result.dt))  # 4 steps of 5e-4 s at 500 Hz
    measured, lam = result.lam_measured[:, 0], result.lam[:, 0]
    changes = np.flatnonzero(np.diff(measured) != 0.0) + 1
    assert changes.size > 400 and np.all((changes - 1) % period == 0)  # held, sampled exactly
    steps = np.arange(1 + period * (preset.latency + 1), len(measured), period)
    lags = {}
    for lag in range(4):  # sample j, seen L samples later, is the force of step (j − L)·p
        sampled = lam[steps - 1 - lag * period]
        lags[lag] = measured[steps] - sampled
    spread = {lag: float(np.std(residual)) for lag, residual in lags.items()}
    assert min(spread, key=spread.get) == preset.latency  # the latency, exactly
    residual = lags[preset.latency]
    assert np.std(residual) == pytest.approx(preset.noise, rel=0.1)
    assert np.mean(residual) == pytest.approx(preset.bias, abs=0.15)
    quanta = measured[steps] / preset.resolution
    np.testing.assert_allclose(quanta, np.round(quanta), atol=1e-6)


def test_the_drift_is_a_random_walk_of_its_stated_size():
    """σ_w √dt_s per sample, from the sensor alone (no noise): the increments of the reading of
    a constant force."""
    from hybridctl.hardware.sensors import SampledForceSensor

    sensor = SampledForceSensor(0.0, seed=3, drift=0.2)
    sensor.reset(1, 1e-3)
    readings = []
    for _ in range(20000):
        sensor.update(np.array([5.0]))
        readings.append(sensor.measure()[0])
    steps = np.diff(np.asarray(readings) - 5.0)
    assert readings[0] == 5.0  # w_0 = 0
    assert np.std(steps) == pytest.approx(0.2 * np.sqrt(1e-3), rel=0.05)
    form = SampledForceSensor(0.0, seed=3, drift=0.2)
    form.reset(1, 1e-3)
    compiled = form.compiled_sensor(20000, 1)
    np.testing.assert_allclose(compiled.noise[:20000, 0], np.asarray(readings) - 5.0, atol=1e-12)
