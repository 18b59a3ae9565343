"""Solver choice, settings and status handling for the convex subproblems."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

SolverName = Literal["clarabel", "osqp"]
SOLVERS: tuple[SolverName, ...] = ("clarabel", "osqp")
_CVXPY_NAMES = {"clarabel": "CLARABEL", "osqp": "OSQP"}


@dataclass(frozen=True)
class SolverSettings:
    """Settings of one convex solver, keyword-only and validated.

    Attributes
    ----------
    name : {"clarabel", "osqp"}
        Clarabel (interior point, QP and SOCP) or OSQP (ADMM, QP only).
    eps : float
        Absolute and relative feasibility/optimality tolerance handed to the solver.
    max_iter : int
        Iteration limit.
    polish : bool
        OSQP only: polish the ADMM solution by an active-set refinement (needed for the
        1e-6 m docking accuracy).
    """

    name: SolverName = "clarabel"
    eps: float = 1e-8
    max_iter: int = 0
    polish: bool = True

    def __post_init__(self) -> None:
        if self.name not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}, not {self.name!r}")
        if not self.eps > 0.0:
            raise ValueError(f"eps must be positive, not {self.eps!r}")

    @property
    def cvxpy_name(self) -> str:
        """The solver's name in cvxpy."""
        return _CVXPY_NAMES[self.name]

    def cvxpy_options(self) -> dict[str, Any]:
        """Keyword arguments for ``cvxpy.Problem.solve``."""
        if self.name == "osqp":
            return {
                "eps_abs": self.eps, "eps_rel": self.eps, "polish": self.polish,
                "max_iter": self.max_iter or 20000, "adaptive_rho": True,
            }
        return {
            "tol_gap_abs": self.eps, "tol_gap_rel": self.eps, "tol_feas": self.eps,
            "max_iter": self.max_iter or 200,
        }


def default_settings(name: SolverName) -> SolverSettings:
    """Settings that reach the planner's accuracy with each solver."""
    if name == "osqp":
        return SolverSettings(name="osqp", eps=1e-7, polish=True)
    return SolverSettings(name="clarabel", eps=1e-8)


ACCEPTED_STATUSES = ("optimal", "optimal_inaccurate")
"""cvxpy statuses whose primal solution is used; anything else is a solver failure."""
