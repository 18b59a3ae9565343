"""The safe hold (:func:`fly_safe_hold`): where every aborted docking ends -- one short burn
chosen on the CW drift, then a coast whose separation is checked in the truth plant."""

from __future__ import annotations

import math

import numpy as np

from mpc_docking.sim.flight.options import COLLISION_TOLERANCE_M
from mpc_docking.sim.flight.records import RunStatus
from mpc_docking.sim.flight.state import FlightState
from mpc_docking.sim.safety import HOLD_ORBITS, design_safe_hold


def idle_row(fl: FlightState, status: str, reason: str) -> dict[str, object]:
    """The log row of a step the controller does not plan (safe hold, observation): its
    status and reason, the controller's columns NaN or zero."""
    nan = float("nan")
    slack_nan = np.full(12 if fl.mode == "synchronized" else 6, nan)
    row: dict[str, object] = dict(
        status=status, reason=reason, scp_iterations=0, solve_time_s=0.0,
        step_time_s=0.0, compute_time_s=0.0, t_dock=float(fl.ctrl.t_dock),
        terminal_slack=slack_nan,
        keepout_slack_m=nan)
    if fl.ctrl.corridor is not None:
        row |= dict(corridor_margin_deg=nan, corridor_slack_m=nan)
    return row


def fly_safe_hold(fl: FlightState, status: RunStatus, reason: str, *,
                  check_orbits: bool) -> tuple[RunStatus, str]:
    """Abort to the passively safe hold: the burn of
    :func:`~mpc_docking.sim.safety.design_safe_hold`, then the coast of one orbit in the truth
    plant (its minimum separation checked); returns the run's final status and reason
    (``collision`` when the drift entered the keep-out)."""
    p, ctrl = fl.params, fl.ctrl
    t0 = float(fl.plant.truth.t)
    if fl.end_state is None:
        fl.end_state = fl.plant.truth
    x0 = fl.last_est.x if fl.last_est is not None else None
    fmax = float(min(np.min(fl.thrust_axes), np.min(ctrl.model.max_thrust_N)))
    if x0 is None:
        x0 = fl.plant.truth.relative
        fmax = 0.0  # no estimate: no burn, coast
    burn = design_safe_hold(np.asarray(x0, dtype=float), mean_motion=ctrl.model.mean_motion,
                            mass_kg=ctrl.model.mass_kg, max_force_N=fmax,
                            control_period_s=fl.Ts)
    f = burn.force_lvlh_N
    fl.event(t0, "safe_hold", (
        f"{status}: {reason}; hold burn {np.linalg.norm(f):.3g} N along "
        f"{np.array2string(f / max(float(np.linalg.norm(f)), 1e-300), precision=3)} (LVLH) for "
        f"{burn.periods} x {fl.Ts:g} s, predicted min separation "
        f"{burn.predicted_min_separation_m:.3g} m over the burn and "
        f"{HOLD_ORBITS:g} orbit"))
    row = idle_row(fl, "safe_hold", reason)
    min_burn = math.inf
    for _ in range(burn.periods):
        res = fl.apply(f, np.zeros(3), fl.last_est, row=row)
        min_burn = min(min_burn, res.min_separation_m)
    coast_min = math.inf
    if check_orbits:
        left, chunk = burn.coast_s, 10.0 * fl.Ts * max(ctrl.settings.horizon_intervals, 1)
        while left > 1e-9:
            dt = min(chunk, left)
            res = fl.plant.step(np.zeros(3), np.zeros(3), dt)
            coast_min = min(coast_min, res.min_separation_m)
            left -= dt
        fl.min_sep = min(fl.min_sep, coast_min)
    hold_min = min(min_burn, coast_min)
    fl.safe_hold = {
        "t_start_s": t0, "burn_force_lvlh_N": [float(v) for v in f],
        "burn_s": burn.periods * fl.Ts,
        "burn_delta_v_mps": float(np.linalg.norm(f)) / p.mass_kg * burn.periods * fl.Ts,
        "predicted_min_separation_m": burn.predicted_min_separation_m,
        "coast_s": burn.coast_s if check_orbits else 0.0,
        "truth_min_separation_m": hold_min if math.isfinite(hold_min) else None,
    }
    if hold_min < p.keepout_radius_m - COLLISION_TOLERANCE_M:
        fl.event(float(fl.plant.truth.t), "collision",
                   f"the safe-hold drift entered the keep-out: separation {hold_min:.6f} m")
        return "collision", (f"{reason}; the safe-hold drift entered the keep-out "
                             f"(separation {hold_min:.6f} m)")
    if check_orbits:
        reason += (f"; safe hold verified in the truth plant: min separation "
                   f"{hold_min:.3g} m over the burn and {burn.coast_s:.0f} s of coast")
    return status, reason
