"""Figures of a run: a task-space scenario is shown by its tool path on the surface (in the
surface's own coordinates), its tracking error in mm and the normal force; the paper's case by
its Fig. 2 and 3."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from constraints import Cylinder, ImplicitSurface, Plane, Sphere
from hybridctl.references.task_space import smooth_ramp
from hybridctl.results import report
from hybridctl.scenarios import get_scenario, paper_scenario


def _circle(center, e1, e2, radius, n=50):
    angles = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return center + radius * (np.outer(np.cos(angles), e1) + np.outer(np.sin(angles), e2))


def test_plane_coordinates_are_two_orthonormal_axes_in_the_plane_in_mm():
    normal = np.array([0.0, 0.3, 1.0]) / np.hypot(0.3, 1.0)
    plane = Plane([0.4, 0.1, 0.3], normal)
    e1 = np.cross(normal, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    center = np.array([0.4, 0.1, 0.3]) + 0.05 * e1
    points = _circle(center, e1, np.cross(normal, e1), 0.08)
    coordinates = report.surface_coordinates(plane, points, center)
    np.testing.assert_allclose(np.hypot(coordinates.u, coordinates.v), 80.0, rtol=1e-12)
    assert coordinates.equal and coordinates.u_label.endswith("[mm]")


def test_sphere_coordinates_are_azimuth_and_elevation_about_the_anchor():
    sphere = Sphere([0.1, 0.2, 0.3], 0.5)
    anchor = sphere.center + 0.5 * np.array([1.0, 0.0, 0.0])
    azimuth, elevation = np.radians(20.0), np.radians(-35.0)
    direction = np.array(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            np.sin(elevation),
        ]
    )
    coordinates = report.surface_coordinates(sphere, [sphere.center + 0.5 * direction], anchor)
    # forward = +x, up = +z, so that side = up × forward = +y: azimuth measured towards +y
    assert coordinates.u[0] == pytest.approx(20.0) and coordinates.v[0] == pytest.approx(-35.0)
    assert "azimuth [deg]" in coordinates.u_label and "elevation [deg]" in coordinates.v_label


def test_cylinder_coordinates_are_the_axial_position_and_the_angle_about_the_axis():
    pipe = Cylinder([0.2, 0.0, 0.4], [0.0, 1.0, 0.0], 0.05)
    anchor = np.array([0.2, 0.03, 0.45])  # on top of the pipe
    point = np.array([0.2 + 0.05 * np.sin(0.3), -0.02, 0.4 + 0.05 * np.cos(0.3)])
    coordinates = report.surface_coordinates(pipe, [point], anchor)
    assert coordinates.u[0] == pytest.approx(-50.0)  # 5 cm along −y from the anchor [mm]
    assert abs(coordinates.v[0]) == pytest.approx(np.degrees(0.3))
    assert not coordinates.equal


def test_other_surfaces_use_the_path_s_best_fit_plane():
    sheet = ImplicitSurface(lambda x: float(x[2] - 0.3))
    points = _circle(np.array([0.3, 0.0, 0.3]), np.eye(3)[0], np.eye(3)[1], 0.04)
    coordinates = report.surface_coordinates(sheet, points, points.mean(axis=0))
    np.testing.assert_allclose(np.hypot(coordinates.u, coordinates.v), 40.0, rtol=1e-9)


@pytest.fixture(scope="module")
def ur5_run():
    scenario = get_scenario("ur5-plane", t_end=0.3)
    return scenario, scenario.run(progress=False)


def test_a_task_space_run_shows_the_tool_path_the_error_in_mm_and_the_normal_force(
    ur5_run, tmp_path
):
    scenario, result = ur5_run
    figures = report.scenario_figures(scenario, result)
    assert [f.name for f in figures] == [
        "fig2_tool_path.png",
        "fig3_force_tracking.png",
        "fig4_learned_torque.png",  # the default law has an FNN
    ]
    for figure in figures:
        assert figure.draw(tmp_path / figure.name).stat().st_size > 10_000
    reference = scenario.controller.reference
    series = report.task_series(result, scenario.constraint, reference)
    points = np.array([scenario.constraint.point(q) for q in result.q])
    error_mm = np.linalg.norm(points - reference.point(result.t), axis=1) * 1e3
    np.testing.assert_allclose(series.error_mm, error_mm, rtol=1e-12, atol=1e-12)
    # on the table's own axes, x − x_d in the plane is the whole error (Φ = 0 holds x on it)
    assert series.target.u_label == "along +x [mm]" and series.target.v_label == "along +y [mm]"
    in_plane = np.hypot(series.path.u - series.target.u, series.path.v - series.target.v)
    np.testing.assert_allclose(in_plane, error_mm, atol=1e-4)
    # the normal force is the table's push on the tool, rising to + 10 N over 0.5 s
    assert (series.push_d >= -1e-12).all()
    assert series.push_d[-1, 0] == pytest.approx(10.0 * smooth_ramp(0.3, 0.5))
    assert np.abs(series.push[-1] - series.push_d[-1]).max() < 1.0


def test_the_paper_run_keeps_the_paper_s_figures(tmp_path):
    scenario = paper_scenario(t_end=0.05)
    result = scenario.run(progress=False)
    figures = report.scenario_figures(scenario, result)
    assert [f.name for f in figures] == [
        "fig2_joint1_tracking.png",
        "fig3_force_tracking.png",
        "fig4_learned_torque.png",
    ]
    for figure in figures:
        assert figure.draw(tmp_path / figure.name).is_file()


def test_the_claims_table_fits_its_width_and_a_saturated_torque_is_at_the_limit():
    """Long "how" texts wrap under their row within report.TABLE_WIDTH columns; a claim's
    verdict, where it has one, replaces yes / NO."""
    from hybridctl.results.report import TABLE_WIDTH, claims_table
    from hybridctl.scenarios.base import Claim

    claims = [
        Claim("FNN share of the unmodelled reduced torque", "—", 0.43, "", None, "x " * 120),
        Claim("peak torque / limit", "≤ 1", 1.0, "", None, "clamped", "at the limit"),
        Claim("tool-point error", "≤ 1 mm", 0.2, "mm", True, "max ‖x − x_d‖"),
    ]
    table = claims_table(claims)
    assert max(len(line) for line in table.splitlines()) <= TABLE_WIDTH
    torque = next(line for line in table.splitlines() if line.startswith("peak torque"))
    assert torque.split()[-3:] == ["at", "the", "limit"]
    assert "yes" in next(line for line in table.splitlines() if line.startswith("tool-point"))


def test_the_grey_bands_say_what_they_are_in_the_legend(monkeypatch, tmp_path):
    """The paper's start is a rank loss (q = (0, π), σ_min(J_b) = 0): the force figure's grey
    band carries its meaning in each panel's legend, once."""
    scenario = paper_scenario(t_end=0.05)
    result = scenario.run(progress=False)
    legends = []
    pyplot = report.load_pyplot()
    monkeypatch.setattr(pyplot, "close", lambda figure: legends.extend(
        [text.get_text() for axis in figure.axes for text in axis.get_legend().get_texts()]
    ))  # fmt: skip
    report.plot_force_tracking(result, tmp_path / "force.png", rank_loss_window=0.1)
    band = "rank loss, σ_min(J_b) < 0.1: left out of the force metrics"
    assert legends.count(band) == 2, legends


def test_what_a_drawer_receives_does_not_grow_with_the_run():
    """A figure of the paper's case carries its curves' envelopes, not the log: the job a
    drawer process unpickles is the same size for a run twice as long, and each curve keeps
    the run's extremes (the envelope's minimum and maximum are the samples')."""
    sizes, logs = {}, {}
    for t_end in (1.0, 2.0):
        scenario = paper_scenario(t_end=t_end)
        result = scenario.run(progress=False)
        figures = report.scenario_figures(scenario, result)
        sizes[t_end] = [len(pickle.dumps(figure)) for figure in figures]
        force = report.force_tracking_figure(result, rank_loss_window=scenario.rank_loss_window)
        measured = force.top.curves[1]
        assert measured.y.size <= 6000 < result.t.size
        assert measured.y.max() == result.lam[:, 0].max()
        assert measured.y.min() == result.lam[:, 0].min()
        logs[t_end] = len(pickle.dumps(result))
    assert sizes[1.0] == pytest.approx(sizes[2.0], rel=0.05)
    assert logs[2.0] > 1.9 * logs[1.0] > 5 * max(sizes[1.0])  # what was sent before
