"""Trying harder on a campaign's ``not_dockable`` runs: are they really not dockable?

A run is declared ``not_dockable`` with the reason the closed loop computed: a necessary
condition of the capture failed at the window it was aiming at (the capture state out of
reach with the thrust box, the target's angular momentum out of reach with the torque box).
That is a certificate for one window, judged online.  :func:`recheck_run` looks again, with
more time and more means than the controller had, for a capture the run could have made:

* the independent NLP (:func:`mpc_docking.guidance.nlp.solve_docking_nlp`, CasADi/IPOPT, exact
  Hessian) of the run's own truth (its dispersed start state, inertias and mass) on the
  controller's discretization, from every start of the synchronized multi-start (point
  mode: the fly-around guess);
* at the scheduled docking time, at the next capture windows (one target rotation
  ``2 pi / |w_T|`` apart, as the closed loop re-plans) and with a longer horizon
  (:data:`LONGER_HORIZON` times the scheduled time).

A capture IPOPT solves (success, largest constraint violation at most
:data:`FEASIBLE_VIOLATION`) at the scheduled time *refutes* the declaration (the run's own
window was in reach); one only at a later time is a ``later_window`` (the declaration held
for the run's window, the case docks later: a longer tf or more capture windows); none
*confirms* it, in the sense that an NLP solver from every start at every docking time found
no capture within :data:`IPOPT_MAX_ITER` iterations -- strong evidence, not a proof.
Runs declared after a thruster axis degraded are ``not_checked``: the NLP has one thrust
bound for every axis and no fault time, so it cannot pose their problem.

``mpc-docking campaign ... --check-not-dockable K`` checks a seeded sample of ``K`` of a
campaign's not_dockable runs (the same sample for the same campaign seed), keeps each
outcome in ``DIR/not_dockable_check.json`` (a re-run checks only the runs not yet checked)
and puts the counts and the table in the summary and the report.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from mpc_docking.campaign.dispersions import draw_run
from mpc_docking.errors import MpcDockingError
from mpc_docking.guidance.docking import docking_model
from mpc_docking.sim.dockability import window_gap

CHECK_FILE = "not_dockable_check.json"
IPOPT_MAX_ITER = 500
"""IPOPT iterations per solve (the planner's NLP converges in 20-80 on dockable cases; an
infeasible one ends in restoration failure or at this cap)."""
FEASIBLE_VIOLATION = 1e-6
"""Largest constraint violation (m, m/s, N, N m, rad/s) of a capture that refutes."""
NEXT_WINDOWS = 2
"""Capture windows after the scheduled one tried (one target rotation apart)."""
LONGER_HORIZON = 1.5
"""A longer horizon tried as well: this times the scheduled docking time."""
Verdict = Literal["confirmed", "refuted", "later_window", "not_checked"]
VERDICTS: tuple[Verdict, ...] = ("confirmed", "refuted", "later_window", "not_checked")


@dataclass(frozen=True)
class RecheckOutcome:
    """What trying harder found for one not_dockable run."""

    index: int
    declared: str
    """The run's not_dockable reason."""
    verdict: Verdict
    detail: str
    windows_s: list[float]
    """Docking times tried, s."""
    solves: int
    """IPOPT solves made."""
    dockable_tf_s: float | None = None
    """The docking time of the capture found (refuted), s."""
    cost: float | None = None
    """Its cost (the closed loop's J)."""
    wall_s: float = 0.0


def require_nlp(what: str) -> None:
    """Raise :class:`~mpc_docking.guidance.nlp.CasadiUnavailableError` (one line naming ``what``)
    when CasADi is absent: checked before a campaign flies, not after it."""
    from mpc_docking.guidance.nlp import CasadiUnavailableError, casadi_available

    if not casadi_available():
        raise CasadiUnavailableError(f"{what} needs CasADi/IPOPT: pip install "
                                     "'mpc-docking[nlp]'")


def windows(t_dock: float, rate_radps: float, min_gap_s: float) -> list[float]:
    """Docking times to try: ``t_dock``, the next :data:`NEXT_WINDOWS` windows (as the
    closed loop spaces them, :func:`~mpc_docking.sim.dockability.window_gap`) and
    :data:`LONGER_HORIZON` ``t_dock``."""
    gap = window_gap(rate_radps, t_dock, min_gap_s)
    out = [t_dock + k * gap for k in range(NEXT_WINDOWS + 1)] + [LONGER_HORIZON * t_dock]
    return sorted(set(round(t, 6) for t in out))


def recheck_run(spec: Any, index: int, declared: str, *,
                max_iter: int = IPOPT_MAX_ITER) -> RecheckOutcome:
    """Try harder on run ``index`` of campaign ``spec`` (a
    :class:`~mpc_docking.campaign.spec.CampaignSpec`), declared not_dockable for
    ``declared`` (module docstring).  Needs CasADi (the ``nlp`` extra)."""
    from mpc_docking.guidance.nlp import solve_docking_nlp
    from mpc_docking.guidance.synchronized import synchronized_guess, synchronized_starts
    from mpc_docking.sim.limits import scheduled_docking_time

    t0 = time.perf_counter()
    _, nominal = spec.case(index)
    if "degraded thrusters" in declared:
        return RecheckOutcome(index, declared, "not_checked",
                              "declared after a thruster axis degraded: the NLP has one thrust "
                              "bound for every axis and no fault time", [], 0)
    truth = draw_run(nominal, spec.seed, index).scenario
    model = docking_model(truth)
    t_dock = scheduled_docking_time(nominal)
    from mpc_docking.control.docking import horizon_intervals

    mpc = nominal.mpc
    n = horizon_intervals(model, t_dock, spec.mode)  # the controller's discretization
    rate = float(np.linalg.norm(model.xa0_target[:3]))
    tried = windows(t_dock, rate, mpc.min_horizon_intervals * mpc.control_period_s)
    sync = spec.mode == "synchronized"
    solves = 0
    failures: list[str] = []
    for tf in tried:
        t = np.linspace(0.0, tf, n + 1)
        guesses = ([synchronized_guess(model, t, model.x0, model.xa0_servicer,
                                       model.predict_target(t), s)
                    for s in synchronized_starts()] if sync else [None])
        for guess in guesses:
            solves += 1
            try:
                r = solve_docking_nlp(truth, n, tf, guess, synchronized=sync,
                                      ipopt_options={"max_iter": max_iter})
            except MpcDockingError:
                raise  # CasADi absent: nothing can be checked
            except Exception as exc:  # an IPOPT or CasADi failure: a solve without capture
                failures.append(f"{type(exc).__name__}: {exc}")
                continue
            if r.success and r.max_violation <= FEASIBLE_VIOLATION:
                own = tf == tried[0]  # the scheduled time (the windows are ascending)
                return RecheckOutcome(
                    index, declared, "refuted" if own else "later_window",
                    f"IPOPT found a {'synchronized ' if sync else ''}capture at tf = {tf:g} s "
                    f"(cost {r.cost:.6g}, violation {r.max_violation:.1e})"
                    + ("" if own else f"; none at the scheduled {tried[0]:g} s"), tried,
                    solves, tf, r.cost, time.perf_counter() - t0)
    if failures and len(failures) == solves:  # nothing was checked
        return RecheckOutcome(index, declared, "not_checked",
                              f"every one of the {solves} IPOPT solves raised, the first: "
                              f"{failures[0]}", tried, solves, wall_s=time.perf_counter() - t0)
    return RecheckOutcome(
        index, declared, "confirmed",
        f"no capture from {solves} IPOPT solves ({len(guesses)} starts x {len(tried)} "
        f"docking times {', '.join(f'{x:g}' for x in tried)} s; at most {max_iter} "
        "iterations each" + (f"; {len(failures)} raised, the first: {failures[0]}"
                             if failures else "") + ")",
        tried, solves, wall_s=time.perf_counter() - t0)


def sample_not_dockable(table_cols: dict[str, list[Any]], seed: int, k: int) -> list[int]:
    """A seeded sample of at most ``k`` not_dockable run indices (sorted)."""
    nd = sorted(int(i) for i, s in zip(table_cols["index"], table_cols["status"], strict=True)
                if s == "not_dockable")
    if k <= 0 or not nd:
        return []
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x6E64]))
    return sorted(int(i) for i in rng.choice(nd, size=min(k, len(nd)), replace=False))


def recheck_campaign(spec: Any, root: Path, table_cols: dict[str, list[Any]], k: int,
                     *, log: Any = print) -> dict[str, Any]:
    """Check a sample of ``k`` not_dockable runs (kept in ``root/CHECK_FILE``, runs already
    checked there are not checked again) and return the summary's block."""
    from mpc_docking.util.io import write_json

    path = Path(root) / CHECK_FILE
    kept: dict[str, Any] = {}
    if path.exists():
        saved = json.loads(path.read_text(encoding="utf-8"))
        if saved.get("identity") == spec.identity():
            kept = dict(saved.get("runs", {}))
    reasons = {int(i): str(r) for i, r, s in zip(table_cols["index"], table_cols["reason"],
                                                 table_cols["status"], strict=True)
               if s == "not_dockable"}
    sample = sample_not_dockable(table_cols, spec.seed, k)
    for j, index in enumerate(sample):
        if str(index) in kept:
            continue
        # before the work too: one check is an IPOPT multi-start per window (minutes)
        log(f"  checking not_dockable run {index} ({j + 1} of {len(sample)}) with IPOPT ...")
        try:
            out = recheck_run(spec, index, reasons[index])
        except MpcDockingError as exc:  # e.g. CasADi absent: say so, check nothing more
            raise MpcDockingError(f"--check-not-dockable: {exc}") from None
        kept[str(index)] = asdict(out)
        log(f"  not_dockable run {index}: {out.verdict} ({out.detail}; {out.wall_s:.0f} s)")
        write_json(path, {"identity": spec.identity(), "runs": kept})  # after every run
    runs = [kept[str(i)] for i in sample]
    counts: dict[str, int] = {v: sum(r["verdict"] == v for r in runs) for v in VERDICTS}
    return {"sampled": len(sample), "not_dockable": len(reasons), **counts, "runs": runs}
