"""A closed-loop run as the reports read it: :class:`RunRecord` (the summary, the log, the
scenario, the docking model and the reference plan), checked on construction
(:func:`run_record`) or reloaded from a run directory (:func:`load_run_record`), and the
open-loop plan a run is held against (:class:`ReferencePlan`)."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from mpc_docking.guidance.docking import DockingModel, docking_model
from mpc_docking.opt.solvers import SOLVERS, SolverName
from mpc_docking.report.scaffold import report_date, require_file
from mpc_docking.scenario import Scenario, load_scenario
from mpc_docking.sim.flight.records import RunSummary
from mpc_docking.util.io import read_run_log

__all__ = [
    "LOG_KEYS",
    "ReferencePlan",
    "RunRecord",
    "initial_plan_reference",
    "load_reference_plan",
    "load_run_record",
    "reference_from_summary",
    "run_record",
]


FloatArray = NDArray[np.float64]


LOG_KEYS = (
    "t", "rho", "rho_dot", "force_body", "torque_body", "clipped", "status", "scp_iterations",
    "solve_time_s", "step_time_s", "t_dock", "terminal_slack", "keepout_slack_m",
    "separation_margin_m", "thrust_utilisation", "docking_position_error",
    "docking_velocity_error", "attitude_error_deg", "rate_error_degps", "xa_servicer",
    "xa_target",
)
"""Per-step log columns the report draws (``run_closed_loop`` writes more)."""


@dataclass(frozen=True)
class RunRecord:
    """A closed-loop run, in memory or reloaded from its directory (nothing re-run)."""

    summary: RunSummary
    extra: dict[str, Any]
    """summary.json keys :class:`RunSummary` does not hold (``created_utc``,
    ``solver_settings``, ...)."""
    log: dict[str, NDArray[Any]]
    """One row per control step (:data:`LOG_KEYS` at least)."""
    scenario: Scenario
    model: DockingModel
    date: str
    result_dir: Path | None = None
    reference: ReferencePlan | None = None
    """The open-loop plan the run is held against (J/J_plan, the overlay), if known."""

    @property
    def steps(self) -> int:
        """Rows of the log."""
        return int(self.log["t"].shape[0])

    @property
    def solver_name(self) -> SolverName:
        name = self.summary.solver
        return name if name in SOLVERS else "clarabel"

    def column(self, key: str) -> FloatArray:
        """A numeric log column as float64."""
        return np.asarray(self.log[key], dtype=float)


def run_record(summary: Mapping[str, Any], log: Mapping[str, NDArray[Any]], scenario: Scenario,
               *, result_dir: Path | None = None, summary_path: Path | None = None,
               reference: ReferencePlan | None = None) -> RunRecord:
    """Check and bundle a run's summary dict, log and scenario.

    Raises
    ------
    ValueError
        If the summary lacks a :class:`RunSummary` field or the log a :data:`LOG_KEYS`
        column, or the log's columns differ in length.
    """
    where = f"{summary_path}: " if summary_path is not None else ""
    known = {f.name for f in fields(RunSummary)}
    needed = {f.name for f in fields(RunSummary)
              if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING}
    missing = sorted(needed - set(summary))
    if missing:
        raise ValueError(f"{where}not a run summary (missing {', '.join(missing)})")
    if all(np.asarray(v).ndim and np.asarray(v).shape[0] == 0 for v in log.values()):
        # a run that ended before its first control step (e.g. not dockable at t = 0)
        log = {k: np.asarray(log[k]) if k in log else np.zeros(0) for k in LOG_KEYS}
    absent = [k for k in LOG_KEYS if k not in log]
    if absent:
        raise ValueError(f"run log lacks the columns {', '.join(absent)}")
    arrays = {k: np.asarray(v) for k, v in log.items()}
    lengths = {k: v.shape[0] if v.ndim else -1 for k, v in arrays.items() if k in LOG_KEYS}
    if len(set(lengths.values())) > 1:
        raise ValueError(f"run log columns differ in length: {lengths}")
    extra = {k: v for k, v in summary.items() if k not in known}
    model = dataclasses.replace(docking_model(scenario), attitude_frame="inertial")
    return RunRecord(RunSummary(**{k: summary[k] for k in known if k in summary}), extra,
                     arrays, scenario, model, report_date(extra, summary_path), result_dir,
                     reference or reference_from_summary(extra)
                     or initial_plan_reference(summary.get("initial_plan")))


def load_run_record(result_dir: Path, reference_plan: Path | None = None) -> RunRecord:
    """Reload a run directory: summary.json, log.parquet (or log.npz) and the scenario copy
    (and, with ``reference_plan``, the plan directory the run is compared with).

    Raises
    ------
    FileNotFoundError
        If a file is missing (the scenario falls back to the original scenario file).
    ValueError
        See :func:`run_record`.
    """
    result_dir = Path(result_dir)
    summary_path = require_file(result_dir / "summary.json", "run")
    summary: dict[str, Any] = json.loads(summary_path.read_text(encoding="utf-8"))
    log = read_run_log(result_dir)  # log.parquet, else log.npz of older runs
    scenario_path = result_dir / "scenario.toml"
    if not scenario_path.is_file() and "scenario_file" in summary:
        scenario_path = Path(str(summary["scenario_file"]))
    scenario = load_scenario(require_file(scenario_path, "run"))
    reference = load_reference_plan(reference_plan) if reference_plan is not None else None
    return run_record(summary, log, scenario, result_dir=result_dir, summary_path=summary_path,
                      reference=reference)


@dataclass(frozen=True)
class ReferencePlan:
    """The open-loop plan a run is compared with (SI units; arrays optional)."""

    source: str
    """Where it came from, for the caption (a plan directory's name, never a full path)."""
    cost: float
    tf_s: float
    cost_thrust: float | None = None
    cost_torque: float | None = None
    delta_v_mps: float | None = None
    t_s: FloatArray | None = None
    """Dense times of the plan's re-simulation, s."""
    x_lvlh: FloatArray | None = None
    """Dense relative state [rho, rho_dot] in LVLH, shape (K, 6), m and m/s."""
    t_nodes_s: FloatArray | None = None
    force_lvlh_N: FloatArray | None = None
    """Planned force per interval in LVLH, shape (N, 3), N."""
    kind: Literal["plan", "initial"] = "plan"
    """``plan``: an open-loop plan of the same scenario and tf (an ``mpc-docking plan``
    directory, or summary.json's ``reference_plan``); ``initial``: the controller's own
    initial plan at t = 0 on its horizon grid (summary.json's ``initial_plan``), the
    reference of a run given no plan."""
    mode: str = "point"
    """Docking conditions the plan meets: ``point`` or ``synchronized``."""

    @property
    def ratio_name(self) -> str:
        """``J/J_plan``, or ``J/J_init`` for the controller's initial plan."""
        return "J/J_plan" if self.kind == "plan" else "J/J_init"

    @property
    def name(self) -> str:
        """``plan`` or ``initial plan (t = 0)``: how page 1 names the reference."""
        return "plan" if self.kind == "plan" else "initial plan (t = 0)"


def load_reference_plan(plan_dir: Path) -> ReferencePlan:
    """The plan of an ``mpc-docking plan`` directory (summary.json, trajectory.npz)."""
    plan_dir = Path(plan_dir)
    s: dict[str, Any] = json.loads((plan_dir / "summary.json").read_text(encoding="utf-8"))
    arrays: dict[str, FloatArray] = {}
    traj = plan_dir / "trajectory.npz"
    if traj.is_file():
        with np.load(traj, allow_pickle=False) as npz:
            arrays = {k: np.asarray(npz[k], dtype=float) for k in npz.files}
    mode = str(s.get("mode", "point"))
    return ReferencePlan(
        source=f"the {'synchronized ' if mode == 'synchronized' else ''}plan of "
               f"{s.get('scenario', plan_dir.name)} (N = {s.get('N', '?')}, tf = "
               f"{float(s['tf_s']):g} s, {s.get('solver', '?')})",
        cost=float(s["cost"]), tf_s=float(s["tf_s"]), cost_thrust=s.get("cost_thrust"),
        cost_torque=s.get("cost_torque"), delta_v_mps=s.get("delta_v_mps"),
        t_s=arrays.get("t_dense"), x_lvlh=arrays.get("x_dense"),
        t_nodes_s=arrays.get("t"), force_lvlh_N=arrays.get("v"), mode=mode)


def reference_from_summary(extra: Mapping[str, Any]) -> ReferencePlan | None:
    """summary.json's ``reference_plan`` (a newer run job), if any."""
    ref = extra.get("reference_plan")
    if not isinstance(ref, Mapping) or "cost" not in ref:
        return None
    return ReferencePlan(source=str(ref.get("source", "the run's initial plan")),
                         cost=float(ref["cost"]), tf_s=float(ref.get("tf_s", np.nan)),
                         cost_thrust=ref.get("cost_thrust"), cost_torque=ref.get("cost_torque"),
                         delta_v_mps=ref.get("delta_v_mps"))


def initial_plan_reference(initial: Mapping[str, Any] | None) -> ReferencePlan | None:
    """The controller's initial plan at t = 0 (summary.json's ``initial_plan``, see
    :attr:`~mpc_docking.sim.flight.records.RunSummary.initial_plan`), if the run recorded it."""
    if not isinstance(initial, Mapping) or "cost" not in initial:
        return None
    mode = str(initial.get("mode", "point"))
    how = "synchronized multi-start" if mode == "synchronized" else "SCP"
    return ReferencePlan(
        source=f"the controller's initial plan at t = 0 ({how}, horizon grid N = "
               f"{initial.get('n_intervals', '?')}, tf = {float(initial.get('tf_s', np.nan)):g}"
               " s)", cost=float(initial["cost"]), tf_s=float(initial.get("tf_s", np.nan)),
        cost_thrust=initial.get("cost_thrust"), cost_torque=initial.get("cost_torque"),
        delta_v_mps=initial.get("delta_v_mps"), kind="initial", mode=mode)
