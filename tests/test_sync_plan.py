"""Synchronized capture planning (mpc_docking.guidance.synchronized) and its NLP cross-check.

Quick tier: the guess's construction (the synchronized attitude is synchronized at every
instant, the blend ends on it with the target's rate, the tracking torques stay in the box
and follow the path), the normalized synchronization rows of the linearizer against the
NLP's numpy violations.  Slow tier: the multi-start's optimum against IPOPT's best of
several starts on the same discretization, on the seed and on dispersed targets drawn by
a seeded generator (triaxial inertia, faster tumbles) the code was not developed on.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from mpc_docking import load_scenario
from mpc_docking.guidance.docking import DockingLinearizer, DockingModel, docking_model
from mpc_docking.guidance.synchronized import (
    SYNC_SCALING,
    SyncStart,
    synchronized_attitude_path,
    synchronized_guess,
    synchronized_guesses,
    synchronized_starts,
    tracking_torques,
)
from mpc_docking.models.attitude import rotation_matrix
from mpc_docking.opt.scp import Trajectory
from mpc_docking.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]
SEED = ROOT / "scenarios" / "tumbling_target.toml"
TF = 420.0
GAP_LIMIT = 5e-3
"""The multi-start's synchronized optimum may exceed IPOPT's best local optimum (of the
starts below, and IPOPT refining our plan) by at most 0.5 % -- the planner's P1 limit; the
measured gaps: +0.2 % on the seed (the finishing SCP's relative-decrease test 1e-4 stops
on a slow tail), < 0.01 % on the triaxial case."""


@pytest.fixture(scope="module")
def seed() -> Scenario:
    return load_scenario(SEED)


def unit(v: np.ndarray) -> np.ndarray:
    out: np.ndarray = v / np.linalg.norm(v)
    return out


vectors = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).map(np.array).filter(
    lambda v: np.linalg.norm(v) > 0.1)


def test_unwrapping_keeps_the_path_continuous_and_the_directions_differ(
        seed: Scenario) -> None:
    model = docking_model(seed)
    t = np.linspace(0.0, TF, 61)
    target = model.predict_target(t)
    q0 = model.xa0_servicer[3:]
    paths = {s: synchronized_attitude_path(t, q0, target, model, s)
             for s in (SyncStart(False), SyncStart(True))}
    for q, _w in paths.values():
        steps = (Rotation.from_quat(q[:-1]).inv() * Rotation.from_quat(q[1:])).magnitude()
        # a node step is bounded by the target's turn plus the blend's (< 1 rad per 7 s)
        assert np.max(steps) < 0.5
    # the two directions end on the same attitude, after different turns
    qa, qb = (paths[s][0] for s in paths)
    assert abs(abs(qa[-1] @ qb[-1]) - 1.0) < 1e-9
    assert np.max(np.abs(np.abs(np.einsum("ij,ij->i", qa, qb)) - 1.0)) > 1e-2


@pytest.mark.parametrize("long_way", [False, True])
def test_path_ends_mated_with_the_target_rate(seed: Scenario, long_way: bool) -> None:
    model = docking_model(seed)
    t = np.linspace(0.0, TF, 31)
    target = model.predict_target(t)
    q, w = synchronized_attitude_path(t, model.xa0_servicer[3:], target, model,
                                      SyncStart(long_way))
    R_S, R_T = rotation_matrix(q[-1]), rotation_matrix(target.quaternion[-1])
    port_s, port_t = (b.port for b in (seed.servicer.body, seed.target.body))
    # the port frames mated: axes opposed, clocking aligned (no roll offset in the seed)
    np.testing.assert_allclose(R_S @ port_s.axis_body, -R_T @ port_t.axis_body, atol=1e-9)
    np.testing.assert_allclose(R_S @ port_s.up_body, R_T @ port_t.up_body, atol=1e-9)
    # rate from central differences over 2 ms: error O(h^2 |w|^3) ~ 1e-10 rad/s
    np.testing.assert_allclose(R_S @ w[-1], R_T @ target.rate_body[-1], atol=1e-8)
    np.testing.assert_allclose(w[0], 0.0, atol=1e-8)  # smoothstep: starts from rest


def test_tracking_torques_stay_in_the_box_and_follow_the_path(seed: Scenario) -> None:
    model = docking_model(seed)
    t = np.linspace(0.0, TF, 31)
    target = model.predict_target(t)
    starts = synchronized_starts()
    paths = [synchronized_attitude_path(t, model.xa0_servicer[3:], target, model, s)
             for s in starts]
    q = np.stack([p[0] for p in paths])
    w = np.stack([p[1] for p in paths])
    m, xa = tracking_torques(model.xa0_servicer, q, w, np.diff(t), model.inertia_servicer,
                             model.max_torque_Nm)
    assert np.max(np.abs(m)) <= model.max_torque_Nm
    # batched == one by one
    m1, xa1 = tracking_torques(model.xa0_servicer, q[1], w[1], np.diff(t),
                               model.inertia_servicer, model.max_torque_Nm)
    np.testing.assert_allclose(m1, m[1], atol=1e-12)
    np.testing.assert_allclose(xa1, xa[1], atol=1e-12)
    # the rollout ends near the synchronized attitude: within 0.1 rad and 0.1 of the rate
    for i in range(len(starts)):
        ang = (Rotation.from_quat(xa[i, -1, 3:]).inv() * Rotation.from_quat(q[i, -1])).magnitude()
        assert ang < 0.1
        assert np.linalg.norm(xa[i, -1, :3] - w[i, -1]) < 0.1 * np.linalg.norm(w[i, -1])


def test_linearizer_sync_rows_match_the_nlp_violations(seed: Scenario) -> None:
    """The linearizer's synchronized residuals and the NLP's numpy violations are the same
    functions (independently written), also for a quaternion off the unit sphere."""
    pytest.importorskip("casadi")
    from mpc_docking.guidance.nlp import docking_violation

    model = docking_model(seed)
    N = 20
    t = np.linspace(0.0, TF, N + 1)
    guess = synchronized_guess(model, t, model.x0, model.xa0_servicer,
                               model.predict_target(t), SyncStart(False))
    assert guess.xa is not None
    xa = guess.xa.copy()
    xa[-1, 3:] *= 1.0 + 1e-3  # |q|^2 = 1.002: the attitude is that of q / |q|
    traj = replace(guess, xa=xa)
    lin = DockingLinearizer(model, t, model.predict_target(np.array([0.0, TF])), SYNC_SCALING,
                            synchronized=True)
    r = lin.terminal_residual(traj)
    v = docking_violation(model, N, TF, traj, synchronized=True)
    assert v.terminal_axis == pytest.approx(np.max(np.abs(r[6:9])), rel=1e-9, abs=1e-14)
    assert v.terminal_rate == pytest.approx(np.max(np.abs(r[9:])), rel=1e-9, abs=1e-14)
    # a rescaled quaternion: the same rates (normalized attitude), the attitude error
    # scaled with |q| (E q is linear: zero exactly on the line through q*)
    xa2 = xa.copy()
    scale = float(np.linalg.norm(xa2[-1, 3:]))
    xa2[-1, 3:] /= scale
    r2 = lin.terminal_residual(replace(traj, xa=xa2))
    np.testing.assert_allclose(r2[9:], r[9:], atol=1e-12)
    np.testing.assert_allclose(r2[6:9] * scale, r[6:9], atol=1e-12)


def test_sync_jacobian_matches_finite_differences(seed: Scenario) -> None:
    model = docking_model(seed)
    t = np.linspace(0.0, TF, 11)
    lin = DockingLinearizer(model, t, model.predict_target(np.array([0.0, TF])), SYNC_SCALING,
                            synchronized=True)
    rng = np.random.default_rng(3)
    xa = np.r_[rng.normal(0.0, 0.03, 3), unit(rng.normal(size=4)) * 1.01]
    _values, jac = lin._terminal(xa)
    h = 1e-7
    fd = np.stack([(lin._terminal(xa + h * e)[0] - lin._terminal(xa - h * e)[0]) / (2 * h)
                   for e in np.eye(7)], axis=1)
    np.testing.assert_allclose(jac, fd, atol=1e-7)


# ------------------------------------------------------------------------------------------
# slow: the multi-start's optimum against IPOPT


def dispersed(base: Scenario, seed: int) -> Scenario:
    """A target drawn by a seeded generator: triaxial inertia (each moment x U(0.7, 1.4)),
    body rate scaled by U(1.0, 1.6) and turned by up to 0.3 rad (faster, nutating tumbles)."""
    rng = np.random.default_rng(seed)
    tb = base.target.body
    assert tb is not None
    inertia = tuple(float(j * rng.uniform(0.7, 1.4)) for j in tb.inertia_kgm2)
    w = np.array(tb.rate_body_radps) * rng.uniform(1.0, 1.6)
    w = Rotation.from_rotvec(rng.normal(0.0, 0.3 / np.sqrt(3), 3)).apply(w)
    body = replace(tb, inertia_kgm2=inertia, rate_body_radps=tuple(float(x) for x in w))
    return replace(base, name=f"{base.name}_d{seed}", target=replace(base.target, body=body))


def ipopt_best(scenario: Scenario, model: DockingModel, N: int, ours: Trajectory) -> float:
    from mpc_docking.guidance.nlp import solve_docking_nlp

    t = np.linspace(0.0, TF, N + 1)
    guesses = synchronized_guesses(model, t, model.x0, model.xa0_servicer,
                                   model.predict_target(t))
    costs = []
    for g in [*guesses.values()]:
        r = solve_docking_nlp(scenario, N, TF, g, synchronized=True)
        if r.success:
            assert r.max_violation < 1e-7
            costs.append(r.cost)
    r = solve_docking_nlp(scenario, N, TF, ours, synchronized=True, warm_start=True)
    if r.success:
        costs.append(r.cost)
    assert costs, "IPOPT found no synchronized capture from any start"
    return min(costs)


@pytest.mark.slow
@pytest.mark.parametrize("draw", [None, 11, 12])
def test_multistart_optimum_within_gap_of_ipopt(seed: Scenario, draw: int | None) -> None:
    pytest.importorskip("casadi")
    from mpc_docking.guidance.nlp import docking_violation
    from mpc_docking.guidance.synchronized import plan_synchronized

    sc = seed if draw is None else dispersed(seed, draw)
    model = docking_model(sc)
    N = 30
    plan = plan_synchronized(model, N, TF)
    assert plan.converged
    v = docking_violation(model, N, TF, plan.trajectory, synchronized=True)
    assert v.max < 1e-5  # the finishing test's 1e-6 plus the RK4 defects' round-off
    best = ipopt_best(sc, model, N, plan.trajectory)
    assert plan.cost <= best * (1.0 + GAP_LIMIT), (plan.cost, best)


def test_multistart_settings_are_validated() -> None:
    from mpc_docking.guidance.synchronized import MultiStartSettings

    with pytest.raises(ValueError, match="at least 1"):
        MultiStartSettings(screen_iterations=0)
    with pytest.raises(ValueError, match="at least 1"):
        MultiStartSettings(screen_coarsening=0)


def test_unusable_initial_plan_is_a_clear_error(seed: Scenario) -> None:
    """A target the servicer cannot synchronize with (a torque bound 1000x too small to
    spin up to its rate in the horizon): initialize raises MpcDockingError saying why
    (the closed loop turns it into a status with that reason), no other exception."""
    from mpc_docking.control.docking import MpcController
    from mpc_docking.errors import MpcDockingError
    from mpc_docking.guidance.synchronized import MultiStartSettings
    from mpc_docking.nav.estimate import Estimate

    servicer = replace(seed.servicer, max_torque_Nm=1e-3)
    sc = replace(seed, servicer=servicer)
    ctrl = MpcController(sc, t_dock=TF, mode="synchronized", multistart=MultiStartSettings(
        screen_iterations=3, finish=1, max_iterations=3))
    m = ctrl.model
    with pytest.raises(MpcDockingError, match="no usable synchronized initial plan"):
        ctrl.initialize(Estimate(0.0, m.x0, m.xa0_servicer, m.xa0_target))
    assert ctrl.multistart is not None and ctrl.multistart.best is None


@pytest.mark.slow
@pytest.mark.parametrize("name", [None, "sync_triaxial", "sync_fast"])
def test_coarse_screening_finds_the_horizon_grids_basin(seed: Scenario,
                                                        name: str | None) -> None:
    """The controller screens the starts on half its horizon's intervals and finishes the
    best on its own grid (MultiStartSettings.screen_coarsening = 2).  On the seed and on
    the two measured targets whose basins differ by several percent (triaxial 12.70 against
    15.75, 3.4 deg/s 44.2 against 48.3), the plan converges on the horizon grid and costs
    no more than the plan screened on that grid itself plus 0.5 % (the GAP_LIMIT: two
    basins of the seed lie within it, and either is a correct answer)."""
    from mpc_docking.control.docking import MpcController
    from mpc_docking.guidance.synchronized import MultiStartSettings
    from mpc_docking.nav.estimate import Estimate

    sc = seed if name is None else load_scenario(ROOT / "tests" / "data" / f"{name}.toml")
    costs = {}
    for k in (1, 2):
        ctrl = MpcController(sc, t_dock=TF, mode="synchronized",
                             multistart=MultiStartSettings(screen_coarsening=k))
        m = ctrl.model
        plan = ctrl.initialize(Estimate(0.0, m.x0, m.xa0_servicer, m.xa0_target))
        ms = ctrl.multistart
        assert ms is not None and ms.best is not None and ms.best.converged
        assert plan.v.shape[0] == ctrl.settings.horizon_intervals
        costs[k] = ms.cost
    assert costs[2] <= costs[1] * (1.0 + GAP_LIMIT), costs


def test_screening_pruning_stops_only_a_start_that_cannot_reach_the_bar() -> None:
    """The pruning test (MultiStartSettings.prune_factor) on accepted-step sequences: in the
    trust region's crawl (the model over-predicting the decrease), a start whose merit, less
    factor x (iterations left) x (the larger of its last two decreases), stays above the bar
    is stopped; one that could still get below it, one with fewer than two decreases, one
    whose model predicts well (the trust region expanding: the decreases will grow), and any
    start with the factor inf are not; ``hopeless`` stops it first."""
    from mpc_docking.guidance.synchronized import PRUNE_RATIO, _screening_abandon
    from mpc_docking.opt.scp import ScpIteration

    def first_stop(merits: list[float], bar: float, factor: float = 2.0, cap: int = 60,
                   ratio: float = 0.5, hopeless: object = None) -> int | None:
        test = _screening_abandon(hopeless or (lambda it, merit: False),  # type: ignore[arg-type]
                                  bar, cap, factor)
        before = merits[0] + 1.0
        for k, merit in enumerate(merits, start=1):
            actual = before - merit
            step = ScpIteration(step=1.0, merit=merit, predicted_decrease=actual / ratio,
                                actual_decrease=actual, accepted=True, trust_weight=1e-3,
                                max_violation=0.0, solve_time_s=0.0, solver_iterations=1)
            before = merit
            if test(k, step):
                return k
        return None

    crawl = [30.0 - 0.1 * k for k in range(1, 61)]  # 0.1 per iteration, 60 iterations
    # at iteration k: 30 - 0.1 k - 2 (60 - k) 0.1 = 18 + 0.1 k > 20 from k = 21
    assert first_stop(crawl, bar=20.0) == 21
    assert first_stop(crawl, bar=20.0, factor=1.0) == 3  # 24 > 20 once it has 2 decreases
    assert first_stop(crawl, bar=24.1) is None  # it ends at 24, below the bar: never stopped
    assert first_stop(crawl, bar=20.0, factor=np.inf) is None
    assert first_stop(crawl, bar=20.0, ratio=PRUNE_RATIO) is None  # a good model: no bound
    assert first_stop(crawl[:2], bar=0.0) is None  # fewer than two decreases: no estimate
    # a decrease that grows again counts at its larger value (the last two)
    jump = [30.0, 29.9, 25.0, 24.9]
    assert first_stop(jump, bar=20.0, cap=5) is None  # 24.9 - 2 * 1 * 4.9 < 20
    assert first_stop([30.0, 29.9, 29.8, 29.7], bar=20.0, cap=4) == 3
    assert first_stop(crawl, bar=-np.inf, hopeless=lambda it, merit: it >= 2) == 2
