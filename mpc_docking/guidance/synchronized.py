"""Synchronized-capture planning: an initial guess that follows the target's rotation and a
multi-start search over the local optima of the attitude manoeuvre.

In synchronized docking the servicer must end with its port frame mated to the target's
(axes opposed, clocking matched: the whole relative attitude) and its angular velocity
equal to the target's (reference-frame components), on top of the docking points meeting.
Two things make this harder than point docking:

* **The guess.**  The servicer has to spin up to the target's rate (for a 3.4 deg/s tumble
  about a 2000 kg m^2 axis that is 117 N m s of angular momentum, two minutes of full
  torque) and arrive aligned.  :func:`synchronized_guess` builds the attitude guess from
  the *synchronized attitude* ``q_sync(t) = q_T(t) (x) q_F``: the target's own predicted
  attitude composed with the mating rotation ``q_F`` (:attr:`DockingModel.mating`).  A
  servicer on ``q_sync`` is synchronized at every instant (ports mated,
  ``R_S w_S = R_T w_T``).  The guess blends from the initial
  attitude onto ``q_sync`` with a smoothstep ``s(tau)`` on the rotation vector
  ``L(t) = log(q_sync(t) q_0^-1)`` (continuous in t): ``q(t) = exp(s L(t)) q_0``; since
  ``s(1) = 1`` and ``s'(1) = 0`` the guess ends exactly on ``q_sync`` with exactly the
  target's rate.  The torques are then found interval by interval so that the ZOH rollout
  of the model's attitude dynamics tracks that path (:func:`tracking_torques`: two
  Gauss-Newton least-squares steps per interval on the exact discretization, clipped to
  the torque box).  The SCP projects every candidate by that rollout (single shooting), so
  the guess *is* its torque sequence: torques that track the synchronized path start the
  SCP next to a synchronized capture.  Measured on the horizon grid (N = 30, 420 s): the
  largest nonlinear violation of the guess 0.03-0.07 against 0.37-0.82 for the fly-around
  guess (seed, triaxial and 3.4 deg/s targets); from the fly-around guess the 3.4 deg/s
  case had no usable plan after 60 SCP iterations.

* **Local optima.**  The servicer can turn onto ``q_sync`` either way round (rotation
  vector ``L`` or ``L - 2 pi L/|L|``); the two starts lead to different basins of the
  synchronized optimum, as the tumble phases do for ``J*(tf)``.  (The roll about the
  docking axis is not free: the port frames are mated, clocking included,
  :mod:`mpc_docking.models.ports`; before they were, four rolls times the two directions
  were searched.)  :func:`synchronized_starts` enumerates them; :func:`solve_multistart` screens
  them with an SCP to loose tolerances and finishes the best (:class:`MultiStartSettings`),
  as the tf search does for tf.  The controller screens on a grid of half its horizon's
  intervals (:class:`Screening`) and finishes the best start on its own grid, to the full
  tolerances (:attr:`MultiStartSettings.screen_coarsening`: what it saves, measured).
  A screening run that can no longer end among the best so far is stopped early
  (:attr:`MultiStartSettings.prune_factor`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mpc_docking.errors import MpcDockingError
from mpc_docking.guidance.docking import DockingLinearizer, DockingModel
from mpc_docking.models.frames import lvlh_from_reference
from mpc_docking.models.target import TargetPrediction
from mpc_docking.opt.discretization import discretize_attitude
from mpc_docking.opt.grid_limits import SCREEN_COARSENING
from mpc_docking.opt.problem import Scaling, Subproblem, SubproblemError, SubproblemSpec
from mpc_docking.opt.scp import (
    AbandonHook,
    ScpIteration,
    ScpResult,
    ScpSettings,
    ScpStatus,
    Trajectory,
    solve_scp,
)
from mpc_docking.opt.solvers import SolverSettings

FloatArray = NDArray[np.float64]

SCREEN_TOL_DECREASE = 1e-3
SCREEN_TOL_VIOLATION = 1e-5
"""Convergence tolerances of a screening run (relative predicted decrease, largest
violation): those of the planner's tf sweep (``mpc_docking.guidance.planner.SWEEP_TOL_*``); the
screening only ranks the basins, the finishing runs use the full tolerances."""
@dataclass(frozen=True)
class SyncStart:
    """One start of the multi-start: the direction of the turn onto the mated attitude."""

    long_way: bool
    """Turn onto the synchronized attitude the long way round (rotation angle > pi)."""

    @property
    def label(self) -> str:
        return "long way" if self.long_way else "short way"


def synchronized_starts() -> list[SyncStart]:
    """The multi-start's starts: both turn directions onto the mated attitude."""
    return [SyncStart(False), SyncStart(True)]


def _unwrap_rotvecs(rv: FloatArray, long_way: bool) -> FloatArray:
    """Rotation vectors made continuous along the rows, backward from the last one.

    ``theta n`` and ``(theta - 2 pi) n`` are the same rotation; the last row takes the short
    (``|theta| <= pi``) or the long representation, every earlier row the one nearest its
    successor."""
    out = rv.copy()
    if long_way:
        out[-1] = _other_way(out[-1])
    for k in range(len(out) - 2, -1, -1):
        alt = _other_way(out[k])
        if np.linalg.norm(alt - out[k + 1]) < np.linalg.norm(out[k] - out[k + 1]):
            out[k] = alt
    return out


def _other_way(r: FloatArray) -> FloatArray:
    th = float(np.linalg.norm(r))
    if th < 1e-12:
        return r.copy()
    out: FloatArray = r - 2.0 * np.pi * r / th
    return out


def synchronized_attitude_path(
    t: FloatArray, q0: FloatArray, target: TargetPrediction, model: DockingModel,
    start: SyncStart,
) -> tuple[FloatArray, FloatArray]:
    """The guess's attitude path on the absolute times ``t`` (module docstring).

    ``target``: the target prediction on ``t``.  Returns the quaternions (K, 4) and body
    rates (K, 3) of ``q(t) = exp(s(tau) L(t)) q0`` -- the rates from the analytic
    derivative of the smoothstep blend, evaluated by central differences of the rotation
    on a 1e-3 s step (not the coarse grid)."""
    t = np.asarray(t, dtype=float)
    F = Rotation.from_quat(model.mating)
    R0 = Rotation.from_quat(q0)
    tf, t0 = float(t[-1]), float(t[0])
    T = max(tf - t0, 1e-9)

    def path(times: FloatArray, q_T: FloatArray) -> Rotation:
        sync = Rotation.from_quat(q_T) * F
        L = _unwrap_rotvecs((sync * R0.inv()).as_rotvec(), start.long_way)
        tau = (times - t0) / T
        s = 3.0 * tau**2 - 2.0 * tau**3
        return Rotation.from_rotvec(s[:, None] * L) * R0

    # the target's quaternion at t -+ h from its body rate (torque-free, first order is
    # enough for a derivative over 2h): q(t + h) = q(t) (x) exp(w h / 2)
    h = 1e-3
    qT = target.quaternion
    rot_T = Rotation.from_quat(qT)
    qT_plus = (rot_T * Rotation.from_rotvec(target.rate_body * h)).as_quat()
    qT_minus = (rot_T * Rotation.from_rotvec(-target.rate_body * h)).as_quat()
    # the blend's rotation vector must be unwrapped consistently at t +- h: evaluate the
    # three samples of each node together (interleaved), so the unwrapping sees them as
    # neighbours
    times = np.stack([t - h, t, t + h], axis=1).ravel()
    qs = np.stack([qT_minus, qT, qT_plus], axis=1).reshape(-1, 4)
    all_rot = path(times, qs)
    q_all = all_rot.as_quat().reshape(-1, 3, 4)
    q = q_all[:, 1].copy()
    # body rate from the relative rotation over 2h: R(t+h) = R(t-h) exp(w 2h)
    rel = Rotation.from_quat(q_all[:, 0]).inv() * Rotation.from_quat(q_all[:, 2])
    w = rel.as_rotvec() / (2.0 * h)
    q[np.einsum("ij,j->i", q, q0) < 0.0] *= -1.0
    for k in range(1, len(q)):  # continuous sign (the model's quaternions are continuous)
        if q[k] @ q[k - 1] < 0.0:
            q[k] *= -1.0
    return q, w


def tracking_torques(
    xa0: FloatArray, q_des: FloatArray, w_des: FloatArray, dts: FloatArray,
    inertia: FloatArray, max_torque: float, iterations: int = 2,
) -> tuple[FloatArray, FloatArray]:
    """ZOH torques whose rollout tracks the paths ``(q_des, w_des)`` node by node.

    On each interval, from the state the rollout actually reached, ``iterations``
    Gauss-Newton steps on the exact discretization minimize
    ``|| [dt (w - w_des), 2 (q - q_des)] ||`` at the next node (attitude error in rad, rate
    error times the interval in rad), each clipped to the torque box.  Several paths are
    tracked at once: ``q_des`` (S, N+1, 4), ``w_des`` (S, N+1, 3) (or without the leading
    axis).  Returns the torques (S, N, 3) and the rollouts (S, N+1, 7), as the input's
    leading shape.
    """
    single = np.ndim(q_des) == 2
    qd, wd = (np.asarray(a, dtype=float) for a in (q_des, w_des))
    if single:
        qd, wd = qd[None], wd[None]
    S, n = qd.shape[0], dts.size
    m = np.zeros((S, n, 3))
    xa = np.empty((S, n + 1, 7))
    xa[:, 0] = xa0
    for k in range(n):
        dt = float(dts[k])
        W = np.r_[np.full(3, dt), np.full(4, 2.0)]
        target = np.concatenate([wd[:, k + 1], qd[:, k + 1]], axis=1)
        flip = np.einsum("si,si->s", target[:, 3:], xa[:, k, 3:]) < 0.0
        target[flip, 3:] *= -1.0
        mk = m[:, k - 1].copy() if k > 0 else np.zeros((S, 3))
        for _ in range(iterations):
            disc = discretize_attitude(xa[:, k], mk, dt, inertia)
            r = W * (disc.flow - target)
            B = W[None, :, None] * disc.B
            BT = B.transpose(0, 2, 1)
            step = np.linalg.solve(BT @ B, -(BT @ r[..., None]))[..., 0]
            mk = np.clip(mk + step, -max_torque, max_torque)
        m[:, k] = mk
        xa[:, k + 1] = discretize_attitude(xa[:, k], mk, dt, inertia).flow
    return (m[0], xa[0]) if single else (m, xa)


def synchronized_guesses(
    model: DockingModel, t: FloatArray, x0: FloatArray, xa0: FloatArray,
    target: TargetPrediction,
) -> dict[SyncStart, Trajectory]:
    """:func:`synchronized_guess` for every start of :func:`synchronized_starts` (the
    torques of all starts tracked together)."""
    starts = synchronized_starts()
    t = np.asarray(t, dtype=float)
    paths = [synchronized_attitude_path(t, xa0[3:], target, model, s) for s in starts]
    m, xa = tracking_torques(np.asarray(xa0, dtype=float), np.stack([p[0] for p in paths]),
                             np.stack([p[1] for p in paths]), np.diff(t),
                             model.inertia_servicer, model.max_torque_Nm)
    return {s: _with_translation(model, t, x0, target, paths[i][0], xa[i], m[i])
            for i, s in enumerate(starts)}


def synchronized_guess(
    model: DockingModel, t: FloatArray, x0: FloatArray, xa0: FloatArray,
    target: TargetPrediction, start: SyncStart,
) -> Trajectory:
    """Initial guess of a synchronized capture on the absolute grid ``t`` (module docstring).

    ``x0``, ``xa0``: the servicer's translational and attitude state at ``t[0]``;
    ``target``: the target prediction on ``t``.  The translation flies a great circle
    around the keep-out sphere (:func:`mpc_docking.guidance.planner.fly_around_guess`'s path) to
    the docking position of the guess's final attitude; the thrusts are zero (the HCW
    dynamics are constraints of the subproblem, the first iterations pull the path onto
    them)."""
    t = np.asarray(t, dtype=float)
    q, w = synchronized_attitude_path(t, xa0[3:], target, model, start)
    m, xa = tracking_torques(np.asarray(xa0, dtype=float), q, w, np.diff(t),
                             model.inertia_servicer, model.max_torque_Nm)
    return _with_translation(model, t, x0, target, q, xa, m)


def _with_translation(model: DockingModel, t: FloatArray, x0: FloatArray,
                      target: TargetPrediction, q: FloatArray, xa: FloatArray,
                      m: FloatArray) -> Trajectory:
    """The guess: the attitude rollout ``xa`` under ``m``, and the translation to the docking
    position of the path's final attitude ``q[-1]`` (synchronized by construction)."""
    C = lvlh_from_reference(t, model.mean_motion, model.attitude_frame)
    R_f = C[-1] @ Rotation.from_quat(q[-1]).as_matrix()
    rho_f = target.port_lvlh[-1] - R_f @ model.port_servicer_body
    pos = great_circle_path(np.asarray(x0[:3], dtype=float), rho_f, t, 1.2 * model.keepout_m)
    vel = np.stack([np.gradient(pos[:, i], t) for i in range(3)], axis=1)
    return Trajectory(x=np.hstack([pos, vel]), v=np.zeros((t.size - 1, 3)), xa=xa, m=m)


def great_circle_path(rho0: FloatArray, rho_f: FloatArray, t: FloatArray,
                      min_radius: float) -> FloatArray:
    """Positions (K, 3) along a great circle from ``rho0`` to ``rho_f`` (smoothstep in time),
    the radius shrinking from ``|rho0|`` to ``|rho_f|`` and at least ``min_radius`` before
    the end (the path of :func:`mpc_docking.guidance.planner.fly_around_guess`)."""
    tau = (t - t[0]) / max(float(t[-1] - t[0]), 1e-9)
    s = 3.0 * tau**2 - 2.0 * tau**3
    u0, uf = rho0 / np.linalg.norm(rho0), rho_f / np.linalg.norm(rho_f)
    lateral = uf - (uf @ u0) * u0
    if np.linalg.norm(lateral) < 1e-2:
        lateral = np.array([1.0, 0.0, 0.0]) - u0[0] * u0
        if np.linalg.norm(lateral) < 1e-2:
            lateral = np.array([0.0, 0.0, 1.0]) - u0[2] * u0
    e = lateral / np.linalg.norm(lateral)
    angle = float(np.arctan2(uf @ e, uf @ u0)) % (2.0 * np.pi)
    r0, rf = float(np.linalg.norm(rho0)), float(np.linalg.norm(rho_f))
    radius = np.maximum(r0 + (rf - r0) * s, min_radius)
    radius[-1] = rf
    th = s * angle
    out: FloatArray = radius[:, None] * (np.cos(th)[:, None] * u0 + np.sin(th)[:, None] * e)
    return out


# ------------------------------------------------------------------------------------------
# multi-start


@dataclass(frozen=True)
class MultiStartSettings:
    """The synchronized multi-start (module docstring): every start is screened by a short
    SCP, the best ones are solved to convergence, the best converged plan is kept.

    The screening rules are those of the final-time sweep
    (:meth:`mpc_docking.guidance.planner.Planner.search_tf`): the basins differ by several percent
    (measured: 12.70 against 15.75 on a triaxial target, 44.2 against 48.3 on a 3.4 deg/s
    tumble), so a loosely converged screening ranks them."""

    screen_iterations: int = 60
    """Cap of a screening run, which normally stops at the screening tolerances
    (:data:`SCREEN_TOL_DECREASE`, :data:`SCREEN_TOL_VIOLATION`).  Starts are ranked by
    their merit after it (the cost, when converged there).  A fixed
    short screening did not rank the basins: after 20 iterations the starts that had
    converged (a triaxial target's 15.7 basin) were far below the ones still removing
    their violations (merits 150-1100), among them the 12.70 basin (measured on N = 50)."""
    finish: int = 2
    """Screened starts (best merit first) solved to convergence at most: the best, and (if
    more than one) the next ones whose screened merit is within ``finish_rtol`` of it.  Two
    by default, both starts (the two turn directions): a screening on the coarser grid
    (:attr:`screen_coarsening`) can rank two basins the other way round from the finishing
    grid (measured on tests/data/sync_fast.toml, N = 30: screened on 15 intervals the
    48.24 basin ranked first, finished 44.81 on the horizon grid).  With one, the
    screening alone picks (its relative decrease 1e-3 leaves the cost within a fraction of
    the percent gaps between basins on its own grid)."""
    finish_rtol: float = 0.25
    """As the sweep's ``SWEEP_RESUME_RTOL``."""
    max_iterations: int = 200
    """Cap of a finishing SCP; it normally stops at its convergence test."""
    tol_decrease: float = 1e-4
    tol_violation: float = 1e-6
    """Convergence test of a finishing run (relative predicted decrease; largest nonlinear
    violation, m, m/s, rad, rad/s): an initial plan is re-solved every control period, the
    real-time iterations refine it; 1e-6 m is far below the capture tolerances."""
    abandon_after: int = 10
    abandon_factor: float = np.inf
    """A screening run whose merit after ``abandon_after`` accepted iterations exceeds
    ``abandon_factor`` times the best cost converged so far is dropped (the tf sweep's
    rule, there with factor 2).  Off by default: the early merit of a start does not
    predict its basin (a triaxial target's best basin, 12.70, had merit 460 after 8
    iterations and 14.6 after 20, while a 15.7 basin had converged)."""
    prune_factor: float = 2.0
    """A screening run is stopped (``abandoned``) once it cannot end among the ``finish``
    best screened merits so far: when, in the trust region's crawl (two accepted steps whose
    model over-predicted the decrease, :data:`PRUNE_RATIO`), its merit less ``prune_factor``
    x (iterations left to its cap) x (the larger of its last two decreases) is still above
    them.  In that crawl the decreases mostly shrink (linear convergence), so ``iterations
    left x last decrease`` estimates what the start can still gain, and the factor 2 allows
    for decreases that grow again (measured in the crawls: by 3-5 % per iteration over a
    dozen iterations).  It is an estimate, not a bound: where it holds, the stopped start
    would not have been finished and the plan is the full screening's.  Measured: replayed
    on the recorded screenings of 160 dispersed draws of tumbling_target (8 starts each),
    7.1 % fewer screening iterations and the best start unchanged on all 160 (factor 1:
    13.7 %, also all 160); the 1000-run campaign of seed 0 flew every run to the same
    result as the full screening (cost within 5.7e-6 relative).  Without the crawl
    condition the same rule changed the best start of 2 of those 1000 (draws 929 and 951:
    cost +0.14 % and -0.24 %).  Those figures are of the eight starts of the free roll;
    with the roll mated there are two starts, both finished by default (:attr:`finish`),
    so nothing is pruned (measured on draws 0-11 of seed 0 with ``finish = 1``: both starts
    converge in the screening, none crawls, the same iterations with and without the
    rule).  ``inf``: off."""
    max_violation: float = 1e-3
    """An unconverged plan is usable when its largest nonlinear violation (m, m/s, rad,
    rad/s) is below this (the real-time iterations go on improving it online)."""
    screen_coarsening: int = SCREEN_COARSENING
    """The controller screens on a grid of ``ceil(N / screen_coarsening)`` equal intervals
    of the same horizon (:class:`Screening`), then finishes on its own N-interval grid; 1:
    screen on the horizon grid.  A screening SCP takes about as many iterations on the
    coarse grid, each cheaper.  Measured on eight dispersed draws of tumbling_target
    (alternating twice, with the initial plan's Clarabel without iterative refinement):
    multi-start CPU 0.63-0.66 of screening on the horizon grid, the same best start on all
    eight, the finished plans equal or up to 0.12 % cheaper (the best start is now
    finished to the full tolerances on the horizon grid).  At 9 deg/s neither screening
    finds a usable plan (a limit of the multi-start, not of the grid)."""

    def __post_init__(self) -> None:
        if self.screen_iterations < 1 or self.finish < 1 or self.screen_coarsening < 1:
            raise ValueError("screen_iterations, finish and screen_coarsening must be at "
                             "least 1")
        if not self.prune_factor >= 0.0:
            raise ValueError(f"prune_factor must be >= 0 (inf: off), not {self.prune_factor}")


@dataclass(frozen=True)
class StartOutcome:
    """What one start of the multi-start gave."""

    start: SyncStart
    merit: float
    """Exact-penalty merit after the screening (or the finishing run), cost units."""
    cost: float
    converged: bool
    iterations: int
    max_violation: float
    status: ScpStatus
    """How its last SCP ended (``abandoned``: stopped by the screening's pruning, or by
    ``abandon_factor``)."""


@dataclass(frozen=True)
class MultiStartResult:
    """The best plan of a multi-start and every start's outcome."""

    best: ScpResult | None
    """The best converged (else the best usable) plan's SCP result; None if none usable."""
    best_start: SyncStart | None
    cost: float
    outcomes: list[StartOutcome]
    wall_time_s: float
    iterations: int
    """SCP iterations over all starts."""


@dataclass(frozen=True)
class Screening:
    """Where a multi-start screens its starts when not on the finishing grid: a coarser
    grid's subproblem, linearizer and guesses, and ``lift``, which carries a screened
    trajectory onto the finishing grid (every screened start that is finished is re-solved
    there from its lifted trajectory)."""

    subproblem: Subproblem
    linearizer: DockingLinearizer
    guesses: dict[SyncStart, Trajectory]
    lift: Callable[[Trajectory], Trajectory]


PRUNE_RATIO = 0.75
"""The pruning's test applies only after two accepted steps whose actual merit decrease was
below this fraction of the predicted one: the classic trust-region bound of a step that is
not "very successful".  After a very successful step the model is good and Nielsen's rule
shrinks the trust weight (by up to 3x per step), so the steps and the decreases grow and
the last decreases say nothing about what is left (measured: a start held at merit 46 by a
tight trust region for three iterations, ratio 1, that then fell to the best basin, 19.3)."""


def _ratio(step: ScpIteration) -> float:
    """Actual over predicted merit decrease of an accepted step (1 without a prediction)."""
    p = step.predicted_decrease
    return step.actual_decrease / p if p > 0.0 else 1.0


def _screening_abandon(hopeless: Callable[[int, float], bool], bar: float, cap: int,
                       factor: float) -> AbandonHook:
    """The abandon hook of one start's screening run (called after each accepted iteration):
    ``hopeless(iteration, merit)``, or the pruning test (:attr:`MultiStartSettings.
    prune_factor`): from the third accepted step on, when the last two had ratios below
    :data:`PRUNE_RATIO`, the merit less ``factor`` x (iterations left to the ``cap``) x (the
    larger of their decreases) is above ``bar`` (the other starts' finish bar)."""
    accepted_steps: list[ScpIteration] = []

    def test(iteration: int, accepted: ScpIteration) -> bool:
        if hopeless(iteration, accepted.merit):
            return True
        accepted_steps.append(accepted)
        last = accepted_steps[-2:]
        if (len(accepted_steps) < 3 or not np.isfinite(factor)
                or max(_ratio(s) for s in last) >= PRUNE_RATIO):
            return False
        decrease = max(last[0].actual_decrease, last[1].actual_decrease, 0.0)
        return bool(accepted.merit - factor * max(cap - iteration, 0) * decrease > bar)

    return test


def solve_multistart(
    subproblem: Subproblem, linearizer: DockingLinearizer, guesses: dict[SyncStart,
                                                                             Trajectory],
    solver: SolverSettings, settings: MultiStartSettings | None = None,
    scp: ScpSettings | None = None, screening_grid: Screening | None = None,
) -> MultiStartResult:
    """Screen every guess with a short SCP, finish the best ones, keep the best converged.

    ``scp``: the finishing SCP settings (default :class:`ScpSettings` with
    ``settings.max_iterations``); the screening uses the planner's sweep tolerances.
    ``screening_grid``: screen there instead (``guesses`` is then not used), finish on
    ``subproblem`` and ``linearizer``; the outcomes' merits are the screening's, their
    costs, convergence and violations those of the finished plans on the finishing grid
    (the screening's for starts not finished)."""
    cfg = settings or MultiStartSettings()
    t0 = time.perf_counter()
    final = scp or ScpSettings(max_iterations=cfg.max_iterations,
                               tol_decrease=cfg.tol_decrease, tol_violation=cfg.tol_violation)
    screening = replace(final, max_iterations=cfg.screen_iterations,
                        tol_decrease=SCREEN_TOL_DECREASE,
                        tol_violation=SCREEN_TOL_VIOLATION)
    fine_lin = linearizer
    if screening_grid is None:
        sub, lin = subproblem, linearizer
    else:
        sub, lin, guesses = (screening_grid.subproblem, screening_grid.linearizer,
                             screening_grid.guesses)
    cost_of, fine_cost = lin.cost, fine_lin.cost
    screened: list[tuple[float, SyncStart, ScpResult]] = []
    iterations = 0
    best_converged = np.inf

    def hopeless(iteration: int, merit: float) -> bool:
        return iteration >= cfg.abandon_after and merit > cfg.abandon_factor * best_converged

    for start, guess in guesses.items():
        # the finish bar: the finish-th smallest screened merit so far (inf while fewer)
        merits = sorted(item[0] for item in screened)
        bar = merits[cfg.finish - 1] if len(merits) >= cfg.finish else np.inf
        abandon = _screening_abandon(hopeless, bar, screening.max_iterations,
                                     cfg.prune_factor)
        try:
            res = solve_scp(sub, lin, guess, solver, screening, lin.project_corrected, abandon,
                            project_initial=lin.project_attitude)
        except SubproblemError:
            continue
        iterations += res.iterations
        merit = res.history[-1].merit if res.history else np.inf
        if not np.isfinite(merit):
            continue
        if res.converged:
            best_converged = min(best_converged, cost_of(res.trajectory))
            merit = cost_of(res.trajectory)
        screened.append((merit, start, res))
    # by merit (the cost, for a converged start): a start stopped by the cap near a better
    # basin competes with converged ones (measured on the 3.4 deg/s tumble: the 44.2 basin
    # still at merit 44.8 after 60 iterations, the 48.3 basin converged in 35)
    screened.sort(key=lambda item: item[0])
    outcomes: list[StartOutcome] = []
    finished: list[tuple[SyncStart, ScpResult]] = []
    n_finish = sum(1 for k, item in enumerate(screened) if k < cfg.finish
                   and (k == 0 or item[0] <= (1.0 + cfg.finish_rtol) * screened[0][0]))
    for k, (merit, start, res) in enumerate(screened):
        cost = cost_of(res.trajectory)
        if k < n_finish and (screening_grid is not None or not res.converged):
            initial = (res.trajectory if screening_grid is None
                       else screening_grid.lift(res.trajectory))
            try:
                res = solve_scp(subproblem, fine_lin, initial, solver, final,
                                fine_lin.project_corrected,
                                project_initial=fine_lin.project_attitude)
                iterations += res.iterations
                merit = res.history[-1].merit if res.history else merit
                cost = fine_cost(res.trajectory)
            except SubproblemError:
                if screening_grid is not None:  # a coarse plan is no plan on the fine grid
                    continue
        if k < n_finish:
            finished.append((start, res))
        outcomes.append(StartOutcome(start, float(merit), cost, res.converged,
                                     res.iterations, res.max_violation, res.status))
    usable = [(s, r) for s, r in finished
              if r.converged or r.max_violation <= cfg.max_violation]
    if not usable:
        return MultiStartResult(None, None, np.inf, outcomes, time.perf_counter() - t0,
                                iterations)
    start, best = min(usable,
                      key=lambda sr: (not sr[1].converged, fine_cost(sr[1].trajectory)))
    return MultiStartResult(best, start, fine_cost(best.trajectory), outcomes,
                            time.perf_counter() - t0, iterations)


# ------------------------------------------------------------------------------------------
# open-loop synchronized optimum


SYNC_SCALING = Scaling(rate_radps=0.01)
"""Scaling of the synchronized problem: the servicer spins up to the target's ~2-4 deg/s
(the controller's synchronized scaling)."""


@dataclass(frozen=True)
class SyncPlan:
    """An open-loop synchronized capture plan on a uniform grid (from the model's initial
    state at t = 0 to the capture at ``tf_s``)."""

    tf_s: float
    t: FloatArray
    trajectory: Trajectory
    cost: float
    """``mu_v int ||v||^2 + mu_m int ||m||^2`` (+ ``mu_tf tf``), the closed loop's cost."""
    converged: bool
    max_violation: float
    multistart: MultiStartResult
    """The multi-start (on the coarse grid when the plan was refined from one)."""
    scp: ScpResult | None = None
    """The SCP that gave the plan: the fine-grid solve when refined from the coarse grid,
    else the multi-start's best."""


def plan_synchronized(
    model: DockingModel, n_intervals: int, tf: float, *,
    settings: MultiStartSettings | None = None, solver: SolverSettings | None = None,
    coarse_intervals: int | None = 50,
) -> SyncPlan:
    """The synchronized open-loop optimum at the fixed capture time ``tf`` (s): the
    multi-start (:func:`solve_multistart`) on ``n_intervals`` equal intervals, or, for a
    finer grid than ``coarse_intervals``, on that coarse grid first and the best plan
    resampled and solved to convergence on the fine one (the planner's coarse-to-fine
    continuation).  The same discretization as :func:`mpc_docking.guidance.nlp.solve_docking_nlp`
    with ``synchronized=True``.

    Raises :class:`~mpc_docking.errors.MpcDockingError` when no start gives a usable plan.
    """
    from mpc_docking.guidance.planner import resample
    from mpc_docking.opt.direct import DirectSubproblem
    from mpc_docking.opt.solvers import planner_solver_settings

    cfg = settings or MultiStartSettings()
    solver = solver or planner_solver_settings("clarabel")
    N = n_intervals
    search_N = coarse_intervals if coarse_intervals is not None and N > coarse_intervals else N

    def setup(n: int) -> tuple[FloatArray, DirectSubproblem, DockingLinearizer]:
        t = np.linspace(0.0, tf, n + 1)
        sub = DirectSubproblem(SubproblemSpec(n_intervals=n, terminal="synchronized"),
                               SYNC_SCALING)
        lin = DockingLinearizer(model, t, model.predict_target(np.array([0.0, tf])),
                                SYNC_SCALING, synchronized=True)
        return t, sub, lin

    t, sub, lin = setup(search_N)
    guesses = synchronized_guesses(model, t, model.x0, model.xa0_servicer,
                                   model.predict_target(t))
    ms = solve_multistart(sub, lin, guesses, solver, cfg)
    if ms.best is None:
        raise MpcDockingError(f"no usable synchronized plan at tf = {tf:g} s from "
                              f"{len(guesses)} starts")
    res = ms.best
    if search_N != N:
        t, sub, lin = setup(N)
        res = solve_scp(sub, lin, resample(res.trajectory, N), solver,
                        ScpSettings(max_iterations=cfg.max_iterations,
                                    tol_decrease=cfg.tol_decrease,
                                    tol_violation=cfg.tol_violation),
                        lin.project_corrected, project_initial=lin.project_attitude)
    return SyncPlan(tf_s=tf, t=t, trajectory=res.trajectory,
                    cost=lin.cost(res.trajectory) + model.mu_tf * tf,
                    converged=res.converged, max_violation=res.max_violation, multistart=ms,
                    scp=res)
