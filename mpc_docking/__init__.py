"""mpc-docking: successive-convexification guidance and MPC for docking with a tumbling target.

The public API (see :mod:`mpc_docking.api`)::

    import mpc_docking as mpc

    scenario = mpc.load_scenario("scenarios/tumbling_target.toml")
    p = mpc.plan(scenario)                 # open-loop optimal plan, verified
    flight = mpc.fly(scenario, plan=p)     # closed loop started from that plan
    mpc.write_outputs(flight, "out/run")   # summary.json, log.parquet, report.pdf

Scenarios: :func:`load_scenario`, :func:`scenario_from_dict`, :func:`scenario_with`;
planning and flying: :func:`plan`, :func:`fly`, :func:`run_closed_loop`; outputs:
:func:`write_outputs`, :func:`write_report`; Monte Carlo campaigns :func:`run_campaign` and
the solver study :func:`compare_solvers`.  Results (:class:`PlanResult`,
:class:`FlightResult`) carry the figures of ``summary.json`` and ``to_dataframe()``.
"""

from mpc_docking.errors import MpcDockingError, ScenarioError
from mpc_docking.scenario import Scenario, load_scenario

__version__ = "0.1.0"

from mpc_docking.api import (
    CampaignResult,
    CorridorSettings,
    FlightResult,
    FlightSettings,
    PlanResult,
    PlanSettings,
    ProgressEvent,
    compare_solvers,
    fly,
    plan,
    run_campaign,
    run_closed_loop,
    scenario_dict,
    scenario_from_dict,
    scenario_toml,
    scenario_with,
    write_outputs,
    write_report,
)

__all__ = [
    "CampaignResult",
    "CorridorSettings",
    "FlightResult",
    "FlightSettings",
    "MpcDockingError",
    "PlanResult",
    "PlanSettings",
    "ProgressEvent",
    "Scenario",
    "ScenarioError",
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
