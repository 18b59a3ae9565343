"""The truth plants by name: :func:`make_plant` builds the native plant
(:class:`~mpc_docking.sim.plant.TruthPlant`) or Basilisk's
(:class:`~mpc_docking.sim.basilisk_plant.BasiliskPlant`) at a scenario's initial state."""

from __future__ import annotations

from mpc_docking.errors import MpcDockingError
from mpc_docking.scenario import PLANT_KINDS, PlantKind, Scenario
from mpc_docking.sim.interface import Plant


def make_plant(scenario: Scenario, kind: PlantKind = "native", **options: float) -> Plant:
    """The truth plant ``kind`` at the scenario's initial state.

    ``options`` go to the plant's constructor (``rtol``/``atol`` for ``native``,
    ``integration_step_s`` for ``basilisk``).  Raises :class:`MpcDockingError` for an
    unknown kind or when Basilisk is not installed.
    """
    from mpc_docking.sim.plant import (
        TruthPlant,
        initial_truth_state,
        plant_parameters_from_scenario,
    )

    params = plant_parameters_from_scenario(scenario)
    if kind == "native":
        return TruthPlant(params, initial_truth_state(scenario), **options)
    if kind == "basilisk":
        from mpc_docking.sim.basilisk_plant import BasiliskPlant

        return BasiliskPlant(params, initial_truth_state(scenario), **options)
    raise MpcDockingError(f"unknown plant {kind!r}; expected one of {PLANT_KINDS}")
