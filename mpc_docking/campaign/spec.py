"""What a campaign flies (:class:`CampaignSpec`): the nominal scenario, the runs, the seed,
the mode, the solver, the envelope grid and the time budget; its identity decides whether a
campaign directory may be resumed."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace
from typing import Any, Literal

from mpc_docking.campaign.design import design_nominal
from mpc_docking.campaign.envelope import GridAxis, cell_scenario, grid_cells
from mpc_docking.opt.solvers import MPC_SOLVER, SolverName, require_solver
from mpc_docking.scenario import Scenario

Mode = Literal["point", "synchronized"]


@dataclass(frozen=True)
class CampaignSpec:
    """What a campaign flies; its :meth:`identity` must match to resume.

    Attributes
    ----------
    scenario : Scenario
        The nominal scenario (with its ``[dispersions]``).
    scenario_text : str
        The scenario file's text (its hash is part of the identity).
    scenario_path : str
        Where it was read from (for the re-fly commands).
    runs : int
        Runs per grid cell (the whole campaign without a grid).
    seed : int
    mode, solver : str
        Docking mode; solver: one of :data:`~mpc_docking.opt.solvers.SOLVERS`, installed
        (else :class:`~mpc_docking.opt.solvers.SolverUnavailableError`).
    grid : tuple of GridAxis
        Envelope axes (empty: a plain campaign).
    """

    scenario: Scenario
    scenario_text: str
    scenario_path: str
    runs: int
    seed: int
    mode: Mode = "synchronized"
    solver: SolverName = MPC_SOLVER
    grid: tuple[GridAxis, ...] = field(default_factory=tuple)
    time_budget_s: float | None = None
    """The controller's time budget per step, s (None: the scenario's ``[mpc]``;
    ``math.inf``: none, so rows do not depend on how loaded the machine is)."""

    def __post_init__(self) -> None:
        require_solver(self.solver)  # a choosable, installed solver, before any run

    @property
    def total(self) -> int:
        """Number of runs: ``runs`` times the grid's cells."""
        return self.runs * len(grid_cells(self.grid))

    def identity(self) -> dict[str, Any]:
        """The arguments that define the campaign's results (saved in campaign.json)."""
        return {
            "scenario_sha256": hashlib.sha256(self.scenario_text.encode()).hexdigest(),
            "runs": self.runs, "seed": self.seed, "mode": self.mode, "solver": self.solver,
            "grid": [axis.spec() for axis in self.grid],
            "time_budget_s": "scenario" if self.time_budget_s is None
            else str(self.time_budget_s),
        }

    def case(self, index: int) -> tuple[int, Scenario]:
        """Grid cell and nominal scenario of run ``index`` (the cell's, with the envelope's
        design draws of :mod:`~mpc_docking.campaign.design` when ``[dispersions]`` has
        them)."""
        cell = index // self.runs
        nominal = cell_scenario(self.scenario, self.grid, cell)
        nominal = design_nominal(nominal, self.seed, index)[0]
        if self.time_budget_s is not None:
            nominal = replace(nominal, mpc=replace(nominal.mpc, time_budget_s=self.time_budget_s))
        return cell, nominal

    def design_values(self, index: int) -> dict[str, float]:
        """The ``design_*`` columns of run ``index`` (empty without design draws)."""
        cell = index // self.runs
        return design_nominal(cell_scenario(self.scenario, self.grid, cell), self.seed,
                              index)[1]

    def command(self, out: str, index: int | None = None) -> str:
        """The command line that runs this campaign (or re-flies run ``index`` alone)."""
        parts = ["mpc-docking", "campaign", self.scenario_path, "--runs", str(self.runs),
                 "--seed", str(self.seed), "--mode", self.mode, "--solver", self.solver]
        for axis in self.grid:
            parts += ["--grid", axis.spec()]
        if self.time_budget_s is not None:
            parts += ["--time-budget", str(self.time_budget_s)]
        parts += ["--out", out]
        if index is not None:
            parts += ["--only", str(index)]
        return " ".join(parts)
