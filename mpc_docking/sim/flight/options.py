"""The options of one closed-loop docking flight (:class:`FlightOptions`) and the constants
they default to."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from mpc_docking.guidance.docking import CorridorSettings
from mpc_docking.models.keepout import KEEPOUT_TOLERANCE_M
from mpc_docking.opt.solvers import SolverName
from mpc_docking.scenario import Scenario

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
    port axes antiparallel and angular velocities equal: a capture a docking mechanism
    accepts) or ``point`` (docking points only, the paper; ends ``point_reached`` unless the
    ports happen to be aligned too)."""
    navigation_noise: bool = False
    """Use the scenario's ``[navigation]`` noise (seeded) instead of perfect navigation."""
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
    """The scheduled window counts as lost when this many consecutive steps before the final
    approach (more than ``min_horizon_intervals`` periods to go) planned with a terminal
    slack above the capture tolerances and the last of them no smaller (in slack/tolerance)
    than the first: the real-time SCP made no progress towards the docking conditions.
    Default: the controller's ``min_horizon_intervals`` (with two SCP iterations per step,
    20 iterations without progress)."""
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
        for name in ("infeasible_steps", "max_consecutive_fallbacks"):
            value = getattr(self, name)
            if value is not None and value < 1:
                raise ValueError(f"{name} must be at least 1 (or None), got {value!r}")


def keepout_margin(scenario: Scenario, navigation_noise: bool = False) -> float:
    """The keep-out margin of the controller's model, m: :data:`MODEL_KEEPOUT_MARGIN_M` for
    its model error (HCW and a thrust held in LVLH, against two-body gravity and a thrust
    held in the turning body) and, with navigation noise, three position sigmas more (what
    :func:`run_closed_loop` gives the controller it builds)."""
    return MODEL_KEEPOUT_MARGIN_M + (
        3.0 * scenario.navigation.position_sigma_m if navigation_noise else 0.0)
