"""The options of one closed-loop docking flight (:class:`FlightOptions`) and the constants
they default to."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from mpc_docking.guidance.docking import CorridorSettings
from mpc_docking.models.keepout import KEEPOUT_TOLERANCE_M
from mpc_docking.opt.solvers import SolverName
from mpc_docking.scenario import NAVIGATION_MODES, NavigationMode, Scenario

DockingMode = Literal["point", "synchronized"]
THRUST_FAULT_FRACTION = 0.2
"""Default :attr:`FlightOptions.thrust_fault_fraction`: a thruster axis that delivers less
than ``1 - thrust_fault_fraction`` of the force asked of it is degraded (a fault).  It must
exceed what a healthy thruster deviates: its magnitude accuracy plus the misalignment's
coupling from the other axes, judged only on steps where the axis is asked for at least
:data:`EXCITED_FRACTION` of its bound (so the coupling of a misalignment theta is at most
``theta sqrt(2) / EXCITED_FRACTION`` of the ask).  The default dispersions of
``tumbling_target.toml`` (3-sigma bounds: 6 % magnitude, 1.5 deg misalignment, i.e. 7.4 %
coupling) deviate at most 13.4 %; losses smaller than the threshold stay undetected and are
absorbed by the feedback as model error."""
MIN_AXIS_GAIN = 1e-3
"""An axis estimated to deliver less than this fraction of its ask is lost (gain 0)."""
EXCITED_FRACTION = 0.5
"""An axis's delivered force is compared with the ask only when the ask is at least this
fraction of the axis's bound (a small ask says little about the axis: the misalignment's
coupling from the other axes dominates it)."""
UNCERTAINTY_K_SIGMA = 3.0
"""Default :attr:`FlightOptions.uncertainty_k_sigma`: 3 sigma (99.7 % of a scalar normal;
the largest eigen-direction of the covariance is used, so the bound holds per direction)."""
OBSERVATION_FRACTION = 0.75
"""Default :attr:`FlightOptions.observation_fraction`: the observation hold ends when the
k-sigma capture figures are below three quarters of the capture tolerances (the rest is
the controller's own capture error, ~1e-4 m with truth navigation).  Measured on
``tumbling_target`` with the default sensors: the position figure settles at 0.62 of the
1 cm tolerance (3 sigma of the pose-limited relative position, ~4.8 mm per axis), reached
after ~60 s; with 0.5 the rule never ends the hold."""
COLLISION_TOLERANCE_M = KEEPOUT_TOLERANCE_M
"""Keep-out violation of the truth that counts as a collision, m (numerical slack only):
the one keep-out rule, :data:`mpc_docking.models.keepout.KEEPOUT_TOLERANCE_M`."""
MODEL_KEEPOUT_MARGIN_M = 1e-3
"""Keep-out margin of the controller's model for its model error, m (violations of up to
~0.1 mm were seen without it)."""


@dataclass(frozen=True, kw_only=True)
class FlightOptions:
    """How one docking is flown (:func:`~mpc_docking.sim.flight.fly`); SI units.

    Validated on construction: a bad value raises :class:`ValueError`."""

    t_dock: float
    """Scheduled docking time, s.  Contact is judged at the control instants (the plant is
    flown period by period), so a time between two of them is scheduled at the last instant
    before it (:func:`~mpc_docking.sim.dockability.control_instant`; a ``reschedule`` event
    says so)."""
    solver: SolverName | None = None
    """The control steps' solver (default: the given controller's, else
    :func:`~mpc_docking.opt.solvers.mpc_solver`: PIQP, Clarabel with a corridor)."""
    mode: DockingMode = "synchronized"
    """Docking conditions: ``synchronized`` (docking points meet in position and velocity,
    port frames mated (axes opposed, roll included) and angular velocities equal: a capture
    a docking mechanism accepts) or ``point`` (docking points only, the paper; ends
    ``point_reached`` unless the ports happen to be aligned and clocked too)."""
    navigation_noise: bool = False
    """Use the scenario's ``[navigation]`` noise (seeded) instead of perfect navigation (the
    same as ``navigation="noise"``)."""
    navigation: NavigationMode | None = None
    """``truth``, ``noise`` or ``filter`` (:mod:`~mpc_docking.sim.flight.navigation`); None:
    ``noise`` with :attr:`navigation_noise`, else the scenario's ``[navigation] mode``."""
    uncertainty_k_sigma: float = UNCERTAINTY_K_SIGMA
    """Mode ``filter``: the sigmas the keep-out and capture margins are widened by
    (:mod:`~mpc_docking.sim.flight.navigation`; 0 switches the tightening off)."""
    observation_s: float | None = None
    """Mode ``filter``: the observation hold before the approach, s (None: the scenario's
    ``[navigation] observation_s``); 0: the rule -- hold until the k-sigma capture figures
    are below :attr:`observation_fraction` of the capture tolerances, at most one approach
    (:mod:`~mpc_docking.sim.flight.observation`)."""
    observation_fraction: float = OBSERVATION_FRACTION
    """Mode ``filter`` with ``observation_s = 0``: the fraction of the capture tolerances
    the k-sigma capture figures must be below for the observation hold to end."""
    timeout_s: float = 60.0
    """Time after ``t_dock`` to give up, s."""
    record_subproblems: bool = False
    """Keep the data of every convex subproblem solved during the run (its SubproblemData
    fields), with the control step it belongs to, in ``RunResult.subproblems``."""
    corridor: CorridorSettings | None = None
    """Approach corridor of the controller (ignored with a prepared controller: its own is
    used).  The log then records per step ``corridor_margin_deg``: the truth angle of rho
    from the target's port axis minus the half-angle, at the end of the step, when the
    corridor is active there (NaN otherwise), and ``corridor_slack_m``."""
    capture_windows: int = 1
    """Later capture windows the run may re-plan to when the plan misses the docking
    conditions at the scheduled time (each one target rotation 2 pi / |w_T| later; the
    deadline moves to the new time + ``timeout_s``); then the safe hold."""
    infeasible_steps: int | None = None
    """The run of consecutive steps before the final approach (more than
    ``min_horizon_intervals`` periods to go) planned with a terminal slack above the capture
    tolerances that the lost-window rule needs before it judges, and over which it measures
    the plans' progress (:func:`~mpc_docking.sim.flight.phases.window_lost`).  Default: the
    controller's ``min_horizon_intervals``."""
    lost_window_margin: float = 1.0
    """The window is lost (after ``infeasible_steps`` plans that miss, and when their
    observed progress would not remove the miss in the time left) only once the time left
    is at most this multiple of the shortest time the actuators need to remove the last
    plan's miss (:func:`~mpc_docking.sim.flight.phases.miss_removal_time`, bang-bang with
    every axis at its bound).  Default 1: that time is a lower bound, so below it the
    window is lost by physics, above it the window may still be flown (a plateau of the
    slack while the servicer spins up to a fast tumble: issue 29 measured the old rule, 10
    steps without progress, give up 54-108 s into a 600 s approach at 5 deg/s); larger
    values give up earlier."""
    max_consecutive_fallbacks: int | None = None
    """Consecutive fallback steps (solver failure, time budget: the previous plan's open-loop
    control) before the safe hold; default the controller's ``min_horizon_intervals``, the
    shortest horizon it is designed to fly."""
    max_navigation_outage_s: float = 20.0
    """Longest navigation outage flown on the propagated estimate before the safe hold, s."""
    safe_hold_orbits: bool = True
    """Check the safe hold's coast over one orbit in the truth plant (else only the burn)."""
    thrust_fault_fraction: float = THRUST_FAULT_FRACTION
    """A thruster axis delivering less than ``1 - thrust_fault_fraction`` of its ask (on a
    step that asks at least half its bound) is degraded: a fault, its estimated gain
    compensates the later commands and lowers the controller's bound, and the docking is
    re-checked (default :data:`THRUST_FAULT_FRACTION`, where it comes from)."""

    def __post_init__(self) -> None:
        if not 0.0 < self.thrust_fault_fraction < 1.0:
            raise ValueError(f"thrust_fault_fraction must lie in (0, 1), got "
                             f"{self.thrust_fault_fraction!r}")
        if self.mode not in ("point", "synchronized"):
            raise ValueError(f"mode must be 'point' or 'synchronized', got {self.mode!r}")
        if not (math.isfinite(self.max_navigation_outage_s)
                and self.max_navigation_outage_s >= 0.0):
            raise ValueError("max_navigation_outage_s must be non-negative and finite, got "
                             f"{self.max_navigation_outage_s!r}")
        if self.capture_windows < 0:
            raise ValueError(f"capture_windows must be non-negative, got "
                             f"{self.capture_windows!r}")
        if self.navigation is not None and self.navigation not in NAVIGATION_MODES:
            raise ValueError(f"navigation must be one of {', '.join(NAVIGATION_MODES)}, got "
                             f"{self.navigation!r}")
        if self.navigation_noise and self.navigation not in (None, "noise"):
            raise ValueError(f"navigation_noise asks for navigation 'noise', not "
                             f"{self.navigation!r}")
        for name in ("uncertainty_k_sigma", "observation_fraction"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be non-negative and finite, got {value!r}")
        if self.observation_s is not None and not (math.isfinite(self.observation_s)
                                                   and self.observation_s >= 0.0):
            raise ValueError(f"observation_s must be non-negative and finite, got "
                             f"{self.observation_s!r}")
        if not (math.isfinite(self.lost_window_margin) and self.lost_window_margin > 0.0):
            raise ValueError("lost_window_margin must be positive and finite, got "
                             f"{self.lost_window_margin!r}")
        for name in ("infeasible_steps", "max_consecutive_fallbacks"):
            value = getattr(self, name)
            if value is not None and value < 1:
                raise ValueError(f"{name} must be at least 1 (or None), got {value!r}")


def navigation_mode(options: FlightOptions, scenario: Scenario) -> NavigationMode:
    """The navigation a flight flies with (:attr:`FlightOptions.navigation`)."""
    if options.navigation is not None:
        return options.navigation
    return "noise" if options.navigation_noise else scenario.navigation.mode


def keepout_margin(scenario: Scenario, navigation_noise: bool = False) -> float:
    """The keep-out margin of the controller's model, m: :data:`MODEL_KEEPOUT_MARGIN_M` for
    its model error (HCW against two-body gravity; set when the model also held the thrust
    in LVLH, left unchanged since) and, with navigation noise, three position sigmas more (what
    :func:`run_closed_loop` gives the controller it builds)."""
    return MODEL_KEEPOUT_MARGIN_M + (
        3.0 * scenario.navigation.position_sigma_m if navigation_noise else 0.0)
