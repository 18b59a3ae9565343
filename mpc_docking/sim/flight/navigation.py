"""The flight's navigation: one interface over the three ``[navigation]`` modes, and what the
controller takes from it (the estimate, the target's inertia, the uncertainty margins).

:class:`FlightNavigation` is what the mode manager flies with:

* ``truth`` and ``noise``: :class:`~mpc_docking.sim.navigation.Navigator` (the truth, or the
  truth plus the scenario's white errors); the controller's target inertia is the
  scenario's (the truth) and its keep-out margin fixed (:func:`~mpc_docking.sim.flight.
  options.keepout_margin`);
* ``filter``: :class:`~mpc_docking.sim.filter_navigation.FilterNavigator` (seeded sensors,
  the HCW Kalman filter, the target MEKF); the controller starts from the prior inertia
  ``[navigation] target_inertia_prior_kgm2`` and takes, every step, the estimated ratios
  times the prior's ``J1`` (:attr:`~mpc_docking.nav.estimate.NavigationEstimate.
  target_inertia_kgm2`), and its margins follow the filter's covariance
  (:meth:`FlightNavigation.uncertainty`).

The uncertainty the controller uses (``k`` = ``FlightOptions.uncertainty_k_sigma``)::

    keep-out margin   = MODEL_KEEPOUT_MARGIN_M + k sigma_rho(t + Ts)
    capture position  = k sqrt(sigma_rho(t + Ts)^2 + sigma_port(t + T_f)^2)
    capture attitude  = k sigma_theta(t + T_f),    capture rate = k sigma_w(t + T_f)

``sigma_rho``: the largest 1-sigma of the relative position predicted one control period
ahead (:func:`~mpc_docking.nav.prediction.predict_relative`); ``sigma_port``, ``sigma_theta``
and ``sigma_w``: of the port position, attitude and rates predicted over the final approach
``T_f = min_horizon_intervals Ts`` (:func:`~mpc_docking.nav.prediction.predict_port`), the
time the controller flies on what it has.  Not the whole horizon: the loop re-estimates and
re-plans every period, so the error the plan flies into is the one of the next period, and
the one it captures with is the one of the last re-plans; the open-loop uncertainty over a
400 s horizon (tens of cm) says nothing about the closed loop and exceeds the 2 cm between
the keep-out and the docking state.

NEES.  At every estimate, against the truth plant: the translation's ``e^T P^-1 e`` (6
degrees of freedom) and the target's error state ``[dtheta, dw, dp]`` (8); the fraction of
estimates inside the two-sided chi-square 95 % bounds is reported, the fraction below
the upper bound (an optimistic filter is the unsafe one: its margins are too small), and the
run's time-average test with its verdict (:func:`~mpc_docking.nav.consistency.
nees_consistency`: consistent, optimistic or conservative) (:meth:`FlightNavigation.summary`).
Measured: on the default run with the prior 20 % off, the translation consistent (run
average 4.25 for 6 dof), the attitude conservative (2.55 for 8); over the filter campaign's
1000 runs (``reports/campaign_tumbling_target_filter/README.md``) the translation consistent
in 70 %, the attitude in 43 % and optimistic in 44 % (its ratios learned from rates that are
still poor).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mpc_docking.models.frames import model_attitude
from mpc_docking.nav.attitude import attitude_error
from mpc_docking.nav.consistency import nees_consistency
from mpc_docking.nav.estimate import Estimate, NavigationEstimate, largest_sigma
from mpc_docking.nav.prediction import predict_port, predict_relative
from mpc_docking.scenario import NavigationMode, Scenario
from mpc_docking.sim.filter_navigation import FilterNavigator, NavigatorSettings
from mpc_docking.sim.interface import PlantParameters, PlantTruth
from mpc_docking.sim.navigation import Navigator

FloatArray = NDArray[np.float64]

NEES_PROBABILITY = 0.95
"""Two-sided probability of the chi-square bounds the NEES fraction is counted in."""


@dataclass(frozen=True)
class Uncertainty:
    """The k-sigma figures of one estimate (module docstring), SI units."""

    k_sigma: float
    position_sigma_m: float
    """Largest 1-sigma of the relative position one control period ahead, m."""
    port_sigma_m: float
    """Largest 1-sigma of the target port's position at the end of the final approach, m."""
    attitude_sigma_rad: float
    """Largest 1-sigma of the target attitude at the end of the final approach, rad."""
    rate_sigma_radps: float
    """Largest 1-sigma of the target rates at the end of the final approach, rad/s."""

    @property
    def capture_position_m(self) -> float:
        return self.k_sigma * math.hypot(self.position_sigma_m, self.port_sigma_m)

    @property
    def capture_attitude_deg(self) -> float:
        return math.degrees(self.k_sigma * self.attitude_sigma_rad)

    @property
    def capture_rate_degps(self) -> float:
        return math.degrees(self.k_sigma * self.rate_sigma_radps)

    def ratios(self, position_tol_m: float, attitude_tol_deg: float,
               rate_tol_degps: float) -> dict[str, float]:
        """Each k-sigma capture figure over its capture tolerance."""
        return {"position": self.capture_position_m / position_tol_m,
                "attitude": self.capture_attitude_deg / attitude_tol_deg,
                "rate": self.capture_rate_degps / rate_tol_degps}


class FlightNavigation:
    """The navigator a flight flies with (module docstring)."""

    def __init__(self, scenario: Scenario, mode: NavigationMode, *, k_sigma: float = 3.0,
                 truth_navigator: Navigator | None = None) -> None:
        """``truth_navigator``: the navigator of modes ``truth`` and ``noise`` (default: built
        from the scenario)."""
        self.mode: NavigationMode = mode
        self.k_sigma = float(k_sigma)
        self.frame = scenario.attitude_frame
        self.scenario = scenario
        self.truth_navigator: Navigator | None = None
        self.filter: FilterNavigator | None = None
        if mode == "filter":
            self.settings = NavigatorSettings.from_scenario(scenario)
            self.filter = FilterNavigator(self.settings)
        else:
            self.truth_navigator = truth_navigator or Navigator(
                scenario.attitude_frame, scenario.navigation if mode == "noise" else None)
        self.last: NavigationEstimate | None = None
        """The filter's last estimate (mode ``filter``)."""
        self._hints: dict[str, FloatArray] = {}
        self.nees_translation: list[float] = []
        self.nees_attitude: list[float] = []
        self.errors: dict[str, FloatArray] = {}
        """Estimate minus truth at the last :meth:`compare` (mode ``filter``)."""

    @property
    def estimator(self) -> str:
        return ("hcw-kalman+target-mekf" if self.mode == "filter"
                else "truth+white-noise" if self.mode == "noise" else "truth")

    @property
    def prior_inertia_kgm2(self) -> FloatArray | None:
        """The controller's starting target inertia (mode ``filter``), kg m^2."""
        if self.filter is None:
            return None
        return np.array(self.settings.target_inertia_prior_kgm2, dtype=float)

    @property
    def target_inertia_kgm2(self) -> FloatArray | None:
        """The estimated target inertia (ratios times the prior's J1), kg m^2, or None."""
        return None if self.last is None else np.array(self.last.target_inertia_kgm2)

    def command(self, force_body_N: ArrayLike, torque_body_Nm: ArrayLike | None = None) -> None:
        """The force (N) and torque (N m) applied from now on, held in the servicer's body
        axes (the translation filter's known input, turning with the body)."""
        if self.filter is not None:
            self.filter.command(force_body_N, torque_body_Nm)

    def estimate(self, truth: PlantTruth) -> Estimate:
        """The controller's estimate at ``truth.t`` (the filter's means in the model frame)."""
        if self.truth_navigator is not None:
            return self.truth_navigator.estimate(truth)
        assert self.filter is not None
        ne = self.filter.estimate(truth)
        self.last = ne
        C, om = np.asarray(ne.lvlh_from_eci), np.asarray(ne.omega_lvlh)
        xa = {}
        for key, x in (("servicer", ne.servicer_x_att), ("target", ne.target_x_att)):
            xa[key] = model_attitude(np.asarray(x), C, om, self.frame, self._hints.get(key))
            self._hints[key] = xa[key][3:]
        return Estimate(t=ne.t, x=np.array(ne.relative_lvlh), xa_servicer=xa["servicer"],
                        xa_target=xa["target"])

    # ------------------------------------------------------------------------------
    def uncertainty(self, Ts: float, final_approach_s: float,
                    docking_point_target_body_m: ArrayLike) -> Uncertainty | None:
        """The k-sigma figures of the last filter estimate (module docstring); None in modes
        ``truth`` and ``noise``."""
        ne = self.last
        if ne is None or self.filter is None:
            return None
        s = self.settings
        _, P = predict_relative(ne, [ne.t + Ts], mean_motion_radps=s.mean_motion_radps,
                                mass_kg=s.servicer_mass_kg,
                                acceleration_psd_m2ps3=s.acceleration_psd_m2ps3)
        port = predict_port(ne, docking_point_target_body_m, [ne.t + final_approach_s],
                            rate_psd_rad2ps3=s.rate_psd_rad2ps3,
                            ratio_psd_1ps=s.ratio_psd_1ps, max_step_s=s.max_step_s,
                            gravity_gradient_mean_motion_radps=(
                                s.gravity_gradient_mean_motion_radps))
        Pa = port.target_error_cov[-1]
        return Uncertainty(
            k_sigma=self.k_sigma, position_sigma_m=largest_sigma(P[-1, :3, :3]),
            port_sigma_m=largest_sigma(port.port_cov_lvlh_m2[-1]),
            attitude_sigma_rad=largest_sigma(Pa[:3, :3]),
            rate_sigma_radps=largest_sigma(Pa[3:6, 3:6]))

    def compare(self, truth: PlantTruth, params: PlantParameters) -> dict[str, FloatArray]:
        """Estimate minus truth of the last filter estimate (taken at ``truth.t``) and its
        3-sigma, and the NEES of both filters (recorded for :meth:`summary`); the log
        columns (NaN in modes ``truth`` and ``noise``)."""
        ne = self.last
        if ne is None or abs(ne.t - truth.t) > 1e-9:
            return nan_columns()
        e_x = np.asarray(ne.relative_lvlh) - np.asarray(truth.relative)
        J = np.asarray(params.inertia_target_kgm2, dtype=float)
        p_true = np.log(J[1:] / J[0])
        # error state [dtheta, dw, dp] as the MEKF defines it (true = est (+) error)
        e_a = np.concatenate([attitude_error(ne.target_x_att, truth.x_att_target),
                              p_true - np.asarray(ne.target_log_inertia_ratios)])
        P_x, P_a = np.asarray(ne.relative_cov_lvlh), np.asarray(ne.target_error_cov)
        nees_x = float(e_x @ np.linalg.solve(P_x, e_x))
        nees_a = float(e_a @ np.linalg.solve(P_a, e_a))
        self.nees_translation.append(nees_x)
        self.nees_attitude.append(nees_a)
        sig = 3.0 * np.sqrt(np.clip(np.diag(P_a), 0.0, None))
        sig_x = 3.0 * np.sqrt(np.clip(np.diag(P_x), 0.0, None))
        # the logged errors are estimate minus truth (the error state's opposite sign)
        self.errors = {"target_attitude": -e_a[:3], "target_rate": -e_a[3:6],
                       "log_inertia_ratios": -e_a[6:]}
        return {
            "rho_err_est": e_x[:3], "rho_3sigma": sig_x[:3], "rho_dot_err_est": e_x[3:],
            "rho_dot_3sigma": sig_x[3:], "target_attitude_err_est": -e_a[:3],
            "target_attitude_3sigma": sig[:3], "target_rate_err_est": -e_a[3:6],
            "target_rate_3sigma": sig[3:6], "inertia_ratios_est": np.asarray(ne.inertia_ratios),
            "log_inertia_ratios_err_est": -e_a[6:], "log_inertia_ratios_3sigma": sig[6:],
            "nees_translation": np.array(nees_x), "nees_attitude": np.array(nees_a)}

    def summary(self, observation_s: float, params: PlantParameters,
                extra: dict[str, object] | None = None) -> dict[str, object]:
        """The summary.json ``navigation`` block (mode, estimator, observation time, the
        final errors against the truth, the NEES statistics)."""
        out: dict[str, object] = {"mode": self.mode, "estimator": self.estimator,
                                  "observation_s": float(observation_s),
                                  "k_sigma": self.k_sigma}
        if self.filter is None:
            return out | (extra or {})
        J = np.asarray(params.inertia_target_kgm2, dtype=float)
        out["target_inertia_prior_kgm2"] = [float(v) for v in self.settings.
                                            target_inertia_prior_kgm2]
        out["target_inertia_truth_kgm2"] = [float(v) for v in J]
        if self.last is not None:
            out["inertia_ratios_estimate"] = [float(v) for v in self.last.inertia_ratios]
            out["inertia_ratios_truth"] = [float(v) for v in J[1:] / J[0]]
            out["pose_updates"] = int(self.last.pose_updates)
            out["attitude_reacquisitions"] = int(self.filter.attitude.reacquisitions)
        if self.errors:
            out["final_errors"] = {
                "attitude_deg": math.degrees(float(np.linalg.norm(
                    self.errors["target_attitude"]))),
                "rate_degps": math.degrees(float(np.linalg.norm(self.errors["target_rate"]))),
                "log_inertia_ratios": [float(v) for v in self.errors["log_inertia_ratios"]],
            }
        for name, values, dof in (("translation", self.nees_translation, 6),
                                  ("attitude", self.nees_attitude, 8)):
            out[f"nees_{name}"] = nees_consistency(values, dof, NEES_PROBABILITY)
        return out | (extra or {})


NAV_LOG_KEYS: tuple[str, ...] = (
    "rho_err_est", "rho_3sigma", "rho_dot_err_est", "rho_dot_3sigma",
    "target_attitude_err_est", "target_attitude_3sigma", "target_rate_err_est",
    "target_rate_3sigma", "inertia_ratios_est", "log_inertia_ratios_err_est",
    "log_inertia_ratios_3sigma", "nees_translation", "nees_attitude")
"""The navigation log columns (mode ``filter``: estimate minus truth and its 3-sigma)."""


def nan_columns() -> dict[str, FloatArray]:
    """The navigation log columns of a row without a filter estimate (NaN)."""
    out: dict[str, FloatArray] = {}
    for key in NAV_LOG_KEYS:
        size = 2 if "inertia" in key else 1 if key.startswith("nees") else 3
        out[key] = np.array(np.nan) if size == 1 else np.full(size, np.nan)
    return out
