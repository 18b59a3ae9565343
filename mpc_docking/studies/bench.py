"""Benchmarks: wall-clock medians and ratios, printed as plain-text tables.

Speed is measured here, never in unit tests.  Every benchmark reports the median over
``runs`` repetitions (first, compiling call reported apart) on this machine, beside the
reference it is compared with:

* ``plan``: the open-loop planner at fixed tf for N = 50, 210, 420 (a row per solver, default
  the planner's, :data:`~mpc_docking.opt.solvers.POINT_PLAN_SOLVER`) against the seed paper's
  Table 2 (OCPID-DAE1 SQP, 2013 hardware) and CasADi/IPOPT on the same discretization in the
  same run (skipped when CasADi is not installed), plus the global tf search at N = 210;
* ``run``: the closed-loop MPC on the default scenario per solver: per-step controller time
  (median, p95) beside the control period, the share of a step spent outside its convex
  solves (:func:`outside_solver_share`), and the whole run's wall time;
* ``rendezvous``: the 3-DOF cases of the second seed, ours beside its Table 2, and the
  closed loop of each case (per cost, with and without navigation noise): final errors,
  delta-v against the open-loop optimum, controller wall time per step against Ts.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from mpc_docking.guidance.plan_summary import PAPER_TABLE2_S
from mpc_docking.opt.solvers import POINT_PLAN_SOLVER, SOLVERS, SolverName
from mpc_docking.scenario import Scenario, load_scenario

if TYPE_CHECKING:
    from mpc_docking.control.base import ControlStep
    from mpc_docking.guidance.planner import Plan

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_PLAN_SCENARIO = ROOT / "scenarios" / "michael2013_tumbling.toml"
DEFAULT_RUN_SCENARIO = ROOT / "scenarios" / "tumbling_target.toml"
RENDEZVOUS_SCENARIOS = tuple(ROOT / "scenarios" / f"bevilacqua2008_case{i}.toml" for i in (1, 2, 3))


def _timed(fn: Callable[[], object], runs: int) -> tuple[float, list[float]]:
    """Wall time of a first call and of ``runs`` further calls, s."""
    t0 = time.perf_counter()
    fn()
    first = time.perf_counter() - t0
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return first, times


def bench_plan(
    scenario: Scenario | None = None,
    *,
    grids: Sequence[int] = (50, 210, 420),
    runs: int = 3,
    solvers: Sequence[SolverName] = (POINT_PLAN_SOLVER,),
    tf: float = 420.0,
    ipopt: bool = True,
    search: bool = True,
) -> str:
    """Planner timings against the paper's Table 2 and IPOPT (see the module docstring):
    for each grid, a row per solver, then IPOPT once; the ratios are to that IPOPT median."""
    from mpc_docking.guidance.nlp import NlpResult, casadi_available, solve_docking_nlp
    from mpc_docking.guidance.planner import Planner

    sc = scenario or load_scenario(DEFAULT_PLAN_SCENARIO)
    use_ipopt = ipopt and casadi_available()
    lines = [
        f"bench plan: {sc.name}, tf = {tf:g} s fixed, solver(s) {', '.join(solvers)}, median "
        f"of {runs} runs",
        f"{'N':>5} {'solver':>9} {'first [s]':>10} {'median [s]':>11} {'iters':>6} "
        f"{'cost':>10} {'paper [s]':>10} {'paper/ours':>11} {'IPOPT [s]':>10} "
        f"{'IPOPT cost':>11} {'IPOPT/ours':>11}",
    ]
    for n in grids:
        rows: list[tuple[SolverName, float, float, Plan]] = []
        for solver in solvers:
            t0 = time.perf_counter()
            planner = Planner(sc, n, solver)
            build = time.perf_counter() - t0
            plans: list[Plan] = []

            def solve(p: Planner = planner, out: list[Plan] = plans) -> None:
                out.append(p.plan_fixed_tf(tf))

            first, times = _timed(solve, runs)
            rows.append((solver, first + build, statistics.median(times), plans[-1]))
        ip_med: float | None = None
        ip_cost = ""
        if use_ipopt:
            res: list[NlpResult] = []

            def nlp(n: int = n, out: list[NlpResult] = res) -> None:
                out.append(solve_docking_nlp(sc, n, tf))

            _f, ip_times = _timed(nlp, runs)
            ip_med, ip_cost = statistics.median(ip_times), f"{res[-1].cost:11.6f}"
        paper = PAPER_TABLE2_S.get(n)
        for solver, first, med, plan in rows:
            ratio = f"{paper / med:11.0f}" if paper else f"{'-':>11}"
            ip = (f"{ip_med:10.3f} {ip_cost} {ip_med / med:11.2f}" if ip_med is not None
                  else f"{'-':>10} {'-':>11} {'-':>11}")
            lines.append(
                f"{n:5d} {solver:>9} {first:10.3f} {med:11.3f} {_iterations(plan):>6} "
                f"{plan.cost:10.6f} {paper if paper else '-':>10} {ratio} {ip}")
    if not use_ipopt:
        lines.append("IPOPT: skipped (" + ("--no-ipopt" if not ipopt
                                           else "casadi not installed; pip install casadi")
                     + ")")
    lines.append("first = problem build + compile + first solve; median = re-solves with the "
                 "problem built (fly-around guess each time); IPOPT/ours: IPOPT's median over "
                 "the solver's, measured in this run")
    if search:
        for solver in solvers:
            planner = Planner(sc, 210, solver)
            t0 = time.perf_counter()
            best, found = planner.search_tf(sc.maneuver.tf_min_s, sc.maneuver.tf_max_s)
            lines.append(
                f"global tf search ({solver}), N = 210 (sweep and refinement on N = 50): "
                f"{time.perf_counter() - t0:.2f} s, {len(found.tf_s)} fixed-tf solves, "
                f"tf* = {best.tf_s:.2f} s, J* = {best.cost:.6f}"
            )
    return "\n".join(lines)


def _iterations(plan: Plan) -> str:
    """SCP iterations, ``coarse+fine`` for a coarse-to-fine plan."""
    its = str(plan.scp.iterations)
    return its if plan.coarse is None else f"{plan.coarse.scp.iterations}+{its}"


STEP_P95_GOAL_MS = 20.0
"""Issue 4's goals on the 2-core development machine: per-step p95 and whole-run wall time."""
RUN_WALL_GOAL_S = 10.0


def bench_run(
    scenario: Scenario | None = None,
    *,
    solvers: Sequence[SolverName] = SOLVERS,
) -> str:
    """Closed-loop timings per solver on the default scenario (see the module docstring)."""
    from mpc_docking.jobs.run import execute_run

    sc = scenario or load_scenario(DEFAULT_RUN_SCENARIO)
    lines = [
        f"bench run: {sc.name}, control period {sc.mpc.control_period_s * 1e3:.0f} ms, "
        f"{sc.mpc.scp_iterations} SCP iteration(s) per step; goals: step p95 <= "
        f"{STEP_P95_GOAL_MS:g} ms, wall <= {RUN_WALL_GOAL_S:g} s",
        f"{'solver':>9} {'status':>9} {'steps':>6} {'step med':>9} {'step p95':>9} "
        f"{'step max':>9} {'solve med':>10} {'solve p95':>10} {'p95/Ts [%]':>11} "
        f"{'outside [%]':>12} {'wall [s]':>9} {'fallbacks':>10} {'|e_p| [m]':>10} "
        f"{'|e_v| [m/s]':>11} {'min sep [m]':>12} {'cost':>9}",
    ]
    for solver in solvers:
        run = execute_run(sc, solver=solver)
        s = run.summary
        lines.append(
            f"{solver:>9} {s.status:>9} {s.steps:6d} {s.step_time_median_ms:9.1f} "
            f"{s.step_time_p95_ms:9.1f} {s.step_time_max_ms:9.1f} "
            f"{s.solve_time_median_ms:10.1f} {s.solve_time_p95_ms:10.1f} "
            f"{100 * s.step_time_p95_ms / (1e3 * s.control_period_s):11.2f} "
            f"{outside_solver_share(run.steps):12.1f} "
            f"{s.wall_time_s:9.2f} {s.fallbacks:10d} {s.docking_position_error_m:10.2e} "
            f"{s.docking_velocity_error_mps:11.2e} {s.min_separation_m:12.6f} {s.cost:9.6f}"
        )
    lines.append("times in ms; step = whole controller call (target prediction, linearization, "
                 "QP assembly, solver, projection); solve = the convex solves of the step (QP "
                 "assembly and solver, measured outside the solver); outside = the median "
                 "over the steps of the step's share spent outside its solves")
    return "\n".join(lines)


def outside_solver_share(steps: Sequence[ControlStep]) -> float:
    """Median over ``steps`` of ``100 (step time - solve time) / step time``: the share of
    a control step spent outside its convex solves (target prediction, linearization,
    projection, the SCP's bookkeeping), %; NaN without a timed step."""
    shares = [100.0 * (st.step_time_s - st.solve_time_s) / st.step_time_s
              for st in steps if st.step_time_s > 0.0]
    return statistics.median(shares) if shares else float("nan")


def bench_rendezvous(
    *, n_intervals: int = 300, fuel_n_intervals: int = 600,
    closed_loop_costs: Sequence[str] = ("fuel", "time_fuel"),
    noise: Sequence[bool] = (False, True), solver: SolverName = "clarabel",
) -> str:
    """The second seed's Table 2 beside ours and the fuel optimum at the paper's tf, then
    the closed loop (:func:`~mpc_docking.jobs.rendezvous.execute_rendezvous_run`) of every
    case per cost and navigation setting (``closed_loop_costs=()`` skips it)."""
    from mpc_docking.guidance.rendezvous import format_rendezvous_table, rendezvous_table

    scenarios = [load_scenario(p) for p in RENDEZVOUS_SCENARIOS]
    rows = rendezvous_table(scenarios, n_intervals=n_intervals, fuel_n_intervals=fuel_n_intervals)
    out = f"bench rendezvous: N = {n_intervals}, fuel optimum on N = {fuel_n_intervals}\n" + (
        format_rendezvous_table(rows))
    if closed_loop_costs:
        out += "\n\n" + bench_rendezvous_closed_loop(scenarios, costs=closed_loop_costs,
                                                     noise=noise, solver=solver)
    return out


def bench_rendezvous_closed_loop(
    scenarios: Sequence[Scenario] | None = None, *,
    costs: Sequence[str] = ("fuel", "time_fuel"), noise: Sequence[bool] = (False, True),
    solver: SolverName = "clarabel",
) -> str:
    """Closed-loop rendezvous per case, cost and navigation: final errors, delta-v against
    the open-loop optimum of the same cost and tf, controller wall time per step."""
    from mpc_docking.jobs.rendezvous import execute_rendezvous_run

    scs = list(scenarios) if scenarios is not None else [
        load_scenario(p) for p in RENDEZVOUS_SCENARIOS]
    lines = [
        f"closed loop ({solver}, truth plant, tf fixed: the paper's tf of the case), one "
        "convex solve per step",
        f"{'scenario':<21}{'cost':>10}{'noise':>6}{'status':>9}{'|dr| m':>10}{'|dv| m/s':>10}"
        f"{'dV CL':>9}{'dV OL':>9}{'CL/OL':>7}{'step med ms':>12}{'p95 ms':>8}{'p95 %Ts':>8}"
        f"{'sum %tf':>8}{'fallb.':>7}{'wall s':>7}",
    ]
    for sc in scs:
        for cost in costs:
            for nz in noise:
                o = execute_rendezvous_run(sc, cost=cost, solver=solver, navigation_noise=nz)
                s = o.result.summary
                lines.append(
                    f"{sc.name:<21}{cost:>10}{'on' if nz else 'off':>6}{s.status:>9}"
                    f"{s.final_position_error_m:>10.2e}{s.final_velocity_error_mps:>10.2e}"
                    f"{s.delta_v_mps:>9.4f}{o.open_loop.delta_v_mps:>9.4f}"
                    f"{o.delta_v_ratio:>7.3f}{s.step_time_median_ms:>12.1f}"
                    f"{s.step_time_p95_ms:>8.1f}{s.step_time_p95_pct_of_period:>8.3f}"
                    f"{s.compute_pct_of_tf:>8.4f}{s.fallbacks:>7d}{s.wall_time_s:>7.1f}")
    lines.append("CL = closed loop (truth plant), OL = open-loop optimum of the same cost at the "
                 "same tf on ceil(tf / Ts) intervals; step = whole controller call (cvxpy "
                 "parameter handling and solve); sum %tf = all step times in % of tf (the "
                 "paper's DMRP: 2.9 %)")
    return "\n".join(lines)
