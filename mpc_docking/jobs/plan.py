"""The ``plan`` job: solve, verify, summarize and write a docking plan.

:func:`execute_plan` does all computation (planning, the free-final-time search, the timed
re-solve, the re-simulation and the optional grid comparison of the paper's Fig. 4) and
returns a typed :class:`PlanOutcome`; :func:`write_plan_outputs` renders and writes it
atomically, only after everything has been computed.
"""

from __future__ import annotations

import io
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal

import numpy as np

from mpc_docking.guidance.plan_summary import (
    PAPER_TABLE2_S,
    SYNC_TOLERANCES,
    TOLERANCES,
    PlanSummary,
)
from mpc_docking.guidance.planner import Plan, Planner, TfSearch, constraint_model, resample
from mpc_docking.guidance.verify import Resimulation, resimulate
from mpc_docking.opt.scp import ScpSettings, ScpStatus
from mpc_docking.opt.solvers import SolverName, plan_solver
from mpc_docking.report.plan_figures import (
    figure_control_comparison,
    figure_controls,
    figure_cost_vs_tf,
    figure_docking_points,
    figure_trajectory_3d,
)
from mpc_docking.scenario import Scenario
from mpc_docking.util.io import atomic_savez, atomic_write_bytes, write_json
from mpc_docking.util.progress import ProgressCallback


@dataclass(frozen=True)
class PlanOutcome:
    """Everything the ``plan`` job computed."""

    scenario: Scenario
    planner: Planner
    plan: Plan
    resim: Resimulation
    search: TfSearch | None
    comparison: dict[int, Plan]
    summary: PlanSummary
    cross_check: dict[str, Any] | None = None
    """The IPOPT cross-check (``--ipopt``), written to summary.json's ``cross_check``:
    ``solver``, ``status``, ``cost``, ``max_violation``, ``wall_time_s``, ``initial``."""


def execute_plan(
    scenario: Scenario,
    *,
    n_intervals: int | None = None,
    solver: SolverName | None = None,
    tf: float | None = None,
    compare: tuple[int, ...] = (),
    scp: ScpSettings | None = None,
    progress: ProgressCallback | None = None,
    mode: Literal["point", "synchronized"] = "point",
    ipopt: bool = False,
) -> PlanOutcome:
    """Plan the docking of a dof-6 scenario and verify it by re-simulation.

    Parameters
    ----------
    scenario : Scenario
    n_intervals : int, optional
        Grid size N (default: the scenario's).
    solver : {"clarabel", "osqp", "piqp"}, optional
        Default :func:`~mpc_docking.opt.solvers.plan_solver`: PIQP in point mode, Clarabel
        when synchronized.
    tf : float, optional
        Fixed final time, s (default: the scenario's ``tf_s``; if that is unset, tf is
        searched globally over [tf_min_s, tf_max_s]).
    compare : tuple of int
        Other grid sizes to solve at the same tf for the Fig. 4 comparison.
    progress : callable, optional
        Passed to the tf search (:meth:`~mpc_docking.guidance.planner.Planner.search_tf`).
    mode : {"point", "synchronized"}
        Docking conditions.  ``synchronized``: the synchronized open-loop optimum
        (:func:`~mpc_docking.guidance.synchronized.plan_synchronized`) at the fixed tf (``tf``, else
        the scenario's ``tf_s``, else ``tf_max_s``: the closed loop's docking time, so a
        run's report can be held against it); no tf search and no grid comparison; the
        warm re-solve is the fine-grid SCP started at the plan.
    ipopt : bool
        Cross-check the plan with CasADi/IPOPT on the same discretization
        (:func:`~mpc_docking.guidance.nlp.solve_docking_nlp`, started at the plan).
    """
    N = n_intervals or scenario.maneuver.n_intervals
    settings = scp or ScpSettings()
    fixed_tf = tf if tf is not None else scenario.maneuver.tf_s
    sync = mode == "synchronized"
    solver = solver or plan_solver(mode)
    if sync and fixed_tf is None:
        fixed_tf = scenario.maneuver.tf_max_s  # the closed loop's docking time
    t0 = time.perf_counter()
    planner = Planner(scenario, N, solver, settings)
    solved = _solve_plan(planner, fixed_tf, sync, progress, t0)
    if solved.scp_settings is not None:
        settings = solved.scp_settings
    plan = solved.plan
    traj = plan.trajectory
    assert traj.m is not None
    resim = resimulate(planner.model, plan.t, traj.v, traj.m)
    comparison: dict[int, Plan] = {N: plan}
    for n in () if sync else compare:
        if n != N:
            other = Planner(scenario, n, solver, settings, coarse_intervals=None)
            comparison[n] = other.plan_fixed_tf(plan.tf_s, resample(traj, n))
    failures = verification_failures(planner, plan, resim, sync)
    summary = _plan_summary(planner, solved, resim, failures, settings,
                            tf_free=fixed_tf is None, mode=mode)
    check = _ipopt_cross_check(scenario, plan, sync) if ipopt else None
    return PlanOutcome(scenario, planner, plan, resim, solved.search, comparison, summary,
                       check)


@dataclass(frozen=True)
class _SolvedPlan:
    """The plan of :func:`execute_plan` and how it was found."""

    plan: Plan
    search: TfSearch | None
    """The tf search, when tf was free."""
    solve_time_s: float
    """The plan's solve, the planner's build included, s."""
    resolve_time_s: float
    """The timed warm re-solve, s."""
    coarse_iterations: int | None
    """Synchronized: the multistart's SCP iterations (None: from the plan's coarse one)."""
    scp_settings: ScpSettings | None
    """Synchronized: the SCP settings the plan was finished with (None: the planner's)."""


def _solve_plan(planner: Planner, fixed_tf: float | None, sync: bool,
                progress: ProgressCallback | None, t0: float) -> _SolvedPlan:
    """Solve the plan (synchronized at ``fixed_tf``; point mode at ``fixed_tf``, else by the
    tf search) and time a re-solve; ``t0``: ``time.perf_counter()`` before the planner was
    built."""
    if sync:
        assert fixed_tf is not None
        plan, resolve_time, coarse_iterations = _synchronized_plan(planner, fixed_tf)
        settings = _synchronized_scp_settings()  # what the plan was finished with
        solve_time = time.perf_counter() - t0 - resolve_time
        return _SolvedPlan(plan, None, solve_time, resolve_time, coarse_iterations, settings)
    search: TfSearch | None = None
    maneuver = planner.scenario.maneuver
    if fixed_tf is None:
        plan, search = planner.search_tf(maneuver.tf_min_s, maneuver.tf_max_s,
                                         progress=progress)
    else:
        plan = planner.plan_fixed_tf(fixed_tf)
    solve_time = time.perf_counter() - t0
    t1 = time.perf_counter()
    planner.plan_fixed_tf(plan.tf_s)
    resolve_time = time.perf_counter() - t1
    return _SolvedPlan(plan, search, solve_time, resolve_time, None, None)


def _plan_summary(planner: Planner, solved: _SolvedPlan, resim: Resimulation,
                  failures: list[str], settings: ScpSettings, *, tf_free: bool,
                  mode: Literal["point", "synchronized"]) -> PlanSummary:
    """The summary of a plan (summary.json); ``failures``: the verification's."""
    scenario, plan, search = planner.scenario, solved.plan, solved.search
    coarse_iterations = solved.coarse_iterations
    return PlanSummary(
        scenario=scenario.name,
        scenario_file=scenario.source,
        attitude_frame=scenario.attitude_frame,
        status=_plan_status(plan.scp.status),
        verified=not failures,
        verification="; ".join(failures),
        N=planner.n_intervals,
        solver=planner.solver,
        iterations=plan.scp.iterations,
        coarse_iterations=(coarse_iterations if coarse_iterations is not None else
                           0 if plan.coarse is None else plan.coarse.scp.iterations),
        solve_time_s=solved.solve_time_s,
        resolve_time_s=solved.resolve_time_s,
        cost=plan.cost,
        cost_thrust=plan.cost_thrust,
        cost_torque=plan.cost_torque,
        tf_s=plan.tf_s,
        tf_free=tf_free,
        delta_v_mps=plan.delta_v_mps,
        docking_position_error_m=resim.docking_position_error_m,
        docking_velocity_error_mps=resim.docking_velocity_error_mps,
        min_separation_m=resim.min_separation_m,
        keepout_m=planner.model.keepout_m,
        max_body_thrust_N=resim.max_body_thrust_N,
        max_torque_Nm=resim.max_torque_Nm,
        max_violation=plan.scp.max_violation,
        paper_time_s=PAPER_TABLE2_S.get(planner.n_intervals),
        tf_search_tf_s=[] if search is None else [float(v) for v in search.tf_s],
        tf_search_cost=[] if search is None else [float(v) for v in search.cost],
        tf_search_converged=[] if search is None else [bool(v) for v in search.converged],
        tf_search_n_intervals=None if search is None else search.n_intervals,
        created_utc=datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        solver_settings=asdict(planner.solver_settings),
        scp_settings=asdict(settings),
        scp_history=[asdict(h) for h in plan.scp.history],
        scp_reason=plan.scp.reason,
        mode=mode,
        fallback_solves=planner.subproblem.fallback_solves + (
            0 if planner.coarse is None else planner.coarse.subproblem.fallback_solves),
    )


def verification_failures(planner: Planner, plan: Plan, resim: Resimulation,
                          sync: bool) -> list[str]:
    """The verification checks the re-simulated plan fails, each with its figures (empty:
    verified): docking position and velocity errors (:data:`TOLERANCES`), the keep-out
    margin over the continuous trajectory, the thrust and torque boxes, and when ``sync``
    the port misalignment, roll and rate mismatch at tf (:data:`SYNC_TOLERANCES`).

    A terminal error the discrete plan itself meets (its largest violation within the
    tolerance) is the discretization's: the re-simulation integrates the same held controls
    to 1e-11, so the difference is the attitude RK4 error of the plan's intervals (the
    translation is exact HCW in both), and the reason says that a finer grid reduces it."""
    from mpc_docking.report.plan import (
        port_misalignment_deg,
        port_roll_at_tf_rad,
        rate_mismatch_degps,
    )

    m, tol = planner.model, TOLERANCES
    bound = 1.0 + tol["bound_rtol"]
    dt = float(np.max(np.diff(plan.t)))
    grid = (f"the discrete plan meets it (largest violation {plan.scp.max_violation:.1e}): "
            f"the difference is the discretization error of {plan.t.size - 1} intervals of "
            f"{dt:.3g} s, which a finer grid (--N) reduces")

    def terminal(what: str, value: float, limit: float, unit: str) -> str:
        text = f"re-simulated {what} {value:.3g} {unit} > {limit:g} {unit}"
        return f"{text} ({grid})" if plan.scp.max_violation <= limit else text

    out: list[str] = []
    if not resim.docking_position_error_m <= tol["docking_position_error_m"]:
        out.append(terminal("docking position error", resim.docking_position_error_m,
                            tol["docking_position_error_m"], "m"))
    if not resim.docking_velocity_error_mps <= tol["docking_velocity_error_mps"]:
        out.append(terminal("docking velocity error", resim.docking_velocity_error_mps,
                            tol["docking_velocity_error_mps"], "m/s"))
    margin = resim.min_separation_m - m.keepout_m
    if not margin >= tol["min_separation_margin_m"]:
        out.append(f"keep-out margin {margin:.3g} m < {tol['min_separation_margin_m']:g} m "
                   "over the continuous trajectory")
    if not resim.max_body_thrust_N <= m.max_thrust_N * bound:
        out.append(f"body-axis thrust {resim.max_body_thrust_N:.6g} N > {m.max_thrust_N:g} N")
    if not resim.max_torque_Nm <= m.max_torque_Nm * bound:
        out.append(f"torque {resim.max_torque_Nm:.6g} N m > {m.max_torque_Nm:g} N m")
    if sync:
        angle = float(np.radians(port_misalignment_deg(resim, m)[-1]))
        rate = float(np.radians(rate_mismatch_degps(resim)[-1]))
        roll = abs(port_roll_at_tf_rad(resim, m))
        if not angle <= SYNC_TOLERANCES["attitude_rad"]:
            out.append(terminal("port misalignment at tf", angle,
                                SYNC_TOLERANCES["attitude_rad"], "rad"))
        if not roll <= SYNC_TOLERANCES["attitude_rad"]:
            out.append(terminal("port roll at tf", roll, SYNC_TOLERANCES["attitude_rad"],
                                "rad"))
        if not rate <= SYNC_TOLERANCES["rate_radps"]:
            out.append(terminal("rate mismatch at tf", rate, SYNC_TOLERANCES["rate_radps"],
                                "rad/s"))
    return out


def _synchronized_plan(planner: Planner, tf: float) -> tuple[Plan, float, int]:
    """The synchronized optimum at ``tf`` (s) as a :class:`Plan`, the wall time of its warm
    re-solve (s: the fine-grid SCP started at the plan, problem built) and the multi-start's
    SCP iterations (on the coarse grid when refined)."""
    from mpc_docking.guidance.docking import DockingLinearizer
    from mpc_docking.guidance.synchronized import SYNC_SCALING, plan_synchronized
    from mpc_docking.opt.direct import DirectSubproblem
    from mpc_docking.opt.problem import SubproblemSpec
    from mpc_docking.opt.scp import solve_scp

    model, N = planner.model, planner.n_intervals
    grown = constraint_model(model, tf / N)
    sp = plan_synchronized(grown, N, tf, solver=planner.solver_settings)
    assert sp.scp is not None and sp.trajectory.m is not None
    traj = sp.trajectory
    assert traj.m is not None
    dts = np.diff(sp.t)
    cost_v = float(dts @ np.sum(traj.v**2, axis=1))
    cost_m = float(dts @ np.sum(traj.m**2, axis=1))
    plan = Plan(tf_s=tf, t=sp.t, trajectory=traj, scp=sp.scp, cost=sp.cost,
                cost_thrust=cost_v, cost_torque=cost_m,
                delta_v_mps=float(dts @ np.linalg.norm(traj.v, axis=1)) / model.mass_kg)
    sub = DirectSubproblem(SubproblemSpec(n_intervals=N, terminal="synchronized"), SYNC_SCALING)
    lin = DockingLinearizer(grown, sp.t,
                            model.predict_target(np.array([0.0, tf])),
                            SYNC_SCALING, synchronized=True)
    t1 = time.perf_counter()
    solve_scp(sub, lin, traj, planner.solver_settings, _synchronized_scp_settings(),
              lin.project_corrected, project_initial=lin.project_attitude)
    return plan, time.perf_counter() - t1, sp.multistart.iterations


def _synchronized_scp_settings() -> ScpSettings:
    """The SCP settings :func:`~mpc_docking.guidance.synchronized.plan_synchronized` finishes a plan
    with (those of the multi-start's finishing runs)."""
    from mpc_docking.guidance.synchronized import MultiStartSettings

    cfg = MultiStartSettings()
    return ScpSettings(max_iterations=cfg.max_iterations, tol_decrease=cfg.tol_decrease,
                       tol_violation=cfg.tol_violation)


def _ipopt_cross_check(scenario: Scenario, plan: Plan, synchronized: bool) -> dict[str, Any]:
    """IPOPT on the planner's discretization at the plan's N and tf, started at the plan
    (a local optimum nearby would show as J/J_ipopt > 1); any failure is recorded, not
    raised (the plan stands on its own)."""
    from mpc_docking.guidance.nlp import solve_docking_nlp

    N = plan.t.size - 1
    try:
        res = solve_docking_nlp(scenario, N, plan.tf_s, plan.trajectory, warm_start=True,
                                synchronized=synchronized,
                                keepout_m=getattr(plan, "constraint_keepout_m", None))
    except Exception as exc:  # CasADi missing, IPOPT failure: the plan is still valid
        return {"solver": "ipopt", "status": f"failed: {type(exc).__name__}: {exc}"}
    return {"solver": "ipopt", "status": res.status, "success": res.success,
            "cost": res.cost, "max_violation": res.max_violation,
            "wall_time_s": res.wall_time_s, "iterations": res.iterations,
            "initial": "the plan (warm start)"}


def _plan_status(status: ScpStatus) -> str:
    """The summary's status word for the final plan's SCP status."""
    if status is ScpStatus.CONVERGED:
        return "converged"
    return "stalled" if status is ScpStatus.STALLED else "not_converged"


def _png(fig: Any) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=130)
    return buf.getvalue()


def write_plan_outputs(outcome: PlanOutcome, out: Path, *,
                       cli_overrides: Mapping[str, object] | None = None) -> list[Path]:
    """Write ``summary.json``, ``trajectory.npz``, ``scenario.toml`` and the figures to ``out``
    (``cli_overrides``: the command-line options the user gave, recorded in summary.json).

    ``trajectory.npz`` holds the nodes (``t``, ``x``, ``v``, ``xa``, ``m``), the dense
    re-simulation (``t_dense``, ``x_dense``, ``xa_servicer_dense``, ``xa_target_dense``), the
    Fig. 4 grids (``cmp<N>_t``, ``cmp<N>_v``, ``cmp<N>_xa``, ``cmp<N>_m``) and the tf search
    (``search_tf_s``, ``search_cost``; the report reads the search, with its convergence
    flags, from ``summary.json``), so reports can be rebuilt without re-running.
    """
    plan, model, sim = outcome.plan, outcome.planner.model, outcome.resim
    traj = plan.trajectory
    assert traj.xa is not None and traj.m is not None
    name = outcome.scenario.name
    figures = {
        "fig1_docking_points.png": figure_docking_points(model, sim, f"{name}: docking points"),
        "fig2_controls.png": figure_controls(model, plan.t, traj.v, traj.m, traj.xa,
                                             f"{name}: controls in body axes"),
        "fig3_trajectory.png": figure_trajectory_3d(model, sim, title=f"{name}: trajectory"),
    }
    if len(outcome.comparison) > 1:
        figures["fig4_control_comparison.png"] = figure_control_comparison(
            {n: (p.t, p.trajectory.v, p.trajectory.xa, p.trajectory.m)  # type: ignore[misc]
             for n, p in outcome.comparison.items()}, model)
    if outcome.search is not None:
        figures["cost_vs_tf.png"] = figure_cost_vs_tf(
            outcome.search.tf_s, outcome.search.cost, plan.tf_s,
            f"{name}: J*(tf), N = {outcome.search.n_intervals}", outcome.search.converged)
    rendered = {fname: _png(fig) for fname, fig in figures.items()}
    arrays: dict[str, Any] = dict(
        t=plan.t, x=traj.x, v=traj.v, xa=traj.xa, m=traj.m, t_dense=sim.t, x_dense=sim.x,
        xa_servicer_dense=sim.xa_servicer, xa_target_dense=sim.xa_target,
    )
    for n, p in outcome.comparison.items():
        arrays |= {f"cmp{n}_t": p.t, f"cmp{n}_v": p.trajectory.v, f"cmp{n}_xa": p.trajectory.xa,
                   f"cmp{n}_m": p.trajectory.m}
    if outcome.search is not None:
        arrays |= {"search_tf_s": outcome.search.tf_s, "search_cost": outcome.search.cost}
    summary = asdict(outcome.summary)
    if outcome.cross_check is not None:
        summary["cross_check"] = outcome.cross_check
    if cli_overrides is not None:
        summary["cli_overrides"] = dict(cli_overrides)
    paths = [
        write_json(out / "summary.json", summary),
        atomic_savez(out / "trajectory.npz", **arrays),
    ]
    if outcome.scenario.source:
        paths.append(atomic_write_bytes(out / "scenario.toml",
                                        Path(outcome.scenario.source).read_bytes()))
    paths += [atomic_write_bytes(out / fname, data) for fname, data in rendered.items()]
    return paths
