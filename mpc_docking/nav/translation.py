"""Linear Kalman filter of the relative translation on the exact HCW discretization.

State ``x = [rho, rho_dot]`` (6,): the servicer's CoM minus the target's in the target's LVLH
frame (x radial, y along-track, z orbit normal), m and m/s (velocity seen in the rotating
frame), as :attr:`mpc_docking.sim.interface.PlantTruth.relative`.

Model (Hill-Clohessy-Wiltshire, :mod:`mpc_docking.models.hcw`), a known thrust *force*
``u`` (LVLH axes at the step's start, N) on the servicer's mass ``M`` held over each step --
in LVLH, or (given the servicer's turn rate relative to LVLH) in the servicer's body axes
as its thrusters hold it (:func:`~mpc_docking.models.hcw.body_held_input`, the controller's
own input model) -- and a white
acceleration ``a_w`` of power spectral density ``q`` per LVLH axis (m^2/s^3)::

    x_dot = A x + B u + G a_w,        G = [0; I_3],   E[a_w(t) a_w(s)^T] = q I_3 delta(t - s)
    x_k+1 = Ad x_k + Bd u_k + w_k,    (Ad, Bd) = hcw_discrete(n, M, dt)  (exact ZOH;
                                      body-held: Bd along the turn exp([W] tau))
    Qd = int_0^dt expm(A s) G q G^T expm(A s)^T ds = q Qd(1)             (Van Loan 1978)

The PSD of a step has two parts, ``q = q_0 + (delta |u| / M)^2 dt / 3``:

* ``q_0`` (``acceleration_psd_m2ps3``): the accelerations the model leaves out whatever the
  thrust -- differential drag and solar pressure (1e-8 m/s^2 class at these ranges; a bias
  ``b`` held over ``T`` moves the velocity by ``b T``, a random walk of PSD ``q_0`` by
  ``sqrt(q_0 T)``: ``q_0 = b^2 T = 1e-13`` for 1e-8 m/s^2 over 1000 s) and the HCW
  linearization (``3 n^2 rho^2 / a``: 5e-11 m/s^2 at 10 m, 1e-8 at 150 m);
* the error of the known input's acceleration (``thrust_error_sigma`` = ``delta``, relative
  1-sigma of its magnitude; the trace of its covariance is ``delta^2 |u|^2 / M^2``): with
  the applied force known (an accelerometer's), the servicer's mass knowledge
  ``sigma_m`` (``delta = sigma_m``); with only the command, also the thrusters' per-axis
  scale ``sigma_s`` and misalignment ``sigma_theta`` (``delta^2 = sigma_m^2 + sigma_s^2 +
  2 sigma_theta^2``).  An error acceleration of ``delta |u| / (sqrt(3) M)`` per axis held
  over the step moves the velocity by that times ``dt``, which a white acceleration of PSD
  ``(delta |u| / M)^2 dt / 3`` per axis matches.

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
    """Kalman filter of ``[rho, rho_dot]`` in LVLH (module docstring).

    Attributes ``t`` (s), ``x`` (6,), ``P`` (6x6) are the current estimate after
    :meth:`initialize`; :meth:`predict` moves them to a later time, :meth:`update` takes a
    position measurement.
    """

    mean_motion_radps: float
    """Mean motion n of the target's orbit, rad/s."""
    mass_kg: float
    """Servicer mass M (the input is a force), kg."""
    acceleration_psd_m2ps3: float = 1e-13
    """PSD ``q_0`` of the white process acceleration per LVLH axis without thrust, m^2/s^3
    (module docstring; 1e-13: a 1-sigma velocity random walk of 1e-5 m/s after 1000 s)."""
    thrust_error_sigma: float = 0.0
    """Relative 1-sigma of the error of the acceleration a thrust command produces (its
    magnitude; module docstring): it adds ``(delta |u| / M)^2 dt / 3`` to the step's PSD."""

    def __post_init__(self) -> None:
        for name in ("mean_motion_radps", "mass_kg"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        for name in ("acceleration_psd_m2ps3", "thrust_error_sigma"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be non-negative, got {value!r}")
        self.t = math.nan
        self.x = np.full(6, math.nan)
        self.P = np.full((6, 6), math.nan)
        self.nis: float | None = None
        """NIS of the last update (None before the first)."""
        self._cache: dict[float, tuple[FloatArray, FloatArray, FloatArray]] = {}
        self._quadrature: dict[float, HeldQuadrature] = {}

    @property
    def initialized(self) -> bool:
        """Whether :meth:`initialize` has been called."""
        return math.isfinite(self.t)

    def initialize(self, t: float, x0: ArrayLike, P0: ArrayLike) -> None:
        """Start at ``t`` (s) from the mean ``x0`` (6,) and covariance ``P0`` (6x6)."""
        x = np.array(x0, dtype=float).reshape(6)
        P = np.array(P0, dtype=float).reshape(6, 6)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(P))):
            raise ValueError("x0 and P0 must be finite")
        self.t, self.x, self.P = float(t), x, 0.5 * (P + P.T)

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

    def process_psd(self, dt: float, force_lvlh_N: ArrayLike) -> float:
        """The step's PSD ``q_0 + (delta |u| / M)^2 dt / 3``, m^2/s^3 (module docstring)."""
        a = self.thrust_error_sigma * float(np.linalg.norm(force_lvlh_N)) / self.mass_kg
        return self.acceleration_psd_m2ps3 + a * a * float(dt) / 3.0

    def input_matrix(self, dt: float, turn_rate_lvlh_radps: ArrayLike | None) -> FloatArray:
        """``Bd`` (6, 3) of a force given in LVLH at the step's start: held in LVLH
        (``turn_rate_lvlh_radps`` None or zero), or held in a body turning at that constant
        rate relative to LVLH (rad/s, LVLH axes), the turn ``exp([W] tau)`` integrated by
        :func:`~mpc_docking.models.hcw.body_held_input`'s Gauss-Legendre rule."""
        Bd = self.matrices(dt)[1]
        if turn_rate_lvlh_radps is None:
            return Bd
        W = np.asarray(turn_rate_lvlh_radps, dtype=float).reshape(3)
        if not np.any(W):
            return Bd
        key = float(dt)
        quad = self._quadrature.get(key)
        if quad is None:
            if len(self._quadrature) > 64:
                self._quadrature.clear()
            quad = self._quadrature[key] = held_quadrature(self.mean_motion_radps,
                                                           self.mass_kg, [key])
        turn = Rotation.from_rotvec(np.outer(quad.tau[0], W)).as_matrix()
        out: FloatArray = body_held_input(Bd[None], turn[None], quad)[0]
        return out

    def predict(self, t: float, force_lvlh_N: ArrayLike = (0.0, 0.0, 0.0), *,
                turn_rate_lvlh_radps: ArrayLike | None = None) -> None:
        """Propagate to ``t`` (s) with the force (LVLH at the current time, N) held since
        then: in LVLH, or in the servicer's body axes turning at ``turn_rate_lvlh_radps``
        (:meth:`input_matrix`)."""
        dt = float(t) - self.t
        if not self.initialized:
            raise ValueError("the filter is not initialized")
        if dt < 0.0:
            raise ValueError(f"cannot predict backwards ({dt!r} s)")
        if dt == 0.0:
            return
        Ad, _, Q1 = self.matrices(dt)
        Bd = self.input_matrix(dt, turn_rate_lvlh_radps)
        u = np.asarray(force_lvlh_N, dtype=float)
        self.x = Ad @ self.x + Bd @ u
        P = Ad @ self.P @ Ad.T + self.process_psd(dt, u) * Q1
        self.P, self.t = 0.5 * (P + P.T), float(t)

    def update(self, z_lvlh_m: ArrayLike, R: ArrayLike) -> float:
        """Take a relative-position measurement (LVLH, m) with covariance ``R`` (3x3, m^2);
        returns its NIS."""
        z = np.asarray(z_lvlh_m, dtype=float)
        Rm = np.asarray(R, dtype=float)
        H = H_POSITION
        nu = z - H @ self.x
        S = H @ self.P @ H.T + Rm
        K = np.linalg.solve(S, H @ self.P).T  # P H^T S^-1 (S and P symmetric)
        IKH = np.eye(6) - K @ H
        self.x = self.x + K @ nu
        P = IKH @ self.P @ IKH.T + K @ Rm @ K.T
        self.P = 0.5 * (P + P.T)
        self.nis = float(nu @ np.linalg.solve(S, nu))
        return self.nis
