"""The thrust held in the servicer's body axes over a control period (issue 29, part 1).

The truth plant (:class:`~mpc_docking.sim.plant.TruthPlant`) turns the commanded LVLH force
into body axes at the start of a period and holds it there while the servicer turns; the
docking model's input matrices (:meth:`~mpc_docking.guidance.docking.DockingLinearizer.
input_matrices`, :func:`~mpc_docking.models.hcw.body_held_input`) integrate that turn along
the model's attitude.  A one-period prediction must then meet the plant to its error budget
(below), where the LVLH-held model is off by ``|w x f| T^2 / (2 M)`` of velocity.

Error budget of one period ``T`` at body rate ``w``, force ``f`` (N), mass ``M``:

* Gauss-Legendre (3 nodes) on the turn's correction (:func:`test_quadrature_converges_at_
  its_order`): ``3e-6 T^2 (w T)^5 |f| / M`` of position, ``5e-7 T (w T)^6 |f| / M`` of
  velocity -- 1e-10 m and 1e-13 m/s at 5 deg/s, 2 s, 5.4 N;
* the model's attitude at the nodes (RK4, 2 substeps of ``h <= T / 2``): a rotation error
  of at most ``2 (w h)^5 / 120`` rad (RK4's phase error per step on a rotation), times the
  impulse ``|f| T / M``: the velocity bound :func:`velocity_bound`, and ``T`` times it for
  the position;
* the plant (DOP853, rtol 1e-10, atol 1e-12 on ~10 m relative states) and the HCW
  linearization of two-body gravity over a period (``3 n^2 rho^2 / r``, 5e-11 m/s^2 at
  10 m): measured together 5e-11 m, 5e-11 m/s on a thrust-free period; :data:`FLOOR` = 1e-9
  (m, m/s) covers them with a margin of 20.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from mpc_docking.api import scenario_with
from mpc_docking.guidance.docking import DockingLinearizer, DockingModel, docking_model
from mpc_docking.models.hcw import (
    BODY_HELD_NODES,
    body_held_input,
    gauss_nodes,
    hcw_discrete_closed_form,
    held_quadrature,
)
from mpc_docking.opt.problem import Scaling
from mpc_docking.opt.scp import Trajectory
from mpc_docking.scenario import Scenario
from mpc_docking.sim.plant import TruthPlant, initial_truth_state, plant_parameters_from_scenario

FloatArray = NDArray[np.float64]
SCENARIO = "scenarios/tumbling_target.toml"
FLOOR = 1e-9
"""Plant tolerance and HCW linearization over one period, m and m/s (module docstring)."""


def velocity_bound(rate_radps: float, period_s: float, force_N: float, mass_kg: float) -> float:
    """The model-attitude term of the budget: ``2 (w T / 2)^5 / 120 |f| T / M``, m/s."""
    return 2.0 * (rate_radps * period_s / 2.0) ** 5 / 120.0 * force_N * period_s / mass_kg


def quadrature_position(rate_radps: float, period_s: float, force_N: float,
                        mass_kg: float) -> float:
    """The rule's position term of the budget, ``3e-6 T^2 (w T)^5 |f| / M`` (m), plus
    :data:`FLOOR`."""
    return 3e-6 * period_s**2 * (rate_radps * period_s) ** 5 * force_N / mass_kg + FLOOR


def servicer_turning(rate_degps: float, axis: FloatArray, frame: str = "inertial") -> Scenario:
    """``tumbling_target`` with the servicer turning at ``rate_degps`` about ``axis`` (body),
    a 10 N box (no clipping) and a drift."""
    w = np.asarray(axis, dtype=float)
    w = w / np.linalg.norm(w) * math.radians(rate_degps)
    return scenario_with(SCENARIO, attitude_frame=frame, dispersions=None,
                         orbit={"gravity_gradient": False},  # the model's torque-free plant
                         servicer={"max_thrust_N": 10.0, "rate_body_radps": list(w),
                                   "velocity_lvlh_mps": [0.01, 0.02, -0.01]})


def one_period(scenario: Scenario, period_s: float, force_lvlh: FloatArray,
               torque_body: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(body-held prediction, LVLH-held prediction, plant)`` of the relative state after
    one period from the scenario's start (LVLH, m and m/s)."""
    model = docking_model(scenario)
    t = np.array([0.0, period_s])
    lin = DockingLinearizer(model, t, model.predict_target(t), Scaling())
    traj = lin.project(Trajectory(x=np.vstack([model.x0, model.x0]), v=force_lvlh[None, :],
                                  m=torque_body[None, :]))
    Bd = lin.input_matrices(traj)[0][0]
    x_body = lin.Ad[0] @ model.x0 + Bd @ force_lvlh
    x_lvlh = lin.Ad[0] @ model.x0 + lin.Bd_lvlh[0] @ force_lvlh
    plant = TruthPlant(plant_parameters_from_scenario(scenario), initial_truth_state(scenario))
    step = plant.step(force_lvlh, torque_body, period_s)
    assert not step.clipped
    return x_body, x_lvlh, step.relative


def test_one_period_at_5_degps_meets_the_plant() -> None:
    """At 5 deg/s, 2 s, 5.4 N: the body-held model within its budget (measured 4e-10 m,
    3e-10 m/s), the LVLH-held one off by ``|w x f| T^2 / (2M)`` (6e-3 m/s)."""
    rate, T = math.radians(5.0), 2.0
    f, m = np.array([3.0, -4.0, 2.0]), np.array([0.5, -0.3, 0.8])
    sc = servicer_turning(5.0, np.array([0.3, 1.0, -0.5]))
    x_body, x_lvlh, x_plant = one_period(sc, T, f, m)
    bound_v = velocity_bound(rate, T, float(np.linalg.norm(f)), sc.servicer.mass_kg) + FLOOR
    err = x_body - x_plant
    assert np.max(np.abs(err[3:])) <= bound_v
    assert np.max(np.abs(err[:3])) <= bound_v * T + quadrature_position(rate, T, 5.4, 100.0)
    # the old model: the velocity error of a force turning at w for T, |w x f| T^2 / (2 M)
    # to first order in w T (the torque changes w by 1e-3 of itself over the period)
    w_lvlh = docking_model(sc).xa0_servicer[:3]  # body = LVLH at t = 0 (identity attitude)
    expected = np.linalg.norm(np.cross(w_lvlh, f)) * T**2 / (2.0 * sc.servicer.mass_kg)
    old = float(np.linalg.norm((x_lvlh - x_plant)[3:]))
    assert old == pytest.approx(expected, rel=0.05)
    assert old > 1e5 * bound_v


@settings(max_examples=25)
@given(rate=st.floats(0.0, 5.0), axis=st.tuples(*[st.floats(-1.0, 1.0)] * 3),
       period=st.floats(0.5, 4.0), force=st.tuples(*[st.floats(-5.0, 5.0)] * 3),
       torque=st.tuples(*[st.floats(-1.0, 1.0)] * 3),
       frame=st.sampled_from(["inertial", "inertial", "lvlh"]))
def test_one_period_property(rate: float, axis: tuple[float, float, float], period: float,
                             force: tuple[float, float, float],
                             torque: tuple[float, float, float], frame: str) -> None:
    """Any rate (0-5 deg/s), axis, period (0.5-4 s), force and torque: the body-held
    prediction within the budget.  The paper's ``attitude_frame = "lvlh"`` model treats
    LVLH as inertial for attitude (off the plant by the orbit rate n = 1e-3 rad/s), so
    there the LVLH-held model is the reference's error: its bound adds ``n |f| T^2 / M``."""
    a = np.asarray(axis, dtype=float)
    if np.linalg.norm(a) < 1e-3:
        a = np.array([0.0, 0.0, 1.0])
    sc = servicer_turning(rate, a, frame)
    f, m = np.asarray(force, dtype=float), np.asarray(torque, dtype=float)
    x_body, _, x_plant = one_period(sc, period, f, m)
    fn, M = float(np.linalg.norm(f)), sc.servicer.mass_kg
    w = math.radians(rate) + float(np.linalg.norm(m)) / 1000.0 * period  # torque: the rate grows
    bound_v = velocity_bound(w, period, fn, M) + FLOOR
    if frame == "lvlh":
        bound_v += sc.orbit.mean_motion_radps * fn * period**2 / M
    err = x_body - x_plant
    assert np.max(np.abs(err[3:])) <= bound_v
    assert np.max(np.abs(err[:3])) <= bound_v * period + quadrature_position(w, period, fn, M)


def test_no_turn_gives_the_lvlh_matrices_bit_for_bit() -> None:
    """A body that does not turn: :func:`body_held_input` is the ZOH matrix exactly."""
    dts = np.array([0.5, 2.0, 7.0])
    Bd = hcw_discrete_closed_form(1.06e-3, 100.0, dts)[1]
    turn = np.broadcast_to(np.eye(3), (3, BODY_HELD_NODES, 3, 3)).copy()
    quad = held_quadrature(1.06e-3, 100.0, dts)
    assert np.array_equal(body_held_input(Bd, turn, quad), Bd)


def test_quadrature_converges_at_its_order() -> None:
    """A constant-rate turn about LVLH z: 3 nodes against 8 (exact to rounding here) agree
    to the 3-point rule's remainder ``T^7 (3!)^4 / (7 (6!)^3) max|f^(6)|`` (4.96e-7 T^7),
    with ``f^(6)`` of the position rows ``(T - tau) (R - I) / M`` bounded by
    ``(T w^6 + 6 w^5) / M`` (Leibniz; ``Phi``'s velocity-to-position block ~ ``(T - tau) I``)
    and of the velocity rows by ``w^6 / M``; a margin of 1.5 for the O(n T) terms of
    ``Phi`` and the bound's ``max`` (measured at 1.03 of it for the position rows)."""
    n, M, w = 1.06e-3, 100.0, math.radians(5.0)
    dts = np.array([1.0, 2.0, 4.0])
    Bd = hcw_discrete_closed_form(n, M, dts)[1]

    def turns(p: int) -> FloatArray:
        tau = gauss_nodes(dts, p)[0]
        c, s = np.cos(w * tau), np.sin(w * tau)
        R = np.zeros((*tau.shape, 3, 3))
        R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1] = c, -s, s, c
        R[..., 2, 2] = 1.0
        return R

    b3 = body_held_input(Bd, turns(3), held_quadrature(n, M, dts, 3))
    b8 = body_held_input(Bd, turns(8), held_quadrature(n, M, dts, 8))
    remainder = 1296.0 / (7.0 * 720.0**3) * dts**7 / M
    err_pos = np.max(np.abs(b3 - b8)[:, :3], axis=(1, 2))
    err_vel = np.max(np.abs(b3 - b8)[:, 3:], axis=(1, 2))
    assert np.all(err_pos <= 1.5 * remainder * (dts * w**6 + 6.0 * w**5))
    assert np.all(err_vel <= 1.5 * remainder * w**6 + 1e-18)
    # and the correction itself is O(w T) of the ZOH matrix (what the rule integrates)
    correction = np.max(np.abs(b8 - Bd), axis=(1, 2))
    assert np.all(correction > 0.1 * w * dts * np.max(np.abs(Bd), axis=(1, 2)))


def test_lvlh_held_model_keeps_the_zoh_matrices() -> None:
    """``thrust_held_in_body = False``: the LVLH-held matrices, whatever the attitude."""
    sc = servicer_turning(5.0, np.array([0.0, 1.0, 0.0]))
    model: DockingModel = docking_model(sc)
    from dataclasses import replace
    model = replace(model, thrust_held_in_body=False)
    t = np.array([0.0, 2.0])
    lin = DockingLinearizer(model, t, model.predict_target(t), Scaling())
    traj = lin.project(Trajectory(x=np.vstack([model.x0, model.x0]), v=np.ones((1, 3)),
                                  m=np.zeros((1, 3))))
    assert lin.input_matrices(traj)[0] is lin.Bd_lvlh


def test_input_jacobian_matches_finite_differences() -> None:
    """``d(Bd_k v_k)/d[xa_k, m_k]`` (the subproblem's coupling of the translation to the
    attitude) against central differences, step 1e-6: their error ``h^2 |f'''|`` ~ 1e-12
    of entries ~0.1; tolerance 1e-8 relative to the largest entry."""
    w = [0.02, 0.06, -0.04]
    q = np.array([0.1, 0.2, -0.3, 0.927])
    sc = scenario_with(SCENARIO, dispersions=None,
                       servicer={"rate_body_radps": w, "quaternion": list(q / np.linalg.norm(q))})
    model = docking_model(sc)
    t = np.array([10.0, 12.0, 14.5, 17.0])
    lin = DockingLinearizer(model, t, model.predict_target(t), Scaling())
    rng = np.random.default_rng(1)
    traj = lin.project(Trajectory(x=np.zeros((4, 6)), v=rng.normal(size=(3, 3)),
                                  m=rng.normal(size=(3, 3)) * 0.5))
    assert traj.xa is not None and traj.m is not None
    J = lin.input_jacobian(traj)
    assert J is not None

    def impulse(xa: FloatArray, m: FloatArray) -> FloatArray:
        from dataclasses import replace
        out: FloatArray = np.einsum("kij,kj->ki",
                                    lin.input_matrices(replace(traj, xa=xa, m=m))[0], traj.v)
        return out

    h, fd = 1e-6, np.zeros_like(J)
    for c in range(10):
        xa_p, xa_m, m_p, m_m = traj.xa.copy(), traj.xa.copy(), traj.m.copy(), traj.m.copy()
        if c < 7:
            xa_p[:-1, c] += h
            xa_m[:-1, c] -= h
        else:
            m_p[:, c - 7] += h
            m_m[:, c - 7] -= h
        fd[:, :, c] = (impulse(xa_p, m_p) - impulse(xa_m, m_m)) / (2 * h)
    assert np.max(np.abs(J - fd)) <= 1e-8 * np.max(np.abs(J))


@pytest.mark.parametrize("rate_degps", [
    pytest.param(1.0, marks=pytest.mark.slow), pytest.param(3.0, marks=pytest.mark.slow), 5.0])
def test_capture_velocity_error_does_not_grow_with_the_tumble(rate_degps: float) -> None:
    """The default scenario with its target's tumble scaled to 1, 3, 5 deg/s (synchronized,
    perfect navigation): with the LVLH-held model the capture velocity error was 1.0e-5,
    6.2e-5, 1.4e-4 m/s (a w T^2 / 2 of the co-rotation's acceleration); with the body-held
    thrust 2.5e-9, 1.9e-9, 2.3e-9 m/s.  Bound: 1e-7 m/s, 1e-4 of the tolerance and 1400 times
    below the old 5 deg/s figure (what remains is the plant's tolerance and the last
    real-time iteration's convergence)."""
    from mpc_docking.api import fly

    w0 = np.array([0.0, 0.0349, 0.017453])
    w = w0 / np.linalg.norm(w0) * math.radians(rate_degps)
    for gravity_gradient in (False, True):
        sc = scenario_with(SCENARIO, target={"rate_body_radps": list(w)}, dispersions=None,
                           orbit={"gravity_gradient": gravity_gradient})
        result = fly(sc)
        assert result.status == "docked", result.reason
        capture = result.to_dict()["capture"]
        # with the plant's gravity-gradient torque, which the torque-free model does not
        # know: |T| <= 1.7e-3 N m on J >= 1000 kg m^2 turns the servicer's rate by up to
        # 3.4e-6 rad/s over the last 2 s period, 3.4e-6 m/s at its 1.01 m port: 1e-5 m/s
        # bounds it three times over (1 % of the tolerance)
        bound = 1e-5 if gravity_gradient else 1e-7
        assert capture["velocity_mps"]["value"] < bound, (gravity_gradient, capture)
        assert capture["position_m"]["value"] < 1e-4


@pytest.mark.parametrize("rate_degps", [1.0, 3.0, 5.0])
def test_projected_translation_is_what_the_controls_fly(rate_degps: float) -> None:
    """The SCP's projection (:meth:`DockingLinearizer.project`) rolls the translation out
    under the body-held thrust along the rolled-out attitude, so a candidate's ``x`` is the
    controls' response: against the continuous re-simulation (``resimulate``, DOP853) over
    20 intervals of 2 s with random thrust (5 N) and torques (0.5 N m).  (Before, ``x`` was
    the subproblem's, linear in the attitude's step: the synchronized seed plan missed its
    docking point by 3.2e-5 m in re-simulation while its merit saw none of it.)

    Bound: the model attitude's RK4 error, ``velocity_bound`` per interval at the largest
    rate the torques can reach, grows linearly with the intervals (a phase error) and
    turns each later impulse; the position error at node ``k`` sums those velocity errors
    over the time left, plus :data:`FLOOR` per interval.  Measured: 3.7e-10, 1.0e-8,
    2.0e-7 m at 1, 3, 5 deg/s (LVLH-held: 0.1-0.4 m)."""
    from mpc_docking.guidance.verify import resimulate

    w = np.array([0.3, 1.0, -0.5])
    w = w / np.linalg.norm(w) * math.radians(rate_degps)
    sc = scenario_with(SCENARIO, dispersions=None, orbit={"gravity_gradient": False},
                       servicer={"max_thrust_N": 10.0, "rate_body_radps": list(w)})
    model = docking_model(sc)
    n, T = 20, 2.0
    t = np.linspace(0.0, n * T, n + 1)
    lin = DockingLinearizer(model, t, model.predict_target(np.array([0.0, t[-1]])), Scaling())
    rng = np.random.default_rng(3)
    v, m = rng.uniform(-5.0, 5.0, (n, 3)), rng.uniform(-0.5, 0.5, (n, 3))
    traj = lin.project(Trajectory(x=np.zeros((n + 1, 6)), v=v, m=m))
    resim = resimulate(model, t, v, m)
    nodes = np.searchsorted(resim.t, t)
    assert np.allclose(resim.t[nodes], t, rtol=0.0, atol=1e-12)
    err = np.abs(resim.x[nodes] - traj.x)
    w_max = np.linalg.norm(w) + 0.5 * math.sqrt(3) / float(np.min(model.inertia_servicer)) * t[-1]
    force = 5.0 * math.sqrt(3)
    dv = np.array([(k + 1) * velocity_bound(w_max, T, force, model.mass_kg) for k in range(n)])
    for k in range(1, n + 1):
        position = float(np.sum(dv[:k] * (t[k] - t[:k]))) + k * FLOOR
        velocity = float(np.sum(dv[:k])) + k * FLOOR
        assert np.max(err[k, :3]) <= position, (k, err[k, :3], position)
        assert np.max(err[k, 3:]) <= velocity, (k, err[k, 3:], velocity)
