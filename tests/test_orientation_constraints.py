"""Orientation constraints, alone and with surfaces: every derivative by finite differences, the
tangent basis and its continuity, projection, rank loss, the branch each measure holds, and a
short simulation that keeps a pad on a sphere."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from conftest import load_arm
from finite_differences import derivative_along
from sine_reference import independent_sine

from constraints import (
    AxisAlignment,
    BranchAmbiguous,
    CombinedConstraint,
    Cylinder,
    FixedAxis,
    FixedOrientation,
    ImplicitSurface,
    InvalidConstraint,
    OrientationSingular,
    Plane,
    RedundantConstraints,
    Sphere,
    SurfaceConstraint,
    SurfaceOrientation,
    TooManyConstraints,
    constraint_from_description,
)

AXIS_NAMES = ("x", "y", "z", "-x", "-y", "-z")


def _rot(axis, angle):
    """Rodrigues: the rotation by ``angle`` [rad] about the unit ``axis``."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _small_turn(rng, angle=0.15):
    return _rot(rng.normal(size=3), angle)


def _best_axis(R, n):
    """The frame axis name whose world direction is closest to n."""
    return max(AXIS_NAMES, key=lambda name: _axis_vector(name) @ R.T @ n)


def _axis_vector(name):
    return (-1.0 if name.startswith("-") else 1.0) * np.eye(3)["xyz".index(name[-1])]


def _build(arm, kind, q0, rng):
    """A constraint of ``kind`` whose target is near the frame's state at q0."""
    R0 = arm.frame_placement(q0)[:3, :3]
    offset = np.array([0.01, -0.02, 0.04])
    x0 = arm.frame_position(q0)
    n = _small_turn(rng) @ R0[:, 2]
    sphere = Sphere(x0 - 0.3 * n, 0.3)
    if kind == "fixed-axis":
        return FixedAxis(arm, None, "z", n)
    if kind == "axis-plane":
        return AxisAlignment(arm, None, "z", Plane(x0, n))
    if kind == "axis-sphere-offset":
        xo = arm.frame_position(q0, None, offset)
        return AxisAlignment(arm, None, "z", Sphere(xo - 0.25 * n, 0.25), offset=offset)
    if kind == "axis-cylinder-tilted":
        axis = np.cross(n, rng.normal(size=3))
        return AxisAlignment(arm, None, "z", Cylinder(x0 - 0.2 * n, axis, 0.2), tilt=0.3)
    if kind == "axis-expression":  # a curved sheet with a varying Hessian (∇³φ ≠ 0)
        c = [float(value) for value in x0]
        surface = ImplicitSurface.from_expression(
            f"z - {c[2]!r} - 0.8*(x - {c[0]!r})**2 + 0.5*(y - {c[1]!r})**2"
            f" + 0.1*sin(4*(x - {c[0]!r}))"
        )
        return AxisAlignment(arm, None, _best_axis(R0, surface.gradient(x0)), surface)
    if kind == "fixed-orientation":
        return FixedOrientation(arm, None, R0 @ _small_turn(rng))
    if kind == "surface-orientation":
        reference = rng.normal(size=3)
        frame = SurfaceOrientation(arm, None, sphere, reference).target_frame(q0)
        return SurfaceOrientation(arm, None, sphere, reference, frame.T @ R0 @ _small_turn(rng))
    if kind in ("pad-plane", "pad-sphere"):
        surface = Plane(x0, n) if kind == "pad-plane" else sphere
        return CombinedConstraint(
            [SurfaceConstraint(arm, surface), AxisAlignment(arm, None, "z", surface)]
        )
    if kind == "frame-on-sphere":
        frame = SurfaceOrientation(arm, None, sphere, "x").target_frame(q0)
        return CombinedConstraint(
            [
                SurfaceConstraint(arm, sphere),
                SurfaceOrientation(arm, None, sphere, "x", frame.T @ R0),
            ]
        )
    raise ValueError(kind)


KINDS = {
    "fixed-axis": 2,
    "axis-plane": 2,
    "axis-sphere-offset": 2,
    "axis-cylinder-tilted": 2,
    "axis-expression": 2,
    "fixed-orientation": 3,
    "surface-orientation": 3,
    "pad-plane": 3,
    "pad-sphere": 3,
    "frame-on-sphere": 4,
}
CASES = [(arm, kind) for arm in ("ur5", "panda") for kind in KINDS]
CASES += [("kinova", "fixed-orientation"), ("kinova", "pad-sphere")]  # continuous joints


@pytest.fixture(params=CASES, ids=[f"{a}-{k}" for a, k in CASES])
def case(request):
    arm_name, kind = request.param
    arm = load_arm(arm_name)
    rng = np.random.default_rng(sum(map(ord, f"{arm_name}/{kind}")))
    q0 = arm.random_configuration(rng)
    constraint = _build(arm, kind, q0, rng)
    assert constraint.m == KINDS[kind]
    return constraint, q0, rng


# ------------------------------------------------------------------------------ derivatives
def test_jacobian_and_jdot_v_by_finite_differences(case):
    constraint, q0, rng = case
    robot = constraint.robot
    for _ in range(3):
        q = robot.integrate(q0, 0.05 * rng.normal(size=robot.nv))
        v = rng.normal(size=robot.nv)
        J = constraint.jacobian(q)
        for _ in range(3):
            direction = rng.normal(size=robot.nv)
            np.testing.assert_allclose(
                J @ direction, derivative_along(constraint.phi, robot, q, direction), atol=1e-7
            )
        Jdot_v = constraint.jacobian_dot_times_v(q, v)
        np.testing.assert_allclose(
            Jdot_v, derivative_along(lambda qq: constraint.jacobian(qq) @ v, robot, q, v), atol=1e-6
        )
        J_dot = constraint.jacobian_time_derivative(q, v)
        np.testing.assert_allclose(
            J_dot, derivative_along(constraint.jacobian, robot, q, v), atol=1e-6
        )
        np.testing.assert_allclose(J_dot @ v, Jdot_v, atol=1e-10)
        terms = constraint.terms(q, v)
        np.testing.assert_allclose(terms.phi, constraint.phi(q), atol=1e-14)
        np.testing.assert_allclose(terms.J, J, atol=1e-14)
        np.testing.assert_allclose(terms.Jdot_v, Jdot_v, atol=1e-12)
        np.testing.assert_allclose(terms.M, robot.mass_matrix(q), atol=1e-12)


# ------------------------------------------------------------------ tangent basis, projection
def test_projection_nullspace_and_reduced_model(case):
    constraint, q0, rng = case
    robot, k = constraint.robot, constraint.n_independent
    q = constraint.project(robot.integrate(q0, 0.02 * rng.normal(size=robot.nv)))
    assert np.abs(constraint.phi(q)).max() <= 1e-10
    info = constraint.nullspace_info(q)
    L = info.L
    assert L.shape == (robot.nv, k) and not info.rank_deficient
    assert np.abs(constraint.jacobian(q) @ L).max() <= 1e-10
    assert np.linalg.matrix_rank(L) == k
    assert np.linalg.matrix_rank(constraint.jacobian(q), tol=1e-8) == constraint.m
    np.testing.assert_allclose(L[constraint.independent_indices], np.eye(k), atol=1e-14)
    v = L @ rng.normal(size=k)
    np.testing.assert_allclose(
        constraint.nullspace_time_derivative(q, v),
        derivative_along(constraint.nullspace, robot, q, v),
        atol=1e-6,
    )
    reduced = constraint.reduced_model(q, v)
    M_L_dot = derivative_along(lambda qq: constraint.reduced_model(qq, v).M_L, robot, q, v)
    S = M_L_dot - 2 * reduced.C_L
    np.testing.assert_allclose(S + S.T, 0.0, atol=1e-6 * max(1.0, np.abs(M_L_dot).max()))
    held = constraint.project(
        robot.integrate(q, 0.01 * rng.normal(size=robot.nv)), hold_independent=True
    )
    assert np.abs(constraint.phi(held)).max() <= 1e-10
    drifted = robot.integrate(q, 1e-5 * rng.normal(size=robot.nv))
    q_c, v_c, impulse = constraint.correct_state(
        drifted, rng.normal(size=robot.nv), tolerance=1e-11
    )
    assert np.abs(constraint.phi(q_c)).max() <= 1e-10 and impulse is not None
    assert np.abs(constraint.jacobian(q_c) @ v_c).max() <= 1e-9


def test_tangent_basis_is_continuous_along_a_path_on_the_constraint(case):
    constraint, q0, rng = case
    robot, k = constraint.robot, constraint.n_independent
    q = constraint.project(q0)
    direction = rng.normal(size=k)
    direction /= np.linalg.norm(direction)
    h = 2e-3
    bases, jumps = [constraint.nullspace(q)], []
    for _ in range(40):
        q = constraint.project(robot.integrate(q, h * bases[-1] @ direction), hold_independent=True)
        info = constraint.nullspace_info(q)
        assert info.source == "partition" and np.abs(constraint.phi(q)).max() <= 1e-10
        jumps.append(np.abs(info.L - bases[-1]).max())
        bases.append(info.L)
    scale = max(1.0, max(np.abs(L).max() for L in bases))
    assert max(jumps) <= 0.05 * scale  # a sign flip or a change of branch would jump by ~‖L‖
    assert max(jumps) <= 5.0 * np.median(jumps) + 1e-9
    for part in getattr(constraint, "parts", (constraint,)):
        if hasattr(part, "alignment"):
            assert part.alignment(q) == pytest.approx(1.0, abs=1e-12)  # still on e = +n


# -------------------------------------------------------------------- formulas and branches
@pytest.mark.parametrize("theta", [0.1, 1.0, 2.0, 3.0])
def test_the_measures_are_two_tangents_of_half_the_angle(theta):
    arm = load_arm("ur5")
    q = np.array([0.3, -1.2, 1.5, -1.9, -1.57, 0.4])
    R = arm.frame_placement(q)[:3, :3]
    u = np.array([0.6, -0.8, 0.0])  # in tool axes, perpendicular to z
    orientation = FixedOrientation(arm, None, R @ _rot(u, theta).T)  # E = Rot(u, θ)
    np.testing.assert_allclose(
        orientation.phi(q), 2 * np.tan(theta / 2) * u, rtol=1e-12, atol=1e-12
    )
    axis = FixedAxis(arm, None, "z", R @ _rot(u, -theta) @ [0, 0, 1])
    assert np.linalg.norm(axis.phi(q)) == pytest.approx(2 * np.tan(theta / 2), rel=1e-12)
    assert axis.alignment(q) == pytest.approx(np.cos(theta), abs=1e-12)
    projected = axis.project(q)  # from as far as 172°: onto +d, never the antipode
    assert np.abs(axis.phi(projected)).max() <= 1e-10
    assert axis.alignment(projected) == pytest.approx(1.0, abs=1e-12)


def test_the_antipode_and_a_half_turn_are_typed_errors():
    arm = load_arm("ur5")
    q = np.array([0.3, -1.2, 1.5, -1.9, -1.57, 0.4])
    R = arm.frame_placement(q)[:3, :3]
    with pytest.raises(OrientationSingular, match="turned by π") as info:
        FixedOrientation(arm, None, R @ _rot([1, 0, 0], np.pi)).phi(q)
    assert info.value.margin < 1e-9
    with pytest.raises(OrientationSingular, match="opposite the target direction"):
        FixedAxis(arm, None, "z", -R[:, 2]).jacobian(q)
    x = arm.frame_position(q)
    with pytest.raises(OrientationSingular, match="gradient vanishes"):
        AxisAlignment(arm, None, "z", Sphere(x, 0.2)).phi(q)  # the contact point at the centre
    with pytest.raises(OrientationSingular, match="along the surface's normal"):
        SurfaceOrientation(arm, None, Plane(x, R[:, 2]), R[:, 2]).phi(q)


# ------------------------------------------------------------------------------- rank loss
Q_SINGULAR = np.array([0.3, -1.0, 1.2, np.pi - 0.2, 0.0, 0.5])
"""The UR5 with wrist joints 4 and 6 aligned (q5 = 0) and joint 5's axis vertical like joint 1's:
its angular Jacobian has rank 2, and a tool z axis held horizontal loses a direction."""


def _wall_pad(arm, **kwargs):
    R = arm.frame_placement(Q_SINGULAR)[:3, :3]
    wall = Plane(arm.frame_position(Q_SINGULAR), R[:, 2])
    parts = [SurfaceConstraint(arm, wall), AxisAlignment(arm, None, "z", wall)]
    return CombinedConstraint(parts, **kwargs)


def test_rank_loss_holds_the_last_regular_basis_and_asks_for_a_branch_without_history(caplog):
    arm = load_arm("ur5")
    pad = _wall_pad(arm)
    assert np.abs(pad.phi(Q_SINGULAR)).max() <= 1e-12
    assert np.linalg.svd(pad.jacobian(Q_SINGULAR))[1][-1] < 1e-10
    with pytest.raises(BranchAmbiguous, match="branch_hint"):
        pad.nullspace(Q_SINGULAR)
    direction = np.array([-1.0, 0.0, 0.0, 0.0, 1.0, 0.0]) / np.sqrt(2)
    path = np.linspace(-1e-3, 1e-3, 201)  # through s = 0 exactly
    assert np.any(path == 0.0)
    pad = _wall_pad(arm)
    sources, previous = set(), None
    with caplog.at_level(logging.WARNING, logger="constraints.nullspace"):
        for s in path:
            info = pad.nullspace_info(Q_SINGULAR + s * direction)
            sources.add(info.source)
            assert np.isfinite(info.L).all()
            if previous is not None:
                assert np.abs(info.L - previous).max() <= 1e-2
            previous = info.L
    assert sources == {"partition", "held"}
    assert "rank loss" in caplog.text
    regular = _wall_pad(arm)
    hint = regular.nullspace(Q_SINGULAR + 1e-3 * direction)
    hinted = _wall_pad(arm, branch_hint=hint, independent_joints=regular.independent_joints)
    info = hinted.nullspace_info(Q_SINGULAR)
    assert info.rank_deficient and info.source == "hint"


# ------------------------------------------------------------------------ building, errors
PLANE = Plane([0, 0, 0], [0, 0, 1])


def test_descriptions_rebuild_the_same_constraint(rng):
    arm = load_arm("ur5")
    q = np.array([0.3, -1.2, 1.5, -1.9, -1.57, 0.4])
    for kind in KINDS:
        constraint = _build(arm, kind, q, rng)
        rebuilt = constraint_from_description(arm, constraint.describe())
        assert type(rebuilt) is type(constraint)
        np.testing.assert_allclose(rebuilt.phi(q), constraint.phi(q), atol=1e-12)


@pytest.mark.parametrize(
    "make, error, message",
    [
        (lambda arm: FixedAxis(arm, None, "w", [0, 0, 1]), InvalidConstraint, "axis must be"),
        (lambda arm: FixedAxis(arm, None, "z", [0, 0, 0]), InvalidConstraint, "non-zero"),
        (lambda arm: FixedOrientation(arm, None, 2 * np.eye(3)), InvalidConstraint, "rotation"),
        (lambda arm: FixedOrientation(arm, None, -np.eye(3)), InvalidConstraint, "det R = -1"),
        (
            lambda arm: AxisAlignment(arm, None, "z", PLANE, 2.0),
            InvalidConstraint,
            "tilt",
        ),
        (
            lambda arm: AxisAlignment(arm, None, "z", PLANE, 0.2, tilt_axis="z"),
            InvalidConstraint,
            "perpendicular",
        ),
        (lambda arm: AxisAlignment(arm, None, "z", "table"), InvalidConstraint, "Surface"),
        (
            lambda arm: CombinedConstraint(
                [FixedOrientation(arm, None, np.eye(3)), FixedAxis(arm, None, "z", "z")]
            ),
            RedundantConstraints,
            "at most 3",
        ),
        (
            lambda arm: CombinedConstraint(
                [FixedAxis(arm, None, "z", "z"), FixedAxis(arm, None, "z", "z")]
            ),
            RedundantConstraints,
            "the same fixed-axis",
        ),
        (
            lambda arm: CombinedConstraint(
                [
                    SurfaceConstraint(arm, Plane([0, 0, 0.3], [0, 0, 1])),
                    SurfaceConstraint(arm, Plane([1, 0, 0.3], [0, 0, -1])),
                ]
            ),
            RedundantConstraints,
            "same plane",
        ),
        (
            lambda arm: CombinedConstraint(
                [FixedAxis(arm, None, "z", "z"), FixedAxis(load_arm("panda"), None, "z", "z")]
            ),
            InvalidConstraint,
            "same Robot object",
        ),
        (lambda arm: CombinedConstraint([]), InvalidConstraint, "non-empty"),
        (lambda arm: FixedAxis(load_arm("paper_2link"), None, "z", "z"), TooManyConstraints, "nv"),
    ],
    ids=["axis-name", "zero-direction", "not-orthonormal", "reflection", "tilt", "tilt-axis",
         "not-a-surface", "five-fixed-rows", "twice", "same-plane", "two-robots", "empty",
         "two-link"],
)  # fmt: skip
def test_invalid_orientation_constraints_raise(make, error, message):
    with pytest.raises(error, match=message):
        make(load_arm("ur5"))


# ------------------------------------------------------------------------------ simulation
def test_a_pad_on_a_sphere_stays_on_it_in_a_simulation():
    from hybridctl import InvalidParameterError, SimulationOptions, simulate
    from hybridctl.controllers import ComputedTorqueController
    from hybridctl.plant import RigidPlant

    arm = load_arm("ur5")
    q0 = np.array([0.3, -1.2, 1.5, -1.9, -1.57, 0.4])
    R0 = arm.frame_placement(q0)[:3, :3]
    ball = Sphere(arm.frame_position(q0) + 0.3 * R0[:, 2], 0.3)  # the tool's z points into it
    pad = CombinedConstraint([SurfaceConstraint(arm, ball), AxisAlignment(arm, None, "-z", ball)])
    q = pad.project(q0)
    # the independent joints chosen at this regular configuration; [N], [N·m], [N·m]
    reference = independent_sine(pad, q, np.array([-5.0, 0.0, 0.0]))
    controller = ComputedTorqueController(pad, reference)
    result = simulate(RigidPlant(pad), controller, q, t_end=0.2, dt=1e-3)
    assert result.metadata["stepper"] == "compiled"
    assert result.is_finite() and result.max_constraint_violation() <= 1e-6
    np.testing.assert_allclose(result.lam[-1], [-5.0, 0.0, 0.0], atol=1e-6)
    assert result.dynamics_residual(pad).passes(1e-6)
    c, r = [float(value) for value in ball.center], float(ball.radius)
    python_ball = ImplicitSurface.from_expression(
        f"((x - {c[0]!r})**2 + (y - {c[1]!r})**2 + (z - {c[2]!r})**2 - {r * r!r}) / {2 * r!r}"
    )
    python_pad = CombinedConstraint(
        [SurfaceConstraint(arm, ball), AxisAlignment(arm, None, "-z", python_ball)]
    )
    python_pad.nullspace(q)
    with pytest.raises(InvalidParameterError, match="no compiled form"):
        simulate(
            RigidPlant(python_pad), ComputedTorqueController(python_pad, reference), q,
            t_end=0.01, dt=1e-3, options=SimulationOptions(stepper="compiled"),
        )  # fmt: skip
