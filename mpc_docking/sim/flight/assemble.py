"""The end of a flight: its :class:`~mpc_docking.sim.flight.records.RunResult` assembled
from the flight's state, whatever happened (a flight that failed before its first step
included)."""

from __future__ import annotations

import time
from dataclasses import asdict

import numpy as np

from mpc_docking.control.docking import MpcController
from mpc_docking.scenario import Scenario
from mpc_docking.sim.capture import truth_criteria
from mpc_docking.sim.flight.records import (
    FloatArray,
    RunResult,
    RunStatus,
    RunSummary,
    finite_settings,
    flatten_records,
    timing_stats_ms,
)
from mpc_docking.sim.flight.state import FlightState
from mpc_docking.sim.interface import Plant, docking_errors_lvlh


def assemble_result(scenario: Scenario, fl: FlightState | None, ctrl: MpcController | None,
                    plant: Plant, status: RunStatus, reason: str, t_capture: float | None,
                    mode: str, solver: str, navigation_noise: bool, t_dock: float,
                    records: list[dict[str, FloatArray]], record_step: list[int],
                    record_subproblems: bool, wall0: float) -> RunResult:
    """The run's result: the summary (capture criteria at contact or at the end, the
    accounting, timings, events), the log, the steps and the settings (``fl`` None: the
    flight failed before it started; the summary says so)."""
    params, cap = plant.params, scenario.capture
    end = fl.end_state if fl is not None and fl.end_state is not None else plant.truth
    ep, ev = docking_errors_lvlh(end, params)
    criteria, (att, rate, roll) = truth_criteria(end, params, cap, mode)
    mu_v, mu_m = scenario.maneuver.mu_v, scenario.maneuver.mu_m
    steps = fl.steps if fl is not None else []
    cost_v = fl.cost_v if fl is not None else 0.0
    cost_m = fl.cost_m if fl is not None else 0.0
    summary = RunSummary(
        scenario=scenario.name, status=status, reason=reason, solver=solver, mode=mode,
        navigation_noise=navigation_noise, t_dock_s=t_dock, t_capture_s=t_capture,
        docking_position_error_m=float(np.linalg.norm(ep)),
        docking_velocity_error_mps=float(np.linalg.norm(ev)),
        attitude_error_deg=att, rate_error_degps=rate,
        min_separation_m=fl.min_sep if fl is not None else float(
            np.linalg.norm(scenario.servicer.position_lvlh_m)),
        keepout_m=params.keepout_radius_m, delta_v_mps=fl.dv if fl is not None else 0.0,
        cost=mu_v * cost_v + mu_m * cost_m + scenario.maneuver.mu_tf * float(end.t),
        cost_thrust=cost_v, cost_torque=cost_m, **timing_stats_ms(steps),
        control_period_s=scenario.mpc.control_period_s,
        fallbacks=sum(s.status == "fallback" for s in steps),
        solver_fallback_solves=(ctrl.fallback_solves - fl.fallback_solves0
                                if fl is not None and ctrl is not None else 0),
        steps=len(steps), wall_time_s=time.perf_counter() - wall0,
        max_body_thrust_N=fl.max_body if fl is not None else 0.0,
        max_torque_Nm=fl.max_torque if fl is not None else 0.0,
        capture=criteria, roll_error_deg=roll,
        events=list(fl.events) if fl is not None else [
            {"t_s": 0.0, "kind": "fault", "detail": reason}],
        faults=fl.faults if fl is not None else 1,
        infeasible_steps=sum(s.status == "infeasible" for s in steps),
        t_end_s=float(end.t), t_final_s=float(plant.truth.t),
        safe_hold=dict(fl.safe_hold) if fl is not None else {},
        dockability=dict(fl.dockability) if fl is not None else {},
        plant=str(getattr(plant, "kind", type(plant).__name__)),
        initial_plan=dict(fl.initial_plan) if fl is not None else {},
        navigation=(fl.nav.summary(fl.observation_s, params, fl.navigation_figures)
                    if fl is not None else {}),
    )
    cset: dict[str, object] = {}
    sset: dict[str, object] = {}
    if ctrl is not None:
        sset = finite_settings(asdict(ctrl.solver))
        cset = finite_settings(asdict(ctrl.settings) | (
            {"corridor": asdict(ctrl.corridor)} if ctrl.corridor is not None else {}))
    log = fl.log.arrays() if fl is not None else {}
    return RunResult(summary=summary, log=log, steps=steps, solver_settings=sset,
                     controller_settings=cset,
                     subproblems=flatten_records(records, record_step, ctrl)
                     if record_subproblems and ctrl is not None else None)
