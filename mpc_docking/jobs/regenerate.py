"""Regenerate every committed report from one commit, and the index that says which.

::

    python -m mpc_docking.jobs.regenerate [OUT_DIR]        # default: reports/
    python -m mpc_docking.jobs.regenerate --only tumbling_target_run [OUT_DIR]
    python -m mpc_docking.jobs.regenerate --run RUN_DIR --plan PLAN_DIR   # one run report
                                                            # against its reference plan

For each entry of :data:`REPORTS` it runs the job (``python -m mpc_docking plan|run ...``,
the commands a reader would type) into a scratch directory, re-renders the report with
the cross-references only the whole set has (a run against the plan of the same scenario
and tf: J/J_plan and the planned-vs-flown page; a plan against its counterpart with the
other attitude model: the cost difference, computed), copies ``<name>.pdf`` into OUT_DIR
and writes ``OUT_DIR/README.md``: the table of reports with their commands, the git commit
they all come from (and whether the checkout had uncommitted changes) and the render time
of each.  Run it from the repository root (the scenarios are given by relative path).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mpc_docking.report.scaffold import collect_provenance
from mpc_docking.util.io import atomic_write_bytes, write_json

__all__ = ["MANIFEST", "REPORTS", "ReportJob", "main", "recorded_settings", "regenerate"]

MANIFEST = "manifest.json"
"""The committed reports' provenance, beside them: per report its command, the settings its
job recorded (:func:`recorded_settings`), the commit and the PDF's sha256
(tests/test_committed_reports.py holds them against what the command does today)."""


@dataclass(frozen=True)
class ReportJob:
    """One committed report: the job that makes it and what it is compared with."""

    name: str
    """File name without ``.pdf``."""
    args: tuple[str, ...]
    """``mpc-docking`` arguments (the job and its options)."""
    description: str
    reference: str | None = None
    """Name of the plan a run is held against (same scenario and tf)."""
    counterpart: str | None = None
    """Name of the plan of the same case with the other attitude model."""


MICHAEL = "scenarios/michael2013_tumbling.toml"
TUMBLING = "scenarios/tumbling_target.toml"

REPORTS: tuple[ReportJob, ...] = (
    ReportJob("michael2013_plan", ("plan", MICHAEL, "--tf", "420"),
              "the paper's problem (LVLH attitude model), N = 210, Figs. 1-4",
              counterpart="tumbling_target_plan"),
    ReportJob("michael2013_plan_tf_search", ("plan", MICHAEL, "--compare", ""),
              "free final time: sweep and refinement over [tf_min, tf_max], J*(tf)"),
    ReportJob("tumbling_target_plan", ("plan", TUMBLING, "--tf", "420"),
              "the same case, physical (inertial) attitude model",
              counterpart="michael2013_plan"),
    ReportJob("tumbling_target_sync_plan", ("plan", TUMBLING, "--mode", "synchronized",
                                            "--ipopt"),
              "the synchronized open-loop optimum at the run's tf (ports aligned, rates "
              "matched), cross-checked with IPOPT"),
    ReportJob("tumbling_target_run", ("run", TUMBLING),
              "closed-loop MPC against the truth plant, synchronized capture (the README's "
              "main job)", reference="tumbling_target_sync_plan"),
    ReportJob("tumbling_target_run_point", ("run", TUMBLING, "--mode", "point"),
              "point mode (docking points only, the paper's terminal condition): ends "
              "point_reached", reference="tumbling_target_plan"),
    ReportJob("tumbling_target_run_noise", ("run", TUMBLING, "--noise"),
              "synchronized capture with seeded navigation noise",
              reference="tumbling_target_sync_plan"),
    ReportJob("tumbling_target_run_osqp", ("run", TUMBLING, "--solver", "osqp"),
              "synchronized capture with OSQP as the convex solver",
              reference="tumbling_target_sync_plan"),
    ReportJob("michael2013_run", ("run", MICHAEL, "--mode", "point"),
              "point mode, the paper's LVLH attitude model in the controller, physical truth "
              "plant", reference="michael2013_plan"),
    ReportJob("michael2013_run_noise", ("run", MICHAEL, "--mode", "point", "--noise"),
              "the same with seeded navigation noise", reference="michael2013_plan"),
    *(ReportJob(f"bevilacqua2008_case{k}_plan",
                ("plan", f"scenarios/bevilacqua2008_case{k}.toml", "--cost", "fuel"),
                f"3-DOF rendezvous case {k}, fuel optimum beside the paper's Table 2")
      for k in (1, 2, 3)),
    ReportJob("bevilacqua2008_case3_run",
              ("run", "scenarios/bevilacqua2008_case3.toml", "--cost", "fuel"),
              "3-DOF rendezvous case 3 in closed loop against the truth plant"),
)
"""The committed reports, in the order of the index."""


LAYOUT = "\n".join([
    "Every report opens with page 1 \"Key results\": the status and its reason, each "
    "capture criterion against its tolerance (unmet red, cautions amber; in point mode the "
    "port alignment and rate are \"not required\", never a pass), the minimum keep-out "
    "margin and when, delta-v, the cost J against its reference (a run: the plan of the "
    "same scenario, tf and docking conditions, J/J_plan; given none, the controller's own "
    "initial plan at t = 0, J/J_init; a plan: the IPOPT cross-check, J/J_IPOPT), tf, "
    "compute and fallbacks. The sections follow:",
    "",
    "| kind | sections after page 1 |",
    "|---|---|",
    "| plan (6-DOF) | 1.1-1.4 the paper's Figs. 1-4 (Fig. 4, the comparison, when "
    "compared), then J*(tf) of a free-tf plan (1.5; 1.4 without Fig. 4); 2.1 attitude, "
    "2.2 margins, 2.3 range and closing speed, 2.4 LVLH projections, 2.5 relative attitude "
    "before contact (roll included), 2.6 the approach in the target's port frame; A.1 "
    "scenario, A.2 solver and SCP settings, A.3 verification checks, "
    "A.4-A.5 SCP history |",
    "| run (6-DOF) | 1 outcome and sequence of events (what J is made of, start-up "
    "transients, keep-out contact, corridor, re-schedules, fallbacks, capture); 2 delta-v "
    "budget and constraint margins; 3 planned and flown (with a reference plan); 4.1-4.4 "
    "docking errors, controls, trajectory, attitude, 4.5-4.8 range and closing speed, LVLH "
    "projections, relative attitude before contact (roll included), the approach in the "
    "target's port frame; 5.1-5.3 margins, slacks, timing; A.1 "
    "scenario, A.2 run options, command line and solver, A.3 all checks |",
    "| rendezvous plan / run (3-DOF) | 1 comparison with the paper's Table 2; 2.x "
    "trajectory, accelerations, velocity (run: errors, timing); A.1 scenario, A.2 options "
    "and solver, A.3 checks |",
    "",
    "The PDF outline (bookmarks) lists the sections; every page's footer names the report "
    "kind, scenario, variant and the commit that rendered it.",
    ""])
"""The page layout of each report kind (written into the index)."""


def recorded_settings(summary: dict[str, Any]) -> dict[str, Any]:
    """The settings a job's ``summary.json`` says it used: ``solver``, ``mode``, ``plant``,
    ``navigation`` (truth or noise), ``cost`` (a 3-DOF rendezvous' cost function) and
    ``scp_iterations`` (a docking run's per control step, a docking plan's limit), each
    where the job has it."""
    out: dict[str, Any] = {k: summary[k] for k in ("solver", "mode", "plant") if k in summary}
    if "navigation_noise" in summary:
        out["navigation"] = "noise" if summary["navigation_noise"] else "truth"
    if isinstance(summary.get("cost"), str):  # a 3-DOF rendezvous: one convex program a step
        out["cost"] = summary["cost"]
        return out
    controller = summary.get("controller_settings") or {}
    scp = summary.get("scp_settings") or {}
    if "scp_iterations" in controller:
        out["scp_iterations"] = int(controller["scp_iterations"])
    elif "max_iterations" in scp:
        out["scp_iterations"] = int(scp["max_iterations"])
    return out


def command_line(job: ReportJob) -> str:
    """The job as a reader types it (shell-quoted: an empty ``--compare ''`` stays one)."""
    return shlex.join(("mpc-docking", *job.args))


def _dirty() -> bool:
    out = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                         capture_output=True, text=True, check=False)
    return out.returncode == 0 and bool(out.stdout.strip())


def _drop_scratch_out(d: Path) -> None:
    """The job's ``--out`` (this script's scratch directory) left out of the command line
    its summary recorded: the committed report prints the manifest's command, which a
    reader re-runs as it stands (into the default output directory)."""
    path = d / "summary.json"
    summary = json.loads(path.read_text("utf-8"))
    options = summary.get("cli_overrides")
    if isinstance(options, dict) and "out" in options:
        del options["out"]
        write_json(path, summary)


def _render(job: ReportJob, work: Path) -> Path:
    """The job's report, re-rendered with its cross-references, as ``work/name/report.pdf``."""
    from mpc_docking.report import (
        load_plan_result,
        rendezvous_kind,
        report_kind,
        write_report,
    )
    from mpc_docking.report.plan import build_plan_report
    from mpc_docking.report.run import write_run_report

    d = work / job.name
    _drop_scratch_out(d)
    if rendezvous_kind(d) is not None:
        return write_report(d)
    if report_kind(d) == "plan":
        other = load_plan_result(work / job.counterpart) if job.counterpart else None
        pdf = build_plan_report(load_plan_result(d), counterpart=other).render()
        return atomic_write_bytes(d / "report.pdf", pdf)
    ref = work / job.reference if job.reference else None
    return write_run_report(d, reference_plan=ref)


def regenerate(out_dir: Path, *, only: tuple[str, ...] = (), work: Path | None = None) -> Path:
    """Run every job of :data:`REPORTS` (or those named in ``only``, with the plans they
    reference), copy the reports to ``out_dir`` and write its README.md index (only for the
    whole set, which then all comes from one commit)."""
    jobs = [j for j in REPORTS if not only or j.name in only]
    needed = {n for j in jobs for n in (j.reference, j.counterpart) if n}
    by_name = {j.name: j for j in REPORTS}
    to_run = [by_name[n] for n in sorted(needed) if n not in {j.name for j in jobs}] + jobs
    prov = collect_provenance()
    dirty = _dirty()
    scratch = Path(tempfile.mkdtemp(prefix="mpc-docking-reports-")) if work is None else work
    timing: dict[str, tuple[float, float]] = {}
    records: dict[str, dict[str, Any]] = {}
    try:
        for job in to_run:
            t0 = time.perf_counter()
            done = subprocess.run([sys.executable, "-m", "mpc_docking", *job.args, "--out",
                                   str(scratch / job.name)], check=False,
                                  stdout=subprocess.DEVNULL)
            # exit 1 is a result (a plan not verified, a run not docked: its report says
            # so); anything else, or no summary, is a failure of the set
            if done.returncode not in (0, 1) or not (scratch / job.name / "summary.json"
                                                      ).exists():
                raise subprocess.CalledProcessError(done.returncode, done.args)
            timing[job.name] = (time.perf_counter() - t0, 0.0)
        out_dir.mkdir(parents=True, exist_ok=True)
        for job in jobs:
            t0 = time.perf_counter()
            pdf = _render(job, scratch)
            timing[job.name] = (timing[job.name][0], time.perf_counter() - t0)
            summary = json.loads((scratch / job.name / "summary.json").read_text("utf-8"))
            data = pdf.read_bytes()
            records[job.name] = {"command": command_line(job),
                                 "settings": recorded_settings(summary),
                                 "git_commit": summary.get("git_commit", prov.git_commit),
                                 "sha256": hashlib.sha256(data).hexdigest()}
            atomic_write_bytes(out_dir / f"{job.name}.pdf", data)
            print(f"wrote {out_dir / job.name}.pdf")
    finally:
        if work is None:
            shutil.rmtree(scratch, ignore_errors=True)
    index = out_dir / "README.md"
    if only:  # a partial set: the index would claim one commit for reports it did not make
        print(f"{index} not rewritten (--only regenerates part of the set)")
        return index
    manifest = {"git_commit": prov.git_commit, "dirty": dirty, "reports": records}
    atomic_write_bytes(out_dir / MANIFEST, (json.dumps(manifest, indent=1) + "\n").encode())
    atomic_write_bytes(index, _index(jobs, prov.git_commit, dirty, timing).encode())
    print(f"wrote {out_dir / MANIFEST}")
    print(f"wrote {index}")
    return index


def _index(jobs: list[ReportJob], commit: str, dirty: bool,
           timing: dict[str, tuple[float, float]]) -> str:
    state = " (with uncommitted changes)" if dirty else ""
    lines = [
        "# Reports",
        "",
        "`mpc-docking plan` and `mpc-docking run` write their results to "
        "`reports/<scenario>/…` (ignored by git). The PDFs committed here were all "
        f"regenerated from **one commit, `{commit}`{state}**, by",
        "",
        "    python -m mpc_docking.jobs.regenerate reports/",
        "",
        "which runs each command below, re-renders each report with its cross-references "
        "(a run against the plan of the same scenario and tf; a plan against the plan with "
        "the other attitude model) and writes this index; `--only NAME` regenerates one "
        "report, `--run DIR --plan DIR` re-renders one run against a reference plan.",
        "",
        f"`{MANIFEST}` records each report's command, the settings its job used (solver, "
        "mode, plant, navigation, SCP iterations), the commit and the PDF's sha256; "
        "`tests/test_committed_reports.py` fails when they differ from what the command "
        "would use today.",
        "",
        LAYOUT,
        "| report | command | what | job / render wall time |",
        "|---|---|---|---|",
    ]
    for j in jobs:
        job_s, render_s = timing.get(j.name, (float("nan"), float("nan")))
        ref = f"; against `{j.reference}`" if j.reference else ""
        lines.append(f"| [{j.name}.pdf]({j.name}.pdf) | `{command_line(j)}` | "
                     f"{j.description}{ref} | {job_s:.1f} s / {render_s:.1f} s |")
    lines += ["", "Wall times are of the machine that regenerated the set (the job's time "
                  "includes its own report; the render time is the re-render with the "
                  "cross-references).", "",
              "Not made by this command (each directory's README says how it was made and "
              "how to re-render it): [solver_study/](solver_study/README.md), the OSQP / "
              "Clarabel / PIQP / SCS study on tumbling_target (`mpc-docking "
              "compare-solvers`); [campaign_tumbling_target/](campaign_tumbling_target/"
              "README.md), the Monte Carlo campaign over the default dispersions "
              "(`mpc-docking campaign`); [campaign_tumbling_target_filter/]("
              "campaign_tumbling_target_filter/README.md), the same with relative navigation "
              "(the filter; prior inertia, sensor noise and outages dispersed).", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Command line: see the module docstring."""
    parser = argparse.ArgumentParser(prog="python -m mpc_docking.jobs.regenerate",
                                     description=__doc__.split("\n\n")[0] if __doc__ else "")
    parser.add_argument("out_dir", nargs="?", type=Path, default=Path("reports"))
    parser.add_argument("--only", action="append", default=[],
                        help="regenerate only this report (repeatable)")
    parser.add_argument("--work", type=Path, default=None,
                        help="keep the job directories here (default: a temporary one)")
    parser.add_argument("--run", type=Path, default=None,
                        help="re-render this run directory's report against --plan")
    parser.add_argument("--plan", type=Path, default=None, help="the reference plan directory")
    args = parser.parse_args(argv)
    if args.run is not None:
        from mpc_docking.report.run import write_run_report

        print(f"wrote {write_run_report(args.run, reference_plan=args.plan)}")
        return 0
    unknown = sorted(set(args.only) - {j.name for j in REPORTS})
    if unknown:
        parser.error(f"unknown report(s) {', '.join(unknown)}; known: "
                     + ", ".join(j.name for j in REPORTS))
    regenerate(args.out_dir, only=tuple(args.only), work=args.work)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
