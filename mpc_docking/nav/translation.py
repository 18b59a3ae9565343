"""Linear Kalman filter of the relative translation on the exact HCW discretization.

State ``x = [rho, rho_dot]`` (6,): the servicer's CoM minus the target's in the target's LVLH
frame (x radial, y along-track, z orbit normal), m and m/s (velocity seen in the rotating
frame), as :attr:`mpc_docking.sim.interface.PlantTruth.relative`.

Model (Hill-Clohessy-Wiltshire, :mod:`mpc_docking.models.hcw`), a known thrust *force*
``u`` (LVLH axes at the step's start, N) on the servicer's mass ``M`` held over each step --
in LVLH, or (given the servicer's turn rate relative to LVLH) in the servicer's body axes
as its thrusters hold it (:func:`~mpc_docking.models.hcw.body_held_input`, the controller's
own input model) -- and a white
acceleration ``a_w`` of power spectral density ``q`` per LVLH axis (m^2/s^3); the known
input's acceleration off by a constant relative scale ``s`` (a seventh state, estimated)::

    x_dot = A x + B u (1 + s) + G a_w,   G = [0; I_3],  E[a_w(t) a_w(t')^T] = q I_3 delta(t - t')
    x_k+1 = Ad x_k + Bd u_k (1 + s) + w_k,   s_k+1 = s_k,
            (Ad, Bd) = hcw_discrete(n, M, dt)  (exact ZOH; body-held: Bd along the turn
            exp([W] tau))
    Qd = int_0^dt expm(A s) G q G^T expm(A s)^T ds = q Qd(1)             (Van Loan 1978)

The augmented model is linear in ``[x, s]`` (``u`` is known): the filter is an exact Kalman
filter, ``F = [[Ad, Bd u], [0, 1]]``.  ``s`` is what the servicer's mass knowledge leaves
(the flight passes the applied force, as an accelerometer measures it: ``1 + s = M / M_true``),
prior ``N(0, sigma_s^2)``, ``sigma_s`` = ``input_scale_sigma``; its error is constant over a
run, and a white noise of the same per-step size over-covered it (measured: the run-average
translation NEES of 24 filter-campaign runs 4.2 on average for 6 degrees of freedom with
that noise; 5.8 over the 1000-run filter campaign with the scale estimated and the force's
turn measured).  ``s`` is observable only while the servicer thrusts.

``q`` (``acceleration_psd_m2ps3``) is what the model leaves out whatever the thrust.  The
truth plants add to HCW the nonlinear relative gravity (second order ``3 n^2 rho^2 / a``:
5e-11 m/s^2 at 10 m, 1e-8 at 150 m) and, with ``[orbit] j2``, J2's differential
acceleration (about ``6 J2 n^2 (R_E / a)^2 rho``: 6e-8 m/s^2 at 10 m); a bias ``b`` held
over ``T`` moves the velocity by ``b T``, a random walk of PSD ``q`` by ``sqrt(q T)``, so
``q = b^2 T`` (:func:`~mpc_docking.sim.filter_navigation.unmodelled_acceleration_psd`).
The input's direction is known to the servicer's attitude knowledge: a small rotation error
``theta`` (the star tracker's, white; the gyro's rate error integrated over the step) adds
``Bb (theta x u)`` (:meth:`RelativeTranslationFilter.input_direction_noise`).
Effects no plant here models (drag, solar pressure: 1e-8 m/s^2 class) are not included; a
flight against a plant that has them sets ``[navigation] acceleration_psd_m2ps3``.

Measurement: the relative position in LVLH, ``z = [I_3 0] x + v``, ``v ~ N(0, R)`` (R 3x3,
given per measurement: :func:`relative_position_measurement` builds ``z`` and ``R`` from a
pose measurement and the servicer's attitude).  The update is the Joseph form
``P+ = (I - K H) P (I - K H)^T + K R K^T`` (symmetric and positive for any gain);
:attr:`RelativeTranslationFilter.nis` is the normalized innovation squared
``nu^T S^-1 nu``, ``S = H P H^T + R``, chi-square with 3 degrees of freedom for a
consistent filter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from mpc_docking.models.hcw import (
    HeldQuadrature,
    body_held_input,
    continuous_matrices,
    hcw_discrete,
    held_quadrature,
)
from mpc_docking.nav.quaternions import qmul, rotate

FloatArray = NDArray[np.float64]

H_POSITION = np.hstack([np.eye(3), np.zeros((3, 3))])
"""Measurement matrix of a relative position, ``[I_3 0]``."""
H_AUGMENTED = np.hstack([H_POSITION, np.zeros((3, 1))])
"""The same on the augmented state ``[rho, rho_dot, s]``."""


def hcw_process_noise(n: float, dt: float, acceleration_psd_m2ps3: float) -> FloatArray:
    """``Qd`` (6x6) of a white acceleration of PSD ``q`` per LVLH axis over ``dt`` s (module
    docstring), by Van Loan's method: with ``M = [[-A, G q G^T], [0, A^T]] dt``,
    ``expm(M) = [[., F12], [0, F22]]`` and ``Qd = F22^T F12``."""
    A, _ = continuous_matrices(n, 1.0)
    GQG = np.zeros((6, 6))
    GQG[3:, 3:] = acceleration_psd_m2ps3 * np.eye(3)
    M = np.zeros((12, 12))
    M[:6, :6], M[:6, 6:], M[6:, 6:] = -A, GQG, A.T
    E = expm(M * dt)
    Q = E[6:, 6:].T @ E[:6, 6:]
    out: FloatArray = 0.5 * (Q + Q.T)
    return out


def relative_position_measurement(
    position_sensor_m: ArrayLike, servicer_quaternion: ArrayLike, lvlh_from_eci: ArrayLike,
    *, position_sigma_m: float, attitude_sigma_rad: float,
    mounting_quaternion: ArrayLike = (0.0, 0.0, 0.0, 1.0),
) -> tuple[FloatArray, FloatArray]:
    """The relative position ``z`` (LVLH, m) and its covariance ``R`` (m^2) from a pose
    measurement.

    ``position_sensor_m`` is the target CoM seen from the servicer in sensor axes ``P``;
    ``servicer_quaternion`` the servicer's attitude estimate (body -> ECI, e.g. the star
    tracker's) with isotropic error ``attitude_sigma_rad``; ``mounting_quaternion`` sensor
    -> servicer body.  Then ``z = -C R_S R_PS r_P`` and, to first order in the two errors,
    ``R = sigma_r^2 I + sigma_s^2 (|z|^2 I - z z^T)`` (the rotation error ``n_s`` moves the
    measured vector by ``z x n_s``; an isotropic position error stays isotropic in LVLH).
    """
    C = np.asarray(lvlh_from_eci, dtype=float)
    z = -(C @ rotate(qmul(servicer_quaternion, mounting_quaternion), position_sensor_m))
    R = (position_sigma_m**2 * np.eye(3)
         + attitude_sigma_rad**2 * (float(z @ z) * np.eye(3) - np.outer(z, z)))
    return np.asarray(z, dtype=float), R


@dataclass
class RelativeTranslationFilter:
    """Kalman filter of ``[rho, rho_dot]`` in LVLH and the input's scale error ``s``
    (module docstring).

    Attributes ``t`` (s), ``x`` (6,), ``P`` (6x6) are the current relative estimate and its
    covariance after :meth:`initialize`, ``input_scale`` and ``input_scale_var`` the scale
    error's; :meth:`predict` moves them to a later time, :meth:`update` takes a position
    measurement.
    """

    mean_motion_radps: float
    """Mean motion n of the target's orbit, rad/s."""
    mass_kg: float
    """Servicer mass M (the input is a force), kg."""
    acceleration_psd_m2ps3: float = 0.0
    """PSD ``q`` of the white process acceleration per LVLH axis, m^2/s^3 (module
    docstring)."""
    input_scale_sigma: float = 0.0
    """Prior 1-sigma of the input's relative scale error ``s`` (0: the input is exact)."""
    input_attitude_sigma_rad: float = 0.0
    """1-sigma per axis of the attitude the input is turned into LVLH with (the star
    tracker's), white per step, rad."""
    input_turn_rate_sigma_radps: float = 0.0
    """1-sigma per axis of the turn rate the body-held input turns with (the gyro's bias and
    noise), rad/s: an angle error growing as ``sigma tau`` over the step."""

    def __post_init__(self) -> None:
        for name in ("mean_motion_radps", "mass_kg"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        for name in ("acceleration_psd_m2ps3", "input_scale_sigma", "input_attitude_sigma_rad",
                     "input_turn_rate_sigma_radps"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be non-negative, got {value!r}")
        self.t = math.nan
        self._xa = np.full(7, math.nan)
        self._Pa = np.full((7, 7), math.nan)
        self.nis: float | None = None
        """NIS of the last update (None before the first)."""
        self._cache: dict[float, tuple[FloatArray, FloatArray, FloatArray]] = {}
        self._quadrature: dict[float, HeldQuadrature] = {}

    @property
    def x(self) -> FloatArray:
        """``[rho, rho_dot]`` (6,), m and m/s."""
        out: FloatArray = self._xa[:6].copy()
        return out

    @property
    def P(self) -> FloatArray:
        """Covariance of :attr:`x` (6x6)."""
        out: FloatArray = self._Pa[:6, :6].copy()
        return out

    @property
    def input_scale(self) -> float:
        """Estimated relative scale error ``s`` of the input's acceleration."""
        return float(self._xa[6])

    @property
    def augmented_covariance(self) -> FloatArray:
        """Covariance of ``[rho, rho_dot, s]`` (7x7)."""
        out: FloatArray = self._Pa.copy()
        return out

    @property
    def input_scale_var(self) -> float:
        """Variance of :attr:`input_scale`."""
        return float(self._Pa[6, 6])

    @property
    def initialized(self) -> bool:
        """Whether :meth:`initialize` has been called."""
        return math.isfinite(self.t)

    def initialize(self, t: float, x0: ArrayLike, P0: ArrayLike) -> None:
        """Start at ``t`` (s) from the mean ``x0`` (6,) and covariance ``P0`` (6x6); the scale
        error from its prior (zero mean, ``input_scale_sigma``)."""
        x = np.array(x0, dtype=float).reshape(6)
        P = np.array(P0, dtype=float).reshape(6, 6)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(P))):
            raise ValueError("x0 and P0 must be finite")
        self.t = float(t)
        self._xa = np.concatenate([x, [0.0]])
        self._Pa = np.zeros((7, 7))
        self._Pa[:6, :6] = 0.5 * (P + P.T)
        self._Pa[6, 6] = self.input_scale_sigma**2

    def matrices(self, dt: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(Ad, Bd, Qd(1))`` of a step of ``dt`` s, ``Qd(1)`` the process noise of a unit
        PSD (cached per step length)."""
        key = float(dt)
        if key not in self._cache:
            if len(self._cache) > 64:
                self._cache.clear()
            Ad, Bd = hcw_discrete(self.mean_motion_radps, self.mass_kg, key)
            self._cache[key] = (Ad, Bd, hcw_process_noise(self.mean_motion_radps, key, 1.0))
        return self._cache[key]

    def input_matrix(self, dt: float, turn_rate_lvlh_radps: ArrayLike | None,
                     turn_accel_lvlh_radps2: ArrayLike | None = None) -> FloatArray:
        """``Bd`` (6, 3) of a force given in LVLH at the step's start: held in LVLH
        (``turn_rate_lvlh_radps`` None or zero), or held in a body turning at that rate
        relative to LVLH (rad/s, LVLH axes) -- changing at ``turn_accel_lvlh_radps2``
        (rad/s^2; the turn's rotation vector ``W tau + Wdot tau^2 / 2``, its commutator terms
        O(tau^3) left out) --, the turn integrated by
        :func:`~mpc_docking.models.hcw.body_held_input`'s Gauss-Legendre rule."""
        Bd = self.matrices(dt)[1]
        if turn_rate_lvlh_radps is None:
            return Bd
        W = np.asarray(turn_rate_lvlh_radps, dtype=float).reshape(3)
        Wd = (np.zeros(3) if turn_accel_lvlh_radps2 is None
              else np.asarray(turn_accel_lvlh_radps2, dtype=float).reshape(3))
        if not (np.any(W) or np.any(Wd)):
            return Bd
        key = float(dt)
        quad = self._quadrature.get(key)
        if quad is None:
            if len(self._quadrature) > 64:
                self._quadrature.clear()
            quad = self._quadrature[key] = held_quadrature(self.mean_motion_radps,
                                                           self.mass_kg, [key])
        tau = quad.tau[0]
        turn = Rotation.from_rotvec(np.outer(tau, W) + 0.5 * np.outer(tau**2, Wd)).as_matrix()
        out: FloatArray = body_held_input(Bd[None], turn[None], quad)[0]
        return out

    def predict(self, t: float, force_lvlh_N: ArrayLike = (0.0, 0.0, 0.0), *,
                turn_rate_lvlh_radps: ArrayLike | None = None,
                turn_accel_lvlh_radps2: ArrayLike | None = None) -> None:
        """Propagate to ``t`` (s) with the force (LVLH at the current time, N) held since
        then: in LVLH, or in the servicer's body axes turning at ``turn_rate_lvlh_radps``
        and ``turn_accel_lvlh_radps2`` (:meth:`input_matrix`)."""
        dt = float(t) - self.t
        if not self.initialized:
            raise ValueError("the filter is not initialized")
        if dt < 0.0:
            raise ValueError(f"cannot predict backwards ({dt!r} s)")
        if dt == 0.0:
            return
        Ad, _, Q1 = self.matrices(dt)
        u = np.asarray(force_lvlh_N, dtype=float)
        Bb = self.input_matrix(dt, turn_rate_lvlh_radps, turn_accel_lvlh_radps2)
        bu = Bb @ u
        F = np.eye(7)
        F[:6, :6], F[:6, 6] = Ad, bu
        xa = self._xa.copy()
        xa[:6] = Ad @ xa[:6] + bu * (1.0 + xa[6])
        P = F @ self._Pa @ F.T
        P[:6, :6] += self.acceleration_psd_m2ps3 * Q1 + self.input_direction_noise(dt, Bb, u)
        self._xa, self._Pa, self.t = xa, 0.5 * (P + P.T), float(t)

    def input_direction_noise(self, dt: float, Bb: FloatArray, u: FloatArray) -> FloatArray:
        """The state covariance (6x6) a small error ``theta`` of the input's direction adds
        over a step: ``Bb (theta x u)`` to first order, ``theta`` of variance
        ``sigma_a^2 + sigma_w^2 dt^2 / 3`` per axis (the attitude's, and the turn rate's
        angle ``sigma_w tau`` averaged over the step), so
        ``sigma^2 Bb (|u|^2 I - u u^T) Bb^T``."""
        var = self.input_attitude_sigma_rad**2 + self.input_turn_rate_sigma_radps**2 * dt**2 / 3
        if var == 0.0 or not np.any(u):
            return np.zeros((6, 6))
        out: FloatArray = var * (Bb @ (float(u @ u) * np.eye(3) - np.outer(u, u)) @ Bb.T)
        return out

    def update(self, z_lvlh_m: ArrayLike, R: ArrayLike) -> float:
        """Take a relative-position measurement (LVLH, m) with covariance ``R`` (3x3, m^2);
        returns its NIS."""
        z = np.asarray(z_lvlh_m, dtype=float)
        Rm = np.asarray(R, dtype=float)
        H = H_AUGMENTED
        nu = z - H @ self._xa
        S = H @ self._Pa @ H.T + Rm
        K = np.linalg.solve(S, H @ self._Pa).T  # P H^T S^-1 (S and P symmetric)
        IKH = np.eye(7) - K @ H
        self._xa = self._xa + K @ nu
        P = IKH @ self._Pa @ IKH.T + K @ Rm @ K.T
        self._Pa = 0.5 * (P + P.T)
        self.nis = float(nu @ np.linalg.solve(S, nu))
        return self.nis
