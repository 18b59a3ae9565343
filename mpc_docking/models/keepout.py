"""The keep-out rule, stated once: what counts as entering the keep-out sphere.

The servicer's centre must stay outside the sphere of radius ``r_S + r_T`` about the
target's centre (Michael et al. 2013, Sec. 2.5).  The margin is ``|rho| - (r_S + r_T)``
(m, LVLH position ``rho`` of the servicer relative to the target), and

    margin >= -KEEPOUT_TOLERANCE_M

is the rule everywhere: a plan's verification (its re-simulated continuous trajectory,
:func:`mpc_docking.jobs.plan.verification_failures`), a run's collision check against the
truth (:mod:`mpc_docking.sim.flight`), the reports' "met" / "NOT MET", and docs/theory.md.
The tolerance is numerical slack only (an integrator's and a solver's digits), not a
clearance.

Clearance is carried by the constraints instead: a plan is solved with its keep-out sphere
grown by :data:`PLAN_KEEPOUT_MARGIN_M` (the constraint holds at the nodes; between them the
continuous trajectory dipped by up to 4.4e-6 m on the committed plans), and the closed
loop's controller by ``MODEL_KEEPOUT_MARGIN_M`` for its model error
(:mod:`mpc_docking.sim.flight.options`).
"""

from __future__ import annotations

KEEPOUT_TOLERANCE_M = 1e-6
"""Keep-out violation that counts as entering the sphere (a collision in a run, a failed
verification in a plan), m: numerical slack only."""

PLAN_KEEPOUT_MARGIN_M = 1e-5
"""Margin added to the keep-out radius in a plan's constraints, m: the plan's keep-out rows
hold at the grid's nodes and midpoints, and the continuous trajectory between them dipped
by up to 4.4e-6 m (tumbling_target 2.0e-6 m, michael2013 1.9e-7 m, the tf search's
4.35e-6 m, all at N = 210); the margin is twice that and stays far below any physical
scale of the problem (the sphere is metres)."""


def keepout_met(margin_m: float) -> bool:
    """Whether a keep-out margin ``|rho| - (r_S + r_T)`` (m) meets the rule."""
    return bool(margin_m >= -KEEPOUT_TOLERANCE_M)


def keepout_rule_text() -> str:
    """The rule in words, for reports and notes."""
    return (f"|rho| >= r_S + r_T - {KEEPOUT_TOLERANCE_M:g} m "
            "(a deeper violation is a collision in a run, NOT MET in a plan)")
