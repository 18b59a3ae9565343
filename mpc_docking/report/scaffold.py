"""The frame of every result report around its content: what produced it, the footer, the
page scaffold, the appendix's scenario and checks pages, the command line of the job.

* :class:`Provenance`, :func:`collect_provenance` (package, dependency and git versions),
  :func:`provenance_rows`, :func:`report_footer`;
* :func:`report_scaffold`: the style, the builder, its title and footer (plan, run,
  rendezvous plan and run reports); :func:`scenario_page` (A.1), :func:`checks_page` (A.3);
* the job's command-line options: :func:`cli_overrides`, :func:`cli_override_text` (the
  runnable :func:`command_line`), :func:`cli_override_rows`, :func:`display_path`;
* :func:`require_file`, :func:`report_date`.
"""

from __future__ import annotations

import importlib.metadata
import platform
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from mpc_docking._version import __version__
from mpc_docking.report.builder import ReportBuilder
from mpc_docking.report.parameters import (
    CLI_UNITS,
    PARAMETER_COLUMNS,
    format_value,
    scenario_rows,
)
from mpc_docking.report.style import style_context
from mpc_docking.report.tables import Column, Group, RowLike
from mpc_docking.scenario import Scenario
from mpc_docking.util.provenance import git_commit

__all__ = [
    "CHECK_COLUMNS",
    "DEPENDENCIES",
    "SCENARIO_INTRO",
    "Provenance",
    "checks_page",
    "cli_override_rows",
    "cli_override_text",
    "cli_overrides",
    "collect_provenance",
    "command_line",
    "display_path",
    "provenance_or_default",
    "provenance_rows",
    "report_date",
    "report_footer",
    "report_scaffold",
    "require_file",
    "scenario_page",
]


@dataclass(frozen=True)
class Provenance:
    """What produced a report: package, git commit, interpreter and dependency versions."""

    package_version: str
    git_commit: str
    python: str
    dependencies: tuple[tuple[str, str], ...]


DEPENDENCIES = ("numpy", "scipy", "cvxpy", "osqp", "clarabel", "control", "matplotlib")


def collect_provenance() -> Provenance:
    """Versions of the package and its dependencies, and the git commit (if in a checkout)."""
    deps = []
    for name in DEPENDENCIES:
        try:
            deps.append((name, importlib.metadata.version(name)))
        except importlib.metadata.PackageNotFoundError:
            deps.append((name, "not installed"))
    return Provenance(__version__, git_commit(), platform.python_version(),
                      tuple(deps))


def provenance_or_default(prov: Provenance | None) -> Provenance:
    """``prov``, else :func:`collect_provenance` (looked up here, so tests can fix it)."""
    return prov if prov is not None else collect_provenance()


def report_footer(kind: str, scenario: str, variant: str,
                  provenance: Provenance | None) -> str:
    """Footer of every page: report kind, scenario, variant, rendering commit."""
    p = provenance_or_default(provenance)
    return f"{kind} report · {scenario} · {variant} · mpc_docking {p.package_version} git " \
           f"{p.git_commit}"


@contextmanager
def report_scaffold(kind: str, scenario: str, variant: str, provenance: Provenance | None,
                    *, subject: str, keywords: str) -> Iterator[ReportBuilder]:
    """The one page scaffold of every result report (plan, run, rendezvous plan and run):
    the report style, the builder with its title ``mpc-docking KIND report: SCENARIO
    (VARIANT)`` and the footer of :func:`report_footer` on every page; the caller adds page
    1 (:meth:`ReportBuilder.key_results_page`), its sections and the appendix
    (:func:`scenario_page`, its settings, :func:`checks_page`)."""
    with style_context():
        yield ReportBuilder(f"mpc-docking {kind} report: {scenario} ({variant})",
                            footer=report_footer(kind, scenario, variant, provenance),
                            subject=subject, keywords=keywords)


SCENARIO_INTRO = ("Every field of the scenario as loaded and validated (quaternions "
                  "normalized); units from the field-name suffixes.")
CHECK_COLUMNS = (Column("quantity", 0.40), Column("value", 0.25), Column("requirement", 0.25),
                 Column("result", 0.10))
"""Columns of every report's checks table (A.3)."""


def scenario_page(b: ReportBuilder, scenario: Scenario, note: str = "",
                  overrides: Sequence[RowLike] = (),
                  flown: Mapping[str, tuple[str, str]] | None = None) -> None:
    """Appendix A.1 of every report: ``overrides`` (the command line's options, first) and
    every field of the scenario, with :data:`SCENARIO_INTRO` and ``note``.  ``flown``:
    fields whose value the job used is not the scenario file's (``navigation.mode`` of a
    ``--noise`` run), ``{field: (value used, why)}``: the row shows the value used and says
    so, with the file's value."""
    b.table_page("A.1 Scenario parameters", PARAMETER_COLUMNS,
                 [*overrides, *flown_scenario_rows(scenario, flown)],
                 intro=f"{SCENARIO_INTRO} {note}".strip())


def flown_scenario_rows(scenario: Scenario,
                        flown: Mapping[str, tuple[str, str]] | None = None) -> list[RowLike]:
    """:func:`scenario_rows` with the fields in ``flown`` (``{field: (value used, why)}``)
    showing the value the job used, the file's value named in the description."""
    rows = scenario_rows(scenario)
    for i, row in enumerate(rows):
        if isinstance(row, list) and flown and row and row[0] in flown:
            value, why = flown[str(row[0])]
            if value != row[1]:
                rows[i] = [row[0], value, row[2],
                           f"{row[3]} Used: {value} ({why}; the scenario file: {row[1]})."
                           .strip()]
    return rows


def checks_page(b: ReportBuilder, title: str, rows: Sequence[RowLike], *, intro: str,
                note: str = "") -> None:
    """Appendix A.3 of every report: each check's value against its requirement."""
    b.table_page(title, CHECK_COLUMNS, rows, intro=intro, note=note)


def provenance_rows(prov: Provenance | None = None) -> list[tuple[str, str]]:
    """Cover facts: package version, git commit, Python and dependency versions."""
    p = prov or collect_provenance()
    return [("mpc_docking", f"{p.package_version} (git {p.git_commit})"),
            ("Python", p.python),
            ("Dependencies", ", ".join(f"{n} {v}" for n, v in p.dependencies))]



# --------------------------------------------------------------------------------------
# the job's command line, dates and files


def cli_overrides(extra: Mapping[str, Any], scenario: Scenario, *,
                  t_dock_s: float | None = None,
                  fixed_tf_s: float | None = None) -> tuple[dict[str, str], bool]:
    """The command-line options a job was given: summary.json's ``cli_overrides`` (newer
    jobs; ``True`` second), else what the files imply (``False``): a run's docking time
    ``t_dock_s`` that is not the scenario's (``tf_s``, else ``tf_max_s``), or a plan's fixed
    final time ``fixed_tf_s`` where the scenario leaves tf free, was given with ``--tf``."""
    saved = extra.get("cli_overrides")
    if isinstance(saved, Mapping):  # paths (--out) as display_path shows them: no temp dirs
        return {str(k): display_path(v) if k == "out" else format_value(v)
                for k, v in saved.items()}, True
    out: dict[str, str] = {}
    m = scenario.maneuver
    default = m.tf_s if m.tf_s is not None else m.tf_max_s
    if fixed_tf_s is not None and (m.tf_s is None or abs(fixed_tf_s - m.tf_s) > 1e-9):
        t_dock_s, default = fixed_tf_s, float("nan")
    if t_dock_s is not None and not abs(float(t_dock_s) - float(default)) <= 1e-9:
        out["tf"] = (f"{float(t_dock_s):g} s (inferred: the scenario's tf_s is "
                     f"{format_value(m.tf_s)}{' (free)' if m.tf_s is None else ''})")
    return out, False


def command_line(verb: str, scenario_file: str, options: Mapping[str, Any]) -> str:
    """A runnable ``mpc-docking`` command (shell-quoted: an empty ``--compare`` reads
    ``--compare ''``, not ``--compare ,``): a flag given as ``True`` alone, ``False`` left
    out, a list joined by commas, paths as :func:`display_path` shows them."""
    import shlex

    words = ["mpc-docking", verb, display_path(scenario_file)]
    for key, value in options.items():
        flag = "--" + key.replace("_", "-")
        if isinstance(value, bool):
            words += [flag] if value else []
            continue
        if isinstance(value, tuple | list):
            value = ",".join(str(v) for v in value)
        elif key == "out":
            value = display_path(str(value))
        words += [flag, shlex.quote(format_value(value) if isinstance(value, float)
                                    else str(value))]
    return " ".join(words)


def cli_override_text(extra: Mapping[str, Any], scenario: Scenario, *,
                      t_dock_s: float | None = None, fixed_tf_s: float | None = None,
                      verb: str | None = None, scenario_file: str | None = None) -> str:
    """One line for page 1: the runnable command (``mpc-docking plan scenarios/x.toml --tf
    420``) when summary.json recorded the options and ``verb`` is given, else the options
    (``--tf 420, --mode synchronized``) or what could be inferred."""
    import shlex

    saved_raw = extra.get("cli_overrides")
    if verb is not None and isinstance(saved_raw, Mapping):
        source = str(scenario_file or extra.get("scenario_file") or scenario.source
                     or "SCENARIO")
        return command_line(verb, source, saved_raw)
    opts, saved = cli_overrides(extra, scenario, t_dock_s=t_dock_s, fixed_tf_s=fixed_tf_s)
    # a value in words (an inferred tf) is shown as is, a plain value shell-quoted
    text = ", ".join(f"--{k.replace('_', '-')} {v if '(' in v else shlex.quote(v)}"
                     for k, v in opts.items()) or "no options"
    return text if saved else f"{text} (not recorded by this job's version; inferred)"



def cli_override_rows(extra: Mapping[str, Any], scenario: Scenario, *,
                      t_dock_s: float | None = None,
                      fixed_tf_s: float | None = None) -> list[RowLike]:
    """Parameter-table rows of :func:`cli_overrides` under a group heading."""
    opts, saved = cli_overrides(extra, scenario, t_dock_s=t_dock_s, fixed_tf_s=fixed_tf_s)
    rows: list[RowLike] = [Group("command-line options" + (" (summary.json cli_overrides)"
                                                           if saved else " (inferred)"))]
    rows += [[f"--{k.replace('_', '-')}", v, CLI_UNITS.get(k, "—"),
              "Overrides the scenario file."] for k, v in opts.items()]
    if not opts:
        rows.append(["(none)", "—", "—", "The scenario file's values were used."])
    return rows


def display_path(path: str | Path) -> str:
    """A path as a report may print it: relative paths as given (``scenarios/x.toml``);
    absolute ones (a temporary result or scenario directory) by their file name only."""
    p = Path(str(path))
    return p.name if p.is_absolute() else str(path)


def require_file(path: Path, job: str) -> Path:
    """``path`` if it is a file, else a :class:`FileNotFoundError` naming the job's output."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing; is {path.parent} the output directory of "
                                f"`mpc-docking {job}`?")
    return path


def report_date(extra: Mapping[str, Any], summary_path: Path | None) -> str:
    """The report date: ``created_utc`` of the summary, else its modification time (UTC).

    Either way the same files give the same report.
    """
    if "created_utc" in extra:
        return str(extra["created_utc"])
    if summary_path is None:
        return "unknown"
    mtime = datetime.fromtimestamp(summary_path.stat().st_mtime, tz=UTC)
    return mtime.strftime("%Y-%m-%d %H:%M:%S UTC") + " (summary.json modified)"
