"""Open-loop 3-DOF rendezvous (Bevilacqua et al. 2008): optimality, feasibility, solvers.

Every optimum is checked against something it must beat or equal: the other costs' optima
at the same tf (each optimum is best in its own metric among feasible plans), independent
formulations (a condensed LP solved by HiGHS, a condensed SOCP, the closed-form
unconstrained minimum-energy control), a refined grid (the N-interval optimum is feasible
on 2N intervals), and the structure of LP vertices.  Feasibility is checked on the plans'
controls: the thrust box, and the continuous HCW re-simulated under the ZOH controls.

Measured on these grids (N = 60..200, Clarabel, eps 1e-8): terminal slack < 1e-12 m,
re-simulated final errors < 3e-9 m and < 4e-12 m/s, box overshoot < 1e-10 relative.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest
from scipy.optimize import linprog

from mpc_docking import Scenario, load_scenario
from mpc_docking.guidance.rendezvous import (
    RENDEZVOUS_COSTS,
    RendezvousCost,
    RendezvousError,
    RendezvousPlan,
    RendezvousPlanner,
    RendezvousProblem,
    format_grid_convergence,
    format_rendezvous_table,
    fuel_grid_convergence,
    min_energy_control,
    paper_table2,
    rendezvous_scaling,
    rendezvous_table,
    simulate_zoh,
)
from mpc_docking.models.hcw import hcw_discrete

ROOT = Path(__file__).resolve().parents[1]
CASES = ("bevilacqua2008_case1", "bevilacqua2008_case2", "bevilacqua2008_case3")
PAPER_TF = {r.scenario: r.tf_s for r in paper_table2()}
N_MAIN = 120
UMAX = 0.0138  # Bevilacqua et al. (2008), Table 1: per-axis acceleration bound, m/s^2

# Feasibility tolerances (module docstring: measured values are 100-1000 times smaller).
BOX_RTOL = 1e-7
POS_TOL_M = 1e-7
VEL_TOL_MPS = 1e-10
# Clarabel's gap tolerance is 1e-8 on an objective normalized to ~1: optima compare to 1e-7.
OPT_RTOL = 1e-7


def _scenario(name: str) -> Scenario:
    return load_scenario(ROOT / "scenarios" / f"{name}.toml")


@pytest.fixture(scope="module")
def planners() -> dict[str, RendezvousPlanner]:
    return {name: RendezvousPlanner(_scenario(name), N_MAIN) for name in CASES}


@pytest.fixture(scope="module")
def optima(planners: dict[str, RendezvousPlanner]) -> dict[tuple[str, str], RendezvousPlan]:
    """Every cost's optimum at the paper's tf (time_fuel with the scenario's w, tf fixed)."""
    return {(name, cost): pl.solve_fixed_tf(PAPER_TF[name], cost)
            for name, pl in planners.items() for cost in RENDEZVOUS_COSTS}


def _assert_feasible(p: RendezvousPlan) -> None:
    assert p.status == "optimal"
    assert p.feasible
    assert np.max(np.abs(p.u)) <= UMAX * (1.0 + BOX_RTOL)
    assert p.max_violation_pct <= 100.0 * BOX_RTOL
    assert p.final_position_error_m <= POS_TOL_M
    assert p.final_velocity_error_mps <= VEL_TOL_MPS


def _condensed(name: str, n: int, tf: float) -> tuple[np.ndarray, np.ndarray, float]:
    """``G`` (6, 3N) and ``delta`` with ``x_N - Phi x0 = G u``, rows scaled to order one."""
    pb = RendezvousProblem.from_scenario(_scenario(name))
    Ad, Bd = hcw_discrete(pb.mean_motion_radps, 1.0, tf / n)
    s = rendezvous_scaling(pb).translation
    cols: list[np.ndarray] = []
    P = np.eye(6)
    for _ in range(n):
        cols.insert(0, P @ Bd)
        P = P @ Ad
    G = np.hstack(cols) / s[:, None]
    return G, (pb.x_final - P @ pb.x0) / s, tf / n


# --------------------------------------------------------------------------------------
# structure and errors


@pytest.mark.parametrize("cost", RENDEZVOUS_COSTS)
def test_subproblems_keep_one_pattern(planners: dict[str, RendezvousPlanner],
                                      cost: RendezvousCost) -> None:
    # built once, then re-solves only update values in the fixed sparsity pattern
    pl = planners[CASES[0]]
    sub = pl.subproblem(cost)
    pl.solve_fixed_tf(3000.0, cost, verify=False)
    first = sub.last_problem
    pl.solve_fixed_tf(2500.0, cost, verify=False)
    assert first is not None and sub.last_problem is not None
    assert sub.last_problem.pattern is first.pattern


def test_osqp_rejects_the_fuel_socp() -> None:
    pl = RendezvousPlanner(_scenario(CASES[0]), 20, "osqp")
    with pytest.raises(RendezvousError, match=r"second-order-cone.*clarabel"):
        pl.solve_fixed_tf(3000.0, "fuel")


def test_rejects_a_6dof_scenario_and_bad_arguments() -> None:
    with pytest.raises(RendezvousError, match="dof = 6"):
        RendezvousPlanner(_scenario("michael2013_tumbling"))
    pl = RendezvousPlanner(_scenario(CASES[0]), 20)
    with pytest.raises(RendezvousError, match="tf must be positive"):
        pl.solve_fixed_tf(0.0)
    with pytest.raises(RendezvousError, match="weight_w"):
        pl.solve_fixed_tf(100.0, "time_fuel", weight_w=1.5)


def test_paper_table2_rows_carry_the_source() -> None:
    rows = {r.scenario: r for r in paper_table2()}
    # Bevilacqua et al. (2008), Table 2 with the text's labels (Sec. 7.1-7.3) and Sec. 7.4.
    assert (rows[CASES[0]].tf_s, rows[CASES[0]].delta_v_mps) == (3025.0, 0.5)
    assert (rows[CASES[1]].tf_s, rows[CASES[1]].max_violation_pct) == (1982.0, 5.9)
    assert rows[CASES[2]].optimal_delta_v_mps == 0.22
    assert all("Bevilacqua" in r.source and "Table 2" in r.source for r in rows.values())
    for name, r in rows.items():
        assert _scenario(name).maneuver.weight_w == r.weight_w


# --------------------------------------------------------------------------------------
# optimality


@pytest.mark.parametrize("name", CASES)
def test_every_optimum_is_feasible(optima: dict[tuple[str, str], RendezvousPlan],
                                   name: str) -> None:
    for cost in RENDEZVOUS_COSTS:
        _assert_feasible(optima[name, cost])


@pytest.mark.parametrize("name", CASES)
def test_each_optimum_is_best_in_its_own_metric(
    optima: dict[tuple[str, str], RendezvousPlan], name: str
) -> None:
    plans = [optima[name, c] for c in RENDEZVOUS_COSTS]
    fuel, l1, energy = optima[name, "fuel"], optima[name, "fuel_l1"], optima[name, "energy"]
    for p in plans:  # all are feasible at the same tf: none may beat an optimum in its metric
        assert fuel.delta_v_mps <= p.delta_v_mps * (1.0 + OPT_RTOL)
        assert l1.delta_v_l1_mps <= p.delta_v_l1_mps * (1.0 + OPT_RTOL)
        assert energy.energy_m2ps3 <= p.energy_m2ps3 * (1.0 + OPT_RTOL)
    # and the ordering is strict where the costs differ: fuel < energy in delta-v
    assert fuel.delta_v_mps < 0.9 * energy.delta_v_mps
    # ||u||_1 / sqrt(3) <= ||u||_2 <= ||u||_1 brackets the fuel optimum by the l1 optimum
    assert l1.delta_v_l1_mps / np.sqrt(3.0) <= fuel.delta_v_mps <= l1.delta_v_mps


@pytest.mark.parametrize("name", CASES)
def test_fuel_l1_optimum_matches_highs(optima: dict[tuple[str, str], RendezvousPlan],
                                       name: str) -> None:
    # Independent formulation and solver: the condensed LP (u = u+ - u-, 6 equality rows)
    # by HiGHS.  Both solve the same discretization: agreement to the solvers' tolerance.
    G, delta, dt = _condensed(name, N_MAIN, PAPER_TF[name])
    m = G.shape[1]
    res = linprog(np.full(2 * m, dt), A_eq=np.hstack([G, -G]), b_eq=delta,
                  bounds=[(0.0, UMAX)] * (2 * m), method="highs")
    assert res.status == 0
    assert optima[name, "fuel_l1"].cost_value == pytest.approx(res.fun, rel=1e-7)


@pytest.mark.parametrize("name", [CASES[0], CASES[2]])
def test_fuel_optimum_matches_a_condensed_socp(
    optima: dict[tuple[str, str], RendezvousPlan], name: str
) -> None:
    # Independent formulation (condensed, no slack, no scaling tricks) of the same SOCP.
    G, delta, dt = _condensed(name, N_MAIN, PAPER_TF[name])
    u = cp.Variable((N_MAIN, 3))
    prob = cp.Problem(cp.Minimize(dt * cp.sum(cp.norm(u, 2, axis=1))),
                      [G @ cp.reshape(u, (3 * N_MAIN,), order="C") == delta, cp.abs(u) <= UMAX])
    prob.solve(solver="CLARABEL", tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    assert optima[name, "fuel"].delta_v_mps == pytest.approx(prob.value, rel=1e-6)


@pytest.mark.parametrize("name", CASES)
def test_energy_optimum_is_the_closed_form_when_the_bound_is_inactive(
    planners: dict[str, RendezvousPlanner], optima: dict[tuple[str, str], RendezvousPlan],
    name: str,
) -> None:
    # At the paper's tf the energy optimum stays far inside the box (|u| < 0.03 u_max), so
    # it is the unconstrained minimum-energy control u = G^T W^-1 delta (Gramian formula).
    p, pl = optima[name, "energy"], planners[name]
    assert np.max(np.abs(p.u)) < 0.05 * UMAX
    Ad, Bd = hcw_discrete(pl.problem.mean_motion_radps, 1.0, p.tf_s / N_MAIN)
    u_ref = min_energy_control(np.repeat(Ad[None], N_MAIN, 0), np.repeat(Bd[None], N_MAIN, 0),
                               pl.problem.x0, pl.problem.x_final, np.full(N_MAIN, 1.0),
                               pl.scaling.translation)
    np.testing.assert_allclose(p.u, u_ref, rtol=0.0, atol=1e-6 * np.max(np.abs(u_ref)))


def test_refined_grid_never_costs_more_fuel() -> None:
    # The N-interval optimum, each interval split in two, is feasible on 2N intervals.
    sc = _scenario(CASES[2])
    tf = PAPER_TF[CASES[2]]
    coarse, fine = fuel_grid_convergence(sc, tf, (60, 120))
    assert fine.delta_v_mps <= coarse.delta_v_mps * (1.0 + OPT_RTOL)
    u2 = np.repeat(coarse.u, 2, axis=0)
    x = simulate_zoh(RendezvousProblem.from_scenario(sc).mean_motion_radps, coarse.x[0],
                     np.linspace(0.0, tf, 121), u2)
    assert np.linalg.norm(x[-1, :3] - coarse.x[-1, :3]) <= POS_TOL_M
    assert "change m/s" in format_grid_convergence([coarse, fine])


def test_larger_thrust_bound_never_costs_more_fuel() -> None:
    sc = _scenario(CASES[0])
    looser = dataclasses.replace(sc, servicer=dataclasses.replace(sc.servicer, max_thrust_N=0.05))
    tf = 900.0
    a = RendezvousPlanner(sc, 60).solve_fixed_tf(tf, "fuel")
    b = RendezvousPlanner(looser, 60).solve_fixed_tf(tf, "fuel")
    _assert_feasible(a)
    assert b.delta_v_mps <= a.delta_v_mps * (1.0 + OPT_RTOL)


@pytest.mark.parametrize("name", CASES)
def test_fuel_optima_are_bang_off_bang(optima: dict[tuple[str, str], RendezvousPlan],
                                       name: str) -> None:
    # LP vertex: at most as many components strictly between their bounds (0 and u_max) as
    # there are equality rows -- 6, or 4 for the in-plane cases whose z-problem is trivial.
    # The l2 optimum: |u_k|_inf is 0 or u_max except where the primer magnitude is exactly
    # 1, generically at most 6 intervals (6 multipliers).  Measured: 4-6 and 2-3.
    planar = _scenario(name).servicer.position_lvlh_m[2] == 0.0
    a = np.abs(optima[name, "fuel_l1"].u) / UMAX
    tol = 1e-6
    assert np.sum((a > tol) & (a < 1.0 - tol)) <= (4 if planar else 6)
    if planar:
        assert np.max(a[:, 2]) <= tol
    b = np.max(np.abs(optima[name, "fuel"].u), axis=1) / UMAX
    assert np.sum((b > tol) & (b < 1.0 - tol)) <= 6
    assert np.sum(b > tol) <= 0.1 * N_MAIN  # "mostly off"


@pytest.mark.parametrize("cost", ["fuel", "fuel_l1", "energy"])
def test_short_maneuver_saturates_the_box_and_respects_it(
    planners: dict[str, RendezvousPlanner], cost: RendezvousCost
) -> None:
    # At tf = 150 s (the minimum time is ~131 s) every optimum rides the thrust bound
    # (measured at N = 120: 21-97 saturated components): the box must hold there.
    p = planners[CASES[1]].solve_fixed_tf(150.0, cost)
    _assert_feasible(p)
    assert np.sum(np.abs(p.u) >= UMAX * (1.0 - 1e-6)) >= 10
    a, b = np.abs(p.u) / UMAX, np.max(np.abs(p.u), axis=1) / UMAX
    if cost == "fuel_l1":  # LP vertex (see test_fuel_optima_are_bang_off_bang)
        assert np.sum((a > 1e-6) & (a < 1.0 - 1e-6)) <= 4
    if cost == "fuel":  # measured: 2 intervals
        assert np.sum((b > 1e-6) & (b < 1.0 - 1e-6)) <= 6


def test_resimulation_matches_the_discrete_states(
    optima: dict[tuple[str, str], RendezvousPlan]
) -> None:
    # Exact ZOH discretization: the continuous HCW hits every planned node.
    p = optima[CASES[2], "fuel"]
    pb = RendezvousProblem.from_scenario(_scenario(CASES[2]))
    x = simulate_zoh(pb.mean_motion_radps, pb.x0, p.t, p.u)
    np.testing.assert_allclose(x[:, :3], p.x[:, :3], rtol=0.0, atol=POS_TOL_M)
    np.testing.assert_allclose(x[:, 3:], p.x[:, 3:], rtol=0.0, atol=VEL_TOL_MPS)


# --------------------------------------------------------------------------------------
# solvers


@pytest.mark.parametrize("name", CASES)
def test_osqp_and_clarabel_agree_on_the_energy_qp(name: str) -> None:
    # OSQP (polished) lands on the QP optimum: measured relative difference < 1e-12.
    c = RendezvousPlanner(_scenario(name), 100).solve_fixed_tf(PAPER_TF[name], "energy")
    o = RendezvousPlanner(_scenario(name), 100, "osqp").solve_fixed_tf(PAPER_TF[name], "energy")
    _assert_feasible(o)
    assert o.cost_value == pytest.approx(c.cost_value, rel=1e-9)
    np.testing.assert_allclose(o.u, c.u, rtol=0.0, atol=1e-7 * UMAX)


@pytest.mark.parametrize("name", CASES[:2])
def test_osqp_and_clarabel_agree_on_the_fuel_l1_lp(name: str) -> None:
    # ADMM on this LP needs ~1e4 iterations (and sometimes more than 1e5, e.g. case 3 at
    # N = 40): the comparison uses N = 60, where OSQP converged in 8-9e3 iterations and its
    # polished vertex equals Clarabel's to 1e-11 relative.
    c = RendezvousPlanner(_scenario(name), 60).solve_fixed_tf(PAPER_TF[name], "fuel_l1")
    o = RendezvousPlanner(_scenario(name), 60, "osqp").solve_fixed_tf(PAPER_TF[name], "fuel_l1")
    _assert_feasible(o)
    assert o.cost_value == pytest.approx(c.cost_value, rel=1e-7)
    np.testing.assert_allclose(o.u, c.u, rtol=0.0, atol=1e-5 * UMAX)


# --------------------------------------------------------------------------------------
# free final time (time_fuel, Bevilacqua Eq. 35)


def _j(pl: RendezvousPlanner, tf: float, w: float) -> float:
    return pl.solve_fixed_tf(tf, "time_fuel", weight_w=w, verify=False).cost_value


def test_time_fuel_search_on_the_scenario_bounds() -> None:
    # With Eq. (35) in SI units the time term dominates (0.1 tf vs 0.9 int ||u||^2 ~ 1e-4):
    # J is increasing on [600, 6000] s and the optimum is the lower bound.
    pl = RendezvousPlanner(_scenario(CASES[0]), 60)
    res = pl.search_tf(samples=8)
    tf = res.plan.tf_s
    _assert_feasible(res.plan)
    assert pl.problem.tf_min_s <= tf <= pl.problem.tf_max_s
    for other in np.clip(tf + np.linspace(-100.0, 100.0, 9), 600.0, 6000.0):
        assert res.plan.cost_value <= _j(pl, float(other), 0.9) * (1.0 + OPT_RTOL)
    assert res.local_minima == 0


def test_time_fuel_search_finds_an_interior_minimum() -> None:
    # w = 1 - 1e-5 balances the two terms: an interior optimum near 370 s.
    w = 1.0 - 1e-5
    pl = RendezvousPlanner(_scenario(CASES[0]), 60)
    res = pl.search_tf(150.0, 1000.0, weight_w=w, samples=10, xatol=0.1)
    tf = res.plan.tf_s
    assert 200.0 < tf < 900.0
    assert res.local_minima == 1
    for d in (-20.0, -5.0, -1.0, 1.0, 5.0, 20.0):
        assert res.plan.cost_value <= _j(pl, tf + d, w) * (1.0 + 1e-9)


def test_time_fuel_search_finds_the_minimum_time_when_time_dominates() -> None:
    # Below the minimum time the terminal state is unreachable (slack > 0); with w = 0.1
    # the search ends on that feasibility boundary (~131 s at N = 60..300).
    pl = RendezvousPlanner(_scenario(CASES[0]), 60)
    res = pl.search_tf(60.0, 600.0, weight_w=0.1, samples=10, xatol=0.05)
    tf = res.plan.tf_s
    _assert_feasible(res.plan)
    assert not pl.solve_fixed_tf(tf - 1.0, "time_fuel", weight_w=0.1, verify=False).feasible
    assert 120.0 < tf < 145.0
    # near minimum time the controls saturate on most intervals
    assert np.mean(np.max(np.abs(res.plan.u), axis=1) >= UMAX * (1 - 1e-6)) > 0.5


# --------------------------------------------------------------------------------------
# the comparison table


def test_rendezvous_table_pairs_ours_with_the_paper() -> None:
    rows = rendezvous_table([_scenario(CASES[2])], n_intervals=40, samples=5)
    (row,) = rows
    assert row.paper is not None and row.fuel_at_paper_tf is not None
    assert row.search is not None and row.ours.cost == "time_fuel"
    _assert_feasible(row.ours)
    _assert_feasible(row.fuel_at_paper_tf)
    assert row.fuel_at_paper_tf.tf_s == row.paper.tf_s
    # the fuel optimum beats the paper's quasi-optimal 0.52 m/s and its optimal 0.22 m/s
    assert row.fuel_at_paper_tf.delta_v_mps < 0.22
    text = format_rendezvous_table(rows)
    assert CASES[2] in text and "3033" in text
