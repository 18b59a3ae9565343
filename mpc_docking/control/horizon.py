"""The docking controller's horizon grid, from the scenario's numbers alone: the command
line refuses a docking that needs too fine a grid before any solver or compiled kernel
loads (:func:`check_horizon`), and the controller uses the same rule
(:func:`mpc_docking.control.docking.horizon_intervals`)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from mpc_docking.errors import MpcDockingError
from mpc_docking.opt.grid_limits import SCREEN_COARSENING, intervals_for_rate
from mpc_docking.scenario import Scenario

HORIZON_INTERVALS = 30
"""The controller's horizon intervals where the tumble allows
(:attr:`mpc_docking.control.base.ControllerSettings.horizon_intervals`)."""

MAX_HORIZON_INTERVALS = 400
"""Most horizon intervals :func:`horizon_intervals` gives (a step on 400 intervals takes
about 10x one on 30: ~0.2 s of a 2 s control period); a docking that needs more is refused
(:class:`~mpc_docking.errors.MpcDockingError` naming an earlier window)."""


def needed_intervals(inertia_target: ArrayLike, rate_target: ArrayLike,
                     rate_servicer: ArrayLike, t_dock: float, mode: str,
                     screen_coarsening: int = SCREEN_COARSENING) -> int:
    """The docking controller's horizon intervals: :attr:`ControllerSettings.
    horizon_intervals` (30), or more when a horizon to ``t_dock`` that coarse would turn the
    attitude RK4 beyond :func:`~mpc_docking.opt.discretization.intervals_for_rate` at the
    fastest rate of the target's torque-free tumble (``|w_0| sqrt(J_max / J_min)``) or the
    servicer's initial rate -- on the multi-start's screening grid
    (``ceil(N / screen_coarsening)`` intervals) in synchronized mode.  ``tumbling_target.toml``
    needs 18 and keeps 30 (tests/data/sync_fast.toml, 3.4 deg/s: 26); a docking at 2000 s on
    its 2.2 deg/s target gets 80 (with 30 the initial plan's attitude RK4 diverged).

    ``rate_*``: the bodies' initial body rates (rad/s), ``inertia_target`` the target's
    principal moments (kg m^2)."""
    J = np.asarray(inertia_target, dtype=float)
    rate = max(float(np.linalg.norm(np.asarray(rate_target, dtype=float)))
               * math.sqrt(J.max() / J.min()),
               float(np.linalg.norm(np.asarray(rate_servicer, dtype=float))))
    need = intervals_for_rate(rate, float(t_dock))
    if mode == "synchronized":
        need *= screen_coarsening
    if need > MAX_HORIZON_INTERVALS:
        longest = t_dock * MAX_HORIZON_INTERVALS / need
        raise MpcDockingError(
            f"a docking at t = {t_dock:g} s on a target tumbling at up to "
            f"{math.degrees(rate):.3g} deg/s needs {need} horizon intervals for the attitude "
            f"discretization, more than {MAX_HORIZON_INTERVALS}: schedule it before about "
            f"{longest:.0f} s")
    return max(HORIZON_INTERVALS, need)


def check_horizon(scenario: Scenario, t_dock: float, mode: str) -> None:
    """Before any work: :class:`~mpc_docking.errors.MpcDockingError` when a docking of
    ``scenario`` at ``t_dock`` would need more than :data:`MAX_HORIZON_INTERVALS`
    (:func:`needed_intervals`, the multi-start's default screening)."""
    s, t = scenario.servicer.body, scenario.target.body
    if s is None or t is None:
        raise ValueError(f"scenario {scenario.name!r} is not a 6-DOF docking scenario")
    needed_intervals(t.inertia_kgm2, t.rate_body_radps, s.rate_body_radps, t_dock, mode)
