"""The solver study behind ``mpc-docking compare-solvers``: OSQP, Clarabel and the others on
the docking subproblems users actually solve.

(a) Corpora: a closed-loop run per mode (point, synchronized, corridor) records every
subproblem (:attr:`~mpc_docking.opt.direct.DirectSubproblem.recorder`); each is re-solved by
every solver variant on identical data (the same :class:`~mpc_docking.opt.blocks.
ConicProblem`, assembled for the variant's cone kinds) and held against a high-accuracy
reference, Clarabel at :data:`REFERENCE_EPS` on the problem the variant gets (for a
solver without second-order cones: the corridor by its polyhedral inner approximation, the
problem that solver solves; :func:`references`): solve time (solver only, and with the data
assembly and update), iterations, status, objective gap, largest row/cone violation, thrust
difference.  Variants: ``osqp`` (warm-started from the previous record's multipliers, as in
the loop), ``osqp-cold`` (no warm start), ``osqp-nopolish``, ``osqp-tight`` (1e-7),
``osqp-legacy`` (the backend before the row scaling and the active-set KKT polish of
:mod:`mpc_docking.opt.backends.osqp`), ``clarabel`` (1e-8), and any other solver cvxpy has
installed (``daqp``, ``scs``, ``ecos``, ``highs``, through cvxpy at the solver's own
default tolerances, so their times include cvxpy's canonicalization; ``piqp`` on its direct
backend at Clarabel's tolerance; skipped, and said so, when absent), and ``hpipm`` (the
Riccati-based interior point through CasADi, on the direct data at Clarabel's tolerance:
:mod:`mpc_docking.opt.backends.hpipm`; stage-wise subproblems only, which every closed-loop
corpus is).  A corpus larger than
``max_subproblems`` is subsampled evenly (records ``round(linspace(0, n - 1,
max_subproblems))``; the warm-started ``osqp`` then starts each record from the multipliers
of the previous record kept, not of the previous step).

(b) Closed loop: the same scenario flown with each direct solver: outcome, capture errors,
cost, fallbacks, step-time p95.

Dolan-More performance profiles (a record counts as solved when its status is usable, its
objective is within :data:`SOLVED_RTOL` of the reference and its violation below
:data:`SOLVED_VIOLATION`) and solve-time ECDFs; ``comparison.json``, ``comparison.csv``,
``comparison.parquet`` and ``comparison.pdf`` (:mod:`mpc_docking.report.builder`).
"""

from __future__ import annotations

import csv
import dataclasses
import importlib.util
import io
import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from mpc_docking.guidance.docking import CorridorSettings
from mpc_docking.opt.backends import REGISTRY, STUDY_ONLY
from mpc_docking.opt.backends.clarabel import ClarabelBackend
from mpc_docking.opt.backends.cvxpy import CvxpyBackend
from mpc_docking.opt.backends.osqp import OsqpBackend
from mpc_docking.opt.blocks import ConicProblem
from mpc_docking.opt.direct import DirectSubproblem
from mpc_docking.opt.problem import (
    ConeKind,
    FloatArray,
    Scaling,
    SubproblemData,
    SubproblemError,
    SubproblemSolution,
    SubproblemSpec,
    data_from_record,
)
from mpc_docking.opt.solvers import (
    SolverName,
    SolverSettings,
    check_solver_name,
    default_settings,
)
from mpc_docking.scenario import Scenario
from mpc_docking.util.io import atomic_write_bytes, atomic_write_text, write_json

if TYPE_CHECKING:
    from mpc_docking.control.docking import MpcController

Mode = Literal["point", "synchronized", "corridor"]
MODES: tuple[Mode, ...] = ("point", "synchronized", "corridor")
REFERENCE_EPS = 1e-10
"""Tolerance of the reference solve (Clarabel, direct data)."""
SOLVED_RTOL = 1e-5
"""A record is solved by a variant when its objective is within this of the reference's,
relative to max(1, |J_ref|) ..."""
SOLVED_VIOLATION = 1e-5
"""... and its largest row or cone violation (scaled units) is at most this."""
OPTIONAL = ("piqp", "daqp", "scs", "ecos", "highs", "proxqp")
"""Solvers run through cvxpy when installed."""
DIRECT_OPTIONAL = tuple(name for name in OPTIONAL if name in REGISTRY) + tuple(STUDY_ONLY)
"""Optional solvers with a direct backend (those of :data:`~mpc_docking.opt.backends.
REGISTRY`, used instead of cvxpy when installed, and the study-only ones of
:data:`~mpc_docking.opt.backends.STUDY_ONLY`: ``hpipm`` through CasADi), at Clarabel's
default ``eps``."""


def _direct_available(name: str) -> bool:
    made = STUDY_ONLY.get(name)
    if made is not None:
        check = getattr(made, "available", None)
        return bool(check()) if callable(check) else True
    return importlib.util.find_spec(name) is not None


@dataclass(frozen=True)
class Variant:
    """One solver configuration of the study."""

    name: str
    backend: str
    """``osqp``, ``clarabel`` or ``cvxpy:<solver>``."""
    settings: SolverSettings
    warm: bool = True
    legacy: bool = False
    """OSQP: without the row scaling and the active-set KKT polish (the backend before)."""


def check_solver_names(solvers: Sequence[str]) -> list[str]:
    """The requested solvers, stripped, lower case and each once (in order); raises
    ``ValueError`` for an empty list or a name that is no solver of this package or of
    cvxpy (an absent but known solver is skipped by :func:`variants`, a typo is an error)."""
    import cvxpy as cp

    known = {"osqp", "clarabel", *DIRECT_OPTIONAL} | {n.lower() for n in cp.settings.SOLVERS}
    names = list(dict.fromkeys(n.strip().lower() for n in solvers if n.strip()))
    if not names:
        raise ValueError("no solver to compare")
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"unknown solver {', '.join(map(repr, unknown))}: one of "
                         f"{', '.join(sorted(known))}")
    return names


def variants(solvers: Sequence[str]) -> tuple[list[Variant], list[str]]:
    """The variants of the requested solvers, and the requested solvers skipped (absent)."""
    import cvxpy as cp

    out: list[Variant] = []
    skipped: list[str] = []
    installed = {s.lower() for s in cp.installed_solvers()}
    for name in solvers:
        name = name.strip().lower()
        if name == "osqp":
            base = default_settings("osqp")
            out += [Variant("osqp", "osqp", base), Variant("osqp-cold", "osqp", base, False),
                    Variant("osqp-nopolish", "osqp", replace(base, polish=False)),
                    Variant("osqp-tight", "osqp", replace(base, eps=1e-7, max_iter=50_000)),
                    Variant("osqp-legacy", "osqp", base, legacy=True)]
        elif name == "clarabel":
            out.append(Variant("clarabel", "clarabel", default_settings("clarabel")))
        elif name in DIRECT_OPTIONAL and _direct_available(name):
            out.append(Variant(name, name, default_settings("clarabel")))
        elif name in STUDY_ONLY:
            skipped.append(name)
        elif name in installed:
            out.append(Variant(name, f"cvxpy:{name}", default_settings("clarabel")))
        else:
            skipped.append(name)
    return out, skipped


@dataclass(frozen=True)
class Corpus:
    """The subproblems recorded in one closed-loop run."""

    mode: str
    spec: SubproblemSpec
    scaling: Scaling
    records: list[SubproblemData]


def run_mode(mode: Mode) -> Literal["point", "synchronized"]:
    """The docking mode a corpus mode flies (the corridor: point mode with a corridor)."""
    return "synchronized" if mode == "synchronized" else "point"


def _controller(scenario: Scenario, mode: Mode, t_dock: float, solver: SolverName,
                backend: str | None = None) -> MpcController:
    """The controller ``run_closed_loop`` would build for ``mode`` (its keep-out margin
    included), on the study backend ``backend`` when given."""
    from mpc_docking.control.docking import MpcController
    from mpc_docking.sim.flight.options import keepout_margin

    ctrl = MpcController(scenario, t_dock=t_dock, solver=solver, mode=run_mode(mode),
                         corridor=CorridorSettings() if mode == "corridor" else None,
                         keepout_margin_m=keepout_margin(scenario))
    if backend is not None:
        ctrl.subproblem.backend_name = backend
    return ctrl


def record_corpus(scenario: Scenario, mode: Mode, t_dock: float) -> Corpus:
    """Fly ``scenario`` in ``mode`` with Clarabel and keep every subproblem's data."""
    from mpc_docking.sim.flight.manager import run_closed_loop

    ctrl = _controller(scenario, mode, t_dock, "clarabel")
    result = run_closed_loop(scenario, t_dock=t_dock, mode=run_mode(mode), controller=ctrl,
                             record_subproblems=True, corridor=ctrl.corridor)
    flat = result.subproblems or {}
    keys = sorted({k.split("/", 1)[0] for k in flat if "/" in k})
    records = [data_from_record({k.split("/", 1)[1]: v for k, v in flat.items()
                                 if k.startswith(key + "/")}) for key in keys]
    return Corpus(mode, ctrl.subproblem.spec, ctrl.subproblem.scaling, records)


def violation(prob: ConicProblem, z: FloatArray) -> float:
    """Largest violation of the rows and cones of ``prob`` at ``z`` (internal units)."""
    pat = prob.pattern
    r = np.zeros(prob.n_rows)
    np.add.at(r, pat.rows, prob.A_vals * z[pat.cols])
    worst = float(np.max(np.maximum(prob.lo - r, 0.0) + np.maximum(r - prob.hi, 0.0),
                         initial=0.0))
    if pat.cone_dims:
        e = prob.h.copy()
        np.add.at(e, pat.cone_rows, prob.G_vals * z[pat.cone_cols])
        start = 0
        for dim in pat.cone_dims:
            worst = max(worst, float(np.linalg.norm(e[start + 1:start + dim]) - e[start]))
            start += dim
    return worst


def _subproblem(corpus: Corpus, v: Variant) -> DirectSubproblem:
    if v.backend == "osqp":
        backend = OsqpBackend()
        backend.warm = v.warm
        if v.legacy:
            backend.row_scale, backend.kkt_steps = {}, None
        return DirectSubproblem(corpus.spec, corpus.scaling, backend=backend)
    if v.backend.startswith("cvxpy:"):
        return DirectSubproblem(corpus.spec, corpus.scaling,
                                backend=CvxpyBackend(v.backend.split(":", 1)[1]))
    return DirectSubproblem(corpus.spec, corpus.scaling, backend=v.backend)


class _ClarabelOn(ClarabelBackend):
    """Clarabel on the problem a backend accepting only ``cones`` gets (the reference of a
    QP solver: the corridor by its polyhedral inner approximation)."""

    def __init__(self, cones: frozenset[ConeKind]) -> None:
        super().__init__()
        self.cones = cones


def references(corpus: Corpus, cones: frozenset[ConeKind]) -> list[SubproblemSolution]:
    """The high-accuracy reference of every record, on the problem a backend accepting
    ``cones`` solves (a block with a choice of forms takes the one that backend gets)."""
    ref_sub = DirectSubproblem(corpus.spec, corpus.scaling, backend=_ClarabelOn(cones))
    ref_settings = SolverSettings(name="clarabel", eps=REFERENCE_EPS, max_iter=500)
    refs = []
    for d in corpus.records:
        ref_sub.update(d)
        refs.append(ref_sub.solve(ref_settings))
    return refs


def resolve_corpus(corpus: Corpus, vs: Sequence[Variant]) -> list[dict[str, Any]]:
    """Re-solve every record by every variant against the reference of the problem the
    variant gets (:func:`references`: the same for every variant but where a block has a
    choice of forms, the corridor); one row per solve."""
    refs_by: dict[frozenset[ConeKind], list[SubproblemSolution]] = {}
    rows: list[dict[str, Any]] = []
    for v in vs:
        sub = _subproblem(corpus, v)
        cones = frozenset(sub.backend(v.settings).cones & ClarabelBackend.cones)
        if cones not in refs_by:
            refs_by[cones] = references(corpus, cones)
        for i, (d, ref) in enumerate(zip(corpus.records, refs_by[cones], strict=True)):
            sub.update(d)
            row: dict[str, Any] = {"mode": corpus.mode, "record": i, "variant": v.name}
            try:
                sol = sub.solve(v.settings)
            except SubproblemError as exc:
                res = sub.last_result
                row.update(status=str(res.status.value) if res else "error",
                           solver_time_s=res.solve_time_s if res else np.nan,
                           total_time_s=np.nan, iterations=res.iterations if res else 0,
                           objective_gap=np.nan, max_violation=np.nan,
                           thrust_difference_N=np.nan, detail=str(exc))
                rows.append(row)
                continue
            res, prob = sub.last_result, sub.last_problem
            assert res is not None and prob is not None
            J = ref.cost_total
            row.update(status=sol.status, solver_time_s=res.solve_time_s,
                       total_time_s=sol.solve_time_s, iterations=sol.iterations,
                       objective_gap=abs(sol.cost_total - J) / max(1.0, abs(J)),
                       max_violation=violation(prob, res.z),
                       thrust_difference_N=float(np.max(np.abs(sol.v - ref.v))), detail="")
            rows.append(row)
    return rows


def solved(row: dict[str, Any]) -> bool:
    """Whether a row counts as solved (module docstring)."""
    return (row["status"] in ("optimal", "optimal_inaccurate")
            and row["objective_gap"] <= SOLVED_RTOL and row["max_violation"] <= SOLVED_VIOLATION)


def performance_profile(rows: Sequence[dict[str, Any]], names: Sequence[str],
                        key: str = "total_time_s") -> tuple[FloatArray, dict[str, FloatArray]]:
    """Dolan-More profiles: ``tau`` and, per variant, the fraction of problems it solves
    within ``tau`` times the fastest variant's time on that problem."""
    problems = sorted({(r["mode"], r["record"]) for r in rows})
    T = np.full((len(problems), len(names)), np.inf)
    index = {p: i for i, p in enumerate(problems)}
    for r in rows:
        if r["variant"] in names and solved(r):
            T[index[(r["mode"], r["record"])], list(names).index(r["variant"])] = r[key]
    best = np.min(T, axis=1, keepdims=True)
    ok = np.isfinite(best[:, 0])
    ratio = T[ok] / best[ok]
    finite = ratio[np.isfinite(ratio)]
    tau = np.geomspace(1.0, max(2.0, float(np.max(finite)) if finite.size else 2.0), 200)
    n = max(1, len(problems))
    return tau, {s: np.array([np.sum(ratio[:, j] <= t) / n for t in tau])
                 for j, s in enumerate(names)}


def _stats(values: Sequence[float]) -> dict[str, float]:
    a = np.asarray([v for v in values if np.isfinite(v)], dtype=float)
    if a.size == 0:
        return {"median": float("nan"), "p95": float("nan"), "max": float("nan")}
    return {"median": float(np.median(a)), "p95": float(np.percentile(a, 95)),
            "max": float(np.max(a))}


def summarize(rows: Sequence[dict[str, Any]], names: Sequence[str]) -> dict[str, Any]:
    """Per variant: time statistics, iterations, status counts, accuracy."""
    out: dict[str, Any] = {}
    for name in names:
        mine = [r for r in rows if r["variant"] == name]
        statuses: dict[str, int] = {}
        for r in mine:
            statuses[r["status"]] = statuses.get(r["status"], 0) + 1
        out[name] = {
            "solves": len(mine), "solved": sum(solved(r) for r in mine), "status": statuses,
            "solver_time_s": _stats([r["solver_time_s"] for r in mine]),
            "total_time_s": _stats([r["total_time_s"] for r in mine]),
            "iterations": _stats([float(r["iterations"]) for r in mine]),
            "objective_gap": _stats([r["objective_gap"] for r in mine]),
            "max_violation": _stats([r["max_violation"] for r in mine]),
            "thrust_difference_N": _stats([r["thrust_difference_N"] for r in mine]),
        }
    return out


def closed_loop(scenario: Scenario, solvers: Sequence[str], modes: Sequence[Mode],
                t_dock: float) -> list[dict[str, Any]]:
    """(b): the closed loop per direct solver and mode (a study-only backend, ``hpipm``,
    solves the controller's subproblems at Clarabel's controller settings; the multi-start's
    screening plans stay Clarabel's)."""
    from mpc_docking.sim.flight.manager import run_closed_loop

    rows = []
    for mode in modes:
        for solver in solvers:
            if solver in ("osqp", "clarabel"):
                settings_of: SolverName = check_solver_name(solver)
                ctrl = _controller(scenario, mode, t_dock, settings_of)
            elif solver in STUDY_ONLY and _direct_available(solver):
                settings_of = "clarabel"
                ctrl = _controller(scenario, mode, t_dock, settings_of, backend=solver)
            else:
                continue
            s = run_closed_loop(scenario, t_dock=t_dock, solver=settings_of,
                                mode=run_mode(mode), controller=ctrl,
                                corridor=ctrl.corridor).summary
            rows.append({"mode": mode, "solver": solver, "status": s.status,
                         "reason": s.reason, "docking_position_error_m":
                         s.docking_position_error_m, "docking_velocity_error_mps":
                         s.docking_velocity_error_mps, "attitude_error_deg":
                         s.attitude_error_deg, "rate_error_degps": s.rate_error_degps,
                         "cost": s.cost, "fallbacks": s.fallbacks,
                         "step_time_median_ms": s.step_time_median_ms,
                         "step_time_p95_ms": s.step_time_p95_ms})
    return rows


@dataclass(frozen=True)
class StudyResult:
    """Everything :func:`compare_solvers` computed."""

    rows: list[dict[str, Any]]
    summary: dict[str, Any]
    closed_loop: list[dict[str, Any]]
    variants: list[Variant]
    skipped: list[str]
    corpus_sizes: dict[str, int]
    """Records re-solved per corpus."""
    recorded_sizes: dict[str, int] | None = None
    """Records recorded per corpus (before ``stride`` and ``max_subproblems``)."""


def subsample(n: int, max_subproblems: int) -> list[int]:
    """Indices of ``max_subproblems`` records spread evenly over ``n`` (all when
    ``max_subproblems`` is 0 or at least ``n``)."""
    if max_subproblems <= 0 or max_subproblems >= n:
        return list(range(n))
    return sorted({int(i) for i in np.round(np.linspace(0, n - 1, max_subproblems))})


def compare_solvers(scenario: Scenario, solvers: Sequence[str], *,
                    modes: Sequence[Mode] = ("point",), t_dock: float | None = None,
                    stride: int = 1, loop: bool = True,
                    max_subproblems: int = 0) -> StudyResult:
    """Run the study (module docstring); ``stride``: re-solve every stride-th record;
    ``max_subproblems``: then at most this many per corpus, spread evenly (0: all)."""
    from mpc_docking.sim.limits import scheduled_docking_time

    td = scheduled_docking_time(scenario, t_dock)
    vs, skipped = variants(check_solver_names(solvers))
    if not vs:
        raise ValueError(f"none of the solvers {', '.join(skipped)} is installed: nothing "
                         "to compare")
    rows: list[dict[str, Any]] = []
    sizes: dict[str, int] = {}
    recorded: dict[str, int] = {}
    for mode in modes:
        corpus = record_corpus(scenario, mode, td)
        recorded[mode] = len(corpus.records)
        kept = corpus.records[::max(1, stride)]
        kept = [kept[i] for i in subsample(len(kept), max_subproblems)]
        corpus = replace(corpus, records=kept)
        sizes[mode] = len(corpus.records)
        rows += resolve_corpus(corpus, vs)
    names = [v.name for v in vs]
    cl = closed_loop(scenario, solvers, modes, td) if loop else []
    return StudyResult(rows, summarize(rows, names), cl, vs, skipped, sizes, recorded)


# ----------------------------------------------------------------------------------------
# outputs


def _csv(rows: Sequence[dict[str, Any]]) -> str:
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return buf.getvalue()


def _figures(result: StudyResult) -> list[tuple[str, Any, str]]:
    from matplotlib.figure import Figure

    names = [v.name for v in result.variants]
    tau, prof = performance_profile(result.rows, names)
    fig = Figure(figsize=(7.0, 4.5), layout="constrained")
    ax = fig.subplots()
    for name in names:
        ax.step(tau, prof[name], where="post", label=name)
    ax.set_xscale("log", base=2)
    ax.set_xlabel("tau (time / fastest time on the problem)")
    ax.set_ylabel("fraction of problems solved")
    ax.set_ylim(0.0, 1.02)
    ax.legend(fontsize=7)
    ecdf = Figure(figsize=(7.0, 4.5), layout="constrained")
    bx = ecdf.subplots()
    for name in names:
        t = np.sort([r["total_time_s"] * 1e3 for r in result.rows
                     if r["variant"] == name and solved(r)])
        if t.size:
            bx.step(t, np.arange(1, t.size + 1) / t.size, where="post", label=name)
    bx.set_xscale("log")
    bx.set_xlabel("solve time with the data update, ms")
    bx.set_ylabel("ECDF (solved records)")
    bx.legend(fontsize=7)
    return [("Performance profiles", fig,
             f"Dolan-More profiles of the solve time with the data update; solved = usable "
             f"status, objective within {SOLVED_RTOL:g} and violation within "
             f"{SOLVED_VIOLATION:g} of the Clarabel {REFERENCE_EPS:g} reference."),
            ("Solve-time ECDF", ecdf, "Empirical distribution of the solve times.")]


def report_pdf(result: StudyResult, scenario: Scenario) -> bytes:
    """The study's PDF: cover, per-variant table, closed-loop table, profiles, ECDFs."""
    from mpc_docking.report.builder import Column, KeyResult, ReportBuilder
    from mpc_docking.sim.flight.records import success_status

    b = ReportBuilder("mpc-docking solver comparison", footer=scenario.name)
    rows: list[KeyResult] = []
    medians = {name: float(s["total_time_s"]["median"]) for name, s in result.summary.items()
               if s["solved"]}
    fastest = min(medians, key=lambda k: medians[k]) if medians else None
    complete = [name for name, s in result.summary.items()
                if s["solves"] and s["solved"] == s["solves"]]
    fastest_all = min(complete, key=lambda k: medians[k]) if complete else None
    verdict = ""
    if fastest is not None:
        sf = result.summary[fastest]
        verdict = (f"fastest median: {fastest} ({sf['solved']}/{sf['solves']} solved to the "
                   f"reference); fastest solving every subproblem: {fastest_all or 'none'}")
    for name, s in result.summary.items():
        share = s["solved"] / s["solves"] if s["solves"] else float("nan")
        ratio = (f"; {medians[name] / medians[fastest]:.2g} x the fastest ({fastest})"
                 if fastest is not None and name in medians else "")
        rows.append(KeyResult(
            f"{name}: solved to the reference", f"{s['solved']}/{s['solves']}",
            "all (objective within the stated gap of Clarabel at 1e-10)",
            "ok" if share == 1.0 else ("warn" if share >= 0.9 else "fail"),
            f"median {1e3 * s['total_time_s']['median']:.2f} ms, p95 "
            f"{1e3 * s['total_time_s']['p95']:.2f} ms{ratio}"))
    for r in result.closed_loop:
        expected = success_status(run_mode(r["mode"]))  # the corridor flies point mode
        rows.append(KeyResult(f"closed loop {r['mode']} / {r['solver']}", str(r["status"]),
                              expected, "ok" if r["status"] == expected else "fail",
                              f"cost {r['cost']:.6g}, step p95 {r['step_time_p95_ms']:.1f} ms, "
                              f"{r['fallbacks']} fallbacks"))
    b.key_results_page(f"Solver comparison: {scenario.name}", rows, status="compared",
                       reason=verdict,
                       subtitle=("Recorded closed-loop subproblems re-solved by every solver "
                                 "on identical data, against Clarabel at "
                                 f"{REFERENCE_EPS:g}; closed-loop runs per solver."), facts=[
        ("corpora", ", ".join(
            f"{m}: {n} subproblems" + (
                f" (of {result.recorded_sizes[m]} recorded, evenly spread)"
                if result.recorded_sizes and result.recorded_sizes.get(m, n) != n else "")
            for m, n in result.corpus_sizes.items())),
        ("variants", ", ".join(v.name for v in result.variants)),
        ("skipped (not installed)", ", ".join(result.skipped) or "none")])
    cols = [Column("variant", 1.3), Column("solved", 0.8, "right"),
            Column("t med [ms]", 0.9, "right"), Column("t p95 [ms]", 0.9, "right"),
            Column("t max [ms]", 0.9, "right"), Column("solver med [ms]", 1.0, "right"),
            Column("iters med", 0.8, "right"), Column("gap max", 0.9, "right"),
            Column("viol max", 0.9, "right"), Column("dv max [N]", 0.9, "right")]
    table = []
    for name, s in result.summary.items():
        table.append([name, f"{s['solved']}/{s['solves']}",
                      f"{1e3 * s['total_time_s']['median']:.2f}",
                      f"{1e3 * s['total_time_s']['p95']:.2f}",
                      f"{1e3 * s['total_time_s']['max']:.2f}",
                      f"{1e3 * s['solver_time_s']['median']:.2f}",
                      f"{s['iterations']['median']:.0f}", f"{s['objective_gap']['max']:.1e}",
                      f"{s['max_violation']['max']:.1e}",
                      f"{s['thrust_difference_N']['max']:.1e}"])
    b.table_page("Re-solved corpora", cols, table, note=(
        "t: solve with the data assembly and update; solver: the solver call alone; gap: "
        "objective difference to the reference relative to max(1, |J|); viol: largest row or "
        "cone violation in scaled units; dv: largest thrust difference to the reference."))
    if result.closed_loop:
        ccols = [Column("mode", 1.0), Column("solver", 0.9), Column("status", 0.9),
                 Column("|e_p| [m]", 0.9, "right"), Column("|e_v| [m/s]", 0.9, "right"),
                 Column("cost", 0.9, "right"), Column("fallbacks", 0.8, "right"),
                 Column("step p95 [ms]", 0.9, "right")]
        crow = [[r["mode"], r["solver"], r["status"], f"{r['docking_position_error_m']:.2e}",
                 f"{r['docking_velocity_error_mps']:.2e}", f"{r['cost']:.6g}",
                 str(r["fallbacks"]), f"{r['step_time_p95_ms']:.1f}"]
                for r in result.closed_loop]
        b.table_page("Closed loop per solver", ccols, crow)
    for title, fig, caption in _figures(result):
        b.figure_page(title, fig, caption)
    return b.render()


def _parquet(rows: Sequence[dict[str, Any]]) -> bytes:
    """The per-solve rows as a Parquet file (typed columns: the CSV's, for pandas, polars,
    duckdb or pyarrow)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    buf = io.BytesIO()
    pq.write_table(pa.Table.from_pylist(list(rows)), buf)
    return buf.getvalue()


def write_outputs(result: StudyResult, scenario: Scenario, out: Path) -> list[Path]:
    """comparison.json, comparison.csv, comparison.parquet (the CSV's rows, typed) and
    comparison.pdf in ``out`` (atomic writes)."""
    pdf = report_pdf(result, scenario)
    summary = {"scenario": scenario.name, "corpus_sizes": result.corpus_sizes,
               "recorded_sizes": result.recorded_sizes,
               "variants": [{**asdict(v), "settings": asdict(v.settings)}
                            for v in result.variants],
               "skipped": result.skipped, "per_variant": result.summary,
               "closed_loop": result.closed_loop, "reference_eps": REFERENCE_EPS,
               "solved_rtol": SOLVED_RTOL, "solved_violation": SOLVED_VIOLATION,
               "median_ratio_to_fastest": _ratios(result)}
    return [write_json(out / "comparison.json", summary),
            atomic_write_text(out / "comparison.csv", _csv(result.rows)),
            atomic_write_bytes(out / "comparison.parquet", _parquet(result.rows)),
            atomic_write_bytes(out / "comparison.pdf", pdf)]


def load_outputs(out: Path) -> StudyResult:
    """The study saved by :func:`write_outputs` in ``out`` (comparison.json and .csv), to
    re-render its PDF with the current report code (``python -m mpc_docking.studies.solver_study
    DIR``) without re-solving anything."""
    import pandas as pd

    saved = json.loads((out / "comparison.json").read_text(encoding="utf-8"))
    table = pd.read_csv(out / "comparison.csv", keep_default_na=False, dtype=str)
    for c in ("record", "solver_time_s", "total_time_s", "iterations", "objective_gap",
              "max_violation", "thrust_difference_N"):
        table[c] = pd.to_numeric(table[c], errors="coerce")  # "" (no solution): NaN
    table["record"] = table["record"].astype(int)
    rows = [{k: (v.item() if hasattr(v, "item") else v) for k, v in r.items()}
            for r in table.to_dict(orient="records")]
    fields = {f.name for f in dataclasses.fields(SolverSettings)}
    vs = [Variant(name=v["name"], backend=v["backend"],
                  settings=SolverSettings(**{k: x for k, x in v["settings"].items()
                                             if k in fields}),
                  warm=v.get("warm", True), legacy=v.get("legacy", False))
          for v in saved["variants"]]
    return StudyResult(rows=rows, summary=saved["per_variant"],
                       closed_loop=saved["closed_loop"], variants=vs, skipped=saved["skipped"],
                       corpus_sizes=saved["corpus_sizes"],
                       recorded_sizes=saved.get("recorded_sizes"))


def _rerender(argv: Sequence[str] | None = None) -> int:
    """``python -m mpc_docking.studies.solver_study DIR SCENARIO``: comparison.pdf of a saved study
    re-rendered (the solves are not repeated)."""
    import sys

    from mpc_docking.scenario import load_scenario

    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 2:
        print("usage: python -m mpc_docking.studies.solver_study STUDY_DIR SCENARIO",
              file=sys.stderr)
        return 2
    out = Path(args[0])
    result = load_outputs(out)
    atomic_write_bytes(out / "comparison.pdf", report_pdf(result, load_scenario(args[1])))
    print(f"wrote {out / 'comparison.pdf'}")
    return 0


def _ratios(result: StudyResult) -> dict[str, float]:
    """Median over the records solved by both of a variant's time over the fastest
    variant's median (the table's headline ratio)."""
    med = {n: s["total_time_s"]["median"] for n, s in result.summary.items()}
    finite = [m for m in med.values() if np.isfinite(m)]
    if not finite:
        return {}
    best = min(finite)
    return {n: (m / best if np.isfinite(m) else float("nan")) for n, m in med.items()}


__all__ = ["MODES", "StudyResult", "compare_solvers", "performance_profile", "subsample",
           "write_outputs"]


if __name__ == "__main__":
    raise SystemExit(_rerender())
