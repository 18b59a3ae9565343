"""Flying a campaign: one run, a chunk of runs on a worker, and the Dask orchestration.

* :func:`fly_run` flies run ``i`` of a :class:`CampaignSpec`: the grid cell's nominal
  scenario (the controller's model), the dispersed truth drawn from ``(seed, i)``
  (:func:`~mpc_docking.campaign.dispersions.draw_run`), the closed loop against a truth plant
  with those parameters, and one flat result row.  Nothing escapes: an unexpected exception
  becomes status ``error`` with the message as reason.
* :func:`run_chunk` is one Dask task: several runs on one worker, with the worker's
  controllers cached per process (:data:`_CONTROLLERS`, keyed by the nominal scenario, mode,
  solver and keep-out margin) and :meth:`~mpc_docking.control.docking.MpcController.reset`
  between runs -- the compile of the subproblem costs more than a solve.
* :func:`run_campaign` runs the missing indices on a LocalCluster (processes, one thread
  each) or an existing scheduler, writes each finished chunk as one Parquet part
  (:class:`~mpc_docking.campaign.results.ResultStore`), shows a progress bar, and resumes a
  killed campaign from its parts.
"""

from __future__ import annotations

import hashlib
import logging
import math
import os
import sys
import time
import traceback
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mpc_docking.campaign.dispersions import RunDraw, draw_run
from mpc_docking.campaign.envelope import grid_cells
from mpc_docking.campaign.results import ResultStore
from mpc_docking.campaign.spec import CampaignSpec, Mode
from mpc_docking.control.docking import MpcController
from mpc_docking.errors import MpcDockingError
from mpc_docking.opt.solvers import SolverName
from mpc_docking.scenario import Scenario
from mpc_docking.sim.flight.manager import run_closed_loop
from mpc_docking.sim.flight.options import MODEL_KEEPOUT_MARGIN_M
from mpc_docking.sim.flight.records import RunResult, success_status
from mpc_docking.sim.limits import scheduled_docking_time
from mpc_docking.sim.navigation import Navigator
from mpc_docking.sim.plant import TruthPlant, initial_truth_state
from mpc_docking.util.provenance import code_version

CONTROLLER_CACHE_SIZE = 8
"""Controllers kept per worker process (grid mode builds one per thrust authority)."""
SUMMARY_FIELDS = (
    "t_capture_s", "docking_position_error_m", "docking_velocity_error_mps",
    "attitude_error_deg", "rate_error_degps", "roll_error_deg", "min_separation_m", "keepout_m",
    "delta_v_mps",
    "cost", "cost_thrust", "cost_torque", "fallbacks", "steps", "solve_time_median_ms",
    "solve_time_max_ms", "step_time_max_ms",
)
"""RunSummary figures copied into each row (NaN when a RunSummary lacks one)."""
TIMING_FIELDS = ("solve_time_median_ms", "solve_time_p99_ms", "solve_time_max_ms",
                 "step_time_max_ms", "wall_time_s", "cpu_time_s", "solve_times_ms")
"""Columns that measure the machine, not the run (excluded when rows are compared)."""


_CONTROLLERS: OrderedDict[str, MpcController] = OrderedDict()
"""This process's compiled controllers (a Dask worker keeps them across tasks)."""


def keepout_margin(scenario: Scenario) -> float:
    """The controller's keep-out margin for a campaign (as ``run_closed_loop``'s, for the
    largest navigation sigma the dispersions can draw; with the filter the base margin, its
    covariance's k sigma added per step), m."""
    d = scenario.dispersions
    if d is None or not d.navigation_noise or scenario.navigation.mode == "filter":
        # the filter's margin follows its covariance (mpc_docking.sim.flight.navigation)
        return MODEL_KEEPOUT_MARGIN_M
    sigma = scenario.navigation.position_sigma_m * d.navigation_scale[1]
    return MODEL_KEEPOUT_MARGIN_M + 3.0 * sigma


def cached_controller(scenario: Scenario, mode: Mode, solver: SolverName) -> MpcController:
    """This process's controller for a nominal scenario, mode and solver (built once)."""
    margin = keepout_margin(scenario)
    key = hashlib.sha256(repr((scenario, mode, solver, margin)).encode()).hexdigest()
    ctrl = _CONTROLLERS.get(key)
    if ctrl is None:
        ctrl = MpcController(scenario, t_dock=scheduled_docking_time(scenario), solver=solver,
                             mode=mode, keepout_margin_m=margin)
        _CONTROLLERS[key] = ctrl
        while len(_CONTROLLERS) > CONTROLLER_CACHE_SIZE:
            _CONTROLLERS.popitem(last=False)
    _CONTROLLERS.move_to_end(key)
    return ctrl


def fly_draw(spec: CampaignSpec, index: int) -> tuple[RunDraw, int, RunResult | None, str]:
    """Fly run ``index``: ``(draw, cell, result or None, error message)``."""
    cell, nominal = spec.case(index)
    draw = draw_run(nominal, spec.seed, index)
    try:
        ctrl = cached_controller(nominal, spec.mode, spec.solver)
        params = draw.plant_parameters()
        plant = TruthPlant(params, initial_truth_state(draw.scenario))
        # the initial guess starts from where the run starts (the SCP pins the estimate)
        est0 = Navigator(nominal.attitude_frame, None).estimate(plant.truth)
        ctrl.reset(scheduled_docking_time(nominal), est0)
        filtered = nominal.navigation.mode == "filter"
        result = run_closed_loop(
            draw.scenario, t_dock=scheduled_docking_time(nominal), solver=spec.solver,
            mode=spec.mode, navigation_noise=draw.navigation_noise and not filtered,
            navigation="filter" if filtered else None, controller=ctrl, plant=plant)
    except Exception as exc:  # a run never crashes the campaign
        last = traceback.extract_tb(exc.__traceback__)[-1:]
        where = f" at {Path(last[0].filename).name}:{last[0].lineno}" if last else ""
        return draw, cell, None, f"{type(exc).__name__}: {exc}{where}"
    return draw, cell, result, ""


def result_row(spec: CampaignSpec, draw: RunDraw, cell: int, result: RunResult | None,
               error: str, wall_s: float, cpu_s: float = math.nan) -> dict[str, Any]:
    """The flat Parquet row of one run (``wall_s``, ``cpu_s``: its wall and process CPU
    time, s; the CPU time does not depend on how loaded the machine is)."""
    row: dict[str, Any] = {"index": draw.index, "seed": spec.seed, "cell": cell}
    for axis, value in zip(spec.grid, cell_values(spec, cell), strict=True):
        row[f"grid_{axis.name}"] = value
    row |= spec.design_values(draw.index)
    row |= draw.values
    row |= navigation_columns(result)
    if result is None:
        row |= {"status": "error", "reason": error}
        row |= {name: math.nan for name in SUMMARY_FIELDS}
        row |= {"solve_time_p99_ms": math.nan, "solve_times_ms": [], "budget_fallbacks": 0}
    else:
        s = result.summary
        row |= {"status": str(s.status), "reason": str(s.reason)}
        for name in SUMMARY_FIELDS:
            got = getattr(s, name, None)
            row[name] = math.nan if got is None else float(got)
        row["budget_fallbacks"] = sum(st.status == "fallback"
                                      and st.reason.startswith("time budget")
                                      for st in result.steps)
        ms = [1e3 * st.solve_time_s for st in result.steps]
        row["solve_time_p99_ms"] = float(np.percentile(ms, 99)) if ms else math.nan
        row["solve_times_ms"] = ms
    row["wall_time_s"] = wall_s
    row["cpu_time_s"] = cpu_s
    row["code"] = code_version()  # a resumed campaign may mix versions: each row says
    return row


def navigation_columns(result: RunResult | None) -> dict[str, float]:
    """The run's navigation figures as row columns (NaN without the filter):
    ``observation_s``; per filter (``translation``, ``attitude``) the NEES fractions inside
    the chi-square 95 % bounds and below their upper bound, the run's mean NEES and the
    time-average test's verdict as ``nees_*_consistent`` (1 consistent, 0 not) and
    ``nees_*_optimistic`` (1: above the interval, the unsafe side)
    (:func:`~mpc_docking.nav.consistency.nees_consistency`)."""
    nav = result.summary.navigation if result is not None else {}
    out = {"observation_s": math.nan}
    for name in ("translation", "attitude"):
        out |= {f"nees_{name}_{k}": math.nan for k in (
            "inside", "below_upper", "mean", "consistent", "optimistic")}
    if nav.get("mode") != "filter":
        return out
    obs = nav.get("observation_s")
    out["observation_s"] = float(obs) if isinstance(obs, (int, float)) else math.nan
    for name in ("translation", "attitude"):
        block = nav.get(f"nees_{name}")
        if isinstance(block, dict) and block.get("fraction_inside") is not None:
            out[f"nees_{name}_inside"] = float(block["fraction_inside"])
            out[f"nees_{name}_below_upper"] = float(block["fraction_below_upper"])
            out[f"nees_{name}_mean"] = float(block["mean"])
            out[f"nees_{name}_consistent"] = float(bool(block["consistent"]))
            out[f"nees_{name}_optimistic"] = float(block["verdict"] == "optimistic")
    return out


def cell_values(spec: CampaignSpec, cell: int) -> list[float]:
    """The grid values of a cell (empty without a grid)."""
    cells = grid_cells(spec.grid)
    return list(cells[cell])


def fly_row(spec: CampaignSpec, index: int) -> dict[str, Any]:
    """Fly run ``index`` and return its row."""
    t0, c0 = time.perf_counter(), time.process_time()
    draw, cell, result, error = fly_draw(spec, index)
    return result_row(spec, draw, cell, result, error, time.perf_counter() - t0,
                      time.process_time() - c0)


def run_chunk(spec: CampaignSpec, indices: Sequence[int]) -> list[dict[str, Any]]:
    """One task: fly ``indices`` in order on this worker and return their rows."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    return [fly_row(spec, i) for i in indices]


def default_chunk(total: int, workers: int) -> int:
    """Runs per task: about four tasks per worker, between 1 and 8 runs each."""
    return max(1, min(8, total // max(1, 4 * workers)))


@dataclass(frozen=True)
class CampaignProgress:
    """What the progress callback receives after each finished chunk."""

    done: int
    total: int
    docked: int
    """Runs that succeeded (docked; point mode: point_reached)."""
    skipped: int


class _ProgressBar:
    """Runs done, docked so far and the ETA on stderr (rich; nothing when disabled)."""

    def __init__(self, total: int, initial: int, enabled: bool) -> None:
        self._progress: Any = None
        if not enabled:
            return
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self._progress = Progress(
            TextColumn("campaign"), BarColumn(), MofNCompleteColumn(),
            TextColumn("{task.fields[docked]}"), TimeElapsedColumn(), TextColumn("ETA"),
            TimeRemainingColumn(), console=Console(file=sys.stderr))
        self._task = self._progress.add_task("runs", total=total, completed=initial,
                                             docked="")
        self._progress.start()

    def update(self, advance: int, docked: str) -> None:
        if self._progress is not None:
            self._progress.update(self._task, advance=advance, docked=docked)

    def close(self) -> None:
        if self._progress is not None:
            self._progress.stop()


def run_campaign(
    spec: CampaignSpec, out: Path, *, workers: int = 2, scheduler: str | None = None,
    chunk: int | None = None, progress: bool = True,
    on_chunk: Callable[[CampaignProgress], None] | None = None,
) -> ResultStore:
    """Fly every run of ``spec`` not yet in ``out`` and return the store.

    Parameters
    ----------
    spec : CampaignSpec
    out : Path
        Campaign directory (``campaign.json``, ``scenario.toml``, ``runs/part-*.parquet``).
    workers : int
        LocalCluster worker processes (one thread each); ignored with ``scheduler``.
    scheduler : str, optional
        Address of an existing Dask scheduler (its workers need mpc_docking installed).
    chunk : int, optional
        Runs per task (default :func:`default_chunk`).
    progress : bool
        Show a progress bar on stderr (it is off anyway when stderr is not a terminal).
    """
    from distributed import Client, LocalCluster, as_completed

    from mpc_docking.guidance.docking_kernels import compile_kernels
    from mpc_docking.sim.truth_kernel import compile_truth_kernel

    store = ResultStore(out)
    store.prepare(spec.identity(), spec.scenario_text)
    finished = store.finished_indices()
    todo = [i for i in range(spec.total) if i not in finished]
    success = success_status(spec.mode)
    docked = store.count_status(success)
    size = chunk or default_chunk(len(todo), workers)
    chunks = [todo[j:j + size] for j in range(0, len(todo), size)]
    bar = _ProgressBar(spec.total, spec.total - len(todo), progress and sys.stderr.isatty())
    done = spec.total - len(todo)
    if not chunks:
        bar.close()
        return store
    os.environ["OMP_NUM_THREADS"] = "1"  # inherited by the worker processes
    compile_kernels()  # the workers then load the machine code instead of each compiling it
    compile_truth_kernel()
    cluster = None
    try:
        if scheduler is None:
            # dashboard on a free port: None means distributed's default 8787, and a second
            # campaign on the machine printed "Port 8787 is already in use" warnings.  Its
            # logs only from CRITICAL: a worker's heartbeat racing the scheduler's close
            # logged an ERROR with two tracebacks after a campaign that had finished well
            # (1000/1000); a lost worker is the runs' error rows, in the summary
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=logging.CRITICAL)
            client = Client(cluster)
        else:
            client = Client(scheduler)
        with client:
            futures = {client.submit(run_chunk, spec, c, pure=False): c for c in chunks}
            for fut in as_completed(futures):
                try:
                    rows = fut.result()
                except Exception as exc:  # a lost worker, not a run
                    rows = [_task_error_row(spec, i, exc) for i in futures[fut]]
                store.write_part(rows)
                done += len(rows)
                docked += sum(r["status"] == success for r in rows)
                bar.update(len(rows), f"{success} {docked}/{done} "
                                      f"({100.0 * docked / done:.1f} %)")
                if on_chunk is not None:
                    on_chunk(CampaignProgress(done, spec.total, docked, len(finished)))
    finally:
        bar.close()
        if cluster is not None:
            cluster.close()
    return store


def _task_error_row(spec: CampaignSpec, index: int, exc: BaseException) -> dict[str, Any]:
    cell, nominal = spec.case(index)
    draw = draw_run(nominal, spec.seed, index)
    return result_row(spec, draw, cell, None, f"task failed: {type(exc).__name__}: {exc}",
                      math.nan)


def finish_campaign(spec: CampaignSpec, store: ResultStore, out_text: str, *,
                    check_not_dockable: int = 0,
                    log: Callable[[str], None] | None = None) -> tuple[dict[str, Any], Any]:
    """Write ``summary.json`` of the rows in ``store``; returns the summary and the rows'
    table (the campaign job, :mod:`mpc_docking.jobs.campaign`, renders the report). ``out_text``:
    the ``--out`` as given (for the re-fly commands).  ``check_not_dockable``: try harder on a
    seeded sample of that many not_dockable runs first (:mod:`mpc_docking.campaign.recheck`;
    summary ``not_dockable_check``), each told to ``log`` (default: stdout, flushed: a check takes
    minutes)."""
    from dataclasses import asdict

    from mpc_docking.campaign.results import campaign_summary
    from mpc_docking.util.io import write_json

    table = store.table()
    if table is None:
        raise MpcDockingError(f"{store.root}: no finished runs")
    commands = {int(i): spec.command(out_text, int(i)) for i in table["index"].to_pylist()}
    summary = campaign_summary(table, total=spec.total, identity=spec.identity(),
                               capture=asdict(spec.scenario.capture), commands=commands)
    summary["scenario"] = spec.scenario.name
    summary["command"] = spec.command(out_text)
    sc = spec.scenario  # what every run used (reports/manifest.json's vocabulary)
    summary["settings"] = {"solver": spec.solver, "mode": spec.mode,
                           "plant": sc.simulation.plant,
                           "scp_iterations": sc.mpc.scp_iterations}
    if check_not_dockable > 0:
        from mpc_docking.campaign.recheck import recheck_campaign

        summary["not_dockable_check"] = recheck_campaign(
            spec, store.root, table.select(["index", "status", "reason"]).to_pydict(),
            check_not_dockable, log=log or (lambda text: print(text, flush=True)))
    if spec.grid:
        from mpc_docking.campaign.envelope import physical_bound

        summary["physical_bound"] = asdict(physical_bound(spec.scenario))
        summary["grid_cells"] = {"names": [axis.name for axis in spec.grid],
                                 "values": [list(c) for c in grid_cells(spec.grid)]}
    write_json(store.root / "summary.json", summary)
    return summary, table


def rows_equal(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """Columns where two rows of the same run differ (timing columns and the code that
    flew them excluded: a re-fly compares the numbers; floats compared exactly, NaN equal
    to NaN)."""
    out = []
    for key in sorted(set(a) | set(b)):
        if key in TIMING_FIELDS or key == "code":
            continue
        x, y = a.get(key), b.get(key)
        if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
            continue
        if x != y:
            out.append(f"{key} ({x!r} != {y!r})")
    return out
