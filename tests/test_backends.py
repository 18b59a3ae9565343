"""One description, many backends: every block is in every backend's problem, a block a
backend cannot solve is an error (never a silent omission), and the backends agree with a
high-accuracy reference and with the cvxpy formulation they replaced.

Cases (``tests/data/reference_solutions.npz``, the ``references`` fixture of conftest.py):
recorded closed-loop MPC subproblems (four records of ``run scenarios/tumbling_target.toml
--record-subproblems``), a mid-SCP planner subproblem (coupled thrust box, with and without
virtual control), the three 3-DOF rendezvous programs (energy QP, fuel_l1 LP, fuel SOCP) and
the MPC controller's subproblem in point, synchronized and corridor modes; with each, the
solutions of the deleted cvxpy formulation (``opt/subproblem.py`` of commit 888f610, Clarabel
at 1e-10 through cvxpy; ``tests/data/make_reference_solutions.py``).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import Reference

from mpc_docking.opt.backends import check_accepts
from mpc_docking.opt.backends.cvxpy import CvxpyBackend
from mpc_docking.opt.blocks import BLOCKS
from mpc_docking.opt.direct import DirectSubproblem
from mpc_docking.opt.problem import (
    ConeKind,
    Scaling,
    SubproblemData,
    SubproblemError,
    SubproblemSpec,
)
from mpc_docking.opt.solvers import SolverSettings
from mpc_docking.studies.solver_study import violation

CLARABEL = SolverSettings(name="clarabel", eps=1e-8)
OSQP = SolverSettings(name="osqp", eps=1e-6, max_iter=50_000)
REFERENCE = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10, "max_iter": 500}
"""Clarabel at 1e-10 through cvxpy: the high-accuracy reference."""
Case = tuple[str, SubproblemSpec, Scaling, SubproblemData]


@pytest.fixture(scope="module")
def cases(references: dict[str, Reference]) -> dict[str, Case]:
    return {n: (n, r.spec, r.scaling, r.data) for n, r in references.items()}


NAMES = ["mpc-k00000", "mpc-k00001", "mpc-k00002", "mpc-k00003", "planner", "planner-virtual",
         "rendezvous-energy", "rendezvous-fuel_l1", "rendezvous-fuel", "ctrl-point",
         "ctrl-synchronized", "ctrl-corridor"]


@pytest.mark.parametrize("backend", ["osqp", "clarabel", "cvxpy:clarabel", "cvxpy:osqp"])
@pytest.mark.parametrize("name", NAMES)
def test_every_block_is_in_every_backend_problem(cases: dict[str, Case], name: str,
                                                 backend: str) -> None:
    _, spec, scaling, d = cases[name]
    sub = DirectSubproblem(spec, scaling, backend=backend)
    settings = OSQP if "osqp" in backend else CLARABEL
    solver = sub.backend(settings)
    prob = sub.description.assemble(d, solver.cones)
    expected = {b.name for b in BLOCKS if b.applies(spec)}
    assert set(prob.blocks) == expected == prob.tags()
    if spec.thrust_cost == "l2" and "osqp" in backend:
        # the l2 thrust cost's cones: refused with a reason, never dropped
        assert ConeKind.SOC in prob.kinds
        with pytest.raises(SubproblemError, match="soc"):
            check_accepts(solver, prob)
        sub.update(d)
        with pytest.raises(SubproblemError, match="soc"):
            sub.solve(settings)
        return
    check_accepts(solver, prob)
    solver.setup(prob, settings)
    assert solver.emitted() == expected


def test_a_cone_kind_a_backend_lacks_is_an_error(cases: dict[str, Case]) -> None:
    _, spec, scaling, d = cases["mpc-k00000"]
    equality_only = CvxpyBackend("CLARABEL", cones=frozenset({ConeKind.ZERO}))
    sub = DirectSubproblem(spec, scaling, backend=equality_only)
    sub.update(d)
    with pytest.raises(SubproblemError, match="nonneg"):
        sub.solve(CLARABEL)


TOLERANCES = {"clarabel": (1e-7, 1e-6, 1e-3), "osqp": (1e-5, 1e-5, 1e-2)}
"""Objective (relative to max(1, |J|)), row and cone violation (scaled units) and thrust
(fraction of the force scale) of a backend's solve against a high-accuracy reference:
:func:`test_backends_agree_with_the_high_accuracy_reference` says why."""


@pytest.mark.parametrize("name", NAMES)
def test_backends_agree_with_the_high_accuracy_reference(cases: dict[str, Case],
                                                         name: str) -> None:
    """Clarabel (1e-8) and OSQP (1e-6, polished, at most 50 000 iterations) against
    Clarabel at 1e-10 on the same assembled data (for OSQP: on the problem OSQP gets, the
    corridor by its polyhedral inner approximation).

    Tolerances.  Clarabel: the objective to 10x its relative gap tolerance, 1e-7 of
    max(1, |J|); every row and cone to 1e-6 (scaled units, order-one data); thrust to 1e-5 N
    (1e-3 of the force scale; measured < 1e-6 N).  OSQP: ADMM's residuals are absolute, and
    on the keep-out-arc record (mpc-k00003, the last approach) it ends at its iteration cap
    short of a polished KKT point: measured objective 1.7e-6, rows 6.2e-7, thrust 6.4e-5 N
    there (< 1e-11, 2e-15, 4e-8 N on every other case), so 1e-5 of max(1, |J|), 1e-5 and
    1e-4 N (1e-2 of the force scale) -- the accuracy a capped ADMM solve has (issue 13:
    OSQP's weak spot)."""
    _, spec, scaling, d = cases[name]
    for settings in (CLARABEL, OSQP):
        if settings.name == "osqp" and spec.thrust_cost == "l2":
            continue
        # the reference of the problem the backend gets (OSQP: the polyhedral corridor)
        cones = None if settings.name == "clarabel" else frozenset({ConeKind.ZERO,
                                                                    ConeKind.NONNEG})
        ref_sub = DirectSubproblem(spec, scaling,
                                   backend=CvxpyBackend("CLARABEL", REFERENCE, cones=cones))
        ref_sub.update(d)
        ref = ref_sub.solve(CLARABEL)
        J = ref.cost_total
        rtol_J, tol_rows, tol_v = TOLERANCES[settings.name]
        sub = DirectSubproblem(spec, scaling)
        sub.update(d)
        sol = sub.solve(settings)
        assert sub.last_problem is not None and sub.last_result is not None
        assert sol.status in ("optimal", "optimal_inaccurate"), (name, settings.name)
        assert abs(sol.cost_total - J) <= rtol_J * max(1.0, abs(J)), (name, settings.name)
        assert violation(sub.last_problem, sub.last_result.z) <= tol_rows
        np.testing.assert_allclose(sol.v, ref.v, rtol=0.0, atol=tol_v * scaling.force_N)


@pytest.mark.parametrize("backend", ["osqp", "clarabel", "cvxpy:clarabel"])
@pytest.mark.parametrize("name", NAMES)
def test_backends_agree_with_the_cvxpy_formulation_they_replaced(
        references: dict[str, Reference], name: str, backend: str) -> None:
    """The description states the problem the deleted cvxpy formulation stated: each backend
    on the recorded data against that formulation's recorded solution (Clarabel at 1e-10),
    to the tolerances of the live reference (:data:`TOLERANCES`); OSQP against the
    formulation's polyhedral corridor where there is one.  The interior-point backends also
    as when both formulations were solved here by Clarabel: the problem's own cost to 1e-6
    relative, the penalties and terminal slacks to 1e-6 (OSQP's capped ADMM solve of the
    keep-out-arc record is only as accurate as :data:`TOLERANCES` says)."""
    r = references[name]
    settings = OSQP if backend == "osqp" else CLARABEL
    if settings.name == "osqp" and r.spec.thrust_cost == "l2":
        pytest.skip("OSQP solves QPs only (the l2 thrust cost is an SOCP)")
    ref = r.solution(cones=settings.name != "osqp")
    J = ref.cost_total
    rtol_J, tol_rows, tol_v = TOLERANCES[settings.name]
    sub = DirectSubproblem(r.spec, r.scaling, backend=backend)
    sub.update(r.data)
    sol = sub.solve(settings)
    assert sub.last_problem is not None and sub.last_result is not None
    assert sol.status in ("optimal", "optimal_inaccurate")
    assert abs(sol.cost_total - J) <= rtol_J * max(1.0, abs(J))
    assert violation(sub.last_problem, sub.last_result.z) <= tol_rows
    np.testing.assert_allclose(sol.v, ref.v, rtol=0.0, atol=tol_v * r.scaling.force_N)
    if settings.name == "clarabel":  # as the interior-point solves of both compared
        assert sol.cost == pytest.approx(ref.cost, rel=1e-6, abs=1e-9)
        assert sol.penalty_l1 == pytest.approx(ref.penalty_l1, abs=1e-6)
        np.testing.assert_allclose(sol.terminal_slack, ref.terminal_slack, atol=1e-6)
