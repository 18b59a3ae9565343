"""Open-loop optimal 3-DOF rendezvous (the problem of Bevilacqua, Romano & Yakimenko 2008).

The chaser's attitude is held in LVLH, so only its translation is planned: HCW dynamics
(:mod:`mpc_docking.models.hcw`, target on a circular orbit), a per-axis acceleration bound
``|u_i(t)| <= u_max`` on LVLH axes, fixed initial and final states, and zero-order-hold
controls on N equal intervals of ``[0, tf]``.  For a fixed ``tf`` the problem is convex and
is one solve of the shared convex subproblem (:class:`~mpc_docking.opt.direct.
DirectSubproblem`: the description's blocks on a solver backend; no SCP):

=============  =======================================  ===============================
cost           objective                                convex program
=============  =======================================  ===============================
``fuel``       ``sum_k ||u_k||_2 dt``                   SOCP (Clarabel only)
``fuel_l1``    ``sum_k ||u_k||_1 dt``                   LP (Clarabel or OSQP)
``energy``     ``sum_k ||u_k||^2 dt``                   QP
``time_fuel``  ``(1 - w) tf + w sum_k ||u_k||^2 dt``    QP per tf, tf searched outside
=============  =======================================  ===============================

:meth:`RendezvousPlanner.solve_on_grid` is the general solve (any grid, any initial state);
the closed-loop :class:`~mpc_docking.control.rendezvous.RendezvousController` calls it on its
shrinking horizon from each navigation estimate: the controller is a configuration of this
planner, not a second formulation.

``time_fuel`` is the paper's Eq. (35) in SI units (tf in s, u in m/s^2); its tf is free in
``[tf_min_s, tf_max_s]`` and found by :meth:`RendezvousPlanner.search_tf`.  In SI units the
time term dominates (``(1 - w) tf`` >= 60 against ``w int ||u||^2 dt`` < 0.05): on the Bevilacqua
cases J(tf) increases monotonically on [600, 6000] s and the optimum is ``tf_min_s``, not
the paper's 3025 s (its tf comes from its restricted trajectory family).  The fuel figure
reported everywhere is the paper's Eq. (38), ``delta_v = sum_k ||u_k||_2 dt``.

Numerics.  The subproblem's force variable is ``M u`` (N).  Variables are scaled by
:func:`rendezvous_scaling` (position ``||r0 - rf||``, velocity ``max(n ||r0 - rf||, |v0|,
|vf|)``, force ``max_thrust_N``) and the objective is normalized by its value at the
unconstrained minimum-energy control (:func:`min_energy_control`), so that the interior-point
solver's absolute gap tolerance is a relative one: an energy optimum is ~1e-5 m^2/s^3, below
the solvers' default absolute tolerance.  The terminal state is imposed through the
subproblem's exact-penalty slack; every plan reports that slack, and the re-simulated final
state (:func:`simulate_zoh`) verifies it.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from mpc_docking.errors import MpcDockingError
from mpc_docking.guidance.docking import hcw_interval_matrices
from mpc_docking.models.hcw import continuous_matrices
from mpc_docking.opt.backends import solves_socp
from mpc_docking.opt.direct import DirectSubproblem
from mpc_docking.opt.problem import Scaling, SubproblemData, SubproblemSpec, ThrustCost
from mpc_docking.opt.solvers import SolverName, SolverSettings, default_settings, require_solver
from mpc_docking.scenario import Scenario

FloatArray = NDArray[np.float64]
RendezvousCost = Literal["fuel", "fuel_l1", "energy", "time_fuel"]
RENDEZVOUS_COSTS: tuple[RendezvousCost, ...] = get_args(RendezvousCost)
THRUST_COST: dict[RendezvousCost, ThrustCost] = {
    "fuel": "l2", "fuel_l1": "l1", "energy": "quadratic", "time_fuel": "quadratic",
}
"""The subproblem's ``thrust_cost`` for each rendezvous cost (fixed when it is built)."""

RESIM_RTOL = 1e-10
"""Relative tolerance of the verification integration (DOP853)."""
RESIM_ATOL = 1e-12
"""Absolute tolerance of the verification integration (m and m/s)."""
SLACK_TOL_M = 1e-7
SLACK_TOL_MPS = 1e-9
"""Terminal slack below which a fixed-tf solve counts as feasible (position m, velocity m/s)."""


class RendezvousError(MpcDockingError):
    """A rendezvous problem is ill-posed or its solve failed."""


# --------------------------------------------------------------------------------------
# problem data


@dataclass(frozen=True)
class RendezvousProblem:
    """The 3-DOF rendezvous problem in SI units, read from a ``dof = 3`` scenario."""

    name: str
    mean_motion_radps: float
    mass_kg: float
    max_thrust_N: float
    """Per-axis LVLH thrust bound, N (``max_thrust_N / mass_kg`` is the acceleration bound)."""
    x0: FloatArray
    """Initial state (6,): position (m), velocity (m/s), LVLH."""
    x_final: FloatArray
    """Required final state (6,), LVLH."""
    cost: RendezvousCost
    weight_w: float
    """Weight w of ``time_fuel``, dimensionless."""
    tf_min_s: float
    tf_max_s: float
    tf_s: float | None
    """Fixed final time of the scenario, s, or None (free)."""
    n_intervals: int

    @property
    def max_accel_mps2(self) -> float:
        """Per-axis acceleration bound u_max, m/s^2."""
        return self.max_thrust_N / self.mass_kg

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> RendezvousProblem:
        """Extract the problem; raises :class:`RendezvousError` unless ``dof = 3``."""
        if scenario.dof != 3:
            raise RendezvousError(f"scenario {scenario.name!r} has dof = {scenario.dof}, not 3")
        m, s = scenario.maneuver, scenario.servicer
        assert m.final_position_lvlh_m is not None and m.final_velocity_lvlh_mps is not None
        cost = m.cost
        if cost not in RENDEZVOUS_COSTS:
            raise RendezvousError(f"cost {cost!r} is not a rendezvous cost {RENDEZVOUS_COSTS}")
        return cls(
            name=scenario.name, mean_motion_radps=scenario.orbit.mean_motion_radps,
            mass_kg=s.mass_kg, max_thrust_N=s.max_thrust_N,
            x0=np.r_[s.position_lvlh_m, s.velocity_lvlh_mps].astype(float),
            x_final=np.r_[m.final_position_lvlh_m, m.final_velocity_lvlh_mps].astype(float),
            cost=cost, weight_w=m.weight_w, tf_min_s=m.tf_min_s, tf_max_s=m.tf_max_s,
            tf_s=m.tf_s, n_intervals=m.n_intervals,
        )


def rendezvous_scaling(problem: RendezvousProblem) -> Scaling:
    """Variable scaling for the rendezvous subproblem (SI magnitudes of order-one variables).

    Position: the distance to go ``||r0 - rf||`` (72 m for Bevilacqua's cases); velocity:
    the larger of ``n ||r0 - rf||`` (the HCW velocity of that distance), ``|v0|`` and
    ``|vf|`` (0.072 m/s); force: the thrust bound (scaled box ``|v| <= 1``).
    """
    d = max(float(np.linalg.norm(problem.x0[:3] - problem.x_final[:3])), 1.0)
    vel = max(problem.mean_motion_radps * d, float(np.linalg.norm(problem.x0[3:])),
              float(np.linalg.norm(problem.x_final[3:])), 1e-6)
    return Scaling(position_m=d, velocity_mps=vel, force_N=problem.max_thrust_N)


# --------------------------------------------------------------------------------------
# results


@dataclass(frozen=True)
class RendezvousPlan:
    """An open-loop rendezvous plan for one final time (SI units, LVLH).

    ``cost_value`` is the plan's own cost: ``fuel`` and ``fuel_l1`` in m/s, ``energy`` in
    m^2/s^3, ``time_fuel`` the paper's Eq. (35) value (s plus m^2/s^3, as printed there).
    """

    cost: RendezvousCost
    tf_s: float
    t: FloatArray
    """Node times (N+1,), s."""
    x: FloatArray
    """Planned states at the nodes (N+1, 6), m and m/s."""
    u: FloatArray
    """ZOH accelerations on the intervals (N, 3), m/s^2 (thrust force / mass)."""
    cost_value: float
    delta_v_mps: float
    """Paper's Eq. (38): sum_k ||u_k||_2 dt, m/s."""
    delta_v_l1_mps: float
    """sum_k ||u_k||_1 dt, m/s."""
    energy_m2ps3: float
    """sum_k ||u_k||^2 dt, m^2/s^3."""
    max_violation_pct: float
    """max over k, axis of max(0, |u| - u_max) / u_max, in percent."""
    terminal_slack: FloatArray
    """Subproblem terminal slack (6,), m and m/s (exact penalty: ~0 when feasible)."""
    final_position_error_m: float
    """||r(tf) - rf|| of the continuous HCW re-simulation under the ZOH controls, m."""
    final_velocity_error_mps: float
    """||v(tf) - vf|| of the re-simulation, m/s."""
    solve_time_s: float
    """Wall time of the solve (cvxpy parameter handling included), s."""
    iterations: int
    status: str
    solver: SolverName
    feasible: bool
    """Terminal slack below ``SLACK_TOL_M`` / ``SLACK_TOL_MPS``."""

    @property
    def n_intervals(self) -> int:
        return int(self.u.shape[0])

    @property
    def compute_pct_of_tf(self) -> float:
        """Solve time as a percentage of the maneuver time tf."""
        return 100.0 * self.solve_time_s / self.tf_s


@dataclass(frozen=True)
class TfSearchResult:
    """The ``time_fuel`` free-final-time search: best plan and every sample of J(tf)."""

    plan: RendezvousPlan
    tf_s: FloatArray
    """Sampled final times (sorted), s."""
    objective: FloatArray
    """Penalized J(tf) at the samples (equals J where ``feasible``)."""
    feasible: NDArray[np.bool_]
    n_solves: int
    wall_time_s: float
    """Wall time of the whole search (all solves and the final verification), s."""
    local_minima: int
    """Interior local minima of the coarse sweep's penalized J (a minimum on the feasibility
    boundary, i.e. at the minimum time, counts)."""


# --------------------------------------------------------------------------------------
# verification helpers (pure numpy / scipy)


def simulate_zoh(
    n: float, x0: FloatArray, t: FloatArray, u: FloatArray,
    *, rtol: float = RESIM_RTOL, atol: float = RESIM_ATOL,
) -> FloatArray:
    """Integrate the continuous HCW equations under ZOH accelerations (DOP853).

    Each interval is integrated separately so the control's jumps fall on step boundaries.

    Parameters
    ----------
    n : float
        Mean motion, rad/s.
    x0 : ndarray, shape (6,)
        Initial state, m and m/s, LVLH.
    t : ndarray, shape (N+1,)
        Node times, s.
    u : ndarray, shape (N, 3)
        Acceleration held on ``[t_k, t_k+1)``, m/s^2, LVLH.

    Returns
    -------
    ndarray, shape (N+1, 6)
        States at the nodes.
    """
    A, B = continuous_matrices(n, 1.0)  # unit mass: the input is an acceleration
    out = np.empty((t.size, 6))
    out[0] = x0
    for k in range(t.size - 1):
        uk = u[k]
        sol = solve_ivp(lambda _t, x, uk=uk: A @ x + B @ uk, (t[k], t[k + 1]), out[k],
                        method="DOP853", rtol=rtol, atol=atol)
        if not sol.success:
            raise RendezvousError(f"re-simulation failed on interval {k}: {sol.message}")
        out[k + 1] = sol.y[:, -1]
    return out


def min_energy_control(
    Ad: FloatArray, Bd: FloatArray, x0: FloatArray, x_final: FloatArray, weights: FloatArray,
    state_scale: FloatArray,
) -> FloatArray:
    """Minimum of ``sum_k w_k ||v_k||^2`` reaching ``x_final`` with no thrust bound.

    ``x_N = Phi x0 + sum_k G_k v_k`` with ``G_k = Ad_{N-1} ... Ad_{k+1} Bd_k``; the minimizer
    is ``v_k = G_k^T lam / w_k`` with ``(sum_k G_k G_k^T / w_k) lam = x_final - Phi x0``
    (solved in the scaled coordinates ``state_scale``).  Returns ``v`` (N, 3) in the units
    of ``Bd``'s input.
    """
    N = Bd.shape[0]
    G = np.empty((N, 6, 3))
    P = np.eye(6)
    for k in range(N - 1, -1, -1):
        G[k] = P @ Bd[k]
        P = P @ Ad[k]
    delta = (x_final - P @ x0) / state_scale
    Gs = G / state_scale[None, :, None]
    W = np.einsum("kij,klj->il", Gs, Gs / weights[:, None, None])
    lam = np.linalg.lstsq(W, delta, rcond=None)[0]
    v: FloatArray = np.einsum("kij,i->kj", Gs, lam) / weights[:, None]
    return v


def _thrust_cost(kind: ThrustCost, v: FloatArray, w: FloatArray) -> float:
    if kind == "quadratic":
        return float(w @ np.sum(v**2, axis=1))
    if kind == "l2":
        return float(w @ np.linalg.norm(v, axis=1))
    return float(w @ np.sum(np.abs(v), axis=1))


# --------------------------------------------------------------------------------------
# planner


def rendezvous_settings(solver: SolverName) -> SolverSettings:
    """Default solver settings for the rendezvous programs.

    Clarabel: :func:`~mpc_docking.opt.solvers.default_settings`.  OSQP: the same tolerance
    (1e-7, polished) with 100 000 iterations instead of 20 000, because ADMM needs 1e4-1e5
    iterations on the ``fuel_l1`` LP (the ``energy`` QP takes ~100).
    """
    return RENDEZVOUS_SETTINGS.get(solver) or default_settings(solver)


RENDEZVOUS_SETTINGS: dict[str, SolverSettings] = {
    "osqp": SolverSettings(name="osqp", eps=1e-7, polish=True, max_iter=100_000),
}
"""The rendezvous programs' settings where they differ from
:func:`~mpc_docking.opt.solvers.default_settings`, by solver."""


class RendezvousPlanner:
    """Builds one convex subproblem per thrust-cost kind (lazily, once) and re-solves it.

    Parameters
    ----------
    scenario : Scenario
        A ``dof = 3`` scenario.
    n_intervals : int, optional
        Number N of ZOH intervals (default: the scenario's).
    solver : {"clarabel", "osqp", "piqp"}
        Convex solver; OSQP cannot solve the ``fuel`` SOCP.
    settings : SolverSettings, optional
        Solver settings (default: :func:`rendezvous_settings`).
    penalty : float
        Exact-penalty weight on the scaled terminal slack.  The objective is normalized to
        order one; the terminal constraints' multipliers were at most 1.9 on the
        Bevilacqua cases (tf in [150, 6000] s, every cost), so 1e3 is exact with a margin
        of 500 (larger values slow OSQP down on the LP).
    scaling : Scaling, optional
        Variable scaling (default: :func:`rendezvous_scaling`).
    dpp : bool
        No effect (kept for callers): the subproblem is assembled straight into the
        solver's data, with no cvxpy compilation (whose DPP form for the ``fuel`` SOCP
        needed time and memory ~ N^2: 70 s at N = 1200, the reason for this switch).
    """

    def __init__(
        self, scenario: Scenario, n_intervals: int | None = None,
        solver: SolverName = "clarabel", *, settings: SolverSettings | None = None,
        penalty: float = 1e3, scaling: Scaling | None = None, dpp: bool = True,
    ) -> None:
        self.problem = RendezvousProblem.from_scenario(scenario)
        self.n_intervals = int(n_intervals or self.problem.n_intervals)
        if self.n_intervals < 2:
            raise RendezvousError(f"n_intervals must be at least 2, not {self.n_intervals}")
        base = settings or rendezvous_settings(require_solver(solver))
        if base.name != solver:
            raise RendezvousError(f"settings are for {base.name!r}, solver is {solver!r}")
        self.settings: SolverSettings = base
        self.solver: SolverName = solver
        if not penalty > 0.0:
            raise RendezvousError(f"penalty must be positive, not {penalty!r}")
        self.penalty = penalty
        self.scaling = scaling or rendezvous_scaling(self.problem)
        self._subproblems: dict[ThrustCost, DirectSubproblem] = {}

    def subproblem(self, cost: RendezvousCost) -> DirectSubproblem:
        """The (cached) subproblem for ``cost``; raises for the SOCP with OSQP."""
        kind = THRUST_COST[cost]
        if kind == "l2" and not solves_socp(self.solver):
            raise RendezvousError(
                f"cost 'fuel' (sum ||u||_2 dt) is a second-order-cone program and "
                f"{self.solver} solves QPs only: use solver='clarabel', or cost='fuel_l1' (an "
                f"LP) with {self.solver}"
            )
        if kind not in self._subproblems:
            spec = SubproblemSpec(n_intervals=self.n_intervals, attitude=False,
                                  thrust_box="lvlh", keepout=False, terminal="state",
                                  thrust_cost=kind)
            self._subproblems[kind] = DirectSubproblem(spec, self.scaling)
        return self._subproblems[kind]


    def _cost_kind(self, cost: RendezvousCost | None) -> RendezvousCost:
        c = cost or self.problem.cost
        if c not in RENDEZVOUS_COSTS:
            raise RendezvousError(f"cost must be one of {RENDEZVOUS_COSTS}, not {c!r}")
        return c

    def cost_normalization(
        self, t: FloatArray, x0: FloatArray, cost: RendezvousCost | None = None, *,
        weight_w: float | None = None,
    ) -> float:
        """Objective normalization: the cost of the unconstrained minimum-energy control.

        The cost (in the metric of ``cost``, with its physical weights) of
        :func:`min_energy_control` from ``x0`` to the final state on the node times ``t``
        (s, every interval of positive length).  Dividing the objective by it makes the
        optimum of order one, so the solvers' absolute tolerances act as relative ones.
        """
        kind = self._cost_kind(cost)
        w = self._weight(kind, weight_w)
        pb, M = self.problem, self.problem.mass_kg
        dts = np.diff(np.asarray(t, dtype=float))
        if np.any(dts <= 0.0):
            raise RendezvousError("the normalization needs intervals of positive length")
        Ad, Bd, _, _ = hcw_interval_matrices(pb.mean_motion_radps, M, dts)
        v_ref = min_energy_control(Ad, Bd, np.asarray(x0, dtype=float), pb.x_final,
                                   dts / M**2, self.scaling.translation)
        c_ref = _thrust_cost(THRUST_COST[kind], v_ref, self._physical_weights(kind, dts, w))
        return c_ref if c_ref > 1e-300 else 1.0

    def _weight(self, kind: RendezvousCost, weight_w: float | None) -> float:
        w = self.problem.weight_w if weight_w is None else float(weight_w)
        if kind == "time_fuel" and not 0.0 <= w <= 1.0:
            raise RendezvousError(f"weight_w must lie in [0, 1], not {w!r}")
        return w

    def _physical_weights(self, kind: RendezvousCost, dts: FloatArray, w: float) -> FloatArray:
        """Weights of the force ``v = M u`` in the cost ``kind`` on intervals ``dts``."""
        M = self.problem.mass_kg
        w_phys: FloatArray = dts / M**2 if THRUST_COST[kind] == "quadratic" else dts / M
        return w * w_phys if kind == "time_fuel" else w_phys

    def solve_on_grid(
        self, t: FloatArray, x0: FloatArray | None = None, cost: RendezvousCost | None = None,
        *, weight_w: float | None = None, normalization: float | None = None,
        reference: tuple[FloatArray, FloatArray] | None = None, verify: bool = True,
    ) -> RendezvousPlan:
        """Solve the rendezvous from ``x0`` at ``t[0]`` to the final state at ``t[-1]``.

        The general solve behind :meth:`solve_fixed_tf` (a uniform grid from the scenario's
        initial state) and the receding-horizon controller
        (:class:`~mpc_docking.control.rendezvous.RendezvousController`: a shrinking, non-uniform
        horizon from the current estimate).

        Parameters
        ----------
        t : ndarray, shape (N+1,)
            Node times, s, non-decreasing; intervals of zero length are allowed (no
            control acts on them) except for the default normalization.
        x0 : ndarray, shape (6,), optional
            State at ``t[0]``, m and m/s (default: the scenario's initial state).
        cost : str, optional
            One of :data:`RENDEZVOUS_COSTS` (default: the scenario's).
        weight_w : float, optional
            Weight w of ``time_fuel`` (default: the scenario's).
        normalization : float, optional
            Divisor of the objective (default: :meth:`cost_normalization` on this grid).
        reference : (ndarray, ndarray), optional
            Reference states (N+1, 6) and forces (N, 3) about which the subproblem's
            deviation variables are taken (no trust region: the optimum does not depend on
            it; a good one, e.g. the previous plan shifted, helps warm starts).
        verify : bool
            Re-simulate the continuous HCW under the controls (final errors NaN if not).
        """
        kind = self._cost_kind(cost)
        w = self._weight(kind, weight_w)
        pb, N, M = self.problem, self.n_intervals, self.problem.mass_kg
        t = np.asarray(t, dtype=float)
        if t.shape != (N + 1,):
            raise RendezvousError(f"t must have shape ({N + 1},), not {t.shape}")
        dts = np.diff(t)
        if np.any(dts < 0.0) or not t[-1] > t[0]:
            raise RendezvousError("node times must be non-decreasing with t[-1] > t[0]")
        x_init = pb.x0 if x0 is None else np.asarray(x0, dtype=float)
        sub = self.subproblem(kind)
        Ad, Bd, Ah, Bh = hcw_interval_matrices(pb.mean_motion_radps, M, dts)
        c_ref = (self.cost_normalization(t, x_init, kind, weight_w=w) if normalization is None
                 else float(normalization))
        ref_x, ref_v = reference if reference is not None else (np.zeros((N + 1, 6)),
                                                                np.zeros((N, 3)))
        sub.update(SubproblemData(
            x0=x_init, Ad=Ad, Bd=Bd, Ad_half=Ah, Bd_half=Bh, max_thrust_N=pb.max_thrust_N,
            w_thrust=self._physical_weights(kind, dts, w) / c_ref, penalty=self.penalty,
            w_trust=0.0, ref_x=np.asarray(ref_x, dtype=float),
            ref_v=np.asarray(ref_v, dtype=float), x_final=pb.x_final,
        ))
        sol = sub.solve(self.settings)
        u = sol.v / M
        dv = float(dts @ np.linalg.norm(u, axis=1))
        dv1 = float(dts @ np.sum(np.abs(u), axis=1))
        energy = float(dts @ np.sum(u**2, axis=1))
        tf = float(t[-1] - t[0])
        value = {"fuel": dv, "fuel_l1": dv1, "energy": energy,
                 "time_fuel": (1.0 - w) * tf + w * energy}[kind]
        umax = pb.max_accel_mps2
        viol = float(100.0 * np.max(np.maximum(np.abs(u) - umax, 0.0)) / umax)
        e = sol.terminal_slack
        feasible = bool(np.all(np.abs(e[:3]) <= SLACK_TOL_M)
                        and np.all(np.abs(e[3:]) <= SLACK_TOL_MPS))
        if verify:
            xs = simulate_zoh(pb.mean_motion_radps, x_init, t, u)
            err_r = float(np.linalg.norm(xs[-1, :3] - pb.x_final[:3]))
            err_v = float(np.linalg.norm(xs[-1, 3:] - pb.x_final[3:]))
        else:
            err_r = err_v = float("nan")
        return RendezvousPlan(
            cost=kind, tf_s=tf, t=t, x=sol.x, u=u, cost_value=value, delta_v_mps=dv,
            delta_v_l1_mps=dv1, energy_m2ps3=energy, max_violation_pct=viol,
            terminal_slack=e, final_position_error_m=err_r, final_velocity_error_mps=err_v,
            solve_time_s=sol.solve_time_s, iterations=sol.iterations, status=sol.status,
            solver=self.solver, feasible=feasible,
        )

    def solve_fixed_tf(
        self, tf: float, cost: RendezvousCost | None = None, *, weight_w: float | None = None,
        verify: bool = True,
    ) -> RendezvousPlan:
        """Solve the rendezvous for the fixed final time ``tf`` (N equal intervals).

        Parameters
        ----------
        tf : float
            Final time, s.
        cost : str, optional
            One of :data:`RENDEZVOUS_COSTS` (default: the scenario's).
        weight_w : float, optional
            Weight w of ``time_fuel`` (default: the scenario's); ignored by other costs.
        verify : bool
            Re-simulate the continuous HCW under the controls (final errors are NaN if not).

        Raises
        ------
        RendezvousError
            Invalid arguments (OSQP with ``fuel``, ``tf <= 0``).
        SubproblemError
            The solver failed.
        """
        if not tf > 0.0:
            raise RendezvousError(f"tf must be positive, not {tf!r}")
        return self.solve_on_grid(np.linspace(0.0, tf, self.n_intervals + 1), None, cost,
                                  weight_w=weight_w, verify=verify)

    def _objective(self, plan: RendezvousPlan) -> float:
        """Search objective: J(tf), plus a continuous exact-penalty term where infeasible."""
        if plan.feasible:
            return plan.cost_value
        s = self.scaling.translation
        return plan.cost_value + self.penalty * float(np.sum(np.abs(plan.terminal_slack) / s))

    def search_tf(
        self, tf_min: float | None = None, tf_max: float | None = None, *,
        cost: RendezvousCost = "time_fuel", weight_w: float | None = None,
        samples: int = 16, xatol: float = 0.5,
    ) -> TfSearchResult:
        """Free-final-time search: coarse sweep of fixed-tf solves, then bounded Brent.

        The sweep samples ``samples`` equally spaced tf in ``[tf_min, tf_max]`` (default: the
        scenario's bounds); the refinement searches between the neighbours of the best
        sample, and the best *feasible* sample is returned (re-solved and re-simulated).  J(tf)
        need not be unimodal: the sweep resolves several local minima to its spacing and
        ``local_minima`` reports how many it saw.  Infeasible tf (below the minimum time)
        get J plus the exact penalty of the terminal slack, a continuous extension.

        Raises
        ------
        RendezvousError
            Invalid interval, or no sampled tf is feasible.

        Parameters
        ----------
        tf_min, tf_max : float, optional
            Search interval, s.
        cost : str
            Cost minimized over tf (``time_fuel``; other costs are accepted, e.g. to study
            the fuel optimum's dependence on tf).
        weight_w : float, optional
            Weight w of ``time_fuel`` (default: the scenario's).
        samples : int
            Points of the coarse sweep, both ends included (at least 3).
        xatol : float
            Absolute tf tolerance of the refinement, s.
        """
        t0 = time.perf_counter()
        lo = self.problem.tf_min_s if tf_min is None else float(tf_min)
        hi = self.problem.tf_max_s if tf_max is None else float(tf_max)
        if not 0.0 < lo < hi:
            raise RendezvousError(f"need 0 < tf_min < tf_max, got [{lo}, {hi}]")
        if samples < 3:
            raise RendezvousError(f"samples must be at least 3, not {samples}")
        plans: dict[float, RendezvousPlan] = {}

        def solve(tf: float) -> float:
            p = self.solve_fixed_tf(tf, cost, weight_w=weight_w, verify=False)
            plans[tf] = p
            return self._objective(p)

        grid = np.linspace(lo, hi, samples)
        values = np.array([solve(float(tf)) for tf in grid])
        i = int(np.argmin(values))
        a, b = float(grid[max(i - 1, 0)]), float(grid[min(i + 1, samples - 1)])
        minimize_scalar(solve, bounds=(a, b), method="bounded", options={"xatol": xatol})
        tfs = np.array(sorted(plans))
        obj = np.array([self._objective(plans[tf]) for tf in tfs])
        feasible = np.array([plans[tf].feasible for tf in tfs])
        if not np.any(feasible):
            raise RendezvousError(f"no final time in [{lo}, {hi}] s reaches the final state")
        best_tf = float(tfs[feasible][int(np.argmin(obj[feasible]))])
        best = self.solve_fixed_tf(best_tf, cost, weight_w=weight_w, verify=True)
        interior = (values[1:-1] < values[:-2]) & (values[1:-1] < values[2:])
        return TfSearchResult(
            plan=best, tf_s=tfs, objective=obj, feasible=feasible, n_solves=len(plans) + 1,
            wall_time_s=time.perf_counter() - t0, local_minima=int(np.sum(interior)),
        )


# --------------------------------------------------------------------------------------
# the paper's results and the comparison table


@dataclass(frozen=True)
class PaperResult:
    """One row of Bevilacqua et al. (2008), Table 2 (with the text's case labels)."""

    scenario: str
    weight_w: float
    tf_s: float
    delta_v_mps: float
    max_violation_pct: float
    cpu_pct_of_tf: float | None
    """DMRP CPU time in % of tf on the AMD Athlon 2.6 GHz (MATLAB), where stated."""
    optimal_delta_v_mps: float | None
    """The optimal method's (Guelman & Aleshin 2001) delta-v for these conditions, if given."""
    source: str


_SOURCE = ("Bevilacqua, Romano & Yakimenko (2008), Acta Astronautica, Table 2 and Sec. 7 "
           "(seed 001_d55a8afd7a20861e); Table 2 prints the rows of simulations 1 and 2 "
           "swapped with respect to the text (w = 0.9: 3025 s; w = 0.1: 1982 s)")


def paper_table2() -> tuple[PaperResult, ...]:
    """The paper's Table 2, one row per scenario ``bevilacqua2008_case{1,2,3}``."""
    return (
        PaperResult("bevilacqua2008_case1", 0.9, 3025.0, 0.5, 0.0, 2.9, None, _SOURCE),
        PaperResult("bevilacqua2008_case2", 0.1, 1982.0, 0.898, 5.9, 4.2, None, _SOURCE),
        PaperResult("bevilacqua2008_case3", 0.9, 3033.0, 0.52, 0.0, None, 0.22,
                    _SOURCE + "; optimal 0.22 m/s from Sec. 7.4 (Guelman & Aleshin method)"),
    )


@dataclass(frozen=True)
class RendezvousRow:
    """One comparison row: our optimum of the scenario's cost, the paper's, the fuel optimum."""

    scenario: str
    n_intervals: int
    ours: RendezvousPlan
    """Optimum of the scenario's cost (time_fuel: tf searched)."""
    search: TfSearchResult | None
    paper: PaperResult | None
    resolve_time_s: float
    """Re-solve wall time of ``ours`` at its tf (first, compiling solve excluded), s."""
    fuel_at_paper_tf: RendezvousPlan | None
    """Fuel optimum (cost='fuel', Clarabel) at the paper's tf."""
    fuel_at_our_tf: RendezvousPlan
    """Fuel optimum at the tf of ``ours``."""


def rendezvous_table(
    scenarios: Iterable[Scenario], *, n_intervals: int | None = None,
    solver: SolverName = "clarabel", fuel_n_intervals: int | None = None, samples: int = 16,
) -> list[RendezvousRow]:
    """Solve each scenario and pair it with the paper's row and the fuel optimum.

    The scenario's cost is minimized on ``n_intervals`` (``time_fuel``: tf searched over
    the scenario's bounds; other costs: at the scenario's tf, else the paper's tf); the
    fuel optimum is solved with Clarabel on ``fuel_n_intervals`` (default: the same N)
    without DPP (see :class:`RendezvousPlanner`).  Timings exclude the first (compiling)
    solve.
    """
    paper = {r.scenario: r for r in paper_table2()}
    rows: list[RendezvousRow] = []
    for sc in scenarios:
        pl = RendezvousPlanner(sc, n_intervals, solver)
        ref = paper.get(sc.name)
        search: TfSearchResult | None = None
        if pl.problem.cost == "time_fuel" and pl.problem.tf_s is None:
            pl.solve_fixed_tf(pl.problem.tf_max_s, verify=False)  # compile
            search = pl.search_tf(samples=samples)
            ours = search.plan
        else:
            tf = pl.problem.tf_s or (ref.tf_s if ref else pl.problem.tf_max_s)
            pl.solve_fixed_tf(tf, verify=False)
            ours = pl.solve_fixed_tf(tf)
        resolve = pl.solve_fixed_tf(ours.tf_s, verify=False).solve_time_s
        fp = RendezvousPlanner(sc, fuel_n_intervals or pl.n_intervals, "clarabel", dpp=False)
        fuel_paper = fp.solve_fixed_tf(ref.tf_s, "fuel") if ref is not None else None
        rows.append(RendezvousRow(
            sc.name, pl.n_intervals, ours, search, ref, resolve, fuel_paper,
            fp.solve_fixed_tf(ours.tf_s, "fuel"),
        ))
    return rows


def fuel_grid_convergence(
    scenario: Scenario, tf: float, n_intervals: Sequence[int] = (300, 600, 1200),
) -> tuple[RendezvousPlan, ...]:
    """Fuel optimum (Clarabel, non-DPP solves) at ``tf`` (s) on each grid size."""
    return tuple(RendezvousPlanner(scenario, n, "clarabel", dpp=False).solve_fixed_tf(tf, "fuel")
                 for n in n_intervals)


def _e(x: float) -> str:
    return f"{x:.1e}"


def format_rendezvous_table(rows: Sequence[RendezvousRow]) -> str:
    """Plain-text table of :func:`rendezvous_table` rows (SI units).

    Column groups: ours (cost, tf, Eq. 38 delta-v, max violation, re-solve time and its
    share of tf, whole tf-search time, re-simulated final errors); the paper's Table 2 row
    (with the optimal method's delta-v where given); the fuel optimum at the paper's tf and
    at our tf.
    """
    ours = (f"{'scenario':<21}{'N':>5}{'cost':>10}{'tf s':>8}{'dV m/s':>8}{'viol%':>7}"
            f"{'solve s':>8}{'%tf':>8}{'search s':>9}{'|dr| m':>9}{'|dv| m/s':>9}")
    paper = f"{'tf s':>6}{'dV':>7}{'viol%':>6}{'%tf':>5}{'opt':>6}"
    fuel = f"{'N':>5}{'dV@paper tf':>12}{'|dr| m':>9}{'dV@our tf':>10}"
    groups = (f"{'ours':<{len(ours)}} | {'paper (Table 2)':<{len(paper)}} | "
              f"{'fuel optimum':<{len(fuel)}}")
    lines = [groups, f"{ours} | {paper} | {fuel}", "-" * len(groups)]
    dash = "-"
    for r in rows:
        o, p, f, fo = r.ours, r.paper, r.fuel_at_paper_tf, r.fuel_at_our_tf
        s = r.search.wall_time_s if r.search else float("nan")
        a = (f"{r.scenario:<21}{r.n_intervals:>5}{o.cost:>10}{o.tf_s:>8.1f}"
             f"{o.delta_v_mps:>8.4f}{o.max_violation_pct:>7.1g}{r.resolve_time_s:>8.3f}"
             f"{100 * r.resolve_time_s / o.tf_s:>8.4f}{s:>9.2f}"
             f"{_e(o.final_position_error_m):>9}{_e(o.final_velocity_error_mps):>9}")
        if p is not None:
            cpu = f"{p.cpu_pct_of_tf:>5.1f}" if p.cpu_pct_of_tf is not None else f"{dash:>5}"
            opt = f"{p.optimal_delta_v_mps:>6.2f}" if p.optimal_delta_v_mps else f"{dash:>6}"
            b = f"{p.tf_s:>6.0f}{p.delta_v_mps:>7.3f}{p.max_violation_pct:>6.1f}{cpu}{opt}"
        else:
            b = f"{dash:>{len(paper)}}"
        if f is not None:
            c = f"{f.n_intervals:>5}{f.delta_v_mps:>12.4f}{_e(f.final_position_error_m):>9}"
        else:
            c = f"{fo.n_intervals:>5}{dash:>12}{dash:>9}"
        lines.append(f"{a} | {b} | {c}{fo.delta_v_mps:>10.4f}")
    return "\n".join(lines)


def format_grid_convergence(plans: Sequence[RendezvousPlan]) -> str:
    """Plain-text table of :func:`fuel_grid_convergence`: N, delta-v and its change."""
    lines = [f"{'N':>6}{'dt s':>8}{'dV m/s':>11}{'change m/s':>12}{'solve s':>9}{'|dr| m':>9}"]
    prev: float | None = None
    for p in plans:
        ch = "" if prev is None else f"{p.delta_v_mps - prev:+.2e}"
        lines.append(f"{p.n_intervals:>6}{p.tf_s / p.n_intervals:>8.3f}{p.delta_v_mps:>11.6f}"
                     f"{ch:>12}{p.solve_time_s:>9.3f}{_e(p.final_position_error_m):>9}")
        prev = p.delta_v_mps
    return "\n".join(lines)
