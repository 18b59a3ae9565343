"""The public Python API: scenario in, plan, closed-loop flight, outputs and reports out.

Everything here is re-exported from :mod:`mpc_docking`::

    import mpc_docking as mpc

    scenario = mpc.load_scenario("scenarios/tumbling_target.toml")
    flight = mpc.fly(scenario)                      # MPC against the nonlinear truth plant
    print(flight.status, flight.reason, flight.summary.docking_position_error_m)
    flight.to_dataframe()                           # one row per control step (pandas)
    mpc.write_outputs(flight, "out/run")            # summary.json, log.parquet, report.pdf

* Scenarios: :func:`load_scenario` reads a TOML file; :func:`scenario_from_dict` builds one
  from the same tables in code (:func:`scenario_dict` gives a file's tables to modify), and
  :func:`scenario_with` replaces single fields of a loaded scenario's tables.  Both
  validate exactly as the file loader does (:class:`ScenarioError` naming the field).
* :func:`plan` -- the open-loop optimal docking (successive convexification; tf searched
  when free) verified by re-simulation: a :class:`PlanResult`.
* :func:`fly` -- the closed loop (receding-horizon MPC flying the truth plant), from its own
  initial plan or from a given :class:`PlanResult` (``fly(scenario, plan=p)``): a
  :class:`FlightResult`.  :func:`run_closed_loop` is the lower-level loop itself.
* :func:`write_outputs` writes a result's files and report to a directory (what the
  command line writes); :func:`write_report` re-renders the report of such a directory.

Results are frozen dataclasses whose ``summary`` holds the figures of ``summary.json``
(the same names and SI units), with ``to_dict()`` (the summary.json content) and
``to_dataframe()`` (time series: plan nodes, or one row per control step with the unit in
every column name, as in ``log.parquet``).  Settings are keyword-only and validated when
given: an unknown keyword raises :class:`TypeError`, a bad value :class:`ValueError`.

Campaigns (dispersed Monte-Carlo runs) and solver comparisons join this module when they
land (``run_campaign(...)``, ``compare_solvers(...)``; see the section at the end).
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from mpc_docking.guidance.docking import CorridorSettings
from mpc_docking.opt.solvers import (
    MPC_SOLVER,
    SOLVERS,
    SolverName,
    check_solver_name,
    mpc_solver,
    plan_solver,
    require_solver,
)
from mpc_docking.scenario import (
    NAVIGATION_MODES,
    NavigationMode,
    Scenario,
    load_scenario,
    n_intervals_problem,
    scenario_from_dict,
)
from mpc_docking.util.progress import ProgressCallback, ProgressEvent

if TYPE_CHECKING:
    import pandas as pd

    from mpc_docking.guidance.plan_summary import PlanSummary
    from mpc_docking.jobs.plan import PlanOutcome
    from mpc_docking.sim.flight.records import RunResult, RunSummary

__all__ = [
    "CampaignResult",
    "CorridorSettings",
    "FlightResult",
    "FlightSettings",
    "PlanResult",
    "PlanSettings",
    "ProgressEvent",
    "compare_solvers",
    "fly",
    "load_scenario",
    "plan",
    "run_campaign",
    "run_closed_loop",
    "scenario_dict",
    "scenario_from_dict",
    "scenario_toml",
    "scenario_with",
    "write_outputs",
    "write_report",
]

DockingMode = Literal["point", "synchronized"]


# --------------------------------------------------------------------------------------
# scenarios


def scenario_dict(path: str | Path) -> dict[str, Any]:
    """The tables of a scenario TOML file as a nested dict (to modify, then pass to
    :func:`scenario_from_dict`).  The file is validated first (:func:`load_scenario`)."""
    load_scenario(path)
    with Path(path).open("rb") as fh:
        return tomllib.load(fh)


def scenario_with(base: str | Path | Mapping[str, Any], *, save_as: str | Path | None = None,
                  **tables: Any) -> Scenario:
    """A scenario from ``base`` (a TOML file or a dict of tables) with fields replaced.

    Each keyword is a table (``target``, ``servicer``, ``maneuver``, ``mpc``, ...) whose given
    keys replace the base's; a top-level key (``name``, ``dof``, ...) is given as a plain
    value.  Example: a triaxial target tumbling faster::

        scenario_with("scenarios/tumbling_target.toml", name="fast_triaxial",
                      target={"inertia_kgm2": [800.0, 1500.0, 2200.0],
                              "rate_body_radps": [0.01, 0.05, 0.02]})

    A table given as ``None`` is removed (``dispersions=None``: no campaign dispersions).

    ``save_as``: also write the scenario there as TOML (atomically) and load it from that
    file, so that results carry a ``scenario.toml`` copy and their reports can be re-rendered
    later; without it the scenario has no file (``Scenario.source`` is empty).

    Raises
    ------
    ScenarioError
        If the result is not a valid scenario (naming the field).
    """
    data = scenario_dict(base) if isinstance(base, str | Path) else _deep_copy(base)
    for key, value in tables.items():
        if value is None:  # drop an optional table (e.g. dispersions=None)
            data.pop(key, None)
        elif isinstance(value, Mapping):
            section = dict(data.get(key, {}))
            section.update({k: _plain(v) for k, v in value.items()})
            data[key] = section
        else:
            data[key] = _plain(value)
    scenario = scenario_from_dict(data)
    if save_as is None:
        return scenario
    from mpc_docking.util.io import atomic_write_text

    text = scenario_toml(data)
    tomllib.loads(text)  # the text reads back (nothing half-valid is left on disk)
    return load_scenario(atomic_write_text(save_as, text))


def _plain(value: Any) -> Any:
    """NumPy scalars and arrays (a notebook's values) as Python numbers and lists."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(float(value)) if isinstance(value, float) else str(value)
    if isinstance(value, str):
        # a TOML basic string: JSON's escapes are TOML's (control characters as \u escapes),
        # and DEL, which JSON leaves raw, is a control character in TOML
        return json.dumps(value, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def scenario_toml(data: Mapping[str, Any]) -> str:
    """A scenario's tables (as :func:`scenario_dict` gives them) as TOML text."""
    top = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, Mapping)]
    parts = ["\n".join(top)]
    for key, value in data.items():
        if isinstance(value, Mapping):
            lines = [f"[{key}]"] + [f"{k} = {_toml_value(v)}" for k, v in value.items()]
            parts.append("\n".join(lines))
    return "\n\n".join(parts) + "\n"


def _deep_copy(data: Mapping[str, Any]) -> dict[str, Any]:
    return {k: _deep_copy(v) if isinstance(v, Mapping) else v for k, v in data.items()}


# --------------------------------------------------------------------------------------
# settings


def _scenario(scenario: Scenario | str | Path) -> Scenario:
    """A :class:`~mpc_docking.scenario.Scenario`, or one loaded from a scenario file's path
    (:func:`~mpc_docking.scenario.load_scenario`, whose
    :class:`~mpc_docking.scenario.ScenarioError` names a missing file or a bad field)."""
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, str | Path):
        return load_scenario(scenario)
    raise TypeError(f"scenario must be a Scenario (load_scenario(path)) or a scenario file's "
                    f"path, not {type(scenario).__name__}")


def _check_horizon(scenario: Scenario, t_dock: float, mode: str) -> None:
    """:class:`ValueError` (the controller's message) before any work when a docking at
    ``t_dock`` is too far ahead for the controller's attitude discretization
    (:func:`~mpc_docking.control.horizon.check_horizon`)."""
    from mpc_docking.control.horizon import check_horizon
    from mpc_docking.errors import MpcDockingError

    try:
        check_horizon(scenario, t_dock, mode)
    except MpcDockingError as exc:
        raise ValueError(str(exc)) from None


def _check_solver(solver: str) -> None:
    """A name of :data:`~mpc_docking.opt.solvers.SOLVERS` (:class:`ValueError` otherwise);
    whether it is installed is checked when it is used (planner, controller, campaign:
    :class:`~mpc_docking.opt.solvers.SolverUnavailableError`, one line)."""
    check_solver_name(solver)


def _check_mode(mode: str) -> None:
    """``point`` or ``synchronized`` (:class:`ValueError` otherwise)."""
    if mode not in ("point", "synchronized"):
        raise ValueError(f"mode must be 'point' or 'synchronized', not {mode!r}")


def _check_seconds(name: str, value: float | None) -> None:
    if value is not None and not (isinstance(value, int | float) and math.isfinite(value)
                                  and value > 0.0):
        raise ValueError(f"{name} must be a positive number of seconds, not {value!r}")


@dataclass(frozen=True, kw_only=True)
class PlanSettings:
    """Options of :func:`plan` (those of ``mpc-docking plan``)."""

    n_intervals: int | None = None
    """Grid size N (default: the scenario's ``n_intervals``); at least 2 and at most
    :func:`~mpc_docking.scenario.max_n_intervals`."""
    solver: SolverName | None = None
    """Convex solver of the subproblems (default: PIQP in point mode,
    :data:`~mpc_docking.opt.solvers.POINT_PLAN_SOLVER`; Clarabel when synchronized)."""
    tf_s: float | None = None
    """Fixed final time, s (default: the scenario's ``tf_s``, else a global search over
    ``[tf_min_s, tf_max_s]``)."""
    compare: tuple[int, ...] = ()
    """Other grid sizes solved at the same tf (the paper's Fig. 4 comparison)."""
    mode: Literal["point", "synchronized"] = "point"
    """Docking conditions: ``point`` (the first seed's: docking points matched at tf) or
    ``synchronized`` (also the port frames mated and rates equal: the synchronized open-loop
    optimum at the fixed tf, the closed loop's reference; no tf search, no comparison)."""
    ipopt: bool = False
    """Cross-check the plan with CasADi/IPOPT on the same discretization (summary
    ``cross_check``; the ``nlp`` extra)."""

    def __post_init__(self) -> None:
        if self.solver is not None:
            _check_solver(self.solver)
        _check_seconds("tf_s", self.tf_s)
        _check_mode(self.mode)
        if self.mode == "synchronized" and self.compare:
            raise ValueError("a synchronized plan has no grid comparison (compare)")
        for name, n in [("n_intervals", self.n_intervals)] + [("compare", c)
                                                               for c in self.compare]:
            if n is None:
                continue
            if isinstance(n, bool) or not isinstance(n, int) or n < 2:
                raise ValueError(f"{name} must be an integer of at least 2, not {n!r}")
            problem = n_intervals_problem(n)
            if problem is not None:
                raise ValueError(f"{name} = {n}: {problem}")


@dataclass(frozen=True, kw_only=True)
class FlightSettings:
    """Options of :func:`fly` (those of ``mpc-docking run``)."""

    solver: SolverName | None = None
    """Convex solver of the controller's control steps (None:
    :func:`~mpc_docking.opt.solvers.mpc_solver`, PIQP, Clarabel with a corridor; the initial
    plan is Clarabel's)."""
    mode: DockingMode = "synchronized"
    """``synchronized``: docking needs every capture tolerance (position, velocity, port
    alignment, angular rate); ``point``: the docking points meet in position and velocity
    (the paper's conditions)."""
    tf_s: float | None = None
    """Scheduled docking time, s (default: the given plan's tf, else the scenario's
    ``tf_s``, else ``tf_max_s``)."""
    navigation_noise: bool = False
    """Fly on the scenario's ``[navigation]`` noise (seeded) instead of perfect navigation."""
    navigation: NavigationMode | None = None
    """``truth``, ``noise`` or ``filter`` (seeded sensors, the Kalman filter and the target
    MEKF; an observation hold, margins widened by the covariance); None: ``noise`` with
    ``navigation_noise``, else the scenario's ``[navigation] mode``."""
    timeout_s: float = 60.0
    """Time after the docking time to give up, s."""
    corridor: CorridorSettings | None = None
    """Approach corridor of the controller (None: none)."""
    record_subproblems: bool = False
    """Keep every convex subproblem's data (``FlightResult.run.subproblems``)."""

    def __post_init__(self) -> None:
        if self.solver is not None:
            _check_solver(self.solver)
        _check_mode(self.mode)
        _check_seconds("tf_s", self.tf_s)
        _check_seconds("timeout_s", self.timeout_s)
        if self.corridor is not None and not isinstance(self.corridor, CorridorSettings):
            raise ValueError("corridor must be a CorridorSettings")
        if self.navigation is not None and self.navigation not in NAVIGATION_MODES:
            raise ValueError(f"navigation must be one of {', '.join(NAVIGATION_MODES)}, not "
                             f"{self.navigation!r}")
        if self.navigation_noise and self.navigation not in (None, "noise"):
            raise ValueError(f"navigation_noise contradicts navigation={self.navigation!r}")


# --------------------------------------------------------------------------------------
# results


def _frame(columns: Mapping[str, Any]) -> pd.DataFrame:
    import pandas as pd

    return pd.DataFrame({k: np.asarray(v) for k, v in columns.items()})


@dataclass(frozen=True)
class PlanResult:
    """An open-loop plan and its verification (:func:`plan`)."""

    summary: PlanSummary
    """The figures of ``summary.json`` (:class:`~mpc_docking.jobs.plan.PlanSummary`)."""
    settings: PlanSettings
    outcome: PlanOutcome
    """Everything computed (planner, plan, re-simulation, tf search, Fig. 4 grids)."""

    @property
    def status(self) -> str:
        """``converged`` or ``not_converged`` (the SCP's convergence test)."""
        return self.summary.status

    @property
    def verified(self) -> bool:
        """The re-simulated plan meets the docking, keep-out and bound tolerances."""
        return self.summary.verified

    @property
    def tf_s(self) -> float:
        """Final time of the plan, s."""
        return self.summary.tf_s

    @property
    def t(self) -> np.ndarray:
        """Node times (N+1,), s."""
        return self.outcome.plan.t

    def to_dict(self) -> dict[str, Any]:
        """The ``summary.json`` content."""
        return asdict(self.summary)

    def to_dataframe(self) -> pd.DataFrame:
        """The plan's nodes, one row per node (N+1): ``t_s``, ``rho_{x,y,z}_lvlh_m``,
        ``rho_dot_{x,y,z}_lvlh_mps``, the servicer attitude ``servicer_w{1,2,3}_body_radps``,
        ``servicer_q{i,j,k,l}_body_to_inertial`` (``_body_to_lvlh`` for a scenario whose
        ``attitude_frame`` is ``lvlh``: the frame the plan's attitude is in), and the
        zero-order-hold controls of the interval starting at the node,
        ``force_{x,y,z}_lvlh_N`` and ``torque_{x,y,z}_body_Nm`` (NaN on the last node)."""
        from mpc_docking.util.io import LOG_COLUMNS

        p = self.outcome.plan
        traj = p.trajectory

        def held(u: np.ndarray | None) -> np.ndarray:
            if u is None:
                return np.full((len(p.t), 3), np.nan)
            return np.vstack([u, np.full((1, u.shape[1]), np.nan)])

        cols: dict[str, Any] = {"t_s": p.t}
        named = [(LOG_COLUMNS["rho"], traj.x[:, :3]), (LOG_COLUMNS["rho_dot"], traj.x[:, 3:]),
                 (tuple(f"force_{c}_lvlh_N" for c in "xyz"), held(traj.v)),
                 (LOG_COLUMNS["torque_body"], held(traj.m))]
        if traj.xa is not None:
            names = LOG_COLUMNS["xa_servicer"]
            if self.outcome.scenario.attitude_frame == "lvlh":
                names = tuple(n.replace("_body_to_inertial", "_body_to_lvlh") for n in names)
            named.insert(2, (names, traj.xa))
        for names, values in named:
            cols |= {name: values[:, i] for i, name in enumerate(names)}
        return _frame(cols)


@dataclass(frozen=True)
class FlightResult:
    """A closed-loop docking (:func:`fly`)."""

    summary: RunSummary
    """The figures of ``summary.json`` (:class:`~mpc_docking.sim.flight.records.RunSummary`)."""
    settings: FlightSettings
    scenario: Scenario
    run: RunResult
    """Everything the loop produced (per-step log and controller steps, settings)."""
    initial_plan: PlanResult | None = None
    """The plan the controller started from, when one was given."""

    @property
    def status(self) -> str:
        """The run status (``docked``, ``collision``, ``timeout``, ...)."""
        return str(self.summary.status)

    @property
    def reason(self) -> str:
        """Why the run ended as it did."""
        return self.summary.reason

    def to_dict(self) -> dict[str, Any]:
        """The ``summary.json`` content (summary, date, settings, provenance)."""
        from mpc_docking.jobs.run import run_summary_dict

        return run_summary_dict(self.run, self.scenario.source)

    def to_arrow(self) -> Any:
        """The per-step log as a :class:`pyarrow.Table` (the columns of ``log.parquet``)."""
        from mpc_docking.util.io import log_table

        return log_table(self.run.log)

    def to_dataframe(self) -> pd.DataFrame:
        """The per-step log, one row per control step, with the unit (and frame) in every
        column name (:data:`~mpc_docking.util.io.LOG_COLUMNS`: ``t_s``, ``rho_x_lvlh_m``, ...)."""
        return self.to_arrow().to_pandas()


# --------------------------------------------------------------------------------------
# plan, fly


def plan(scenario: Scenario | str | Path, *, progress: ProgressCallback | None = None,
         **settings: Any) -> PlanResult:
    """Plan the docking of a dof-6 scenario and verify it by re-simulation.

    Keyword arguments are :class:`PlanSettings` fields (``n_intervals``, ``solver``,
    ``tf_s``, ``compare``, ``mode``, ``ipopt``); ``progress`` receives the tf search's
    :class:`~mpc_docking.util.progress.ProgressEvent` s.

    Raises
    ------
    TypeError
        An unknown keyword.
    ValueError
        A bad setting, or a scenario that is not dof 6 (dof-3 rendezvous: the command line's
        ``plan``).
    SolverUnavailableError
        The chosen solver is not installed (one line with the install hint).
    """
    from mpc_docking.jobs.plan import execute_plan

    scenario = _scenario(scenario)
    cfg = PlanSettings(**settings)
    require_solver(cfg.solver or plan_solver(cfg.mode))
    if scenario.dof != 6:
        raise ValueError(f"plan() plans dof-6 dockings; {scenario.name!r} has dof "
                         f"{scenario.dof} (use `mpc-docking plan` for a rendezvous)")
    outcome = execute_plan(scenario, n_intervals=cfg.n_intervals, solver=cfg.solver,
                           tf=cfg.tf_s, compare=cfg.compare, progress=progress,
                           mode=cfg.mode, ipopt=cfg.ipopt)
    return PlanResult(outcome.summary, cfg, outcome)


def run_closed_loop(scenario: Scenario, **kwargs: Any) -> RunResult:
    """The closed loop itself (:func:`mpc_docking.sim.flight.run_closed_loop`): the
    :class:`~mpc_docking.sim.flight.options.FlightOptions` as keywords, ``t_dock`` required,
    a raw :class:`~mpc_docking.sim.flight.records.RunResult` back."""
    from mpc_docking.sim import flight

    return flight.run_closed_loop(scenario, **kwargs)


def fly(scenario: Scenario | str | Path, *, plan: PlanResult | None = None,
        progress: ProgressCallback | None = None, **settings: Any) -> FlightResult:
    """Fly the docking in closed loop: the MPC against the nonlinear truth plant.

    Keyword arguments are :class:`FlightSettings` fields (``solver``, ``mode``, ``tf_s``,
    ``navigation_noise``, ``navigation``, ``timeout_s``, ``corridor``,
    ``record_subproblems``).  With
    ``plan``, the controller starts from that plan (shifted onto its horizon grid at the
    first step) instead of computing its own initial plan, and the docking is scheduled at
    the plan's tf unless ``tf_s`` is given.  ``progress`` receives one
    :class:`~mpc_docking.util.progress.ProgressEvent` per control step.

    Raises
    ------
    TypeError
        An unknown keyword.
    ValueError
        A bad setting, or a scenario that is not dof 6.
    SolverUnavailableError
        The chosen solver is not installed (one line with the install hint).
    """
    from mpc_docking.control.docking import MpcController
    from mpc_docking.sim.flight import FlightOptions
    from mpc_docking.sim.flight import fly as fly_flight
    from mpc_docking.sim.flight.options import keepout_margin
    from mpc_docking.sim.limits import scheduled_docking_time

    scenario = _scenario(scenario)
    cfg = FlightSettings(**settings)
    solver = cfg.solver or mpc_solver(corridor=cfg.corridor is not None)
    cfg = replace(cfg, solver=require_solver(solver))
    if scenario.dof != 6:
        raise ValueError(f"fly() flies dof-6 dockings; {scenario.name!r} has dof "
                         f"{scenario.dof} (use `mpc-docking run` for a rendezvous)")
    nav_mode = cfg.navigation or ("noise" if cfg.navigation_noise else
                                  scenario.navigation.mode)
    if nav_mode == "noise" and not scenario.navigation.has_noise:
        raise ValueError(f"navigation_noise: {scenario.name!r} has no navigation noise (its "
                         "[navigation] sigmas are all 0 or absent)")
    t_dock = scheduled_docking_time(scenario, cfg.tf_s if cfg.tf_s is not None or plan is None
                                    else plan.tf_s)
    _check_horizon(scenario, t_dock, cfg.mode)
    controller = None
    if plan is not None:
        _check_plan_for(plan, scenario, cfg.mode)
        # the controller run_closed_loop would build, started from the given plan
        controller = MpcController(scenario, t_dock=t_dock, solver=cfg.solver, mode=cfg.mode,
                                   keepout_margin_m=keepout_margin(
                                       scenario, nav_mode == "noise"), corridor=cfg.corridor)
        controller.start_from(plan.t, plan.outcome.plan.trajectory)
    options = FlightOptions(t_dock=t_dock, solver=cfg.solver, mode=cfg.mode,
                            navigation_noise=cfg.navigation_noise, navigation=cfg.navigation,
                            timeout_s=cfg.timeout_s,
                            record_subproblems=cfg.record_subproblems, corridor=cfg.corridor)
    result = fly_flight(scenario, options, controller=controller, progress=progress)
    return FlightResult(result.summary, cfg, scenario, result, plan)


# --------------------------------------------------------------------------------------
# outputs


def _check_plan_for(plan: PlanResult, scenario: Scenario, mode: str) -> None:
    """A given plan must be of the flight's mode and start where the scenario's servicer
    does (``ValueError`` naming the difference; it was flown silently)."""
    from mpc_docking.guidance.docking import docking_model

    if plan.summary.mode != mode:
        raise ValueError(f"plan: a {plan.summary.mode} plan for a {mode} flight (their "
                         f"terminal conditions differ): plan with mode={mode!r}")
    x0 = np.asarray(plan.outcome.plan.trajectory.x[0], dtype=float)
    start = np.asarray(docking_model(scenario).x0, dtype=float)
    if not np.allclose(x0, start, rtol=1e-9, atol=1e-12):
        raise ValueError(f"plan: it starts at {np.array2string(x0, precision=4)} (LVLH m, "
                         f"m/s) but {scenario.name!r}'s servicer starts at "
                         f"{np.array2string(start, precision=4)}: plan this scenario")


def write_outputs(result: PlanResult | FlightResult, out: str | Path) -> list[Path]:
    """Write a result's files and its PDF report to the directory ``out`` (what
    ``mpc-docking plan`` / ``run`` write); returns the paths written.

    The directory is checked first (:func:`~mpc_docking.util.io.check_output_dir`); every file
    is written atomically, after all of it has been computed.
    """
    from mpc_docking.util.io import check_output_dir

    directory = check_output_dir(Path(out), "plan" if isinstance(result, PlanResult)
                                 else "run")
    if isinstance(result, PlanResult):
        from mpc_docking.jobs.plan import write_plan_outputs
        from mpc_docking.report import write_plan_report

        paths = write_plan_outputs(result.outcome, directory)
        return [*paths, write_plan_report(directory)]
    from mpc_docking.jobs.run import write_run_outputs

    return write_run_outputs(result.run, result.scenario, directory)


def write_report(result_dir: str | Path, out: str | Path | None = None) -> Path:
    """Re-render the PDF report of a result directory (default ``result_dir/report.pdf``);
    a damaged directory raises :class:`~mpc_docking.report.ResultDirError` (one line)."""
    from mpc_docking import report

    return report.write_report(Path(result_dir), None if out is None else Path(out))


# --------------------------------------------------------------------------------------
# campaigns and solver comparisons


@dataclass(frozen=True)
class CampaignResult:
    """A finished (or resumed) Monte Carlo campaign (:func:`run_campaign`; not named
    ``campaign``: that is the subpackage :mod:`mpc_docking.campaign`, whose import would
    shadow a function of the same name on the package).

    ``summary`` holds the figures of the campaign's ``summary.json`` (success rate and its
    Wilson interval, counts per status and reason, the worst runs with their re-fly
    commands); ``directory`` the campaign directory (Parquet rows in ``runs/``).
    """

    summary: dict[str, Any]
    directory: Path

    def to_dataframe(self) -> Any:
        """One row per run (pandas): seed/index, the dispersed values, status, reason and
        the summary figures."""
        from mpc_docking.campaign.results import ResultStore

        table = ResultStore(self.directory).table()
        if table is None:
            import pandas as pd

            return pd.DataFrame()
        return table.to_pandas()


def run_campaign(scenario: Scenario | str | Path, *, runs: int, out: str | Path, seed: int = 0,
             workers: int = 2, scheduler: str | None = None,
             mode: DockingMode = "synchronized", solver: SolverName = MPC_SOLVER,
             time_budget_s: float | None = None, report: bool = True,
             progress: bool = False, check_not_dockable: int = 0) -> CampaignResult:
    """Fly ``runs`` closed loops over the scenario's ``[dispersions]`` on Dask (a
    LocalCluster of ``workers`` processes, or the scheduler at ``scheduler``), appending
    one Parquet row per run to ``out`` as runs finish; an interrupted campaign resumes
    with the same arguments (:mod:`mpc_docking.campaign`).  ``scenario`` must come from a
    file (``load_scenario``, or ``scenario_with(..., save_as=...)``): its text is part of the
    campaign's identity.  ``check_not_dockable``: try harder on a seeded sample of that
    many not_dockable runs (:mod:`mpc_docking.campaign.recheck`; needs CasADi).

    Raises
    ------
    ValueError
        For a scenario without a file, a non-positive ``runs``/``workers``/
        ``time_budget_s``, an unknown ``mode`` or ``solver``, or a dof-3 scenario;
        :class:`~mpc_docking.campaign.results.CampaignMismatch` when ``out`` holds another
        campaign; :class:`~mpc_docking.util.io.OutputPathError` when ``out`` cannot be written.
    """
    from mpc_docking.campaign.runner import run_campaign as run_on_dask
    from mpc_docking.campaign.spec import CampaignSpec
    from mpc_docking.jobs.campaign import finish
    from mpc_docking.util.io import check_output_dir

    scenario = _scenario(scenario)
    _check_mode(mode)
    _check_solver(solver)
    check_output_dir(out, "campaign")  # OutputPathError (one line) before any work
    if not scenario.source:
        raise ValueError("campaign needs a scenario loaded from a file (use "
                         "scenario_with(..., save_as=PATH) for one built in code)")
    if scenario.dof != 6:
        raise ValueError(f"campaign flies dof-6 dockings; {scenario.name!r} has dof "
                         f"{scenario.dof}")
    if runs < 1 or workers < 1 or seed < 0 or check_not_dockable < 0:
        raise ValueError(f"runs and workers must be >= 1, seed and check_not_dockable >= 0, "
                         f"not {runs}, {workers}, {seed}, {check_not_dockable}")
    if time_budget_s is not None and not (isinstance(time_budget_s, int | float)
                                          and time_budget_s > 0.0):  # inf: no budget
        raise ValueError(f"time_budget_s must be a positive number of seconds or inf (no "
                         f"budget), not {time_budget_s!r}")
    from mpc_docking.sim.limits import scheduled_docking_time

    _check_horizon(scenario, scheduled_docking_time(scenario), mode)  # the nominal docking
    if check_not_dockable > 0:
        from mpc_docking.campaign.recheck import require_nlp

        require_nlp("check_not_dockable")
    directory = Path(out)
    spec = CampaignSpec(scenario=scenario,
                        scenario_text=Path(scenario.source).read_text(encoding="utf-8"),
                        scenario_path=str(scenario.source), runs=runs, seed=seed, mode=mode,
                        solver=solver, grid=(), time_budget_s=time_budget_s)
    store = run_on_dask(spec, directory, workers=workers, scheduler=scheduler,
                        progress=progress)
    summary = finish(spec, store, str(directory), report=report,
                              check_not_dockable=check_not_dockable, log=lambda _: None)
    return CampaignResult(summary=summary, directory=directory)


def compare_solvers(scenario: Scenario | str | Path, solvers: tuple[str, ...] = SOLVERS, *,
                    modes: tuple[DockingMode | Literal["corridor"], ...] = ("point",),
                    stride: int = 1, closed_loop: bool = True,
                    out: str | Path | None = None) -> Any:
    """The solver study (:mod:`mpc_docking.studies.solver_study`; default: every solver of
    :data:`~mpc_docking.opt.solvers.SOLVERS`, absent ones skipped): the scenario's
    closed-loop subproblem corpora re-solved by every solver against Clarabel at 1e-10,
    and (``closed_loop``) the closed loop per solver.  Returns the
    :class:`~mpc_docking.studies.solver_study.StudyResult`; with ``out`` also writes
    comparison.json, comparison.csv, comparison.parquet and comparison.pdf there."""
    from mpc_docking.studies import solver_study

    scenario = _scenario(scenario)
    if stride < 1:
        raise ValueError(f"stride must be at least 1, not {stride}")
    result = solver_study.compare_solvers(scenario, list(solvers), modes=list(modes),
                                          stride=stride, loop=closed_loop)
    if out is not None:
        solver_study.write_outputs(result, scenario, Path(out))
    return result
