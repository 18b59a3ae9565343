"""Independent NLP cross-check (CasADi + IPOPT) of the SCP planner on the same discretization.

Acceptance (problem P1): the planner's cost must be within 0.5 % of the best local optimum an
independent NLP solver finds near it -- here the best of IPOPT started from the planner's own
fly-around guess and IPOPT started from the planner's solution.
"""

from __future__ import annotations

import importlib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("casadi")

from mpc_docking import load_scenario
from mpc_docking.guidance.docking import docking_model
from mpc_docking.guidance.nlp import (
    CasadiUnavailableError,
    NlpResult,
    casadi_available,
    docking_violation,
    solve_docking_nlp,
)
from mpc_docking.guidance.planner import Plan, Planner, fly_around_guess
from mpc_docking.opt.discretization import rollout_attitude
from mpc_docking.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]
N, TF = 50, 420.0
GAP_LIMIT = 5e-3
"""P1: the SCP cost may exceed the best NLP local optimum by at most 0.5 %."""


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return load_scenario(ROOT / "scenarios" / "michael2013_tumbling.toml")


@pytest.fixture(scope="module")
def nlp_guess(scenario: Scenario) -> NlpResult:
    return solve_docking_nlp(scenario, N, TF)


@pytest.fixture(scope="module")
def plan(scenario: Scenario) -> Plan:
    return Planner(scenario, N, "clarabel").plan_fixed_tf(TF)


@pytest.fixture(scope="module")
def nlp_from_plan(scenario: Scenario, plan: Plan) -> NlpResult:
    return solve_docking_nlp(scenario, N, TF, plan.trajectory, warm_start=True)


def test_casadi_available() -> None:
    assert casadi_available()


def test_missing_casadi_raises_clear_error(
    scenario: Scenario, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = importlib.import_module

    def fake(name: str, package: str | None = None) -> object:
        if name == "casadi":
            raise ImportError("No module named 'casadi'")
        return real(name, package)

    monkeypatch.setattr(importlib, "import_module", fake)
    with pytest.raises(CasadiUnavailableError, match="casadi"):
        solve_docking_nlp(scenario, 4, TF)


def test_rejects_bad_inputs(scenario: Scenario) -> None:
    guess = fly_around_guess(docking_model(scenario), 6, TF)
    with pytest.raises(ValueError, match="do not match"):
        solve_docking_nlp(scenario, 5, TF, guess)
    with pytest.raises(ValueError, match="attitude"):
        solve_docking_nlp(scenario, 6, TF, replace(guess, m=None))
    with pytest.raises(ValueError, match="6-DOF"):
        solve_docking_nlp(load_scenario(ROOT / "scenarios" / "bevilacqua2008_case1.toml"), 6, TF)


def test_violation_detects_the_infeasible_guess(scenario: Scenario) -> None:
    model = docking_model(scenario)
    viol = docking_violation(model, N, TF, fly_around_guess(model, N, TF))
    assert viol.translation > 1e-3 and viol.attitude > 1e-6
    assert viol.max == max(viol.translation, viol.attitude, viol.terminal_position,
                           viol.terminal_velocity, viol.initial, viol.thrust_box,
                           viol.torque_box, viol.keepout)


def test_ipopt_from_guess_solves_the_planner_discretization(
    scenario: Scenario, nlp_guess: NlpResult
) -> None:
    r = nlp_guess
    assert r.success and r.status == "Solve_Succeeded", r.status
    assert r.max_violation < 1e-8
    assert 0 < r.iterations < 3000
    assert 0.0 < r.solve_time_s <= r.wall_time_s
    model = docking_model(scenario)
    tr = r.trajectory
    assert tr.xa is not None and tr.m is not None
    # the NLP's attitude nodes are the planner's single-shooting rollout of its torques
    xa = rollout_attitude(model.xa0_servicer, tr.m, TF / N, model.inertia_servicer)
    np.testing.assert_allclose(tr.xa, xa, rtol=0.0, atol=1e-8)
    assert np.max(np.abs(tr.m)) <= model.max_torque_Nm
    dt = TF / N
    assert r.cost == pytest.approx(dt * np.sum(tr.v**2) + dt * np.sum(tr.m**2), rel=1e-12)
    assert r.cost == pytest.approx(model.mu_v * r.cost_thrust + model.mu_m * r.cost_torque)


def test_scp_cost_within_half_percent_of_best_nlp_optimum(
    plan: Plan, nlp_guess: NlpResult, nlp_from_plan: NlpResult, scenario: Scenario
) -> None:
    assert plan.scp.converged
    assert docking_violation(docking_model(scenario), N, TF, plan.trajectory).max < 1e-8
    assert nlp_guess.success and nlp_from_plan.success
    best = min(nlp_guess.cost, nlp_from_plan.cost)
    gap = (plan.cost - best) / best
    print(f"\nSCP cost {plan.cost:.10f}, best IPOPT {best:.10f}, relative gap {gap:.3e}")
    assert gap <= GAP_LIMIT


def test_ipopt_from_scp_solution_converges_fast_to_the_same_optimum(
    plan: Plan, nlp_guess: NlpResult, nlp_from_plan: NlpResult
) -> None:
    r = nlp_from_plan
    assert r.success and r.max_violation < 1e-8
    assert r.iterations <= 15, r.iterations
    # nearly the same cost as the planner (a clearly lower one would be a real finding) ...
    assert abs(r.cost - plan.cost) / plan.cost < 1e-3
    # ... and both IPOPT starts reach one and the same local optimum
    assert r.cost == pytest.approx(nlp_guess.cost, rel=1e-9)
    assert r.trajectory.m is not None and nlp_guess.trajectory.m is not None
    np.testing.assert_allclose(r.trajectory.m, nlp_guess.trajectory.m, atol=1e-6)


def test_inertial_attitude_frame_small_grid() -> None:
    # the transport term of the rotating LVLH frame (attitude_frame = "inertial")
    sc = load_scenario(ROOT / "scenarios" / "tumbling_target.toml")
    r = solve_docking_nlp(sc, 12, TF)
    assert r.success, r.status
    assert r.max_violation < 1e-8
