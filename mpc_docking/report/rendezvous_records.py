"""The record of a rendezvous (dof 3) plan or run: a job's summary, arrays and scenario,
checked and bundled, in memory or reloaded from its directory (nothing re-solved).

* :func:`rendezvous_record` checks the summary keys (:data:`PLAN_KEYS`, :data:`RUN_KEYS`)
  and arrays (:data:`PLAN_ARRAYS`; :data:`RUN_LOG_KEYS` and :data:`RUN_ARRAYS`) a report
  needs;
* :func:`load_rendezvous_record` reloads a directory; :func:`rendezvous_kind` tells a
  rendezvous directory from a docking one (summary.json's ``kind``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from mpc_docking.report.scaffold import report_date, require_file
from mpc_docking.scenario import Scenario, load_scenario

__all__ = [
    "PLAN_ARRAYS",
    "PLAN_KEYS",
    "RUN_ARRAYS",
    "RUN_KEYS",
    "RUN_LOG_KEYS",
    "Kind",
    "RendezvousRecord",
    "load_rendezvous_record",
    "rendezvous_kind",
    "rendezvous_record",
]

FloatArray = NDArray[np.float64]
Kind = Literal["rendezvous_plan", "rendezvous_run"]
PLAN_KEYS = ("scenario", "cost", "solver", "N", "tf_s", "tf_source", "status", "feasible",
             "verified", "delta_v_mps", "max_violation_pct", "final_position_error_m",
             "final_velocity_error_mps", "resolve_time_s", "compute_pct_of_tf", "fuel_at_tf")
"""summary.json keys a rendezvous plan report needs."""
RUN_KEYS = ("scenario", "status", "cost", "solver", "tf_s", "control_period_s",
            "final_position_error_m", "final_velocity_error_mps", "position_tol_m",
            "velocity_tol_mps", "delta_v_mps", "step_time_median_ms", "step_time_p95_ms",
            "open_loop", "delta_v_ratio", "fuel_at_tf")
"""summary.json keys a rendezvous run report needs."""
PLAN_ARRAYS = ("t", "x", "u", "fuel_t", "fuel_x", "fuel_u")
RUN_LOG_KEYS = ("t", "dt", "rho", "rho_dot", "rho_est", "rho_dot_est", "accel_lvlh", "clipped",
                "status", "solve_time_s", "step_time_s", "position_error_m",
                "velocity_error_mps", "horizon_real_intervals")
"""Per-step log columns the run report draws (the run writes more)."""
RUN_ARRAYS = ("open_loop_t", "open_loop_x", "open_loop_u")


@dataclass(frozen=True)
class RendezvousRecord:
    """A rendezvous plan or run, in memory or reloaded (nothing re-solved)."""

    kind: Kind
    summary: dict[str, Any]
    arrays: dict[str, NDArray[Any]]
    """trajectory.npz (plan) or log.npz (run: per-step columns and ``open_loop_*``)."""
    scenario: Scenario
    date: str
    result_dir: Path | None = None

    def col(self, key: str) -> FloatArray:
        return np.asarray(self.arrays[key], dtype=float)

    @property
    def steps(self) -> int:
        return int(self.arrays["t"].shape[0]) if self.kind == "rendezvous_run" else 0


def rendezvous_record(kind: Kind, summary: Mapping[str, Any], arrays: Mapping[str, Any],
                      scenario: Scenario, *, result_dir: Path | None = None,
                      summary_path: Path | None = None) -> RendezvousRecord:
    """Check and bundle a rendezvous job's summary, arrays and scenario.

    Raises
    ------
    ValueError
        If a needed summary key or array is missing, or the run log's columns differ in
        length.
    """
    where = f"{summary_path}: " if summary_path is not None else ""
    keys, names = (PLAN_KEYS, PLAN_ARRAYS) if kind == "rendezvous_plan" else (
        RUN_KEYS, RUN_LOG_KEYS + RUN_ARRAYS)
    missing = [k for k in keys if k not in summary]
    if missing:
        raise ValueError(f"{where}not a {kind.replace('_', ' ')} summary (missing "
                         f"{', '.join(missing)})")
    absent = [k for k in names if k not in arrays]
    if absent:
        raise ValueError(f"{where}the arrays lack {', '.join(absent)}")
    data = {k: np.asarray(v) for k, v in arrays.items()}
    if kind == "rendezvous_run":
        lengths = {k: data[k].shape[0] if data[k].ndim else -1 for k in RUN_LOG_KEYS}
        if len(set(lengths.values())) > 1:
            raise ValueError(f"run log columns differ in length: {lengths}")
    return RendezvousRecord(kind, dict(summary), data, scenario,
                            report_date(summary, summary_path), result_dir)


def rendezvous_kind(result_dir: Path) -> Kind | None:
    """``rendezvous_plan`` / ``rendezvous_run`` from ``result_dir/summary.json``'s ``kind``;
    None for any other directory (a docking plan or run, or no readable summary)."""
    path = Path(result_dir) / "summary.json"
    try:
        kind = json.loads(path.read_text(encoding="utf-8")).get("kind")
    except (OSError, ValueError, AttributeError):
        return None
    if kind == "rendezvous_plan":
        return "rendezvous_plan"
    if kind == "rendezvous_run":
        return "rendezvous_run"
    return None


def load_rendezvous_record(result_dir: Path) -> RendezvousRecord:
    """Reload a rendezvous plan or run directory.

    Raises
    ------
    FileNotFoundError
        A file is missing (the scenario falls back to the original scenario file).
    ValueError
        Not a rendezvous directory, or see :func:`rendezvous_record`.
    """
    result_dir = Path(result_dir)
    summary_path = require_file(result_dir / "summary.json", "plan` or `mpc-docking run")
    kind = rendezvous_kind(result_dir)
    if kind is None:
        raise ValueError(f"{summary_path}: not a rendezvous summary (no kind "
                         "'rendezvous_plan' or 'rendezvous_run')")
    summary: dict[str, Any] = json.loads(summary_path.read_text(encoding="utf-8"))
    job = "plan" if kind == "rendezvous_plan" else "run"
    if job == "run" and (result_dir / "log.parquet").is_file():  # newer runs
        from mpc_docking.util.io import read_log_parquet

        arrays = dict(read_log_parquet(result_dir / "log.parquet"))
        npz_path = require_file(result_dir / "open_loop.npz", job)
    else:  # plans, and runs written before the Parquet log (log.npz holds both)
        arrays = {}
        npz_path = require_file(result_dir / ("trajectory.npz" if job == "plan" else "log.npz"),
                                job)
    with np.load(npz_path, allow_pickle=False) as npz:
        arrays |= {k: np.asarray(npz[k]) for k in npz.files}
    scenario_path = result_dir / "scenario.toml"
    if not scenario_path.is_file() and summary.get("scenario_file"):
        scenario_path = Path(str(summary["scenario_file"]))
    scenario = load_scenario(require_file(scenario_path, job))
    return rendezvous_record(kind, summary, arrays, scenario, result_dir=result_dir,
                             summary_path=summary_path)
