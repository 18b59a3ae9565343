"""An independent target filter for the tests: filterpy's UnscentedKalmanFilter on the same
model as the MEKF, written from scratch with none of the MEKF's code.

State ``x = [theta, w, p]`` (8,) with ``q = q_ref (x) exp(theta)`` (USQUE-style: the attitude
as a rotation vector about a reference quaternion, re-centred after every update and carried
by the propagated mean in every prediction); each sigma point's ``[w, q]`` integrated by
scipy's ``solve_ivp`` (DOP853, tight tolerances) on Euler's torque-free equations with
``J = [1, e^p1, e^p2]``; quaternion algebra by scipy's ``Rotation``.  Measurement: ``z =
log(q_ref^-1 (x) q_meas) = theta + v``.  No process noise (compare with an MEKF without it).
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

FloatArray = NDArray[np.float64]


def _rhs(_t: float, y: FloatArray, J: FloatArray) -> FloatArray:
    w, q = y[:3], y[3:]
    w_dot = np.cross(J * w, w) / J  # J w' = (J w) x w
    # q' = 0.5 q (x) [w, 0] (body rates, scalar last)
    qv, qs = q[:3], q[3]
    q_dot = 0.5 * np.concatenate([qs * w + np.cross(qv, w), [-qv @ w]])
    return np.concatenate([w_dot, q_dot])


def _flow(w: FloatArray, q: FloatArray, p: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
    J = np.array([1.0, np.exp(p[0]), np.exp(p[1])])
    sol = solve_ivp(_rhs, (0.0, dt), np.concatenate([w, q]), method="DOP853", rtol=1e-11,
                    atol=1e-13, args=(J,))
    y = sol.y[:, -1]
    return y[:3], y[3:] / np.linalg.norm(y[3:])


class ReferenceUkf:
    """filterpy's UKF of the target (module docstring)."""

    def __init__(self, w0: FloatArray, q0: FloatArray, p0: FloatArray, P0: FloatArray,
                 sigma_rad: float) -> None:
        points = MerweScaledSigmaPoints(8, alpha=1.0, beta=2.0, kappa=0.0)
        self.q_ref = Rotation.from_quat(q0)
        self._q_next = self.q_ref
        self.ukf = UnscentedKalmanFilter(dim_x=8, dim_z=3, dt=1.0, hx=self._hx, fx=self._fx,
                                         points=points)
        self.ukf.x = np.concatenate([np.zeros(3), w0, p0])
        self.ukf.P = np.array(P0, dtype=float)
        self.ukf.Q = np.zeros((8, 8))
        self.ukf.R = sigma_rad**2 * np.eye(3)

    def _fx(self, x: FloatArray, dt: float) -> FloatArray:
        q = (self.q_ref * Rotation.from_rotvec(x[:3])).as_quat()
        w, q1 = _flow(x[3:6], q, x[6:], dt)
        theta = (self._q_next.inv() * Rotation.from_quat(q1)).as_rotvec()
        return np.concatenate([theta, w, x[6:]])

    @staticmethod
    def _hx(x: FloatArray) -> FloatArray:
        return np.asarray(x[:3], dtype=float)

    def predict(self, dt: float) -> None:
        x = self.ukf.x
        q = (self.q_ref * Rotation.from_rotvec(x[:3])).as_quat()
        _, q1 = _flow(x[3:6], q, x[6:], dt)
        self._q_next = Rotation.from_quat(q1)
        self.ukf.predict(dt=dt)
        self.q_ref = self._q_next

    def update(self, q_meas: FloatArray) -> None:
        z = (self.q_ref.inv() * Rotation.from_quat(q_meas)).as_rotvec()
        self.ukf.update(z)
        self.q_ref = self.q_ref * Rotation.from_rotvec(self.ukf.x[:3])
        self.ukf.x[:3] = 0.0

    @property
    def x_att(self) -> FloatArray:
        """``[w, q]`` of the current mean."""
        return np.concatenate([self.ukf.x[3:6], self.q_ref.as_quat()])
