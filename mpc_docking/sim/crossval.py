"""Cross-validation of the native truth plant against Basilisk.

Two checks, both through the :class:`~mpc_docking.sim.interface.Plant` seam only:

* open loop: the same command history (LVLH force and body torque per control period, e.g.
  a recorded closed-loop run) flown in both plants; the largest differences over the whole
  maneuver of the relative position and velocity (target LVLH), both attitudes (rotation
  angle between the quaternions) and both body rates, against the tolerances of
  :func:`agreement_tolerances`;
* closed loop: the MPC flown against each plant (same scenario, mode and solver), with the
  status, capture figures and wall times of both.

The plants model the same physics (two-body gravity or degree-2 zonal J2 with the same
``mu``, ``J2`` and ``R_E``; rigid hubs with the same inertias; the gravity-gradient torque on
both bodies when the scenario has it, native kernel against Basilisk's
``GravityGradientEffector``; the same zero-order-hold, body-fixed, per-axis-clipped
actuators), so their differences are integration and round-off errors only;
:func:`agreement_tolerances` bounds them.  The torque adds no faster time scale (the
libration it drives has a frequency of order the mean motion ``n``, which the bounds
already take as ``lambda >= n``) and perturbs the rates by ``|T| / J ~ 1e-6 rad/s^2``, far
below the tumble's gyroscopic terms: the same bounds hold with it on
(tests/test_basilisk.py flies both settings, and a torque left out of one plant is
outside them).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Final, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from mpc_docking.opt.solvers import MPC_SOLVER, SolverName
from mpc_docking.scenario import Scenario
from mpc_docking.sim.flight.manager import run_closed_loop
from mpc_docking.sim.flight.records import RunSummary
from mpc_docking.sim.interface import Plant, PlantTruth
from mpc_docking.sim.plants import make_plant

FloatArray = NDArray[np.float64]

NATIVE_STEPS_PER_PERIOD: Final = 16
"""Bound on DOP853's accepted steps per control period in the native plant at its default
tolerances (measured: at most 9, mean 3.5-4, over 2-4 s periods with saturated random
commands on ``tumbling_target`` and ``short_docking``)."""
NATIVE_REFINEMENT: Final = 1000.0
"""Factor by which the reference native run tightens ``rtol`` and ``atol`` (1e-13, 1e-15:
above DOP853's floor of 100 eps) for the native plant's error estimate."""
ESTIMATE_SAFETY: Final = 10.0
"""Safety factor of :func:`estimated_tolerances` over the measured error estimates (they
are estimates: the Richardson factor assumes the asymptotic h^4 regime, round-off is
random)."""


@dataclass(frozen=True)
class AgreementTolerances:
    """Worst-case bounds on the native-vs-Basilisk differences over a maneuver (SI)."""

    position_m: float
    velocity_mps: float
    attitude_rad: float
    rate_radps: float
    terms: dict[str, float]
    """The individual error terms (see :func:`agreement_tolerances`)."""


def agreement_tolerances(
    *, duration_s: float, control_period_s: float, integration_step_s: float,
    orbit_radius_m: float, orbit_speed_mps: float, rho_max_m: float,
    rho_dot_max_mps: float, rate_max_radps: float, accel_max_mps2: float,
    mean_motion_radps: float, rtol: float = 1e-10, atol: float = 1e-12,
    native_steps_per_period: int = NATIVE_STEPS_PER_PERIOD,
) -> AgreementTolerances:
    """Bounds on the differences between the native plant (DOP853, ``rtol``/``atol``) and the
    Basilisk plant (RK4 at step ``h``) flying the same commands for ``T = duration_s``.

    With ``n_p = T / Ts`` periods, ``K = native_steps_per_period``, ``N = T / h`` RK4 steps,
    ``spacing`` the float64 ulp and ``lambda = max(rate_max, n)`` (every term a worst-case
    linear accumulation)::

        Basilisk round-off (absolute ECI hubs):  dp_b = N (ulp(|r|) + ulp(|v|) T),
                                                 dv_b = N ulp(|v|),  dq_b = dw_b = N eps
        native local tolerance (K n_p steps, relative state and the target orbit, whose
        error turns the LVLH frame by dr_T / |r|):
                                      dp_n = K n_p sqrt(3) (2 rtol rho_max + atol)
                                      dv_n = K n_p sqrt(3) (2 rtol v_max + atol) + n dp_n
                                      dq_n = 2 K n_p (rtol + atol)
                                      dw_n = K n_p sqrt(3) (rtol w_max + atol)
        RK4 truncation (Taylor remainder of y' = lambda y):  e = T lambda (lambda h)^4 / 120
        angle:  dtheta = 2 (dq_b + dq_n + e) + (dw_b + dw_n + e w_max) T
        a turned thrust (angle error dtheta of the servicer, |a| <= accel_max):
            dp_att = dtheta accel_max T^2 / 2,   dv_att = dtheta accel_max T

    and the tolerances are the sums: position ``dp_b + dp_n + e rho_max + dp_att``,
    velocity ``dv_b + dv_n + e v_max + dv_att``, attitude ``dtheta``, rate
    ``dw_b + dw_n + e w_max``.
    """
    T, h = float(duration_s), float(integration_step_s)
    n_p = math.ceil(T / control_period_s - 1e-9)
    N = math.ceil(T / h - 1e-9)
    K = native_steps_per_period
    eps = float(np.finfo(float).eps)
    ulp_r = float(np.spacing(orbit_radius_m))
    ulp_v = float(np.spacing(orbit_speed_mps))
    lam = max(rate_max_radps, mean_motion_radps)
    s3 = math.sqrt(3.0)
    terms = {
        "dp_basilisk_roundoff": N * (ulp_r + ulp_v * T),
        "dv_basilisk_roundoff": N * ulp_v,
        "dq_basilisk_roundoff": N * eps,
        "dp_native_tolerance": K * n_p * s3 * (2.0 * rtol * rho_max_m + atol),
        "dq_native_tolerance": 2.0 * K * n_p * (rtol + atol),
        "dw_native_tolerance": K * n_p * s3 * (rtol * rate_max_radps + atol),
        "rk4_relative": T * lam * (lam * h) ** 4 / 120.0,
    }
    terms["dv_native_tolerance"] = (K * n_p * s3 * (2.0 * rtol * rho_dot_max_mps + atol)
                                    + mean_motion_radps * terms["dp_native_tolerance"])
    e = terms["rk4_relative"]
    rate = terms["dq_basilisk_roundoff"] + terms["dw_native_tolerance"] + e * rate_max_radps
    angle = 2.0 * (terms["dq_basilisk_roundoff"] + terms["dq_native_tolerance"] + e) + rate * T
    terms["dp_turned_thrust"] = angle * accel_max_mps2 * T**2 / 2.0
    terms["dv_turned_thrust"] = angle * accel_max_mps2 * T
    position = (terms["dp_basilisk_roundoff"] + terms["dp_native_tolerance"] + e * rho_max_m
                + terms["dp_turned_thrust"])
    velocity = (terms["dv_basilisk_roundoff"] + terms["dv_native_tolerance"]
                + e * rho_dot_max_mps + terms["dv_turned_thrust"])
    return AgreementTolerances(position_m=position, velocity_mps=velocity, attitude_rad=angle,
                               rate_radps=rate, terms=terms)


@dataclass(frozen=True)
class Agreement:
    """Largest native-vs-Basilisk differences over an open-loop maneuver and their bounds."""

    steps: int
    duration_s: float
    position_m: float
    velocity_mps: float
    attitude_servicer_rad: float
    attitude_target_rad: float
    rate_servicer_radps: float
    rate_target_radps: float
    min_separation_m: float
    """Largest difference of the per-step minimum separations, m."""
    tolerances: AgreementTolerances
    """Worst-case bounds (:func:`agreement_tolerances`)."""
    estimated: AgreementTolerances | None
    """Tolerances from the plants' measured errors (:func:`estimated_tolerances`), if
    computed."""
    wall_native_s: float
    wall_basilisk_s: float

    def within_tolerances(self, tol: AgreementTolerances) -> bool:
        """Whether every difference is inside ``tol`` (the minimum separation inside the
        position tolerance)."""
        return (self.position_m <= tol.position_m and self.velocity_mps <= tol.velocity_mps
                and max(self.attitude_servicer_rad, self.attitude_target_rad)
                <= tol.attitude_rad
                and max(self.rate_servicer_radps, self.rate_target_radps) <= tol.rate_radps
                and self.min_separation_m <= tol.position_m)

    @property
    def within(self) -> bool:
        """Inside the worst-case bounds and, if computed, the estimated tolerances."""
        return self.within_tolerances(self.tolerances) and (
            self.estimated is None or self.within_tolerances(self.estimated))


def _angle(qa: FloatArray, qb: FloatArray) -> float:
    return float((Rotation.from_quat(qa).inv() * Rotation.from_quat(qb)).magnitude())


def fly_open_loop(plant: Plant, forces_lvlh: ArrayLike, torques_body: ArrayLike, dt: float,
                  ) -> tuple[list[PlantTruth], list[float], float]:
    """Reset ``plant`` and fly the command rows (N, 3) held ``dt`` s each; returns the truths
    after every step, the per-step minimum separations and the wall time, s."""
    f = np.asarray(forces_lvlh, dtype=float)
    m = np.asarray(torques_body, dtype=float)
    if f.ndim != 2 or f.shape[1] != 3 or m.shape != f.shape:
        raise ValueError(f"commands must be (N, 3) arrays, got {f.shape} and {m.shape}")
    plant.reset()
    truths: list[PlantTruth] = []
    seps: list[float] = []
    t0 = time.perf_counter()
    for fk, mk in zip(f, m, strict=True):
        res = plant.step(fk, mk, dt)
        truths.append(res.truth)
        seps.append(res.min_separation_m)
    return truths, seps, time.perf_counter() - t0


def _differences(ta: list[PlantTruth], tb: list[PlantTruth]) -> dict[str, float]:
    """Largest differences over the maneuver, per quantity (see :class:`Agreement`)."""
    pairs = list(zip(ta, tb, strict=True))

    def worst(values: list[float]) -> float:
        return float(max(values)) if values else 0.0

    return dict(
        position_m=worst([float(np.linalg.norm(x.rho_lvlh - y.rho_lvlh)) for x, y in pairs]),
        velocity_mps=worst([float(np.linalg.norm(x.rho_dot_lvlh - y.rho_dot_lvlh))
                            for x, y in pairs]),
        attitude_servicer_rad=worst([_angle(x.x_att_servicer[3:], y.x_att_servicer[3:])
                                     for x, y in pairs]),
        attitude_target_rad=worst([_angle(x.x_att_target[3:], y.x_att_target[3:])
                                   for x, y in pairs]),
        rate_servicer_radps=worst([float(np.linalg.norm(x.x_att_servicer[:3]
                                                        - y.x_att_servicer[:3]))
                                   for x, y in pairs]),
        rate_target_radps=worst([float(np.linalg.norm(x.x_att_target[:3] - y.x_att_target[:3]))
                                 for x, y in pairs]),
    )


def estimated_tolerances(native_error: dict[str, float], basilisk_error: dict[str, float],
                         *, safety: float = ESTIMATE_SAFETY) -> AgreementTolerances:
    """Tolerances from measured error estimates of each plant (:func:`compare_open_loop`):
    ``safety * (e_native + e_basilisk)`` per quantity, the attitude and rate tolerances
    covering both bodies."""
    def tol(*keys: str) -> float:
        return safety * max(native_error[k] + basilisk_error[k] for k in keys)

    terms = {f"native_{k}": v for k, v in native_error.items()}
    terms |= {f"basilisk_{k}": v for k, v in basilisk_error.items()}
    return AgreementTolerances(
        position_m=tol("position_m"), velocity_mps=tol("velocity_mps"),
        attitude_rad=tol("attitude_servicer_rad", "attitude_target_rad"),
        rate_radps=tol("rate_servicer_radps", "rate_target_radps"), terms=terms)


def compare_open_loop(scenario: Scenario, forces_lvlh: ArrayLike, torques_body: ArrayLike,
                      dt: float, *, basilisk_options: dict[str, float] | None = None,
                      refine: bool = True) -> Agreement:
    """Fly the same commands in the native and the Basilisk plant and compare them.

    The tolerances are the worst-case bounds of :func:`agreement_tolerances` and, with
    ``refine``, the tighter :func:`estimated_tolerances` from each plant's measured error:
    the native plant against itself at ``rtol, atol`` divided by
    :data:`NATIVE_REFINEMENT`, the Basilisk plant against itself at half the RK4 step
    (Richardson: the error of the step-``h`` run is ``16/15 |y_h - y_{h/2}|``; the
    difference also carries both runs' round-off).
    """
    from mpc_docking.sim.basilisk_plant import BasiliskPlant
    from mpc_docking.sim.plant import (
        TruthPlant,
        initial_truth_state,
        plant_parameters_from_scenario,
    )

    nat = make_plant(scenario, "native")
    bsk = make_plant(scenario, "basilisk", **(basilisk_options or {}))
    tn, sn, wall_n = fly_open_loop(nat, forces_lvlh, torques_body, dt)
    tb, sb, wall_b = fly_open_loop(bsk, forces_lvlh, torques_body, dt)
    h = float(getattr(bsk, "integration_step_s", None) or dt)
    duration = dt * len(tn)
    p = nat.params

    def worst(values: list[float]) -> float:
        return float(max(values)) if values else 0.0

    rho_max = worst([float(np.linalg.norm(t.rho_lvlh)) for t in tn])
    v_max = worst([float(np.linalg.norm(t.rho_dot_lvlh)) for t in tn])
    w_max = worst([float(max(np.linalg.norm(t.x_att_servicer[:3]),
                             np.linalg.norm(t.x_att_target[:3]))) for t in tn])
    mu, a = scenario.orbit.gravitational_parameter_m3ps2, scenario.orbit.semi_major_axis_m
    tol = agreement_tolerances(
        duration_s=duration, control_period_s=dt, integration_step_s=h,
        orbit_radius_m=a, orbit_speed_mps=math.sqrt(mu / a), rho_max_m=rho_max,
        rho_dot_max_mps=v_max, rate_max_radps=w_max,
        accel_max_mps2=math.sqrt(3.0) * p.max_thrust_N / p.mass_kg,
        mean_motion_radps=scenario.orbit.mean_motion_radps)
    estimated = None
    if refine:
        s0 = initial_truth_state(scenario)
        params = plant_parameters_from_scenario(scenario)
        fine_n = TruthPlant(params, s0, rtol=1e-10 / NATIVE_REFINEMENT,
                            atol=1e-12 / NATIVE_REFINEMENT)
        fine_b = BasiliskPlant(params, s0, integration_step_s=h / 2.0)
        tfn, _, _ = fly_open_loop(fine_n, forces_lvlh, torques_body, dt)
        tfb, _, _ = fly_open_loop(fine_b, forces_lvlh, torques_body, dt)
        e_b = {k: v * 16.0 / 15.0 for k, v in _differences(tb, tfb).items()}
        estimated = estimated_tolerances(_differences(tn, tfn), e_b)
    return Agreement(
        steps=len(tn), duration_s=duration, **_differences(tn, tb),
        min_separation_m=worst([abs(x - y) for x, y in zip(sn, sb, strict=True)]),
        tolerances=tol, estimated=estimated, wall_native_s=wall_n, wall_basilisk_s=wall_b,
    )


@dataclass(frozen=True)
class CrossvalResult:
    """Closed-loop runs in both plants and the open-loop agreement of the native commands."""

    native: RunSummary
    """The native closed loop."""
    basilisk: RunSummary
    """The Basilisk closed loop."""
    agreement: Agreement
    controller_time_native_s: float = 0.0
    """Sum of the controller's step times in the native closed loop, s (the rest of its
    wall time is the plant, navigation and logging)."""
    controller_time_basilisk_s: float = 0.0
    """The same in the Basilisk closed loop, s."""
    j2: bool = False
    """Whether both plants flew Earth's J2 (the scenario's ``[orbit] j2``)."""
    gravity_gradient: bool = False
    """Whether both plants flew the gravity-gradient torque (``[orbit] gravity_gradient``)."""


def crossval(scenario: Scenario, *, t_dock: float, mode: Literal["point", "synchronized"],
             solver: SolverName = MPC_SOLVER) -> CrossvalResult:
    """Fly the MPC in closed loop against both plants (same settings), then replay the native
    run's command history open loop in both plants and compare (:func:`compare_open_loop`)."""
    runs = {}
    # Basilisk first: the first run also pays one-off set-up costs (solver caches), which
    # would otherwise be charged to the native run
    for kind in ("basilisk", "native"):
        scn = replace(scenario, simulation=replace(scenario.simulation, plant=kind))
        runs[kind] = run_closed_loop(scn, t_dock=t_dock, solver=solver, mode=mode)
    log = runs["native"].log
    agreement = compare_open_loop(scenario, log["force_lvlh_cmd"], log["torque_body_cmd"],
                                  scenario.mpc.control_period_s)
    ctrl = {k: float(sum(st.step_time_s for st in r.steps)) for k, r in runs.items()}
    return CrossvalResult(native=runs["native"].summary, basilisk=runs["basilisk"].summary,
                          agreement=agreement, controller_time_native_s=ctrl["native"],
                          controller_time_basilisk_s=ctrl["basilisk"],
                          j2=scenario.orbit.j2,
                          gravity_gradient=scenario.orbit.gravity_gradient)


def format_crossval(result: CrossvalResult) -> str:
    """The cross-validation figures as text (one block per check)."""
    a, tol = result.agreement, result.agreement.tolerances
    lines = [f"physics in both plants: two-body gravity{' + J2' if result.j2 else ''}, "
             f"gravity-gradient torque {'on' if result.gravity_gradient else 'off'}",
             "closed loop (same scenario, mode, solver):"]
    for kind, s, c in (("native", result.native, result.controller_time_native_s),
                       ("basilisk", result.basilisk, result.controller_time_basilisk_s)):
        lines.append(
            f"  {kind:<8} {s.status}{' (' + s.reason + ')' if s.reason else ''}, capture at "
            f"{s.t_capture_s} s, errors {s.docking_position_error_m:.3e} m "
            f"{s.docking_velocity_error_mps:.3e} m/s {s.attitude_error_deg:.3f} deg "
            f"{s.rate_error_degps:.4f} deg/s, min sep {s.min_separation_m:.6f} m, "
            f"{s.steps} steps, wall {s.wall_time_s:.2f} s (controller {c:.2f} s, plant and "
            f"loop {s.wall_time_s - c:.2f} s)")
    lines += [
        f"open loop: the native run's {a.steps} commands ({a.duration_s:g} s) in both plants; "
        f"wall native {a.wall_native_s:.3f} s, basilisk {a.wall_basilisk_s:.3f} s",
        f"  {'quantity':<26} {'max difference':>15} {'estimated tol':>14} "
        f"{'worst-case bound':>17}",
    ]
    est = a.estimated
    for label, value, key in (
        ("relative position (m)", a.position_m, "position_m"),
        ("relative velocity (m/s)", a.velocity_mps, "velocity_mps"),
        ("servicer attitude (rad)", a.attitude_servicer_rad, "attitude_rad"),
        ("target attitude (rad)", a.attitude_target_rad, "attitude_rad"),
        ("servicer rate (rad/s)", a.rate_servicer_radps, "rate_radps"),
        ("target rate (rad/s)", a.rate_target_radps, "rate_radps"),
        ("min separation (m)", a.min_separation_m, "position_m"),
    ):
        e = f"{getattr(est, key):>14.3e}" if est is not None else f"{'-':>14}"
        lines.append(f"  {label:<26} {value:>15.3e} {e} {getattr(tol, key):>17.3e}")
    lines.append(f"  agreement {'within' if a.within else 'OUTSIDE'} tolerance "
                 f"(estimated: {ESTIMATE_SAFETY:g} x the plants' measured errors, native vs "
                 f"rtol/{NATIVE_REFINEMENT:g}, RK4 vs h/2)")
    return "\n".join(lines)
