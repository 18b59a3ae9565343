"""mpc-docking: successive-convexification guidance and MPC for docking with a tumbling target."""

from mpc_docking.errors import MpcDockingError, ScenarioError
from mpc_docking.scenario import Scenario, load_scenario

__all__ = ["MpcDockingError", "Scenario", "ScenarioError", "load_scenario"]
__version__ = "0.1.0"
