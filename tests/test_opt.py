"""Convex subproblem, exact-discretization linearization and the SCP planner."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mpc_docking import load_scenario
from mpc_docking.docking import DockingLinearizer, docking_model
from mpc_docking.models.attitude import propagate_attitude, rotate_jacobian, rotation_matrix
from mpc_docking.models.frames import point_lvlh, point_velocity_lvlh
from mpc_docking.opt.discretization import discretize_attitude, rollout_attitude
from mpc_docking.opt.subproblem import ConvexSubproblem, SubproblemSpec
from mpc_docking.planner import Planner, fly_around_guess

ROOT = Path(__file__).resolve().parents[1]
J_SEED = np.array([1000.0, 2000.0, 1000.0])


@pytest.mark.parametrize(
    "spec",
    [
        SubproblemSpec(n_intervals=10),
        SubproblemSpec(n_intervals=10, attitude=False, thrust_box="lvlh", keepout=False,
                       terminal="state", thrust_cost="l2"),
        SubproblemSpec(n_intervals=10, attitude=False, thrust_box="lvlh", keepout=False,
                       terminal="state", thrust_cost="l1"),
    ],
)
def test_subproblem_is_dpp(spec: SubproblemSpec) -> None:
    # DPP compliance is what makes re-solves cheap (no re-canonicalization).
    assert ConvexSubproblem(spec).is_dpp()


def test_rotate_jacobian_matches_central_differences() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, a = rng.normal(size=4), rng.normal(size=3)
        h = 1e-6
        fd = np.stack(
            [(rotation_matrix(q + h * e) @ a - rotation_matrix(q - h * e) @ a) / (2 * h)
             for e in np.eye(4)], axis=1)
        # central differences of a quadratic: exact up to rounding (~1e-10 at h = 1e-6)
        np.testing.assert_allclose(rotate_jacobian(q, a), fd, atol=1e-8)


def test_attitude_sensitivities_match_central_differences() -> None:
    rng = np.random.default_rng(0)
    n = 6
    q = rng.normal(size=(n + 1, 4))
    xa = np.hstack([0.02 * rng.normal(size=(n + 1, 3)), q / np.linalg.norm(q, axis=1)[:, None]])
    m = 0.05 * rng.normal(size=(n, 3))
    d = discretize_attitude(xa, m, 2.0, J_SEED)
    h = 1e-6
    for j in range(7):
        e = np.zeros_like(xa)
        e[:, j] = h
        fd = (discretize_attitude(xa + e, m, 2.0, J_SEED).flow
              - discretize_attitude(xa - e, m, 2.0, J_SEED).flow) / (2 * h)
        np.testing.assert_allclose(d.A[:, :, j], fd, atol=1e-8)  # O(h^2) truncation ~1e-12
    for j in range(3):
        e = np.zeros_like(m)
        e[:, j] = h
        fd = (discretize_attitude(xa, m + e, 2.0, J_SEED).flow
              - discretize_attitude(xa, m - e, 2.0, J_SEED).flow) / (2 * h)
        np.testing.assert_allclose(d.B[:, :, j], fd, atol=1e-8)


def test_rollout_matches_dop853_and_has_zero_defect() -> None:
    rng = np.random.default_rng(1)
    m = 0.02 * rng.normal(size=(210, 3))
    x0 = np.r_[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    X = rollout_attitude(x0, m, 2.0, J_SEED)
    ref = propagate_attitude(x0, J_SEED, np.linspace(0.0, 420.0, 211), m)
    # RK4 with 1 s steps at |w| ~ 0.05 rad/s: global error ~1e-12; DOP853 at rtol 1e-12
    np.testing.assert_allclose(X, ref, atol=1e-11)
    assert np.max(np.abs(discretize_attitude(X, m, 2.0, J_SEED).defects(X))) < 1e-15


@pytest.mark.parametrize("name", ["michael2013_tumbling", "tumbling_target"])
def test_terminal_linearization_is_first_order_exact(name: str) -> None:
    sc = load_scenario(ROOT / "scenarios" / f"{name}.toml")
    model = docking_model(sc)
    planner = Planner(sc, 20)
    guess = fly_around_guess(model, 20, 420.0)
    t = np.linspace(0.0, 420.0, 21)
    lin = DockingLinearizer(model, t, model.predict_target(np.array([0.0, 420.0])),
                            planner.subproblem.scaling)
    d = lin(guess).data
    assert d.Fp is not None and d.cp is not None and d.Gq is not None
    assert d.Gw is not None and d.cv is not None

    def residual(xa_n: np.ndarray) -> np.ndarray:
        args = (420.0, model.mean_motion, model.attitude_frame)
        p = point_lvlh(xa_n[3:], model.port_servicer_body, *args)
        v = point_velocity_lvlh(xa_n[3:], xa_n[:3], model.port_servicer_body, *args)
        return np.r_[guess.x[-1, :3] + p - lin.port_T, guess.x[-1, 3:] + v - lin.port_velocity_T]

    def model_residual(xa_n: np.ndarray) -> np.ndarray:
        return np.r_[guess.x[-1, :3] + d.Fp @ xa_n[3:] + d.cp,
                     guess.x[-1, 3:] + d.Gq @ xa_n[3:] + d.Gw @ xa_n[:3] + d.cv]

    xa_n = guess.xa[-1] if guess.xa is not None else np.zeros(7)
    np.testing.assert_allclose(model_residual(xa_n), residual(xa_n), atol=1e-14)
    rng = np.random.default_rng(2)
    for scale in (1e-3, 1e-4):
        dx = scale * rng.normal(size=7)
        err = np.max(np.abs(model_residual(xa_n + dx) - residual(xa_n + dx)))
        assert err < 10.0 * scale**2  # second-order remainder only


def test_planner_converges_on_the_paper_case_n50() -> None:
    sc = load_scenario(ROOT / "scenarios" / "michael2013_tumbling.toml")
    planner = Planner(sc, 50, "clarabel")
    plan = planner.plan_fixed_tf(420.0)
    assert plan.scp.converged
    # the convergence test guarantees the nonlinear violations (defects, docking residuals,
    # keep-out, thrust box) of the returned trajectory below 1e-8
    assert plan.scp.max_violation <= 1e-8
    traj = plan.trajectory
    assert traj.m is not None and traj.xa is not None
    assert np.min(np.linalg.norm(traj.x[:, :3], axis=1)) >= 2.0 - 1e-9
    R = rotation_matrix(traj.xa[:-1, 3:])  # lvlh model: body -> LVLH is R(q)
    body = np.einsum("kji,kj->ki", R, traj.v)
    assert np.max(np.abs(body)) <= sc.servicer.max_thrust_N + 1e-9
    assert np.max(np.abs(traj.m)) <= 1.0 + 1e-9
    # Michael et al. (2013), Sec. 4: "the attitude control around the 3 axis provides the main
    # reorientation"; controls interior (not at their bounds)
    peak = np.max(np.abs(traj.m), axis=0)
    assert np.argmax(peak) == 2 and peak[2] > 3 * max(peak[0], peak[1])
    assert np.max(np.abs(body)) < 0.5 * sc.servicer.max_thrust_N
    # build once, update, solve: the same planner re-solved equals a freshly built one
    again = planner.plan_fixed_tf(420.0)
    assert again.cost == pytest.approx(plan.cost, rel=1e-9)
    np.testing.assert_allclose(again.trajectory.v, traj.v, atol=1e-9)
