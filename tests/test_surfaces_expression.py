"""Surfaces from text: safe parsing, exact derivatives against finite differences, round trip."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import load_arm

from constraints import (
    ImplicitSurface,
    InvalidExpression,
    InvalidSurface,
    SurfaceConstraint,
    surface_from_description,
)

# (text, the same φ in numpy): elementary functions, powers written both ways, constants
EXPRESSIONS = [
    ("z - 0.3 - 0.5*x**2 - 0.2*y**2", lambda x, y, z: z - 0.3 - 0.5 * x**2 - 0.2 * y**2),
    ("x^2 + y^2 + (z - 0.4)^2 - 0.25", lambda x, y, z: x**2 + y**2 + (z - 0.4) ** 2 - 0.25),
    (
        "z - 0.1*sin(3*x)*cos(2*y) - exp(-x**2)/10",
        lambda x, y, z: z - 0.1 * np.sin(3 * x) * np.cos(2 * y) - np.exp(-(x**2)) / 10,
    ),
    ("sqrt(x**2 + y**2) - 0.3", lambda x, y, z: np.sqrt(x**2 + y**2) - 0.3),
    (
        "hypot(x, z) - atan2(y, 2) - pi/10",
        lambda x, y, z: np.hypot(x, z) - np.arctan2(y, 2) - np.pi / 10,
    ),
    ("log(2 + x) + tanh(y) - z/e", lambda x, y, z: np.log(2 + x) + np.tanh(y) - z / np.e),
    ("-(x + 2*y - z) / 3", lambda x, y, z: -(x + 2 * y - z) / 3),
]


@pytest.mark.parametrize("text, reference", EXPRESSIONS, ids=[e[0] for e in EXPRESSIONS])
def test_value_gradient_and_hessian_against_finite_differences(text, reference, rng):
    surface = ImplicitSurface.from_expression(text)
    for _ in range(10):
        x = rng.uniform(-0.8, 0.8, 3) + np.array([0.0, 0.0, 0.1])
        np.testing.assert_allclose(surface.value(x), reference(*x), rtol=1e-14, atol=1e-15)
        h = 1e-6
        fd_gradient = np.array(
            [(reference(*(x + h * e)) - reference(*(x - h * e))) / (2 * h) for e in np.eye(3)]
        )
        np.testing.assert_allclose(surface.gradient(x), fd_gradient, atol=1e-8)
        fd_hessian = np.column_stack(
            [
                (surface.gradient(x + h * e) - surface.gradient(x - h * e)) / (2 * h)
                for e in np.eye(3)
            ]
        )
        H = surface.hessian(x)
        np.testing.assert_allclose(H, fd_hessian, atol=1e-7)
        np.testing.assert_allclose(H, H.T, atol=0)
        xdot = rng.normal(size=3)
        np.testing.assert_allclose(surface.curvature(x, xdot), xdot @ H @ xdot, rtol=1e-12)


def test_flat_expressions_are_flagged_flat():
    assert ImplicitSurface.from_expression("z - 0.3 + 0.1*x - y/7").flat
    assert not ImplicitSurface.from_expression("z - x**2").flat


def test_describe_round_trips_through_surface_from_description(rng):
    surface = ImplicitSurface.from_expression(
        "z - 0.3 - 0.5*x**2 - 0.2*y**2", name="bowl", bounds=([-1, -1, 0], [1, 1, 1])
    )
    description = json.loads(json.dumps(surface.describe()))
    assert description == {
        "kind": "implicit",
        "name": "bowl",
        "expression": "z - 0.3 - 0.5*x**2 - 0.2*y**2",
        "bounds": [[-1.0, -1.0, 0.0], [1.0, 1.0, 1.0]],
    }
    rebuilt = surface_from_description(description)
    assert isinstance(rebuilt, ImplicitSurface) and rebuilt.name == "bowl"
    for _ in range(5):
        x = rng.normal(size=3)
        assert rebuilt.value(x) == surface.value(x)
        np.testing.assert_array_equal(rebuilt.gradient(x), surface.gradient(x))
        np.testing.assert_array_equal(rebuilt.hessian(x), surface.hessian(x))
    with pytest.raises(InvalidSurface, match="Python code"):
        surface_from_description(ImplicitSurface(lambda x: x[2]).describe())


def test_numbers_keep_their_full_double_precision():
    surface = ImplicitSurface.from_expression("z - 0.30000000000000004")
    assert surface.value(np.array([0.0, 0.0, 0.30000000000000004])) == 0.0


def test_an_expression_surface_constraint_has_consistent_derivatives(rng):
    arm = load_arm("ur5")
    q = arm.random_configuration(rng)
    x0 = arm.frame_position(q).tolist()  # Python floats: their repr is a number
    text = f"z - {x0[2]!r} - 0.5*(x - {x0[0]!r})**2 - 0.2*sin(3*(y - {x0[1]!r}))"
    constraint = SurfaceConstraint(arm, ImplicitSurface.from_expression(text))
    assert abs(constraint.phi(q)[0]) < 1e-12
    v = rng.normal(size=arm.nv)
    eps = 1e-6
    fd = (
        (
            constraint.jacobian(arm.integrate(q, eps * v))
            - constraint.jacobian(arm.integrate(q, -eps * v))
        )
        @ v
        / (2 * eps)
    )
    np.testing.assert_allclose(constraint.jacobian_dot_times_v(q, v), fd, atol=2e-6)
    assert constraint.describe()["surfaces"][0]["expression"] == text
    rebuilt = SurfaceConstraint.from_description(arm, constraint.describe())
    np.testing.assert_array_equal(rebuilt.phi(q), constraint.phi(q))


@pytest.mark.parametrize(
    "text, message",
    [
        ("__import__('os').system('touch /tmp/hybridctl-pwned')", "not an allowed function"),
        ("x.__class__", "is not allowed"),
        ("open('/etc/passwd')", "'open' is not an allowed function"),
        ("[x, y]", "is not allowed"),
        ("lambda: x", "is not allowed"),
        ("x if y else z", "is not allowed"),
        ("w + x", "unknown name 'w'"),
        ("sin(x, y)", "sin takes 1 positional argument"),
        ("atan2(x)", "atan2 takes 2 positional argument"),
        ("sin(x=1)", "sin takes 1"),
        ("x +", "not a formula"),
        ("x**2 + 'a'", "'a' is not a real number"),
        ("2j*x", "not a real number"),
        ("True*x", "not a real number"),
        ("3.5", "does not depend on x, y or z"),
        ("1/0 + x", "not a finite real function"),
        ("sqrt(-1 - z*z)", "φ is never real"),
        ("x + log(-1 - y**2)", "φ is never real"),
        ("x - 1e999", "the number 1e999 is not finite"),
        ("abs(z) - 0.3", "φ has a kink"),
        ("z - 0.1*abs(x - y)", "φ has a kink"),
        ("x" + "+x" * 6000, "longer than"),
        ("-" * 5000 + "x", "nested too deeply"),
        ("sin(" * 300 + "x" + ")" * 300, "not a formula"),
    ],
    ids=lambda value: value[:30] if isinstance(value, str) else None,
)
def test_bad_expressions_raise_a_typed_error_naming_them(text, message, tmp_path):
    with pytest.raises(InvalidExpression, match=message) as info:
        ImplicitSurface.from_expression(text)
    assert isinstance(info.value, InvalidSurface)
    assert text[:20] in str(info.value)
    assert not (tmp_path.parent / "hybridctl-pwned").exists()


def test_an_expression_undefined_where_it_is_evaluated_says_so():
    surface = ImplicitSurface.from_expression("log(z) - 0.1")
    with pytest.raises(InvalidExpression, match=r"φ is not defined at x = \[0.0, 0.0, -1.0\]"):
        surface.value(np.array([0.0, 0.0, -1.0]))
    with pytest.raises(InvalidExpression, match="as a string"):
        ImplicitSurface.from_expression(42)  # type: ignore[arg-type]
