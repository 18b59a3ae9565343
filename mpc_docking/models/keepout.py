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
grown by :func:`plan_keepout_margin` (the constraint holds at the nodes and midpoints;
between them the continuous trajectory dips by about ``c dt^2``), and the closed
loop's controller by ``MODEL_KEEPOUT_MARGIN_M`` for its model error
(:mod:`mpc_docking.sim.flight.options`).
"""

from __future__ import annotations

KEEPOUT_TOLERANCE_M = 1e-6
"""Keep-out violation that counts as entering the sphere (a collision in a run, a failed
verification in a plan), m: numerical slack only."""

PLAN_KEEPOUT_MARGIN_M = 1e-5
"""Smallest margin added to the keep-out radius in a plan's constraints, m (see
:func:`plan_keepout_margin`)."""

PLAN_KEEPOUT_SAG_MPS2 = 4e-6
"""Coefficient of the grid's share of the plan margin, m/s^2: the continuous trajectory
dips below the constraint points (nodes and midpoints) by about ``c dt^2`` (a chord's
sagitta: quadratic in the interval dt); measured 4.4e-6 m at dt = 2 s (N = 210 over 420 s:
1.1e-6 m/s^2) and 1.1e-4 m at dt = 8.4 s (N = 50: 1.6e-6 m/s^2); 4e-6 is 2.5 times the
larger."""


def plan_keepout_margin(dt_s: float) -> float:
    """The margin a plan on intervals of ``dt_s`` (s) adds to its keep-out radius, m:
    ``max(PLAN_KEEPOUT_MARGIN_M, PLAN_KEEPOUT_SAG_MPS2 dt^2)`` (2e-5 m at N = 210 over 420 s,
    2.8e-4 m at N = 50), so that its continuous trajectory meets the keep-out rule between
    the constraint points; far below the sphere's metres."""
    return max(PLAN_KEEPOUT_MARGIN_M, PLAN_KEEPOUT_SAG_MPS2 * dt_s**2)


def keepout_met(margin_m: float) -> bool:
    """Whether a keep-out margin ``|rho| - (r_S + r_T)`` (m) meets the rule."""
    return bool(margin_m >= -KEEPOUT_TOLERANCE_M)


def keepout_rule_text() -> str:
    """The rule in words, for reports and notes."""
    return (f"|rho| >= r_S + r_T - {KEEPOUT_TOLERANCE_M:g} m "
            "(a deeper violation is a collision in a run, NOT MET in a plan)")
