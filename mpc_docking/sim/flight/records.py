"""What a closed-loop docking produced: its summary (:class:`RunSummary`, summary.json),
its per-step log (:class:`RunLog`) and both together with the steps and settings
(:class:`RunResult`), and how they are assembled at the end of a flight."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Literal, get_args

import numpy as np
from numpy.typing import NDArray

from mpc_docking.control.base import ControlStep
from mpc_docking.control.docking import MpcController
from mpc_docking.opt.scp import Trajectory

FloatArray = NDArray[np.float64]


RunStatus = Literal["docked", "point_reached", "not_dockable", "safe_hold", "collision",
                    "timeout", "error"]


RUN_STATUSES: tuple[str, ...] = get_args(RunStatus)
"""Every docking-run status (see the module docstring)."""


def success_status(mode: str | None) -> RunStatus:
    """The status a run of ``mode`` succeeds with: ``point_reached`` in point mode (its
    terminal condition: the docking points only), ``docked`` otherwise (every capture
    tolerance held)."""
    return "point_reached" if mode == "point" else "docked"


@dataclass(frozen=True)
class RunSummary:
    """Outcome figures of a closed-loop run (``summary.json``), SI units."""

    scenario: str
    status: RunStatus
    reason: str
    solver: str
    mode: str
    navigation_noise: bool
    t_dock_s: float
    """The docking time scheduled at the start of the approach, s: the run's, or after an
    observation hold (the approach keeps its duration) that one shifted by the hold; each
    later one (a missed window) is in a ``reschedule`` event; ``t_capture_s`` is the instant
    of contact."""
    t_capture_s: float | None
    docking_position_error_m: float
    docking_velocity_error_mps: float
    attitude_error_deg: float
    """Angle between the servicer port axis and the reversed target port axis at the end
    (the axes' misalignment; the roll is :attr:`roll_error_deg`)."""
    rate_error_degps: float
    """Norm of the inertial angular-velocity difference at the end, deg/s."""
    min_separation_m: float
    keepout_m: float
    delta_v_mps: float
    cost: float
    cost_thrust: float
    cost_torque: float
    solve_time_median_ms: float
    solve_time_p95_ms: float
    solve_time_max_ms: float
    step_time_median_ms: float
    step_time_p95_ms: float
    step_time_max_ms: float
    control_period_s: float
    fallbacks: int
    steps: int
    wall_time_s: float
    max_body_thrust_N: float
    max_torque_Nm: float
    capture: dict[str, dict[str, float | bool]] = field(default_factory=dict)
    """The capture criteria ``position_m``, ``velocity_mps``, ``attitude_deg``,
    ``rate_degps``, ``roll_deg``, and the split of the docking points' errors along and
    across the target's port axis ``axial_m``, ``lateral_m``, ``closing_mps``,
    ``lateral_velocity_mps`` (:func:`~mpc_docking.sim.capture.capture_criteria`):
    ``value``, ``tolerance``, ``required`` (by the mode), ``met``; truth values at contact,
    or at the end of the docking attempt (the abort instant before a hold)."""
    roll_error_deg: float = math.nan
    """Signed roll of the servicer's port frame from the mated clocking at the end, deg."""
    events: list[dict[str, object]] = field(default_factory=list)
    """``{"t_s", "kind", "detail"}`` in time order (kinds: module docstring)."""
    faults: int = 0
    """Faults handled during the run (fallbacks, rejected/missing estimates, thruster
    shortfalls, exceptions)."""
    infeasible_steps: int = 0
    """Steps whose plan missed the docking conditions (terminal slack above tolerance)."""
    t_end_s: float = float("nan")
    """Time the capture criteria were evaluated at (contact, abort or end), s."""
    t_final_s: float = float("nan")
    """Time the simulation ended (after a safe-hold coast), s."""
    safe_hold: dict[str, object] = field(default_factory=dict)
    """The safe hold, if flown: ``t_start_s``, ``burn_force_lvlh_N``, ``burn_s``,
    ``burn_delta_v_mps``, ``predicted_min_separation_m``, ``coast_s``,
    ``truth_min_separation_m``."""
    dockability: dict[str, float] = field(default_factory=dict)
    """Informational figures of the scheduled capture at the start
    (:func:`dockability_figures`)."""
    plant: str = "native"
    """Truth plant flown (``native`` or ``basilisk``, :mod:`mpc_docking.sim.interface`)."""
    solver_fallback_solves: int = 0
    """Subproblems the run's solver ended without an accurate solution that its settings'
    fallback solved again (PIQP's: Clarabel, :data:`~mpc_docking.control.docking.MPC_SETTINGS`);
    not fallback steps (those are :attr:`fallbacks`)."""
    initial_plan: dict[str, object] = field(default_factory=dict)
    """The controller's initial plan at t = 0 (:meth:`MpcController.initialize`: the
    synchronized multi-start's best plan, or point mode's SCP plan) on its horizon grid, as
    :func:`initial_plan_figures` gives it (``cost`` with ``mu_tf t_dock``, ``cost_thrust``,
    ``cost_torque``, ``delta_v_mps``, ``tf_s``, ``n_intervals``, ``mode``); empty when the run
    made none.  The run report holds J against it when no open-loop plan is given.  A plan
    computed in the run also has ``wall_time_s`` and ``compute_time_s`` (the CPU time of
    the thread, s)."""
    navigation: dict[str, object] = field(default_factory=dict)
    """How the run navigated (:meth:`~mpc_docking.sim.flight.navigation.FlightNavigation.
    summary`): ``mode`` (truth, noise, filter), ``estimator``, ``observation_s`` (the hold
    before the approach, s), ``k_sigma``; with the filter also the prior and true inertia,
    the estimated and true ratios, ``final_errors`` (target attitude deg, rates deg/s, log
    inertia ratios; estimate minus truth at the last estimate), ``nees_translation`` and
    ``nees_attitude`` (dof, samples, mean, the chi-square 95 % bounds, the fraction of
    estimates inside them) and ``at_approach_start`` (the k-sigma capture figures, the
    keep-out margin, the rule that ended the observation)."""
    step_cpu_time_median_ms: float = 0.0
    """Median CPU time of the controller thread per step, ms: what the time budget
    (``[mpc] time_budget_s``) is tested against; ``step_time_*`` are wall times."""
    step_cpu_time_p95_ms: float = 0.0
    step_cpu_time_max_ms: float = 0.0


@dataclass
class RunLog:
    """One row per control step (arrays built by :meth:`arrays`)."""

    rows: list[dict[str, object]] = field(default_factory=list)

    def append(self, **row: object) -> None:
        self.rows.append(row)

    def arrays(self) -> dict[str, FloatArray]:
        """Column arrays (strings become fixed-width unicode arrays)."""
        if not self.rows:
            return {}
        return {k: np.array([r[k] for r in self.rows]) for k in self.rows[0]}


@dataclass(frozen=True)
class RunResult:
    """Everything a closed-loop run produced."""

    summary: RunSummary
    log: dict[str, FloatArray]
    """Per-step columns; ``t`` is the start of the step (controls are held on [t, t + Ts),
    states and errors are at its end, t + Ts)."""
    steps: list[ControlStep]
    solver_settings: dict[str, object]
    controller_settings: dict[str, object]
    subproblems: dict[str, FloatArray] | None = None
    """With ``record_subproblems``: ``step`` (record -> control step; the initial plan's
    records belong to step 0), per record ``k`` the SubproblemData fields as
    ``k00012/<field>`` (see :func:`mpc_docking.opt.problem.data_from_record`), and
    ``spec_*`` the subproblem spec."""


def flatten_records(records: list[dict[str, FloatArray]], step: list[int],
                     ctrl: MpcController) -> dict[str, FloatArray]:
    """The recorded subproblems as flat npz arrays (see :attr:`RunResult.subproblems`)."""
    out: dict[str, FloatArray] = {"step": np.array(step, dtype=int)}
    spec = ctrl.subproblem.spec
    out |= {f"spec_{k}": np.array(v) for k, v in asdict(spec).items()}
    for i, rec in enumerate(records):
        out |= {f"k{i:05d}/{name}": value for name, value in rec.items()}
    return out


def timing_stats_ms(steps: list[ControlStep]) -> dict[str, float]:
    """Median, p95 and max of the solve and whole-step wall times and of the step's CPU
    time (the controller thread's, what the time budget is tested against) of ``steps``,
    ms."""
    solve_ms = np.array([s.solve_time_s for s in steps]) * 1e3 if steps else np.zeros(1)
    step_ms = np.array([s.step_time_s for s in steps]) * 1e3 if steps else np.zeros(1)
    cpu_ms = np.array([s.compute_time_s for s in steps]) * 1e3 if steps else np.zeros(1)
    out: dict[str, float] = {}
    for name, ms in (("solve", solve_ms), ("step", step_ms), ("step_cpu", cpu_ms)):
        out[f"{name}_time_median_ms"] = float(np.median(ms))
        out[f"{name}_time_p95_ms"] = float(np.percentile(ms, 95))
        out[f"{name}_time_max_ms"] = float(np.max(ms))
    return out


def initial_plan_figures(ctrl: MpcController, plan: Trajectory,
                         grid: FloatArray) -> dict[str, object]:
    """Cost (``mu_tf tf + mu_v sum dt ||v||^2 + mu_m sum dt ||m||^2``, the closed loop's J),
    its thrust (N^2 s) and torque (N^2 m^2 s) parts and delta-v (m/s) of a plan of the
    controller on its horizon ``grid`` (s; zero-order hold per interval)."""
    m = ctrl.model
    dt = np.diff(grid)
    cost_v = float(dt @ np.sum(plan.v**2, axis=1))
    cost_m = float(dt @ np.sum(plan.m**2, axis=1)) if plan.m is not None else 0.0
    return {"cost": m.mu_tf * float(grid[-1]) + m.mu_v * cost_v + m.mu_m * cost_m,
            "cost_thrust": cost_v, "cost_torque": cost_m,
            "delta_v_mps": float(dt @ np.linalg.norm(plan.v, axis=1)) / m.mass_kg,
            "tf_s": float(grid[-1]), "n_intervals": int(dt.size), "mode": ctrl.mode}


def finite_settings(settings: dict[str, object]) -> dict[str, object]:
    """Settings as JSON can hold them: an infinite limit (``time_budget_s = inf``: no time
    budget) becomes None (``null``: no limit); nested tables likewise."""
    out: dict[str, object] = {}
    for key, value in settings.items():
        if isinstance(value, dict):
            value = finite_settings(value)
        elif isinstance(value, float) and not math.isfinite(value):
            value = None
        out[key] = value
    return out
