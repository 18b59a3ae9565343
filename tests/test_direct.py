"""The direct (cvxpy-free) docking subproblem of the controller: the same problem as the
deleted compiled cvxpy one (synchronized and corridor modes included), whose solutions of the
controller's recorded subproblems are in ``tests/data/reference_solutions.npz``
(``make_reference_solutions.py`` there; the ``references`` fixture of conftest.py)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import Reference

from mpc_docking import load_scenario
from mpc_docking.control.base import interval_means
from mpc_docking.control.docking import MpcController
from mpc_docking.guidance.docking import CorridorSettings
from mpc_docking.models.target import predict_target, predict_target_fast
from mpc_docking.opt.blocks import BLOCKS
from mpc_docking.opt.direct import DirectSubproblem
from mpc_docking.opt.problem import SubproblemData, SubproblemError, SubproblemSolution
from mpc_docking.opt.solvers import SolverSettings, default_settings
from mpc_docking.sim.navigation import Navigator
from mpc_docking.sim.plant import TruthPlant, initial_truth_state, plant_parameters_from_scenario

SHORT = Path(__file__).resolve().parent / "data" / "short_docking.toml"
CLARABEL = default_settings("clarabel")
OSQP_TIGHT = SolverSettings(name="osqp", eps=1e-7, max_iter=200_000)


def _controller_data(mode: str, corridor: CorridorSettings | None
                     ) -> tuple[MpcController, SubproblemData]:
    """An MPC controller after its initial plan and one control step on the short case,
    with the data of its last subproblem (a mid-run MPC subproblem: shifted reference,
    active trust region and penalties)."""
    sc = load_scenario(SHORT)
    params = plant_parameters_from_scenario(sc)
    plant = TruthPlant(params, initial_truth_state(sc))
    nav = Navigator(sc.attitude_frame, None)
    ctrl = MpcController(sc, t_dock=200.0, mode=mode,  # type: ignore[arg-type]
                         keepout_margin_m=1e-3, corridor=corridor)
    for _ in range(3):
        step = ctrl.step(nav.estimate(plant.truth))
        plant.step(step.force_lvlh, step.torque_body, step.interval_s)
    assert ctrl.subproblem._data is not None
    return ctrl, ctrl.subproblem._data


@pytest.fixture(scope="module", params=["point", "synchronized", "corridor"])
def case(request: pytest.FixtureRequest) -> tuple[MpcController, SubproblemData]:
    mode = "synchronized" if request.param == "synchronized" else "point"
    # the corridor active on the horizon's last 40 s (inactive nodes keep their rows)
    corridor = CorridorSettings() if request.param == "corridor" else None
    return _controller_data(mode, corridor)


MODES = ["point", "synchronized", "corridor"]
"""The controller's recorded subproblems (``ctrl-<mode>`` in the reference file): after
three control steps on the short case, point mode, synchronized mode, and point mode with the
default corridor (active on the horizon's last 40 s; inactive nodes keep their rows)."""


def _assert_same(a: SubproblemSolution, b: SubproblemSolution, atol: float) -> None:
    assert a.m is not None and b.m is not None and a.xa is not None and b.xa is not None
    np.testing.assert_allclose(a.v, b.v, rtol=0.0, atol=atol)
    np.testing.assert_allclose(a.m, b.m, rtol=0.0, atol=atol)
    np.testing.assert_allclose(a.x[:, :3], b.x[:, :3], rtol=0.0, atol=100 * atol)
    np.testing.assert_allclose(a.xa, b.xa, rtol=0.0, atol=100 * atol)
    assert a.cost == pytest.approx(b.cost, rel=1e-6, abs=1e-12)
    assert a.penalty_l1 == pytest.approx(b.penalty_l1, abs=1e-6)
    np.testing.assert_allclose(a.terminal_slack, b.terminal_slack, atol=1e-7)


@pytest.mark.slow
def test_the_controller_solves_the_direct_problem(
        case: tuple[MpcController, SubproblemData]) -> None:
    ctrl, _ = case
    assert isinstance(ctrl.subproblem, DirectSubproblem)
    prob = ctrl.subproblem.last_problem
    assert prob is not None
    assert set(prob.blocks) == {b.name for b in BLOCKS if b.applies(ctrl.subproblem.spec)}


@pytest.mark.parametrize("mode", MODES)
def test_direct_clarabel_equals_the_cvxpy_problem(references: dict[str, Reference],
                                                  mode: str) -> None:
    r = references[f"ctrl-{mode}"]
    ref = r.solution(cones=True)
    direct = DirectSubproblem(r.spec, r.scaling)
    direct.update(r.data)
    sol = direct.solve(CLARABEL)
    # measured: thrust and torque 1e-8, objective 1e-10 relative (both at 1e-8 tolerance)
    _assert_same(sol, ref, atol=1e-6)
    assert sol.cost_total == pytest.approx(ref.cost_total, rel=1e-7, abs=1e-9)
    if r.spec.corridor:
        assert sol.corridor_slack_m is not None and ref.corridor_slack_m is not None
        np.testing.assert_allclose(sol.corridor_slack_m, ref.corridor_slack_m, atol=1e-7)


@pytest.mark.parametrize("mode", MODES)
def test_direct_osqp_equals_the_cvxpy_osqp_formulation(references: dict[str, Reference],
                                                       mode: str) -> None:
    """Against the old OSQP formulation (polyhedral corridor) solved to interior-point
    accuracy."""
    r = references[f"ctrl-{mode}"]
    direct = DirectSubproblem(r.spec, r.scaling)
    direct.update(r.data)
    sol = direct.solve(OSQP_TIGHT)
    assert sol.status == "optimal"
    _assert_same(sol, r.solution(cones=False), atol=1e-5)


def test_workspace_updates_give_fresh_solutions(references: dict[str, Reference]) -> None:
    """A kept solver workspace updated with new numbers (fixed pattern, explicit zeros
    included) solves each data set as a fresh workspace does (PIQP's update refills the
    matrices of its set-up in place)."""
    r = references["ctrl-point"]
    d1 = r.data
    d2 = replace(d1, w_trust=d1.w_trust * 7.0, x0=d1.x0 + np.r_[0.01, -0.02, 0.0, 0, 0, 0],
                 Ad=d1.Ad.copy())
    d2.Ad[:, 2, 5] = 0.0  # an entry of the pattern becomes zero
    kept = DirectSubproblem(r.spec, r.scaling)
    for settings, atol in ((CLARABEL, 1e-9), (OSQP_TIGHT, 1e-6),
                           (default_settings("piqp"), 1e-9)):
        for d in (d1, d2, d1):
            kept.update(d)
            got = kept.solve(settings)
            fresh = DirectSubproblem(r.spec, r.scaling)
            fresh.update(d)
            _assert_same(got, fresh.solve(settings), atol=atol)


def test_recorded_data_is_kept_by_the_update(references: dict[str, Reference]) -> None:
    r = references["ctrl-point"]
    d = r.data
    sub = DirectSubproblem(r.spec, r.scaling)
    sub.recorder = []
    sub.update(d)
    assert len(sub.recorder) == 1 and np.array_equal(sub.recorder[0]["x0"], d.x0)


def test_fast_target_prediction_matches_the_predictor() -> None:
    J, d = np.array([1000.0, 2000.0, 1000.0]), np.array([0.0, 1.01, 0.0])
    q, w = np.array([-0.05, 0.0, 0.0, 0.99875]), np.array([0.0, 0.0349, 0.017453])
    t = np.array([3.0, 10.0, 250.0, 423.0])
    for frame in ("inertial", "lvlh"):
        a = predict_target(q, w, J, d, t, mean_motion=1e-3, attitude_frame=frame,
                           rtol=1e-10, atol=1e-12)
        b = predict_target_fast(q, w, J, d, t, mean_motion=1e-3, attitude_frame=frame,
                                rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(b.port_lvlh, a.port_lvlh, rtol=0.0, atol=1e-9)
        np.testing.assert_allclose(b.port_velocity_lvlh, a.port_velocity_lvlh, atol=1e-11)
        np.testing.assert_allclose(b.quaternion, a.quaternion, atol=1e-9)
        np.testing.assert_allclose(b.rate_body, a.rate_body, atol=1e-11)


def test_interval_means_keep_the_impulse_of_a_held_signal() -> None:
    t_old = np.array([0.0, 2.0, 6.0, 6.0, 10.0])
    u = np.array([[1.0, 0.0], [3.0, 1.0], [9.0, 9.0], [-1.0, 2.0]])  # third: zero length
    t_new = np.array([2.0, 4.0, 8.0, 8.0, 12.0])
    out = interval_means(t_old, u, t_new)
    np.testing.assert_allclose(out[0], [3.0, 1.0])  # inside one old interval
    np.testing.assert_allclose(out[1], [(3.0 * 2 - 1.0 * 2) / 4, (1.0 * 2 + 2.0 * 2) / 4])
    np.testing.assert_allclose(out[2], [-1.0, 2.0])  # zero length: the value held there
    np.testing.assert_allclose(out[3], [-1.0, 2.0])  # past the end: the last value held
    # the impulse over [2, 10] is that of the old signal
    h = np.diff(t_new)
    old_impulse = np.sum(u[1:] * np.diff(t_old)[1:, None], axis=0)
    np.testing.assert_allclose(np.sum(out[:3] * h[:3, None], axis=0) + out[3] * 2.0,
                               old_impulse)


def test_osqp_rescue_budget_finishes_a_capped_solve(references: dict[str, Reference]) -> None:
    """A solve cut by ``max_iter`` with residuals above ``accept_residual`` fails; with a
    rescue budget ADMM goes on from its iterate and reaches the accurate solution."""
    r = references["ctrl-point"]
    capped = replace(OSQP_TIGHT, max_iter=5, accept_residual=1e-9)
    sub = DirectSubproblem(r.spec, r.scaling)
    sub.update(r.data)
    with pytest.raises(SubproblemError):
        sub.solve(capped)
    rescued = DirectSubproblem(r.spec, r.scaling)
    rescued.update(r.data)
    sol = rescued.solve(replace(capped, max_iter_rescue=20000))
    assert sol.iterations > 5
    _assert_same(sol, r.solution(cones=False), atol=1e-5)
    with pytest.raises(ValueError):
        SolverSettings(name="osqp", max_iter_rescue=-1)
