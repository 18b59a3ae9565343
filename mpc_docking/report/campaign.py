"""The campaign report (``DIR/report.pdf`` of ``mpc-docking campaign``).

Reads the campaign's rows and ``summary.json`` (computed by
:func:`mpc_docking.campaign.results.campaign_summary`); computes nothing but the plots:
success rate with its Wilson interval, counts per status and reason, docking errors against
the capture box, delta-v, cost, minimum separation and solve-time distributions, the worst
runs with the command that re-flies each, and in grid mode the success map beside the
physical bound (:mod:`mpc_docking.campaign.envelope`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mpc_docking.report import campaign_views as views
from mpc_docking.report.builder import ReportBuilder
from mpc_docking.report.scaffold import provenance_rows, report_footer
from mpc_docking.report.style import style_context
from mpc_docking.report.tables import Column, KeyResult

if TYPE_CHECKING:
    import pyarrow as pa
    from matplotlib.figure import Figure

    from mpc_docking.scenario import Scenario



def _num(value: float | None) -> str:
    return "-" if value is None else f"{value:.3g}"


def _distributions_figure(cols: dict[str, list[Any]], summary: dict[str, Any]) -> Figure:
    fig, ax = views.figure(2, 2, 3.0)
    keepout = views.column(cols, "keepout_m")
    items = [("delta_v_mps", "delta-v [m/s]"), ("cost", "cost (Bolza)"),
             ("min_separation_m", "minimum CoM separation [m]"), ("solve_time_p99_ms",
                                                                 "run's solve-time p99 [ms]")]
    for a, (name, label) in zip(ax.ravel(), items, strict=True):
        v = views.column(cols, name)
        v = v[np.isfinite(v)]
        if v.size:
            a.hist(v, bins=min(30, max(5, v.size // 3)), color="tab:blue", alpha=0.8)
        if name == "min_separation_m" and keepout.size and np.isfinite(keepout[0]):
            a.axvline(float(keepout[0]), color="tab:red", linestyle="--", label="keep-out")
            a.legend(fontsize=7)
        a.set_xlabel(label)
        a.set_ylabel("runs")
        a.grid(True, alpha=0.3)
    return fig


def _envelope_figure(cols: dict[str, list[Any]], summary: dict[str, Any],
                     nominal: Scenario) -> Figure:
    """Success fraction per cell over (rate, thrust authority) with the bound's parabolas;
    with a ``range`` axis, beside it the success fraction over (the other axis, range)."""
    bound = summary["physical_bound"]
    names = summary["grid_cells"]["names"]
    status = np.array([s == summary["success_status"] for s in cols["status"]])
    cell = np.asarray(cols["cell"], dtype=int)
    mass = nominal.servicer.mass_kg
    cells = [tuple(c) for c in summary["grid_cells"]["values"]]
    frac = np.array([status[cell == c].mean() if np.any(cell == c) else np.nan
                     for c in range(len(cells))])
    vals = {n: np.array([c[i] for c in cells]) for i, n in enumerate(names)}
    x = vals.get("rate", np.full(len(cells), bound["rate_degps"]))
    y = vals["thrust"] / mass if "thrust" in vals else np.full(
        len(cells), nominal.servicer.max_thrust_N / mass)
    ranged = "range" in vals
    fig, ax = views.figure(1, 2 if ranged else 1, 5.0)
    a = ax[0][0]
    mx, my, mf = x, y, frac
    if ranged:  # one marker per (rate, authority): the success averaged over the ranges
        keys = sorted(set(zip(x.tolist(), y.tolist(), strict=True)))
        pos = list(zip(x.tolist(), y.tolist(), strict=True))
        mx, my = np.array([k[0] for k in keys]), np.array([k[1] for k in keys])
        mf = np.array([np.nanmean([f for p, f in zip(pos, frac, strict=True) if p == k])
                       for k in keys])
    sc = a.scatter(mx, my, c=mf, cmap="RdYlGn", vmin=0.0, vmax=1.0, s=120, marker="s",
                   edgecolors="k")
    label = f"success fraction ({summary['success_status']})"
    fig.colorbar(sc, ax=ax[0][-1], label=label)
    w = np.linspace(0.0, max(float(np.max(x)), bound["rate_degps"]) * 1.1, 200)
    for key, style, label in (("port_coeff_mps2_per_radps2", "-",
                               "port acceleration |a(d_T)| = authority"),
                              ("com_coeff_mps2_per_radps2", "--",
                               "co-rotating servicer CoM |a| = authority")):
        a.plot(w, bound[key] * np.radians(w) ** 2, "k" + style, label=label)
    a.set_ylim(0.0, float(np.max(y)) * 1.2)
    a.set_xlabel("target body-rate norm |w| [deg/s]")
    a.set_ylabel("thrust authority max_thrust / mass [m/s^2]")
    a.legend(loc="upper left", fontsize=7)
    a.grid(True, alpha=0.3)
    if ranged:
        a.set_title("range folded in: success averaged per marker", fontsize=8)
        r = ax[0][1]  # the range axis itself, against the other axis (or alone)
        other = next((n for n in names if n != "range"), None)
        ox = (vals["thrust"] / mass if other == "thrust" else vals[other] if other
              else np.zeros(len(cells)))
        r.scatter(ox, vals["range"], c=frac, cmap="RdYlGn", vmin=0.0, vmax=1.0, s=120,
                  marker="s", edgecolors="k")
        r.set_xlabel({"thrust": "thrust authority max_thrust / mass [m/s^2]",
                      "rate": "target body-rate norm |w| [deg/s]"}.get(other or "", "-"))
        r.set_ylabel("start range [m]")
        r.set_title("success over the start range", fontsize=8)
        r.grid(True, alpha=0.3)
    return fig


REQUIRED_SUCCESS = 0.99
"""Docked share required of the runs not declared not_dockable (issue 11's acceptance)."""
MAX_NOT_DOCKABLE = 0.05
"""Largest share of the (meant-to-be-dockable) runs that may be declared not_dockable."""
REQUIRED_NEES_CONSISTENT = 0.95
"""Share of the filter runs whose NEES must pass the time-average test (issue 30)."""


def _check_rows(summary: dict[str, Any]) -> list[KeyResult]:
    """The not_dockable sample checked by trying harder (when the summary has one): a
    refuted declaration fails (the case was dockable)."""
    c = summary.get("not_dockable_check")
    if c is None:
        return []
    return [KeyResult("not_dockable checked by trying harder (IPOPT, more windows)",
                      f"{c['sampled']} of {c['not_dockable']}: {c['confirmed']} confirmed, "
                      f"{c['refuted']} refuted, {c['later_window']} dockable later",
                      "0 refuted (a capture in the run's own window)",
                      "ok" if c["refuted"] == 0 else "fail",
                      "; ".join(x for x in (
                          f"{c['later_window']} only at a later docking time"
                          if c["later_window"] else "",
                          f"{c['not_checked']} not checked (after a thruster fault)"
                          if c["not_checked"] else "") if x))]


def _navigation_rows(summary: dict[str, Any]) -> list[KeyResult]:
    """With filter runs: the share whose NEES passed the time-average test in both filters
    (mpc_docking.nav.consistency), against the stated >= 95 %."""
    nav = summary.get("navigation")
    if not nav:
        return []
    share = float(nav["nees_both_consistent_fraction"])
    t, a = nav["nees_translation"], nav["nees_attitude"]
    return [KeyResult(
        "Filter NEES consistent in the run (time-average test, both filters)",
        f"{nav['nees_both_consistent']} / {nav['runs']} = {100.0 * share:.1f} %",
        f">= {100 * REQUIRED_NEES_CONSISTENT:g} % of the runs",
        "ok" if share >= REQUIRED_NEES_CONSISTENT else "fail",
        f"translation {t['consistent']} ({t['optimistic']} optimistic, {t['conservative']} "
        f"conservative), attitude {a['consistent']} ({a['optimistic']} optimistic, "
        f"{a['conservative']} conservative)")]


def acceptance_rows(summary: dict[str, Any]) -> tuple[list[KeyResult], str, str]:
    """The page-1 key results of a campaign against the stated acceptance requirements:
    no collision, no crashed (error) run, every run classified, >= 99 % of the runs not
    declared not_dockable docked within all capture tolerances, at most 5 % declared
    not_dockable; returns ``(rows, status, reason)``."""
    n = int(summary["runs_finished"])
    counts = dict(summary.get("status_counts", {}))
    k = int(summary["successes"])
    nd = int(counts.get("not_dockable", 0))
    col, err = int(summary["collisions"]), int(summary["errors"])
    lo, hi = summary["success_rate_ci95"]
    eligible = n - nd
    share = k / eligible if eligible > 0 else math.nan
    nd_share = nd / n if n > 0 else math.nan
    unclassified = n - sum(int(v) for v in counts.values())
    rows = [
        KeyResult("Docked (all capture tolerances), of the runs not declared not_dockable",
                  f"{k} / {eligible} = {100.0 * share:.2f} %", f">= {100 * REQUIRED_SUCCESS:g} %",
                  "ok" if share >= REQUIRED_SUCCESS else "fail",
                  f"95 % Wilson interval of all runs {100.0 * lo:.1f}-{100.0 * hi:.1f} %"),
        KeyResult("Declared not_dockable", f"{nd} / {n} = {100.0 * nd_share:.2f} %",
                  f"<= {100 * MAX_NOT_DOCKABLE:g} % (each with its computed reason)",
                  "ok" if nd_share <= MAX_NOT_DOCKABLE else "fail"),
        *_check_rows(summary), *_navigation_rows(summary),
        KeyResult("Collisions (keep-out violated in the truth plant)", str(col), "0",
                  "ok" if col == 0 else "fail"),
        KeyResult("Crashed runs (status error)", str(err), "0", "ok" if err == 0 else "fail"),
        KeyResult("Runs without a status", str(unclassified), "0",
                  "ok" if unclassified == 0 else "fail"),
        KeyResult("Runs finished", f"{n} of {summary['runs_total']}", "all",
                  "ok" if n == summary["runs_total"] else "warn"),
        KeyResult("Solve-time p99 over all steps",
                  f"{_num(summary['solve_time_p99_all_steps_ms'])} ms", "", "info"),
    ]
    failed = [r.label for r in rows if r.state == "fail"]
    if failed:
        return rows, "requirements not met", "unmet: " + "; ".join(failed)
    if n < int(summary["runs_total"]):
        return rows, "incomplete", f"{n} of {summary['runs_total']} runs finished"
    return rows, "requirements met", f"{n} runs, every acceptance requirement holds"


def _facts(summary: dict[str, Any], scenario: Scenario) -> list[tuple[str, str]]:
    """Page 1's facts: the campaign's identity, outcome counts, budget, command, code."""
    ident = summary["campaign"]
    budget_off = str(ident.get("time_budget_s")) == "inf"
    n, k = summary["runs_finished"], summary["successes"]
    lo, hi = summary["success_rate_ci95"]
    rate = summary["success_rate"] if summary["success_rate"] is not None else math.nan
    return [
        ("scenario", scenario.name), ("mode", ident["mode"]), ("solver", ident["solver"]),
        ("runs", f"{n} finished of {summary['runs_total']}"), ("seed", str(ident["seed"])),
        (summary["success_status"], f"{k} / {n} = {100.0 * rate:.2f} % (95 % Wilson "
                                    f"interval {100.0 * lo:.2f} - {100.0 * hi:.2f} %)"
         if n else "no run finished"),
        ("collisions", str(summary["collisions"])), ("errors", str(summary["errors"])),
        ("time-budget fallbacks", f"in {summary.get('runs_with_time_budget_fallbacks', 0)} "
                                  "runs" + (" (no budget: --time-budget inf)"
                                            if budget_off else
                                            " (budget on the controller thread's CPU "
                                            "time per step)")),
        ("solve-time p99, all steps", f"{_num(summary['solve_time_p99_all_steps_ms'])} ms "
                                       f"({summary['solve_steps']} steps)"),
        ("command", summary["command"]),
        ("rows flown by", "; ".join(f"{code}: {count}" for code, count
                                    in summary.get("code_versions", {}).items())),
    ]


def _front_page(b: ReportBuilder, summary: dict[str, Any], cols: dict[str, list[Any]],
                scenario: Scenario) -> None:
    """Page 1: the acceptance requirements, the worst margin and the degraded runs, the
    facts."""
    facts = _facts(summary, scenario)
    rows, status, reason = acceptance_rows(summary)
    label, ratio = views.worst_margin(cols, summary)
    rows.append(KeyResult("Largest capture error / tolerance of the successful runs",
                          f"{ratio:.3g} ({label})", "< 1", "info",
                          "the margin left: percentiles per criterion in section 2"))
    deg = views.degraded_rows(cols, summary)[0]
    rows.append(KeyResult("Runs with a degraded thruster axis: succeeded",
                          f"{deg[2]} of {deg[1]}", "", "info",
                          f"worst error / tolerance {deg[3]} (section 2.3)"))
    b.key_results_page(f"Campaign: {scenario.name}", rows, status=status,
                       reason=reason, subtitle="Closed-loop runs over the scenario's "
                       "dispersions (the controller's model stays nominal), each run "
                       "classified in the truth plant.", facts=facts + provenance_rows())


def _margin_pages(b: ReportBuilder, summary: dict[str, Any], cols: dict[str, list[Any]],
                  scenario: Scenario) -> None:
    """Section 2: the capture margins (table, errors, CDFs), the degraded runs, the
    dispersions flown and the outcome against each drawn parameter."""
    k = summary["successes"]
    b.table_page("2 Capture margins", [Column("criterion", 1.6)] + [
        Column(f"p{p:g}" if p < 100 else "max", 0.7, "right")
        for p in views.PERCENTILES] + [Column("worst run", 0.8, "right")],
        views.margin_rows(cols, summary),
        intro=f"Error / tolerance of each required capture criterion over the "
              f"{k} {summary['success_status']} runs (truth at contact): the margin each "
              "criterion leaves, at the median, the 90th and 99th percentiles and the worst "
              "(1 is the tolerance).")
    b.figure_page("2.1 Capture errors against the tolerances",
                  views.errors_figure(cols, summary),
                  caption="Each run's final errors over their tolerances (logarithmic; a "
                  f"ratio below {views.FLOOR:g} is drawn at it); the dashed lines are the "
                  "tolerances. Each axis spans the runs' range and the tolerance, a fifth of "
                  "a decade beyond. Triangles: runs with a degraded thruster axis.")
    b.figure_page("2.2 CDFs of error / tolerance", views.cdf_figure(cols, summary),
                  caption="Share of runs within an error/tolerance, per criterion (solid: "
                  "no fault; dashed: a thruster axis degraded).")
    b.table_page("2.3 Runs with a degraded thruster axis", [
        Column("runs", 2.0), Column("count", 0.8, "right"),
        Column(summary["success_status"], 1.2, "right"),
        Column("worst err/tol of those", 1.4, "right")],
        views.degraded_rows(cols, summary),
        intro="The runs whose drawn thruster fault degraded one body axis part-way "
              "(dispersions axis_failure_*), apart from the others.")
    disp = views.dispersion_rows(scenario)
    if disp:
        b.table_page("2.4 Dispersions flown", [Column("field", 1.6), Column("value", 1.0),
                                               Column("meaning", 3.4)], disp,
                     intro="The scenario's [dispersions] (normal draws truncated at 3 "
                           "sigma, ranges uniform; design ranges draw each run's "
                           "nominal, errors the truth about it).")
    against = (
        ("2.5 Outcome against each drawn parameter", views.parameters_figure(cols, summary),
         "Each run's largest capture error / tolerance against each drawn parameter that "
         "varies (green: success, red crosses: not); the dotted line is the tolerance."),
        ("2.6 Keep-out margin against each drawn parameter",
         views.keepout_figure(cols, summary),
         "Each run's keep-out margin min |rho| - (r_S + r_T) over its flight (m, linear; "
         "green: success, red crosses: not) against each drawn parameter that varies; the "
         "dotted line is the sphere (a collision is a margin below the keep-out rule's -1e-6 "
         "m). A synchronized run ends at the contact geometry, so its minimum is at most that "
         "of the docked pose."))
    for title, fig, caption in against:
        if fig is not None:
            b.figure_page(title, fig, caption=caption)
    nav = views.navigation_figure(cols)
    if nav is not None:
        b.figure_page("2.7 Navigation: filter consistency", nav, caption=(
            "Each filter run's average NEES (log; dotted: the degrees of freedom, the "
            "consistent filter's expectation) against the sensor noise scale and the "
            "prior's worst log inertia-ratio error, marked by the run's time-average test "
            "(mpc_docking.nav.consistency: the average against the chi-square interval of "
            "probability 0.99 of its effective sample size): consistent, optimistic (above: "
            "the filter's covariance too small, the unsafe side) or conservative; right: "
            "the observation hold before each approach."))


def _closing_pages(b: ReportBuilder, summary: dict[str, Any], cols: dict[str, list[Any]],
                   scenario: Scenario) -> None:
    """Sections 3-6: the distributions, the worst runs, the not_dockable runs checked by
    trying harder and, in grid mode, the dockability envelope."""
    b.figure_page("3 Distributions", _distributions_figure(cols, summary),
                  caption="delta-v, Bolza cost, minimum CoM separation (keep-out dashed) "
                  "and each run's solve-time p99.")
    b.table_page("4 Worst runs", [Column("index", 0.7, "right"), Column("status", 1.2),
                                  Column("err/tol", 0.8, "right"), Column("reason", 2.0),
                                  Column("draw", 2.5), Column("re-fly alone", 4.0)],
                 [[str(w["index"]), w["status"], _num(w["capture_error_ratio"]),
                   w["reason"], w.get("draw", ""), w["command"]]
                  for w in summary["worst_runs"]])
    check = summary.get("not_dockable_check")
    if check is not None and check["runs"]:
        b.table_page("5 not_dockable runs checked by trying harder",
                     [Column("index", 0.7, "right"), Column("verdict", 1.1),
                      Column("declared", 4.2), Column("what trying harder found", 4.2)],
                     [[str(r["index"]), r["verdict"], r["declared"], r["detail"]]
                      for r in check["runs"]])
    if "grid_cells" in summary and "physical_bound" in summary:
        b.figure_page("6 Dockability envelope", _envelope_figure(cols, summary, scenario),
                      caption="Success fraction per grid cell beside the physical bound "
                      "(parabolas: the port's and the co-rotating servicer CoM's "
                      "acceleration for the nominal rate direction equal to the thrust "
                      "authority).  Below a curve the servicer cannot follow the port "
                      "(hold station docked); a capture at one instant, matching position "
                      "and velocity there, may still succeed below it.")


def campaign_report(summary: dict[str, Any], table: pa.Table, scenario: Scenario) -> bytes:
    """The campaign PDF as bytes, from the campaign's ``summary.json`` content (its
    ``campaign`` identity: mode, solver, seed, time budget, grid), its rows and its nominal
    scenario."""
    ident = summary["campaign"]
    cols = table.to_pydict()
    n = summary["runs_finished"]
    with style_context():
        variant = f"{ident['mode']}, {ident['solver']}, {n} runs"
        b = ReportBuilder(f"mpc-docking campaign report: {scenario.name} ({variant})",
                          footer=report_footer("campaign", scenario.name, variant, None))
        _front_page(b, summary, cols, scenario)
        b.table_page("1 Outcomes", [Column("status: reason", 5.0), Column("runs", 1.0, "right")],
                     [[s, str(c)] for s, c in summary["reason_counts"].items()],
                     intro="Each status with its reason, the runs counted by the kind of "
                     "reason: every number in a reason is written # (each run's own figures "
                     "would make every reason its own row; section 4 gives the worst runs' "
                     "reasons in full).")
        _margin_pages(b, summary, cols, scenario)
        _closing_pages(b, summary, cols, scenario)
    return b.render()


def write_campaign_report(root: Path, summary: dict[str, Any], table: pa.Table,
                          scenario: Scenario) -> Path:
    """Render and write ``root/report.pdf`` atomically."""
    from mpc_docking.util.io import atomic_write_bytes

    return atomic_write_bytes(Path(root) / "report.pdf", campaign_report(summary, table, scenario))
