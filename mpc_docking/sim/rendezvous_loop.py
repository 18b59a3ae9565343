"""The closed-loop dof-3 rendezvous (Bevilacqua et al. 2008).

:func:`run_rendezvous_closed_loop` flies a dof-3 rendezvous (Bevilacqua et al. 2008) with
:class:`~mpc_docking.control.rendezvous.RendezvousController` against the same plant in its
attitude-held mode, to the fixed final time; it ends as

* ``captured``: at tf the truth position and velocity errors to the required final state
  are inside the scenario's capture tolerances (there are no docking ports in dof 3);
* ``missed``: they are not;
* ``aborted``: the plant or the controller raised.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from mpc_docking.control.base import ControlStep
from mpc_docking.control.rendezvous import RENDEZVOUS_HORIZON_INTERVALS, RendezvousController
from mpc_docking.errors import MpcDockingError
from mpc_docking.guidance.rendezvous import RENDEZVOUS_COSTS, RendezvousCost
from mpc_docking.opt.solvers import SolverName
from mpc_docking.opt.threads import single_blas_thread
from mpc_docking.scenario import Scenario
from mpc_docking.sim.flight.records import RunLog, finite_settings, timing_stats_ms
from mpc_docking.sim.navigation import Navigator
from mpc_docking.sim.plant import (
    TruthPlant,
    initial_truth_state,
    plant_parameters_from_scenario,
)
from mpc_docking.util.steady import steady_collector

FloatArray = NDArray[np.float64]

RendezvousStatus = Literal["captured", "missed", "aborted"]


@dataclass(frozen=True)
class RendezvousRunSummary:
    """Outcome figures of a closed-loop dof-3 rendezvous (``summary.json``), SI units.

    The dof-3 counterpart of :class:`RunSummary`: no docking ports, attitudes, keep-out or
    torques; the errors are those of the truth to the required final state at tf.
    """

    scenario: str
    status: RendezvousStatus
    reason: str
    solver: str
    cost: str
    """Rendezvous cost minimized by every step (``time_fuel`` at fixed tf: w int ||u||^2)."""
    navigation_noise: bool
    tf_s: float
    """Fixed final time of the run, s."""
    t_end_s: float
    """Time the run ended (tf unless aborted), s."""
    horizon_intervals: int
    control_period_s: float
    final_position_error_m: float
    """||r(t_end) - r_f|| of the truth, m."""
    final_velocity_error_mps: float
    """||v(t_end) - v_f|| of the truth (velocity seen in LVLH), m/s."""
    position_tol_m: float
    velocity_tol_mps: float
    delta_v_mps: float
    """Paper's Eq. (38) of the applied accelerations: sum_k ||u_k||_2 dt_k, m/s."""
    delta_v_l1_mps: float
    """sum_k ||u_k||_1 dt_k, m/s."""
    energy_m2ps3: float
    """sum_k ||u_k||^2 dt_k, m^2/s^3."""
    cost_value: float
    """The run's value of its cost (as :attr:`~mpc_docking.guidance.rendezvous.RendezvousPlan.
    cost_value`)."""
    max_accel_mps2: float
    """Largest applied per-axis acceleration, m/s^2."""
    max_command_violation_pct: float
    """Largest commanded per-axis excess over the bound before the plant's clipping, %."""
    clipped_steps: int
    solve_time_median_ms: float
    solve_time_p95_ms: float
    solve_time_max_ms: float
    step_time_median_ms: float
    step_time_p95_ms: float
    step_time_max_ms: float
    step_time_p95_pct_of_period: float
    """p95 controller step time in % of the control period Ts."""
    compute_pct_of_tf: float
    """Sum of the controller step times in % of tf (the paper's "CPU time in % of the
    maneuver time")."""
    fallbacks: int
    steps: int
    wall_time_s: float
    step_cpu_time_median_ms: float = 0.0
    """Median CPU time of the controller thread per step, ms (what the budget tests)."""
    step_cpu_time_p95_ms: float = 0.0
    step_cpu_time_max_ms: float = 0.0


@dataclass(frozen=True)
class RendezvousRunResult:
    """Everything a closed-loop rendezvous produced."""

    summary: RendezvousRunSummary
    log: dict[str, FloatArray]
    """Per-step columns; ``t`` is the start of the step (the command is held on
    [t, t + dt)), truth states and errors are at its end."""
    steps: list[ControlStep]
    solver_settings: dict[str, object]
    controller_settings: dict[str, object]


@dataclass
class _FlightTotals:
    """Running figures of the flown accelerations: delta-v (l2 and l1), energy, the largest
    acceleration component and command excess over the bound (%), the clipped steps."""

    dv: float = 0.0
    dv1: float = 0.0
    energy: float = 0.0
    max_acc: float = 0.0
    max_viol: float = 0.0
    clipped: int = 0

    def add(self, a: FloatArray, a_cmd: FloatArray, umax: float, dt: float,
            clipped: bool) -> None:
        """Add one step: applied acceleration ``a`` and commanded ``a_cmd`` (m/s^2) held
        for ``dt`` (s), against the bound ``umax``."""
        self.dv += float(np.linalg.norm(a)) * dt
        self.dv1 += float(np.sum(np.abs(a))) * dt
        self.energy += float(a @ a) * dt
        self.max_acc = max(self.max_acc, float(np.max(np.abs(a))))
        self.max_viol = max(self.max_viol, float(np.max(np.abs(a_cmd)) - umax) / umax * 100.0)
        self.clipped += int(clipped)

    def cost_value(self, kind: RendezvousCost, weight_w: float, tf: float) -> float:
        """The flown value of the rendezvous cost ``kind``."""
        return {"fuel": self.dv, "fuel_l1": self.dv1, "energy": self.energy,
                "time_fuel": (1.0 - weight_w) * tf + weight_w * self.energy}[kind]


def _fly(plant: TruthPlant, nav: Navigator, ctrl: RendezvousController, mass_kg: float,
         log: RunLog, steps: list[ControlStep], totals: _FlightTotals
         ) -> tuple[RendezvousStatus, str, FloatArray | None]:
    """The control loop to the final time, each step logged into ``log``, ``steps`` and
    ``totals``: ("missed", "", the plant's last relative state), or ("aborted", the
    reason, ...) when the plant or the controller raised."""
    tf, Ts = ctrl.tf, ctrl.settings.control_period_s
    pb = ctrl.planner.problem
    umax = pb.max_accel_mps2
    rf, vf = pb.x_final[:3], pb.x_final[3:]
    last_relative: FloatArray | None = None
    try:
        while tf - plant.truth.t > 1e-9 * Ts:
            est = nav.estimate(plant.truth)
            step = ctrl.step(est)
            dt = step.interval_s
            res = plant.step(step.force_lvlh, np.zeros(3), dt)
            steps.append(step)
            a = res.force_body_applied / mass_kg  # LVLH axes in attitude-held mode
            totals.add(a, step.force_lvlh / mass_kg, umax, dt, res.clipped)
            last_relative = res.relative
            r, v = res.relative[:3], res.relative[3:]
            log.append(
                t=step.t, dt=dt, rho=r, rho_dot=v, rho_est=est.x[:3], rho_dot_est=est.x[3:],
                force_lvlh_cmd=step.force_lvlh, accel_lvlh=a, clipped=res.clipped,
                status=step.status, reason=step.reason, scp_iterations=step.scp_iterations,
                solve_time_s=step.solve_time_s, step_time_s=step.step_time_s,
                t_final=step.t_dock, terminal_slack=step.terminal_slack,
                position_error_m=float(np.linalg.norm(r - rf)),
                velocity_error_mps=float(np.linalg.norm(v - vf)),
                horizon_real_intervals=int(np.count_nonzero(np.diff(step.plan_t) > 0.0)),
            )
    except Exception as exc:  # nothing escapes: the run ends with the reason
        return "aborted", (str(exc) if isinstance(exc, MpcDockingError)
                           else f"{type(exc).__name__}: {exc}"), last_relative
    return "missed", "", last_relative


def _judge(scenario: Scenario, status: RendezvousStatus, reason: str, ep: float, ev: float
           ) -> tuple[RendezvousStatus, str]:
    """The run's status and reason from the final errors ``ep`` (m) and ``ev`` (m/s)
    against the capture tolerances (an aborted run stays aborted)."""
    if status == "aborted":
        return status, reason
    cap = scenario.capture
    ok = ep <= cap.position_tol_m and ev <= cap.velocity_tol_mps
    return ("captured" if ok else "missed",
            f"final errors {ep:.3g} m, {ev:.3g} m/s "
            f"{'within' if ok else 'outside'} the tolerances "
            f"{cap.position_tol_m:g} m, {cap.velocity_tol_mps:g} m/s")


def _run_summary(scenario: Scenario, ctrl: RendezvousController, status: RendezvousStatus,
                 reason: str, navigation_noise: bool, t_end_s: float,
                 errors: tuple[float, float], totals: _FlightTotals,
                 steps: list[ControlStep], wall0: float) -> RendezvousRunSummary:
    """The summary of the run (``errors``: final position and velocity errors, m, m/s;
    ``wall0``: ``time.perf_counter()`` at its start)."""
    tf, Ts = ctrl.tf, ctrl.settings.control_period_s
    pb = ctrl.planner.problem
    ep, ev = errors
    cap = scenario.capture
    kind = ctrl.cost
    value = totals.cost_value(kind, pb.weight_w, tf)
    timing = timing_stats_ms(steps)
    total_step = float(sum(s.step_time_s for s in steps))
    return RendezvousRunSummary(
        scenario=scenario.name, status=status, reason=reason, solver=ctrl.planner.solver,
        cost=kind, navigation_noise=navigation_noise, tf_s=tf, t_end_s=t_end_s,
        horizon_intervals=ctrl.settings.horizon_intervals, control_period_s=Ts,
        final_position_error_m=ep, final_velocity_error_mps=ev,
        position_tol_m=cap.position_tol_m, velocity_tol_mps=cap.velocity_tol_mps,
        delta_v_mps=totals.dv, delta_v_l1_mps=totals.dv1, energy_m2ps3=totals.energy,
        cost_value=value, max_accel_mps2=totals.max_acc,
        max_command_violation_pct=max(totals.max_viol, 0.0),
        clipped_steps=totals.clipped, **timing,
        step_time_p95_pct_of_period=100.0 * timing["step_time_p95_ms"] / (1e3 * Ts),
        compute_pct_of_tf=100.0 * total_step / tf,
        fallbacks=sum(s.status == "fallback" for s in steps), steps=len(steps),
        wall_time_s=time.perf_counter() - wall0,
    )


@steady_collector()
@single_blas_thread()
def run_rendezvous_closed_loop(
    scenario: Scenario,
    *,
    tf: float,
    cost: RendezvousCost | None = None,
    solver: SolverName = "clarabel",
    navigation_noise: bool = False,
    horizon_intervals: int = RENDEZVOUS_HORIZON_INTERVALS,
    controller: RendezvousController | None = None,
) -> RendezvousRunResult:
    """Fly a dof-3 rendezvous in closed loop against the truth plant to the fixed final time.

    Each control period: navigation estimates the relative state (optionally noisy),
    :class:`~mpc_docking.control.rendezvous.RendezvousController` solves the convex rendezvous
    subproblem from it to the final state at ``tf`` and commands the first interval's LVLH
    force, and the plant (two-body gravity, attitude held in LVLH, per-axis LVLH thrust
    box) integrates it held over the interval (Ts, the last one shortened to end at tf).

    Parameters
    ----------
    scenario : Scenario
        A dof-3 scenario.
    tf : float
        Fixed final time, s.
    cost : str, optional
        Rendezvous cost (default: the scenario's).
    solver : {"clarabel", "osqp", "piqp"}
    navigation_noise : bool
        Use the scenario's ``[navigation]`` position and velocity noise (seeded).
    horizon_intervals : int
        Horizon N_h of the controller.
    controller : RendezvousController, optional
        A prepared controller (default: built from the arguments).
    """
    wall0 = time.perf_counter()
    if scenario.dof != 3:
        raise MpcDockingError(f"run_rendezvous_closed_loop needs a dof-3 scenario; "
                              f"{scenario.name!r} has dof {scenario.dof}")
    if cost is not None and cost not in RENDEZVOUS_COSTS:
        raise MpcDockingError(f"cost must be one of {RENDEZVOUS_COSTS}, not {cost!r}")
    params = plant_parameters_from_scenario(scenario)
    plant = TruthPlant(params, initial_truth_state(scenario))
    nav = Navigator(scenario.attitude_frame, scenario.navigation if navigation_noise else None)
    ctrl = controller or RendezvousController(
        scenario, tf=tf, cost=cost, solver=solver,
        horizon_intervals=horizon_intervals)
    pb = ctrl.planner.problem
    rf, vf = pb.x_final[:3], pb.x_final[3:]
    log = RunLog()
    steps: list[ControlStep] = []
    totals = _FlightTotals()
    status, reason, last_relative = _fly(plant, nav, ctrl, params.mass_kg, log, steps, totals)
    final = plant.truth
    # the plant's relative state of the last step is computed before the ECI rounding
    # (ulp(|r|) ~ 1e-9 m at 7000 km), so it resolves the final error better
    if last_relative is not None:
        rho, rho_dot = last_relative[:3], last_relative[3:]
    else:
        rho, rho_dot = final.rho_lvlh, final.rho_dot_lvlh
    ep, ev = float(np.linalg.norm(rho - rf)), float(np.linalg.norm(rho_dot - vf))
    status, reason = _judge(scenario, status, reason, ep, ev)
    summary = _run_summary(scenario, ctrl, status, reason, navigation_noise, float(final.t),
                           (ep, ev), totals, steps, wall0)
    return RendezvousRunResult(summary=summary, log=log.arrays(), steps=steps,
                               solver_settings=asdict(ctrl.solver),
                               controller_settings=finite_settings(asdict(ctrl.settings)))
