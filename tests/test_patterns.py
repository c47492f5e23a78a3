"""Patterns on a surface (hybridctl.references.patterns): on the surface, C² at their corners and
waypoints, with the geometry they state (a raster's coverage, a spiral's speed, waypoints at
their times), refused with a typed error where they cannot be drawn, and tracked by the arm."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from constraints import Cylinder, ImplicitSurface, Plane, Sphere
from hybridctl import registry
from hybridctl.exceptions import InvalidParameterError
from hybridctl.references import (
    Lissajous,
    Raster,
    Spiral,
    SurfaceChart,
    TaskSpaceReference,
    Waypoints,
)
from hybridctl.references.patterns import TURN_OVERSHOOT, TURN_TIME

_TILTED = np.array([1.0, 0.0, 1.0]) / math.sqrt(2.0)
SURFACES = {
    "plane": (Plane([0.0, 0.0, 0.389], [0.0, 0.0, 1.0]), [0.35, 0.11, 0.389]),
    "sphere": (Sphere([0.4, 0.0, 0.2], 0.2), np.array([0.4, 0.0, 0.2]) + 0.2 * _TILTED),
    "cylinder": (Cylinder([0.3, 0.0, 0.3], [0.0, 1.0, 0.0], 0.1), [0.37, 0.02, 0.37]),
    "implicit": (
        ImplicitSurface(
            lambda x: x[2] - 0.3 - 0.5 * (x[0] ** 2 + 0.4 * x[1] ** 2),
            lambda x: np.array([-x[0], -0.4 * x[1], 1.0]),
            name="paraboloid",
        ),
        [0.05, 0.02, 0.3],
    ),
}
"""A table, a ball seen 45° off its top, a pipe along y seen 45° off its top, and a bowl whose
Hessian is taken by finite differences (m)."""

RAMP = 0.2
"""The patterns' ramp [s]."""

WAYPOINT_TIMES = [0.0, 0.5, 1.2, 2.0]
"""[s]"""


def make(kind, surface, center):
    """A small pattern of each kind [m, m/s]."""
    if kind == "raster":  # 3 lines 1 cm apart, 4 cm long, at 5 cm/s
        return Raster(surface, center, 0.04, 0.025, 0.01, 0.05, ramp=RAMP)
    if kind == "spiral":
        return Spiral(surface, center, 0.005, 0.03, 0.01, 0.05, phase=0.4, ramp=RAMP)
    if kind == "lissajous":
        return Lissajous(surface, center, 0.02, 0.015, 0.5, 1.0, 3.0, phase=0.3, ramp=RAMP)
    points = [[0.0, 0.0], [0.01, 0.0], [0.02, 0.01], [0.0, 0.02]]
    return Waypoints(surface, center, points, times=WAYPOINT_TIMES)


KINDS = ("raster", "spiral", "lissajous", "waypoints")
CASES = [(kind, name) for kind in KINDS for name in SURFACES]


def junctions(pattern):
    """The times [s] where a pattern's pieces meet: rest and cruise, lines and turns, waypoints."""
    if isinstance(pattern, Waypoints):
        return list(pattern.times)
    ends = [0.0, RAMP, pattern.duration - RAMP, pattern.duration]
    if not isinstance(pattern, Raster):
        return ends
    line, turn = pattern.width / pattern.speed, TURN_TIME * pattern.spacing / pattern.speed
    corners = []
    for k in range(len(pattern.line_offsets) - 1):
        corners += [k * (line + turn) + line, (k + 1) * (line + turn)]
    return ends + [tau + 0.5 * RAMP for tau in corners]  # nominal time + half a ramp (cruise)


@pytest.mark.parametrize(("kind", "name"), CASES)
def test_every_pattern_lies_on_the_surface_and_keeps_its_planar_coordinates(kind, name):
    surface, center = SURFACES[name]
    pattern = make(kind, surface, center)
    times = np.linspace(-0.1, pattern.duration + 0.1, 241)
    path = pattern.sample(times)
    assert max(abs(surface.value(x)) for x in path.x) <= 1e-9
    normals = np.array([surface.gradient(x) for x in path.x])
    assert np.abs(np.einsum("ij,ij->i", normals, path.xdot)).max() <= 1e-9  # ẋ tangent
    planar = np.array([pattern.planar(t).p for t in times])
    np.testing.assert_allclose(pattern.chart.coordinates(path.x), planar, atol=1e-12)
    json.dumps(pattern.describe())


@pytest.mark.parametrize(("kind", "name"), CASES)
def test_the_velocity_and_acceleration_are_the_paths_derivatives(kind, name):
    surface, center = SURFACES[name]
    pattern = make(kind, surface, center)
    times = np.linspace(0.01, pattern.duration - 0.01, 37)
    h = 1e-5
    now, after, before = (pattern.sample(times + d) for d in (0.0, h, -h))
    scale_v, scale_a = 1.0 + np.abs(now.xdot).max(), 1.0 + np.abs(now.xddot).max()
    np.testing.assert_allclose((after.x - before.x) / (2 * h), now.xdot, atol=1e-7 * scale_v)
    np.testing.assert_allclose((after.xdot - before.xdot) / (2 * h), now.xddot, atol=1e-6 * scale_a)
    np.testing.assert_allclose(np.array([pattern(t) for t in times]), now.x, atol=1e-15)


@pytest.mark.parametrize(("kind", "name"), CASES)
def test_velocity_and_acceleration_do_not_jump_at_corners_waypoints_or_the_ends(kind, name):
    """Across each junction (± 1e-7 s) ẋ moves by ≤ 1e-6 m/s and ẍ by ≤ 1e-4 m/s²: the
    raster's turn, a half circle, would jump by 2 V²/s = 0.5 m/s² at its corners."""
    surface, center = SURFACES[name]
    pattern = make(kind, surface, center)
    times = np.array(junctions(pattern))
    epsilon = 1e-7
    after, before = pattern.sample(times + epsilon), pattern.sample(times - epsilon)
    assert np.abs(after.xdot - before.xdot).max() <= 1e-6
    assert np.abs(after.xddot - before.xddot).max() <= 1e-4
    rest = pattern.sample([0.0, pattern.duration])  # from rest to rest, zero acceleration
    assert np.abs(rest.xdot).max() <= 1e-12 and np.abs(rest.xddot).max() <= 1e-9
    if isinstance(pattern, Raster):  # the tool keeps moving through its turns
        turns = np.linspace(junctions(pattern)[4], junctions(pattern)[5], 51)
        speed = np.linalg.norm(pattern.sample(turns).xdot, axis=1)
        assert speed.min() >= 0.88 * pattern.speed


@pytest.mark.parametrize("name", ["plane", "sphere"])
def test_a_raster_covers_its_rectangle_with_its_line_spacing(name):
    surface, center = SURFACES[name]
    width, height, spacing = 0.04, 0.025, 0.01
    raster = Raster(surface, center, width, height, spacing, 0.05, ramp=RAMP)
    offsets = raster.line_offsets
    assert len(offsets) == 3 and np.allclose(np.diff(offsets), spacing, rtol=0, atol=1e-15)
    assert abs(offsets.mean()) <= 1e-15  # centred: 2.5 mm left at each side, < spacing / 2
    times = np.arange(0.0, raster.duration, 2e-3)  # ≤ 0.1 mm apart along the path
    planar = raster.chart.coordinates(np.array([raster(t) for t in times]))
    grid = np.stack(
        np.meshgrid(
            np.linspace(-width / 2, width / 2, 41), np.linspace(-height / 2, height / 2, 26)
        ),
        axis=-1,
    ).reshape(-1, 2)
    distance, _ = cKDTree(planar).query(grid)
    assert distance.max() <= spacing / 2 + 1e-4
    for v in offsets:  # each line runs the whole width …
        on_line = planar[np.abs(planar[:, 1] - v) <= 1e-12, 0]
        assert on_line.min() <= -width / 2 + 1e-4 and on_line.max() >= width / 2 - 1e-4
    # … and the turns go TURN_OVERSHOOT spacings past its ends, not more
    assert np.abs(planar[:, 0]).max() == pytest.approx(
        width / 2 + TURN_OVERSHOOT * spacing, abs=1e-4
    )


@pytest.mark.parametrize("name", ["plane", "sphere"])
def test_a_spiral_is_archimedean_at_a_constant_tangential_speed(name):
    """On the plane ‖ẋ‖ = V between the ramps; on the ball it lies between V and
    V / cos θ_max, θ_max the tilt of the normal at the outer radius."""
    surface, center = SURFACES[name]
    inner, outer, pitch, speed = 0.005, 0.03, 0.01, 0.05
    spiral = Spiral(surface, center, inner, outer, pitch, speed, phase=0.4, ramp=RAMP)
    times = np.linspace(RAMP, spiral.duration - RAMP, 301)
    ratio = np.linalg.norm(spiral.sample(times).xdot, axis=1) / speed
    stretch = 1.0 if name == "plane" else 1.0 / math.sqrt(1.0 - (outer / 0.2) ** 2)
    assert ratio.min() >= 1.0 - 1e-9 and ratio.max() <= stretch + 1e-9
    planar = np.array([spiral.planar(t).p for t in np.linspace(0.0, spiral.duration, 3001)])
    radius = np.linalg.norm(planar, axis=1)
    angle = np.unwrap(np.arctan2(planar[:, 1], planar[:, 0]))
    np.testing.assert_allclose(radius - inner, pitch / (2 * np.pi) * (angle - 0.4), atol=1e-12)
    assert radius[0] == pytest.approx(inner, abs=1e-12)
    assert radius[-1] == pytest.approx(outer, abs=1e-12)


@pytest.mark.parametrize("name", ["plane", "cylinder"])
def test_waypoints_are_passed_at_their_times(name):
    surface, center = SURFACES[name]
    chart = SurfaceChart(surface, center)
    planar = np.array([[0.0, 0.0], [0.01, 0.0], [0.02, 0.01], [0.0, 0.02]])
    on_surface = np.array([chart.point(p) for p in planar])
    by_time = Waypoints(surface, center, on_surface, times=WAYPOINT_TIMES)  # 3-D points
    for t, x in zip(WAYPOINT_TIMES, on_surface, strict=True):
        np.testing.assert_allclose(by_time(t), x, atol=1e-12)
    by_speed = Waypoints(surface, center, planar, speeds=[0.02, 0.04, 0.02])
    chords = np.linalg.norm(np.diff(planar, axis=0), axis=1)
    expected = np.concatenate([[0.0], np.cumsum(chords / [0.02, 0.04, 0.02])])
    np.testing.assert_allclose(by_speed.times, expected, rtol=1e-15)
    for t, x in zip(expected, on_surface, strict=True):
        np.testing.assert_allclose(by_speed(t), x, atol=1e-12)
    inner = by_speed.sample(expected[1:-1])  # it does not stop at the inner waypoints
    assert np.linalg.norm(inner.xdot, axis=1).min() > 0.01
    np.testing.assert_allclose(by_speed(expected[-1] + 1.0), on_surface[-1], atol=1e-12)


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (
            lambda s, c: Raster(s, c, 0.04, 0.02, -0.01, 0.05),
            r"Raster spacing must be a finite positive",
        ),
        (lambda s, c: Raster(s, c, 0.04, 0.02, 0.01, 0.05, ramp=5.0), r"less than its ramp = 5 s"),
        (lambda s, c: Spiral(s, c, 0.03, 0.01, 0.01, 0.05), r"outer_radius = 0.01 m must exceed"),
        (lambda s, c: Lissajous(s, c, 0.01, 0.01, 1, 1, 0.3), r"at least twice its ramp"),
        (lambda s, c: Waypoints(s, c, [[0, 0], [0.01, 0]]), r"exactly one of times .* neither"),
        (lambda s, c: Waypoints(s, c, [[0, 0], [0.01, 0]], [0, 1], 0.1), r"got both"),
        (lambda s, c: Waypoints(s, c, [[0, 0], [0.01, 0]], [1, 1]), r"increase strictly"),
        (lambda s, c: Waypoints(s, c, [[0, 0], [0, 0]], speeds=0.1), r"0 and 1 are the same"),
        (lambda s, c: Waypoints(s, c, [[0, 0, 0]]), r"n ≥ 2; got shape \(1, 3\)"),
        (
            lambda s, c: Raster(s, c, 0.5, 0.1, 0.01, 0.5),
            r"from the centre.s \(the map along the centre.s normal allows 60°\)",
        ),
        (lambda s, c: SurfaceChart(s, c, u_axis=_TILTED), r"u_axis = .* is along the surface"),
    ],
)
def test_patterns_refuse_what_they_cannot_draw_with_a_typed_error(build, match):
    surface, center = SURFACES["sphere"]
    with pytest.raises(InvalidParameterError, match=match):
        pattern = build(surface, center)
        pattern.sample(np.linspace(0.0, pattern.duration, 200))  # a map refused on the way


@pytest.fixture(scope="module")
def ur5_table():
    from hybridctl.scenarios import SCENARIO_FILES, build_scenario, load_spec

    spec = load_spec(SCENARIO_FILES["ur5-plane"])
    return build_scenario(spec, t_end=1.0), np.array(spec["reference"]["posture"])


def test_a_pattern_is_a_task_space_path_with_its_duration_and_description(ur5_table):
    scenario, posture = ur5_table
    constraint = scenario.constraint
    path = Waypoints(constraint.surfaces[0], [0.35, 0.11, 0.389], [[0, 0], [0.02, 0.01]], [0, 0.4])
    reference = TaskSpaceReference(constraint, path, -10.0, posture=posture)  # t_end: 0.4 s
    assert path.duration + 0.25 - 2e-3 <= reference.horizon < path.duration + 0.25  # sample_dt
    times = np.linspace(0.0, 0.4, 21)
    np.testing.assert_allclose(reference.point(times), [path(t) for t in times], atol=1e-9)
    reached = np.array([constraint.point(reference.at(t).q) for t in times])
    np.testing.assert_allclose(reached, [path(t) for t in times], atol=1e-6)
    description = reference.describe()
    assert description["path"]["kind"] == "waypoints" and "force" not in description
    with pytest.raises(InvalidParameterError, match="needs t_end"):
        TaskSpaceReference(constraint, lambda t: path(t), -10.0, posture=posture)


def test_the_ur5_tracks_a_raster_on_its_table_within_a_millimetre(ur5_table):
    """Two 3 cm lines 1 cm apart at 10 cm/s with a turn between, in 1 s, by the default law."""
    scenario, posture = ur5_table
    constraint = scenario.constraint
    raster = Raster(constraint.surfaces[0], [0.35, 0.11, 0.389], 0.03, 0.01, 0.01, 0.1, ramp=0.2)
    assert raster.duration <= 1.0
    reference = TaskSpaceReference(constraint, raster, -10.0, t_end=1.0, posture=posture)
    control = registry.controller(registry.DEFAULT_CONTROLLER, constraint, reference)
    result = dataclasses.replace(scenario, controller=control, q0=reference.q0).run(progress=False)
    points = np.array([constraint.point(q) for q in result.q])
    error = np.linalg.norm(points - np.array([raster(t) for t in result.t]), axis=1)
    assert np.isfinite(result.q).all() and error.max() <= 1e-3
