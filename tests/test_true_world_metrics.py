"""Metrics of a run measured in the world its plant simulated (SimulationResult.world_metrics):
the tool point against the reference carried onto the true surface, the normal force of the
logged contact force, penetration, time out of contact, impacts, peak torque against its limit;
the claims table and the task-space figures show them; the nominal world keeps today's values."""

from __future__ import annotations

import numpy as np
import pytest

from hybridctl.results import report
from hybridctl.results.result import SimulationResult, carried_onto
from hybridctl.scenarios import get_scenario
from hybridctl.studies.metrics import comparison_metrics
from hybridctl.world import World

OFFSET = 0.002
"""The true table is 2 mm above the nominal one [m]."""


@pytest.fixture(scope="module")
def ur5():
    return get_scenario("ur5-plane", t_end=0.3)


@pytest.fixture(scope="module")
def nominal_run(ur5):
    return ur5.run(progress=False)


@pytest.fixture(scope="module")
def raised_table_run(ur5, tmp_path_factory):
    world = World.from_table({"surface": {"offset": OFFSET}})
    return ur5.run(progress=False, world=world, folder=tmp_path_factory.mktemp("raised"))


def test_the_reference_is_carried_onto_the_raised_table(ur5, raised_table_run):
    """On a table raised by 2 mm the nominal reference is 2 mm off; carried onto the true
    table it is the translation, and the tool's in-plane error is what is left."""
    result = raised_table_run
    assert result.metadata["constraint"]["surfaces"][0]["point"][2] == pytest.approx(
        ur5.constraint.surfaces[0].point[2] + OFFSET
    )
    rows = np.arange(0, len(result.t), 20)
    carried = result.tool_point_errors(rows)
    nominal = ur5.constraint
    naive = np.array(
        [np.linalg.norm(nominal.point(result.q[k]) - nominal.point(result.q_d[k])) for k in rows]
    )
    # the naive distance holds the 2 mm step; the carried one is its in-plane part
    assert naive.min() > 0.9 * OFFSET
    np.testing.assert_allclose(naive**2, carried**2 + OFFSET**2, rtol=0, atol=2e-8)
    true_plane = result.rebuild_constraint().surfaces
    x_d = nominal.point(result.q_d[-1])
    raised = x_d + np.array([0.0, 0.0, OFFSET])
    np.testing.assert_allclose(carried_onto(true_plane, x_d), raised, atol=1e-15)


def test_the_samples_are_indices_or_a_window_mask(raised_table_run):
    """A mask of the run's samples (:meth:`SimulationResult.window`) picks the samples it holds,
    as their indices do (a mask read as indices would measure samples 0 and 1 only)."""
    from hybridctl.exceptions import InvalidParameterError

    result = raised_table_run
    window = result.window(0.1)
    by_mask, by_index = (
        result.tool_point_errors(window),
        result.tool_point_errors(np.flatnonzero(window)),
    )
    assert len(by_mask) == window.sum() > 2
    np.testing.assert_array_equal(by_mask, by_index)
    np.testing.assert_array_equal(
        result.normal_push(indices=window), result.normal_push(indices=np.flatnonzero(window))
    )
    with pytest.raises(InvalidParameterError, match="run's 601 entries"):
        result.tool_point_errors(window[:-1])


def test_the_normal_force_is_the_contact_force_along_the_true_normal(raised_table_run):
    result = raised_table_run
    push = result.normal_push()
    np.testing.assert_allclose(push[:, 0], result.contact_force[:, 2], rtol=1e-12, atol=1e-9)
    # a bilateral rigid table: the same figure as −s (λ − λ_d), s = +1 above the table
    errors = result.normal_force_errors(0.1)
    late = result.t >= 0.1
    np.testing.assert_allclose(errors, -(result.lam - result.lam_d)[late], rtol=1e-9, atol=1e-9)
    assert result.commanded_push()[-1, 0] > 5.0  # the table pushes (λ_d < 0)


def test_penetration_time_out_of_contact_impacts_and_torque_ratio_are_read_from_the_log(
    raised_table_run,
):
    result = raised_table_run
    fields = {name: np.array(getattr(result, name)) for name in ("phi", "in_contact", "tau")}
    free = slice(100, 150)  # 50 samples off the table, 1 mm above it, then 2 µm into it
    fields["in_contact"][free] = False
    fields["phi"][free] = 1e-3
    fields["phi"][150:160] = -2e-6
    spec = {**result.metadata["world"]["spec"], "contact": {"model": "compliant"}}
    metadata = {
        **result.metadata,
        "world": {**result.metadata["world"], "spec": spec},
        "actuators": {"torque_limit_Nm": [150.0, 150.0, 150.0, 28.0, 28.0, None]},
    }
    edited = SimulationResult(**{**vars(result), **fields, "metadata": metadata})
    assert edited.contact_model == "compliant"
    assert edited.time_out_of_contact() == pytest.approx(50 * result.dt)
    assert edited.time_out_of_contact(t_from=result.t[125]) == pytest.approx(25 * result.dt)
    assert edited.impacts() == 1 and edited.impacts(t_from=result.t[151]) == 0
    assert edited.penetration() == pytest.approx(2e-6)
    assert edited.world_metrics(0.0).violation == pytest.approx(2e-6)
    ratios = edited.peak_torque_ratios()
    assert np.isnan(ratios).sum() == 0 and ratios[-1] == 0.0  # None: an unlimited joint
    limits = np.array([150.0, 150.0, 150.0, 28.0, 28.0])
    np.testing.assert_allclose(ratios[:5], np.abs(result.tau).max(axis=0)[:5] / limits)
    # the run itself: bilateral, always in contact, pushing, no limits
    metrics = result.world_metrics(0.1)
    assert metrics.time_out_of_contact == 0.0 and metrics.impacts == 0
    assert metrics.violation == metrics.phi_max < 1e-6 and np.isnan(metrics.peak_torque_ratio)


def test_the_claims_table_and_figures_of_a_world_run_measure_the_true_world(
    ur5, raised_table_run, tmp_path
):
    result = raised_table_run
    claims = {claim.name: claim for claim in report.run_claims(ur5, result)}
    metrics = result.world_metrics(0.0)  # the run ends before [claims] t_from: all of it
    assert claims["tool-point error on the true surface"].measured == pytest.approx(
        metrics.tool_error_max * 1e3
    )
    # the scenario's own row measures against the nominal table, 2 mm below the tool, after
    # the true world's rows, and carries no verdict (the bounds hold the true surface)
    nominal = claims["tool-point error on the nominal surface"]
    assert nominal.measured > 0.9 * OFFSET * 1e3 and nominal.holds is None
    names = list(claims)
    assert names.index("tool-point error on the true surface") < names.index(
        "tool-point error on the nominal surface"
    )
    assert claims["time pulling"].measured == 0.0
    series = report.task_series(
        result, ur5.constraint, ur5.controller.reference, true=result.rebuild_constraint()
    )
    assert series.true_world and not series.out_of_contact.any()
    assert series.error_mm.max() == pytest.approx(metrics.tool_error_max * 1e3, rel=1e-9)
    for figure in report.scenario_figures(ur5, result):
        assert figure.draw(tmp_path / figure.name).stat().st_size > 10_000


def test_the_nominal_world_keeps_its_metrics(ur5, nominal_run):
    result = nominal_run
    claims = report.run_claims(ur5, result)
    assert not result.had_world
    assert claims == ur5.claims(result) + report.learned_claims(ur5, result, 0.0)
    assert [c.name for c in claims[-2:]] == [
        "FNN share of the unmodelled reduced torque",
        "FNN correlation with the unmodelled torque",
    ]
    metrics = result.world_metrics(0.1, constraint=ur5.constraint)
    assert metrics.force_error_max == result.force_tracking_error(0.1)
    assert metrics.force_error_rms == result.force_rms_error(0.1)
    assert metrics.phi_max == result.max_constraint_violation(0.1)
    point = ur5.constraint.point
    late = np.flatnonzero(result.t >= 0.1)
    tool = [np.linalg.norm(point(result.q[k]) - point(result.q_d[k])) for k in late]
    assert metrics.tool_error_max == max(tool)
    assert comparison_metrics(ur5, result, 0.1)["tool_error_max"] == max(tool)
