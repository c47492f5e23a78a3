"""Force profiles (hybridctl.references.forces): the stated values at the stated times, C²
transitions, checked functions, and the same λ_d in a task-space reference as its constant force
with its force ramp."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import robots
from constraints import Plane, SurfaceConstraint
from hybridctl.exceptions import InvalidParameterError
from hybridctl.references import ForceProfile, TaskSpaceReference, Waypoints

TABLE = Plane([0.0, 0.0, 0.389], [0.0, 0.0, 1.0])
"""ur5-plane's table [m]."""

POSTURE = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
"""ur5-plane's posture [rad]."""

WAYPOINTS = Waypoints(TABLE, [0.35, 0.11, 0.389], [[0, 0], [0.01, 0], [0.02, 0.01], [0, 0.02]],
                      times=[0.0, 0.5, 1.2, 2.0])  # fmt: skip


def values(profile, times):
    return [round(float(v), 12) for v in profile.sample(times)[:, 0]]


def test_constant_ramp_and_approach_have_their_values_at_their_times():
    assert values(ForceProfile.constant(-10.0), [0.0, 3.0]) == [-10.0, -10.0]
    ramp = ForceProfile.ramp(8.0, 0.5, start=0.2, initial=2.0)  # S(1/2) = 1/2 at mid-ramp
    assert values(ramp, [0.0, 0.2, 0.45, 0.7, 5.0]) == [2.0, 2.0, 5.0, 8.0, 8.0]
    approach = ForceProfile.approach(1.0, 10.0, 1.0, preload_rise=0.2, rise=0.5)
    times = [0.0, 0.1, 0.2, 0.6, 1.0, 1.25, 1.5, 4.0]
    assert values(approach, times) == [0.0, 0.5, 1.0, 1.0, 1.0, 5.5, 10.0, 10.0]


def test_steps_and_per_waypoint_forces_are_reached_after_their_transition_and_held():
    steps = ForceProfile.steps([(0.0, 2.0), (1.0, 6.0), (1.5, -1.0)], transition=0.2)
    times = [0.0, 0.1, 0.2, 1.0, 1.1, 1.2, 1.5, 1.7, 9.0]
    assert values(steps, times) == [0.0, 1.0, 2.0, 2.0, 4.0, 6.0, 6.0, -1.0, -1.0]
    held = ForceProfile.per_waypoint(WAYPOINTS, [2.0, 5.0, 3.0], transition=0.1, initial=1.0)
    t = WAYPOINTS.times
    for i, force in enumerate([2.0, 5.0, 3.0]):  # from t_i + transition to t_{i+1}
        segment = np.linspace(t[i] + 0.1, t[i + 1], 7)
        assert values(held, segment) == [force] * 7
    assert values(held, [0.0, t[-1] + 1.0]) == [1.0, 3.0]
    assert held.describe()["forces"] == [2.0, 5.0, 3.0]


PROFILES = {
    "ramp": (ForceProfile.ramp(8.0, 0.5, start=0.2, initial=2.0), 6.0, 0.5),
    "approach": (ForceProfile.approach(1.0, 10.0, 1.0, preload_rise=0.2, rise=0.5), 9.0, 0.2),
    "steps": (ForceProfile.steps([(0.0, 2.0), (1.0, 6.0), (1.5, -1.0)]), 7.0, 0.2),
    "per-waypoint": (ForceProfile.per_waypoint(WAYPOINTS, [2.0, 5.0, 3.0]), 3.0, 0.2),
}
"""Each profile with its largest change ΔF [N] and its shortest transition T [s]."""


@pytest.mark.parametrize("name", sorted(PROFILES))
def test_transitions_are_c2(name):
    """On a grid of dt = 1e-4 s the second difference quotient (≈ λ̈) moves by at most
    1.5 · 60 ΔF / T³ · dt between neighbours (60 = max |S'''|): a jump of λ̈, as at the ends of
    a cubic smoothstep (6 ΔF / T²), is over 10² times more."""
    profile, change, shortest = PROFILES[name]
    dt = 1e-4
    lam = profile.sample(np.arange(-0.05, 3.0, dt))[:, 0]
    second = np.diff(lam, 2) / dt**2
    assert np.abs(np.diff(second)).max() <= 1.5 * 60.0 * change / shortest**3 * dt
    assert np.abs(np.diff(lam)).max() <= 1.875 * change / shortest * dt * 1.01  # max S' = 15/8


def test_a_zero_transition_is_a_step():
    step = ForceProfile.steps([(1.0, 5.0)], transition=0.0)
    assert values(step, [1.0 - 1e-9, 1.0]) == [0.0, 5.0]


def test_profiles_bind_to_the_surfaces_scale_and_describe_themselves():
    two = ForceProfile.ramp(4.0, 1.0).bind(2)
    np.testing.assert_array_equal(two(0.5), [2.0, 2.0])
    pushed = ForceProfile.steps([(0.0, [1.0, 3.0])], transition=0.0).scaled([-1.0, 1.0]).bind(2)
    np.testing.assert_array_equal(pushed(1.0), [-1.0, 3.0])
    assert not np.signbit(ForceProfile.constant(0.0).scaled(-1.0)(0.0)).any()  # 0, not −0
    with pytest.raises(InvalidParameterError, match=r"gives 3 force\(s\) .* m = 2 surface"):
        ForceProfile.constant([1.0, 2.0, 3.0]).bind(2)
    with pytest.raises(InvalidParameterError, match=r"the forces have \[2, 3\] entries"):
        ForceProfile.steps([(0.0, [1.0, 2.0]), (1.0, [1.0, 2.0, 3.0])])
    with pytest.raises(InvalidParameterError, match=r"at t = 0.1 s starts before the one at"):
        ForceProfile.steps([(0.0, 1.0), (0.1, 2.0)], transition=0.2)
    with pytest.raises(InvalidParameterError, match=r"start ≥ 0.2 s"):
        ForceProfile.approach(1.0, 10.0, 0.1)
    with pytest.raises(InvalidParameterError, match=r"4 waypoint\(s\) make 3 segment\(s\)"):
        ForceProfile.per_waypoint(WAYPOINTS, [1.0, 2.0])
    for profile, _, _ in PROFILES.values():
        json.dumps(profile.describe())
    assert pushed.describe()["scale"] == [-1.0, 1.0]


def test_a_force_function_is_checked_finite_and_of_the_right_size():
    late_nan = ForceProfile.function(lambda t: math.nan if t > 0.25 else 1.0).bind(1)
    assert late_nan(0.2).tolist() == [1.0]
    with pytest.raises(InvalidParameterError, match=r"returned \[nan\] at t = 0.3 s: .* finite"):
        late_nan(0.3)
    with pytest.raises(InvalidParameterError, match=r"shape \(2,\) at t = 0 s: .* one number \("):
        ForceProfile.function(lambda t: [1.0, 2.0]).bind(1)
    with pytest.raises(InvalidParameterError, match=r"returned 'ten' at t = 0 s"):
        ForceProfile.function(lambda t: "ten").bind(1)
    with pytest.raises(InvalidParameterError, match=r"needs a callable"):
        ForceProfile.function(3.0)
    np.testing.assert_array_equal(ForceProfile.function(np.sin).bind(2)(0.5), [np.sin(0.5)] * 2)


@pytest.fixture(scope="module")
def ur5_table():
    return SurfaceConstraint(robots.load("ur5"), TABLE, "tool0")


def test_a_task_space_reference_refuses_a_force_function_before_it_solves_the_path(ur5_table):
    for bad, match in ((lambda t: [1.0, 2.0], r"shape \(2,\)"), (lambda t: math.inf, "finite")):
        with pytest.raises(InvalidParameterError, match=match):
            TaskSpaceReference(ur5_table, WAYPOINTS, bad, posture=POSTURE)


def test_a_constant_force_with_its_force_ramp_is_the_ramp_profile(ur5_table):
    """TaskSpaceReference(…, F, force_ramp=R) and (…, ForceProfile.ramp(F, R)): the same λ_d, to
    the bit, sample by sample and on the grid; a profile takes no force ramp unless given."""
    times = np.linspace(-0.1, 1.0, 56)
    constant = TaskSpaceReference(ur5_table, WAYPOINTS, -10.0, t_end=0.5, posture=POSTURE)
    profile = ForceProfile.ramp(-10.0, 0.5)
    ramped = TaskSpaceReference(ur5_table, WAYPOINTS, profile, t_end=0.5, posture=POSTURE)
    table = constant.sample(times, 6, 6).lam
    np.testing.assert_array_equal(ramped.sample(times, 6, 6).lam, table)
    np.testing.assert_array_equal([ramped.at(t).lam for t in times], table)
    np.testing.assert_array_equal([constant.at(t).lam for t in times], table)
    assert ramped.describe()["force"] == profile.describe() and ramped.force_ramp == 0.0
    twice = TaskSpaceReference(
        ur5_table, WAYPOINTS, profile, t_end=0.5, posture=POSTURE, force_ramp=0.5
    )
    assert twice.at(0.25).lam[0] == pytest.approx(-10.0 * 0.5 * 0.5)  # given: it multiplies
