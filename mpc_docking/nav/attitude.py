"""Multiplicative extended Kalman filter (MEKF) of the tumbling target: attitude, body rates
and inertia ratios.

Nominal state: ``q`` (target body -> ECI, scalar last), ``w`` (inertial body rate in target
body axes, rad/s) and the log inertia ratios ``p = [ln(J2/J1), ln(J3/J1)]``.  A torque-free
body's motion depends on its inertia only through ``J / J1 = [1, e^p1, e^p2]`` (Euler's
equations are homogeneous of degree 0 in ``J``), so the absolute scale is unobservable and
irrelevant; the logarithms keep the ratios positive, make the prior's relative sigma an
additive one, and are well conditioned for any body (:func:`log_ratio_prior`).

Error state (8,): ``dx = [dtheta, dw, dp]`` with ``q_true = q (x) exp(dtheta)`` (a small
rotation vector in target body axes), ``w_true = w + dw``, ``p_true = p + dp``.  With
``a = e^p1``, ``b = e^p2`` and Euler's torque-free equations
(:func:`mpc_docking.models.attitude.euler_derivative` for ``J = [1, a, b]``)::

    w1' = (a - b) w2 w3,     w2' = (b - 1)/a w3 w1,     w3' = (1 - a)/b w1 w2
    q'  = 0.5 Omega(w) q                                      (Eq. 2 of Michael et al.)

the error state obeys ``dx' = F dx + G n``, ``n`` white with PSDs ``q_w`` (rad^2/s^3, an
unmodelled torque per axis over the inertia) on ``dw`` and ``q_p`` (1/s) on ``dp``::

    F = [[-[w]x,  I_3,    0   ],
         [  0,   df/dw,  df/dp],
         [  0,     0,     0   ]]
    df/dw = [[0, c1 w3, c1 w2], [c2 w3, 0, c2 w1], [c3 w2, c3 w1, 0]],
            c = [a - b, (b - 1)/a, (1 - a)/b]
    df/dp = [[ a w2 w3,        -b w2 w3       ],
             [-(b - 1)/a w3 w1, b/a w3 w1     ],
             [-a/b w1 w2,      -(1 - a)/b w1 w2]]

Prediction integrates the nominal and ``P' = F P + P F^T + G Qc G^T`` together by
classical RK4 (steps of at most ``max_step_s``; the quaternion renormalized after each),
compiled with Numba (:func:`propagate_error_state`).

Measurement: the target's inertial attitude ``q_m = q_true (x) exp(v)``, ``v ~ N(0,
sigma^2 I_3)`` (target body axes; built by the navigator from the relative attitude and the
star tracker, :func:`target_attitude_measurement`).  Innovation ``nu = log(q^-1 (x) q_m)``
(a rotation vector, the exact log map of :mod:`~mpc_docking.nav.quaternions`),
``H = [I_3 0 0]``, Joseph-form update, then
the reset ``q <- q (x) exp(dtheta)``, ``dtheta <- 0`` with the covariance mapped by
``blockdiag(exp(-[dtheta/2]x) ~ I - [dtheta/2]x, I_5)`` (Markley & Crassidis 2014, Sec.
6.2).  NIS ``nu^T S^-1 nu`` is chi-square with 3 degrees of freedom when consistent.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import cast

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from mpc_docking.models.attitude import skew
from mpc_docking.nav.estimate import largest_sigma
from mpc_docking.nav.quaternions import qconj, qexp, qlog, qmul, same_hemisphere

FloatArray = NDArray[np.float64]

ERROR_STATE_SIZE = 8
"""``[dtheta (3), dw (3), dp (2)]``."""


def log_ratio_prior(inertia_kgm2: ArrayLike, relative_sigma: float,
                    ) -> tuple[FloatArray, FloatArray]:
    """Mean and covariance of ``p = [ln(J2/J1), ln(J3/J1)]`` for a prior inertia whose
    moments have independent relative errors ``relative_sigma`` (``ln J_i`` with sigma
    ``s``, to first order): ``P_p = s^2 [[2, 1], [1, 2]]`` (the shared ``ln J1``
    correlates the two ratios)."""
    J = np.asarray(inertia_kgm2, dtype=float)
    if J.shape != (3,) or not np.all(J > 0.0):
        raise ValueError(f"inertia must be 3 positive moments, got {inertia_kgm2!r}")
    p: FloatArray = np.log(J[1:] / J[0])
    return p, relative_sigma**2 * np.array([[2.0, 1.0], [1.0, 2.0]])


def inertia_from_log_ratios(p: ArrayLike, j1_kgm2: float) -> FloatArray:
    """``J = j1 [1, e^p1, e^p2]``, kg m^2 (the scale ``j1`` is unobservable)."""
    pp = np.asarray(p, dtype=float)
    out: FloatArray = np.array([1.0, math.exp(pp[0]), math.exp(pp[1])]) * float(j1_kgm2)
    return out


def target_attitude_measurement(
    quaternion_target_to_sensor: ArrayLike, servicer_quaternion: ArrayLike,
    mounting_quaternion: ArrayLike = (0.0, 0.0, 0.0, 1.0),
) -> FloatArray:
    """The target's inertial attitude ``q_S (x) q_PS (x) q_PT`` (target body -> ECI) from a
    relative attitude (target -> sensor), the servicer's attitude (body -> ECI) and the
    mounting (sensor -> servicer body).  Its error is ``R_X^T n_s + n_a`` in target axes
    (``X`` = target -> servicer body): isotropic, ``sigma^2 = sigma_a^2 + sigma_s^2``."""
    return qmul(qmul(servicer_quaternion, mounting_quaternion), quaternion_target_to_sensor)


# ---- the compiled propagation --------------------------------------------------------

def _derivative_py(y: FloatArray, a: float, b: float, qw: float, qp: float, k: float,
                   rx: float, ry: float, rz: float, out: FloatArray) -> None:
    """``out = dy/dt`` for ``y = [w (3), q (4), P (64, row-major)]`` (module docstring);
    with ``k = 3 n^2 > 0`` the gravity-gradient acceleration for the unit radial vector
    ``r = [rx, ry, rz]`` (ECI) and its Jacobians."""
    w1, w2, w3 = y[0], y[1], y[2]
    qi, qj, qk, ql = y[3], y[4], y[5], y[6]
    c1, c2, c3 = a - b, (b - 1.0) / a, (1.0 - a) / b
    out[0] = c1 * w2 * w3
    out[1] = c2 * w3 * w1
    out[2] = c3 * w1 * w2
    G = np.zeros((3, 8))  # the gravity gradient's rows of F (on dw')
    if k > 0.0:
        # r in body axes: R(q)^T r, R body -> ECI of q = [qi, qj, qk, ql]
        s1 = (1.0 - 2.0 * (qj * qj + qk * qk)) * rx + 2.0 * (qi * qj + qk * ql) * ry \
            + 2.0 * (qi * qk - qj * ql) * rz
        s2 = 2.0 * (qi * qj - qk * ql) * rx + (1.0 - 2.0 * (qi * qi + qk * qk)) * ry \
            + 2.0 * (qj * qk + qi * ql) * rz
        s3 = 2.0 * (qi * qk + qj * ql) * rx + 2.0 * (qj * qk - qi * ql) * ry \
            + (1.0 - 2.0 * (qi * qi + qj * qj)) * rz
        # alpha = 3 n^2 J^-1 (r x J r) = -k [c1 s2 s3, c2 s3 s1, c3 s1 s2]
        out[0] -= k * c1 * s2 * s3
        out[1] -= k * c2 * s3 * s1
        out[2] -= k * c3 * s1 * s2
        # d alpha / d r_b (as df/dw with w -> r), then d r_b / d dtheta = [r_b]x
        D = np.zeros((3, 3))
        D[0, 1], D[0, 2] = -k * c1 * s3, -k * c1 * s2
        D[1, 0], D[1, 2] = -k * c2 * s3, -k * c2 * s1
        D[2, 0], D[2, 1] = -k * c3 * s2, -k * c3 * s1
        X = np.zeros((3, 3))
        X[0, 1], X[0, 2], X[1, 0], X[1, 2], X[2, 0], X[2, 1] = -s3, s2, s3, -s1, -s2, s1
        for i in range(3):
            for j in range(3):
                G[i, j] = D[i, 0] * X[0, j] + D[i, 1] * X[1, j] + D[i, 2] * X[2, j]
        G[0, 6], G[0, 7] = -k * a * s2 * s3, k * b * s2 * s3
        G[1, 6], G[1, 7] = k * (b - 1.0) / a * s3 * s1, -k * b / a * s3 * s1
        G[2, 6], G[2, 7] = k * a / b * s1 * s2, k * (1.0 - a) / b * s1 * s2
    out[3] = 0.5 * (w3 * qj - w2 * qk + w1 * ql)
    out[4] = 0.5 * (-w3 * qi + w1 * qk + w2 * ql)
    out[5] = 0.5 * (w2 * qi - w1 * qj + w3 * ql)
    out[6] = 0.5 * (-w1 * qi - w2 * qj - w3 * qk)
    F = np.zeros((8, 8))
    F[0, 1], F[0, 2], F[1, 0], F[1, 2], F[2, 0], F[2, 1] = w3, -w2, -w3, w1, w2, -w1
    F[0, 3], F[1, 4], F[2, 5] = 1.0, 1.0, 1.0
    F[3, 4], F[3, 5] = c1 * w3, c1 * w2
    F[4, 3], F[4, 5] = c2 * w3, c2 * w1
    F[5, 3], F[5, 4] = c3 * w2, c3 * w1
    F[3, 6], F[3, 7] = a * w2 * w3, -b * w2 * w3
    F[4, 6], F[4, 7] = -(b - 1.0) / a * w3 * w1, b / a * w3 * w1
    F[5, 6], F[5, 7] = -a / b * w1 * w2, -(1.0 - a) / b * w1 * w2
    for i in range(3):
        for j in range(8):
            F[3 + i, j] += G[i, j]
    for i in range(8):
        for j in range(8):
            s = 0.0
            for k in range(8):
                s += F[i, k] * y[7 + 8 * k + j] + y[7 + 8 * i + k] * F[j, k]
            out[7 + 8 * i + j] = s
    for i in range(3, 6):
        out[7 + 9 * i] += qw
    for i in range(6, 8):
        out[7 + 9 * i] += qp


_derivative = numba.njit(cache=True, nogil=True)(_derivative_py)


def _propagate_py(y: FloatArray, a: float, b: float, qw: float, qp: float, dt: float,
                  max_step: float, n: float, r0: FloatArray, v0: FloatArray) -> None:
    """RK4 of :func:`_derivative_py` over ``dt`` in ``ceil(dt / max_step)`` equal steps,
    ``y`` in place; the quaternion renormalized and ``P`` symmetrized after each step.  With
    ``n > 0`` the gravity gradient of a circular orbit whose radial unit vector turns from
    ``r0`` towards ``v0`` (the along-track unit vector, ECI) at ``n`` rad/s."""
    m = max(1, int(np.ceil(dt / max_step)))
    h = dt / m
    k = 3.0 * n * n
    k1, k2, k3, k4 = np.empty(71), np.empty(71), np.empty(71), np.empty(71)
    tmp = np.empty(71)
    for step in range(m):
        t0 = step * h
        r = np.empty((3, 3))  # the radial vector at t0, t0 + h/2, t0 + h
        for j in range(3):
            c, s = np.cos(n * (t0 + 0.5 * j * h)), np.sin(n * (t0 + 0.5 * j * h))
            for i in range(3):
                r[j, i] = r0[i] * c + v0[i] * s
        _derivative(y, a, b, qw, qp, k, r[0, 0], r[0, 1], r[0, 2], k1)
        for i in range(71):
            tmp[i] = y[i] + 0.5 * h * k1[i]
        _derivative(tmp, a, b, qw, qp, k, r[1, 0], r[1, 1], r[1, 2], k2)
        for i in range(71):
            tmp[i] = y[i] + 0.5 * h * k2[i]
        _derivative(tmp, a, b, qw, qp, k, r[1, 0], r[1, 1], r[1, 2], k3)
        for i in range(71):
            tmp[i] = y[i] + h * k3[i]
        _derivative(tmp, a, b, qw, qp, k, r[2, 0], r[2, 1], r[2, 2], k4)
        for i in range(71):
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        norm = np.sqrt(y[3] ** 2 + y[4] ** 2 + y[5] ** 2 + y[6] ** 2)
        for i in range(3, 7):
            y[i] /= norm
        for i in range(8):
            for j in range(i + 1, 8):
                mm = 0.5 * (y[7 + 8 * i + j] + y[7 + 8 * j + i])
                y[7 + 8 * i + j] = mm
                y[7 + 8 * j + i] = mm


_propagate = cast(Callable[[FloatArray, float, float, float, float, float, float, float,
                            FloatArray, FloatArray], None],
                  numba.njit(cache=True, nogil=True)(_propagate_py))


@dataclass(frozen=True)
class GravityGradient:
    """The orbit the target's gravity-gradient torque comes from: a circular orbit of mean
    motion ``n`` whose radial unit vector (ECI) is ``radial`` at the propagation's start
    and turns towards ``along_track`` (the rows x and y of ``lvlh_from_eci``)."""

    mean_motion_radps: float
    radial: FloatArray
    along_track: FloatArray

    @classmethod
    def from_lvlh(cls, mean_motion_radps: float, lvlh_from_eci: ArrayLike) -> GravityGradient:
        C = np.asarray(lvlh_from_eci, dtype=float)
        return cls(float(mean_motion_radps), np.ascontiguousarray(C[0]),
                   np.ascontiguousarray(C[1]))

    def advanced(self, dt: float) -> GravityGradient:
        """The same orbit ``dt`` s later."""
        c, s = math.cos(self.mean_motion_radps * dt), math.sin(self.mean_motion_radps * dt)
        return GravityGradient(self.mean_motion_radps, c * self.radial + s * self.along_track,
                               c * self.along_track - s * self.radial)


_NO_ORBIT = np.zeros(3)


def propagate_error_state(
    x_att: ArrayLike, p: ArrayLike, P: ArrayLike, dt: float, *, rate_psd_rad2ps3: float = 0.0,
    ratio_psd_1ps: float = 0.0, max_step_s: float = 0.1,
    gravity_gradient: GravityGradient | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Propagate the nominal ``[w, q]`` (7,) and the error covariance ``P`` (8x8) over ``dt``
    s with log ratios ``p`` (module docstring): torque-free, or with the gravity-gradient
    acceleration ``3 n^2 J^-1 (r x J r)`` of ``gravity_gradient`` (``r`` the radial unit
    vector in body axes; it depends on the inertia through its ratios only) and its
    Jacobians in ``F``; returns ``(x_att, P)``."""
    pp = np.asarray(p, dtype=float)
    y = np.concatenate([np.asarray(x_att, dtype=float).reshape(7),
                        np.asarray(P, dtype=float).reshape(64)])
    g = gravity_gradient
    if dt > 0.0:
        _propagate(y, math.exp(pp[0]), math.exp(pp[1]), float(rate_psd_rad2ps3),
                   float(ratio_psd_1ps), float(dt), float(max_step_s),
                   0.0 if g is None else g.mean_motion_radps,
                   _NO_ORBIT if g is None else g.radial,
                   _NO_ORBIT if g is None else g.along_track)
    return y[:7].copy(), y[7:].reshape(8, 8).copy()


# ---- the filter ----------------------------------------------------------------------

@dataclass
class TargetAttitudeFilter:
    """MEKF of the target's ``q``, ``w`` and ``p`` (module docstring).

    Attributes after :meth:`initialize`: ``t`` (s), ``x_att`` ``[w, q]`` (7,), ``p`` (2,)
    and ``P`` (8x8, the error state's covariance).
    """

    rate_psd_rad2ps3: float = 1e-12
    """PSD ``q_w`` of the white angular acceleration on the rates, rad^2/s^3 (1e-12: a rate
    random walk of 1e-5 rad/s after 100 s)."""
    ratio_psd_1ps: float = 0.0
    """PSD ``q_p`` of a random walk of the log ratios, 1/s (0: constants)."""
    max_step_s: float = 0.1
    """Longest RK4 step of the prediction, s."""
    nutation_gate_sigma: float = 3.0
    """The ratios are updated only while the gyroscopic term ``w x (J w)`` of the estimate
    exceeds this many of its 1-sigma (:meth:`nutation_significance`); else they are
    considered parameters (Schmidt: their gain is zero, the Joseph form keeps every
    covariance right).  0 updates them always (the plain EKF)."""
    def __post_init__(self) -> None:
        if not (math.isfinite(self.nutation_gate_sigma) and self.nutation_gate_sigma >= 0.0):
            raise ValueError(f"nutation_gate_sigma must be non-negative, got "
                             f"{self.nutation_gate_sigma!r}")
        for name in ("rate_psd_rad2ps3", "ratio_psd_1ps"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be non-negative, got {value!r}")
        if not (math.isfinite(self.max_step_s) and self.max_step_s > 0.0):
            raise ValueError(f"max_step_s must be positive, got {self.max_step_s!r}")
        self.t = math.nan
        self.x_att = np.full(7, math.nan)
        self.p = np.full(2, math.nan)
        self.P = np.full((8, 8), math.nan)
        self.nis: float | None = None
        """NIS of the last update (None before the first)."""
        self.innovation = np.full(3, math.nan)
        """Innovation of the last update, rad (target body axes)."""
        self.ratios_updated = False
        """Whether the last update changed the ratios (the nutation gate was open)."""
        self.reacquisitions = 0
        """How many times the attitude was restarted from a measurement (:meth:`reacquire`)."""

    @property
    def initialized(self) -> bool:
        """Whether :meth:`initialize` has been called."""
        return math.isfinite(self.t)

    def initialize(self, t: float, x_att: ArrayLike, p: ArrayLike, P0: ArrayLike) -> None:
        """Start at ``t`` (s) from ``[w, q]`` (7,), log ratios ``p`` (2,) and the error
        covariance ``P0`` (8x8)."""
        x = np.array(x_att, dtype=float).reshape(7)
        x[3:] /= np.linalg.norm(x[3:])
        P = np.array(P0, dtype=float).reshape(8, 8)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(P))):
            raise ValueError("x_att and P0 must be finite")
        self.t, self.x_att, self.p = float(t), x, np.array(p, dtype=float).reshape(2)
        self.P = 0.5 * (P + P.T)

    def predict(self, t: float, gravity_gradient: GravityGradient | None = None) -> None:
        """Propagate to ``t`` (s): torque-free, or with the gravity gradient of the orbit
        ``gravity_gradient`` (at the current time) (module docstring)."""
        if not self.initialized:
            raise ValueError("the filter is not initialized")
        dt = float(t) - self.t
        if dt < 0.0:
            raise ValueError(f"cannot predict backwards ({dt!r} s)")
        self.x_att, self.P = propagate_error_state(
            self.x_att, self.p, self.P, dt, rate_psd_rad2ps3=self.rate_psd_rad2ps3,
            ratio_psd_1ps=self.ratio_psd_1ps, max_step_s=self.max_step_s,
            gravity_gradient=gravity_gradient)
        self.t = float(t)

    @property
    def attitude_sigma_rad(self) -> float:
        """The largest 1-sigma of the attitude error, rad."""
        return largest_sigma(self.P[:3, :3])

    @property
    def attitude_lost(self) -> bool:
        """Whether the attitude's 3-sigma exceeds a quarter turn: beyond, the small-rotation
        error state no longer describes the uncertainty (rotations of the 3-sigma set wrap
        past a half turn, an innovation's log map is ambiguous) and an update would diverge
        -- after an outage of ``pi / (6 sigma_w)`` of propagation without a pose (a tumble's
        rates unknown to 0.1 rad/s: 5 s)."""
        return 3.0 * self.attitude_sigma_rad > 0.5 * math.pi

    def reacquire(self, quaternion_measured: ArrayLike, sigma_rad: float) -> None:
        """Restart the attitude from a measurement (target body -> ECI) with isotropic
        ``sigma_rad``, its cross-covariances cleared; the rates and the ratios keep their
        estimate and covariance (an outage loses the attitude, not what the dynamics keep)."""
        q = np.asarray(quaternion_measured, dtype=float).reshape(4)
        self.x_att = np.concatenate([self.x_att[:3], q / np.linalg.norm(q)])
        P = self.P.copy()
        P[:3, :] = 0.0
        P[:, :3] = 0.0
        P[:3, :3] = sigma_rad**2 * np.eye(3)
        self.P = P
        self.reacquisitions += 1

    def nutation_significance(self) -> float:
        """``|g| / sigma_g`` of the gyroscopic term ``g = w x (J w) / J1`` (``J1 w' = -g``
        componentwise over ``J / J1``): zero for a steady spin about a principal axis of
        the estimated inertia, where the ratios are unobservable (Euler's equations then
        hold for any ratios).  ``sigma_g^2 = tr(D P_ww D^T)``, ``D = dg/dw = [w]x J - [J w]x``
        (first order).  Linearized at a noisy estimate, an EKF would learn from noise
        there; the gate of :meth:`update` keeps it from doing so."""
        w = self.x_att[:3]
        J = np.array([1.0, math.exp(self.p[0]), math.exp(self.p[1])])
        g = np.cross(w, J * w)
        D = skew(w) * J - skew(J * w)  # [w]x diag(J) - [J w]x
        var = float(np.trace(D @ self.P[3:6, 3:6] @ D.T))
        return float(np.linalg.norm(g)) / math.sqrt(var) if var > 0.0 else math.inf

    def update(self, quaternion_measured: ArrayLike, sigma_rad: float) -> float:
        """Take an inertial attitude measurement (target body -> ECI) with isotropic 1-sigma
        ``sigma_rad``; returns its NIS.  The ratios' gain is zero while the nutation is not
        significant (:attr:`nutation_gate_sigma`)."""
        q = self.x_att[3:]
        nu = qlog(qmul(qconj(q), quaternion_measured))
        R = sigma_rad**2 * np.eye(3)
        S = self.P[:3, :3] + R
        K = np.linalg.solve(S, self.P[:3, :]).T  # P H^T S^-1
        self.ratios_updated = self.nutation_significance() > self.nutation_gate_sigma
        if not self.ratios_updated:
            K[6:, :] = 0.0  # Schmidt: the ratios considered, not estimated
        IKH = np.eye(8)
        IKH[:, :3] -= K
        P = IKH @ self.P @ IKH.T + K @ R @ K.T
        dx = K @ nu
        dtheta = dx[:3]
        q_new = same_hemisphere(qmul(q, qexp(dtheta)), q)  # the quaternion's sign continuous
        self.x_att = np.concatenate([self.x_att[:3] + dx[3:6], q_new])
        self.p = self.p + dx[6:]
        G = np.eye(8)
        G[:3, :3] -= 0.5 * skew(dtheta)
        P = G @ P @ G.T
        self.P = 0.5 * (P + P.T)
        self.innovation = nu
        self.nis = float(nu @ np.linalg.solve(S, nu))
        return self.nis


def attitude_error(x_att_estimate: ArrayLike, x_att_true: ArrayLike) -> FloatArray:
    """``[log(q_est^-1 (x) q_true), w_true - w_est]`` (6,): the error state's attitude and
    rate parts of an estimate against the truth (target body axes, rad and rad/s)."""
    xe, xt = np.asarray(x_att_estimate, dtype=float), np.asarray(x_att_true, dtype=float)
    dtheta = qlog(qmul(qconj(xe[3:]), xt[3:]))
    return np.concatenate([dtheta, xt[:3] - xe[:3]])
