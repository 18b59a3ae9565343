"""Solver choice, settings and status handling for the convex subproblems."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Literal

SolverName = Literal["clarabel", "osqp"]
SOLVERS: tuple[SolverName, ...] = ("clarabel", "osqp")
_CVXPY_NAMES = {"clarabel": "CLARABEL", "osqp": "OSQP"}
CLARABEL_REFINEMENT_TOL = 1e-10
"""Relative and absolute tolerance of Clarabel's iterative refinement of the KKT solves."""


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
        Iteration limit (0: the solver's default here, 200 for Clarabel, 20 000 for OSQP).
    polish : bool
        OSQP only: polish the ADMM solution by an active-set refinement (needed for the
        1e-6 m docking accuracy); handed to OSQP >= 1 as ``polishing``.
    ignore_dpp : bool
        Canonicalize every solve afresh instead of re-using the compiled DPP problem (cvxpy
        ``ignore_dpp``): the DPP compilation of a large SOCP can take longer than many
        plain solves.
    rho : float
        OSQP only: initial ADMM step size (adapted during the solve).
    accept_residual : float
        OSQP only: a solve that hits ``max_iter`` is still used (status
        ``optimal_inaccurate``) when its primal and dual residuals are at most this
        (0: never), or when a looser stage of the staged solve was solved before.  The
        SCP's merit test guards against a poor step (an inaccurate solve's candidate is
        never taken when it predicts an increase and is worse).
    max_iter_rescue : int
        OSQP only: when ``max_iter`` ends a solve that solved no stage of the staged
        tolerances, with residuals above ``accept_residual``, ADMM goes on from its
        iterate up to this many iterations in all before the solve fails
        (0: no rescue).  Keeps the cap for the easy solves and a chance for the hard ones.
    refine : bool
        Clarabel only: iterative refinement of the KKT solves (to
        :data:`CLARABEL_REFINEMENT_TOL`).
    """

    name: SolverName = "clarabel"
    eps: float = 1e-8
    max_iter: int = 0
    polish: bool = True
    ignore_dpp: bool = False
    rho: float = 0.1
    accept_residual: float = 0.0
    refine: bool = True
    max_iter_rescue: int = 0

    def __post_init__(self) -> None:
        if self.name not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}, not {self.name!r}")
        if not self.eps > 0.0:
            raise ValueError(f"eps must be positive, not {self.eps!r}")
        if not self.rho > 0.0:
            raise ValueError(f"rho must be positive, not {self.rho!r}")
        if self.max_iter_rescue < 0:
            raise ValueError(f"max_iter_rescue must be >= 0, not {self.max_iter_rescue!r}")
        if not self.accept_residual >= 0.0:
            raise ValueError(f"accept_residual must be >= 0, not {self.accept_residual!r}")

    @property
    def cvxpy_name(self) -> str:
        """The solver's name in cvxpy."""
        return _CVXPY_NAMES[self.name]

    def cvxpy_options(self) -> dict[str, Any]:
        """Keyword arguments for ``cvxpy.Problem.solve``."""
        extra: dict[str, Any] = {"ignore_dpp": True} if self.ignore_dpp else {}
        if self.name == "osqp":
            return {
                "eps_abs": self.eps, "eps_rel": self.eps, "polishing": self.polish,
                "max_iter": self.max_iter or 20000, "adaptive_rho": True, "rho": self.rho,
                "polish_refine_iter": 10, "adaptive_rho_interval": 50,
                **extra,
            }
        # iterative refinement of each KKT solve to 1e-10 instead of Clarabel's default
        # 1e-13 / 1e-12: the same iterates and solution at half the time (measured on the
        # seed's N = 210 subproblem: 24 interior-point iterations, 51 ms against 104 ms)
        return {
            "tol_gap_abs": self.eps, "tol_gap_rel": self.eps, "tol_feas": self.eps,
            "max_iter": self.max_iter or 200, "iterative_refinement_enable": self.refine,
            "iterative_refinement_reltol": CLARABEL_REFINEMENT_TOL,
            "iterative_refinement_abstol": CLARABEL_REFINEMENT_TOL, **extra,
        }


def default_settings(name: SolverName) -> SolverSettings:
    """Settings that reach the planner's accuracy with each solver.

    OSQP: tolerance 1e-5 ends the staged solve (the solution is normally a polished KKT
    point found at 1e-3 or 1e-4, see :func:`~mpc_docking.opt.backends.osqp.staged_osqp_solve`);
    at most 5000 ADMM iterations (about 0.15 s at N = 30, 0.25 s at N = 50), a solve that
    hits them being used when its residuals are below 1e-4, so that an MPC step of two
    solves stays within its 1 s budget.
    """
    if name == "osqp":
        return SolverSettings(name="osqp", eps=1e-5, polish=True, max_iter=5000,
                              accept_residual=1e-4)
    return SolverSettings(name="clarabel", eps=1e-8)


def planner_solver_settings(name: SolverName) -> SolverSettings:
    """:func:`default_settings` for the open-loop planner: Clarabel without iterative
    refinement on the directly assembled data (:mod:`mpc_docking.opt.direct`; measured on
    the seed, interleaved on a busy machine: N = 50 0.43 s against 0.55 s with refinement,
    N = 210 1.30 s against 1.82 s, the same SCP iterations)."""
    return replace(default_settings(name), refine=False)


ACCEPTED_STATUSES = ("optimal", "optimal_inaccurate")
"""cvxpy statuses whose primal solution is used; anything else is a solver failure."""
