"""Orientation constraints on the compiled step: the compiled rows (surfaces and orientations in
one record, :func:`constraints.combined.geometry_terms`) against the object API on every kind
and arm of ``test_orientation_constraints``, one compiled form for every combination, what has
no compiled form, and compiled runs against the object stepper's runs of the same cases."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import load_arm
from numba import typeof
from sine_reference import independent_sine
from test_orientation_constraints import CASES, KINDS, _build

from constraints import (
    AxisAlignment,
    CombinedConstraint,
    FixedAxis,
    ImplicitSurface,
    Plane,
    SurfaceConstraint,
    SurfaceOrientation,
)
from constraints.combined import compiled_geometry, geometry_terms
from constraints.joint_space import JointSpaceConstraint
from constraints.orientation import FixedOrientation
from hybridctl import SimulationOptions, registry, simulate
from hybridctl.plant import RigidPlant
from robots.robot import frame_state

PYTHON_ONLY = {"axis-expression"}
"""The kinds whose target is a surface evaluated in Python (no compiled form)."""


def _compiled_terms(constraint, q, v):
    geometry = compiled_geometry(constraint)
    robot = constraint.robot
    robot.compute_terms(q, v)
    _, _, _, placement, J6, acceleration, velocity = frame_state(robot.views(geometry.frame_id))
    return geometry_terms(geometry, placement, J6, acceleration, velocity, v)


@pytest.mark.parametrize("arm_name, kind", CASES, ids=[f"{a}-{k}" for a, k in CASES])
def test_the_compiled_rows_are_the_object_apis(arm_name, kind):
    """Φ, J_Φ, J̇_Φ v, the point and the normals of the compiled form equal the object API's
    (the same kernels; the surfaces' derivatives from their compiled rows)."""
    arm = load_arm(arm_name)
    rng = np.random.default_rng(sum(map(ord, f"{arm_name}/{kind}")))
    q = arm.random_configuration(rng)
    constraint = _build(arm, kind, q, rng)
    if kind in PYTHON_ONLY:
        assert compiled_geometry(constraint) is None
        return
    v = rng.normal(size=arm.nv)
    phi, J, Jdot_v, x, Jx, x_bias, normals = _compiled_terms(constraint, q, v)
    terms = constraint.terms(q, v)
    assert phi.shape == (KINDS[kind],)
    np.testing.assert_allclose(phi, terms.phi, rtol=0, atol=1e-12)
    np.testing.assert_allclose(J, terms.J, rtol=0, atol=1e-12 * max(1.0, np.abs(terms.J).max()))
    scale = max(1.0, np.abs(terms.Jdot_v).max())
    np.testing.assert_allclose(Jdot_v, terms.Jdot_v, rtol=0, atol=1e-12 * scale)
    if terms.x is None:  # orientations alone: no point, as the object API's model terms
        assert not np.any(x) and not np.any(Jx) and not np.any(x_bias) and not np.any(normals)
    else:
        np.testing.assert_allclose(x, terms.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(Jx, terms.point_jacobian, rtol=0, atol=1e-12)
        np.testing.assert_allclose(x_bias, terms.point_bias, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(normals, terms.normals, rtol=0, atol=1e-12)


def test_the_rows_keep_the_parts_order_and_a_nan_where_undefined():
    """An orientation part before the surface: its rows first, as in Φ of the object API; an
    axis turned onto its antipode gives NaN rows (the object API raises OrientationSingular)."""
    arm = load_arm("ur5")
    rng = np.random.default_rng(3)
    q = arm.random_configuration(rng)
    R = arm.frame_placement(q)[:3, :3]
    x = arm.frame_position(q)
    table = Plane(x, R[:, 2])
    pad = CombinedConstraint([AxisAlignment(arm, None, "z", table), SurfaceConstraint(arm, table)])
    v = rng.normal(size=arm.nv)
    phi, J, Jdot_v, *_, normals = _compiled_terms(pad, q, v)
    terms = pad.terms(q, v)
    np.testing.assert_allclose(phi, terms.phi, atol=1e-12)
    np.testing.assert_allclose(J, terms.J, atol=1e-12)
    np.testing.assert_allclose(Jdot_v, terms.Jdot_v, atol=1e-12 * max(1, np.abs(Jdot_v).max()))
    assert not np.any(normals[:2]) and np.allclose(normals[2], R[:, 2])
    opposite = AxisAlignment(arm, None, "-z", table)
    assert np.isnan(_compiled_terms(opposite, q, v)[0]).all()


def test_one_record_type_for_every_combination():
    """Surfaces alone, orientations alone, and both in any number and kind have one numba
    type, so the compiled step compiles once for all (no form per orientation kind)."""
    arm = load_arm("ur5")
    rng = np.random.default_rng(5)
    q = arm.random_configuration(rng)
    R, x = arm.frame_placement(q)[:3, :3], arm.frame_position(q)
    table = Plane(x, R[:, 2])
    constraints = [
        SurfaceConstraint(arm, table),
        FixedAxis(arm, None, "z", R[:, 2]),
        FixedOrientation(arm, None, R),
        CombinedConstraint([SurfaceConstraint(arm, table), AxisAlignment(arm, None, "z", table)]),
        CombinedConstraint(
            [
                SurfaceConstraint(arm, table, offset=[0.0, 0.0, 0.01]),
                SurfaceOrientation(arm, None, table, "x", R.T @ R),
            ]
        ),
    ]
    types = {str(typeof(compiled_geometry(c))) for c in constraints}
    assert len(types) == 1


def test_what_has_no_compiled_form():
    """A joint-space part, a surface evaluated in Python, parts on two frames or surfaces on two
    points run on the object stepper."""
    arm = load_arm("ur5")
    q = arm.random_configuration(np.random.default_rng(7))
    R, x = arm.frame_placement(q)[:3, :3], arm.frame_position(q)
    table = Plane(x, R[:, 2])
    sheet = ImplicitSurface.from_expression(f"z - {float(x[2])!r}")
    other = "ee_link"  # another frame than the end effector, tool0
    joint = JointSpaceConstraint(arm, lambda q: q[:1] - 0.3, lambda q: np.eye(arm.nv)[:1])
    for refused in (
        joint,
        CombinedConstraint([SurfaceConstraint(arm, table), AxisAlignment(arm, None, "z", sheet)]),
        CombinedConstraint([SurfaceConstraint(arm, table), FixedAxis(arm, other, "z", R[:, 2])]),
        CombinedConstraint(
            [SurfaceConstraint(arm, table), SurfaceConstraint(arm, table, offset=[0, 0, 0.1])]
        ),
    ):
        assert compiled_geometry(refused) is None


# --------------------------------------------------------------------------------- runs
def _pad_case(kind):
    """ur5-plane's arm at its posture, a constraint of ``kind`` through it, and a start on it."""
    from test_orientation_runs import POSTURE

    from hybridctl.scenarios import get_scenario

    scenario = get_scenario("ur5-plane", t_end=0.2)
    arm = scenario.constraint.robot
    (table,) = scenario.constraint.surfaces
    point = SurfaceConstraint(arm, table, "tool0")
    if kind == "pad":
        return CombinedConstraint([point, AxisAlignment(arm, "tool0", "-z", table)]), POSTURE
    q = point.project(POSTURE)
    R = arm.frame_placement(q, "tool0")[:3, :3]
    return CombinedConstraint([point, FixedOrientation(arm, "tool0", R)]), q  # m = 4


RUNS = [("pad", "computed-torque"), ("pad", "fnn-smc"), ("pad", "hybrid-rc")]
RUNS += [("frame", "computed-torque")]


@pytest.mark.parametrize("kind, law", RUNS, ids=[f"{k}-{law}" for k, law in RUNS])
def test_a_compiled_run_is_the_object_steppers_run(kind, law):
    """The same case on both steppers: the same trajectory, torque and λ to 1e-9 of each
    signal's scale (the goldens' bound; measured ≤ 2e-14, the same with NUMBA_CPU_NAME=generic)."""
    constraint, q = _pad_case(kind)
    q0 = constraint.project(q)
    force = np.concatenate([[-10.0], np.zeros(constraint.m - 1)])
    results = {}
    for stepper in ("compiled", "object"):
        controller = registry.controller(law, constraint, independent_sine(constraint, q0, force))
        results[stepper] = simulate(
            RigidPlant(constraint), controller, q0, t_end=0.2, dt=1e-3,
            options=SimulationOptions(stepper=stepper),
        )  # fmt: skip
    compiled, by_object = results["compiled"], results["object"]
    assert compiled.metadata["stepper"] == "compiled"
    assert compiled.is_finite() and compiled.max_constraint_violation() <= 1e-6
    for name in ("q", "v", "tau", "lam", "phi", "contact_force"):
        a, b = getattr(compiled, name), getattr(by_object, name)
        scale = max(float(np.abs(b).max()), 1e-3 if name == "phi" else 1e-12)
        assert np.abs(a - b).max() <= 1e-9 * scale, name


def test_the_jacobians_along_a_trajectory_are_the_parts():
    """CombinedConstraint.jacobians (compiled rows per configuration) against J_Φ of each."""
    arm = load_arm("panda")
    rng = np.random.default_rng(11)
    q = arm.random_configuration(rng)
    constraint = _build(arm, "frame-on-sphere", q, rng)
    configurations = np.array([arm.integrate(q, 0.1 * rng.normal(size=arm.nv)) for _ in range(4)])
    expected = np.array([constraint.jacobian(c) for c in configurations])
    np.testing.assert_allclose(constraint.jacobians(configurations), expected, rtol=0, atol=1e-12)
