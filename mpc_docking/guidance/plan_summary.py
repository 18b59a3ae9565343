"""A docking plan's figures (:class:`PlanSummary`, what ``summary.json`` holds) and the
tolerances its verification holds it to: the plan job (:mod:`mpc_docking.jobs.plan`) fills
them, the plan report reads them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from mpc_docking.models.keepout import KEEPOUT_TOLERANCE_M

PAPER_TABLE2_S = {50: 105.0, 210: 2 * 3600 + 52 * 60 + 9.0, 420: 7 * 3600 + 44 * 60 + 26.0}
"""Michael et al. (2013), Table 2: OCPID-DAE1 SQP computing times, s."""
TOLERANCES = {
    "docking_position_error_m": 1e-6,
    "docking_velocity_error_mps": 1e-7,
    "min_separation_margin_m": -KEEPOUT_TOLERANCE_M,
    "bound_rtol": 1e-6,
}
"""Verification tolerances of the re-simulated plan (position, velocity, keep-out margin).
The keep-out margin is the one rule of :mod:`mpc_docking.models.keepout` (a run's collision
tolerance too); the docking errors are the plan's own terminal condition met to the
discretization's digits, not the closed loop's capture tolerances (a run's page 1)."""


@dataclass(frozen=True)
class PlanSummary:
    """The figures of one plan, as written to ``summary.json`` (SI units)."""

    scenario: str
    scenario_file: str
    """The scenario file as given; a copy is written beside the results as scenario.toml."""
    attitude_frame: str
    status: str
    """``converged`` (the SCP's convergence test on an accurate solve), ``stalled`` (the
    trust weight at its bound without an accurate small step) or ``not_converged``
    (iteration limit); :attr:`scp_reason` says why.  ``verified`` checks the re-simulation."""
    verified: bool
    """Re-simulation within the verification tolerances (docking errors, keep-out, bounds)."""
    N: int
    solver: str
    iterations: int
    """SCP iterations on the grid N (after the coarse-grid ones, if any)."""
    coarse_iterations: int
    """SCP iterations of the coarse-to-fine continuation's coarse-grid solve (0: none)."""
    solve_time_s: float
    """Wall time of the whole plan (problem build and compile, tf search), s."""
    resolve_time_s: float
    """Wall time of a second fixed-tf solve with the problem already built, s."""
    cost: float
    cost_thrust: float
    cost_torque: float
    tf_s: float
    tf_free: bool
    delta_v_mps: float
    docking_position_error_m: float
    docking_velocity_error_mps: float
    min_separation_m: float
    keepout_m: float
    max_body_thrust_N: float
    max_torque_Nm: float
    max_violation: float
    """Largest nonlinear constraint violation of the discrete solution."""
    paper_time_s: float | None
    """The paper's Table 2 computing time for this N, if listed, s."""
    tf_search_tf_s: list[float]
    tf_search_cost: list[float]
    tf_search_converged: list[bool]
    """Per search sample: converged (sweep points to the screening tolerances), or not
    (capped or abandoned: its cost is no optimum)."""
    tf_search_n_intervals: int | None
    created_utc: str
    """When the plan was computed (ISO 8601, UTC); the report's date."""
    solver_settings: dict[str, Any]
    scp_settings: dict[str, Any]
    scp_history: list[dict[str, Any]]
    """One entry per SCP iteration of the final plan (``ScpIteration`` fields)."""
    scp_reason: str = ""
    """Why the final plan's SCP ended unconverged (empty when converged)."""
    mode: str = "point"
    """Docking conditions of the plan: ``point`` (the docking points meet, the paper's) or
    ``synchronized`` (also the port frames mated and the angular velocities equal at tf:
    the multi-start of :func:`mpc_docking.guidance.synchronized.plan_synchronized`, the closed
    loop's default conditions)."""
    verification: str = ""
    """Why the plan is not verified: each failed check with its figures (empty when
    verified; :func:`verification_failures`)."""
    fallback_solves: int = 0
    """Subproblems the solver ended without an accurate solution that the settings'
    ``fallback`` (Clarabel, for the point-mode planner's PIQP) solved again: the tf search,
    the plan and its re-solve, on the plan's grid and its coarse grid (the ``compare``
    grids' plans are not counted)."""


SYNC_TOLERANCES = {"attitude_rad": 1e-5, "rate_radps": 1e-6}
"""Verification tolerances of a synchronized plan's terminal conditions at tf in the
re-simulation: port misalignment and angular-velocity mismatch.  Ten times the finishing
SCP's violation tolerance (``MultiStartSettings.tol_violation`` = 1e-6 rad, rad/s) for the
angle, which is the arccos of a near-1 product and so loses half the digits of the
re-simulation; the rate as the SCP's tolerance itself."""
