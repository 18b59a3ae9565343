"""What navigation tells the controller (:class:`Estimate`: the state of both bodies in
the controller's model frame, at one time) and what the filter-based navigator reports
(:class:`NavigationEstimate`: means and covariances).

Frames and units as at the plant seam (:mod:`mpc_docking.sim.interface`): the relative
state in the target's LVLH frame; attitudes ``[w, q]`` with ``q`` body -> ECI (scalar last)
and ``w`` the inertial body rate in body axes, rad/s.  The target's error state is
``[dtheta, dw, dp]`` (:mod:`mpc_docking.nav.attitude`): ``q_true = q (x) exp(dtheta)``
(target body axes, rad), ``w_true = w + dw`` (rad/s), ``p_true = p + dp`` with the log
inertia ratios ``p = [ln(J2/J1), ln(J3/J1)]``.

Inertia.  Torque-free motion reveals the ratios only: ``J`` and ``k J`` move alike for any
``k > 0``.  :attr:`NavigationEstimate.target_inertia_kgm2` is the ratios times the prior's
``J1`` (``inertia_scale_kgm2``), the full diagonal a controller's model needs; its scale
is the prior's, and it does not matter to the predicted torque-free motion (it would to a
controller that applies torques to the target, which this package's does not).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mpc_docking.models.frames import AttitudeFrame, model_attitude
from mpc_docking.util.arrays import frozen_array

FloatArray = NDArray[np.float64]


def largest_sigma(cov: NDArray[np.float64]) -> float:
    """The largest 1-sigma of a covariance (the square root of its largest eigenvalue, zero
    for round-off below zero)."""
    return math.sqrt(max(float(np.linalg.eigvalsh(cov)[-1]), 0.0))


@dataclass(frozen=True)
class Estimate:
    """What navigation tells the controller at time ``t`` (model frame, SI units)."""

    t: float
    """Time since the scenario epoch, s."""
    x: FloatArray
    """Relative position and velocity of the servicer in target LVLH (6,), m, m/s."""
    xa_servicer: FloatArray
    """Servicer ``[w, q]`` (7,) w.r.t. the model's attitude frame."""
    xa_target: FloatArray
    """Target ``[w, q]`` (7,) w.r.t. the model's attitude frame."""


@dataclass(frozen=True, eq=False)
class NavigationEstimate:
    """The navigator's estimate at time ``t`` (arrays copied and read-only)."""

    t: float
    """Time since the scenario epoch, s."""
    relative_lvlh: FloatArray
    """``[rho, rho_dot]`` (6,): servicer minus target CoM in LVLH, m and m/s."""
    relative_cov_lvlh: FloatArray
    """Its covariance (6x6), m^2, m^2/s, m^2/s^2."""
    target_x_att: FloatArray
    """Target ``[w, q]`` (7,): inertial body rate (rad/s, body axes), body -> ECI."""
    target_log_inertia_ratios: FloatArray
    """``p = [ln(J2/J1), ln(J3/J1)]`` (2,)."""
    target_error_cov: FloatArray
    """Covariance (8x8) of the target's error state ``[dtheta (rad), dw (rad/s), dp]``."""
    inertia_scale_kgm2: float
    """``J1`` of :attr:`target_inertia_kgm2` (the prior's; unobservable), kg m^2."""
    servicer_x_att: FloatArray
    """Servicer ``[w, q]`` (7,): the gyro's rate (bias not removed) and the star tracker's
    attitude (body -> ECI)."""
    lvlh_from_eci: FloatArray
    """``C`` at ``t`` (3x3), as reported by the plant (the target's ephemeris)."""
    omega_lvlh: FloatArray
    """Angular velocity of LVLH w.r.t. ECI in LVLH axes at ``t``, rad/s (3,)."""
    nis_translation: float | None = None
    """NIS of the relative-position update at ``t`` (3 degrees of freedom); None when no
    pose measurement was taken at ``t``."""
    nis_attitude: float | None = None
    """NIS of the target-attitude update at ``t`` (3 degrees of freedom), or None."""
    last_measurement_s: float = float("nan")
    """Time of the last pose measurement taken, s."""
    pose_updates: int = 0
    """Pose measurements taken so far."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "t", float(self.t))
        for name, shape in (("relative_lvlh", (6,)), ("relative_cov_lvlh", (6, 6)),
                            ("target_x_att", (7,)), ("target_log_inertia_ratios", (2,)),
                            ("target_error_cov", (8, 8)), ("servicer_x_att", (7,)),
                            ("lvlh_from_eci", (3, 3)), ("omega_lvlh", (3,))):
            value = frozen_array(getattr(self, name), shape, name, finite=False)
            object.__setattr__(self, name, value)

    @property
    def target_attitude_rate_cov(self) -> FloatArray:
        """Covariance (6x6) of ``[dtheta, dw]``, rad^2, rad^2/s, rad^2/s^2."""
        out: FloatArray = self.target_error_cov[:6, :6]
        return out

    @property
    def inertia_ratios(self) -> FloatArray:
        """``[J2/J1, J3/J1]`` (2,)."""
        out: FloatArray = np.exp(self.target_log_inertia_ratios)
        return out

    @property
    def inertia_ratios_cov(self) -> FloatArray:
        """Covariance (2x2) of the log ratios ``p`` (relative variances of the ratios, to
        first order)."""
        out: FloatArray = self.target_error_cov[6:, 6:]
        return out

    @property
    def target_inertia_kgm2(self) -> FloatArray:
        """``J1 [1, J2/J1, J3/J1]`` with the prior's ``J1`` (module docstring), kg m^2."""
        from mpc_docking.nav.attitude import inertia_from_log_ratios  # numba: on use

        return inertia_from_log_ratios(self.target_log_inertia_ratios,
                                       self.inertia_scale_kgm2)

    @property
    def target_inertia_cov_kgm2(self) -> FloatArray:
        """Covariance (3x3) of :attr:`target_inertia_kgm2` at the fixed scale ``J1`` (first
        order: ``dJ_i = J_i dp_i``; the first moment has none), kg^2 m^4."""
        J = self.target_inertia_kgm2
        D = np.zeros((3, 2))
        D[1, 0], D[2, 1] = J[1], J[2]
        out: FloatArray = D @ self.inertia_ratios_cov @ D.T
        return out

    def controller_estimate(self, attitude_frame: AttitudeFrame) -> Estimate:
        """The :class:`Estimate` of the means in the controller's
        attitude frame (:func:`mpc_docking.models.frames.model_attitude`)."""
        C, om = np.asarray(self.lvlh_from_eci), np.asarray(self.omega_lvlh)
        return Estimate(
            t=self.t, x=np.array(self.relative_lvlh),
            xa_servicer=model_attitude(np.asarray(self.servicer_x_att), C, om, attitude_frame),
            xa_target=model_attitude(np.asarray(self.target_x_att), C, om, attitude_frame))
