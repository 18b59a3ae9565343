"""PDF reports a GNC engineer can hand to a colleague, rebuilt from a job's output files.

* :mod:`~mpc_docking.report.builder`: style, text wrapping, tables, :class:`ReportBuilder`
  (deterministic, atomic PDF), provenance and other helpers shared by every report;
* :mod:`~mpc_docking.report.plan`: the plan report (:func:`plan_report`,
  :func:`write_plan_report`) of an ``mpc-docking plan`` directory;
* :mod:`~mpc_docking.report.run`: the closed-loop run report (:func:`run_report`,
  :func:`write_run_report`) of an ``mpc-docking run``, figures in
  :mod:`~mpc_docking.report.run_figures`;
* :mod:`~mpc_docking.report.rendezvous`: the dof-3 rendezvous plan and run reports
  (:func:`rendezvous_plan_report`, :func:`rendezvous_run_report`,
  :func:`write_rendezvous_report`).

:func:`write_report` tells the kinds of directories apart (a rendezvous job's summary.json
names its ``kind``; otherwise ``trajectory.npz`` for a plan, ``log.npz`` for a run) and
writes ``report.pdf`` into it.  Reports draw; they derive only the
quantities they display, and never re-run a job.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from mpc_docking.report.builder import (
    PARAMETER_COLUMNS,
    STYLE,
    Cell,
    CellLike,
    Column,
    Group,
    Provenance,
    ReportBuilder,
    ReportStyle,
    RowLike,
    check_cell,
    collect_provenance,
    dataclass_rows,
    field_docs,
    format_value,
    provenance_rows,
    settings_rows,
    style_context,
    unit_of,
    wrap_text,
)
from mpc_docking.report.plan import (
    PlanResult,
    build_plan_report,
    figure_attitude,
    figure_margins,
    figure_scp_history,
    load_plan_result,
    max_misalignment_deg,
    plan_report,
    port_misalignment_deg,
    write_plan_report,
)
from mpc_docking.report.rendezvous import (
    RendezvousRecord,
    build_rendezvous_plan_report,
    build_rendezvous_run_report,
    load_rendezvous_record,
    rendezvous_kind,
    rendezvous_plan_report,
    rendezvous_record,
    rendezvous_run_report,
    write_rendezvous_plan_report,
    write_rendezvous_report,
    write_rendezvous_run_report,
)
from mpc_docking.report.run import (
    RunRecord,
    build_run_report,
    load_run_record,
    run_record,
    run_report,
    write_run_report,
)

__all__ = [
    "PARAMETER_COLUMNS",
    "STYLE",
    "Cell",
    "CellLike",
    "Column",
    "Group",
    "PlanResult",
    "Provenance",
    "RendezvousRecord",
    "ReportBuilder",
    "ReportStyle",
    "RowLike",
    "RunRecord",
    "build_plan_report",
    "build_rendezvous_plan_report",
    "build_rendezvous_run_report",
    "build_run_report",
    "check_cell",
    "collect_provenance",
    "dataclass_rows",
    "field_docs",
    "figure_attitude",
    "figure_margins",
    "figure_scp_history",
    "format_value",
    "load_plan_result",
    "load_rendezvous_record",
    "load_run_record",
    "max_misalignment_deg",
    "plan_report",
    "port_misalignment_deg",
    "provenance_rows",
    "rendezvous_kind",
    "rendezvous_plan_report",
    "rendezvous_record",
    "rendezvous_run_report",
    "report_kind",
    "run_record",
    "run_report",
    "settings_rows",
    "style_context",
    "unit_of",
    "wrap_text",
    "write_plan_report",
    "write_rendezvous_plan_report",
    "write_rendezvous_report",
    "write_rendezvous_run_report",
    "write_report",
    "write_run_report",
]


def report_kind(result_dir: Path) -> Literal["plan", "run"]:
    """Which job wrote ``result_dir``: ``plan`` (trajectory.npz) or ``run`` (log.npz).

    Raises
    ------
    FileNotFoundError
        If the directory has neither file (or does not exist).
    ValueError
        If it has both (an ambiguous directory: give the report function explicitly).
    """
    result_dir = Path(result_dir)
    plan = (result_dir / "trajectory.npz").is_file()
    run = (result_dir / "log.npz").is_file()
    if plan and run:
        raise ValueError(f"{result_dir}: holds both trajectory.npz (plan) and log.npz (run)")
    if not (plan or run):
        raise FileNotFoundError(f"{result_dir}: neither trajectory.npz nor log.npz; is it the "
                                "output directory of `mpc-docking plan` or `mpc-docking run`?")
    return "plan" if plan else "run"


def write_report(result_dir: Path, out: Path | None = None) -> Path:
    """Write the report of a plan or run directory (default ``result_dir / "report.pdf"``).

    A rendezvous directory (:func:`rendezvous_kind`) goes to :func:`write_rendezvous_report`;
    any other dispatches by :func:`report_kind` to :func:`write_plan_report` or
    :func:`write_run_report`.  Atomic: on any error nothing is written.
    """
    if rendezvous_kind(result_dir) is not None:
        return write_rendezvous_report(result_dir, out)
    if report_kind(result_dir) == "plan":
        return write_plan_report(result_dir, out)
    return write_run_report(result_dir, out)
