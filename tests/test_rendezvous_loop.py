"""Closed-loop 3-DOF rendezvous (Bevilacqua et al. 2008) against the nonlinear truth plant.

The full case 1 (3025 s, 303 steps of 10 s, ~7 s) checks the issue's acceptance: arrival
within 1 cm and 1 mm/s of the required final state, delta-v within 5 % of the open-loop
optimum of the same cost and tf.  ``tests/data/short_rendezvous.toml`` (the same boundary
conditions in 800 s, 80 steps, ~2 s) covers navigation noise, fallbacks and the grid.

Measured (Clarabel, N_h = 60): case 1 fuel, perfect navigation: 2e-6 m, 9e-9 m/s, delta-v
ratio 1.0000; short case with noise (1 mm, 0.01 mm/s per axis): 1.7e-3 m, 1.4e-5 m/s, ratio
1.013.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mpc_docking import load_scenario
from mpc_docking.control.base import RecedingHorizonController
from mpc_docking.control.docking import MpcController
from mpc_docking.control.rendezvous import RendezvousController
from mpc_docking.errors import MpcDockingError
from mpc_docking.guidance.rendezvous import RendezvousError, RendezvousPlanner, paper_table2
from mpc_docking.jobs.rendezvous import fixed_final_time
from mpc_docking.opt.direct import DirectSubproblem
from mpc_docking.opt.problem import SubproblemError
from mpc_docking.sim.rendezvous_loop import RendezvousRunResult, run_rendezvous_closed_loop

ROOT = Path(__file__).resolve().parents[1]
CASE1 = ROOT / "scenarios" / "bevilacqua2008_case1.toml"
SHORT = ROOT / "tests" / "data" / "short_rendezvous.toml"
TF_SHORT = 800.0
POS_TOL_M, VEL_TOL_MPS = 0.01, 0.001  # the arrival targets (and the capture tolerances)


def _open_loop_dv(path: Path, tf: float, cost: str) -> float:
    sc = load_scenario(path)
    n = math.ceil(tf / sc.mpc.control_period_s - 1e-9)
    return RendezvousPlanner(sc, n, dpp=False).solve_fixed_tf(tf, cost).delta_v_mps  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def case1() -> RendezvousRunResult:
    sc = load_scenario(CASE1)
    tf, source = fixed_final_time(sc)
    assert source == "paper" and tf == 3025.0
    return run_rendezvous_closed_loop(sc, tf=tf, cost="fuel")


@pytest.mark.slow
def test_full_case_arrives_within_tolerance_and_near_the_open_loop_optimum(
        case1: RendezvousRunResult) -> None:
    s = case1.summary
    assert s.status == "captured", s.reason
    assert s.reason.startswith("final errors") and "within the tolerances" in s.reason
    assert s.t_end_s == pytest.approx(3025.0, abs=1e-9)
    assert s.steps == 303  # 302 periods of 10 s and a last one of 5 s
    assert case1.log["dt"][-1] == pytest.approx(5.0)
    assert s.final_position_error_m <= POS_TOL_M and s.final_velocity_error_mps <= VEL_TOL_MPS
    # measured 2e-6 m and 9e-9 m/s: far inside, the model error of HCW at 72 m is tiny
    assert s.final_position_error_m <= 1e-4 and s.final_velocity_error_mps <= 1e-6
    ol = _open_loop_dv(CASE1, 3025.0, "fuel")
    assert s.delta_v_mps <= 1.05 * ol
    assert s.delta_v_mps >= 0.99 * ol  # a closed loop cannot beat the optimum by much
    assert s.fallbacks == 0 and s.clipped_steps == 0
    assert s.max_accel_mps2 <= 0.0138 * (1.0 + 1e-12)
    # the paper's Table 2 reports 0.5 m/s for this case (its restricted trajectory family)
    assert s.delta_v_mps < paper_table2()[0].delta_v_mps


def test_controller_is_a_configuration_of_the_planner() -> None:
    """Same receding-horizon machinery as the dof-6 MPC, same subproblem as the planner."""
    sc = load_scenario(SHORT)
    ctrl = RendezvousController(sc, tf=TF_SHORT, cost="fuel")
    assert isinstance(ctrl, RecedingHorizonController)
    assert issubclass(MpcController, RecedingHorizonController)
    assert isinstance(ctrl.planner, RendezvousPlanner)
    spec = ctrl.planner.subproblem("fuel").spec
    assert (spec.attitude, spec.thrust_box, spec.keepout, spec.terminal, spec.thrust_cost) == (
        False, "lvlh", False, "state", "l2")
    assert spec.n_intervals == ctrl.settings.horizon_intervals
    assert ctrl.settings.control_period_s == sc.mpc.control_period_s == 10.0
    assert ctrl.settings.time_budget_s == sc.mpc.time_budget_s


def test_horizon_grid_is_on_the_control_instants_and_shrinks_to_tf() -> None:
    sc = load_scenario(SHORT)
    ctrl = RendezvousController(sc, tf=805.0, horizon_intervals=20)
    Ts = 10.0
    g = ctrl.grid(0.0)  # 81 periods left (the last of 5 s): move blocking
    assert g.shape == (21,) and g[0] == 0.0 and g[1] == Ts and g[-1] == 805.0
    assert np.all(np.diff(g) > 0.0)
    np.testing.assert_allclose(np.mod(g[:-1], Ts), 0.0)  # nodes are control instants
    g = ctrl.grid(700.0)  # 11 periods left: the instants, padded at tf
    np.testing.assert_allclose(g[:12], [*np.arange(700.0, 801.0, Ts), 805.0])
    np.testing.assert_array_equal(g[12:], 805.0)
    g = ctrl.grid(800.0)  # the last, shortened period
    assert g[1] - g[0] == pytest.approx(5.0) and np.all(g[1:] == 805.0)
    with pytest.raises(MpcDockingError, match="no time left"):
        ctrl.grid(805.0)


@pytest.mark.slow
def test_navigation_noise_is_deterministic_under_the_seed_and_arrives() -> None:
    sc = load_scenario(SHORT)
    assert sc.navigation.position_sigma_m == 0.001
    a = run_rendezvous_closed_loop(sc, tf=TF_SHORT, navigation_noise=True)
    b = run_rendezvous_closed_loop(sc, tf=TF_SHORT, navigation_noise=True)
    for key in ("rho", "rho_est", "rho_dot_est", "force_lvlh_cmd", "accel_lvlh"):
        np.testing.assert_array_equal(a.log[key], b.log[key])
    s = a.summary
    assert s.status == "captured", s.reason
    assert s.navigation_noise
    assert s.final_position_error_m <= POS_TOL_M and s.final_velocity_error_mps <= VEL_TOL_MPS
    # the noise is really there: the estimates at each step's start differ from the truth
    truth = np.vstack([sc.servicer.position_lvlh_m, a.log["rho"][:-1]])
    assert np.max(np.abs(a.log["rho_est"] - truth)) > 1e-4
    assert s.delta_v_mps <= 1.05 * _open_loop_dv(SHORT, TF_SHORT, "fuel")


def test_perfect_navigation_energy_cost_matches_the_open_loop() -> None:
    r = run_rendezvous_closed_loop(load_scenario(SHORT), tf=TF_SHORT, cost="energy")
    s = r.summary
    assert s.status == "captured" and s.cost == "energy"
    assert s.delta_v_mps == pytest.approx(_open_loop_dv(SHORT, TF_SHORT, "energy"), rel=0.01)
    assert np.all(r.log["scp_iterations"] == 1)  # one convex solve per step


def test_osqp_on_the_l1_fuel_lp_is_capped_per_step_and_arrives() -> None:
    """ADMM needs up to 1e5 iterations on the fuel_l1 LP (the planner allows them); a
    control step gets RENDEZVOUS_MPC_OSQP_MAX_ITER (a capped solve with small residuals is
    used, the next step re-solves from the truth).  Uncapped, case 1 took over 14 min."""
    from mpc_docking.control.rendezvous import RENDEZVOUS_MPC_OSQP_MAX_ITER

    sc = load_scenario(SHORT)
    ctrl = RendezvousController(sc, tf=TF_SHORT, cost="fuel_l1", solver="osqp")
    assert ctrl.solver.max_iter == RENDEZVOUS_MPC_OSQP_MAX_ITER < 100_000
    assert RendezvousPlanner(sc, solver="osqp").settings.max_iter == 100_000  # the planner's
    r = run_rendezvous_closed_loop(sc, tf=TF_SHORT, cost="fuel_l1", solver="osqp")
    s = r.summary
    assert s.status == "captured", s.reason
    assert s.final_position_error_m <= POS_TOL_M and s.final_velocity_error_mps <= VEL_TOL_MPS
    assert s.delta_v_mps <= 1.05 * _open_loop_dv(SHORT, TF_SHORT, "fuel_l1")


def test_solver_failures_fall_back_to_the_shifted_plan(monkeypatch: pytest.MonkeyPatch) -> None:
    original = DirectSubproblem.solve
    calls = {"n": 0}

    def flaky(self: DirectSubproblem, settings: object) -> object:
        calls["n"] += 1
        if 10 <= calls["n"] < 14:  # four whole control steps fail
            raise SubproblemError("injected failure")
        return original(self, settings)  # type: ignore[arg-type]

    monkeypatch.setattr(DirectSubproblem, "solve", flaky)
    r = run_rendezvous_closed_loop(load_scenario(SHORT), tf=TF_SHORT)
    s = r.summary
    assert s.fallbacks == 4
    reasons = [str(x) for x in r.log["reason"] if str(x)]
    assert len(reasons) == 4 and all(x.startswith("solver: injected") for x in reasons)
    assert s.status == "captured", s.reason


def test_rejects_bad_configurations() -> None:
    sc = load_scenario(SHORT)
    with pytest.raises(RendezvousError, match="second-order-cone"):
        RendezvousController(sc, tf=TF_SHORT, cost="fuel", solver="osqp")
    with pytest.raises(MpcDockingError, match="dof-3"):
        run_rendezvous_closed_loop(load_scenario(ROOT / "tests" / "data" / "short_docking.toml"),
                                   tf=100.0)
    with pytest.raises(ValueError, match="horizon_intervals"):
        RendezvousController(sc, tf=TF_SHORT, horizon_intervals=1)
