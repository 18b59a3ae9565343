"""PDF reports a GNC engineer can hand to a colleague, rebuilt from a job's output files.

* :mod:`~mpc_docking.report.builder`: :class:`ReportBuilder`, the page machinery
  (deterministic, atomic PDF; its file in :mod:`~mpc_docking.report.pdf`), with what every
  report shares: the style and text wrapping (:mod:`~mpc_docking.report.style`), the table
  vocabulary and key results (:mod:`~mpc_docking.report.tables`), parameter tables
  (:mod:`~mpc_docking.report.parameters`), figure helpers
  (:mod:`~mpc_docking.report.figures`), and the frame of the result reports -- provenance,
  footer, scaffold, appendix pages, command line (:mod:`~mpc_docking.report.scaffold`);
* :mod:`~mpc_docking.report.plan`: the plan report (:func:`plan_report`,
  :func:`write_plan_report`) of an ``mpc-docking plan`` directory;
* :mod:`~mpc_docking.report.run`: the closed-loop run report (:func:`run_report`,
  :func:`write_run_report`) of an ``mpc-docking run``, figures in
  :mod:`~mpc_docking.report.run_figures`;
* :mod:`~mpc_docking.report.rendezvous`: the dof-3 rendezvous plan and run reports
  (:func:`rendezvous_plan_report`, :func:`rendezvous_run_report`,
  :func:`write_rendezvous_report`).

:func:`write_report` tells the kinds of directories apart (a rendezvous job's summary.json
names its ``kind``; otherwise ``trajectory.npz`` for a plan, ``log.parquet`` -- or
``log.npz`` of older runs -- for a run) and writes ``report.pdf`` into it; a damaged
directory (:func:`load_result`) raises :class:`ResultDirError` with one line.  Reports
draw; they derive only the quantities they display, and never re-run a job.
"""

from __future__ import annotations

import json
import math
import types
import typing
import zipfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Literal

from mpc_docking.errors import ResultDirError, ScenarioError
from mpc_docking.report.builder import ReportBuilder
from mpc_docking.report.parameters import (
    PARAMETER_COLUMNS,
    dataclass_rows,
    field_docs,
    format_value,
    settings_rows,
    unit_of,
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
from mpc_docking.report.records import RunRecord, load_run_record, run_record
from mpc_docking.report.rendezvous import (
    build_rendezvous_plan_report,
    build_rendezvous_run_report,
    rendezvous_plan_report,
    rendezvous_run_report,
    write_rendezvous_plan_report,
    write_rendezvous_report,
    write_rendezvous_run_report,
)
from mpc_docking.report.rendezvous_records import (
    RendezvousRecord,
    load_rendezvous_record,
    rendezvous_kind,
    rendezvous_record,
)
from mpc_docking.report.run import build_run_report, run_report, write_run_report
from mpc_docking.report.scaffold import Provenance, collect_provenance, provenance_rows
from mpc_docking.report.style import STYLE, ReportStyle, style_context, wrap_text
from mpc_docking.report.tables import Cell, CellLike, Column, Group, RowLike, check_cell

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
    "ResultDirError",
    "RowLike",
    "RunRecord",
    "build_plan_report",
    "build_rendezvous_plan_report",
    "build_rendezvous_run_report",
    "build_run_report",
    "check_cell",
    "check_summary_types",
    "collect_provenance",
    "dataclass_rows",
    "field_docs",
    "figure_attitude",
    "figure_margins",
    "figure_scp_history",
    "format_value",
    "load_plan_result",
    "load_rendezvous_record",
    "load_result",
    "load_run_record",
    "max_misalignment_deg",
    "plan_report",
    "port_misalignment_deg",
    "provenance_rows",
    "read_summary",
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


RESULT_JOBS = "`mpc-docking plan` or `mpc-docking run`"

def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 300 else text[:297] + "..."


def read_summary(result_dir: Path) -> dict[str, Any]:
    """``result_dir/summary.json`` as a non-empty JSON object.

    Raises
    ------
    ResultDirError
        If the directory does not exist, is empty or is not a directory, or summary.json is
        missing, unreadable, not valid JSON (truncated), not an object, or ``{}``.
    """
    d = Path(result_dir)
    if not d.exists():
        raise ResultDirError(f"{d}: no such directory")
    if not d.is_dir():
        raise ResultDirError(f"{d}: not a directory")
    try:
        empty = not any(d.iterdir())
    except OSError as exc:
        raise ResultDirError(f"{d}: cannot list ({exc.strerror or exc})") from None
    if empty:
        raise ResultDirError(f"{d}: empty directory; give the output directory of {RESULT_JOBS}")
    path = d / "summary.json"
    if not path.is_file():
        raise ResultDirError(f"{path}: missing; is {d} the output directory of {RESULT_JOBS}?")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ResultDirError(f"{path}: unreadable ({_one_line(exc)})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ResultDirError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno} column "
                             f"{exc.colno}); the file is truncated or corrupt") from None
    except RecursionError:
        raise ResultDirError(f"{path}: not a summary (nested too deeply)") from None
    if not isinstance(data, dict):
        raise ResultDirError(f"{path}: not a summary (a JSON {type(data).__name__}, not an "
                             "object)")
    if not data:
        raise ResultDirError(f"{path}: an empty summary ({{}}); the job that wrote it did not "
                             "finish")
    return data


def _accepts(hint: Any, value: object) -> bool:
    """Whether a JSON value fits a summary field's type (numbers, strings, flags, lists)."""
    origin = typing.get_origin(hint)
    if hint is Any or hint is object:
        return True
    if origin in (types.UnionType, typing.Union):
        return any(_accepts(h, value) for h in typing.get_args(hint))
    if origin is Literal:
        return value in typing.get_args(hint)
    if hint is type(None):
        return value is None
    if hint is bool:
        return isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if hint is float:
        return (isinstance(value, int | float) and not isinstance(value, bool)
                and math.isfinite(value))
    if hint is str:
        return isinstance(value, str)
    if origin is list or hint is list:
        return isinstance(value, list)
    if origin is dict or hint is dict:
        return isinstance(value, dict)
    return True


def check_summary_types(cls: type[Any], data: Mapping[str, Any], path: Path) -> None:
    """Raise :class:`ResultDirError` naming the first field of ``data`` whose value does not
    fit the type of the dataclass ``cls``'s field (absent fields are left to the loaders)."""
    for name, hint in typing.get_type_hints(cls).items():
        if name in data and not _accepts(hint, data[name]):
            raise ResultDirError(f"{path}: field {name!r} = {data[name]!r:.60} is not a "
                                 f"valid {getattr(hint, '__name__', hint)}")


def report_kind(result_dir: Path) -> Literal["plan", "run"]:
    """Which job wrote ``result_dir``: ``plan`` (trajectory.npz) or ``run`` (log.parquet, or
    log.npz of older runs).

    Raises
    ------
    FileNotFoundError
        If the directory has none of these files (or does not exist).
    ValueError
        If it has both (an ambiguous directory: give the report function explicitly).
    """
    result_dir = Path(result_dir)
    plan = (result_dir / "trajectory.npz").is_file()
    run = (result_dir / "log.parquet").is_file() or (result_dir / "log.npz").is_file()
    if plan and run:
        raise ValueError(f"{result_dir}: holds both trajectory.npz (plan) and a run log")
    if not (plan or run):
        raise FileNotFoundError(f"{result_dir}: neither trajectory.npz nor log.parquet / "
                                f"log.npz; is it the output directory of {RESULT_JOBS}?")
    return "plan" if plan else "run"


def load_result(result_dir: Path) -> PlanResult | RunRecord | RendezvousRecord:
    """Load a plan or run directory for its report, checking every file first.

    Raises
    ------
    ResultDirError
        One line naming the directory or file and the problem: missing or empty directory,
        summary.json missing / truncated / ``{}`` / not a summary, a run log or trajectory
        that is missing or corrupt, a scenario copy that does not load.
    """
    d = Path(result_dir)
    data = read_summary(d)
    rendezvous = rendezvous_kind(d)
    try:
        kind = "run" if rendezvous == "rendezvous_run" else (
            "plan" if rendezvous == "rendezvous_plan" else report_kind(d))
    except (OSError, ValueError) as exc:
        raise ResultDirError(_one_line(exc)) from None
    name = "trajectory.npz" if kind == "plan" else (
        "log.parquet" if (d / "log.parquet").is_file() else "log.npz")
    if rendezvous is None and kind == "run" and "status" not in data:
        raise ResultDirError(f"{d / 'summary.json'}: not a run summary (no status)")
    if rendezvous is None:
        from mpc_docking.guidance.plan_summary import PlanSummary
        from mpc_docking.sim.flight.records import RunSummary

        check_summary_types(PlanSummary if kind == "plan" else RunSummary, data,
                            d / "summary.json")
    try:
        if rendezvous is not None:
            return load_rendezvous_record(d)
        return load_plan_result(d) if kind == "plan" else load_run_record(d)
    except ScenarioError:
        raise
    except (ValueError, KeyError, TypeError, OSError, EOFError, IndexError,
            zipfile.BadZipFile) as exc:
        msg = _one_line(exc)
        if isinstance(exc, FileNotFoundError) and msg.startswith(str(d)):
            raise ResultDirError(msg) from None  # names the missing file
        if isinstance(exc, KeyError):
            raise ResultDirError(f"{d / name}: lacks {msg}") from None
        if isinstance(exc, ValueError | TypeError) and not type(exc).__module__.startswith(
                "pyarrow") and msg.startswith(str(d)):
            raise ResultDirError(msg) from None  # the record checks name the file
        raise ResultDirError(f"{d / name}: unreadable or corrupt ({msg})") from None


def write_report(result_dir: Path, out: Path | None = None, *,
                 progress: Callable[[str], None] | None = None) -> Path:
    """Write the report of a plan or run directory (default ``result_dir / "report.pdf"``).

    The directory is loaded and checked first (:func:`load_result`: a damaged directory
    raises :class:`ResultDirError` with one line); a rendezvous directory
    (:func:`rendezvous_kind`) renders the rendezvous report, any other the plan or run
    report (:func:`report_kind`).  Atomic: on any error nothing is written.  ``progress``
    is called with the stage (``"loaded"``, ``"rendered"``) as the work advances.
    """
    record = load_result(result_dir)
    if progress is not None:
        progress("loaded")
    # the writers reload the (now checked) files: cheap beside the rendering
    if isinstance(record, RendezvousRecord):
        path = write_rendezvous_report(result_dir, out)
    elif isinstance(record, PlanResult):
        path = write_plan_report(result_dir, out)
    else:
        path = write_run_report(result_dir, out)
    if progress is not None:
        progress("rendered")
    return path
