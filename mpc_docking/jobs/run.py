"""The ``run`` job: a closed-loop docking, its summary and its outputs.

:func:`execute_run` flies the docking (:func:`mpc_docking.sim.flight.manager.run_closed_loop`);
:func:`write_run_outputs` writes ``summary.json``, ``log.parquet``, ``scenario.toml`` and the
report atomically, after everything has been computed and rendered.  Dof-3 rendezvous runs
are :func:`mpc_docking.jobs.rendezvous.execute_rendezvous_run` (``mpc-docking run``
dispatches on the scenario's dof).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import asdict
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal

from mpc_docking.guidance.docking import CorridorSettings
from mpc_docking.opt.solvers import SolverName
from mpc_docking.scenario import NavigationMode, Scenario
from mpc_docking.sim.flight.manager import run_closed_loop
from mpc_docking.sim.flight.records import RunResult
from mpc_docking.sim.limits import scheduled_docking_time
from mpc_docking.util.io import atomic_savez, atomic_write_bytes, write_json, write_log_parquet
from mpc_docking.util.progress import ProgressCallback


def execute_run(
    scenario: Scenario,
    *,
    solver: SolverName | None = None,
    mode: Literal["point", "synchronized"] = "synchronized",
    tf: float | None = None,
    navigation_noise: bool = False,
    navigation: NavigationMode | None = None,
    record_subproblems: bool = False,
    corridor: CorridorSettings | None = None,
    progress: ProgressCallback | None = None,
) -> RunResult:
    """Fly the scenario's docking in closed loop (see :func:`run_closed_loop`; ``corridor``:
    the optional approach corridor, default of ``run --corridor``: 20 deg over the last
    40 s; ``navigation``: ``truth``, ``noise``, ``filter`` (None: ``noise`` with
    ``navigation_noise``, else the scenario's ``[navigation] mode``); ``progress``: see
    :func:`run_closed_loop`)."""
    return run_closed_loop(scenario, t_dock=scheduled_docking_time(scenario, tf), solver=solver,
                           mode=mode, navigation_noise=navigation_noise, navigation=navigation,
                           record_subproblems=record_subproblems, corridor=corridor,
                         progress=progress)


def run_summary_dict(result: RunResult, scenario_file: str = "") -> dict[str, Any]:
    """``summary.json`` content: the run summary plus date and solver settings."""
    from mpc_docking._version import __version__
    from mpc_docking.report import collect_provenance

    out = asdict(result.summary)
    out["created_utc"] = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    out["solver_settings"] = result.solver_settings
    out["controller_settings"] = result.controller_settings
    out["package_version"] = __version__
    out["git_commit"] = collect_provenance().git_commit
    out["scenario_file"] = scenario_file
    return out


def write_run_outputs(result: RunResult, scenario: Scenario, out: Path, *,
                      cli_overrides: Mapping[str, object] | None = None,
                      startup_s: float | None = None) -> list[Path]:
    """Write the run's summary, log (``log.parquet``), scenario copy, report (and recorded
    subproblems); ``cli_overrides``: the command-line options the user gave, recorded in
    summary.json.

    Whatever the run's status (an abort at t = 0 with an empty log included) the summary
    and the log are written; if the report cannot be rendered, summary.json says why in
    ``report_error`` and no report.pdf is written (the caller reports the failure).
    summary.json's ``timing`` holds the wall times of the start-up (``startup_s``, given by
    the command line: from the process start to the start of the flight, see
    :func:`~mpc_docking.util.provenance.process_age_s`; absent when not given), of the flight
    (``flight_s``, the run's ``wall_time_s``: the initial plan, then the control steps) and
    of rendering the report (``report_s``, imports included), s.
    """
    t0 = time.perf_counter()
    from mpc_docking.report import run_report

    summary = run_summary_dict(result, scenario.source)
    if cli_overrides is not None:
        summary["cli_overrides"] = dict(cli_overrides)
    pdf: bytes | None
    try:
        pdf = run_report(summary, result.log, scenario)
    except Exception as exc:  # the results are still worth keeping
        pdf = None
        summary["report_error"] = f"{type(exc).__name__}: {exc}"
    summary["timing"] = {**({} if startup_s is None else {"startup_s": startup_s}),
                         "flight_s": result.summary.wall_time_s,
                         "report_s": time.perf_counter() - t0}
    paths = [
        write_json(out / "summary.json", summary),
        write_log_parquet(out / "log.parquet", result.log),
    ]
    if result.subproblems is not None:
        paths.append(atomic_savez(out / "subproblems.npz", **result.subproblems))
    if scenario.source:
        paths.append(atomic_write_bytes(out / "scenario.toml", Path(scenario.source).read_bytes()))
    if pdf is not None:
        paths.append(atomic_write_bytes(out / "report.pdf", pdf))
    return paths
