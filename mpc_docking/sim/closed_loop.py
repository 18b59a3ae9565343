"""Closed-loop docking and rendezvous: the MPC flying the nonlinear truth plant.

Each control period: navigation estimates the state from the truth (optionally noisy), the
controller computes a command, the truth plant integrates the held (and hardware-clipped)
command over ``Ts``.  The run ends as

* ``docked``: the docking-point position and velocity errors of the *truth* are inside the
  scenario's capture tolerances;
* ``collision``: the truth CoM separation dropped below the keep-out radius (checked on the
  dense output of every step) by more than ``COLLISION_TOLERANCE_M``;
* ``timeout``: no capture by ``t_dock + timeout_s``;
* ``aborted``: the plant or the controller raised.

:func:`run_rendezvous_closed_loop` flies a dof-3 rendezvous (Bevilacqua et al. 2008) with
:class:`~mpc_docking.controller.RendezvousController` against the same plant in its
attitude-held mode, to the fixed final time; it ends as

* ``captured``: at tf the truth position and velocity errors to the required final state
  are inside the scenario's capture tolerances (there are no docking ports in dof 3);
* ``missed``: they are not;
* ``aborted``: the plant or the controller raised.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from mpc_docking.controller import (
    RENDEZVOUS_HORIZON_INTERVALS,
    ControlStep,
    MpcController,
    RendezvousController,
)
from mpc_docking.docking import CorridorSettings, corridor_margin_deg
from mpc_docking.errors import MpcDockingError
from mpc_docking.opt.solvers import SolverName
from mpc_docking.rendezvous import RENDEZVOUS_COSTS, RendezvousCost
from mpc_docking.scenario import Scenario
from mpc_docking.sim.navigation import Navigator
from mpc_docking.sim.orbit import lvlh_basis
from mpc_docking.sim.plant import (
    TruthPlant,
    docking_errors,
    initial_truth_state,
    plant_parameters_from_scenario,
    relative_state,
)

FloatArray = NDArray[np.float64]
RunStatus = Literal["docked", "collision", "timeout", "aborted"]
RendezvousStatus = Literal["captured", "missed", "aborted"]
COLLISION_TOLERANCE_M = 1e-6
"""Keep-out violation of the truth that counts as a collision, m (numerical slack only)."""
MODEL_KEEPOUT_MARGIN_M = 1e-3
"""Keep-out margin of the controller's model for its model error, m (violations of up to
~0.1 mm were seen without it)."""


@dataclass(frozen=True)
class RunSummary:
    """Outcome figures of a closed-loop run (``summary.json``), SI units."""

    scenario: str
    status: RunStatus
    reason: str
    solver: str
    mode: str
    navigation_noise: bool
    t_dock_s: float
    t_capture_s: float | None
    docking_position_error_m: float
    docking_velocity_error_mps: float
    attitude_error_deg: float
    """Angle between the servicer port axis and the reversed target port axis at the end."""
    rate_error_degps: float
    """Norm of the inertial angular-velocity difference at the end, deg/s."""
    min_separation_m: float
    keepout_m: float
    delta_v_mps: float
    cost: float
    cost_thrust: float
    cost_torque: float
    solve_time_median_ms: float
    solve_time_p95_ms: float
    solve_time_max_ms: float
    step_time_median_ms: float
    step_time_p95_ms: float
    step_time_max_ms: float
    control_period_s: float
    fallbacks: int
    steps: int
    wall_time_s: float
    max_body_thrust_N: float
    max_torque_Nm: float


@dataclass
class RunLog:
    """One row per control step (arrays built by :meth:`arrays`)."""

    rows: list[dict[str, object]] = field(default_factory=list)

    def append(self, **row: object) -> None:
        self.rows.append(row)

    def arrays(self) -> dict[str, FloatArray]:
        """Column arrays (strings become fixed-width unicode arrays)."""
        if not self.rows:
            return {}
        return {k: np.array([r[k] for r in self.rows]) for k in self.rows[0]}


@dataclass(frozen=True)
class RunResult:
    """Everything a closed-loop run produced."""

    summary: RunSummary
    log: dict[str, FloatArray]
    """Per-step columns; ``t`` is the start of the step (controls are held on [t, t + Ts),
    states and errors are at its end, t + Ts)."""
    steps: list[ControlStep]
    solver_settings: dict[str, object]
    controller_settings: dict[str, object]
    subproblems: dict[str, FloatArray] | None = None
    """With ``record_subproblems``: ``step`` (record -> control step; the initial plan's
    records belong to step 0), per record ``k`` the SubproblemData fields as
    ``k00012/<field>`` (see :func:`mpc_docking.opt.subproblem.data_from_record`), and
    ``spec_*`` the subproblem spec."""


def _flatten_records(records: list[dict[str, FloatArray]], step: list[int],
                     ctrl: MpcController) -> dict[str, FloatArray]:
    """The recorded subproblems as flat npz arrays (see :attr:`RunResult.subproblems`)."""
    out: dict[str, FloatArray] = {"step": np.array(step, dtype=int)}
    spec = ctrl.subproblem.spec
    out |= {f"spec_{k}": np.array(v) for k, v in asdict(spec).items()}
    for i, rec in enumerate(records):
        out |= {f"k{i:05d}/{name}": value for name, value in rec.items()}
    return out


def timing_stats_ms(steps: list[ControlStep]) -> dict[str, float]:
    """Median, p95 and max of the solve and whole-step wall times of ``steps``, ms."""
    solve_ms = np.array([s.solve_time_s for s in steps]) * 1e3 if steps else np.zeros(1)
    step_ms = np.array([s.step_time_s for s in steps]) * 1e3 if steps else np.zeros(1)
    out: dict[str, float] = {}
    for name, ms in (("solve", solve_ms), ("step", step_ms)):
        out[f"{name}_time_median_ms"] = float(np.median(ms))
        out[f"{name}_time_p95_ms"] = float(np.percentile(ms, 95))
        out[f"{name}_time_max_ms"] = float(np.max(ms))
    return out


def _port_axes(state: object, params: object) -> tuple[float, float]:
    from mpc_docking.models.attitude import rotation_matrix

    xs = np.asarray(state.x_att_servicer)  # type: ignore[attr-defined]
    xt = np.asarray(state.x_att_target)  # type: ignore[attr-defined]
    Rs, Rt = rotation_matrix(xs[3:]), rotation_matrix(xt[3:])
    ds = Rs @ np.asarray(params.docking_point_servicer_body_m)  # type: ignore[attr-defined]
    dt = Rt @ np.asarray(params.docking_point_target_body_m)  # type: ignore[attr-defined]
    c = float(-ds @ dt / (np.linalg.norm(ds) * np.linalg.norm(dt)))
    att = float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))
    rate = float(np.degrees(np.linalg.norm(Rs @ xs[:3] - Rt @ xt[:3])))
    return att, rate


def _truth_port_axis(state: object, params: object) -> FloatArray:
    """The truth target's port axis ``C R_T d_T`` in target LVLH (3,), m."""
    from mpc_docking.models.attitude import rotation_matrix

    C = lvlh_basis(state.r_target_eci, state.v_target_eci)  # type: ignore[attr-defined]
    xt = np.asarray(state.x_att_target)  # type: ignore[attr-defined]
    d = np.asarray(params.docking_point_target_body_m)  # type: ignore[attr-defined]
    out: FloatArray = C @ rotation_matrix(xt[3:]) @ d
    return out


def run_closed_loop(
    scenario: Scenario,
    *,
    t_dock: float,
    solver: SolverName = "clarabel",
    mode: Literal["point", "synchronized"] = "point",
    navigation_noise: bool = False,
    timeout_s: float = 60.0,
    controller: MpcController | None = None,
    record_subproblems: bool = False,
    corridor: CorridorSettings | None = None,
    plant: TruthPlant | None = None,
) -> RunResult:
    """Fly a docking in closed loop against the truth plant.

    Parameters
    ----------
    scenario : Scenario
        A dof-6 scenario.
    t_dock : float
        Scheduled docking time, s.
    solver : {"clarabel", "osqp"}
    mode : {"point", "synchronized"}
        Docking conditions: ``point`` (docking points meet in position and velocity, the
        paper) or ``synchronized`` (also port axes antiparallel and angular velocities equal;
        capture then also needs the attitude and rate tolerances).
    navigation_noise : bool
        Use the scenario's ``[navigation]`` noise (seeded) instead of perfect navigation.
    timeout_s : float
        Time after ``t_dock`` to give up, s.
    controller : MpcController, optional
        A prepared controller (default: built from the scenario).
    record_subproblems : bool
        Keep the data of every convex subproblem solved during the run (its SubproblemData
        fields), with the control step it belongs to, in ``RunResult.subproblems``.
    corridor : CorridorSettings, optional
        Approach corridor of the controller (ignored with a prepared ``controller``: its
        own is used).  The log then records per step ``corridor_margin_deg``: the truth
        angle of rho from the target's port axis minus the half-angle, at the end of the
        step, when the corridor is active there (NaN otherwise), and ``corridor_slack_m``.
    plant : TruthPlant, optional
        The truth plant to fly (default: built from the scenario).  A campaign passes one
        whose parameters differ from the controller's model (dispersed masses, inertias,
        actuator errors).
    """
    wall0 = time.perf_counter()
    if scenario.dof != 6:
        raise MpcDockingError(f"run_closed_loop flies dof-6 dockings; {scenario.name!r} has dof "
                              f"{scenario.dof} (see run_rendezvous_closed_loop)")
    if plant is None:
        plant = TruthPlant(plant_parameters_from_scenario(scenario), initial_truth_state(scenario))
    params = plant.params
    nav = Navigator(params, scenario.attitude_frame,
                    scenario.navigation if navigation_noise else None)
    # the controller keeps a margin from the keep-out sphere for its model error (HCW and a
    # thrust held in LVLH, against two-body gravity and a thrust held in the turning body)
    # and, with navigation noise, three position sigmas more
    margin = MODEL_KEEPOUT_MARGIN_M + (
        3.0 * scenario.navigation.position_sigma_m if navigation_noise else 0.0)
    ctrl = controller or MpcController(scenario, t_dock=t_dock, solver=solver, mode=mode,
                                       keepout_margin_m=margin, corridor=corridor)
    cor = ctrl.corridor
    Ts = ctrl.settings.control_period_s
    cap = scenario.capture
    records: list[dict[str, FloatArray]] = []
    record_step: list[int] = []
    if record_subproblems:
        ctrl.subproblem.recorder = records
    log = RunLog()
    steps: list[ControlStep] = []
    status: RunStatus = "timeout"
    reason = ""
    min_sep = float(np.linalg.norm(relative_state(plant.state, params)[0]))
    dv = cost_v = cost_m = 0.0
    max_body = max_torque = 0.0
    t_capture: float | None = None
    try:
        while plant.state.t < t_dock + timeout_s:
            est = nav.estimate(plant.state)
            n_records = len(records)
            step = ctrl.step(est)
            record_step += [len(steps)] * (len(records) - n_records)
            res = plant.step(step.force_lvlh, step.torque_body, Ts)
            steps.append(step)
            f, m = res.force_body_applied, res.torque_body_applied
            dv += float(np.linalg.norm(f)) / params.mass_kg * Ts
            cost_v += float(f @ f) * Ts
            cost_m += float(m @ m) * Ts
            max_body = max(max_body, float(np.max(np.abs(f))))
            max_torque = max(max_torque, float(np.max(np.abs(m))))
            min_sep = min(min_sep, res.min_separation_m)
            ep, ev = docking_errors(res.state, params)
            att, rate = _port_axes(res.state, params)
            extra: dict[str, object] = {}
            if cor is not None:
                active = bool(cor.active(np.array([res.state.t]), step.t_dock)[0])
                extra = dict(
                    corridor_margin_deg=float(corridor_margin_deg(
                        res.relative[:3], _truth_port_axis(res.state, params),
                        cor.half_angle_deg)) if active else float("nan"),
                    corridor_slack_m=step.corridor_slack_m)
            log.append(
                t=step.t, rho=res.relative[:3], rho_dot=res.relative[3:], rho_est=est.x[:3],
                rho_dot_est=est.x[3:], force_lvlh_cmd=step.force_lvlh, force_body=f,
                torque_body_cmd=step.torque_body, torque_body=m, clipped=res.clipped,
                status=step.status, reason=step.reason, scp_iterations=step.scp_iterations,
                solve_time_s=step.solve_time_s, step_time_s=step.step_time_s,
                t_dock=step.t_dock, terminal_slack=step.terminal_slack,
                keepout_slack_m=step.keepout_slack_m,
                separation_margin_m=res.min_separation_m - params.keepout_radius_m,
                thrust_utilisation=np.abs(f) / params.max_thrust_N,
                docking_position_error=ep, docking_velocity_error=ev,
                attitude_error_deg=att, rate_error_degps=rate,
                xa_servicer=np.asarray(res.state.x_att_servicer),
                xa_target=np.asarray(res.state.x_att_target),
                **extra,
            )
            if res.min_separation_m < params.keepout_radius_m - COLLISION_TOLERANCE_M:
                status, reason = "collision", f"separation {res.min_separation_m:.6f} m"
                break
            captured = bool(np.linalg.norm(ep) <= cap.position_tol_m
                            and np.linalg.norm(ev) <= cap.velocity_tol_mps)
            if mode == "synchronized":
                captured = (captured and att <= cap.attitude_tol_deg
                            and rate <= cap.rate_tol_degps)
            if captured:
                status, t_capture = "docked", float(res.state.t)
                break
    except MpcDockingError as exc:
        status, reason = "aborted", str(exc)
    final = plant.state
    ep, ev = docking_errors(final, params)
    att, rate = _port_axes(final, params)
    mu_v, mu_m = scenario.maneuver.mu_v, scenario.maneuver.mu_m
    summary = RunSummary(
        scenario=scenario.name, status=status, reason=reason, solver=solver, mode=mode,
        navigation_noise=navigation_noise, t_dock_s=t_dock, t_capture_s=t_capture,
        docking_position_error_m=float(np.linalg.norm(ep)),
        docking_velocity_error_mps=float(np.linalg.norm(ev)),
        attitude_error_deg=att, rate_error_degps=rate, min_separation_m=min_sep,
        keepout_m=params.keepout_radius_m, delta_v_mps=dv,
        cost=mu_v * cost_v + mu_m * cost_m + scenario.maneuver.mu_tf * float(final.t),
        cost_thrust=cost_v, cost_torque=cost_m, **timing_stats_ms(steps),
        control_period_s=Ts, fallbacks=sum(s.status == "fallback" for s in steps),
        steps=len(steps), wall_time_s=time.perf_counter() - wall0,
        max_body_thrust_N=max_body, max_torque_Nm=max_torque,
    )
    return RunResult(summary=summary, log=log.arrays(), steps=steps,
                     solver_settings=asdict(ctrl.solver),
                     controller_settings=asdict(ctrl.settings) | (
                         {"corridor": asdict(cor)} if cor is not None else {}),
                     subproblems=_flatten_records(records, record_step, ctrl)
                     if record_subproblems else None)


# --------------------------------------------------------------------------------------
# dof 3: rendezvous to a fixed final time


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
    """The run's value of its cost (as :attr:`~mpc_docking.rendezvous.RendezvousPlan.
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
    :class:`~mpc_docking.controller.RendezvousController` solves the convex rendezvous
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
    solver : {"clarabel", "osqp"}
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
    nav = Navigator(params, scenario.attitude_frame,
                    scenario.navigation if navigation_noise else None)
    ctrl = controller or RendezvousController(
        scenario, tf=tf, cost=cost, solver=solver,
        horizon_intervals=horizon_intervals)
    tf = ctrl.tf
    Ts = ctrl.settings.control_period_s
    pb = ctrl.planner.problem
    umax = pb.max_accel_mps2
    rf, vf = pb.x_final[:3], pb.x_final[3:]
    log = RunLog()
    steps: list[ControlStep] = []
    status: RendezvousStatus = "missed"
    reason = ""
    dv = dv1 = energy = 0.0
    max_acc = max_viol = 0.0
    clipped = 0
    last_relative: FloatArray | None = None
    try:
        while tf - plant.state.t > 1e-9 * Ts:
            est = nav.estimate(plant.state)
            step = ctrl.step(est)
            dt = step.interval_s
            res = plant.step(step.force_lvlh, np.zeros(3), dt)
            steps.append(step)
            a = res.force_body_applied / params.mass_kg  # LVLH axes in attitude-held mode
            dv += float(np.linalg.norm(a)) * dt
            dv1 += float(np.sum(np.abs(a))) * dt
            energy += float(a @ a) * dt
            max_acc = max(max_acc, float(np.max(np.abs(a))))
            a_cmd = step.force_lvlh / params.mass_kg
            max_viol = max(max_viol, float(np.max(np.abs(a_cmd)) - umax) / umax * 100.0)
            clipped += int(res.clipped)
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
    except MpcDockingError as exc:
        status, reason = "aborted", str(exc)
    final = plant.state
    # the plant's relative state of the last step is computed before the ECI rounding
    # (ulp(|r|) ~ 1e-9 m at 7000 km), so it resolves the final error better
    if last_relative is not None:
        rho, rho_dot = last_relative[:3], last_relative[3:]
    else:
        rho, rho_dot = relative_state(final, params)
    ep, ev = float(np.linalg.norm(rho - rf)), float(np.linalg.norm(rho_dot - vf))
    cap = scenario.capture
    if status != "aborted":
        ok = ep <= cap.position_tol_m and ev <= cap.velocity_tol_mps
        status = "captured" if ok else "missed"
        if not ok:
            reason = (f"final errors {ep:.3g} m, {ev:.3g} m/s (tolerances "
                      f"{cap.position_tol_m:g} m, {cap.velocity_tol_mps:g} m/s)")
    kind = ctrl.cost
    w = pb.weight_w
    value = {"fuel": dv, "fuel_l1": dv1, "energy": energy,
             "time_fuel": (1.0 - w) * tf + w * energy}[kind]
    timing = timing_stats_ms(steps)
    total_step = float(sum(s.step_time_s for s in steps))
    summary = RendezvousRunSummary(
        scenario=scenario.name, status=status, reason=reason, solver=ctrl.planner.solver,
        cost=kind, navigation_noise=navigation_noise, tf_s=tf, t_end_s=float(final.t),
        horizon_intervals=ctrl.settings.horizon_intervals, control_period_s=Ts,
        final_position_error_m=ep, final_velocity_error_mps=ev,
        position_tol_m=cap.position_tol_m, velocity_tol_mps=cap.velocity_tol_mps,
        delta_v_mps=dv, delta_v_l1_mps=dv1, energy_m2ps3=energy, cost_value=value,
        max_accel_mps2=max_acc, max_command_violation_pct=max(max_viol, 0.0),
        clipped_steps=clipped, **timing,
        step_time_p95_pct_of_period=100.0 * timing["step_time_p95_ms"] / (1e3 * Ts),
        compute_pct_of_tf=100.0 * total_step / tf,
        fallbacks=sum(s.status == "fallback" for s in steps), steps=len(steps),
        wall_time_s=time.perf_counter() - wall0,
    )
    return RendezvousRunResult(summary=summary, log=log.arrays(), steps=steps,
                               solver_settings=asdict(ctrl.solver),
                               controller_settings=asdict(ctrl.settings))
