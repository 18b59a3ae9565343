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
from mpc_docking.util.lazy import installed

if TYPE_CHECKING:
    from mpc_docking.control.docking import MpcController
    from mpc_docking.report.builder import ReportBuilder
    from mpc_docking.report.tables import KeyResult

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
    return installed(name)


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
    """(b): the closed loop per direct solver and mode: OSQP, Clarabel and PIQP at the
    controller's settings of each (:func:`~mpc_docking.control.docking.mpc_solver_settings`,
    as ``mpc-docking run --solver`` flies them); a study-only backend, ``hpipm``, solves the
    controller's subproblems at Clarabel's controller settings; the multi-start's screening
    plans stay Clarabel's)."""
    from mpc_docking.sim.flight.manager import run_closed_loop

    rows = []
    for mode in modes:
        for solver in solvers:
            if solver in ("osqp", "clarabel", "piqp") and _direct_available(solver):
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
    provenance: dict[str, Any] | None = None
    """Where and with what the study ran (:func:`study_provenance`): commit, machine,
    Python and solver versions, the date."""


SOLVER_PACKAGES = ("osqp", "clarabel", "piqp", "casadi", "scs", "cvxpy", "numpy", "scipy")
"""The packages whose versions the study records."""


def study_provenance() -> dict[str, Any]:
    """The commit, the machine (platform, cores), Python and the solver packages' versions,
    and the UTC date: recorded when the study runs, shown on its page 1 (a re-render keeps
    them)."""
    import importlib.metadata
    import os
    import platform
    from datetime import UTC, datetime

    from mpc_docking.util.provenance import git_commit

    versions = {}
    for name in SOLVER_PACKAGES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return {"git_commit": git_commit(), "machine": f"{platform.platform()}, "
            f"{os.cpu_count()} cores", "python": platform.python_version(),
            "versions": versions,
            "date_utc": datetime.now(UTC).strftime("%Y-%m-%d %H:%M")}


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
    return StudyResult(rows, summarize(rows, names), cl, vs, skipped, sizes, recorded,
                       study_provenance())


# ----------------------------------------------------------------------------------------
# outputs


def _csv(rows: Sequence[dict[str, Any]]) -> str:
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return buf.getvalue()


def per_corpus(result: StudyResult) -> dict[str, dict[str, Any]]:
    """:func:`summarize` of each corpus alone (a pooled figure hides where a solver fails:
    the synchronized corpus is the one the campaign flies)."""
    names = [v.name for v in result.variants]
    return {mode: summarize([r for r in result.rows if r["mode"] == mode], names)
            for mode in result.corpus_sizes}


def verdicts(result: StudyResult) -> list[str]:
    """Per corpus, which variant wins and by what ratio: the fastest median among those
    that solve every record to the reference, against Clarabel and the runner-up; the
    fastest of all when it leaves records unsolved, with how many."""
    out = []
    for mode, summary in per_corpus(result).items():
        med = {n: float(x["total_time_s"]["median"]) for n, x in summary.items()
               if x["solves"] and np.isfinite(x["total_time_s"]["median"])}
        complete = sorted((med[n], n) for n, x in summary.items()
                          if n in med and x["solves"] and x["solved"] == x["solves"])
        if not complete:
            out.append(f"{mode}: no variant solves every record to the reference.")
            continue
        t_best, best = complete[0]
        text = f"{mode} ({summary[best]['solves']} subproblems): {best} wins among the " \
            f"variants that solve all, median {1e3 * t_best:.2f} ms"
        if "clarabel" in med and best != "clarabel":
            text += f", {t_best / med['clarabel']:.2f} x Clarabel's"
        if len(complete) > 1:
            text += f", {t_best / complete[1][0]:.2f} x the runner-up {complete[1][1]}'s"
        fastest = min(med, key=lambda n: med[n])
        if fastest != best:
            x = summary[fastest]
            text += (f"; {fastest} is faster ({med[fastest] / t_best:.2f} x) but leaves "
                     f"{x['solves'] - x['solved']} of {x['solves']} unsolved")
        out.append(text + ".")
    return out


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
    modes = list(result.corpus_sizes)
    ecdf = Figure(figsize=(7.0, 2.6 * max(1, len(modes))), layout="constrained")
    axes = ecdf.subplots(max(1, len(modes)), 1, squeeze=False)[:, 0]
    for bx, mode in zip(axes, modes, strict=False):
        for name in names:
            mine = [r for r in result.rows if r["variant"] == name and r["mode"] == mode]
            t = np.sort([r["total_time_s"] * 1e3 for r in mine if solved(r)])
            if mine and t.size:  # normalized by every solve: the failures keep it below 1
                bx.step(np.r_[t, t[-1]], np.r_[np.arange(1, t.size + 1), t.size] / len(mine),
                        where="post", label=f"{name} ({t.size}/{len(mine)})")
        bx.set_xscale("log")
        bx.set_ylim(0.0, 1.02)
        bx.set_ylabel(f"{mode}: share solved")
        bx.legend(fontsize=6, ncol=2, loc="lower right")
    axes[-1].set_xlabel("solve time with the data update, ms")
    return [("Performance profiles", fig,
             f"Dolan-More profiles of the solve time with the data update over the three "
             f"corpora; solved = usable status, objective within {SOLVED_RTOL:g} and "
             f"violation within {SOLVED_VIOLATION:g} of the Clarabel {REFERENCE_EPS:g} "
             "reference."),
            ("Solve-time ECDF per corpus", ecdf,
             "Share of the corpus's subproblems solved to the reference within a time, per "
             "corpus: each curve is normalized by all of the variant's solves, so a solver "
             "that fails some ends below 1 (the legend gives solved/solves).")]


def _settings_rows(result: StudyResult) -> list[list[str]]:
    rows = []
    for v in result.variants:
        st = v.settings
        own = v.backend.startswith("cvxpy:")
        rows.append([v.name, v.backend, "solver's" if own else f"{st.eps:g}",
                     f"{st.max_iter:g}" if st.max_iter and not own else "solver's",
                     "yes" if v.warm else "no",
                     "no" if not st.polish else "yes" if v.backend == "osqp" else "-"])
    return rows


def _key_results(result: StudyResult) -> list[KeyResult]:
    """Page 1's rows: per variant, the share solved to the reference per corpus; per
    solver, the closed-loop runs' status against their success."""
    from mpc_docking.report.tables import KeyResult
    from mpc_docking.sim.flight.records import success_status

    rows: list[KeyResult] = []
    corpora = per_corpus(result)
    modes = list(corpora)
    for v in result.variants:
        per = [corpora[m][v.name] for m in modes if corpora[m][v.name]["solves"]]
        if not per:
            continue
        share = min(x["solved"] / x["solves"] for x in per)
        said = [sum(n for st, n in x["status"].items()
                    if st in ("optimal", "optimal_inaccurate")) for x in per]
        rows.append(KeyResult(
            f"{v.name}: solved to the reference ({' / '.join(modes)})",
            " / ".join(f"{x['solved']}/{x['solves']}" for x in per), "all",
            "ok" if share == 1.0 else ("warn" if share >= 0.9 else "fail"),
            "median " + " / ".join(f"{1e3 * x['total_time_s']['median']:.1f}" for x in per)
            + " ms; said optimal " + " / ".join(map(str, said))))
    for solver in dict.fromkeys(r["solver"] for r in result.closed_loop):
        mine = [r for r in result.closed_loop if r["solver"] == solver]
        expected = [success_status(run_mode(r["mode"])) for r in mine]  # corridor: point
        rows.append(KeyResult(
            f"closed loop / {solver} ({' / '.join(r['mode'] for r in mine)})",
            " / ".join(str(r["status"]) for r in mine), " / ".join(expected),
            "ok" if all(r["status"] == e for r, e in zip(mine, expected, strict=True))
            else "fail",
            "cost " + " / ".join(f"{r['cost']:.6g}" for r in mine) + "; step p95 "
            + " / ".join(f"{r['step_time_p95_ms']:.0f}" for r in mine) + " ms"))
    return rows


def _front_page(b: ReportBuilder, result: StudyResult, scenario: Scenario) -> None:
    """Page 1: the key results, the verdict per corpus, what solved means, where and with
    which versions the study ran."""
    prov = result.provenance or {}
    versions = prov.get("versions", {})
    b.key_results_page(
        f"Solver comparison: {scenario.name}", _key_results(result), status="compared",
        reason=" ".join(verdicts(result)),
        subtitle=("Recorded closed-loop subproblems re-solved by every solver on identical "
                  f"data, against Clarabel at {REFERENCE_EPS:g}, per corpus; closed-loop "
                  "runs per solver."),
        facts=[("corpora", ", ".join(
                   f"{m}: {n} subproblems" + (
                       f" (of {result.recorded_sizes[m]} recorded, evenly spread)"
                       if result.recorded_sizes and result.recorded_sizes.get(m, n) != n
                       else "")
                   for m, n in result.corpus_sizes.items())),
               ("solved means", f"usable status, objective within {SOLVED_RTOL:g} "
                f"(relative to max(1, |J|)) and violation within {SOLVED_VIOLATION:g} of "
                "the reference; a solver's own 'optimal' is counted apart"),
               ("ran at", f"commit {prov.get('git_commit', '?')}, "
                f"{prov.get('date_utc', '?')} UTC, {prov.get('machine', '?')}, Python "
                f"{prov.get('python', '?')}"),
               ("versions", ", ".join(f"{k} {v}" for k, v in versions.items()) or "?"),
               ("skipped (not installed)", ", ".join(result.skipped) or "none")])


def _settings_page(b: ReportBuilder, result: StudyResult) -> None:
    """The page of every variant's settings."""
    from mpc_docking.report.tables import Column

    b.table_page("Solver settings", [
        Column("variant", 1.3), Column("backend", 1.1), Column("tolerance", 0.8, "right"),
        Column("max iter", 0.8, "right"),
        Column("warm start", 0.7), Column("polish", 0.6)], _settings_rows(result),
        intro=("Each solver at the tolerance the MPC uses it with (mpc_docking.opt.solvers."
               "default_settings): the interior-point solvers (Clarabel, PIQP, HPIPM) at "
               "1e-8; OSQP, a first-order ADMM, at 1e-5 with at most 5000 iterations (its "
               "staged solve ends on a polished KKT point: the like-for-like comparison at "
               "a tighter tolerance is osqp-tight, 1e-7 and 50 000 iterations); solvers "
               "through cvxpy (SCS, ...) at their own defaults, their times including "
               "cvxpy's canonicalization. Not like-for-like tolerances, then, but each "
               "solver as the controller would run it; 'solved' is judged against one "
               "reference for all."))


def _corpus_pages(b: ReportBuilder, result: StudyResult) -> None:
    """A table page per corpus: every variant's solves, times, iterations, gaps."""
    from mpc_docking.report.tables import Column

    cols = [Column("variant", 1.3), Column("solved", 0.8, "right"),
            Column("said optimal", 0.8, "right"),
            Column("t med [ms]", 0.9, "right"), Column("t p95 [ms]", 0.9, "right"),
            Column("t max [ms]", 0.9, "right"), Column("solver med [ms]", 1.0, "right"),
            Column("iters med", 0.8, "right"), Column("gap max", 0.9, "right"),
            Column("viol max", 0.9, "right")]
    for mode, summary in per_corpus(result).items():
        table = []
        for name, x in summary.items():
            if not x["solves"]:
                continue
            usable = sum(n for st, n in x["status"].items()
                         if st in ("optimal", "optimal_inaccurate"))
            table.append([name, f"{x['solved']}/{x['solves']}", str(usable),
                          f"{1e3 * x['total_time_s']['median']:.2f}",
                          f"{1e3 * x['total_time_s']['p95']:.2f}",
                          f"{1e3 * x['total_time_s']['max']:.2f}",
                          f"{1e3 * x['solver_time_s']['median']:.2f}",
                          f"{x['iterations']['median']:.0f}",
                          f"{x['objective_gap']['max']:.1e}",
                          f"{x['max_violation']['max']:.1e}"])
        b.table_page(f"Corpus: {mode}", cols, table, note=(
            "solved: to the reference (page 1); said optimal: the solver's own status "
            "optimal or optimal_inaccurate; t: solve with the data assembly and update; "
            "solver: the solver call alone; gap: objective difference to the reference "
            "relative to max(1, |J|); viol: largest row or cone violation in scaled units."))


def _closed_loop_page(b: ReportBuilder, result: StudyResult) -> None:
    """The closed-loop runs per solver (none: no page)."""
    from mpc_docking.report.tables import Column

    if not result.closed_loop:
        return
    ccols = [Column("mode", 1.0), Column("solver", 0.9), Column("status", 0.9),
             Column("|e_p| [m]", 0.9, "right"), Column("|e_v| [m/s]", 0.9, "right"),
             Column("cost", 0.9, "right"), Column("fallbacks", 0.8, "right"),
             Column("step med [ms]", 0.9, "right"), Column("step p95 [ms]", 0.9, "right")]
    crow = [[r["mode"], r["solver"], r["status"], f"{r['docking_position_error_m']:.2e}",
             f"{r['docking_velocity_error_mps']:.2e}", f"{r['cost']:.6g}",
             str(r["fallbacks"]), f"{r['step_time_median_ms']:.1f}",
             f"{r['step_time_p95_ms']:.1f}"]
            for r in result.closed_loop]
    b.table_page("Closed loop per solver", ccols, crow, intro=(
        "The scenario flown by the MPC with each solver at its controller settings "
        "(mpc-docking run --solver S); step times are wall times of the whole control "
        "step on the machine of page 1."))


def report_pdf(result: StudyResult, scenario: Scenario) -> bytes:
    """The study's PDF: page 1 with the verdict per corpus, the settings, commit, machine
    and versions; a table per corpus; the closed loop per solver; profiles, ECDFs."""
    from mpc_docking.report.builder import ReportBuilder

    b = ReportBuilder("mpc-docking solver comparison", footer=scenario.name)
    _front_page(b, result, scenario)
    _settings_page(b, result)
    _corpus_pages(b, result)
    _closed_loop_page(b, result)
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
               "median_ratio_to_fastest": _ratios(result),
               "per_corpus": per_corpus(result), "provenance": result.provenance}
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
                       recorded_sizes=saved.get("recorded_sizes"),
                       provenance=saved.get("provenance"))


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
