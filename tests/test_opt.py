"""Convex subproblem, exact-discretization linearization and the SCP planner."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from mpc_docking import load_scenario
from mpc_docking.guidance.docking import DockingLinearizer, docking_model
from mpc_docking.guidance.planner import Planner, fly_around_guess
from mpc_docking.models.attitude import (
    propagate_attitude,
    rotate_jacobian,
    rotate_transpose_jacobian,
    rotation_matrix,
)
from mpc_docking.models.frames import point_lvlh, point_velocity_lvlh
from mpc_docking.opt.discretization import discretize_attitude, rollout_attitude
from mpc_docking.opt.problem import Scaling, SubproblemSolution
from mpc_docking.opt.scp import Linearization, ScpSettings, Trajectory, solve_scp
from mpc_docking.opt.solvers import SolverSettings

ROOT = Path(__file__).resolve().parents[1]
J_SEED = np.array([1000.0, 2000.0, 1000.0])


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
    # the controls to the SCP's resolution: the reused solver workspace rounds differently
    # from a fresh one (1e-10 of the first merit), and the SCP stops where the predicted
    # decrease is below tol_decrease = 1e-5 relative: measured 3.4e-9 N on forces of 0.04 N
    # (a fresh planner reproduces the first plan bit for bit)
    np.testing.assert_allclose(again.trajectory.v, traj.v, rtol=0.0,
                               atol=1e-6 * float(np.max(np.abs(traj.v))))
    fresh = Planner(sc, 50, "clarabel").plan_fixed_tf(420.0)
    np.testing.assert_array_equal(fresh.trajectory.v, traj.v)


def test_rotate_transpose_jacobian_matches_central_differences_batched() -> None:
    rng = np.random.default_rng(4)
    q, b = rng.normal(size=(6, 4)), rng.normal(size=(6, 3))
    h = 1e-6

    def body(qq: np.ndarray) -> np.ndarray:
        return np.einsum("kji,kj->ki", rotation_matrix(qq), b)

    fd = np.stack([(body(q + h * e) - body(q - h * e)) / (2 * h) for e in np.eye(4)], axis=-1)
    np.testing.assert_allclose(rotate_transpose_jacobian(q, b), fd, atol=1e-8)
    # and the batched rotate_jacobian row by row equals the single-vector one
    np.testing.assert_allclose(rotate_jacobian(q, b)[3], rotate_jacobian(q[3], b[3]), atol=0)


def test_thrust_box_rows_are_linearized_in_the_attitude_too() -> None:
    # d(R(q)^T C^T v_ref)/dq in the data: the body-frame thrust of the linear model is the
    # nonlinear one to second order in a quaternion perturbation
    sc = load_scenario(ROOT / "scenarios" / "tumbling_target.toml")
    model = docking_model(sc)
    guess = fly_around_guess(model, 20, 420.0)
    assert guess.xa is not None
    guess = Trajectory(x=guess.x, v=np.random.default_rng(7).normal(size=(20, 3)) * 0.05,
                       xa=guess.xa, m=guess.m)
    t = np.linspace(0.0, 420.0, 21)
    lin = DockingLinearizer(model, t, model.predict_target(np.array([0.0, 420.0])), Scaling())
    d = lin(guess).data
    assert d.Jq_start is not None and d.Jq_end is not None and d.R_start is not None
    rng = np.random.default_rng(5)
    q = guess.xa[:, 3:]
    for scale in (1e-3, 1e-4):
        dq = scale * rng.normal(size=q.shape)
        R_new = lin.C @ rotation_matrix(q + dq)
        exact = np.einsum("kji,kj->ki", R_new[:-1], guess.v)
        model_body = (np.einsum("kji,kj->ki", d.R_start, guess.v)
                      + np.einsum("kij,kj->ki", d.Jq_start, dq[:-1]))
        assert np.max(np.abs(model_body - exact)) < 10.0 * scale**2 * np.max(np.abs(guess.v))


def test_second_order_correction_removes_the_terminal_residual() -> None:
    # a converged plan with its torques perturbed: the plain projection misses the port by
    # O(perturbation); the corrected projection by O(perturbation^2), without entering the
    # keep-out sphere or leaving the thrust box
    sc = load_scenario(ROOT / "scenarios" / "michael2013_tumbling.toml")
    planner = Planner(sc, 50)
    plan = planner.plan_fixed_tf(420.0)
    model = planner.model
    lin = DockingLinearizer(model, plan.t, model.predict_target(np.array([0.0, 420.0])),
                            planner.subproblem.scaling)
    traj = plan.trajectory
    assert traj.m is not None
    direction = np.random.default_rng(6).normal(size=traj.m.shape)
    for scale in (1e-5, 1e-6):
        bumped = Trajectory(x=traj.x, v=traj.v, m=traj.m + scale * direction)
        plain, corrected = lin.project(bumped), lin.project_corrected(bumped)
        e_plain = np.max(np.abs(lin.terminal_residual(plain)))
        e_corr = np.max(np.abs(lin.terminal_residual(corrected)))
        # measured: e_plain 6e-5 / 6e-6 m, e_corr 3e-9 / 3e-11 m (ratio e_corr / e_plain^2
        # about 1 per metre)
        assert e_plain > 1.0 * scale and e_corr < 5.0 * e_plain**2
        assert np.all(lin._inequality_residual(corrected) <= 1e-12)


def test_coarse_to_fine_plan_converges_to_the_direct_fine_plan() -> None:
    sc = load_scenario(ROOT / "scenarios" / "michael2013_tumbling.toml")
    via = Planner(sc, 100).plan_fixed_tf(420.0)
    direct = Planner(sc, 100, coarse_intervals=None).plan_fixed_tf(420.0)
    assert via.coarse is not None and via.coarse.scp.converged and direct.coarse is None
    assert via.scp.converged and direct.scp.converged
    assert via.scp.max_violation <= 1e-8
    # the same local optimum, each stopped by the SCP's test (predicted decrease below 1e-5
    # relative).  Where the body-held thrust couples the translation to the attitude the SCP
    # converges linearly near the optimum, and that test stops it about 20 times its last
    # predicted decrease above it: measured 5.9e-5 (via) and 2.0e-4 (direct) above the
    # optimum solved to 1e-8 (149 iterations); 5e-4 is 2.5 times the larger
    assert via.cost == pytest.approx(direct.cost, rel=5e-4)
    assert via.scp.iterations < direct.scp.iterations


def test_scp_abandon_hook_stops_unconverged() -> None:
    sc = load_scenario(ROOT / "scenarios" / "michael2013_tumbling.toml")
    plan = Planner(sc, 20).plan_fixed_tf(420.0, abandon=lambda it, accepted: it >= 3)
    # asked after every accepted step: the first accepted one from iteration 3 on stops it
    assert not plan.scp.converged and 3 <= plan.scp.iterations < 10
    assert plan.scp.history[-1].accepted
    assert all(not h.accepted for h in plan.scp.history[2:-1])
    capped = Planner(sc, 20).plan_fixed_tf(420.0, settings=ScpSettings(max_iterations=2))
    assert not capped.scp.converged and capped.scp.iterations == 2


class _WorseSolve:
    """A subproblem stand-in whose every solve returns the reference's thrust plus 0.1 N
    and claims its own (worse) cost: a clearly negative predicted decrease."""

    scaling = Scaling()

    def __init__(self, status: str) -> None:
        self.status = status

    def update(self, data: object) -> None:
        pass

    def solve(self, settings: SolverSettings) -> SubproblemSolution:
        v = np.full((1, 3), 0.1)
        return SubproblemSolution(
            status=self.status, x=np.zeros((2, 6)), v=v, xa=None, m=None,
            virtual_control=None, keepout_slack_m=None, terminal_slack=np.zeros(6),
            cost_total=float(np.sum(v**2)), cost=float(np.sum(v**2)), penalty_l1=0.0,
            solve_time_s=0.0, iterations=1)


@pytest.mark.parametrize("status", ["optimal", "optimal_inaccurate"])
def test_scp_takes_a_worse_candidate_only_from_an_accurate_solve(status: str) -> None:
    """An accurate solve predicting an increase says the reference is not attainable in the
    model: its solution is taken (a small step); an inaccurate (ADMM-capped) solve that
    predicts an increase is rejected, the reference kept."""

    def linearize(traj: Trajectory) -> Linearization:
        return Linearization(data=SimpleNamespace(), cost=float(np.sum(traj.v**2)),
                             violation=0.0, max_violation=0.0)

    ref = Trajectory(x=np.zeros((2, 6)), v=np.zeros((1, 3)))
    res = solve_scp(_WorseSolve(status), linearize, ref,  # type: ignore[arg-type]
                    SolverSettings(), ScpSettings(max_iterations=1))
    assert res.history[0].predicted_decrease < 0.0
    if status == "optimal":
        assert res.converged and res.history[0].accepted
        np.testing.assert_allclose(res.trajectory.v, 0.1)
    else:
        assert not res.converged and not res.history[0].accepted
        np.testing.assert_allclose(res.trajectory.v, 0.0)
