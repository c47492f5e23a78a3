"""A scenario file can hold any surface a Python user can write: φ(x, y, z) as text."""

from __future__ import annotations

import pytest

from hybridctl import ScenarioError
from hybridctl.scenarios import SCENARIO_FILES, build_scenario, load_spec


def _bowl(phi: str) -> dict:
    spec = load_spec(SCENARIO_FILES["ur5-plane"])
    spec["constraint"]["surfaces"] = [{"kind": "expression", "phi": phi}]
    spec["reference"]["radius"] = 0.05
    spec["claims"] = {"t_from": 0.0}
    return spec


def test_a_surface_written_as_an_expression_runs_with_its_exact_derivatives():
    scenario = build_scenario(
        _bowl("z - 0.389 - 0.5*(x - 0.35)**2 - 0.2*(y - 0.11)**2"), t_end=0.05
    )
    surface = scenario.constraint.surfaces[0]
    assert surface.describe()["expression"].startswith("z - 0.389")
    result = scenario.run(progress=False)
    assert result.is_finite() and result.max_constraint_violation() < 1e-8
    assert result.dynamics_residual().passes(1e-6)  # rebuilt from the saved expression


def test_a_bad_expression_names_its_key():
    with pytest.raises(ScenarioError, match=r"constraint\.surfaces\[0\]|surfaces.*#1"):
        build_scenario(_bowl("z - import os"), t_end=0.05)


def test_the_task_space_reference_does_not_bend_at_the_end_of_the_run():
    """The splines' clamped end (zero velocity) once sat two samples past t_end and bent q̇_d in
    the run's last milliseconds (q̈_d ≈ 100 rad/s²); sampled 0.25 s past, it stays outside."""
    import numpy as np

    def peak_acceleration(margin, start, end):
        spec = load_spec(SCENARIO_FILES["ur5-plane"])
        if margin is not None:
            spec["reference"]["end_margin"] = margin
        reference = build_scenario(spec, t_end=2.0).controller.reference
        return np.abs(reference.sample(np.linspace(start, end, 101), 6, 6).a_a).max()

    inside = peak_acceleration(None, 1.0, 1.9)
    assert peak_acceleration(0.004, 1.9, 2.0) > 5 * inside  # the old sampling: the bend is there
    assert peak_acceleration(None, 1.9, 2.0) < 1.5 * inside
