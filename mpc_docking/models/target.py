"""Tumbling-target predictor: the target's attitude and docking port over a time grid."""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import ode

from mpc_docking.errors import MpcDockingError
from mpc_docking.models.attitude import (
    normalize_quaternion,
    propagate_attitude,
    rotation_entries_compiled,
    scalar_attitude_rhs,
)
from mpc_docking.models.frames import AttitudeFrame
from mpc_docking.models.layout import as_kernel_array
from mpc_docking.models.torque_free import torque_free_motion

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TargetPrediction:
    """Predicted torque-free motion of the target on a time grid.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Absolute time since the scenario epoch (LVLH = inertial frame at t = 0), s.
    rate_body : ndarray, shape (K, 3)
        Body rates, rad/s.
    quaternion : ndarray, shape (K, 4)
        Body -> attitude-reference quaternion, scalar last.
    R_body_to_lvlh : ndarray, shape (K, 3, 3)
        Body -> target-LVLH rotation.
    port_lvlh : ndarray, shape (K, 3)
        Docking point ``C R d_T`` relative to the target's CoM, in LVLH, m.
    port_velocity_lvlh : ndarray, shape (K, 3)
        Its velocity seen in LVLH, m/s.
    """

    t: FloatArray
    rate_body: FloatArray
    quaternion: FloatArray
    R_body_to_lvlh: FloatArray
    port_lvlh: FloatArray
    port_velocity_lvlh: FloatArray


def predict_target(
    quaternion: ArrayLike,
    rate_body: ArrayLike,
    inertia: ArrayLike,
    docking_point_body: ArrayLike,
    t: ArrayLike,
    *,
    mean_motion: float,
    attitude_frame: AttitudeFrame,
    rtol: float = 1e-12,
    atol: float = 1e-14,
) -> TargetPrediction:
    """Predict the target's attitude and docking port from an estimate at ``t[0]``.

    Propagates the torque-free Euler equations and quaternion kinematics (Eqs. 2-3 of
    Michael et al. 2013) with :func:`~mpc_docking.models.attitude.propagate_attitude`, then
    maps the docking point into the target's LVLH frame (see :mod:`mpc_docking.models.frames`).

    Parameters
    ----------
    quaternion : array_like, shape (4,)
        Estimated body -> reference quaternion at ``t[0]`` (scalar last).
    rate_body : array_like, shape (3,)
        Estimated body rates at ``t[0]``, rad/s.
    inertia : array_like, shape (3,)
        Principal moments of inertia, kg m^2.
    docking_point_body : array_like, shape (3,)
        Docking point in target body axes, m.
    t : array_like, shape (K,)
        Increasing absolute times, s.
    mean_motion : float
        Orbit mean motion n, rad/s.
    attitude_frame : {"inertial", "lvlh"}
        Attitude reference model, see :mod:`mpc_docking.models.frames`.
    """
    t = np.asarray(t, dtype=float)
    x0 = np.concatenate([np.asarray(rate_body, dtype=float), np.asarray(quaternion, dtype=float)])
    x = propagate_attitude(x0, inertia, t, rtol=rtol, atol=atol)
    return _prediction(t, x[:, :3], x[:, 3:], docking_point_body, mean_motion, attitude_frame)


def _prediction(t: FloatArray, w: FloatArray, q: FloatArray, docking_point_body: ArrayLike,
                mean_motion: float, attitude_frame: AttitudeFrame) -> TargetPrediction:
    """The prediction of the rates ``w`` and quaternions ``q`` at ``t``: the docking point
    mapped into the target's LVLH frame (:func:`_port_lvlh_py`, compiled)."""
    K = t.size
    R, port, velocity = np.empty((K, 3, 3)), np.empty((K, 3)), np.empty((K, 3))
    _port_lvlh(as_kernel_array(t, (-1,)), as_kernel_array(w, (-1, 3)),
               as_kernel_array(q, (-1, 4)), as_kernel_array(docking_point_body, (3,)),
               float(mean_motion), attitude_frame == "inertial", R, port, velocity)
    return TargetPrediction(t=t, rate_body=w, quaternion=q, R_body_to_lvlh=R, port_lvlh=port,
                            port_velocity_lvlh=velocity)


def _port_lvlh_py(t: FloatArray, w: FloatArray, q: FloatArray, d: FloatArray, n: float,
                  inertial: bool, R: FloatArray, port: FloatArray, velocity: FloatArray) -> None:
    """Per time: ``R = C(t) R(q)`` (:func:`~mpc_docking.models.frames.body_to_lvlh`), the
    docking point ``R d`` (:func:`~mpc_docking.models.frames.point_lvlh`) and its velocity
    ``R (w x d) - omega_lvlh x R d`` (:func:`~mpc_docking.models.frames.point_velocity_lvlh`),
    written out to be compiled (the controller predicts every control period)."""
    om = n if inertial else 0.0
    for k in range(t.size):
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_entries_compiled(
            q[k, 0], q[k, 1], q[k, 2], q[k, 3])
        c, s = (np.cos(n * t[k]), np.sin(n * t[k])) if inertial else (1.0, 0.0)
        # C = [[c, s, 0], [-s, c, 0], [0, 0, 1]]
        R[k, 0, 0], R[k, 0, 1], R[k, 0, 2] = c * r00 + s * r10, c * r01 + s * r11, c * r02 + s * r12
        R[k, 1, 0], R[k, 1, 1], R[k, 1, 2] = c * r10 - s * r00, c * r11 - s * r01, c * r12 - s * r02
        R[k, 2, 0], R[k, 2, 1], R[k, 2, 2] = r20, r21, r22
        wd0 = w[k, 1] * d[2] - w[k, 2] * d[1]
        wd1 = w[k, 2] * d[0] - w[k, 0] * d[2]
        wd2 = w[k, 0] * d[1] - w[k, 1] * d[0]
        for i in range(3):
            port[k, i] = R[k, i, 0] * d[0] + R[k, i, 1] * d[1] + R[k, i, 2] * d[2]
            velocity[k, i] = R[k, i, 0] * wd0 + R[k, i, 1] * wd1 + R[k, i, 2] * wd2
        # - omega x p, omega = [0, 0, om]
        velocity[k, 0] += om * port[k, 1]
        velocity[k, 1] -= om * port[k, 0]


_port_lvlh = numba.njit(cache=True, nogil=True)(_port_lvlh_py)


def predict_target_fast(
    quaternion: FloatArray, rate_body: FloatArray, inertia: FloatArray,
    docking_point_body: FloatArray, t: FloatArray, *, mean_motion: float,
    attitude_frame: AttitudeFrame, rtol: float, atol: float,
) -> TargetPrediction:
    """:func:`~mpc_docking.models.target.predict_target` with the same equations, evaluated
    in closed form (:func:`~mpc_docking.models.torque_free.torque_free_motion`: Jacobi's
    elliptic functions and one quadrature, compiled, exact to ~1e-12; about 0.1 ms for a
    control step's two times, measured in the closed loop), else -- near the separatrix or with
    the momentum near a body axis, where the closed form is ill-conditioned -- integrated by
    the compiled DOP853 of ``scipy.integrate.ode`` at ``rtol`` / ``atol`` (the same method
    as ``solve_ivp``'s, without its Python stepper).  The controller calls it every control
    period, the planner for every final time it tries.  ``t``: increasing times from the
    estimate's, s.
    """
    t = np.asarray(t, dtype=float)
    closed = torque_free_motion(inertia, rate_body, quaternion, t)
    if closed is not None:
        w, q = closed
    else:
        w, q = integrate_target_motion(quaternion, rate_body, inertia, t, rtol=rtol, atol=atol)
    return _prediction(t, w, q, docking_point_body, mean_motion, attitude_frame)


def integrate_target_motion(
    quaternion: FloatArray, rate_body: FloatArray, inertia: FloatArray, t: FloatArray, *,
    rtol: float, atol: float,
) -> tuple[FloatArray, FloatArray]:
    """Body rates and unit quaternions at ``t`` of the torque-free motion, integrated by the
    compiled DOP853 of ``scipy.integrate.ode`` at ``rtol`` / ``atol`` (the method of
    ``solve_ivp``'s, without its Python stepper: the fallback of :func:`predict_target_fast`)."""
    f = scalar_attitude_rhs(inertia)
    x0 = np.concatenate([np.asarray(rate_body, dtype=float), normalize_quaternion(quaternion)])
    out = np.empty((t.size, 7))
    out[0] = x0
    if t.size > 1:
        solver = ode(lambda _t, x: f(x.tolist(), 0.0, 0.0, 0.0)).set_integrator(
            "dop853", rtol=rtol, atol=atol, nsteps=1_000_000)
        solver.set_initial_value(x0, float(t[0]))
        for k in range(1, t.size):
            out[k] = out[k - 1] if t[k] == t[k - 1] else solver.integrate(float(t[k]))
            if not solver.successful():
                raise MpcDockingError(f"target prediction failed at t = {t[k]:.3f} s")
    return out[:, :3], normalize_quaternion(out[:, 3:])
