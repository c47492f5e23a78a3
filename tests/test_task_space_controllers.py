"""The task-space laws (hybrid-rc, parallel-cs, impedance): the task-space reference against
finite differences, each law against its textbook form on a state built by hand, the object path
against the compiled one, and short runs with a sampled sensor on two arms."""

from __future__ import annotations

import numpy as np
import pytest

from hybridctl import Hardware, SimulationOptions, registry, simulate
from hybridctl.controllers.hybrid_position_force import HybridPositionForceController
from hybridctl.controllers.impedance import ImpedanceController
from hybridctl.controllers.parallel_force import ParallelForceController
from hybridctl.controllers.task_space import TaskSpaceGains, task_space_reference
from hybridctl.hardware import SampledForceSensor
from hybridctl.hooks import law_kernel
from hybridctl.references import PaperReference, ReferenceTable
from hybridctl.scenarios import get_scenario
from hybridctl.step_inputs import LawInputs, ModelTerms

LAWS = {
    "hybrid-rc": HybridPositionForceController,
    "parallel-cs": ParallelForceController,
    "impedance": ImpedanceController,
}


# ------------------------------------------------------------------------ the reference
@pytest.mark.parametrize("case", ["paper", "ur5-plane", "custom-surface"])
def test_the_task_space_reference_is_the_derivative_of_x_of_q_d(case):
    """On the analytic surfaces through their kernels, on custom-surface's ImplicitSurface (a
    user's function) through the constraint's object API."""
    scenario = get_scenario(case, t_end=0.5)
    constraint, reference = scenario.constraint, scenario.controller.reference
    robot = constraint.robot
    h = 1e-4
    times = np.arange(0.05, 0.45, 0.01)
    grid = np.sort(np.concatenate([times - h, times, times + h]))
    table = reference.sample(grid, robot.nq, robot.nv)
    x, xdot, xddot = task_space_reference(constraint, table)
    points = np.array([constraint.point(q) for q in table.q])
    np.testing.assert_allclose(x, points, atol=1e-14)
    fd_v = (points[2::3] - points[0::3]) / (2 * h)
    fd_a = (points[2::3] - 2 * points[1::3] + points[0::3]) / (h * h)
    scale = np.abs(xddot).max()
    np.testing.assert_allclose(xdot[1::3], fd_v, atol=1e-7)
    # the paper's q_d is on the wall exactly; ur5's is a spline through points on the plane
    np.testing.assert_allclose(xddot[1::3], fd_a, atol=2e-5 * scale + 1e-6)


def test_the_task_space_reference_of_a_paper_run_is_the_wall_path_on_the_whole_grid():
    """The vectorised reference on a paper run's 100 000 samples: the tip on the wall x = 0 at
    y = 2 sin(q_d1) (its cost is benchmarked, not timed here)."""
    constraint = get_scenario("paper", t_end=0.1).constraint
    robot = constraint.robot
    times = np.arange(100_000) * 1e-4
    table = PaperReference().sample(times, robot.nq, robot.nv)
    x, _, xddot = task_space_reference(constraint, table)
    assert np.isfinite(xddot).all()
    np.testing.assert_allclose(x[:, 0], 0.0, atol=1e-12)  # on the wall x = 0
    np.testing.assert_allclose(x[:, 1], 2.0 * np.sin(np.sin(times)), atol=1e-12)


def test_the_object_api_gives_the_kernels_task_space_reference_on_an_analytic_surface():
    """The rows of a surface evaluated in Python are the compiled rows: the same plane as an
    ImplicitSurface of the same φ, ∇φ, ∇²φ gives ur5-plane's x_d, ẋ_d, ẍ_d."""
    from constraints import ImplicitSurface, SurfaceConstraint

    scenario = get_scenario("ur5-plane", t_end=0.5)
    constraint, reference = scenario.constraint, scenario.controller.reference
    (plane,) = constraint.surfaces
    as_function = ImplicitSurface(plane.value, gradient=plane.gradient, hessian=plane.hessian)
    python = SurfaceConstraint(constraint.robot, as_function, frame=constraint.frame)
    assert python.compiled_geometry() is None
    robot = constraint.robot
    table = reference.sample(np.linspace(0.0, 0.45, 46), robot.nq, robot.nv)
    for compiled, evaluated in zip(
        task_space_reference(constraint, table), task_space_reference(python, table), strict=True
    ):
        np.testing.assert_allclose(evaluated, compiled, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", sorted(LAWS))
def test_every_task_space_law_holds_a_user_s_implicit_surface(name):
    """custom-surface's wavy sheet is a Python function: each law runs it (on the object
    stepper) on the surface and at its force."""
    scenario = get_scenario("custom-surface", t_end=0.3, controller=name)
    result = scenario.run(progress=False)
    assert result.metadata["stepper"] == "object"
    assert result.max_constraint_violation() < 1e-9
    np.testing.assert_allclose(result.lam[-50:], result.lam_d[-50:], atol=0.5)


# -------------------------------------------------------------- laws against textbook forms
def _hand_state(seed=1, nv=6):
    """A state of a 6-joint arm on one surface, made up by hand (not from a model)."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(nv, nv))
    M = A @ A.T + nv * np.eye(nv)
    Jx = rng.normal(size=(3, nv))
    normal = np.array([[0.2, -0.1, 1.3]])
    J = normal @ Jx
    v = rng.normal(size=nv)
    q = rng.normal(size=nv)
    return dict(
        t=0.0, q=q, v=v, lam=np.array([-9.0]), M=M, bias=rng.normal(size=nv), J=J,
        Jdot_v=np.array([0.7]), L=np.zeros((nv, nv - 1)), dependent=np.array([5]),
        rank_deficient=False, q_a_desired=np.zeros(nv - 1), v_a_desired=np.zeros(nv - 1),
        a_a_desired=np.zeros(nv - 1), lam_desired=np.array([-10.0]), x=rng.normal(size=3),
        point_jacobian=Jx, point_bias=rng.normal(size=3), normals=normal,
        q_desired=q + 0.01 * rng.normal(size=nv), v_desired=v + 0.1 * rng.normal(size=nv),
        x_desired=rng.normal(size=3), xdot_desired=rng.normal(size=3),
        xddot_desired=rng.normal(size=3), phi=np.array([1e-4]),
    )  # fmt: skip


def _inputs(s):
    """The law's inputs of a state made by hand (its keys as above)."""
    model = ModelTerms(
        s["M"], np.linalg.inv(s["M"]), s["bias"], s["phi"], s["J"], s["Jdot_v"], s["L"],
        s["dependent"], s["rank_deficient"], s["x"], s["point_jacobian"], s["point_bias"],
        s["normals"], np.zeros(1), np.zeros((1, 3)),
    )  # fmt: skip
    reference = ReferenceTable(
        s["q_a_desired"], s["v_a_desired"], s["a_a_desired"], s["lam_desired"], s["q_desired"],
        s["v_desired"], s["x_desired"], s["xdot_desired"], s["xddot_desired"],
    )  # fmt: skip
    return LawInputs(s["t"], s["q"], s["v"], s["lam"], model, reference)


def _normal_damping(s, g):
    """The force channel's active normal damping m_n k_d,n φ̇ (m,) [N] (two-sided contact)."""
    W = s["J"] @ np.linalg.solve(s["M"], s["J"].T)
    return np.linalg.solve(W, g.damping_rate * (s["J"] @ s["v"]))


def _textbook_torque(s, g, xddot, lam_command):
    """τ = M(J⁺(ẍ − J̇v) + (I − J⁺J) a_0) + h + J_Φᵀλ, in numpy."""
    Jx, M = s["point_jacobian"], s["M"]
    pinv = Jx.T @ np.linalg.inv(Jx @ Jx.T + g.pinv_damping**2 * np.eye(3))
    w = g.posture_omega
    a0 = -(w**2) * (s["q"] - s["q_desired"]) - 2 * w * (s["v"] - s["v_desired"])
    a = pinv @ (xddot - s["point_bias"]) + (np.eye(len(a0)) - pinv @ Jx) @ a0
    return M @ a + s["bias"] + s["J"].T @ lam_command


def _textbook(name, s, g, u):
    """The law's τ from its textbook form, u the force loop's correction."""
    k_p, k_d = g.omega**2, 2 * g.zeta * g.omega
    N, lam, lam_d = s["normals"], s["lam"], s["lam_desired"]
    n_plus = N.T @ np.linalg.inv(N @ N.T)
    W = s["J"] @ np.linalg.solve(s["M"], s["J"].T)
    e = s["x"] - s["x_desired"]
    e_dot = s["point_jacobian"] @ s["v"] - s["xdot_desired"]
    if name == "hybrid-rc":
        n_hat = N[0] / np.linalg.norm(N[0])
        S_p = np.eye(3) - np.outer(n_hat, n_hat)
        c = s["Jdot_v"] - N @ s["point_bias"]
        xddot = S_p @ (s["xddot_desired"] - k_d * e_dot - k_p * e) - n_plus @ c
        return _textbook_torque(s, g, xddot, lam_d - u - _normal_damping(s, g))
    x_shift = -(n_plus @ W @ u) / k_p  # x_F, and x_r − x_d of the impedance
    xddot = s["xddot_desired"] - k_d * e_dot - k_p * (e - x_shift)
    if name == "parallel-cs":
        return _textbook_torque(s, g, xddot, lam_d)
    xddot = xddot + n_plus @ W @ (lam_d - lam)
    return _textbook_torque(s, g, xddot, lam)


@pytest.mark.parametrize("name", sorted(LAWS))
def test_each_law_is_its_textbook_form_on_a_state_by_hand(name):
    g = TaskSpaceGains(omega=30.0, zeta=0.8, posture_omega=7.0, k_p_force=0.3, k_i_force=400.0)
    scenario = get_scenario("ur5-plane", t_end=0.1)
    law = LAWS[name](scenario.constraint, scenario.controller.reference, g)
    record, memory = law.compiled_law()
    s = _hand_state()
    tau, T, finite = law_kernel(type(record))(record, memory, _inputs(s))
    e1 = s["lam"] - s["lam_desired"]
    assert finite and np.array_equal(T, np.zeros((6, 1)))
    np.testing.assert_allclose(tau, _textbook(name, s, g, g.k_p_force * e1), rtol=1e-12)
    # a second call 1 ms later: the integral adds K_I h e (no filter)
    s2 = dict(s, t=1e-3, lam=np.array([-9.5]))
    tau2, _, _ = law_kernel(type(record))(record, memory, _inputs(s2))
    e2 = s2["lam"] - s2["lam_desired"]
    u2 = g.k_p_force * e2 + g.k_i_force * 1e-3 * e2
    np.testing.assert_allclose(tau2, _textbook(name, s2, g, u2), rtol=1e-12)


@pytest.mark.parametrize("name", sorted(LAWS))
def test_on_a_rigid_contact_the_force_answers_the_command_one_for_one(name):
    """With the model as the plant and a reference on the surface, λ = W⁻¹(J M⁻¹(τ − h) + J̇v)
    is λ_d − u: the scalar loop whose bound stability.py gives."""
    g = TaskSpaceGains(pinv_damping=1e-6)
    scenario = get_scenario("ur5-plane", t_end=0.1)
    law = LAWS[name](scenario.constraint, scenario.controller.reference, g)
    record, memory = law.compiled_law()
    s = _hand_state(seed=3)
    c = s["Jdot_v"] - s["normals"] @ s["point_bias"]
    # put the reference and the state on the surface: N x_d = N x, N ẋ = N ẋ_d, N ẍ_d = −c
    N = s["normals"][0]
    n_hat = N / np.linalg.norm(N)
    s["x_desired"] = s["x_desired"] - n_hat * (n_hat @ (s["x_desired"] - s["x"]))
    xdot = s["point_jacobian"] @ s["v"]
    s["xdot_desired"] = s["xdot_desired"] - n_hat * (n_hat @ (s["xdot_desired"] - xdot))
    s["xddot_desired"] = s["xddot_desired"] - n_hat * (
        n_hat @ s["xddot_desired"] + c[0] / np.linalg.norm(N)
    )
    tau, _, _ = law_kernel(type(record))(record, memory, _inputs(s))
    M, J = s["M"], s["J"]
    lam = np.linalg.solve(J @ np.linalg.solve(M, J.T), J @ np.linalg.solve(M, tau - s["bias"]))
    lam += np.linalg.solve(J @ np.linalg.solve(M, J.T), s["Jdot_v"])
    u = g.k_p_force * (s["lam"] - s["lam_desired"])
    damping = _normal_damping(s, g) if name == "hybrid-rc" else 0.0
    np.testing.assert_allclose(lam, s["lam_desired"] - u - damping, rtol=1e-8)


# ------------------------------------------------------------------ object path = compiled
@pytest.mark.parametrize("name", sorted(LAWS))
def test_compute_is_the_compiled_law(name):
    scenario = get_scenario("paper", t_end=0.02)
    runs = []
    for stepper in ("object", "compiled"):
        law = registry.controller(name, scenario.constraint, scenario.controller.reference)
        sensor = SampledForceSensor(0.0, 0.0, period=1, latency=1)
        run = simulate(
            scenario.plant, law, scenario.q0, t_end=0.02, dt=1e-4,
            hardware=Hardware(sensor=sensor), options=SimulationOptions(stepper=stepper),
        )  # fmt: skip
        runs.append(run)
    for signal in ("q", "v", "tau", "lam"):
        np.testing.assert_allclose(
            getattr(runs[0], signal), getattr(runs[1], signal), rtol=1e-10, atol=1e-10
        )


# ------------------------------------------------------------------------- short runs
# bounds on a 0.2 s run with a measurement two steps old, measured at the default gains (K_I =
# 250 1/s: 0.025 per step at dt = 1e-4, a slow loop) with some margin; the paper's force error
# is taken after 0.1 s (the start is its rank-loss crossing), ur5's over the whole run (its λ_d
# ramps up from 0).
RUNS = {  # case: (position error [m], force error [N])
    "paper": (0.04, 1.5),
    "ur5-plane": (2e-3, 1.0),
}


@pytest.mark.parametrize("case", sorted(RUNS))
@pytest.mark.parametrize("name", sorted(LAWS))
def test_each_law_tracks_for_0_2_s_with_a_sampled_sensor(case, name):
    scenario = get_scenario(case, t_end=0.2)
    law = registry.controller(name, scenario.constraint, scenario.controller.reference)
    result = simulate(
        scenario.plant, law, scenario.q0, scenario.v0, t_end=0.2, dt=scenario.dt,
        hardware=Hardware(sensor=SampledForceSensor(0.0, 0.0, period=1, latency=1)),
    )  # fmt: skip
    position, force = RUNS[case]
    after = result.t >= (0.1 if case == "paper" else 0.0)
    x_error = result.tool_point_errors(constraint=scenario.constraint)
    assert result.is_finite()
    assert x_error[after].max() < position
    assert np.abs(result.lam - result.lam_d)[after].max() < force
