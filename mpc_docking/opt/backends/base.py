"""The backend lifecycle and its typed result.

A backend solves a :class:`~mpc_docking.opt.blocks.ConicProblem` and nothing else: it
:meth:`~Backend.accepts` the cone kinds it can solve, is :meth:`~Backend.setup` once for a
problem's structure, :meth:`~Backend.update` s values only (the pattern is fixed by the
spec), takes a :meth:`~Backend.warm_start` and :meth:`~Backend.solve` s into a
:class:`BackendResult` with a :class:`~mpc_docking.opt.problem.SolveStatus`.  Every row and
cone of the problem goes into the solver's data; :meth:`~Backend.emitted` names the blocks
whose rows, cones and costs the solver's problem holds (tested equal to the description's).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from mpc_docking.opt.blocks import ConicProblem
from mpc_docking.opt.problem import ConeKind, FloatArray, SolveStatus, SubproblemError
from mpc_docking.opt.solvers import SolverSettings


@dataclass(frozen=True)
class BackendResult:
    """One solve: status, primal (internal units) and dual points, diagnostics."""

    status: SolveStatus
    z: FloatArray
    y: FloatArray
    iterations: int
    solve_time_s: float
    """Solver time (the data update excluded), s."""
    detail: str = ""
    """The solver's own status text."""


class Backend(Protocol):
    """One solver path (module docstring)."""

    name: str
    cones: frozenset[ConeKind]
    """The cone kinds this backend solves."""
    primal_warm_start: bool
    """Whether :meth:`warm_start` uses a primal point (a first-order method does; an
    interior-point method starts from its own central point and ignores it): the controller
    builds one only for such a backend."""

    def setup(self, prob: ConicProblem, settings: SolverSettings) -> None: ...

    def update(self, prob: ConicProblem) -> None: ...

    def warm_start(self, z: FloatArray | None, y: FloatArray | None) -> None: ...

    def solve(self) -> BackendResult: ...

    def emitted(self) -> set[str]: ...


def check_accepts(backend: Backend, prob: ConicProblem) -> None:
    """Raise :class:`SubproblemError` when ``prob`` has a cone kind ``backend`` cannot
    solve (never drop a block silently)."""
    missing = prob.kinds - backend.cones
    if missing:
        names = ", ".join(sorted(k.value for k in missing))
        raise SubproblemError(
            f"{backend.name} cannot solve {names} constraints (a {names} block of this "
            f"subproblem); use a solver that accepts them, e.g. clarabel")


def tags_of(prob: ConicProblem, rows: bool = True, cones: bool = True) -> set[str]:
    """The block tags of a problem's rows and cones, and of its cost terms."""
    pat = prob.pattern
    out = set(pat.cost_tags)
    if rows:
        out |= {t for t, _, n in pat.row_tags if n}
    if cones:
        out |= {t for t, _, n in pat.cone_tags if n}
    return out


def finite(*arrays: FloatArray) -> bool:
    return all(bool(np.isfinite(a).all()) for a in arrays)
