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

from __future__ import annotations

from typing import TYPE_CHECKING

from mpc_docking._version import __version__ as __version__
from mpc_docking.errors import MpcDockingError, ScenarioError
from mpc_docking.util.lazy import lazy_names

if TYPE_CHECKING:  # the names below load on first use (module __getattr__, PEP 562)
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
    from mpc_docking.scenario import Scenario, load_scenario

_LAZY = {
    "Scenario": "mpc_docking.scenario",
    "load_scenario": "mpc_docking.scenario",
    **{name: "mpc_docking.api" for name in (
        "CampaignResult", "CorridorSettings", "FlightResult", "FlightSettings", "PlanResult",
        "PlanSettings", "ProgressEvent", "compare_solvers", "fly", "plan", "run_campaign",
        "run_closed_loop", "scenario_dict", "scenario_from_dict", "scenario_toml",
        "scenario_with", "write_outputs", "write_report")},
}
"""Where each public name lives: importing the package loads none of the solvers, compiled
kernels or plotting (the command line answers ``--version`` and ``validate`` at once); the
first use of a name imports its module."""


__getattr__, __dir__ = lazy_names("mpc_docking", _LAZY, globals())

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
