"""The mode manager of a docking flight: the phases of :mod:`mpc_docking.sim.flight.phases`
strung together, from the initial plan to the end, and nothing escaping.

:func:`fly` is the closed loop (one :class:`~mpc_docking.sim.flight.options.FlightOptions`);
:func:`run_closed_loop` is the same with the options as keywords (the public API's form).
No exception escapes once the flight has started: a failure of the controller or the plant
ends the run as ``error`` (reason: the exception), faults and a lost capture window abort to
the safe hold; the summary is always complete (statuses: :mod:`mpc_docking.sim.flight`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from mpc_docking.control.docking import MpcController
from mpc_docking.errors import MpcDockingError
from mpc_docking.opt.solvers import mpc_solver, require_solver
from mpc_docking.opt.threads import single_blas_thread
from mpc_docking.scenario import Scenario
from mpc_docking.sim.dockability import control_instant
from mpc_docking.sim.flight.assemble import assemble_result
from mpc_docking.sim.flight.navigation import FlightNavigation
from mpc_docking.sim.flight.observation import observe
from mpc_docking.sim.flight.options import FlightOptions, keepout_margin, navigation_mode
from mpc_docking.sim.flight.phases import (
    Flight,
    Outcome,
    control_step,
    initial_plan,
    missed_window,
    timeout,
    window_passed,
)
from mpc_docking.sim.flight.records import FloatArray, RunResult, RunStatus
from mpc_docking.sim.flight.safe_hold import fly_safe_hold
from mpc_docking.sim.flight.state import FlightAbort, FlightState
from mpc_docking.sim.interface import Plant
from mpc_docking.sim.limits import check_run_length
from mpc_docking.sim.navigation import Navigator
from mpc_docking.sim.plant import PlantIntegrationError
from mpc_docking.sim.plants import make_plant
from mpc_docking.util.progress import ProgressEvent
from mpc_docking.util.steady import steady_collector


def run_closed_loop(scenario: Scenario, *, controller: MpcController | None = None,
                    plant: Plant | None = None,
                    progress: Callable[[ProgressEvent], None] | None = None,
                    **options: Any) -> RunResult:
    """:func:`fly` with the :class:`FlightOptions` given as keywords (``t_dock`` required;
    an unknown keyword raises :class:`TypeError`, a bad value :class:`ValueError`)."""
    return fly(scenario, FlightOptions(**options), controller=controller, plant=plant,
               progress=progress)


@steady_collector()
@single_blas_thread()
def fly(scenario: Scenario, options: FlightOptions, *, controller: MpcController | None = None,
        plant: Plant | None = None,
        progress: Callable[[ProgressEvent], None] | None = None) -> RunResult:
    """Fly a docking in closed loop against the truth plant (statuses: module docstring).

    Parameters
    ----------
    scenario : Scenario
        A dof-6 scenario.
    options : FlightOptions
        The docking time, mode, solver, navigation, timeout, windows, fault thresholds.
    controller : MpcController, optional
        A prepared controller (default: built from the scenario and the options).
    plant : Plant, optional
        The truth plant to fly, reset to its initial state first (default: the scenario's
        ``[simulation] plant`` built by :func:`~mpc_docking.sim.plants.make_plant`).  The
        loop uses only the :class:`~mpc_docking.sim.interface.Plant` protocol.
    progress : callable, optional
        Called after every control step with a
        :class:`~mpc_docking.util.progress.ProgressEvent` (stage ``closed_loop``: steps done,
        the steps to ``t_dock``, simulated time, fallbacks so far).
    """
    o = options
    wall0 = time.perf_counter()
    if scenario.dof != 6:
        raise MpcDockingError(f"run_closed_loop flies dof-6 dockings; {scenario.name!r} has dof "
                              f"{scenario.dof} (see run_rendezvous_closed_loop)")
    check_run_length(o.t_dock, o.timeout_s, scenario.mpc.control_period_s, o.capture_windows)
    solver = o.solver
    if solver is None:
        solver = (controller.solver.name if controller is not None
                  else mpc_solver(corridor=o.corridor is not None))
    if controller is None:
        require_solver(solver)  # an absent solver is the caller's error, not a run's
    if plant is None:
        plant = make_plant(scenario, scenario.simulation.plant)
    else:
        plant.reset()
    nav_mode = navigation_mode(o, scenario)
    noise = nav_mode == "noise"
    nav_sigma = ((scenario.navigation.position_sigma_m, scenario.navigation.velocity_sigma_mps)
                 if noise else (0.0, 0.0))
    status: RunStatus = "timeout"
    reason = ""
    mode: str = o.mode
    t_dock = o.t_dock
    fl: FlightState | None = None
    f: Flight | None = None
    ctrl: MpcController | None = controller
    records: list[dict[str, FloatArray]] = []
    try:
        nav = FlightNavigation(  # the filter's settings are checked here: an error run
            scenario, nav_mode, k_sigma=o.uncertainty_k_sigma,
            truth_navigator=None if nav_mode == "filter" else Navigator(
                scenario.attitude_frame, scenario.navigation if noise else None))
        ctrl = controller or MpcController(
            _controller_scenario(scenario, nav), t_dock=o.t_dock, solver=solver, mode=o.mode,
            keepout_margin_m=keepout_margin(scenario, noise), corridor=o.corridor)
        mode = "synchronized" if ctrl.mode == "synchronized" else "point"
        ctrl.drain_events()  # a reused controller: not this run's
        fl = FlightState(scenario, plant, nav, ctrl, mode, noise,
                         o.thrust_fault_fraction)
        t_dock = _on_a_control_instant(fl, ctrl, o.t_dock)
        if o.record_subproblems:
            ctrl.subproblem.recorder = records
        min_h = ctrl.settings.min_horizon_intervals
        f = Flight(fl, o, ctrl, plant, mode, nav_sigma, t_dock=t_dock,
                   deadline=t_dock + o.timeout_s, windows_left=o.capture_windows,
                   max_fallbacks=min_h if o.max_consecutive_fallbacks is None
                   else o.max_consecutive_fallbacks,
                   max_infeasible=min_h if o.infeasible_steps is None else o.infeasible_steps,
                   progress=progress, records=records)
        status, reason = _fly_phases(f)
    except Exception as exc:  # before the flight (controller construction) or bookkeeping
        status, reason = "error", f"{type(exc).__name__}: {exc}"
    return assemble_result(scenario, fl, ctrl, plant, status, reason,
                           f.t_capture if f is not None else None, mode, solver,
                           noise, f.t_dock if f is not None else t_dock, records,
                           f.record_step if f is not None else [], o.record_subproblems, wall0)


def _controller_scenario(scenario: Scenario, nav: FlightNavigation) -> Scenario:
    """The scenario the controller is built from: with the filter, the target's inertia is
    the prior's (the controller never reads the truth's; its horizon is sized with it)."""
    prior, body = nav.prior_inertia_kgm2, scenario.target.body
    if prior is None or body is None:
        return scenario
    J = (float(prior[0]), float(prior[1]), float(prior[2]))
    return replace(scenario, target=replace(scenario.target, body=replace(body,
                                                                         inertia_kgm2=J)))


def _on_a_control_instant(fl: FlightState, ctrl: MpcController, t_dock: float) -> float:
    """The scheduled docking time ``t_dock`` (s), moved to a control instant when the
    controller's is none (contact is judged at the end of a control period), with a
    ``reschedule`` event; returns it, s."""
    t_start = float(fl.plant.truth.t)
    t_grid = control_instant(ctrl.t_dock, t_start, fl.Ts)
    if t_grid != ctrl.t_dock:  # a time between control instants: no step ends there
        ctrl.reschedule(t_start, t_grid, f"{ctrl.t_dock:g} s is not a control instant "
                        f"(Ts = {fl.Ts:g} s from t = {t_start:g} s) and contact is judged "
                        "at the end of a control period")
        fl.drain_controller_events()
        return t_grid
    return t_dock


def _fly_phases(f: Flight) -> Outcome:
    """Initial plan, then a control step per period until the capture, the deadline or an
    abort; an abort (and a timeout, and a controller's exception) ends in the safe hold."""
    fl, plant = f.state, f.plant
    status: RunStatus = "timeout"
    reason = ""
    hold_after: Outcome | None = None
    try:
        est = initial_plan(f, observe(f))
        first = True
        while plant.truth.t < f.deadline:
            if not first:
                est = fl.estimate(f.options.max_navigation_outage_s)
            first = False
            if window_passed(f, est):
                missed_window(f, est)
            out = control_step(f, est)
            if out.end is not None:
                status, reason = out.end
                break
            if out.next_estimate is not None:
                est, first = out.next_estimate, True  # the next step uses this estimate
        else:
            hold_after = timeout(f)
    except FlightAbort as ab:
        hold_after = (ab.status, ab.reason)
    except PlantIntegrationError as exc:
        status, reason = "error", f"plant: {exc}"
        fl.event(float(plant.truth.t), "fault", reason)
    except Exception as exc:  # the controller raised: an error, then hold if possible
        message = f"{type(exc).__name__}: {exc}"
        hold_after = ("error", message)
        fl.fault(float(plant.truth.t), f"controller: {message}")
    if hold_after is not None:
        status, reason = hold_after
        try:
            status, reason = fly_safe_hold(fl, status, reason,
                                           check_orbits=f.options.safe_hold_orbits)
        except Exception as exc:
            reason += f"; the safe hold failed: {type(exc).__name__}: {exc}"
            if status != "error":
                status = "error"
    return status, reason
