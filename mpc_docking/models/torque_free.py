"""Closed-form torque-free motion of a rigid body (Euler-Poinsot): the exact solution of the
target's attitude equations (:func:`~mpc_docking.models.attitude.attitude_rhs` without
torque), vectorized over the requested times.

Body rates (Jacobi's solution).  With principal moments ``J``, angular momentum
``H = |J w|`` and twice the kinetic energy ``2T = w . J w`` (both conserved), the sign of
``H^2 - 2T J_b`` (``J_b`` the intermediate moment) selects the axis ``c`` the polhode circles:
the largest-inertia axis when positive, else the smallest; ``a`` is the other extreme axis.
Then ``w_a = A_a cn(u)``, ``w_b = s_b A_b sn(u)``, ``w_c = s_c A_c dn(u)``,
``u = lam (t - t0) + u0``, parameter ``m``::

    A_a^2 = (2T J_c - H^2) / (J_a (J_c - J_a))   A_b^2 = (2T J_c - H^2) / (J_b (J_c - J_b))
    A_c^2 = (H^2 - 2T J_a) / (J_c (J_c - J_a))   lam^2 = (J_c - J_b)(H^2 - 2T J_a) / (J_a J_b J_c)
    m = (J_b - J_a)(2T J_c - H^2) / ((J_c - J_b)(H^2 - 2T J_a))

(Landau & Lifshitz, *Mechanics*, Sec. 37; the same formulas for both orderings; the
differences summed term by term, without cancellation), ``s_c`` the sign of ``w_c`` (which
never changes), ``s_b = s_c sign(J_c - J_a)`` times the parity of the permutation
``(a, b, c)`` (Euler's equations are cyclic), ``u0 = F(atan2(sn, cn) | m)``.

Attitude.  The inertial angular momentum is fixed; in the body it is ``h = J w / H``.  For a
body axis ``e`` (``a`` or ``b``, the one ``h`` comes less close to), the triad
``T(h) = [n, h x n, h]``, ``n = (h x e) / |h x e|``, is mapped by the attitude onto a triad
that turns about the inertial momentum at ``psi' = H (2T - J_e w_e^2) / (H^2 - J_e^2 w_e^2)``
(``n_dot`` projected on ``h x n``; with ``e`` the polhode's axis this is Landau's
``H (J_1 w_1^2 + J_2 w_2^2) / (J_1^2 w_1^2 + J_2^2 w_2^2)``).  So
``q(t) = q_psi(t) (x) q0 (x) q_T(h0) (x) q_T(h(t))*``, ``q_psi`` the turn by ``psi(t) - psi(t0)``
about the momentum, ``psi`` by composite Gauss-Legendre quadrature (panels halved until two
lengths agree), ``q_T`` from continuous angles: the quaternion is the continuous solution of
the kinematics (the sign an integration from ``q0`` gives, not only the rotation).

:func:`torque_free_motion` returns ``None`` where the closed form is ill-conditioned -- near
the separatrix (``m`` near 1, the polhode through the intermediate axis), with ``h`` near
``e``, or when the quadrature does not settle -- and the caller integrates numerically.  A
steady spin (``J w`` parallel to ``w``: a principal axis, a spherical body, an axisymmetric
body spinning in its degenerate plane) is the exact rotation ``q0 (x) exp(w t / 2)``.

The controller predicts the target every control period, so the whole function is compiled
(Numba, ``cache=True``; about 0.04 ms for a step's two times, against 0.45 ms of numpy
overhead before, measured): Jacobi's functions are Cephes' ``ellpj`` (the algorithm of
``scipy.special.ellipj``) written out for the compiler, and ``F(phi | m)`` is Carlson's
``R_F`` (what ``scipy.special.ellipkinc`` computes); tests/test_torque_free.py holds both
against scipy.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import cast

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from mpc_docking.models.attitude import rotation_entries_compiled
from mpc_docking.models.layout import as_kernel_array

FloatArray = NDArray[np.float64]

SEPARATRIX_MARGIN = 1e-6
"""Closed form only when ``m <= 1 - SEPARATRIX_MARGIN`` (the elliptic functions lose digits
towards the separatrix, where the period grows without bound)."""

MAX_AXIS_REACH = 0.995
"""Closed form only when ``max |h_e| <= MAX_AXIS_REACH`` for the chosen reference axis (the
momentum at least 0.1 rad from it): the turn rate peaks as ``1 / (1 - h_e^2)`` where the
momentum passes the axis, a peak the quadrature must resolve."""

SPIN_TOLERANCE = 1e-13
"""A rate is a steady spin when ``|J w x w| <= SPIN_TOLERANCE max(J) |w|^2``."""

QUADRATURE_AGREEMENT = 1e-9
"""The turn angle on panels of length ``L`` is taken when it agrees with that on ``2 L`` to
this times ``1 + |psi|``: 8-point Gauss-Legendre converges as ``L^16``, so the error left is
about ``2^-16`` of that (~1e-14)."""

_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(8)
_PANELS = (1.0, 0.5, 0.25, 0.125)
"""Panel lengths tried, in the elliptic argument ``u`` times ``sqrt(1 - max h_e^2)`` (one
period of the rates is 4 K(m) >= 2 pi; the integrand's peak where the momentum passes
closest to the axis ``e`` narrows with that factor, and so does the strip about the real axis
where it is analytic)."""


def qmul(p: FloatArray, q: FloatArray) -> FloatArray:
    """Hamilton products ``p (x) q`` of scalar-last quaternions (broadcast), so that
    ``R(p (x) q) = R(p) R(q)``."""
    p1, p2, p3, p4 = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    q1, q2, q3, q4 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([p4 * q1 + q4 * p1 + p2 * q3 - p3 * q2,
                     p4 * q2 + q4 * p2 + p3 * q1 - p1 * q3,
                     p4 * q3 + q4 * p3 + p1 * q2 - p2 * q1,
                     p4 * q4 - p1 * q1 - p2 * q2 - p3 * q3], axis=-1)


def torque_free_motion(
    inertia: ArrayLike, rate_body: ArrayLike, quaternion: ArrayLike, t: ArrayLike,
) -> tuple[FloatArray, FloatArray] | None:
    """Body rates (K, 3) and quaternions (K, 4, scalar last, body -> reference) at the
    times ``t`` (K,) of the torque-free motion from ``rate_body`` and ``quaternion`` at
    ``t[0]`` (module docstring); ``None`` where the closed form is ill-conditioned.
    ``quaternion`` is normalized; the times need not be sorted."""
    J, w0 = as_kernel_array(inertia, (3,)), as_kernel_array(rate_body, (3,))
    q0 = np.asarray(quaternion, dtype=np.float64).reshape(4)
    q0 = q0 / np.linalg.norm(q0)
    t = np.asarray(t, dtype=np.float64).reshape(-1)
    dt = t - t[0]
    w, q = np.empty((dt.size, 3)), np.empty((dt.size, 4))
    return (w, q) if _motion(J, w0, q0, dt, w, q) else None


# ---- the compiled core: Jacobi's functions, the turn-angle quadrature, the attitude ----

_jit = numba.njit(cache=True, nogil=True)

_MACHEP = 2.0**-53


def _ellipj_py(u: float, m: float) -> tuple[float, float, float]:
    """``sn, cn, dn`` of ``u`` at parameter ``0 <= m <= 1``: the descending Landen (AGM)
    transformation of Cephes' ``ellpj`` -- the algorithm behind ``scipy.special.ellipj``,
    written out to be compiled (DLMF 22.20(ii); its limiting forms for ``m < 1e-9`` and
    ``m > 1 - 1e-10``).  tests/test_torque_free.py holds it against scipy's."""
    if m < 1e-9:
        t, b = np.sin(u), np.cos(u)
        ai = 0.25 * m * (u - t * b)
        return t - ai * b, b + ai * t, 1.0 - 0.5 * m * t * t
    if m >= 0.9999999999:
        ai = 0.25 * (1.0 - m)
        b, t = np.cosh(u), np.tanh(u)
        phi = 1.0 / b
        twon = b * np.sinh(u)
        sn = t + ai * (twon - u) / (b * b)
        ai *= t * phi
        return sn, phi - ai * (twon - u), phi + ai * (twon + u)
    a = np.empty(9)
    c = np.empty(9)
    a[0], c[0] = 1.0, np.sqrt(m)
    b = np.sqrt(1.0 - m)
    twon = 1.0
    i = 0
    while abs(c[i] / a[i]) > _MACHEP and i < 8:
        ai = a[i]
        i += 1
        c[i] = 0.5 * (ai - b)
        t = np.sqrt(ai * b)
        a[i] = 0.5 * (ai + b)
        b = t
        twon *= 2.0
    phi = twon * a[i] * u
    prev = phi
    while i > 0:
        t = c[i] * np.sin(phi) / a[i]
        prev = phi
        phi = 0.5 * (np.arcsin(t) + phi)
        i -= 1
    sn, cn = np.sin(phi), np.cos(phi)
    dnfac = np.cos(phi - prev)
    dn = np.sqrt(1.0 - m * sn * sn) if abs(dnfac) < 0.1 else cn / dnfac
    return sn, cn, dn


ellipj_compiled = cast(Callable[[float, float], tuple[float, float, float]], _jit(_ellipj_py))
"""The compiled :func:`_ellipj_py` (``sn, cn, dn``)."""
_ellipj = ellipj_compiled


def _turn_rate_py(u: float, m: float, scale_e: float, on_a: bool, J_e: float, H: float,
                  T2: float) -> float:
    """``H (2T - J_e w_e^2) / (H^2 - J_e^2 w_e^2)`` at the elliptic argument ``u``."""
    sn, cn, _ = _ellipj(u, m)
    we = scale_e * (cn if on_a else sn)
    return H * (T2 - J_e * we * we) / (H * H - (J_e * we) ** 2)


def _turn_angles_py(u: FloatArray, u0: float, lam: float, m: float, scale_e: float,
                    on_a: bool, J_e: float, H: float, T2: float, panel: float,
                    out: FloatArray) -> None:
    """``out = psi(u) - psi(u0)``: the integral of :func:`_turn_rate_py` ``du / lam`` by
    8-point Gauss-Legendre on panels of at most ``panel`` between the sorted arguments."""
    pts = np.empty(u.size + 1)
    pts[:-1], pts[-1] = u, u0
    order = np.argsort(pts)
    acc = np.empty(pts.size)
    total, left = 0.0, pts[order[0]]
    for idx in order:
        seg = pts[idx] - left
        if seg > 0.0:
            n = max(1, int(np.ceil(seg / panel)))
            width = seg / n
            for j in range(n):
                x0 = left + j * width
                s = 0.0
                for g in range(_GL_NODES.size):
                    s += _GL_WEIGHTS[g] * _turn_rate(x0 + 0.5 * width * (_GL_NODES[g] + 1.0),
                                                     m, scale_e, on_a, J_e, H, T2)
                total += 0.5 * width * s / lam
        acc[idx] = total
        left = pts[idx]
    out[:] = acc[:-1] - acc[-1]


def _qmul_into_py(p: FloatArray, q: FloatArray, out: FloatArray) -> None:
    """``out = p (x) q`` for single quaternions (the product of :func:`qmul`)."""
    p1, p2, p3, p4 = p[0], p[1], p[2], p[3]
    q1, q2, q3, q4 = q[0], q[1], q[2], q[3]
    out[0] = p4 * q1 + q4 * p1 + p2 * q3 - p3 * q2
    out[1] = p4 * q2 + q4 * p2 + p3 * q1 - p1 * q3
    out[2] = p4 * q3 + q4 * p3 + p1 * q2 - p2 * q1
    out[3] = p4 * q4 - p1 * q1 - p2 * q2 - p3 * q3


def _turn_into_py(axis: FloatArray, angle: float, out: FloatArray) -> None:
    """``out``: the quaternion of a turn by ``angle`` about the unit vector ``axis``."""
    s = np.sin(0.5 * angle)
    out[0], out[1], out[2], out[3] = s * axis[0], s * axis[1], s * axis[2], np.cos(0.5 * angle)


def _carlson_rf_py(x: float, y: float, z: float) -> float:
    """Carlson's symmetric integral ``R_F(x, y, z)`` by duplication (Carlson 1995, Numer.
    Algorithms 10; the series stopped at ``max |1 - x/A| < 0.0025``: error below 1e-16)."""
    while True:
        sx, sy, sz = np.sqrt(x), np.sqrt(y), np.sqrt(z)
        lam = sx * (sy + sz) + sy * sz
        x, y, z = 0.25 * (x + lam), 0.25 * (y + lam), 0.25 * (z + lam)
        mu = (x + y + z) / 3.0
        dx, dy, dz = 1.0 - x / mu, 1.0 - y / mu, 1.0 - z / mu
        if max(abs(dx), abs(dy), abs(dz)) < 0.0025:
            break
    e2, e3 = dx * dy - dz * dz, dx * dy * dz
    return float((1.0 + (e2 / 24.0 - 0.1 - 3.0 * e3 / 44.0) * e2 + e3 / 14.0) / np.sqrt(mu))


def _ellipf_py(phi: float, m: float) -> float:
    """The incomplete elliptic integral ``F(phi | m)``, ``0 <= m < 1`` (what
    ``scipy.special.ellipkinc`` computes): ``sin r R_F(cos^2 r, 1 - m sin^2 r, 1) + 2 k K(m)``
    with ``phi = k pi + r``, ``|r| <= pi / 2``, ``K(m) = R_F(0, 1 - m, 1)``."""
    k = np.floor(phi / np.pi + 0.5)
    r = phi - k * np.pi
    sr, cr = np.sin(r), np.cos(r)
    # 1 - m sin^2 r as cos^2 r + (1 - m) sin^2 r: no cancellation near r = pi/2, m = 1
    out = sr * _carlson_rf(cr * cr, cr * cr + (1.0 - m) * (sr * sr), 1.0)
    if k != 0.0:
        out += 2.0 * k * _carlson_rf(0.0, 1.0 - m, 1.0)
    return float(out)


def _motion_py(J: FloatArray, w0: FloatArray, q0: FloatArray, dt: FloatArray, w: FloatArray,
               q: FloatArray) -> bool:
    """Rates ``w`` (K, 3) and quaternions ``q`` (K, 4) at ``dt`` after the start (module
    docstring); False where the closed form declines (near the separatrix, the momentum
    near the reference axis, or the turn-angle quadrature not settling).

    Why one long function: it is a numba kernel, compiled as a whole.  Its stages (the
    steady spin, the axis order and elliptic parameter, the amplitudes and reference axis,
    the turn-angle quadrature, then per instant the Jacobi rates and the quaternion) share
    a dozen scalars and scratch arrays: helpers would pass them back and forth as tuples
    on every prediction (the controller predicts the target every step), and the closed
    form's arithmetic, whose order fixes the predicted target bit for bit, reads best in
    one place beside the module docstring."""
    K = dt.size
    J1, J2, J3 = J[0], J[1], J[2]
    w1, w2, w3 = w0[0], w0[1], w0[2]
    spin_off = np.hypot(np.hypot((J2 - J3) * w2 * w3, (J3 - J1) * w3 * w1), (J1 - J2) * w1 * w2)
    if spin_off <= SPIN_TOLERANCE * max(J1, J2, J3) * (w1 * w1 + w2 * w2 + w3 * w3):
        # a steady spin: q0 (x) exp(w t / 2)
        rate = np.sqrt(w1 * w1 + w2 * w2 + w3 * w3)
        axis = np.zeros(3)
        if rate > 0.0:
            axis[:] = w0 / rate
        else:
            axis[2] = 1.0
        turn = np.empty(4)
        for i in range(K):
            w[i] = w0
            _turn_into(axis, rate * dt[i], turn)
            _qmul_into(q0, turn, q[i])
        return True
    Hb = J * w0
    H2 = Hb[0] * Hb[0] + Hb[1] * Hb[1] + Hb[2] * Hb[2]
    T2 = Hb[0] * w1 + Hb[1] * w2 + Hb[2] * w3
    H = np.sqrt(H2)
    # the axes by increasing moment (ties in index order, as a stable sort)
    lo, b, hi = 0, 1, 2
    if J[b] < J[lo]:
        lo, b = b, lo
    if J[hi] < J[b]:
        b, hi = hi, b
        if J[b] < J[lo]:
            lo, b = b, lo
    # D = H^2 / 2T against J_b: the sign of H^2 - 2T J_b, summed without its zero term (a
    # twin of b contributes nothing, so it becomes a, never c)
    Jw2 = J * w0 * w0
    side = Jw2[0] * (J1 - J[b]) + Jw2[1] * (J2 - J[b]) + Jw2[2] * (J3 - J[b])
    if side == 0.0:
        return False  # on the separatrix
    a, c = (lo, hi) if side > 0.0 else (hi, lo)
    Ja, Jb, Jc = J[a], J[b], J[c]
    # 2T J_c - H^2 and H^2 - 2T J_a as sums of terms of one sign (no cancellation: a nearly
    # steady spin keeps the relative accuracy of its small components)
    to_c = Jw2[0] * (Jc - J1) + Jw2[1] * (Jc - J2) + Jw2[2] * (Jc - J3)  # 2T J_c - H^2
    from_a = Jw2[0] * (J1 - Ja) + Jw2[1] * (J2 - Ja) + Jw2[2] * (J3 - Ja)  # H^2 - 2T J_a
    if Jc == Jb or Jc == Ja or from_a == 0.0:
        return False  # not reached off a steady spin; kept for rounding
    m = (Jb - Ja) * to_c / ((Jc - Jb) * from_a)
    if not 0.0 <= m <= 1.0 - SEPARATRIX_MARGIN:
        return False
    amp = np.empty(3)
    amp[a] = np.sqrt(max(to_c / (Ja * (Jc - Ja)), 0.0))
    amp[b] = np.sqrt(max(to_c / (Jb * (Jc - Jb)), 0.0))
    amp[c] = np.sqrt(max(from_a / (Jc * (Jc - Ja)), 0.0))
    lam = np.sqrt(max((Jc - Jb) * from_a / (Ja * Jb * Jc), 0.0))
    if amp[a] == 0.0 or amp[b] == 0.0 or amp[c] == 0.0 or lam == 0.0:
        return False
    s_c = 1.0 if w0[c] >= 0.0 else -1.0
    parity = 1.0 if (b - a) % 3 == 1 else -1.0  # Euler's equations are cyclic in (1, 2, 3)
    scale = amp.copy()
    scale[c] = s_c * amp[c]
    scale[b] = s_c * np.sign(Jc - Ja) * parity * amp[b]
    u0 = _ellipf(np.arctan2(w0[b] / scale[b], w0[a] / scale[a]), m)
    # the reference axis e (a or b, never c: the azimuth about e is measured from s_c c,
    # from which h = J w / H never turns by a right angle, as w_c keeps its sign)
    reach_a, reach_b = Ja * amp[a] / H, Jb * amp[b] / H  # max |h_e| over the motion
    e = a if reach_a <= reach_b else b
    reach = min(reach_a, reach_b)
    if reach > MAX_AXIS_REACH:
        return False
    narrowing = np.sqrt(1.0 - reach * reach)
    # the turn axis of q_psi: the momentum in the reference frame, R(q0) H_b / H
    R0 = rotation_entries_compiled(q0[0], q0[1], q0[2], q0[3])
    momentum_ref = np.empty(3)
    for r in range(3):
        momentum_ref[r] = (R0[3 * r] * Hb[0] + R0[3 * r + 1] * Hb[1]
                           + R0[3 * r + 2] * Hb[2]) / H
    u = lam * dt + u0
    psi, cur = np.zeros(K), np.empty(K)
    if K > 1:  # the turn angle, panels halved until two lengths agree
        _turn_angles(u, u0, lam, m, scale[e], e == a, J[e], H, T2, _PANELS[0] * narrowing, psi)
        settled = False
        for panel in _PANELS[1:]:
            _turn_angles(u, u0, lam, m, scale[e], e == a, J[e], H, T2, panel * narrowing, cur)
            settled = True
            for i in range(K):
                settled = settled and abs(cur[i] - psi[i]) <= QUADRATURE_AGREEMENT * (
                    1.0 + abs(cur[i]))
            psi[:] = cur
            if settled:
                break
        if not settled:
            return False
    # T(h) = F R_z(phi - pi/2) R_x(-theta) with F = [f1, e x f1, e], f1 = s_c c, theta the
    # angle of h from e and phi its azimuth about e from f1; conjugated by F, the turns are
    # about e and f1 in the body, and q_T(h0) (x) q_T(h)* = turn_e(phi0 - pi/2)
    # (x) turn_f1(theta - theta0) (x) turn_e(pi/2 - phi)
    k = 3 - e - c  # f2 = e x f1 = s_c (e x c) = +-s_c along the third axis k
    f2_sign = s_c * (1.0 if (c - e) % 3 == 1 else -1.0)
    axis_c, axis_e = np.zeros(3), np.zeros(3)
    axis_c[c], axis_e[e] = 1.0, 1.0
    h = np.empty(3)
    t1, t2, t3, start = np.empty(4), np.empty(4), np.empty(4), np.empty(4)
    theta0, phi0 = 0.0, 0.0
    for i in range(K):
        if i == 0:
            w[0] = w0  # exact at t[0]
        else:
            sn, cn, dn = _ellipj(u[i], m)
            w[i, a], w[i, b], w[i, c] = scale[a] * cn, scale[b] * sn, scale[c] * dn
        for j in range(3):
            h[j] = J[j] * w[i, j] / H
        theta = np.arccos(min(max(h[e], -1.0), 1.0))
        phi = np.arctan2(f2_sign * h[k], s_c * h[c])
        if i == 0:
            theta0, phi0 = theta, phi
            _turn_into(axis_e, phi0 - 0.5 * np.pi, t1)
            _qmul_into(q0, t1, start)
            q[0] = q0
            continue
        _turn_into(axis_c, s_c * (theta - theta0), t1)  # about -c by x: about c by -x
        _turn_into(axis_e, 0.5 * np.pi - phi, t2)
        _qmul_into(t1, t2, t3)  # inner
        _turn_into(momentum_ref, psi[i], t1)  # about the reference-frame momentum
        _qmul_into(t1, start, t2)
        _qmul_into(t2, t3, q[i])
    return True


_carlson_rf = _jit(_carlson_rf_py)
_ellipf = _jit(_ellipf_py)
ellipf_compiled = cast(Callable[[float, float], float], _ellipf)
"""The compiled :func:`_ellipf_py`, ``F(phi | m)``."""
_turn_rate = _jit(_turn_rate_py)
_turn_angles = _jit(_turn_angles_py)
_qmul_into = _jit(_qmul_into_py)
_turn_into = _jit(_turn_into_py)
_motion = cast(Callable[..., bool], _jit(_motion_py))
