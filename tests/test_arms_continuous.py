"""Continuous joints (nq = 2, nv = 1, q holds (cos θ, sin θ)) through robots, constraints and the
task-space reference: Kinova's arm (three continuous joints) and a continuous double pendulum."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from finite_differences import derivative_along

import robots
from constraints import Plane, Sphere, SurfaceConstraint
from hybridctl.references.task_space import TaskSpaceReference, circle_path, line_path
from hybridctl.results.result import SimulationResult

CONTINUOUS = ["kinova", "double_pendulum_continuous"]


@pytest.fixture(params=CONTINUOUS)
def arm(request):
    return robots.load(request.param)


def _random(arm, rng):
    return arm.integrate(arm.neutral(), rng.uniform(-np.pi, np.pi, arm.nv))


def test_the_arms_have_continuous_joints(arm):
    assert arm.continuous_joints and arm.nq == arm.nv + len(arm.continuous_joints)
    assert arm.continuous_mask.sum() == len(arm.continuous_joints)


def test_check_configuration_accepts_unit_pairs_and_rejects_the_others(arm, rng):
    q = _random(arm, rng)
    assert arm.check_configuration(q) is not None
    index = arm.model.joints[arm.model.getJointId(arm.continuous_joints[0])].idx_q
    nearly = q.copy()
    nearly[index : index + 2] *= 1.0 + 0.5 * robots.UNIT_TOLERANCE
    arm.check_configuration(nearly)  # within the stated tolerance
    for factor in (1.0 + 2.0 * robots.UNIT_TOLERANCE, 1.01, 0.0):
        bad = q.copy()
        bad[index : index + 2] *= factor
        with pytest.raises(robots.NotOnUnitCircle, match=arm.continuous_joints[0]) as info:
            arm.check_configuration(bad)
        assert "1e-06" in str(info.value) and "integrate" in str(info.value)
        assert isinstance(info.value, robots.InvalidStateError)
    with pytest.raises(robots.NotOnUnitCircle):
        arm.mass_matrix(arm.neutral() + 0.5)  # what the examples used to do


def test_coordinates_round_trip_and_differences_equal_pinocchio_difference(arm, rng):
    for _ in range(20):
        q0, q1 = _random(arm, rng), _random(arm, rng)
        theta = arm.coordinates(q1)
        assert theta.shape == (arm.nv,)
        assert np.all(np.abs(theta[arm.continuous_mask]) <= np.pi)
        np.testing.assert_allclose(arm.configuration_from_coordinates(theta), q1, atol=1e-15)
        np.testing.assert_allclose(
            arm.coordinate_differences(q0, q1), arm.difference(q0, q1), atol=1e-12
        )
        np.testing.assert_allclose(
            arm.integrate(q0, arm.coordinate_differences(q0, q1)), q1, atol=1e-12
        )
    batch = np.array([_random(arm, rng) for _ in range(5)])
    np.testing.assert_allclose(
        arm.coordinate_differences(batch[:-1], batch[1:]),
        [arm.difference(a, b) for a, b in itertools.pairwise(batch)],
        atol=1e-12,
    )


def test_unwrapped_coordinates_follow_a_joint_through_several_turns(arm):
    rate = np.zeros(arm.nv)
    rate[np.flatnonzero(arm.continuous_mask)[0]] = 1.0
    angles = np.linspace(0.0, 3.5 * 2.0 * np.pi, 400)
    motion = np.array([arm.integrate(arm.neutral(), a * rate) for a in angles])
    theta = arm.unwrapped_coordinates(motion)
    np.testing.assert_allclose(theta @ rate, angles, atol=1e-9)
    assert np.abs(arm.coordinates(motion) @ rate).max() <= np.pi  # wrapped without unwrapping


def test_a_continuous_joint_has_no_configuration_index(arm):
    continuous = int(np.flatnonzero(arm.continuous_mask)[0])
    with pytest.raises(robots.ContinuousJointIndex, match="coordinates") as info:
        arm.configuration_indices([continuous])
    assert arm.continuous_joints[0] in str(info.value)
    scalar = np.flatnonzero(~arm.continuous_mask)
    if scalar.size:  # Kinova's revolute joints keep their index
        q = _random(arm, np.random.default_rng(1))
        np.testing.assert_array_equal(
            q[arm.configuration_indices(scalar)], arm.coordinates(q)[scalar]
        )


def test_with_coordinates_sets_angles_and_keeps_the_rest(arm, rng):
    q = _random(arm, rng)
    indices = np.arange(arm.nv)[::2]
    values = rng.uniform(-4.0, 4.0, len(indices))
    moved = arm.with_coordinates(q, indices, values)
    arm.check_configuration(moved)
    theta = arm.coordinates(moved)
    wrapped = np.angle(np.exp(1j * values))
    np.testing.assert_allclose(
        theta[indices], np.where(arm.continuous_mask[indices], wrapped, values), atol=1e-12
    )
    others = np.setdiff1d(np.arange(arm.nv), indices)
    np.testing.assert_array_equal(theta[others], arm.coordinates(q)[others])


def _plane_constraint(arm, q):
    up = -arm.gravity / np.linalg.norm(arm.gravity)
    return SurfaceConstraint(arm, Plane(arm.frame_position(q), up))


def test_independent_coordinates_are_angles_taken_near_the_reference(arm, rng):
    q = _random(arm, rng)
    constraint = _plane_constraint(arm, q)
    constraint.nullspace(q)  # chooses the independent joints
    independent = constraint.independent_indices
    q_a = constraint.independent_coordinates(q)
    np.testing.assert_allclose(q_a, arm.coordinates(q)[independent])
    continuous = arm.continuous_mask[independent]
    assert continuous.any()
    with pytest.raises(robots.ContinuousJointIndex):
        constraint.independent_q_indices  # noqa: B018 - the property raises
    near = q_a + np.where(continuous, 2.0 * np.pi * 3 + 0.1, 0.0)  # three turns on, 0.1 rad off
    taken = constraint.independent_coordinates(q, near)
    np.testing.assert_allclose(taken - near, np.where(continuous, -0.1, 0.0), atol=1e-12)


def test_constraint_derivatives_by_finite_differences_on_continuous_joints(arm, rng):
    q0 = arm.integrate(arm.neutral(), np.full(arm.nv, 0.7))
    constraint = _plane_constraint(arm, q0)
    for _ in range(3):
        q = arm.integrate(q0, 0.05 * rng.normal(size=arm.nv))
        v = rng.normal(size=arm.nv)
        J = constraint.jacobian(q)
        for i, e in enumerate(np.eye(arm.nv)):
            fd = derivative_along(constraint.phi, arm, q, e)
            np.testing.assert_allclose(J[:, i], fd, atol=1e-7)
        projected = constraint.project(q)
        assert np.abs(constraint.phi(projected)).max() <= 1e-10
        arm.check_configuration(projected)
        L = constraint.nullspace(projected)
        assert np.abs(constraint.jacobian(projected) @ L).max() <= 1e-10
        np.testing.assert_allclose(
            constraint.jacobian_dot_times_v(q, v),
            derivative_along(lambda qq: constraint.jacobian(qq) @ v, arm, q, v),
            atol=2e-6,
        )


def _kinova_reference(t_end=1.0):
    arm = robots.load("kinova")
    posture = arm.integrate(arm.neutral(), np.array([0.3, 2.6, 2.2, 0.4, 2.0, 0.2]))
    x0 = arm.frame_position(posture)
    constraint = SurfaceConstraint(arm, Plane(x0, [0.0, 0.0, 1.0]))
    path = line_path(x0, x0 + np.array([0.05, -0.03, 0.0]), 2.0)
    return arm, TaskSpaceReference(constraint, path, 5.0, t_end=t_end, posture=posture)


def test_task_space_reference_gives_q_a_v_a_a_a_per_independent_velocity_coordinate():
    arm, reference = _kinova_reference(t_end=0.6)
    constraint = reference.constraint
    k = constraint.n_independent
    for t in (0.0, 0.1234, 0.3, 0.6):
        sample = reference.at(t)
        assert sample.q_a.shape == sample.v_a.shape == sample.a_a.shape == (k,)
        assert sample.q.shape == (arm.nq,) and sample.v.shape == (arm.nv,)
        arm.check_configuration(sample.q)  # interpolated angles give unit (cos, sin) pairs
        np.testing.assert_allclose(
            constraint.independent_coordinates(sample.q, sample.q_a), sample.q_a, atol=1e-12
        )
        np.testing.assert_allclose(sample.v[constraint.independent_indices], sample.v_a)
        if 0.0 < t < 0.6:  # central differences of the spline between its ends
            h = 1e-6
            before, after = reference.at(t - h), reference.at(t + h)
            scale = 1.0 + np.abs(sample.a_a).max()
            np.testing.assert_allclose((after.q_a - before.q_a) / (2 * h), sample.v_a, atol=1e-6)
            np.testing.assert_allclose(
                (after.v_a - before.v_a) / (2 * h), sample.a_a, atol=1e-4 * scale
            )
    for index in (0, 37, 150):  # the spline passes through the IK samples
        sample = reference.at(float(reference.times[index]))
        np.testing.assert_allclose(
            arm.coordinate_differences(reference.configurations[index], sample.q), 0, atol=1e-12
        )


def test_task_space_reference_turns_a_continuous_joint_a_full_turn_without_a_jump():
    """The pendulum's tip goes once round its shoulder on a sphere about it: the shoulder, a
    continuous joint, turns by 2π and its reference angle runs on past π without a jump."""
    arm = robots.load("double_pendulum_continuous")
    posture = arm.integrate(arm.neutral(), np.array([0.4, 0.9]))
    shoulder = arm.frame_position(posture, "joint1")
    tip = arm.frame_position(posture)
    radius = float(np.linalg.norm(tip - shoulder))
    constraint = SurfaceConstraint(arm, Sphere(shoulder, radius))
    axis = np.array([1.0, 0.0, 0.0])  # the joints' axis; the tip is off the shoulder's plane
    centre = shoulder + ((tip - shoulder) @ axis) * axis
    e1, e2 = np.array([0.0, 0.0, 1.0]), np.array([0.0, -1.0, 0.0])  # circle_path's basis
    start = np.arctan2((tip - centre) @ e2, (tip - centre) @ e1)
    path = circle_path(centre, np.linalg.norm(tip - centre), axis, 1.0, ramp=0.0, phase=start)
    reference = TaskSpaceReference(constraint, path, 5.0, t_end=1.0, posture=posture)
    assert constraint.independent_joints == ("joint1",)
    samples = np.array([reference.at(t).q_a[0] for t in np.linspace(0.0, 1.0, 501)])
    assert abs(abs(samples[-1] - samples[0]) - 2.0 * np.pi) < 1e-3  # one turn …
    assert np.abs(np.diff(samples)).max() < 0.02  # … with no 2π jump on the way
    assert np.abs(samples).max() > np.pi  # the angle left (−π, π]: it is unwrapped
    for t in np.linspace(0.0, 1.0, 7):
        sample = reference.at(t)
        arm.check_configuration(sample.q)
        np.testing.assert_allclose(arm.frame_position(sample.q), reference.point(t), atol=1e-4)


def test_joint_tracking_error_is_per_velocity_coordinate_on_the_manifold():
    arm = robots.load("kinova")
    rng = np.random.default_rng(5)
    n = 6
    q_d = np.array([_random(arm, rng) for _ in range(n)])
    errors = rng.uniform(-0.01, 0.01, (n, arm.nv))
    turns = np.where(arm.continuous_mask, 2.0 * np.pi, 0.0)  # a continuous joint a turn away
    q = np.array([arm.integrate(qd, e + turns) for qd, e in zip(q_d, errors, strict=True)])
    q_d[0] = np.nan  # a step without a reference
    result = SimulationResult(
        t=np.arange(n) * 0.1, q=q, v=np.zeros((n, arm.nv)), tau=np.zeros((n, arm.nv)),
        lam=np.zeros((n, 1)), lam_d=np.zeros((n, 1)), q_d=q_d, v_d=np.ones((n, arm.nv)),
        friction=np.zeros((n, arm.nv)), disturbance=np.zeros((n, arm.nv)),
        phi=np.zeros((n, 1)), sigma_min=np.ones(n), rank_deficient=np.zeros(n, bool),
        contact_force=np.zeros((n, 3)), in_contact=np.ones(n, bool), impulse=np.zeros((n, 1)),
        metadata={"robot": arm.describe(), "dt": 0.1},
    )  # fmt: skip
    tracking = result.joint_tracking_error(t_from=0.05)
    assert tracking.shape == (arm.nv,)
    np.testing.assert_allclose(tracking, np.abs(errors[1:]).max(axis=0), atol=1e-9)
    assert np.isnan(result.joint_tracking_error()).all()  # the step without a reference
    assert result.joint_velocity_error().shape == (arm.nv,)


def test_the_coordinate_layout_reads_q_a_out_of_q_as_compiled_code_would(arm, rng):
    q = _random(arm, rng)
    constraint = _plane_constraint(arm, q)
    constraint.nullspace(q)
    index, continuous = constraint.independent_layout
    assert index.dtype == np.int64 and continuous.dtype == bool
    desired = constraint.independent_coordinates(q) + rng.uniform(-0.3, 0.3, len(index)) + 4 * np.pi
    error = np.empty(len(index))
    for i, (j, flag) in enumerate(zip(index, continuous, strict=True)):  # the kernel's loop
        if flag:
            c, s, d = q[j], q[j + 1], desired[i]
            error[i] = np.arctan2(s * np.cos(d) - c * np.sin(d), c * np.cos(d) + s * np.sin(d))
        else:
            error[i] = q[j] - desired[i]
    expected = constraint.independent_coordinates(q, desired) - desired
    np.testing.assert_allclose(error, expected, atol=1e-12)
    assert np.abs(error[continuous]).max() <= np.pi  # two turns away, wrapped
    five = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint"]
    ur5 = SurfaceConstraint(
        robots.load("ur5"),
        Plane([0, 0, 0.4], [0, 0, 1]),
        independent_joints=[*five, "wrist_2_joint"],
    )
    np.testing.assert_array_equal(ur5.independent_layout[0], ur5.independent_q_indices)
    assert not ur5.independent_layout[1].any()


def test_the_sampled_reference_table_equals_at_on_a_continuous_arm():
    arm, reference = _kinova_reference(t_end=0.3)
    times = np.linspace(0.0, 0.3, 31)
    table = reference.sample(times, arm.nq, arm.nv)
    assert table.q.shape == (31, arm.nq) and table.v.shape == (31, arm.nv)
    for row, t in enumerate(times):
        sample = reference.at(float(t))
        np.testing.assert_allclose(table.q[row], sample.q, atol=1e-14)
        np.testing.assert_allclose(table.q_a[row], sample.q_a, atol=1e-14)
        np.testing.assert_allclose(table.a_a[row], sample.a_a, atol=1e-12)
