"""Limits that a run is checked against before any work: the docking time it is scheduled
at and the number of control steps it may fly (light: the command line checks them at
once)."""

from __future__ import annotations

import math

from mpc_docking.errors import MpcDockingError
from mpc_docking.scenario import Scenario

MAX_RUN_STEPS = 100_000
"""Most control steps one run may fly (memory and time guard, :func:`check_run_length`)."""


def check_run_length(t_dock: float, timeout_s: float, control_period_s: float,
                     capture_windows: int = 1) -> None:
    """Raise :class:`MpcDockingError` for a run that cannot be flown: a non-finite or
    non-positive docking time, or more than :data:`MAX_RUN_STEPS` control steps."""
    if not (math.isfinite(t_dock) and t_dock > 0.0):
        raise MpcDockingError(f"the docking time must be positive and finite, not {t_dock!r}")
    if not (math.isfinite(timeout_s) and timeout_s >= 0.0):
        raise MpcDockingError(f"timeout_s must be non-negative and finite, not {timeout_s!r}")
    steps = (t_dock + timeout_s) * (1 + max(capture_windows, 0)) / control_period_s
    if steps > MAX_RUN_STEPS:
        raise MpcDockingError(
            f"a docking at t = {t_dock:g} s would fly up to {steps:.3g} control steps of "
            f"{control_period_s:g} s; at most {MAX_RUN_STEPS} (memory and time guard)")


def scheduled_docking_time(scenario: Scenario, tf: float | None = None) -> float:
    """Docking time of a run: ``tf``, else the scenario's ``tf_s``, else ``tf_max_s`` (s)."""
    if tf is not None:
        return float(tf)
    m = scenario.maneuver
    return float(m.tf_s if m.tf_s is not None else m.tf_max_s)
