"""The closed-loop docking: the MPC flying the nonlinear truth plant, as a mode manager.

Each control period: navigation estimates the state from the truth (optionally noisy), the
controller computes a command, the truth plant integrates the held (and hardware-clipped)
command over ``Ts``.  The flight is a sequence of phases -- initial plan, approach, final
approach, capture check, reschedule, safe hold -- each a small unit of
:mod:`~mpc_docking.sim.flight.phases`, strung together by :mod:`~mpc_docking.sim.flight.manager`
(:func:`fly`, with :class:`~mpc_docking.sim.flight.options.FlightOptions`;
:func:`run_closed_loop`, the same with the options as keywords).  The state they share is
:class:`~mpc_docking.sim.flight.state.FlightState`; the result
:class:`~mpc_docking.sim.flight.records.RunResult`.

A docking run ends with one of these statuses (``RunSummary.status``), always with a
``reason``:

* ``docked``: at contact, in the *truth* plant, every capture criterion of the scenario holds
  (:func:`~mpc_docking.sim.capture.capture_criteria`): docking-point position and velocity
  (whole, and split along and across the target's port axis), port misalignment, roll
  (clocking) about the port axis and angular-rate mismatch;
* ``point_reached`` (point mode only): the docking points met in position and velocity, but
  the ports were not aligned, clocked or the rates not matched -- not required in point mode
  (the reason gives the values); a docking mechanism would not have captured;
* ``not_dockable``: before the final approach, a necessary condition of the capture failed
  (:func:`~mpc_docking.sim.dockability.not_dockable_reason`: the capture state out of reach
  with the thrust box, or the target's angular momentum out of reach with the torque box),
  or after a thruster axis degraded; then the safe hold.  A next window out of reach after a
  lost one is a ``safe_hold`` (the run missed a case that may have been dockable);
* ``safe_hold``: aborted to the passively safe hold (:func:`~mpc_docking.sim.safety.
  design_safe_hold`, its coast checked over one orbit in the truth plant): no usable
  initial plan, no capture window left, repeated fallbacks, a navigation outage, ...;
* ``collision``: the truth CoM separation dropped below the keep-out radius (checked on the
  dense output of every step, and of the safe-hold coast) by more than
  :data:`~mpc_docking.sim.flight.options.COLLISION_TOLERANCE_M`;
* ``timeout``: no capture by ``t_dock + timeout_s`` (the last capture window's); then the
  safe hold.  A scheduled instant that passes without capture is a lost window (the next
  one, one target rotation later, is planned with the multi-start while ``capture_windows``
  last; then the safe hold), so a run normally ends before its timeout;
* ``error``: the controller or the plant raised (the exception in the reason); after a
  controller error the safe hold is still flown.

``RunSummary.capture`` holds the four criteria (value, tolerance, required, met) at contact
or at the end of the docking attempt (the abort instant before a safe hold);
``RunSummary.events`` the run's events (``initial_plan``, ``reschedule``, ``replan``,
``fault``, ``not_dockable``, ``safe_hold``, ``capture``, ``collision``) and
``RunSummary.faults`` the number of faults (fallbacks, rejected or missing estimates,
thruster shortfalls, exceptions).  Faults handled: a solver failure or a step over its time
budget (the previous plan's control, then the safe hold after
``max_consecutive_fallbacks``), a non-finite or missing navigation estimate (the last good
one propagated, up to ``max_navigation_outage_s``), a thruster axis that delivers less than
commanded (detected from the applied force; the controller's bound is lowered and it
re-plans).

The dof-3 rendezvous loop is :mod:`mpc_docking.sim.rendezvous_loop`.
"""

from mpc_docking.sim.flight.manager import fly, run_closed_loop
from mpc_docking.sim.flight.options import FlightOptions
from mpc_docking.sim.flight.records import (
    RUN_STATUSES,
    RunLog,
    RunResult,
    RunStatus,
    RunSummary,
    success_status,
)

__all__ = ["RUN_STATUSES", "FlightOptions", "RunLog", "RunResult", "RunStatus", "RunSummary",
           "fly", "run_closed_loop", "success_status"]
