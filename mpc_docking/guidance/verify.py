"""Independent verification of a docking plan by high-accuracy re-simulation.

The plan's zero-order-hold controls (the thrust held in the servicer's body axes from each
interval's start, as the thrusters hold it, unless the model holds it in LVLH) are applied to
the *continuous* nonlinear model -- HCW
translation, Euler's equations and quaternion kinematics for both spacecraft (20 states, as in
Michael et al. 2013) -- integrated by ``solve_ivp`` (DOP853, ``rtol`` 1e-11) interval by
interval, independently of the discretization the optimizer used.  Path quantities are
evaluated on the dense output, not only at the nodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from mpc_docking.guidance.docking import DockingModel, docking_point_errors
from mpc_docking.models.attitude import attitude_rhs, normalize_quaternion
from mpc_docking.models.frames import body_to_lvlh
from mpc_docking.models.hcw import continuous_matrices

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Resimulation:
    """Dense re-simulation of a plan and the figures checked against tolerances.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Dense sample times, s.
    x : ndarray, shape (K, 6)
        Relative position and velocity, LVLH, m and m/s.
    xa_servicer, xa_target : ndarray, shape (K, 7)
        Attitude states ``[w, q]``.
    docking_position_error_m : float
        ``|rho + C R_S d_S - C R_T d_T|`` at tf, m.
    docking_velocity_error_mps : float
        Norm of the docking-point relative velocity seen in LVLH at tf, m/s.
    min_separation_m : float
        Minimum of ``|rho(t)|`` over the whole continuous trajectory, m.
    max_body_thrust_N : float
        Maximum over t of ``||(C R_S)^T v||_inf``, N (the body force held from each
        interval's start when the model holds the thrust in body axes).
    max_torque_Nm : float
        Maximum ``|m|_inf``, N m.
    """

    t: FloatArray
    x: FloatArray
    xa_servicer: FloatArray
    xa_target: FloatArray
    docking_position_error_m: float
    docking_velocity_error_mps: float
    min_separation_m: float
    max_body_thrust_N: float
    max_torque_Nm: float


def _rhs(model: DockingModel, A: FloatArray, B: FloatArray, v: FloatArray, m: FloatArray,  # type: ignore[no-untyped-def]
         f_body: FloatArray | None):
    """The continuous model's right-hand side on one interval: the LVLH force ``v`` held in
    LVLH, or (``f_body`` given) the body force ``f_body`` held in the turning body axes."""
    def f(t: float, y: FloatArray) -> FloatArray:
        out = np.empty(20)
        if f_body is None:
            force = v
        else:
            q = y[9:13] / np.linalg.norm(y[9:13])
            force = body_to_lvlh(q, t, model.mean_motion, model.attitude_frame) @ f_body
        out[:6] = A @ y[:6] + B @ force
        out[6:13] = attitude_rhs(y[6:13], model.inertia_servicer, m)
        out[13:20] = attitude_rhs(y[13:20], model.inertia_target)
        return out

    return f


def resimulate(
    model: DockingModel,
    t_nodes: FloatArray,
    v: FloatArray,
    m: FloatArray,
    *,
    rtol: float = 1e-11,
    atol: float = 1e-13,
    samples_per_interval: int = 16,
) -> Resimulation:
    """Re-simulate ZOH controls on the continuous nonlinear model.

    Parameters
    ----------
    model : DockingModel
        Model and initial state.
    t_nodes : ndarray, shape (N+1,)
        Node times, s (``t_nodes[0] = 0``).
    v : ndarray, shape (N, 3)
        LVLH thrust force at each interval's start, N: held in the servicer's body axes over
        the interval when ``model.thrust_held_in_body`` (as the thrusters hold it), else in
        LVLH.
    m : ndarray, shape (N, 3)
        Body torque per interval, N m.
    """
    A, B = continuous_matrices(model.mean_motion, model.mass_kg)
    y = np.concatenate([model.x0, model.xa0_servicer, model.xa0_target])
    ts, ys = [np.array([t_nodes[0]])], [y[None, :]]
    best_sep = (float(np.linalg.norm(y[:3])), float(t_nodes[0]))
    held_body = np.empty((len(t_nodes) - 1, 3))
    for k in range(len(t_nodes) - 1):
        a, b = float(t_nodes[k]), float(t_nodes[k + 1])
        held_body[k] = body_to_lvlh(y[9:13], a, model.mean_motion, model.attitude_frame).T @ v[k]
        f_body = held_body[k] if model.thrust_held_in_body else None
        sol = solve_ivp(_rhs(model, A, B, v[k], m[k], f_body), (a, b), y, method="DOP853",
                        rtol=rtol, atol=atol, dense_output=True)
        if not sol.success:
            raise RuntimeError(f"re-simulation failed on interval {k}: {sol.message}")
        tk = np.linspace(a, b, samples_per_interval + 1)[1:]
        yk = sol.sol(tk).T
        sep = np.linalg.norm(yk[:, :3], axis=1)
        i = int(np.argmin(sep))
        if sep[i] < best_sep[0] + 1e-3:
            lo, hi = tk[max(i - 1, 0)] if i > 0 else a, tk[min(i + 1, tk.size - 1)]
            res = minimize_scalar(lambda s, sol=sol: float(np.linalg.norm(sol.sol(s)[:3])),
                                  bounds=(lo, hi), method="bounded", options={"xatol": 1e-6})
            if res.fun < best_sep[0]:
                best_sep = (float(res.fun), float(res.x))
        y = sol.y[:, -1].copy()
        y[9:13] = normalize_quaternion(y[9:13])
        y[16:20] = normalize_quaternion(y[16:20])
        ts.append(tk)
        ys.append(yk)
    t = np.concatenate(ts)
    Y = np.vstack(ys)
    pos, vel = docking_point_errors(model, float(t_nodes[-1]), y[:6], y[6:13], y[13:20])
    # body-frame thrust: held from each interval's start, or (held in LVLH) the interval's
    # v against the attitude sampled on the dense grid
    if model.thrust_held_in_body:
        body = held_body
    else:
        interval = np.clip(np.searchsorted(t_nodes, t, side="left") - 1, 0, len(v) - 1)
        R = body_to_lvlh(Y[:, 9:13], t, model.mean_motion, model.attitude_frame)
        body = np.einsum("kji,kj->ki", R, v[interval])
    return Resimulation(
        t=t, x=Y[:, :6], xa_servicer=Y[:, 6:13], xa_target=Y[:, 13:20],
        docking_position_error_m=float(np.linalg.norm(pos)),
        docking_velocity_error_mps=float(np.linalg.norm(vel)),
        min_separation_m=min(best_sep[0], float(np.min(np.linalg.norm(Y[:, :3], axis=1)))),
        max_body_thrust_N=float(np.max(np.abs(body))),
        max_torque_Nm=float(np.max(np.abs(m))),
    )
