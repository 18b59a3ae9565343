"""The estimate and its uncertainty carried over a horizon: the target's docking port and the
relative state, each with its covariance, so that a controller can widen its keep-out and
capture margins by the propagated uncertainty.

Port.  The mean target motion is propagated torque-free with the estimated inertia ratios,
and the error covariance with it (the MEKF's linearized propagation,
:func:`~mpc_docking.nav.attitude.propagate_error_state`, process noise included).  The port
``d`` (target body, m) relative to the target's CoM in LVLH and its first-order error::

    p(t) = C(t) R(q(t)) d,        dp = -C R [d]x dtheta,        Sigma_p = M P_thth M^T,
    M = C R [d]x

with ``C(t) = exp(-[omega_lvlh]x (t - t0)) C(t0)``: the LVLH frame turning at the rate the
estimate reports (constant; exact for a circular orbit).  The linearization holds while the
uncertainty of the predicted motion stays small: tests/test_nav_prediction.py holds it
against Monte Carlo samples of the estimate's distribution propagated through the
closed-form torque-free motion, within sampling error over 30 s for a converged estimate
(2 mrad, 0.1 mrad/s, 1 % ratios); at 90-150 s the sampled variance was 1.0-5.4 times the
linearized one (the fast tumble worst): beyond a few tens of seconds, or for an estimate
still converging, sample the estimate's distribution instead.

Relative state.  :func:`predict_relative` propagates ``[rho, rho_dot]`` and its covariance
with the HCW model of the translation filter (a known force plan, the same process noise).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm

from mpc_docking.models.attitude import rotation_matrix, skew
from mpc_docking.nav.attitude import GravityGradient, propagate_error_state
from mpc_docking.nav.estimate import NavigationEstimate
from mpc_docking.nav.translation import RelativeTranslationFilter

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class PortPrediction:
    """The target's docking port predicted at times ``t`` (K,)."""

    t: FloatArray
    """Times, s (absolute, the estimate's clock)."""
    target_x_att: FloatArray
    """Mean target ``[w, q]`` (K, 7): body rate (rad/s), body -> ECI."""
    target_error_cov: FloatArray
    """Error-state covariance (K, 8, 8) of ``[dtheta, dw, dp]``."""
    lvlh_from_eci: FloatArray
    """``C(t)`` (K, 3, 3)."""
    port_lvlh_m: FloatArray
    """Port relative to the target's CoM in LVLH (K, 3), m."""
    port_cov_lvlh_m2: FloatArray
    """Its covariance (K, 3, 3), m^2."""

    def port_sigma_bound_m(self, k_sigma: float = 3.0) -> FloatArray:
        """``k_sigma`` times the largest 1-sigma of the port's position (the square root of
        its covariance's largest eigenvalue) per time (K,), m: a margin for a keep-out or
        capture tolerance."""
        out: FloatArray = k_sigma * np.sqrt(np.linalg.eigvalsh(self.port_cov_lvlh_m2)[:, -1])
        return out


def lvlh_from_eci_at(estimate: NavigationEstimate, t: ArrayLike) -> FloatArray:
    """``C(t) = exp(-[omega_lvlh]x (t - t0)) C(t0)`` (K, 3, 3): LVLH turning at the
    estimate's rate, constant (module docstring)."""
    times = np.atleast_1d(np.asarray(t, dtype=float))
    W = skew(np.asarray(estimate.omega_lvlh))
    C0 = np.asarray(estimate.lvlh_from_eci)
    return np.array([expm(-W * (tk - estimate.t)) @ C0 for tk in times])


def predict_port(
    estimate: NavigationEstimate, docking_point_body_m: ArrayLike, t: ArrayLike, *,
    rate_psd_rad2ps3: float = 0.0, ratio_psd_1ps: float = 0.0, max_step_s: float = 0.1,
    gravity_gradient_mean_motion_radps: float = 0.0,
) -> PortPrediction:
    """The port ``docking_point_body_m`` (target body, m) at the increasing times ``t``
    (K,), each ``>= estimate.t``, with its covariance (module docstring); the process
    noise PSDs and the gravity gradient's mean motion as the navigator's (zero: the
    estimate's uncertainty alone, torque-free)."""
    times = np.atleast_1d(np.asarray(t, dtype=float))
    if times.size and (times[0] < estimate.t or np.any(np.diff(times) < 0.0)):
        raise ValueError("prediction times must be increasing from the estimate's time")
    d = np.asarray(docking_point_body_m, dtype=float).reshape(3)
    K = times.size
    X, P_all = np.empty((K, 7)), np.empty((K, 8, 8))
    x, P, t_prev = np.array(estimate.target_x_att), np.array(estimate.target_error_cov), estimate.t
    p = np.asarray(estimate.target_log_inertia_ratios)
    gg0 = (GravityGradient.from_lvlh(gravity_gradient_mean_motion_radps,
                                     estimate.lvlh_from_eci)
           if gravity_gradient_mean_motion_radps > 0.0 else None)
    for k, tk in enumerate(times):
        x, P = propagate_error_state(
            x, p, P, float(tk - t_prev), rate_psd_rad2ps3=rate_psd_rad2ps3,
            ratio_psd_1ps=ratio_psd_1ps, max_step_s=max_step_s,
            gravity_gradient=None if gg0 is None else gg0.advanced(t_prev - estimate.t))
        X[k], P_all[k], t_prev = x, P, float(tk)
    C = lvlh_from_eci_at(estimate, times)
    R = C @ rotation_matrix(X[:, 3:])  # body -> LVLH
    port = R @ d
    M = R @ skew(d)
    cov = M @ P_all[:, :3, :3] @ np.swapaxes(M, -1, -2)
    return PortPrediction(t=times, target_x_att=X, target_error_cov=P_all, lvlh_from_eci=C,
                          port_lvlh_m=port, port_cov_lvlh_m2=0.5 * (cov + np.swapaxes(cov, -1, -2)))


def predict_relative(
    estimate: NavigationEstimate, t: ArrayLike, *, mean_motion_radps: float, mass_kg: float,
    force_lvlh_N: ArrayLike | None = None, acceleration_psd_m2ps3: float = 0.0,
) -> tuple[FloatArray, FloatArray]:
    """``[rho, rho_dot]`` (K, 6) and its covariance (K, 6, 6) at the increasing times ``t``
    (K,) from the estimate, with the LVLH force ``force_lvlh_N`` (K, 3; row ``k`` held from
    the previous time to ``t[k]``, N; None: coasting) and the translation filter's model."""
    times = np.atleast_1d(np.asarray(t, dtype=float))
    forces = (np.zeros((times.size, 3)) if force_lvlh_N is None
              else np.asarray(force_lvlh_N, dtype=float).reshape(times.size, 3))
    kf = RelativeTranslationFilter(mean_motion_radps, mass_kg, acceleration_psd_m2ps3)
    kf.initialize(estimate.t, estimate.relative_lvlh, estimate.relative_cov_lvlh)
    X, P = np.empty((times.size, 6)), np.empty((times.size, 6, 6))
    for k, tk in enumerate(times):
        kf.predict(float(tk), forces[k])
        X[k], P[k] = kf.x, kf.P
    return X, P
