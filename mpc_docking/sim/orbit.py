"""Orbital mechanics of the truth plant: gravity, the target's LVLH frame, relative states.

Frames
------
``ECI``
    The inertial frame of the simulation.  :func:`circular_orbit_state` puts the target at
    ``r0 = [a, 0, 0]`` with ``v0 = [0, sqrt(mu/a), 0]``, so the ECI axes coincide with the
    target's LVLH axes at ``t = 0``.  This ECI frame *is* the inertial attitude reference of
    the package (``attitude_frame = "inertial"``: quaternions map body -> ECI).  Earth's J2
    axis is ECI z.
``LVLH`` (of the target, Hill frame)
    Origin at the target's centre of mass; x radial (``r / |r|``), z along the orbit normal
    (``h / |h|``, ``h = r x v``), y = z x x (along-track for a circular orbit).

All quantities are SI: m, m/s, m/s^2, rad/s.  Every function accepts a single vector of
shape ``(3,)`` or a stack of shape ``(..., 3)``.
"""

from __future__ import annotations

from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mpc_docking.models.attitude import cross

FloatArray = NDArray[np.float64]

J2_EARTH: Final = 1.08262668e-3
"""Earth's second zonal harmonic (dimensionless, EGM-96/WGS-84 value)."""
R_EARTH_M: Final = 6378137.0
"""Earth's equatorial radius used with :data:`J2_EARTH`, m (WGS-84)."""


def _vec(x: ArrayLike) -> FloatArray:
    return np.asarray(x, dtype=float)


def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    return np.asarray(np.einsum("...i,...i->...", a, b), dtype=float)


def gravity_acceleration_eci(r_eci: ArrayLike, mu: float, *, j2: bool = False) -> FloatArray:
    """Gravitational acceleration at ``r_eci``: two-body, optionally plus Earth's J2.

    ``a = -mu r / |r|^3`` and, with ``j2=True`` (``k = 3/2 J2 mu R_E^2 / |r|^5``,
    ``s = (z / |r|)^2``)::

        a_x += -k x (1 - 5 s),   a_y += -k y (1 - 5 s),   a_z += -k z (3 - 5 s)

    i.e. ``a = -grad U`` with the potential of :func:`gravity_potential_eci`.

    Parameters
    ----------
    r_eci : array_like, shape (..., 3)
        Position in ECI, m.
    mu : float
        Gravitational parameter, m^3/s^2.
    j2 : bool
        Add the J2 term (``J2 = 1.08262668e-3``, ``R_E = 6378137 m``, axis = ECI z).

    Returns
    -------
    ndarray, shape (..., 3)
        Acceleration in ECI, m/s^2.
    """
    r = _vec(r_eci)
    rn = np.linalg.norm(r, axis=-1, keepdims=True)
    a = -mu * r / rn**3
    if j2:
        k = 1.5 * J2_EARTH * mu * R_EARTH_M**2 / rn**5
        s = (r[..., 2:3] / rn) ** 2
        factor = np.concatenate([1.0 - 5.0 * s, 1.0 - 5.0 * s, 3.0 - 5.0 * s], axis=-1)
        a = a - k * r * factor
    return np.asarray(a, dtype=float)


def gravity_potential_eci(r_eci: ArrayLike, mu: float, *, j2: bool = False) -> FloatArray:
    """Gravitational potential energy per unit mass, J/kg (shape (...,)).

    ``U = -mu / |r| + (mu J2 R_E^2 / (2 |r|^3)) (3 z^2 / |r|^2 - 1)`` (J2 term only with
    ``j2=True``), so that :func:`gravity_acceleration_eci` ``= -grad U`` and the specific
    energy ``|v|^2 / 2 + U`` is an integral of the motion.
    """
    r = _vec(r_eci)
    rn = np.linalg.norm(r, axis=-1)
    u = -mu / rn
    if j2:
        s = (r[..., 2] / rn) ** 2
        u = u + 0.5 * mu * J2_EARTH * R_EARTH_M**2 / rn**3 * (3.0 * s - 1.0)
    return np.asarray(u, dtype=float)


def circular_orbit_state(a: float, mu: float) -> tuple[FloatArray, FloatArray]:
    """ECI state of a circular equatorial orbit of radius ``a`` (m) at ``t = 0``.

    Returns ``r0 = [a, 0, 0]`` (m) and ``v0 = [0, sqrt(mu / a), 0]`` (m/s): the LVLH frame of
    this orbit coincides with ECI at ``t = 0`` and turns about ECI z at ``n = sqrt(mu/a^3)``.
    """
    if not (a > 0.0 and mu > 0.0):
        raise ValueError(f"need a > 0 and mu > 0, got a = {a!r}, mu = {mu!r}")
    return np.array([a, 0.0, 0.0]), np.array([0.0, float(np.sqrt(mu / a)), 0.0])


def lvlh_basis(r: ArrayLike, v: ArrayLike) -> FloatArray:
    """Rotation ``C`` taking ECI vectors to the LVLH frame of the orbit ``(r, v)``.

    The rows of ``C`` are the LVLH unit axes in ECI: ``x = r/|r|``, ``z = h/|h|`` with
    ``h = r x v``, ``y = z x x``; ``v_lvlh = C @ v_eci``.

    Parameters
    ----------
    r, v : array_like, shape (..., 3)
        Position (m) and velocity (m/s) of the target in ECI.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    r_, v_ = _vec(r), _vec(v)
    x = r_ / np.linalg.norm(r_, axis=-1, keepdims=True)
    h = cross(r_, v_)
    z = h / np.linalg.norm(h, axis=-1, keepdims=True)
    y = cross(z, x)
    return np.stack([x, y, z], axis=-2)


def lvlh_angular_velocity(r: ArrayLike, v: ArrayLike, a_eci: ArrayLike) -> FloatArray:
    """Angular velocity of LVLH w.r.t. ECI, in LVLH components, rad/s.

    ``omega = [|r| (a . z_hat) / |h|, 0, |h| / |r|^2]``, exact for any orbit: the radial
    axis turns in the orbit plane at ``|h|/|r|^2`` and the orbit plane turns about the radial
    axis when the acceleration has a normal component (J2, out-of-plane thrust).

    Parameters
    ----------
    r, v : array_like, shape (..., 3)
        Position (m) and velocity (m/s) in ECI.
    a_eci : array_like, shape (..., 3)
        Total acceleration of the orbiting body in ECI, m/s^2 (only its orbit-normal
        component matters: central gravity contributes nothing).
    """
    r_, v_, a_ = _vec(r), _vec(v), _vec(a_eci)
    h = cross(r_, v_)
    hn = np.linalg.norm(h, axis=-1)
    rn = np.linalg.norm(r_, axis=-1)
    wx = rn * _dot(a_, h) / hn**2
    wz = hn / rn**2
    return np.stack([wx, np.zeros_like(wx), wz], axis=-1)


def relative_state_lvlh(
    r_t: ArrayLike, v_t: ArrayLike, r_s: ArrayLike, v_s: ArrayLike, a_t: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Servicer state relative to the target, in the target's LVLH frame.

    ``rho = C (r_s - r_t)`` and ``rho_dot = C (v_s - v_t) - omega x rho`` (the velocity seen
    in the rotating frame), ``C = lvlh_basis(r_t, v_t)``,
    ``omega = lvlh_angular_velocity(r_t, v_t, a_t)``.

    Parameters
    ----------
    r_t, v_t : array_like, shape (..., 3)
        Target position (m) and velocity (m/s) in ECI.
    r_s, v_s : array_like, shape (..., 3)
        Servicer position (m) and velocity (m/s) in ECI.
    a_t : array_like, shape (..., 3)
        Target acceleration in ECI, m/s^2 (for the LVLH rate).

    Returns
    -------
    rho_lvlh : ndarray, shape (..., 3)
        m.
    rho_dot_lvlh : ndarray, shape (..., 3)
        m/s.
    """
    return relative_from_difference(r_t, v_t, _vec(r_s) - _vec(r_t), _vec(v_s) - _vec(v_t), a_t)


def relative_from_difference(
    r_t: ArrayLike, v_t: ArrayLike, dr_eci: ArrayLike, dv_eci: ArrayLike, a_t: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """:func:`relative_state_lvlh` from the ECI differences ``dr = r_s - r_t``, ``dv = v_s - v_t``.

    Avoids forming ``r_s`` (whose rounding, ~1e-9 m at 7000 km, would cost digits of ``rho``).
    """
    C = lvlh_basis(r_t, v_t)
    omega = lvlh_angular_velocity(r_t, v_t, a_t)
    rho = np.einsum("...ij,...j->...i", C, _vec(dr_eci))
    rho_dot = np.einsum("...ij,...j->...i", C, _vec(dv_eci)) - cross(omega, rho)
    return rho, rho_dot


def inertial_from_relative(
    r_t: ArrayLike, v_t: ArrayLike, rho: ArrayLike, rho_dot: ArrayLike, a_t: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Exact inverse of :func:`relative_state_lvlh`.

    ``r_s = r_t + C^T rho`` and ``v_s = v_t + C^T (rho_dot + omega x rho)``.

    Parameters
    ----------
    r_t, v_t : array_like, shape (..., 3)
        Target position (m) and velocity (m/s) in ECI.
    rho, rho_dot : array_like, shape (..., 3)
        Servicer position (m) and velocity seen in the rotating frame (m/s), LVLH axes.
    a_t : array_like, shape (..., 3)
        Target acceleration in ECI, m/s^2.

    Returns
    -------
    r_s, v_s : ndarray, shape (..., 3)
        Servicer position (m) and velocity (m/s) in ECI.
    """
    r_t_, v_t_, rho_, rho_dot_ = _vec(r_t), _vec(v_t), _vec(rho), _vec(rho_dot)
    C = lvlh_basis(r_t_, v_t_)
    omega = lvlh_angular_velocity(r_t_, v_t_, a_t)
    dr = np.einsum("...ji,...j->...i", C, rho_)
    dv = np.einsum("...ji,...j->...i", C, rho_dot_ + cross(omega, rho_))
    return r_t_ + dr, v_t_ + dv
