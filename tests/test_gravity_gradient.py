"""The gravity-gradient torque of the truth plants (mpc_docking.sim.plant, the kernel of
mpc_docking.sim.truth_kernel) against closed forms.

* the torque for a known attitude: a body turned by ``alpha`` about the orbit normal from
  LVLH feels ``T_z = 3 mu / r^3 (J_x - J_y) sin(alpha) cos(alpha)`` (Wie, *Space Vehicle
  Dynamics and Control*, Eq. 6.39 with ``r_b = r [cos alpha, -sin alpha, 0]``);
* the small-amplitude pitch libration of a gravity-gradient-stabilized body on a circular
  orbit (Hughes, *Spacecraft Attitude Dynamics*, 1986, Sec. 9.2): with the LVLH axes of
  this package (x radial, y along-track, z orbit normal) and the body's principal axes
  along them, the pitch ``theta`` about z obeys

      theta'' = -(3 n^2 / 2) (J_y - J_x) / J_z sin(2 theta)

  so ``omega_p = n sqrt(3 (J_y - J_x) / J_z)`` for small amplitudes.  (In the roll-pitch-yaw
  convention of Hughes, x along-track, y the negative orbit normal, z nadir, this is his
  ``sqrt(3 (J_x - J_z) / J_y) n``.)  For an amplitude ``theta_0`` it is a pendulum in
  ``phi = 2 theta`` of amplitude ``phi_0 = 2 theta_0``: period
  ``T_0 (1 + phi_0^2 / 16 + 11 phi_0^4 / 3072 + O(phi_0^6))`` (the pendulum's series).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from mpc_docking.models.attitude import gravity_gradient_torque, rotation_matrix
from mpc_docking.sim.interface import PlantParameters
from mpc_docking.sim.orbit import circular_orbit_state, lvlh_basis
from mpc_docking.sim.plant import TruthPlant, TruthState, _TruthRhs

FloatArray = NDArray[np.float64]

MU = 398.0e12
A = 7071000.0
N = math.sqrt(MU / A**3)
J_STABLE = (200.0, 400.0, 500.0)
"""Principal inertias, kg m^2, with J_z (orbit normal) > J_y (along-track) > J_x (radial):
the Lagrange region, gravity-gradient stable."""
ZERO3 = np.zeros(3)


def _params(gravity_gradient: bool, inertia: tuple[float, float, float] = J_STABLE,
            ) -> PlantParameters:
    return PlantParameters(
        mu_m3ps2=MU, mass_kg=100.0, inertia_servicer_kgm2=inertia, inertia_target_kgm2=inertia,
        max_thrust_N=1.0, max_torque_Nm=1.0, docking_point_servicer_body_m=(0.0, 0.0, 0.0),
        docking_point_target_body_m=(0.0, 0.0, 0.0), keepout_radius_m=2.0,
        gravity_gradient=gravity_gradient)


def _about_z(angle: float) -> FloatArray:
    return np.asarray(Rotation.from_rotvec([0.0, 0.0, angle]).as_quat(), dtype=float)


@pytest.mark.parametrize("alpha_deg", [-60.0, -10.0, 0.0, 5.0, 30.0, 45.0, 80.0])
def test_torque_of_a_body_turned_about_the_orbit_normal(alpha_deg: float) -> None:
    """The kernel's torque on both bodies (read from Euler's equations at zero rate:
    ``J w_dot = T``) and the vector formula against the closed form; rtol 1e-12: a handful
    of roundings of O(1) factors."""
    alpha = math.radians(alpha_deg)
    J = (1000.0, 2000.0, 1000.0)  # the default scenario's inertias
    p = _params(True, J)
    r_t, v_t = circular_orbit_state(A, MU)
    q = _about_z(alpha)
    y = np.zeros(26)
    y[0:3], y[3:6], y[9:13] = r_t, v_t, q
    delta = 10.0 / A  # the servicer on the same circle, 10 m ahead: turned by delta more
    y[13:16] = A * np.array([math.cos(delta) - 1.0, math.sin(delta), 0.0])
    y[22:26] = _about_z(alpha + delta)
    out = _TruthRhs(p, ZERO3, ZERO3)(0.0, y)
    expected = 3.0 * MU / A**3 * (J[0] - J[1]) * math.sin(alpha) * math.cos(alpha)
    for rates in (out[6:9], out[19:22]):
        torque = np.asarray(J) * rates
        np.testing.assert_allclose(torque[2], expected, rtol=1e-12, atol=1e-18)
        np.testing.assert_allclose(torque[:2], 0.0, atol=1e-18)
    vector = gravity_gradient_torque(rotation_matrix(q).T @ r_t, J, MU)
    np.testing.assert_allclose(vector, [0.0, 0.0, expected], rtol=1e-12, atol=1e-18)
    # off: torque-free
    off = _TruthRhs(_params(False, J), ZERO3, ZERO3)(0.0, y)
    assert np.all(off[6:9] == 0.0) and np.all(off[19:22] == 0.0)


def test_torque_on_the_default_scenario_bodies_is_of_the_issue_size() -> None:
    """The largest torque over attitudes for J = diag(1000, 2000, 1000) at a = 7071 km:
    ``1.5 n^2 (J_max - J_min)`` = 1.69e-3 N m (at 45 deg between the radial and the
    axis pair of the extreme inertias)."""
    J = (1000.0, 2000.0, 1000.0)
    r_t, _ = circular_orbit_state(A, MU)
    rots = Rotation.random(2000, random_state=1)
    r_b = np.einsum("nji,j->ni", rots.as_matrix(), r_t)
    worst = float(np.max(np.linalg.norm(gravity_gradient_torque(r_b, J, MU), axis=1)))
    bound = 1.5 * N**2 * (J[1] - J[0])
    assert worst <= bound * (1.0 + 1e-12)
    assert worst >= 0.99 * bound


def _libration(gravity_gradient: bool, theta0: float, periods: float, dt: float,
               ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Fly both bodies, principal axes along their own LVLH axes turned by ``theta0`` about
    the orbit normal, at the LVLH rate (zero pitch rate), with zero commands; returns the
    times and both pitch angles about each body's own LVLH z."""
    r_t, v_t = circular_orbit_state(A, MU)
    delta = 10.0 / A  # the servicer 10 m ahead on the same circular orbit
    rot = np.array([[math.cos(delta), -math.sin(delta), 0.0],
                    [math.sin(delta), math.cos(delta), 0.0], [0.0, 0.0, 1.0]])
    r_s, v_s = rot @ r_t, rot @ v_t
    w = np.array([0.0, 0.0, N])
    state = TruthState(0.0, r_t, v_t, np.concatenate([w, _about_z(theta0)]), r_s, v_s,
                       np.concatenate([w, _about_z(theta0 + delta)]))
    plant = TruthPlant(_params(gravity_gradient), state)
    omega_p = N * math.sqrt(3.0 * (J_STABLE[1] - J_STABLE[0]) / J_STABLE[2])
    steps = math.ceil(periods * 2.0 * math.pi / omega_p / dt)

    def pitch(r: FloatArray, v: FloatArray, q: FloatArray) -> float:
        R = lvlh_basis(r, v) @ rotation_matrix(q)
        return math.atan2(float(R[1, 0]), float(R[0, 0]))

    ts, th_t, th_s = [0.0], [theta0], [theta0]
    for _ in range(steps):
        s = plant.step(ZERO3, ZERO3, dt).state
        ts.append(s.t)
        th_t.append(pitch(s.r_target_eci, s.v_target_eci, s.x_att_target[3:]))
        th_s.append(pitch(s.r_servicer_eci, s.v_servicer_eci, s.x_att_servicer[3:]))
    return np.array(ts), np.array(th_t), np.array(th_s)


def _frequency(t: FloatArray, theta: FloatArray) -> float:
    """Libration frequency from the zero crossings of a cubic spline through the samples
    (least-squares slope of crossing time against index = half a period), rad/s."""
    roots = CubicSpline(t, theta).roots(extrapolate=False)
    assert roots.size >= 3, roots
    slope = float(np.polyfit(np.arange(roots.size), roots, 1)[0])
    return math.pi / slope


def test_pitch_libration_of_a_gravity_gradient_stabilized_body() -> None:
    """Both bodies librate at the closed-form frequency with its amplitude corrections.

    Error budget (relative, on the frequency), theta_0 = 0.01 rad: the O(phi_0^6) remainder
    of the pendulum period, ~1e-13; the plant's DOP853 at rtol 1e-10 over 568 steps of 20 s
    (phase error well below 1e-9); the zero crossings of the cubic spline, interpolation
    error h^4 |theta''''| / 384 over the slope theta_0 omega_p, ~1e-10 of the period for
    h = 20 s.  Tolerance 1e-8 (measured: 6e-13 for both bodies).  The phi_0^4 term is 5.7e-10
    and the phi_0^2 term 2.5e-5, 2500 times the tolerance: the test sees the amplitude
    dependence.  Without the torque the pitch stays at theta_0 (torque-free spin about a
    principal axis at exactly the LVLH rate)."""
    theta0 = 0.01
    t, th_t, th_s = _libration(True, theta0, periods=2.1, dt=20.0)
    omega_0 = N * math.sqrt(3.0 * (J_STABLE[1] - J_STABLE[0]) / J_STABLE[2])
    phi0 = 2.0 * theta0
    omega_expected = omega_0 / (1.0 + phi0**2 / 16.0 + 11.0 * phi0**4 / 3072.0)
    for theta in (th_t, th_s):
        assert float(np.max(np.abs(theta))) == pytest.approx(theta0, rel=1e-6)
        omega = _frequency(t, theta)
        assert abs(omega / omega_expected - 1.0) < 1e-8, (omega, omega_expected, omega_0)
        assert abs(omega / omega_0 - 1.0) > 2e-5  # the amplitude term is resolved
    t, th_t, th_s = _libration(False, theta0, periods=0.5, dt=60.0)
    np.testing.assert_allclose(th_t, theta0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(th_s, theta0, rtol=0, atol=1e-9)


def test_angular_momentum_changes_by_the_integral_of_the_torque() -> None:
    """The momentum theorem on the default scenario, zero commands for 420 s: each body's
    inertial angular momentum ``R J w`` changes by ``int R T_gg dt`` (0.26 N m s for the
    tumbling target, 0.28 for the servicer: the torque a torque-free prediction leaves out),
    the integral by Simpson's rule on the 2 s step ends.  Tolerance 1e-6 N m s: the rule's
    error is O(h^4) (measured 6.0e-8 at h = 2 s and 3.7e-9 at h = 1 s, the ratio 16 of the
    h^4 regime, so the plant's own error is below 4e-9); torque-free, the momentum would
    not move at all."""
    from scipy.integrate import simpson

    from mpc_docking import load_scenario
    from mpc_docking.models.attitude import angular_momentum_reference
    from mpc_docking.sim.plants import make_plant

    scn = load_scenario(Path(__file__).resolve().parents[1] / "scenarios"
                        / "tumbling_target.toml")
    assert scn.orbit.gravity_gradient
    assert scn.target.body is not None and scn.servicer.body is not None
    mu = scn.orbit.gravitational_parameter_m3ps2
    plant = make_plant(scn, "native")
    bodies = (("r_target_eci", "x_att_target", scn.target.body.inertia_kgm2),
              ("r_servicer_eci", "x_att_servicer", scn.servicer.body.inertia_kgm2))
    h_ref: list[list[FloatArray]] = [[], []]
    torque: list[list[FloatArray]] = [[], []]

    def sample(state: TruthState) -> None:
        for b, (r_name, x_name, J) in enumerate(bodies):
            x = getattr(state, x_name)
            R = rotation_matrix(x[3:])
            h_ref[b].append(angular_momentum_reference(x, J))
            torque[b].append(R @ gravity_gradient_torque(R.T @ getattr(state, r_name), J, mu))

    dt = 2.0
    assert isinstance(plant, TruthPlant)
    sample(plant.state)
    for _ in range(210):
        plant.step(ZERO3, ZERO3, dt)
        sample(plant.state)
    for b, expected_change in ((0, 0.258), (1, 0.284)):
        H, T = np.array(h_ref[b]), np.array(torque[b])
        change = H[-1] - H[0]
        assert float(np.linalg.norm(change)) == pytest.approx(expected_change, abs=1e-3)
        np.testing.assert_allclose(change, simpson(T, dx=dt, axis=0), rtol=0, atol=1e-6)
