"""The convex subproblem the planner and the controllers solve: one description, many backends.

:class:`DirectSubproblem` keeps the interface the SCP and the controllers use (``spec``,
``scaling``, ``recorder``, :meth:`~DirectSubproblem.update`, :meth:`~DirectSubproblem.solve`,
:meth:`~DirectSubproblem.set_primal_guess`); behind it the subproblem is written once, block
by block (:mod:`mpc_docking.opt.blocks`), assembled for the cone kinds of the chosen backend
(:mod:`mpc_docking.opt.backends`: OSQP and Clarabel on the sparse data, any cvxpy solver as
the reference), and solved with the backend's lifecycle: set up once per structure and
settings, then values-only updates with a fixed sparsity pattern.

Every spec goes this way (no whitelist): a block whose cone kind the backend cannot solve
(the l2 thrust cost's cones with OSQP) is an error, never a silent omission, and a block
with a choice of forms (the corridor: cones, or their polyhedral inner approximation) takes
the one the backend accepts.

Why the direct data (measured on the tumbling-target closed loop, N = 30, per solve):
through a compiled cvxpy problem the parameter assignment took ~4 ms, canonicalization and
the inverse of the reduction chain ~5 ms, and the auxiliary variables of the
``sum_squares(multiply(w, dz))`` terms doubled the KKT system, so that the whole solve took
~17 ms against ~6 ms for Clarabel on the direct data.
"""

from __future__ import annotations

import time

import numpy as np

from mpc_docking.opt.backends import Backend, BackendResult, check_accepts, make
from mpc_docking.opt.backends.base import finite
from mpc_docking.opt.blocks import ConicProblem, Description
from mpc_docking.opt.problem import (
    FloatArray,
    Scaling,
    SolveStatus,
    SubproblemData,
    SubproblemError,
    SubproblemSolution,
    SubproblemSpec,
    record_data,
)
from mpc_docking.opt.scp import Trajectory
from mpc_docking.opt.solvers import SolverSettings


class DirectSubproblem:
    """The subproblem of one spec on the backends (module docstring).

    ``backend``: a backend (or its name, e.g. ``cvxpy:clarabel``) to use whatever the
    settings' solver, for checks and studies; default: the settings' solver (``osqp`` or
    ``clarabel``), each made on first use.
    """

    def __init__(self, spec: SubproblemSpec, scaling: Scaling | None = None, *,
                 backend: str | Backend | None = None) -> None:
        self.spec = spec
        self.scaling = scaling or Scaling()
        self.description = Description(spec, self.scaling)
        self.recorder: list[dict[str, FloatArray]] | None = None
        """With a list: a copy of every data set is appended to it at :meth:`update`, so that
        a solver study can re-solve the exact corpus (:func:`~mpc_docking.opt.problem.
        data_from_record`)."""
        self._backends: dict[str, tuple[Backend, SolverSettings | None, object]] = {}
        self.backend_name: str | None = None
        if isinstance(backend, str):
            self.backend_name = backend
        elif backend is not None:
            self.backend_name = backend.name
            self._backends[backend.name] = (backend, None, None)
        self._data: SubproblemData | None = None
        self._guess: Trajectory | None = None
        self.last_problem: ConicProblem | None = None
        """The problem of the last solve (for checks and studies)."""
        self.last_result: BackendResult | None = None
        """The backend's result of the last solve (internal units)."""
        self.fallback_solves = 0
        """Solves whose data the settings' ``fallback`` solved again (:meth:`solve`)."""

    def update(self, d: SubproblemData) -> None:
        """Set the physical data of the next solve (assembled at :meth:`solve`)."""
        if self.recorder is not None:
            self.recorder.append(record_data(d))
        self._data = d

    def reset(self) -> None:
        """Drop every backend workspace, warm start and pending data (a reused subproblem
        then solves as a fresh one: a campaign's runs must not depend on their order)."""
        self._backends = {}  # made again by name on the next solve
        self._data = self._guess = None
        self.last_problem = self.last_result = None
        self.fallback_solves = 0

    def set_primal_guess(self, traj: Trajectory | None) -> None:
        """A primal warm start (physical units) for the next solve only (OSQP)."""
        self._guess = traj

    def backend(self, settings: SolverSettings) -> Backend:
        """The backend that solves with ``settings`` (made on first use)."""
        return self._made(self.backend_name or settings.name, settings)

    def _made(self, name: str, settings: SolverSettings) -> Backend:
        if name not in self._backends:
            self._backends[name] = (make(name), settings, None)
        return self._backends[name][0]

    def _solve_with(self, name: str, settings: SolverSettings, d: SubproblemData,
                    guess: Trajectory | None) -> tuple[Backend, ConicProblem, BackendResult]:
        """Assemble ``d`` for backend ``name``, set it up (new structure or settings) or
        update its values, warm-start it where it can, and solve."""
        backend = self._made(name, settings)
        prob = self.description.assemble(d, backend.cones)
        check_accepts(backend, prob)
        if not (finite(prob.A_vals, prob.p, prob.q, prob.G_vals, prob.h)
                and not np.isnan(prob.lo).any() and not np.isnan(prob.hi).any()):
            raise SubproblemError("the subproblem's data hold NaN or inf (a diverged "
                                  "linearization or reference): not solved")
        _, kept, pattern = self._backends[name]
        if pattern is not prob.pattern or kept != settings:
            backend.setup(prob, settings)
            self._backends[name] = (backend, settings, prob.pattern)
        else:
            backend.update(prob)
        if guess is not None:
            backend.warm_start(self.description.deviation(guess.x, guess.v, guess.xa, guess.m,
                                                          prob), None)
        return backend, prob, backend.solve()

    def solve(self, settings: SolverSettings) -> SubproblemSolution:
        """Solve the data of the last :meth:`update` (warm-started where the backend can).

        When the solve ends without an accurate solution (status not ``optimal``) and the
        settings name a ``fallback``, the same data are solved again by the fallback's
        backend, whose result is used (counted in :attr:`fallback_solves`).

        Raises
        ------
        SubproblemError
            If the backend cannot solve a block's cone kind, or ends with a status whose
            point is not usable (:class:`~mpc_docking.opt.problem.SolveStatus`).
        """
        d = self._data
        if d is None:
            raise SubproblemError("solve before any update: no subproblem data")
        t0 = time.perf_counter()
        guess, self._guess = self._guess, None
        backend, prob, res = self._solve_with(self.backend_name or settings.name, settings,
                                              d, guess)
        fb = settings.fallback
        if fb is not None and res.status is not SolveStatus.OPTIMAL:
            self.fallback_solves += 1
            backend, prob, res = self._solve_with(fb.name, fb, d, None)
        self.last_problem, self.last_result = prob, res
        if not res.status.usable or not finite(res.z):
            raise SubproblemError(f"{backend.name} returned status {res.detail!r}")
        elapsed = time.perf_counter() - t0
        return self.description.solution(res.z, prob, d, res.status.value, elapsed,
                                         res.iterations)
