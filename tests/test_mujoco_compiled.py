"""The MuJoCo plant with compiled laws (issue 23): the compiled step between ``mj_step`` calls
gives the object path's trajectory, a law without a compiled form keeps the object path, and
MuJoCo's warnings go to logging, never to ``MUJOCO_LOG.TXT`` in the current directory.

The tolerance of the trajectory comparison, 1e-9 of each signal's scale, is the goldens' bound
(``docs/design.md``): the two paths call the same kernels and MuJoCo with the same inputs, so
what is left is the rounding of the few products the object API writes with numpy (measured: 0
to 1e-14 relative on this machine; the stiff contact of the cases amplifies such a difference
by far less than 1e5 over their 0.05 s). A change of behaviour (a sign, a step of delay, the
force of the wrong step) moves the signals by orders of magnitude more.
"""

from __future__ import annotations

import logging

import numpy as np
import pytest

pytest.importorskip("mujoco", reason="mujoco is not installed (pip install 'hybridctl[mujoco]')")

import mujoco
from test_mujoco_plant import paper_case, stiff_contact

from hybridctl import Hardware, simulate
from hybridctl.controllers import FNNSlidingModeController, FNNSMCGains
from hybridctl.controllers.open_loop import OpenLoopController
from hybridctl.exceptions import SimulationDiverged
from hybridctl.hardware import IdealForceSensor, SampledForceSensor
from hybridctl.hardware.timing import ControlTiming
from hybridctl.plant import PaperDisturbance
from hybridctl.plant.mujoco import MujocoPlant
from hybridctl.scenarios.paper import PAPER_FRICTION
from hybridctl.simulation import mujoco_stepper

SIGNALS = (
    "q",
    "v",
    "tau",
    "lam",
    "friction",
    "disturbance",
    "phi",
    "sigma_min",
    "contact_force",
    "lam_measured",
    "learned",
)
"""The logged signals compared at every step."""
DESIRED = ("q_d", "v_d", "lam_d")
"""Compared at the control instants of a run without delay: the compiled step logs the
reference at t_k (as on the library's plants), the object path that of the command it holds
(computed at the last control instant, or at the one before under a delay)."""
BOUND = 1e-9


@pytest.fixture
def steppers(monkeypatch):
    """The MuJoCo steppers made during the test, in order."""
    made = []
    original = mujoco_stepper.MujocoStepper.__init__

    def remember(self, *args):
        original(self, *args)
        made.append(self)

    monkeypatch.setattr(mujoco_stepper.MujocoStepper, "__init__", remember)
    return made


def deviation(actual: np.ndarray, expected: np.ndarray) -> float:
    """max |actual − expected| / max |expected| (NaN where both are NaN)."""
    assert np.array_equal(np.isnan(actual), np.isnan(expected))
    if not np.isfinite(expected).any():
        return 0.0
    scale = float(np.nanmax(np.abs(expected))) or 1.0
    return float(np.nanmax(np.abs(actual - expected))) / scale


def ur5_run(world_table, compiled: bool):
    from hybridctl.scenarios import get_scenario
    from hybridctl.world import World

    world = None if world_table is None else World.from_table(world_table)
    scenario = get_scenario(
        "ur5-plane", controller="hybrid-rc", plant="mujoco", t_end=0.05, world=world
    )
    if not compiled:
        scenario.controller.compiled_law = lambda: None  # the same law, through compute()
    return scenario.run(progress=False, world=world)


def paper_run(compiled: bool, delay: int = 0):
    """The paper's law with its force feedback (A_λ > 0, T ≠ 0) at 1 kHz (every 10 steps):
    with the ideal sensor (the previous step's force, folded in at the control instant), or
    with ``delay``, a sampled sensor and a period of computation delay."""
    wall, reference_controller, q0 = paper_case()
    gains = FNNSMCGains.paper(A_lambda=0.5, switching="boundary-layer", boundary_layer=0.05)
    controller = FNNSlidingModeController(wall, reference_controller.reference, gains)
    if not compiled:
        controller.compiled_law = lambda: None
    plant = MujocoPlant(
        wall, PAPER_FRICTION, PaperDisturbance(), dt=1e-4, contact=stiff_contact(1e-4)
    )
    sensor = SampledForceSensor(period=10) if delay else IdealForceSensor()
    hardware = Hardware(sensor, control=ControlTiming(rate=1000.0, delay=delay))
    return simulate(plant, controller, q0, t_end=0.05, dt=1e-4, hardware=hardware)


CASES = {
    "ur5-plane hybrid-rc": lambda compiled: ur5_run(None, compiled),
    "ur5-plane hybrid-rc realistic": lambda compiled: ur5_run(
        {"preset": "realistic", "contact": {"friction": 0.3}}, compiled
    ),
    "paper arm, force feedback": paper_run,
    "paper arm, force feedback, delay": lambda compiled: paper_run(compiled, delay=1),
}


@pytest.mark.parametrize("case", list(CASES))
def test_the_compiled_law_between_mj_steps_gives_the_object_paths_trajectory(case, steppers):
    """0.05 s of each case, compiled and through the law's object API. ``ur5-plane hybrid-rc``
    takes the fused compiled calls (the controller reads the plant's model, the run's q and v
    are MuJoCo's qpos and qvel); ``realistic`` (encoders, a noisy sampled sensor, 1 kHz
    control, torque limits, the library's surface friction μ = 0.3) one call per part; the
    paper's law folds T λ_meas into the torque at each control instant and holds it.
    Every signal within 1e-9 of its scale, the flags and the self-check equal."""
    compiled = CASES[case](True)
    assert steppers[-1].compiled
    objects = CASES[case](False)
    assert not steppers[-1].compiled
    for name in SIGNALS:
        assert deviation(getattr(compiled, name), getattr(objects, name)) <= BOUND, name
    control = compiled.metadata["control"]
    for name in DESIRED if not control["delay_periods"] else ():
        period = control["period_steps"]
        instants = getattr(compiled, name)[::period], getattr(objects, name)[::period]
        assert deviation(*instants) <= BOUND, name
    for name in ("in_contact", "rank_deficient", "impulse"):
        assert np.array_equal(getattr(compiled, name), getattr(objects, name)), name
    checks = [run.metadata["plant"]["self_check"]["last_run"] for run in (compiled, objects)]
    assert checks[0]["steps"] == checks[1]["steps"] == len(compiled.t)
    assert checks[0]["unconverged_steps"] == checks[1]["unconverged_steps"]
    assert abs(compiled.lam).max() > 0.5  # in contact, pushing


def test_without_compiled_reading_of_mjdata_the_object_path_runs(steppers, monkeypatch):
    """Where compiled code cannot read this MuJoCo's mjData (its layout not confirmed), a
    compiled law runs through the object path, with the same log."""
    import hybridctl.plant.mujoco as plant_module

    compiled = paper_run(True)
    monkeypatch.setattr(plant_module, "mujoco_memory", lambda model, data: None)
    fallback = paper_run(True)
    assert steppers[0].compiled and not steppers[1].compiled
    for name in SIGNALS:
        assert deviation(getattr(fallback, name), getattr(compiled, name)) <= BOUND, name


def test_mujoco_warnings_go_to_logging_and_no_file_is_written(tmp_path, monkeypatch, caplog):
    """A torque MuJoCo refuses (beyond 1e10): its warning is logged by hybridctl.plant.mujoco,
    the run stops, and the current directory is left as it was (MuJoCo's own handler writes
    MUJOCO_LOG.TXT there). A Python law keeps the object path."""
    monkeypatch.chdir(tmp_path)
    wall, _, q0 = paper_case()
    plant = MujocoPlant(wall, dt=1e-4)
    assert mujoco.get_mju_user_warning() is not None
    law = OpenLoopController(2, lambda t: np.full(2, 1e11))
    with caplog.at_level(logging.WARNING), pytest.raises(SimulationDiverged):
        simulate(plant, law, q0, t_end=0.01, dt=1e-4)
    warned = [r for r in caplog.records if r.name == "hybridctl.plant.mujoco"]
    assert warned and "CTRL" in warned[0].getMessage()
    assert list(tmp_path.iterdir()) == []


def test_a_warning_handler_of_ones_own_is_kept():
    previous = mujoco.get_mju_user_warning()

    def mine(message: str) -> None:
        pass

    try:
        mujoco.set_mju_user_warning(mine)
        MujocoPlant(paper_case()[0], dt=1e-4)
        assert mujoco.get_mju_user_warning() is mine
    finally:
        mujoco.set_mju_user_warning(previous)


def test_the_step_of_other_plants_holds_no_mujoco_type(steppers):
    """After a compiled MuJoCo run, no compiled function of the other plants' step has a
    signature with a MuJoCo type: numba's disk-cache index of a function holds every
    signature's types, so such an entry would make every later run of a rigid plant import
    MuJoCo (≈ 0.2 s) to read that index."""
    from numba.core.registry import CPUDispatcher

    from hybridctl.simulation import compiled_step

    ur5_run(None, True)
    assert steppers[-1].compiled
    dispatchers = [
        value for value in vars(compiled_step).values() if isinstance(value, CPUDispatcher)
    ]
    assert compiled_step._make_plant_form in dispatchers
    for dispatcher in dispatchers:
        for signature in dispatcher.signatures:
            assert "mujoco" not in str(signature).lower(), (dispatcher.__name__, signature)
