"""Solver choice, settings and status handling for the convex subproblems.

:data:`SOLVERS` (the arguments of :data:`SolverName`) is the one list of the solvers a user
can choose: every ``--solver`` flag (choices and help), the API's validation, the campaign,
``bench`` and :class:`SolverSettings` take it from here, and it is tested equal to the
direct backends of :data:`mpc_docking.opt.backends.REGISTRY`.  What a solver needs here
besides its backend file: its name in :data:`SolverName`, a row of :data:`SOLVER_INFO`
(cvxpy name, the module it imports, the install hint) and its settings in
:data:`DEFAULT_SETTINGS` (both tables keyed by name, checked complete by the tests).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, Literal, get_args

from mpc_docking.errors import MpcDockingError
from mpc_docking.util.lazy import installed

SolverName = Literal["clarabel", "osqp", "piqp"]
SOLVERS: tuple[SolverName, ...] = get_args(SolverName)
"""The solvers a user can choose (the direct backends, the default first)."""


@dataclass(frozen=True)
class SolverInfo:
    """What the package knows of one solver besides its backend."""

    title: str
    """The solver's name in messages."""
    cvxpy_name: str
    """The solver's name in cvxpy."""
    module: str
    """The Python module the backend imports (checked before any work)."""
    install: str
    """How to install it."""
    summary: str
    """A few words for the ``--solver`` help."""


SOLVER_INFO: dict[SolverName, SolverInfo] = {
    "clarabel": SolverInfo("Clarabel", "CLARABEL", "clarabel", "pip install clarabel",
                           "interior point, QP and SOCP"),
    "osqp": SolverInfo("OSQP", "OSQP", "osqp", "pip install osqp", "ADMM, QP only"),
    "piqp": SolverInfo("PIQP", "PIQP", "piqp", "pip install piqp",
                       "proximal interior point, QP only"),
}
"""Per solver: title, cvxpy name, module, install hint, help text."""


class SolverUnavailableError(MpcDockingError):
    """The chosen solver is not installed (a usage error: exit status 2 on the CLI)."""


def check_solver_name(name: object) -> SolverName:
    """``name`` as a :data:`SolverName`; :class:`ValueError` naming the choices otherwise."""
    if not isinstance(name, str) or name not in SOLVERS:
        raise ValueError(f"solver must be one of {', '.join(SOLVERS)}, not {name!r}")
    return name


def not_installed_message(name: SolverName) -> str:
    """The one line that says solver ``name`` is absent and how to install it."""
    info = SOLVER_INFO[name]
    return f"{info.title} is not installed: {info.install}"


def require_solver(name: str) -> SolverName:
    """Check ``name`` is a choosable solver (:class:`ValueError`) and installed
    (:class:`SolverUnavailableError`, one line with the install hint), before any work.

    The module is found, not imported (the command line answers before any solver loads);
    a broken installation fails when the solver is first used, as an error of the job."""
    solver = check_solver_name(name)
    if not installed(SOLVER_INFO[solver].module):
        raise SolverUnavailableError(not_installed_message(solver))
    return solver


def installed_solvers() -> tuple[SolverName, ...]:
    """The solvers of :data:`SOLVERS` whose module imports here."""
    out: list[SolverName] = []
    for name in SOLVERS:
        try:
            out.append(require_solver(name))
        except SolverUnavailableError:
            pass
    return tuple(out)


def solver_help(default: str = "clarabel") -> str:
    """The ``--solver`` help: every choice with its summary, and the default."""
    return ("convex solver: " + "; ".join(f"{n} ({SOLVER_INFO[n].summary})" for n in SOLVERS)
            + f" (default: {default})")


CLARABEL_REFINEMENT_TOL = 1e-10
"""Relative and absolute tolerance of Clarabel's iterative refinement of the KKT solves."""


@dataclass(frozen=True)
class SolverSettings:
    """Settings of one convex solver, keyword-only and validated.

    Attributes
    ----------
    name : {"clarabel", "osqp", "piqp"}
        One of :data:`SOLVERS`: Clarabel (interior point, QP and SOCP), OSQP (ADMM, QP
        only) or PIQP (proximal interior point, QP only).
    eps : float
        Absolute and relative feasibility/optimality tolerance handed to the solver.
    max_iter : int
        Iteration limit (0: the solver's default here, 200 for Clarabel, 20 000 for OSQP,
        250 for PIQP).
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
    reuse_scaling : bool
        PIQP only: a data update keeps the Ruiz equilibration computed at set-up
        (``preconditioner_reuse_on_update``) instead of computing it again -- for a sequence
        of subproblems of one structure and similar magnitudes, as the controller's steps.
    fallback : SolverSettings, optional
        The solver and settings that solve a subproblem again when this solver ends it
        without an accurate solution (status not ``optimal``); its result is used
        (:meth:`~mpc_docking.opt.direct.DirectSubproblem.solve`).  None: no second solve.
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
    reuse_scaling: bool = False
    fallback: SolverSettings | None = None

    def __post_init__(self) -> None:
        check_solver_name(self.name)
        if not self.eps > 0.0:
            raise ValueError(f"eps must be positive, not {self.eps!r}")
        if not self.rho > 0.0:
            raise ValueError(f"rho must be positive, not {self.rho!r}")
        if self.max_iter_rescue < 0:
            raise ValueError(f"max_iter_rescue must be >= 0, not {self.max_iter_rescue!r}")
        if not self.accept_residual >= 0.0:
            raise ValueError(f"accept_residual must be >= 0, not {self.accept_residual!r}")
        if self.fallback is not None and (self.fallback.name == self.name
                                          or self.fallback.fallback is not None):
            raise ValueError("a fallback must be another solver, without a fallback of its own")

    @property
    def cvxpy_name(self) -> str:
        """The solver's name in cvxpy."""
        return SOLVER_INFO[self.name].cvxpy_name

    def cvxpy_options(self) -> dict[str, Any]:
        """Keyword arguments for ``cvxpy.Problem.solve`` (also the direct backends' options)."""
        extra: dict[str, Any] = {"ignore_dpp": True} if self.ignore_dpp else {}
        return {**_CVXPY_OPTIONS[self.name](self), **extra}


def _osqp_options(s: SolverSettings) -> dict[str, Any]:
    return {"eps_abs": s.eps, "eps_rel": s.eps, "polishing": s.polish,
            "max_iter": s.max_iter or 20000, "adaptive_rho": True, "rho": s.rho,
            "polish_refine_iter": 10, "adaptive_rho_interval": 50}


def _clarabel_options(s: SolverSettings) -> dict[str, Any]:
    # iterative refinement of each KKT solve to 1e-10 instead of Clarabel's default
    # 1e-13 / 1e-12: the same iterates and solution at half the time (measured on the
    # seed's N = 210 subproblem: 24 interior-point iterations, 51 ms against 104 ms)
    return {"tol_gap_abs": s.eps, "tol_gap_rel": s.eps, "tol_feas": s.eps,
            "max_iter": s.max_iter or 200, "iterative_refinement_enable": s.refine,
            "iterative_refinement_reltol": CLARABEL_REFINEMENT_TOL,
            "iterative_refinement_abstol": CLARABEL_REFINEMENT_TOL}


PIQP_DEFAULT_MAX_ITER = 250
"""PIQP's iteration limit when the settings give none (its own default)."""


def piqp_options(s: SolverSettings) -> dict[str, Any]:
    """PIQP's settings (also cvxpy's keywords): ``eps`` for the residuals and the duality
    gap, absolute and relative, as for Clarabel; the scaling kept on updates if
    ``reuse_scaling``."""
    reuse = {"preconditioner_reuse_on_update": True} if s.reuse_scaling else {}
    return {"eps_abs": float(s.eps), "eps_rel": float(s.eps),
            "eps_duality_gap_abs": float(s.eps), "eps_duality_gap_rel": float(s.eps),
            "max_iter": int(s.max_iter or PIQP_DEFAULT_MAX_ITER), **reuse}


_CVXPY_OPTIONS: dict[SolverName, Callable[[SolverSettings], dict[str, Any]]] = {
    "clarabel": _clarabel_options, "osqp": _osqp_options, "piqp": piqp_options,
}


DEFAULT_SETTINGS: dict[SolverName, SolverSettings] = {
    "clarabel": SolverSettings(name="clarabel", eps=1e-8),
    "osqp": SolverSettings(name="osqp", eps=1e-5, polish=True, max_iter=5000,
                           accept_residual=1e-4),
    "piqp": SolverSettings(name="piqp", eps=1e-8),
}
"""The settings of :func:`default_settings`, by solver."""


def default_settings(name: SolverName) -> SolverSettings:
    """Settings that reach the planner's accuracy with each solver (:data:`DEFAULT_SETTINGS`).

    Clarabel and PIQP: tolerance 1e-8 (PIQP at 1e-8 solved the 51 recorded tumbling-target
    MPC subproblems within 8.5e-8 of the 1e-10 Clarabel reference's objective).
    OSQP: tolerance 1e-5 ends the staged solve (the solution is normally a polished KKT
    point found at 1e-3 or 1e-4, see :func:`~mpc_docking.opt.backends.osqp.staged_osqp_solve`);
    at most 5000 ADMM iterations (about 0.15 s at N = 30, 0.25 s at N = 50), a solve that
    hits them being used when its residuals are below 1e-4, so that an MPC step of two
    solves stays within its 1 s budget.
    """
    return DEFAULT_SETTINGS[check_solver_name(name)]


def planner_solver_settings(name: SolverName) -> SolverSettings:
    """:func:`default_settings` for the open-loop planner: Clarabel without iterative
    refinement on the directly assembled data (:mod:`mpc_docking.opt.direct`; measured on
    the seed, interleaved on a busy machine: N = 50 0.43 s against 0.55 s with refinement,
    N = 210 1.30 s against 1.82 s, the same SCP iterations); PIQP with those Clarabel
    settings as its ``fallback`` (a subproblem PIQP ends without an accurate solution, e.g.
    at its iteration cap on a stalled duality gap, is solved again by Clarabel)."""
    return with_changes(default_settings(name), PLANNER_SETTINGS.get(name, {}),
                        planner_solver_settings)


PLANNER_SETTINGS: dict[str, dict[str, Any]] = {
    "clarabel": {"refine": False},
    "osqp": {"refine": False},
    "piqp": {"fallback": "clarabel"},
}
"""The open-loop planner's changes to :func:`default_settings`, by solver (a table for
:func:`with_changes`)."""


def with_changes(base: SolverSettings, changes: dict[str, Any],
                 settings_of: Callable[[SolverName], SolverSettings]) -> SolverSettings:
    """``base`` with ``changes``, a row of a per-solver table of :class:`SolverSettings`
    fields (the planner's, the controllers'); a ``fallback`` named by its solver becomes
    that solver's ``settings_of(name)`` (the same table's settings)."""
    row = dict(changes)
    if isinstance(row.get("fallback"), str):
        row["fallback"] = settings_of(row["fallback"])
    return replace(base, **row)


POINT_PLAN_SOLVER: SolverName = "piqp"
"""The default solver of the point-mode planner (:class:`~mpc_docking.guidance.planner.Planner`:
``mpc-docking plan`` in point mode, its tf search, ``bench plan``); the synchronized plan
and the 3-DOF rendezvous default to Clarabel (:func:`plan_solver`), the docking MPC to
:data:`MPC_SOLVER`.

Measured on the seed and ``tumbling_target`` (fixed-tf plans at tf = 150..600 s every 50 s,
N = 50 and 210, each solver in turn): the same SCP iterations and costs equal to 1e-8 on
the well-posed cases (where the paths part, neither solver is systematically better: a
local optimum 1e-3 apart either way), PIQP's plan in 0.52-1.06 of Clarabel's time, about
0.75 typically (the N = 210 subproblem: 4436 variables, 0.05 s per solve against 0.08-0.1
s); the global tf search of ``bench plan``: the same tf* and J* (equal to 1e-9 with the
fallback, which re-solved one or two of its subproblems), 5.4-5.6 s against 6.9-7.2 s."""

MPC_SOLVER: SolverName = "piqp"
"""The default solver of the dof-6 docking MPC's control steps without an approach corridor
(:func:`mpc_solver`: ``run``, ``campaign``, ``crossval``, :func:`~mpc_docking.api.fly`),
with Clarabel as its fallback for a subproblem PIQP ends inaccurately
(:data:`~mpc_docking.control.docking.MPC_SETTINGS`); the controller's initial plan stays on
Clarabel (:meth:`~mpc_docking.control.docking.MpcController.initialize`).

Measured (2026-12-17, synchronized mode, each case flown twice per solver in one process,
alternating): the main job, the paper's seed, the short test case and the three targets the
controller was not tuned on (triaxial, 3.4 deg/s tumble, drift start) docked with both
solvers with the same capture errors (to 4 digits) and costs (to the printed 1e-6); PIQP's
step median 0.74-0.83 of Clarabel's, the whole run's CPU 0.92-0.96 (the multi-start is the
same Clarabel)."""


def plan_solver(mode: str, dof: int = 6) -> SolverName:
    """The default solver of a plan: :data:`POINT_PLAN_SOLVER` for a dof-6 point-mode plan,
    Clarabel otherwise (a synchronized plan, a 3-DOF rendezvous)."""
    return POINT_PLAN_SOLVER if dof == 6 and mode == "point" else "clarabel"


def mpc_solver(dof: int = 6, *, corridor: bool = False) -> SolverName:
    """The default solver of a closed loop: :data:`MPC_SOLVER` for a dof-6 docking, Clarabel
    for one with an approach corridor (a second-order cone, which a QP-only solver gets as a
    polyhedral inner approximation: measured on the short test case, point mode, 20 deg
    corridor, PIQP's closed loop cost 8.29 against Clarabel's 7.64 on the exact cone) and
    for a 3-DOF rendezvous (its ``fuel`` cost is an SOCP)."""
    return MPC_SOLVER if dof == 6 and not corridor else "clarabel"


ACCEPTED_STATUSES = ("optimal", "optimal_inaccurate")
"""cvxpy statuses whose primal solution is used; anything else is a solver failure."""
