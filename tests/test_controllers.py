"""Controllers: the paper's law on a short paper run, baselines, zero gains, validation."""

from __future__ import annotations

import numpy as np
import pytest

from hybridctl import InvalidParameterError
from hybridctl.controllers import (
    ComputedTorqueController,
    ControllerInput,
    FNNSlidingModeController,
    FNNSMCGains,
    SlidingModeController,
)
from hybridctl.plant import PaperDisturbance, RigidPlant
from hybridctl.references import IndependentTrajectory, PaperReference
from hybridctl.scenarios.paper import PAPER_FRICTION
from hybridctl.scenarios.paper import paper_constraint as paper_wall
from hybridctl.simulation import simulate

PAPER_START = np.array([0.0, np.pi])


def paper_plant(wall):
    return RigidPlant(wall, PAPER_FRICTION, PaperDisturbance(), formulation="reduced")


def test_short_paper_run_meets_the_position_claim_and_the_dynamics():
    wall = paper_wall()
    result = simulate(
        paper_plant(wall),
        FNNSlidingModeController(wall, PaperReference(), FNNSMCGains.paper()),
        PAPER_START,
        t_end=1.0,
        dt=1e-4,
    )
    assert result.is_finite()
    assert result.joint_tracking_error(t_from=0.2)[0] <= 3e-3
    assert result.dynamics_residual(wall).passes(1e-6)
    np.testing.assert_allclose(result.q_d[:, 0], np.sin(result.t), atol=1e-15)


def test_fnn_adapts_and_improves_on_the_plain_sliding_mode_law():
    wall = paper_wall()
    fnn = FNNSlidingModeController(wall, PaperReference(), FNNSMCGains.paper())
    with_fnn = simulate(paper_plant(wall), fnn, PAPER_START, t_end=1.0, dt=1e-4)
    without = simulate(
        paper_plant(wall),
        SlidingModeController(wall, PaperReference(), FNNSMCGains.paper()),
        PAPER_START,
        t_end=1.0,
        dt=1e-4,
    )
    assert np.abs(fnn.state.W).max() > 0  # the weights moved
    assert with_fnn.joint_tracking_error(0.2)[0] < without.joint_tracking_error(0.2)[0]


def test_zero_gains_and_zero_weights_leave_only_the_force_feedforward():
    wall = paper_wall()
    zero = FNNSMCGains(k1=0, k_d=0, k_r=0, A_lambda=0, gamma_w=0, gamma_c=0, gamma_b=0)
    controller = FNNSlidingModeController(wall, PaperReference(), zero)
    rng = np.random.default_rng(5)
    for t in (0.3, 0.7, 1.1):
        q = wall.project(np.array([np.sin(t) + 0.01, np.pi - 2 * np.sin(t)]), hold_independent=True)
        v = wall.tangent_velocity(q, rng.normal(size=2))
        command = controller(t, ControllerInput(q, v, np.zeros(1)))
        np.testing.assert_allclose(command.tau, wall.jacobian(q).T @ [10 * np.sin(t)], atol=1e-12)
        np.testing.assert_allclose(command.force_feedback, 0.0)


def test_force_feedback_is_minus_a_lambda_through_the_constraint():
    wall = paper_wall()
    controller = FNNSlidingModeController(wall, PaperReference(), FNNSMCGains.paper())
    q = np.array([0.5, np.pi - 1.0])
    command = controller(0.5, ControllerInput(q, np.zeros(2), np.zeros(1)))
    np.testing.assert_allclose(command.force_feedback, -10.0 * wall.jacobian(q).T)


def test_computed_torque_with_an_exact_model_tracks_force_exactly():
    wall = paper_wall()
    reference = IndependentTrajectory(
        lambda t: 0.5 + 0.2 * np.sin(t),
        lambda t: 0.2 * np.cos(t),
        lambda t: -0.2 * np.sin(t),
        lambda t: np.array([5.0 + np.cos(t)]),
        constraint=wall,
        start=np.array([0.5, 2.0]),
    )
    q0 = np.array([0.5, np.pi - 1.0])
    result = simulate(
        RigidPlant(wall, formulation="reduced"),
        ComputedTorqueController(wall, reference),
        q0,
        t_end=1.0,
        dt=1e-4,
    )
    assert result.joint_tracking_error(0.5)[0] < 1e-4  # after the start-up transient
    np.testing.assert_allclose(result.lam[:, 0], result.lam_d[:, 0], atol=1e-6)
    np.testing.assert_allclose(result.q_d[:, 1], np.pi - 2 * result.q_d[:, 0], atol=1e-10)


@pytest.mark.parametrize(
    "field, value",
    [
        ("k1", np.nan),
        ("k_d", -1.0),
        ("A_lambda", np.inf),
        ("gamma_w", -5.0),
        ("width", 0.0),
        ("switching", "tanh"),
        ("fnn_input", "S_L"),
    ],
)
def test_invalid_gains_are_refused(field, value):
    with pytest.raises(InvalidParameterError, match=field.split("_")[0]):
        FNNSMCGains(**{field: value})


def test_gains_of_the_wrong_size_are_refused():
    wall = paper_wall()
    with pytest.raises(InvalidParameterError, match="k_d"):
        FNNSlidingModeController(wall, PaperReference(), FNNSMCGains(k_d=(1.0, 2.0, 3.0)))
