"""The dof-3 ``plan`` and ``run`` jobs: 3-DOF rendezvous (Bevilacqua et al. 2008).

``mpc-docking plan`` and ``mpc-docking run`` dispatch here for ``dof = 3`` scenarios.

* :func:`execute_rendezvous_plan`: the open-loop optimum of one rendezvous cost
  (:class:`~mpc_docking.guidance.rendezvous.RendezvousPlanner`), verified by re-simulation, with the
  paper's Table 2 row and the fuel optimum at the paper's tf beside it;
  :func:`write_rendezvous_plan_outputs` writes ``summary.json``, ``trajectory.npz``,
  ``scenario.toml`` and ``report.pdf``.
* :func:`execute_rendezvous_run`: the closed loop
  (:func:`~mpc_docking.sim.rendezvous_loop.run_rendezvous_closed_loop`) against the truth plant,
  plus the open-loop optimum of the same cost at the same tf on the loop's control grid
  (the reference of the near-optimality figure ``delta_v_ratio``), the fuel optimum at
  that tf and at the paper's tf, and the paper's row; :func:`write_rendezvous_run_outputs`
  writes ``summary.json``, ``log.parquet`` (per-step columns), ``open_loop.npz`` (the
  open-loop reference as
  ``open_loop_*``), ``scenario.toml`` and ``report.pdf``.

Both writers render the report first and then write every file atomically: a failure
leaves no partial output.

Final time.  ``plan``: ``--tf``, else the scenario's ``tf_s``; else ``time_fuel`` searches
tf over ``[tf_min_s, tf_max_s]`` (its optimum is the minimum time, see
:mod:`mpc_docking.guidance.rendezvous`) and the other costs use the paper's tf of the case
(Table 2), else ``tf_max_s``.  ``run``: always a fixed final time, ``--tf``, else the scenario's
``tf_s``, else the paper's tf of the case, else ``tf_max_s`` (:func:`fixed_final_time`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal

import numpy as np

from mpc_docking.control.rendezvous import RENDEZVOUS_HORIZON_INTERVALS
from mpc_docking.errors import MpcDockingError
from mpc_docking.guidance.rendezvous import (
    RENDEZVOUS_COSTS,
    PaperResult,
    RendezvousCost,
    RendezvousError,
    RendezvousPlan,
    RendezvousPlanner,
    TfSearchResult,
    paper_table2,
)
from mpc_docking.opt.solvers import SolverName
from mpc_docking.scenario import Scenario
from mpc_docking.sim.rendezvous_loop import RendezvousRunResult, run_rendezvous_closed_loop
from mpc_docking.util.io import atomic_savez, atomic_write_bytes, write_json, write_log_parquet

TfSource = Literal["option", "scenario", "search", "paper", "tf_max"]
PLAN_TOLERANCES = {
    "final_position_error_m": 1e-6,
    "final_velocity_error_mps": 1e-7,
    "max_violation_pct": 1e-4,
}
"""Verification of a plan: re-simulated final errors and thrust-box excess (1e-6 relative)."""
SUMMARY_KINDS = ("rendezvous_plan", "rendezvous_run")
"""``kind`` of the summary.json files written here (the report dispatch reads it)."""


def paper_row(scenario: Scenario) -> PaperResult | None:
    """The paper's Table 2 row of a scenario (by name), if it is one of its cases."""
    return {r.scenario: r for r in paper_table2()}.get(scenario.name)


def fixed_final_time(scenario: Scenario, tf: float | None = None) -> tuple[float, TfSource]:
    """Final time of a fixed-time rendezvous (s) and where it comes from.

    ``tf`` if given, else the scenario's ``tf_s``, else the paper's tf of the case
    (Bevilacqua et al. 2008, Table 2), else the scenario's ``tf_max_s``.
    """
    if tf is not None:
        return float(tf), "option"
    if scenario.maneuver.tf_s is not None:
        return float(scenario.maneuver.tf_s), "scenario"
    ref = paper_row(scenario)
    if ref is not None:
        return ref.tf_s, "paper"
    return float(scenario.maneuver.tf_max_s), "tf_max"


def _check_cost(cost: str | None, scenario: Scenario) -> RendezvousCost:
    c = cost or scenario.maneuver.cost
    for known in RENDEZVOUS_COSTS:
        if c == known:
            return known
    raise RendezvousError(f"cost must be one of {', '.join(RENDEZVOUS_COSTS)}, not {c!r}")


@dataclass(frozen=True)
class FuelOptimum:
    """The fuel optimum (Eq. 38, Clarabel) at one final time, as written to summary.json."""

    tf_s: float
    n_intervals: int
    delta_v_mps: float
    max_violation_pct: float
    final_position_error_m: float
    final_velocity_error_mps: float
    solve_time_s: float
    status: str

    @classmethod
    def of(cls, plan: RendezvousPlan) -> FuelOptimum:
        return cls(plan.tf_s, plan.n_intervals, plan.delta_v_mps, plan.max_violation_pct,
                   plan.final_position_error_m, plan.final_velocity_error_mps,
                   plan.solve_time_s, plan.status)


def control_grid_intervals(scenario: Scenario, tf: float) -> int:
    """``ceil(tf / Ts)`` (at least 2): the intervals of an open-loop plan on the loop's grid."""
    return max(2, math.ceil(tf / scenario.mpc.control_period_s - 1e-9))


def fuel_optimum(scenario: Scenario, tf: float, n_intervals: int) -> RendezvousPlan:
    """The fuel optimum at ``tf`` (s) on ``n_intervals`` (Clarabel, non-DPP: one solve)."""
    return RendezvousPlanner(scenario, n_intervals, "clarabel", dpp=False).solve_fixed_tf(
        tf, "fuel")


def _provenance() -> dict[str, Any]:
    from mpc_docking._version import __version__
    from mpc_docking.report.scaffold import collect_provenance

    return {"created_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "package_version": __version__, "git_commit": collect_provenance().git_commit}


# --------------------------------------------------------------------------------------
# plan


@dataclass(frozen=True)
class RendezvousPlanSummary:
    """The figures of one rendezvous plan, as written to ``summary.json`` (SI units)."""

    scenario: str
    scenario_file: str
    cost: str
    weight_w: float
    """Weight w of time_fuel (the scenario's)."""
    solver: str
    N: int
    tf_s: float
    tf_source: str
    """Where tf comes from: option (--tf), scenario (tf_s), search (time_fuel, free tf),
    paper (the case's Table 2 tf) or tf_max."""
    status: str
    """Solver status of the plan."""
    feasible: bool
    """Terminal slack of the exact penalty below 1e-7 m and 1e-9 m/s."""
    verified: bool
    """Feasible, re-simulated final errors and box excess within PLAN_TOLERANCES."""
    cost_value: float
    """The plan's own cost (fuel, fuel_l1: m/s; energy: m^2/s^3; time_fuel: Eq. 35)."""
    delta_v_mps: float
    """Paper's Eq. (38), sum_k ||u_k||_2 dt."""
    delta_v_l1_mps: float
    energy_m2ps3: float
    max_accel_mps2: float
    accel_bound_mps2: float
    max_violation_pct: float
    """Largest per-axis excess over the acceleration bound, % of the bound."""
    terminal_slack: list[float]
    final_position_error_m: float
    """||r(tf) - r_f|| of the continuous HCW re-simulation under the ZOH controls."""
    final_velocity_error_mps: float
    iterations: int
    solve_time_s: float
    """Wall time of the whole plan: problem build, compile, solve (or the tf search)."""
    resolve_time_s: float
    """One solve of the built problem at tf (cvxpy parameter handling included), s."""
    compute_pct_of_tf: float
    """resolve_time_s in % of tf (the paper: DMRP CPU time 2.9 % of tf)."""
    search_n_solves: int
    search_tf_s: list[float]
    search_objective: list[float]
    search_feasible: list[bool]
    paper: dict[str, Any] | None
    """The paper's Table 2 row of the case (PaperResult fields), if any."""
    fuel_at_paper_tf: dict[str, Any] | None
    """Fuel optimum at the paper's tf, same N (FuelOptimum fields)."""
    fuel_at_tf: dict[str, Any]
    """Fuel optimum at this plan's tf, same N."""


@dataclass(frozen=True)
class RendezvousPlanOutcome:
    """Everything the rendezvous plan job computed."""

    scenario: Scenario
    plan: RendezvousPlan
    search: TfSearchResult | None
    fuel_paper: RendezvousPlan | None
    fuel_tf: RendezvousPlan
    summary: RendezvousPlanSummary
    solver_settings: dict[str, Any]


def execute_rendezvous_plan(
    scenario: Scenario, *, cost: str | None = None, solver: SolverName = "clarabel",
    tf: float | None = None, n_intervals: int | None = None, samples: int = 16,
) -> RendezvousPlanOutcome:
    """Plan a dof-3 rendezvous, verify it, and solve its comparisons (see the module doc).

    Parameters
    ----------
    scenario : Scenario
        A ``dof = 3`` scenario.
    cost : str, optional
        One of ``fuel``, ``fuel_l1``, ``energy``, ``time_fuel`` (default: the scenario's).
    solver : {"clarabel", "osqp", "piqp"}
        OSQP cannot solve the ``fuel`` SOCP (:class:`~mpc_docking.guidance.rendezvous.
        RendezvousError`).
    tf : float, optional
        Fixed final time, s (default: see the module docstring).
    n_intervals : int, optional
        N (default: the scenario's).
    samples : int
        Coarse-sweep points of the time_fuel tf search.
    """
    kind = _check_cost(cost, scenario)
    t0 = time.perf_counter()
    # the fuel SOCP is solved without DPP: its DPP compilation grows like N^2
    planner = RendezvousPlanner(scenario, n_intervals, solver, dpp=kind != "fuel")
    N = planner.n_intervals
    search: TfSearchResult | None = None
    source: TfSource
    if tf is None and scenario.maneuver.tf_s is None and kind == "time_fuel":
        search = planner.search_tf(cost=kind, samples=samples)
        plan, source = search.plan, "search"
    else:
        t_fix, source = fixed_final_time(scenario, tf)
        plan = planner.solve_fixed_tf(t_fix, kind)
    solve_time = time.perf_counter() - t0
    resolve = planner.solve_fixed_tf(plan.tf_s, kind, verify=False).solve_time_s
    ref = paper_row(scenario)
    fuel_paper = fuel_optimum(scenario, ref.tf_s, N) if ref is not None else None
    if fuel_paper is not None and math.isclose(fuel_paper.tf_s, plan.tf_s):
        fuel_tf = fuel_paper
    else:
        fuel_tf = fuel_optimum(scenario, plan.tf_s, N)
    pb = planner.problem
    verified = bool(plan.feasible
                    and plan.final_position_error_m <= PLAN_TOLERANCES["final_position_error_m"]
                    and plan.final_velocity_error_mps
                    <= PLAN_TOLERANCES["final_velocity_error_mps"]
                    and plan.max_violation_pct <= PLAN_TOLERANCES["max_violation_pct"])
    summary = RendezvousPlanSummary(
        scenario=scenario.name, scenario_file=scenario.source, cost=kind,
        weight_w=pb.weight_w, solver=solver, N=N, tf_s=plan.tf_s, tf_source=source,
        status=plan.status, feasible=plan.feasible, verified=verified,
        cost_value=plan.cost_value, delta_v_mps=plan.delta_v_mps,
        delta_v_l1_mps=plan.delta_v_l1_mps, energy_m2ps3=plan.energy_m2ps3,
        max_accel_mps2=float(np.max(np.abs(plan.u))), accel_bound_mps2=pb.max_accel_mps2,
        max_violation_pct=plan.max_violation_pct,
        terminal_slack=[float(v) for v in plan.terminal_slack],
        final_position_error_m=plan.final_position_error_m,
        final_velocity_error_mps=plan.final_velocity_error_mps, iterations=plan.iterations,
        solve_time_s=solve_time, resolve_time_s=resolve,
        compute_pct_of_tf=100.0 * resolve / plan.tf_s,
        search_n_solves=search.n_solves if search is not None else 0,
        search_tf_s=[] if search is None else [float(v) for v in search.tf_s],
        search_objective=[] if search is None else [float(v) for v in search.objective],
        search_feasible=[] if search is None else [bool(v) for v in search.feasible],
        paper=asdict(ref) if ref is not None else None,
        fuel_at_paper_tf=asdict(FuelOptimum.of(fuel_paper)) if fuel_paper is not None else None,
        fuel_at_tf=asdict(FuelOptimum.of(fuel_tf)),
    )
    return RendezvousPlanOutcome(scenario, plan, search, fuel_paper, fuel_tf, summary,
                                 asdict(planner.settings))


def rendezvous_plan_summary_dict(outcome: RendezvousPlanOutcome) -> dict[str, Any]:
    """``summary.json`` of a rendezvous plan: the summary, ``kind`` and provenance."""
    return {"kind": "rendezvous_plan", **asdict(outcome.summary),
            "solver_settings": outcome.solver_settings, **_provenance()}


def rendezvous_plan_arrays(outcome: RendezvousPlanOutcome) -> dict[str, Any]:
    """``trajectory.npz``: the plan (``t``, ``x``, ``u``) and the fuel optimum beside it
    (``fuel_t``, ``fuel_x``, ``fuel_u``: at the paper's tf if the case has one)."""
    p = outcome.plan
    f = outcome.fuel_paper if outcome.fuel_paper is not None else outcome.fuel_tf
    return {"t": p.t, "x": p.x, "u": p.u, "fuel_t": f.t, "fuel_x": f.x, "fuel_u": f.u}


def write_rendezvous_plan_outputs(outcome: RendezvousPlanOutcome, out: Path, *,
                                  cli_overrides: Mapping[str, object] | None = None,
                                  ) -> list[Path]:
    """Render the report, then write summary.json, trajectory.npz, scenario.toml, report.pdf
    (``cli_overrides``: the command-line options the user gave, recorded in summary.json)."""
    from mpc_docking.report.rendezvous import rendezvous_plan_report

    summary = rendezvous_plan_summary_dict(outcome)
    if cli_overrides is not None:
        summary["cli_overrides"] = dict(cli_overrides)
    arrays = rendezvous_plan_arrays(outcome)
    pdf = rendezvous_plan_report(summary, arrays, outcome.scenario)
    paths = [write_json(out / "summary.json", summary),
             atomic_savez(out / "trajectory.npz", **arrays)]
    if outcome.scenario.source:
        paths.append(atomic_write_bytes(out / "scenario.toml",
                                        Path(outcome.scenario.source).read_bytes()))
    paths.append(atomic_write_bytes(out / "report.pdf", pdf))
    return paths


# --------------------------------------------------------------------------------------
# run


@dataclass(frozen=True)
class RendezvousRunOutcome:
    """A closed-loop rendezvous and its references."""

    scenario: Scenario
    result: RendezvousRunResult
    tf_source: TfSource
    open_loop: RendezvousPlan
    """Open-loop optimum of the run's cost at its tf, on ceil(tf / Ts) intervals."""
    fuel_tf: RendezvousPlan
    fuel_paper: RendezvousPlan | None
    paper: PaperResult | None

    @property
    def delta_v_ratio(self) -> float:
        """Closed-loop delta-v over the open-loop optimum's (same cost and tf)."""
        return self.result.summary.delta_v_mps / self.open_loop.delta_v_mps

    @property
    def cost_ratio(self) -> float:
        """Closed-loop cost value over the open-loop optimum's."""
        return self.result.summary.cost_value / self.open_loop.cost_value


def execute_rendezvous_run(
    scenario: Scenario, *, cost: str | None = None, solver: SolverName = "clarabel",
    tf: float | None = None, navigation_noise: bool = False,
    horizon_intervals: int = RENDEZVOUS_HORIZON_INTERVALS,
) -> RendezvousRunOutcome:
    """Fly the rendezvous in closed loop and solve its open-loop references.

    The final time is :func:`fixed_final_time`; the open-loop optimum of the same cost at
    that tf is solved on ``ceil(tf / Ts)`` equal intervals (the loop's control grid) with
    Clarabel, the fuel optimum at tf and at the paper's tf on the same grid.
    """
    kind = _check_cost(cost, scenario)
    if scenario.dof != 3:
        raise MpcDockingError(f"a rendezvous run needs a dof-3 scenario; {scenario.name!r} "
                              f"has dof {scenario.dof}")
    t_fix, source = fixed_final_time(scenario, tf)
    result = run_rendezvous_closed_loop(scenario, tf=t_fix, cost=kind, solver=solver,
                                        navigation_noise=navigation_noise,
                                        horizon_intervals=horizon_intervals)
    n_ol = control_grid_intervals(scenario, t_fix)
    ol = RendezvousPlanner(scenario, n_ol, "clarabel", dpp=False).solve_fixed_tf(t_fix, kind)
    fuel_tf = ol if kind == "fuel" else fuel_optimum(scenario, t_fix, n_ol)
    ref = paper_row(scenario)
    fuel_paper: RendezvousPlan | None = None
    if ref is not None:
        fuel_paper = fuel_tf if math.isclose(ref.tf_s, t_fix) else fuel_optimum(
            scenario, ref.tf_s, control_grid_intervals(scenario, ref.tf_s))
    return RendezvousRunOutcome(scenario, result, source, ol, fuel_tf, fuel_paper, ref)


def _plan_dict(p: RendezvousPlan) -> dict[str, Any]:
    return {"cost": p.cost, "tf_s": p.tf_s, "n_intervals": p.n_intervals,
            "cost_value": p.cost_value, "delta_v_mps": p.delta_v_mps,
            "delta_v_l1_mps": p.delta_v_l1_mps, "energy_m2ps3": p.energy_m2ps3,
            "max_violation_pct": p.max_violation_pct,
            "final_position_error_m": p.final_position_error_m,
            "final_velocity_error_mps": p.final_velocity_error_mps, "status": p.status,
            "feasible": p.feasible}


def infeasible_text(p: RendezvousPlan) -> str:
    """Why a plan is no reference: the final state it misses at its tf (the exact
    penalty's slack), or "" for a feasible plan."""
    if p.feasible:
        return ""
    return (f"the plan misses the final state by {p.final_position_error_m:.3g} m, "
            f"{p.final_velocity_error_mps:.3g} m/s at tf = {p.tf_s:g} s: no control within "
            "the thrust bound reaches it then (the convex problem itself solved, with the "
            "exact penalty's slack)")


def rendezvous_run_summary_dict(outcome: RendezvousRunOutcome) -> dict[str, Any]:
    """``summary.json`` of a rendezvous run: the loop's summary, the references, provenance."""
    r = outcome.result
    return {
        "kind": "rendezvous_run", **asdict(r.summary), "tf_source": outcome.tf_source,
        "delta_v_ratio": outcome.delta_v_ratio, "cost_ratio": outcome.cost_ratio,
        "open_loop": _plan_dict(outcome.open_loop),
        "fuel_at_tf": asdict(FuelOptimum.of(outcome.fuel_tf)),
        "fuel_at_paper_tf": (asdict(FuelOptimum.of(outcome.fuel_paper))
                             if outcome.fuel_paper is not None else None),
        "paper": asdict(outcome.paper) if outcome.paper is not None else None,
        "solver_settings": r.solver_settings, "controller_settings": r.controller_settings,
        "scenario_file": outcome.scenario.source, **_provenance(),
    }


def rendezvous_run_arrays(outcome: RendezvousRunOutcome) -> dict[str, Any]:
    """``log.npz``: the per-step log and the open-loop reference (``open_loop_t``, ``_x``,
    ``_u``)."""
    ol = outcome.open_loop
    return {**outcome.result.log, "open_loop_t": ol.t, "open_loop_x": ol.x,
            "open_loop_u": ol.u}


def write_rendezvous_run_outputs(outcome: RendezvousRunOutcome, out: Path, *,
                                 cli_overrides: Mapping[str, object] | None = None,
                                 ) -> list[Path]:
    """Render the report, then write summary.json, log.parquet (per step), open_loop.npz
    (the open-loop reference), scenario.toml and report.pdf (``cli_overrides``: the
    command-line options the user gave, recorded in summary.json)."""
    from mpc_docking.report.rendezvous import rendezvous_run_report

    summary = rendezvous_run_summary_dict(outcome)
    if cli_overrides is not None:
        summary["cli_overrides"] = dict(cli_overrides)
    arrays = rendezvous_run_arrays(outcome)
    pdf = rendezvous_run_report(summary, arrays, outcome.scenario)
    reference = {k: v for k, v in arrays.items() if k.startswith("open_loop_")}
    paths = [write_json(out / "summary.json", summary),
             # the per-step log is tabular (Parquet, units in the column names); the
             # open-loop reference has its own grid (npz)
             write_log_parquet(out / "log.parquet", outcome.result.log),
             atomic_savez(out / "open_loop.npz", **reference)]
    if outcome.scenario.source:
        paths.append(atomic_write_bytes(out / "scenario.toml",
                                        Path(outcome.scenario.source).read_bytes()))
    paths.append(atomic_write_bytes(out / "report.pdf", pdf))
    return paths
