"""The observation phase (mode ``filter``): the servicer holds station while the filter
converges, then the uncertainty at capture is checked before the approach.

The hold (:func:`observe`): every control period the servicer is driven back to where the
hold began by a discrete LQR on the HCW model of the controller (the state the filter
estimates; the force within the thrust box), zero torque; the log rows are
``status = "observation"`` as the safe hold's are ``safe_hold``
(:func:`~mpc_docking.sim.flight.safe_hold.idle_row`).  At the default start (10 m along
track, at rest) the point is an equilibrium of the relative motion and the hold costs only
what the estimation noise asks.

How long:

* ``observation_s > 0`` (``FlightOptions.observation_s``, else ``[navigation]
  observation_s``): a fixed hold of that length;
* ``observation_s = 0``: the rule -- until the k-sigma capture figures
  (:class:`~mpc_docking.sim.flight.navigation.Uncertainty`) are below
  ``observation_fraction`` of the capture tolerances and the keep-out's widening below
  that fraction of the docked state's clearance, for at most one approach (``t_dock``).

The approach keeps its duration: the docking is re-scheduled by the observation time
(``t_dock`` is the maneuver's time from its start, as ``tf`` of the open-loop plan; the
scheduled instant of a docking is chosen once the target's motion is known).  Measured on
``tumbling_target`` with the default sensors: holding 126 s and keeping the instant at
420 s (a 294 s approach) cost J = 35.4 against 22.8 with truth navigation over 420 s.

Then (:func:`check_uncertainty`) the docking is ``not_dockable``, with the figures, when the
k-sigma capture figures exceed the tolerances or the tightened keep-out margin exceeds the
clearance of the docked state (the docking point itself would be inside the keep-out).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import solve_discrete_are

from mpc_docking.nav.estimate import Estimate
from mpc_docking.sim.flight.options import COLLISION_TOLERANCE_M
from mpc_docking.sim.flight.phases import Flight
from mpc_docking.sim.flight.safe_hold import idle_row
from mpc_docking.sim.flight.state import FlightAbort, FlightState

STATION_KEEPING_R = 1e4
"""LQR input weight of the station keeping, 1/N^2 against state weights of 1 (1/m^2,
s^2/m^2): a gentle hold (gains of some 0.01 N/m) that does not chase the position noise."""


def station_keeping_gain(fl: FlightState) -> np.ndarray:
    """The discrete LQR gain (3x6) of the HCW step of the controller's model, N per (m, m/s)."""
    A, B = fl.Ad, fl.Bd
    Q, R = np.eye(6), STATION_KEEPING_R * np.eye(3)
    P = solve_discrete_are(A, B, Q, R)
    K: np.ndarray = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    return K


def _done(f: Flight, t0: float, t: float, longest: float, latest: float) -> bool:
    fl, cap = f.state, f.capture
    if longest > 0.0:
        return t - t0 >= longest - 1e-9 * max(longest, 1.0)
    if t >= latest - 1e-9:
        return True
    u = fl.uncertainty
    if u is None:
        return False
    worst = max(u.ratios(cap.position_tol_m, cap.attitude_tol_deg, cap.rate_tol_degps).values())
    return (worst <= f.options.observation_fraction
            and fl.keepout_margin_m(u) - fl.base_keepout_margin_m
            <= f.options.observation_fraction * fl.docking_clearance_m())


def observe(f: Flight) -> Estimate:
    """The observation hold (module docstring); returns the estimate the approach starts
    from (without a filter: the first estimate, no hold).  Raises :class:`FlightAbort`."""
    fl, o = f.state, f.options
    est = fl.estimate(o.max_navigation_outage_s)
    if fl.nav.mode != "filter":
        return est
    longest = o.observation_s if o.observation_s is not None else (
        fl.scenario.navigation.observation_s)
    t0 = est.t
    latest = t0 + (f.ctrl.t_dock - t0)
    hold = np.concatenate([est.x[:3], np.zeros(3)])
    K = station_keeping_gain(fl)
    fmax = float(np.min(fl.thrust_axes)) / math.sqrt(3.0)  # inside the box in any attitude
    row = idle_row(fl, "observation", "observation hold while the filter converges")
    while not _done(f, t0, est.t, longest, latest):
        force = np.clip(-K @ (est.x - hold), -fmax, fmax)
        res = fl.apply(force, np.zeros(3), est, row=row)
        if res.min_separation_m < fl.params.keepout_radius_m - COLLISION_TOLERANCE_M:
            fl.end_state = res.truth
            fl.event(float(res.truth.t), "collision", f"separation {res.min_separation_m:.6f} m")
            raise FlightAbort("collision", f"separation {res.min_separation_m:.6f} m during "
                                           "the observation hold")
        est = fl.estimate(o.max_navigation_outage_s)
    fl.observation_s = est.t - t0
    if fl.observation_s > 0.0:  # the approach keeps its duration
        shift = fl.observation_s
        f.ctrl.reschedule(est.t, f.ctrl.t_dock + shift,
                          f"the approach starts after the observation hold of {shift:g} s "
                          "and keeps its duration")
        fl.drain_controller_events()
        f.t_dock += shift
        f.deadline += shift
    u = fl.uncertainty
    if u is not None:
        fl.navigation_figures["at_approach_start"] = {
            "t_s": est.t, "k_sigma": u.k_sigma,
            "capture_position_m": u.capture_position_m,
            "capture_attitude_deg": u.capture_attitude_deg,
            "capture_rate_degps": u.capture_rate_degps,
            "keepout_margin_m": fl.keepout_margin_m(u),
            "docking_clearance_m": fl.docking_clearance_m(),
            "rule": "fixed hold" if longest > 0 else (
                f"k-sigma capture figures below {f.options.observation_fraction:g} of the "
                "tolerances")}
    figures = describe(f) if u is not None else ""
    fl.event(est.t, "observation", f"observed {fl.observation_s:g} s"
                                   + (f" ({'fixed hold' if longest > 0 else 'rule'}); "
                                      + figures if figures else ""))
    check_uncertainty(f, est)
    return est


def describe(f: Flight) -> str:
    """The k-sigma capture figures against the tolerances, and the keep-out margin."""
    fl, cap, u = f.state, f.capture, f.state.uncertainty
    assert u is not None
    return (f"{u.k_sigma:g}-sigma capture figures: position {u.capture_position_m:.3g} m "
            f"(tolerance {cap.position_tol_m:g}), attitude {u.capture_attitude_deg:.3g} deg "
            f"({cap.attitude_tol_deg:g}), rate {u.capture_rate_degps:.3g} deg/s "
            f"({cap.rate_tol_degps:g}); keep-out margin {fl.keepout_margin_m(u):.3g} m "
            f"(clearance of the docked state {fl.docking_clearance_m():.3g} m)")


def check_uncertainty(f: Flight, est: Estimate) -> None:
    """``not_dockable`` (:class:`FlightAbort`, the figures in the reason) when the
    uncertainty at capture exceeds the capture tolerances or the tightened keep-out the
    docked state (module docstring)."""
    fl, cap, u = f.state, f.capture, f.state.uncertainty
    if u is None:
        return
    ratios = u.ratios(cap.position_tol_m, cap.attitude_tol_deg, cap.rate_tol_degps)
    over = [k for k, v in ratios.items() if not v <= 1.0]
    if fl.keepout_margin_m(u) > fl.docking_clearance_m():
        over.append("keep-out margin")
    if over:
        verdict = (f"the navigation uncertainty at capture exceeds {', '.join(over)} at "
                   f"t = {est.t:g} s ({f.ctrl.t_dock - est.t:g} s before t_dock): "
                   + describe(f))
        fl.event(est.t, "not_dockable", verdict)
        raise FlightAbort("not_dockable", verdict)
