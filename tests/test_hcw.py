"""HCW relative translation: exact ZOH discretization against independent references.

References: the closed-form Clohessy-Wiltshire state-transition matrix; python-control's ZOH
discretization; scipy's DOP853 integration of the continuous equations typed out from
Michael et al. (2013), Eq. (1); the semigroup property of a state-transition matrix; and the
textbook no-drift condition y_dot0 = -2 n x0 (periodic relative orbit).
"""

from __future__ import annotations

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from mpc_docking.models.hcw import (
    continuous_matrices,
    cw_state_transition,
    discretize_zoh,
    hcw_discrete,
    mean_motion,
)

FloatArray = NDArray[np.float64]

# Michael et al. (2013), Table 1.
A_M, GM, MASS = 7_071_000.0, 398.0e12, 100.0
N_MOTION = mean_motion(A_M, GM)
PERIOD = 2.0 * np.pi / N_MOTION

# Rounding-level agreement of two exact formulas in double precision.  Entries of Phi mix
# units (1, s, 1/s, and secular n t terms), so errors are measured on the nondimensional
# matrix S^-1 Phi S with S = diag(1, 1, 1, n, n, n) (velocities in units of n * 1 m), where
# all entries are O(1..n t).  Closed-form formulas agree to a few ulps times the largest
# secular term; EXACT_RTOL = 1e-12 leaves a margin of ~1000 ulps while any sign or factor
# error in one entry is O(1).
EXACT_RTOL = 1e-12
EPS = float(np.finfo(float).eps)


def expm_rtol(*dts: float, growth: float = 1.0) -> float:
    """Relative error bound of ZOH matrices computed by ``expm`` of the augmented system.

    scipy's expm (Pade with scaling and squaring, Al-Mohy & Higham 2009) has a forward error
    of a few ulps times ``||M dt||_1`` for this non-normal M: every squaring roughly doubles the
    error already there, and the number of squarings grows like log2 ||M dt||.  The HCW
    augmented matrix has ``||M||_1 ~ 1 + 2 n`` (the position-velocity identity block), so at
    dt = 1e4 s the bound is ~1e4 eps ~ 2e-12 (measured: 1.1e-12 at t1 + t2 = 19 331 s, which a
    fixed 1e-12 rejected).  ``growth`` is the amplification of a product's rounding, the
    ratio of max(|A| |B|) to max(|A B|); 16 ulps of headroom per factor.  A wrong sign or
    factor is an O(1) error, still 1e9 times this bound.
    """
    norm = float(np.abs(continuous_matrices(N_MOTION, MASS)[0]).sum(axis=0).max())
    return max(EXACT_RTOL, 16.0 * EPS * growth * sum(1.0 + norm * dt for dt in dts))


S_SCALE = np.array([1.0, 1.0, 1.0, N_MOTION, N_MOTION, N_MOTION])


def _nondim(M: FloatArray) -> FloatArray:
    """S^-1 M S for a 6x6 matrix, S^-1 M for a 6x3 input matrix."""
    result: FloatArray = M / S_SCALE[:, None]
    if M.shape[1] == 6:
        result = result * S_SCALE[None, :]
    return result


def _rel_err(M: FloatArray, ref: FloatArray) -> float:
    return float(np.max(np.abs(_nondim(M) - _nondim(ref))) / np.max(np.abs(_nondim(ref))))


def _paper_rhs(x: FloatArray, v: FloatArray, n: float, mass: float) -> FloatArray:
    """Michael et al. (2013) Eq. (1), typed out literally (independent of continuous_matrices)."""
    px, _py, pz, vx, vy, vz = x
    return np.array([
        vx,
        vy,
        vz,
        2.0 * n * vy + 3.0 * n**2 * px + v[0] / mass,
        -2.0 * n * vx + v[1] / mass,
        -(n**2) * pz + v[2] / mass,
    ])


def test_mean_motion_michael_table1() -> None:
    # n = sqrt(GM / a^3) with a = 7071000 m, GM = 398e12 (Michael et al. Table 1).
    assert N_MOTION == pytest.approx(np.sqrt(398e12 / 7071000.0**3), rel=1e-15)
    assert N_MOTION == pytest.approx(1.0610119618633567e-3, rel=1e-15)


def test_continuous_matrices_equal_paper_equations() -> None:
    A, B = continuous_matrices(N_MOTION, MASS)
    rng = np.random.default_rng(0)
    for _ in range(5):
        x, v = rng.normal(size=6), rng.normal(size=3)
        np.testing.assert_allclose(A @ x + B @ v, _paper_rhs(x, v, N_MOTION, MASS),
                                   rtol=1e-14, atol=1e-18)  # same arithmetic, rounding only


@pytest.mark.parametrize("dt", [0.1, 2.0, 60.0, 420.0, 1000.0, PERIOD, 2.5 * PERIOD])
def test_zoh_state_matrix_equals_closed_form_stm(dt: float) -> None:
    Ad, _ = hcw_discrete(N_MOTION, MASS, dt)
    Phi = cw_state_transition(N_MOTION, dt)
    assert _rel_err(Ad, Phi) < expm_rtol(dt)


def test_stm_is_identity_at_zero() -> None:
    np.testing.assert_array_equal(cw_state_transition(N_MOTION, 0.0), np.eye(6))


@pytest.mark.parametrize("dt", [0.5, 2.0, 20.0, 420.0, 3000.0])
def test_zoh_equals_python_control_c2d(dt: float) -> None:
    A, B = continuous_matrices(N_MOTION, MASS)
    sysd = control.c2d(control.ss(A, B, np.eye(6), np.zeros((6, 3))), dt, method="zoh")
    Ad, Bd = hcw_discrete(N_MOTION, MASS, dt)
    # python-control's c2d uses the same expm: both carry the bound's error
    assert _rel_err(Ad, np.asarray(sysd.A)) < 2.0 * expm_rtol(dt)
    assert _rel_err(Bd, np.asarray(sysd.B)) < 2.0 * expm_rtol(dt)


def test_zoh_input_matrix_equals_integral_of_stm() -> None:
    # Bd = int_0^dt Phi(s) ds B: Gauss-Legendre with 20 nodes is exact to rounding for this
    # smooth (trigonometric, n dt << 1) integrand.
    dt = 420.0
    _, B = continuous_matrices(N_MOTION, MASS)
    nodes, weights = np.polynomial.legendre.leggauss(20)
    s = 0.5 * dt * (nodes + 1.0)
    integral = sum(0.5 * dt * w * cw_state_transition(N_MOTION, si) for si, w in zip(s, weights,
                                                                                    strict=True))
    _, Bd = hcw_discrete(N_MOTION, MASS, dt)
    assert _rel_err(Bd, integral @ B) < expm_rtol(dt)


def test_piecewise_constant_thrust_matches_direct_integration() -> None:
    """N = 210 ZOH steps of 2 s (the paper's grid over 420 s) versus DOP853 interval by interval.

    Tolerance 1e-10 m on position (1e-12 m/s on velocity): DOP853 at rtol = 1e-12 on states
    of ~10-100 m accumulates a global error of ~1e-12 relative; the ZOH recursion is exact to
    rounding (~1e-15 relative per step).  A wrong Bd (e.g. dt B/M or a missing dt^2/2 term)
    gives errors of centimetres to metres.
    """
    n_steps, dt = 210, 2.0
    Ad, Bd = hcw_discrete(N_MOTION, MASS, dt)
    rng = np.random.default_rng(2013)
    thrust = rng.uniform(-0.1, 0.1, size=(n_steps, 3))  # |v|_inf <= vmax = 0.1 N (Table 1)
    x_zoh = np.array([0.0, -10.0, 0.0, 0.01, -0.02, 0.005])  # rho0 of Sec. 4 plus a drift
    x_ivp = x_zoh.copy()
    pos_err = vel_err = 0.0
    for k in range(n_steps):
        x_zoh = Ad @ x_zoh + Bd @ thrust[k]
        sol = solve_ivp(
            lambda _t, x, v=thrust[k]: _paper_rhs(x, v, N_MOTION, MASS),
            (k * dt, (k + 1) * dt), x_ivp, method="DOP853", rtol=1e-12, atol=1e-15,
        )
        x_ivp = sol.y[:, -1]
        pos_err = max(pos_err, float(np.max(np.abs(x_zoh[:3] - x_ivp[:3]))))
        vel_err = max(vel_err, float(np.max(np.abs(x_zoh[3:] - x_ivp[3:]))))
    assert np.linalg.norm(x_zoh[:3] - [0.0, -10.0, 0.0]) > 1.0  # the thrust did move it
    assert pos_err < 1e-10
    assert vel_err < 1e-12


def test_discretize_zoh_generic_double_integrator() -> None:
    # x = [p, v], p_dd = u: Ad = [[1, dt], [0, 1]], Bd = [dt^2/2, dt] (exact).
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    Ad, Bd = discretize_zoh(A, B, 3.0)
    np.testing.assert_allclose(Ad, [[1.0, 3.0], [0.0, 1.0]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(Bd, [[4.5], [3.0]], rtol=1e-15, atol=0)


@pytest.mark.parametrize("x0, z0, xd0, zd0", [(10.0, 0.0, 0.0, 0.0), (-60.0, 20.0, 0.005, -0.01)])
def test_no_drift_condition_gives_periodic_orbit(x0: float, z0: float, xd0: float,
                                                 zd0: float) -> None:
    # Textbook HCW result: y_dot0 = -2 n x0 removes the secular drift, so the relative orbit
    # is periodic with the orbital period.  Checks the signs of the Coriolis terms physically.
    state = np.array([x0, -40.0, z0, xd0, -2.0 * N_MOTION * x0, zd0])
    for Phi in (cw_state_transition(N_MOTION, PERIOD), hcw_discrete(N_MOTION, MASS, PERIOD)[0]):
        np.testing.assert_allclose(Phi @ state, state, rtol=0, atol=1e-10 * np.abs(state).max())
    # ... and without it the along-track drift per orbit is -6 pi (2 x0 + y_dot0 / n) = -12 pi x0.
    state[4] = 0.0
    for Phi in (cw_state_transition(N_MOTION, PERIOD), hcw_discrete(N_MOTION, MASS, PERIOD)[0]):
        drift = (Phi @ state)[1] - state[1]
        assert drift == pytest.approx(-12.0 * np.pi * x0, rel=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    t1=st.floats(0.0, 2.0 * PERIOD, allow_nan=False),
    t2=st.floats(0.0, 2.0 * PERIOD, allow_nan=False),
)
def test_stm_semigroup(t1: float, t2: float) -> None:
    """Phi(t1 + t2) = Phi(t1) Phi(t2) for the closed form and for the ZOH state matrix.

    Tolerances from the error analysis, relative to the largest nondimensional entry of
    Phi(t1 + t2): the product of two closed forms carries a few ulps times the growth
    max(|Phi1| |Phi2|) / max(|Phi1 Phi2|) (cancellation of the secular 6 n t terms) and the
    rounding of the arguments n t; the product of two expm results carries
    :func:`expm_rtol` of both steps times the same growth.
    """
    lhs = cw_state_transition(N_MOTION, t1 + t2)
    P1, P2 = cw_state_transition(N_MOTION, t1), cw_state_transition(N_MOTION, t2)
    growth = float(np.max(np.abs(_nondim(P1)) @ np.abs(_nondim(P2)))
                   / np.max(np.abs(_nondim(lhs))))
    closed_tol = max(EXACT_RTOL, 64.0 * EPS * growth * (1.0 + N_MOTION * (t1 + t2)))
    assert _rel_err(P1 @ P2, lhs) < closed_tol
    Ad = hcw_discrete(N_MOTION, MASS, t1)[0] @ hcw_discrete(N_MOTION, MASS, t2)[0]
    assert _rel_err(Ad, lhs) < closed_tol + expm_rtol(t1, t2, growth=growth)


def test_stm_semigroup_regression_example() -> None:
    """The example hypothesis found against the former fixed 1e-12 (error 1.1055e-12)."""
    test_stm_semigroup.hypothesis.inner_test(9665.0, 9666.5)  # type: ignore[attr-defined]


@settings(max_examples=60, deadline=None)
@given(st.floats(min_value=0.0, max_value=6000.0))
def test_closed_form_zoh_equals_matrix_exponential(dt: float) -> None:
    """The vectorized closed-form ZOH matrices equal expm of the augmented system.

    Tolerance: 1e-12 on the dimensionless S^-1 Ad S and on Bd relative to its largest
    entry; the closed form avoids 1 - cos and x - sin x cancellation (series below 0.1 rad),
    so it stays exact down to dt = 0 (checked at 1e-6 s by the same property).
    """
    from mpc_docking.models.hcw import hcw_discrete_closed_form

    n, mass = N_MOTION, MASS
    Ad, Bd = hcw_discrete_closed_form(n, mass, np.array([dt, 1e-6]))
    S = np.diag(S_SCALE)
    Si = np.diag(1.0 / S_SCALE)
    for k, step in enumerate((dt, 1e-6)):
        A_ref, B_ref = hcw_discrete(n, mass, step)
        tol = expm_rtol(step) * (1.0 + n * step)  # entries grow like 6 n t
        np.testing.assert_allclose(Si @ Ad[k] @ S, Si @ A_ref @ S, atol=tol)
        scale = max(float(np.max(np.abs(B_ref))), 1e-300)
        np.testing.assert_allclose(Bd[k] / scale, B_ref / scale, atol=tol)
