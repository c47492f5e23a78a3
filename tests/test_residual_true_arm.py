"""SimulationResult.dynamics_residual re-evaluates eq. (1) with the arm the plant simulated (a
world's plant.urdf) and the logged contact force: it holds on the true arm and fails on the
nominal one when the masses differ."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

from hybridctl.results.result import SimulationResult
from hybridctl.scenarios import get_scenario
from hybridctl.world import World


@pytest.fixture(scope="module")
def heavier_arm_run(tmp_path_factory):
    """The paper's case for 0.1 s on an arm 20 % heavier than the controller's model."""
    folder = tmp_path_factory.mktemp("heavier")
    world = World.from_table({"arm": {"mass_scale": 1.2}})
    result = get_scenario("paper", t_end=0.1).run(progress=False, world=world, folder=folder)
    return result, folder


def test_the_residual_rebuilds_the_true_arm_and_fails_on_the_nominal_one(heavier_arm_run):
    result, folder = heavier_arm_run
    assert result.had_world
    assert result.rebuild_robot().source == str(folder / "plant.urdf")
    assert result.rebuild_robot("nominal").source.endswith("paper_2link.urdf")
    true_arm = result.dynamics_residual()
    assert true_arm.passes(1e-9), true_arm
    nominal_arm = result.dynamics_residual(result.rebuild_nominal_constraint())
    assert nominal_arm.relative > 1e-2 and not nominal_arm.passes(1e-3), nominal_arm


def test_the_residual_uses_the_logged_contact_force(heavier_arm_run):
    """A wrong contact force breaks eq. (1); an unknown one (NaN) falls back to J_Φᵀ λ."""
    result, _ = heavier_arm_run
    assert np.isfinite(result.contact_force).all()
    wrong = SimulationResult(**{**vars(result), "contact_force": 1.01 * result.contact_force})
    assert wrong.dynamics_residual().relative > 1e-4  # 1 % of the force: no longer eq. (1)
    unknown = np.full_like(result.contact_force, np.nan)
    fallback = SimulationResult(**{**vars(result), "contact_force": unknown})
    assert fallback.dynamics_residual().passes(1e-9)


def test_a_result_saved_before_contact_force_was_logged_checks_with_lambda(
    heavier_arm_run, tmp_path
):
    result, _ = heavier_arm_run
    result.save(tmp_path / "run")
    archive = tmp_path / "run" / "result.npz"
    with zipfile.ZipFile(archive) as old:
        members = {name: old.read(name) for name in old.namelist()}
    with zipfile.ZipFile(archive, "w") as new:
        for name, data in members.items():
            if name.removesuffix(".npy") not in ("contact_force", "in_contact", "impulse"):
                new.writestr(name, data)
    loaded = SimulationResult.load(tmp_path / "run")
    assert np.isnan(loaded.contact_force).all()
    assert loaded.dynamics_residual().passes(1e-9)
    assert not loaded.dynamics_residual(loaded.rebuild_nominal_constraint()).passes(1e-3)
