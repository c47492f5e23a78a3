"""Constraint geometry: the paper's wall in closed form, and every arm × surface by properties."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from conftest import load_arm
from finite_differences import derivative_along

from constraints import (
    BranchAmbiguous,
    Cylinder,
    DegenerateSurface,
    ImplicitSurface,
    InvalidConstraint,
    InvalidSurface,
    JointSpaceConstraint,
    Plane,
    RedundantConstraints,
    Sphere,
    SurfaceConstraint,
    SurfaceUnreachable,
    TooManyConstraints,
)
from robots import FrameNotFound


def paper_wall(**kwargs):
    arm = load_arm("paper_2link")
    return SurfaceConstraint(
        arm, Plane([0, 0, 0], [1, 0, 0]), independent_joints=["joint1"], **kwargs
    )


# ------------------------------------------------------------------------------- paper's wall
def test_paper_wall_phi_and_jacobian_equal_the_closed_form(rng):
    wall = paper_wall()
    for _ in range(100):
        q = rng.uniform(-np.pi, np.pi, 2)
        np.testing.assert_allclose(wall.phi(q), [np.cos(q[0]) + np.cos(q.sum())], atol=1e-12)
        printed_J = [-np.sin(q[0]) - np.sin(q.sum()), -np.sin(q.sum())]
        np.testing.assert_allclose(wall.jacobian(q), [printed_J], atol=1e-12)


def test_paper_wall_nullspace_is_one_minus_two_on_the_branch(rng):
    wall = paper_wall()
    for q1 in rng.uniform(-1.4, 1.4, 50):
        q = np.array([q1, np.pi - 2 * q1])
        info = wall.nullspace_info(q)
        if not info.rank_deficient:
            np.testing.assert_allclose(info.L.ravel(), [1.0, -2.0], atol=1e-9)
        np.testing.assert_allclose(wall.nullspace_time_derivative(q, info.L[:, 0]), 0, atol=1e-8)


@pytest.mark.parametrize("direction", [+1, -1])
def test_paper_wall_basis_is_continuous_through_the_crossing(direction, caplog):
    wall = paper_wall()
    steps = direction * np.linspace(-0.01, 0.01, 201)  # passes exactly through q1 = 0
    assert np.any(steps == 0.0)
    sources = set()
    with caplog.at_level(logging.WARNING, logger="constraints.nullspace"):
        for q1 in steps:
            info = wall.nullspace_info(np.array([q1, np.pi - 2 * q1]))
            np.testing.assert_allclose(info.L.ravel(), [1.0, -2.0], atol=1e-8)
            sources.add(info.source)
            assert np.isfinite(info.L).all()
    assert sources == {"partition", "held"}
    assert "rank loss" in caplog.text


def test_paper_start_without_history_needs_a_hint():
    with pytest.raises(BranchAmbiguous, match="branch_hint"):
        paper_wall().nullspace(np.array([0.0, np.pi]))
    info = paper_wall(branch_hint=[1.0, -2.0]).nullspace_info(np.array([0.0, np.pi]))
    assert info.rank_deficient and info.source == "hint"
    np.testing.assert_allclose(info.L.ravel(), [1.0, -2.0])


def test_paper_wall_projection_with_independent_coordinate_held():
    wall = paper_wall()
    q = wall.project(np.array([0.4, 2.0]), hold_independent=True)
    assert q[0] == 0.4
    np.testing.assert_allclose(q[1], np.pi - 0.8, atol=1e-12)


def test_joint_space_constraint_matches_the_surface_constraint(rng):
    wall = paper_wall()
    joint_wall = JointSpaceConstraint(
        wall.robot, lambda q: np.cos(q[0]) + np.cos(q[0] + q[1]), independent_joints=["joint1"]
    )
    for _ in range(10):
        q, v = rng.uniform(-np.pi, np.pi, 2), rng.normal(size=2)
        np.testing.assert_allclose(joint_wall.jacobian(q), wall.jacobian(q), atol=1e-8)
        np.testing.assert_allclose(
            joint_wall.jacobian_dot_times_v(q, v), wall.jacobian_dot_times_v(q, v), atol=1e-5
        )


# --------------------------------------------------------------------- arms × surfaces matrix
def _surfaces_through(arm, x0, kind, rng):
    """A surface of the given kind passing through x0, adapted to planar arms."""
    planar = arm.name == "paper_2link"
    normal = rng.normal(size=3)
    if planar:
        normal[2] = 0.0
    normal /= np.linalg.norm(normal)
    if kind == "plane":
        return [Plane(x0, normal)]
    if kind == "sphere":
        return [Sphere(x0 - 0.4 * normal, 0.4)]
    if kind == "cylinder":
        axis = np.array([0.0, 0.0, 1.0]) if planar else np.cross(normal, rng.normal(size=3))
        return [Cylinder(x0 - 0.3 * normal, axis, 0.3)]
    if kind == "line":
        other = np.cross(normal, rng.normal(size=3))
        return [Plane(x0, normal), Plane(x0, other)]
    if kind == "implicit":
        # a wavy sheet, gradient given, Hessian by finite differences of the gradient
        a, k = 0.05, 6.0
        up, along = (1, 0) if planar else (2, 0)

        def fn(x):
            return x[up] - x0[up] - a * np.sin(k * (x[along] - x0[along]))

        def gradient(x):
            g = np.zeros(3)
            g[up] = 1.0
            g[along] = -a * k * np.cos(k * (x[along] - x0[along]))
            return g

        return [ImplicitSurface(fn, gradient, name="wavy sheet")]
    if kind == "expression":  # a saddle written as text: exact gradient and Hessian
        c = [float(value) for value in x0]
        up, u, w = ("y", "x", "z") if planar else ("z", "x", "y")
        origin = dict(zip("xyz", c, strict=True))
        text = (
            f"{up} - {origin[up]!r} - 0.8*({u} - {origin[u]!r})**2"
            f" + 0.5*({w} - {origin[w]!r})**2 + 0.1*sin(4*({u} - {origin[u]!r}))"
        )
        return [ImplicitSurface.from_expression(text)]
    raise ValueError(kind)


CASES = [
    (arm, kind)
    for arm in ("paper_2link", "ur5", "panda", "z1", "kinova")
    for kind in ("plane", "sphere", "cylinder", "line", "implicit", "expression")
    if not (arm == "paper_2link" and kind == "line")  # a line leaves the planar 2-link no motion
]


@pytest.fixture(params=CASES, ids=[f"{a}-{k}" for a, k in CASES])
def case(request):
    arm_name, kind = request.param
    arm = load_arm(arm_name)
    rng = np.random.default_rng(abs(hash(request.param)) % 2**32)
    q0 = arm.random_configuration(rng)
    if arm_name == "paper_2link":
        q0 = np.array([0.6, 1.1])  # away from the folded singularity
    constraint = SurfaceConstraint(arm, _surfaces_through(arm, arm.frame_position(q0), kind, rng))
    return constraint, q0, rng


def test_jacobian_and_jdot_v_by_finite_differences(case):
    constraint, q0, rng = case
    robot = constraint.robot
    for _ in range(3):
        q = robot.integrate(q0, 0.05 * rng.normal(size=robot.nv))
        v = rng.normal(size=robot.nv)
        J = constraint.jacobian(q)
        for i in range(robot.nv):
            e = np.zeros(robot.nv)
            e[i] = 1.0
            np.testing.assert_allclose(
                J[:, i], derivative_along(constraint.phi, robot, q, e), atol=1e-7
            )
        np.testing.assert_allclose(
            constraint.jacobian_dot_times_v(q, v),
            derivative_along(lambda qq: constraint.jacobian(qq) @ v, robot, q, v),
            atol=2e-6,
        )
        np.testing.assert_allclose(
            constraint.jacobian_time_derivative(q, v) @ v,
            constraint.jacobian_dot_times_v(q, v),
            atol=1e-9,
        )
        terms = constraint.terms(q, v)
        np.testing.assert_allclose(terms.J, J, atol=1e-12)
        np.testing.assert_allclose(terms.phi, constraint.phi(q), atol=1e-12)


def test_jacobians_along_a_trajectory_equal_the_pointwise_jacobian(case):
    constraint, q0, rng = case
    robot = constraint.robot
    trajectory = np.array([robot.integrate(q0, 0.05 * rng.normal(size=robot.nv)) for _ in range(4)])
    expected = np.array([constraint.jacobian(q) for q in trajectory])
    np.testing.assert_allclose(constraint.jacobians(trajectory), expected, atol=1e-12)


def test_projection_nullspace_and_its_derivative(case):
    constraint, q0, rng = case
    robot, k = constraint.robot, constraint.n_independent
    q = constraint.project(robot.integrate(q0, 0.02 * rng.normal(size=robot.nv)))
    assert np.abs(constraint.phi(q)).max() <= 1e-10
    info = constraint.nullspace_info(q)
    L = info.L
    assert L.shape == (robot.nv, k) and not info.rank_deficient
    assert np.abs(constraint.jacobian(q) @ L).max() <= 1e-10
    assert np.linalg.matrix_rank(L) == k
    np.testing.assert_allclose(L[constraint.independent_indices], np.eye(k), atol=1e-14)
    v = L @ rng.normal(size=k)
    L_dot = constraint.nullspace_time_derivative(q, v)
    np.testing.assert_allclose(
        L_dot, derivative_along(constraint.nullspace, robot, q, v), atol=1e-6
    )
    np.testing.assert_allclose(
        constraint.nullspace_dot_times_v(q, v),
        L_dot @ v[constraint.independent_indices],
        atol=1e-8,
    )
    held = constraint.project(
        robot.integrate(q, 0.01 * rng.normal(size=robot.nv)), hold_independent=True
    )
    assert np.abs(constraint.phi(held)).max() <= 1e-10


def test_reduced_model_property_2_skew_symmetry(case):
    constraint, q0, rng = case
    robot, k = constraint.robot, constraint.n_independent
    q = constraint.project(q0)
    v = constraint.nullspace(q) @ rng.normal(size=k)
    reduced = constraint.reduced_model(q, v)
    M_L_dot = derivative_along(lambda qq: constraint.reduced_model(qq, v).M_L, robot, q, v)
    S = M_L_dot - 2 * reduced.C_L
    scale = max(1.0, np.abs(M_L_dot).max())
    np.testing.assert_allclose(S + S.T, 0.0, atol=1e-6 * scale)
    np.testing.assert_allclose(reduced.M_L, reduced.M_L.T, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(reduced.M_L) > 0)


def test_implicit_surface_finite_differences_match_analytic_derivatives(rng):
    center = np.array([0.2, -0.1, 0.3])
    sphere = Sphere(center, 0.7)
    given_gradient = ImplicitSurface(sphere.value, sphere.gradient)
    values_only = ImplicitSurface(sphere.value)
    for _ in range(20):
        x = center + rng.normal(size=3)
        np.testing.assert_allclose(values_only.gradient(x), sphere.gradient(x), atol=1e-8)
        np.testing.assert_allclose(given_gradient.hessian(x), sphere.hessian(x), atol=1e-8)
        np.testing.assert_allclose(values_only.hessian(x), sphere.hessian(x), atol=1e-6)


# ------------------------------------------------------------------------------------ errors
@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: Plane([0, 0, 0], [0, 0, 0]), "non-zero"),
        (lambda: Cylinder([0, 0, 0], [0, 0, 0], 1.0), "non-zero"),
        (lambda: Sphere([0, 0, 0], 0.0), "positive"),
        (lambda: Sphere([0, 0, 0], -1.0), "positive"),
        (lambda: Cylinder([0, 0, 0], [0, 0, 1], np.nan), "positive"),
        (lambda: Cylinder([0, 0, 0], [0, 0, 1], -0.2), "positive"),
        (lambda: Plane([0, np.nan, 0], [1, 0, 0]), "finite"),
        (lambda: Sphere([0, 0, 0], "wide"), "positive number \\[m\\]; got 'wide'"),
        (lambda: Sphere([0, 0, 0], None), "positive number"),
        (lambda: Plane("origin", [0, 0, 1]), "3 finite numbers"),
        (lambda: Plane([0, 0, 0], [0, 0, 1, 0]), "3 finite numbers"),
        (lambda: ImplicitSurface("z - 1"), "callable"),
        (lambda: ImplicitSurface(lambda x: x[2], gradient=[0, 0, 1]), "callable gradient"),
    ],
)
def test_invalid_surfaces_raise(make, message):
    with pytest.raises(InvalidSurface, match=message):
        make()


X = np.array([0.1, -0.2, 0.4])
INFINITE = np.full((3, 3), np.inf)


@pytest.mark.parametrize(
    "surface, evaluate, message",
    [
        (ImplicitSurface(lambda x: x - 1.0), "value", "must return one number.*shape \\(3,\\)"),
        (ImplicitSurface(lambda x: "high"), "value", "must return one number"),
        (ImplicitSurface(lambda x: np.nan), "value", "must be finite"),
        (
            ImplicitSurface(lambda x: x[2], gradient=lambda x: np.array([0.0, 1.0])),
            "gradient",
            "must return 3 numbers.*shape \\(2,\\)",
        ),
        (
            ImplicitSurface(lambda x: x[2], gradient=lambda x: np.array([0.0, np.nan, 1.0])),
            "gradient",
            "gradient must be finite",
        ),
        (
            ImplicitSurface(lambda x: x[2], gradient=lambda x: np.zeros((3, 3))),
            "gradient",
            "must return 3 numbers",
        ),
        (
            ImplicitSurface(lambda x: x[2], lambda x: np.eye(3)[2], lambda x: np.zeros(3)),
            "hessian",
            "finite \\(3, 3\\) matrix.*shape \\(3,\\)",
        ),
        (
            ImplicitSurface(lambda x: x[2], lambda x: np.eye(3)[2], lambda x: INFINITE),
            "hessian",
            "finite \\(3, 3\\) matrix",
        ),
    ],
    ids=["vector-phi", "text-phi", "nan-phi", "short-gradient", "nan-gradient",
         "matrix-gradient", "vector-hessian", "inf-hessian"],
)  # fmt: skip
def test_bad_user_functions_raise_a_typed_error_naming_the_point(surface, evaluate, message):
    with pytest.raises(InvalidSurface, match=message) as info:
        getattr(surface, evaluate)(X)
    assert "[0.1, -0.2, 0.4]" in str(info.value) and "implicit" in str(info.value)


@pytest.mark.parametrize(
    "surface",
    [
        ImplicitSurface(lambda x: (x[2] - 0.3) ** 2, name="squared plane"),
        ImplicitSurface(
            lambda x: (x[2] - 0.3) ** 2, lambda x: np.array([0.0, 0.0, 2.0 * (x[2] - 0.3)])
        ),
        ImplicitSurface(lambda x: abs(x @ x - 0.25) ** 3),
        ImplicitSurface.from_expression("(z - 0.3)**2"),
    ],
    ids=["squared-fd", "squared-analytic", "cubed-sphere", "expression"],
)
def test_a_gradient_that_vanishes_on_the_surface_is_refused(surface):
    with pytest.raises(DegenerateSurface, match="vanishes on its surface") as info:
        surface.gradient(X)
    assert "lose rank at every step" in str(info.value)
    arm = load_arm("ur5")
    with pytest.raises(DegenerateSurface):  # the first evaluation by a constraint says it too
        SurfaceConstraint(arm, type(surface)(surface._fn)).jacobian(arm.neutral())


def test_regular_surfaces_pass_the_first_evaluation_check(rng):
    for surface in (
        ImplicitSurface(lambda x: 1e-3 * (x[2] - 0.3)),  # a small but regular gradient
        ImplicitSurface(lambda x: x @ x - 0.25),  # first evaluated at its centre, later elsewhere
        ImplicitSurface.from_expression("z - 0.3 - 0.5*x**2 - 0.2*y**2"),
    ):
        surface.gradient(np.zeros(3))
        surface.gradient(rng.normal(size=3))


@pytest.mark.parametrize(
    "offset",
    [[0.0, 0.1], [0.0, 0.0, 0.1, 0.0], [0.0, np.nan, 0.1], "tool", np.zeros((2, 3))],
    ids=["short", "long", "nan", "text", "matrix"],
)
def test_a_bad_offset_raises(offset):
    with pytest.raises(InvalidConstraint, match="offset must be 3 finite numbers"):
        SurfaceConstraint(load_arm("ur5"), Plane([0, 0, 0.4], [0, 0, 1]), offset=offset)


@pytest.mark.parametrize(
    "surfaces, message",
    [
        ([Plane([0, 0, 0.4], [0, 0, 1]), Plane([0, 0, 0.4], [0, 0, 1])], "same plane"),
        ([Plane([0, 0, 0.4], [0, 0, 1]), Plane([1, 2, 0.4], [0, 0, -3])], "same plane"),
        ([Plane([0, 0, 0.4], [0, 0, 1]), Plane([0, 0, 0.5], [0, 0, 1])], "no common point"),
        (
            [Plane([0.3, 0, 0], [1, 0, 0]), Plane([0.3, 0, 0], [0, 1, 0]),
             Plane([0.3, 0, 0], [1, 1, 0])],
            "meet in a common line",
        ),
        ([Sphere([0.3, 0, 0.3], 0.2), Sphere([0.3, 0, 0.3], 0.2)], "same sphere"),
        (
            [Cylinder([0, 0, 0], [0, 0, 1], 0.4), Cylinder([0, 0, 2], [0, 0, -1], 0.4)],
            "same cylinder",
        ),
    ],
    ids=["identical-planes", "coincident-planes", "parallel-planes", "three-planes-one-line",
         "identical-spheres", "coincident-cylinders"],
)  # fmt: skip
def test_redundant_surfaces_say_so_rather_than_asking_for_a_branch_hint(surfaces, message):
    with pytest.raises(RedundantConstraints, match=message) as info:
        SurfaceConstraint(load_arm("ur5"), surfaces)
    assert not isinstance(info.value, BranchAmbiguous) and "branch" not in str(info.value)
    assert isinstance(info.value, InvalidConstraint)


def test_surfaces_that_are_not_surfaces_raise():
    with pytest.raises(InvalidConstraint, match="Surface objects"):
        SurfaceConstraint(load_arm("ur5"), [Plane([0, 0, 0.4], [0, 0, 1]), "table"])
    with pytest.raises(InvalidConstraint, match="non-empty"):
        SurfaceConstraint(load_arm("ur5"), [])


def test_too_many_constraints():
    arm = load_arm("paper_2link")
    planes = [Plane([0, 0, 0], n) for n in ([1, 0, 0], [0, 1, 0], [1, 1, 0])]
    with pytest.raises(
        TooManyConstraints, match=r"3 constraint\(s\) on 'paper_2link', an arm of 2"
    ):
        SurfaceConstraint(arm, planes)
    with pytest.raises(TooManyConstraints, match=r"no motion is left .*\(nv − m = 0\)"):
        SurfaceConstraint(arm, planes[:2])  # a point held on a line, but the arm has 2 joints


def test_unknown_frame():
    with pytest.raises(FrameNotFound, match="tip"):
        SurfaceConstraint(load_arm("paper_2link"), Plane([0, 0, 0], [1, 0, 0]), frame="hand")


def test_unreachable_surface_reports_residual_and_closest_distance():
    arm = load_arm("ur5")
    far = SurfaceConstraint(arm, Sphere([5.0, 0.0, 0.0], 0.5))
    with pytest.raises(SurfaceUnreachable) as info:
        far.project(arm.neutral())
    assert info.value.residual > 1.0 and info.value.closest <= info.value.residual
    assert "closest reached" in str(info.value)
