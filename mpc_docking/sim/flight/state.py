"""The state of one closed-loop docking while it flies (:class:`FlightState`): what the phases
of the mode manager (:mod:`mpc_docking.sim.flight.phases`) share."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from mpc_docking.control.base import ControlStep
from mpc_docking.control.docking import MpcController
from mpc_docking.models.attitude import rotation_matrix
from mpc_docking.models.hcw import hcw_discrete
from mpc_docking.nav.estimate import Estimate
from mpc_docking.scenario import Scenario
from mpc_docking.sim.capture import port_alignment
from mpc_docking.sim.flight.navigation import FlightNavigation, Uncertainty
from mpc_docking.sim.flight.options import (
    EXCITED_FRACTION,
    MIN_AXIS_GAIN,
    THRUST_FAULT_FRACTION,
)
from mpc_docking.sim.flight.records import RunLog, RunStatus
from mpc_docking.sim.interface import Plant, PlantStep, PlantTruth, docking_errors_lvlh

FloatArray = NDArray[np.float64]


def finite_estimate(est: Estimate) -> bool:
    """Whether every number of ``est`` is finite (navigation's estimates are checked)."""
    return bool(np.all(np.isfinite(est.x)) and np.all(np.isfinite(est.xa_servicer))
                and np.all(np.isfinite(est.xa_target)) and math.isfinite(est.t))


class FlightAbort(Exception):
    """Leave the control loop for the safe hold, with the run's status and reason (a phase
    that finds the docking cannot go on raises it; the flight's mode manager catches it)."""

    def __init__(self, status: RunStatus, reason: str) -> None:
        super().__init__(reason)
        self.status, self.reason = status, reason


class FlightState:
    """The bookkeeping of one closed-loop run (:func:`~mpc_docking.sim.flight.fly`): the
    plant, the navigator and the controller it flies; its log, events, faults and
    accounting (delta-v, cost, bounds used, minimum separation); the last good estimate and
    its propagation through an outage (:meth:`estimate`); the actuation of a command with
    the thruster-shortfall check (:meth:`apply`)."""

    def __init__(self, scenario: Scenario, plant: Plant, nav: FlightNavigation,
                 ctrl: MpcController, mode: str, navigation_noise: bool,
                 thrust_fault_fraction: float = THRUST_FAULT_FRACTION) -> None:
        self.scenario, self.plant, self.nav, self.ctrl = scenario, plant, nav, ctrl
        self.params = plant.params
        self.mode = mode
        self.noise = navigation_noise
        self.Ts = ctrl.settings.control_period_s
        self.log = RunLog()
        self.steps: list[ControlStep] = []
        self.events: list[dict[str, object]] = []
        self.faults = 0
        self.min_sep = float(np.linalg.norm(plant.truth.rho_lvlh))
        self.dv = self.cost_v = self.cost_m = 0.0
        self.max_body = self.max_torque = 0.0
        self.last_est: Estimate | None = None
        self.last_step: ControlStep | None = None
        self.outage_s = 0.0
        self.thrust_axes = np.full(3, self.params.max_thrust_N)
        """Per body axis, the force the thrusters are known to deliver at most, N."""
        self.axis_gain = np.ones(3)
        """Per body axis, the estimated effectiveness (delivered / commanded) the commands
        are allocated with: an ask ``f`` is commanded as ``f / gain`` (within the hardware's
        ``max_thrust_N``), so a detected degradation is compensated, not just bounded."""
        self.fault_fraction = float(thrust_fault_fraction)
        self.safe_hold: dict[str, object] = {}
        self.initial_plan: dict[str, object] = {}
        self.dockability: dict[str, float] = {}
        self.fallback_solves0 = ctrl.fallback_solves
        """The controller's fallback solves before this run (a reused controller counts on)."""
        self.actuators_changed = False
        self.end_state: PlantTruth | None = None
        """Truth state the capture criteria are evaluated at (contact or abort)."""
        self.Ad, self.Bd = hcw_discrete(ctrl.model.mean_motion, ctrl.model.mass_kg, self.Ts)
        self.base_keepout_margin_m = float(ctrl.settings.keepout_margin_m)
        """The controller's keep-out margin without the navigation uncertainty, m."""
        self.uncertainty: Uncertainty | None = None
        """The k-sigma figures of the last filter estimate (mode ``filter``)."""
        self.observation_s = 0.0
        self.navigation_figures: dict[str, object] = {}
        """Extra figures of the summary's ``navigation`` block (the approach start's)."""
        """How long the servicer observed before the approach, s."""
        final_s = ctrl.settings.min_horizon_intervals * self.Ts
        self._final_approach_s = final_s
        prior = nav.prior_inertia_kgm2
        if prior is not None:  # mode filter: the controller starts from the prior
            ctrl.set_target_inertia(prior)

    # ------------------------------------------------------------------------------
    def event(self, t: float, kind: str, detail: str) -> None:
        self.events.append({"t_s": float(t), "kind": kind, "detail": detail})

    def fault(self, t: float, detail: str) -> None:
        self.faults += 1
        self.event(t, "fault", detail)

    def drain_controller_events(self) -> None:
        for t, kind, detail in self.ctrl.drain_events():
            self.event(t, kind, detail)

    # ------------------------------------------------------------------------------
    def _propagated(self, t: float) -> Estimate:
        """The last good estimate carried to ``t``: HCW with the applied command, the
        servicer attitude from the plan, the target torque-free."""
        last, step = self.last_est, self.last_step
        assert last is not None
        dt = t - last.t
        x = last.x
        xs = last.xa_servicer
        if step is not None and abs(dt - self.Ts) < 1e-9 * self.Ts:
            x = self.Ad @ x + self.Bd @ step.force_lvlh
            if step.plan.xa is not None:
                xs = np.asarray(step.plan.xa[1], dtype=float)
        pred = self.ctrl.predict_target(last, np.array([last.t, t]))
        xt = np.concatenate([pred.rate_body[-1], pred.quaternion[-1]])
        return Estimate(t=t, x=np.asarray(x, dtype=float), xa_servicer=xs, xa_target=xt)

    def estimate(self, max_outage_s: float) -> Estimate:
        """Navigation's estimate, or (dropout, non-finite values) the last good one
        propagated, counted as a fault; an outage longer than ``max_outage_s`` aborts."""
        t = float(self.plant.truth.t)
        try:
            est: Estimate | None = self.nav.estimate(self.plant.truth)
            problem = ("" if est is not None and finite_estimate(est)
                       else "navigation: non-finite estimate rejected")
        except Exception as exc:  # a dropout: whatever the navigator raised
            est, problem = None, f"navigation: {type(exc).__name__}: {exc}"
        if not problem and est is not None:
            self.outage_s = 0.0
            self.last_est = est
            self._follow_navigation()
            return est
        if self.last_est is None:
            self.fault(t, problem + "; no earlier estimate")
            raise FlightAbort("safe_hold", f"{problem} at t = {t:g} s and no earlier estimate")
        self.outage_s += t - self.last_est.t
        self.fault(t, f"{problem}; the estimate of t = {self.last_est.t:g} s propagated "
                      f"(outage {self.outage_s:g} s)")
        if self.outage_s > max_outage_s:
            raise FlightAbort("safe_hold", f"navigation outage of {self.outage_s:g} s > "
                                      f"{max_outage_s:g} s")
        est = self._propagated(t)
        self.last_est = est
        return est

    def _follow_navigation(self) -> None:
        """Mode ``filter``: the controller's target inertia becomes the estimate's, its
        keep-out margin the base one plus k sigma of the relative position one period ahead
        (:mod:`~mpc_docking.sim.flight.navigation`)."""
        J = self.nav.target_inertia_kgm2
        if J is None:
            return
        self.ctrl.set_target_inertia(J)
        u = self.nav.uncertainty(self.Ts, self._final_approach_s,
                                 self.params.docking_point_target_body_m)
        self.uncertainty = u
        if u is not None:
            self.ctrl.set_keepout_margin(self.keepout_margin_m(u))

    def keepout_margin_m(self, u: Uncertainty) -> float:
        """The keep-out margin with the uncertainty ``u``: base + k sigma_rho, m."""
        return self.base_keepout_margin_m + u.k_sigma * u.position_sigma_m

    def docking_clearance_m(self) -> float:
        """CoM separation of the docked state minus the keep-out radius, m: the most the
        keep-out margin may grow before the docking state itself is inside it."""
        p = self.params
        return (float(np.linalg.norm(p.docking_point_servicer_body_m))
                + float(np.linalg.norm(p.docking_point_target_body_m)) - p.keepout_radius_m)

    # ------------------------------------------------------------------------------
    def apply(self, force_lvlh: FloatArray, torque_body: FloatArray, est: Estimate | None,
              *, row: dict[str, object]) -> PlantStep:
        """One plant step with the command held over Ts; the log row, the accounting and
        the actuator-shortfall check (a thruster axis that delivers less than commanded)."""
        p, state0 = self.params, self.plant.truth
        C0 = np.asarray(state0.lvlh_from_eci)
        R0 = C0 @ rotation_matrix(np.asarray(state0.x_att_servicer)[3:])
        # the ask in body axes, within the known bounds, allocated with the axis gains
        ask = np.clip(R0.T @ np.asarray(force_lvlh, dtype=float), -self.thrust_axes,
                      self.thrust_axes)
        command = force_lvlh
        if np.any(self.axis_gain != 1.0):
            gain = np.where(self.axis_gain > 0.0, self.axis_gain, 1.0)
            command = R0 @ np.where(self.axis_gain > 0.0, ask / gain, 0.0)
        nav_row: dict[str, object] = {}
        if self.nav.mode == "filter":
            nav_row = {**self.nav.compare(state0, p),
                       "keepout_margin_m": self.ctrl.keepout_margin_now_m}
        res = self.plant.step(command, torque_body, self.Ts)
        Ts = self.Ts
        f, m = res.force_body_applied, res.torque_body_applied
        # the translation filter's known input: the body force held over the step (the
        # navigator turns it with its own servicer attitude and rate)
        self.nav.command(f, m)
        self.dv += float(np.linalg.norm(f)) / p.mass_kg * Ts
        self.cost_v += float(f @ f) * Ts
        self.cost_m += float(m @ m) * Ts
        self.max_body = max(self.max_body, float(np.max(np.abs(f))))
        self.max_torque = max(self.max_torque, float(np.max(np.abs(m))))
        self.min_sep = min(self.min_sep, res.min_separation_m)
        ep, ev = docking_errors_lvlh(res.truth, p)
        att, rate, roll = port_alignment(res.truth, p, self.scenario.capture.roll_offset_deg)
        nan3 = np.full(3, np.nan)
        self.log.append(
            t=float(state0.t), rho=res.relative[:3], rho_dot=res.relative[3:],
            rho_est=est.x[:3] if est is not None else nan3,
            rho_dot_est=est.x[3:] if est is not None else nan3,
            force_lvlh_cmd=np.asarray(force_lvlh, dtype=float), force_body=f,
            torque_body_cmd=np.asarray(torque_body, dtype=float), torque_body=m,
            clipped=res.clipped, **row,
            separation_margin_m=res.min_separation_m - p.keepout_radius_m,
            thrust_utilisation=np.abs(f) / p.max_thrust_N if p.max_thrust_N > 0 else nan3,
            docking_position_error=ep, docking_velocity_error=ev,
            attitude_error_deg=att, rate_error_degps=rate, roll_error_deg=roll,
            xa_servicer=np.asarray(res.truth.x_att_servicer),
            xa_target=np.asarray(res.truth.x_att_target),
            **nav_row,
        )
        # actuator shortfall: an axis asked for a good part of its bound delivers much less
        excited = (np.abs(ask) >= EXCITED_FRACTION * self.thrust_axes) & (self.thrust_axes > 0)
        ratio = np.divide(f * np.sign(ask), np.abs(ask), out=np.ones(3), where=excited)
        short = excited & (ratio < 1.0 - self.fault_fraction)
        if np.any(short):
            for i in np.flatnonzero(short):
                r = max(float(ratio[i]), 0.0)
                self.axis_gain[i] *= r if r >= MIN_AXIS_GAIN else 0.0
                self.thrust_axes[i] = float(self.axis_gain[i] * p.max_thrust_N)
                self.fault(float(res.truth.t), (
                    f"thruster axis {i + 1} delivered {abs(f[i]):.4g} N of {abs(ask[i]):.4g} N "
                    f"asked ({100 * r:.3g} %): its gain is now {self.axis_gain[i]:.4g}, its "
                    f"bound {self.thrust_axes[i]:.4g} N"))
            # per axis: a degraded or lost axis does not derate the healthy ones
            bounds = self.thrust_axes.copy()
            self.actuators_changed = True
            self.ctrl.set_actuator_limits(bounds, self.ctrl.model.max_torque_Nm)
            self.event(float(res.truth.t), "replan",
                       "controller thrust bounds set to "
                       + ", ".join(f"{b:.4g}" for b in bounds) + " N on body axes 1, 2, 3")
        return res
