"""The HPIPM backend (a study backend through CasADi): the stage-wise form it recovers from
the one description, its solutions against the high-accuracy references, what it refuses,
and a reused workspace giving a fresh one's result.

Cases: ``tests/data/reference_solutions.npz`` (the ``references`` fixture of conftest.py;
the stage-wise ones: the MPC records, the controller in point, synchronized and corridor
modes, the 3-DOF energy QP and fuel_l1 LP) and the recorded MPC subproblems of
``tests/data/tumbling_mpc_subproblems.npz``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import Reference
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_docking.opt.backends import hpipm
from mpc_docking.opt.backends.clarabel import ClarabelBackend
from mpc_docking.opt.direct import DirectSubproblem
from mpc_docking.opt.problem import (
    ConeKind,
    Scaling,
    SubproblemData,
    SubproblemError,
    SubproblemSpec,
    data_from_record,
)
from mpc_docking.opt.solvers import SolverSettings
from mpc_docking.studies.solver_study import variants, violation

pytestmark = pytest.mark.skipif(not hpipm.available(), reason="needs CasADi with HPIPM")

DATA = Path(__file__).resolve().parent / "data"
SETTINGS = SolverSettings(name="clarabel", eps=1e-8)
STAGE_WISE = ["mpc-k00000", "mpc-k00001", "mpc-k00002", "mpc-k00003", "ctrl-point",
              "ctrl-synchronized", "ctrl-corridor", "rendezvous-energy", "rendezvous-fuel_l1"]
QP = frozenset({ConeKind.ZERO, ConeKind.NONNEG})


@pytest.mark.parametrize("name", STAGE_WISE)
def test_hpipm_agrees_with_the_high_accuracy_reference(references: dict[str, Reference],
                                                       name: str) -> None:
    """Against the deleted cvxpy formulation's Clarabel-1e-10 solution of the problem a QP
    solver gets (the corridor by its polyhedral inner approximation), to Clarabel's
    tolerances of tests/test_backends.py: both are interior points at 1e-8 (measured: the
    objective within 1.3e-8 of max(1, |J|), rows to 4e-16, thrust within 3e-4 of the force
    scale)."""
    r = references[name]
    ref = r.solution(cones=False)
    sub = DirectSubproblem(r.spec, r.scaling, backend="hpipm")
    sub.update(r.data)
    sol = sub.solve(SETTINGS)
    assert sub.last_problem is not None and sub.last_result is not None
    assert sol.status == "optimal", sub.last_result.detail
    J = ref.cost_total
    assert abs(sol.cost_total - J) <= 1e-7 * max(1.0, abs(J))
    assert violation(sub.last_problem, sub.last_result.z) <= 1e-6
    np.testing.assert_allclose(sol.v, ref.v, rtol=0.0, atol=1e-3 * r.scaling.force_N)
    assert sub.backend(SETTINGS).emitted() == sub.last_problem.tags()


def test_the_stage_structure_covers_every_column_and_row(references: dict[str, Reference]
                                                         ) -> None:
    """Every column is an HPIPM state or control exactly once (but the eliminated initial
    states), every row a gap row, a stage constraint or a bound; the terminal slacks become
    states of node N (38 = 13 states + 24 slacks + the keep-out slack of node N)."""
    r = references["ctrl-synchronized"]
    sub = DirectSubproblem(r.spec, r.scaling, backend="hpipm")
    prob = sub.description.assemble(r.data, QP)
    st = hpipm.structure(prob)
    N = r.spec.n_intervals
    assert st.N == N and len(st.nx) == len(st.nu) == len(st.ng) == N + 1
    assert st.nx[0] == 0 and st.nx[1:N] == [13] * (N - 1) and st.nx[N] == 13 + 24 + 1
    assert st.nu[N] == 0 and st.n_hp == sum(st.nx) + sum(st.nu)
    kept = np.flatnonzero(st.col_of >= 0)
    assert np.array_equal(np.sort(np.r_[kept, st.elim]), np.arange(prob.n))
    assert np.unique(st.col_of[kept]).size == kept.size
    hp_rows = st.rows[st.rows >= 0]
    assert np.unique(hp_rows).size == hp_rows.size
    covered = np.union1d(hp_rows, st.single)
    assert np.array_equal(covered, np.arange(prob.n_rows))
    assert st.rows.size == sum(st.nx[1:]) + sum(st.ng)


def test_a_reused_workspace_gives_a_fresh_one_s_solution() -> None:
    """CasADi's reused call buffer kept state between solves (a different optimum on the
    same data, measured 6e-5 relative); a new buffer per solve gives, record after record,
    exactly what a fresh backend gives."""
    z = np.load(DATA / "tumbling_mpc_subproblems.npz")
    spec = SubproblemSpec(**{k[5:]: (z[k].item() if z[k].dtype.kind != "U" else str(z[k]))
                             for k in z.files if k.startswith("spec_")})
    keys = sorted({k.split("/")[0] for k in z.files if "/" in k})
    records: list[SubproblemData] = [
        data_from_record({f.split("/")[1]: z[f] for f in z.files if f.startswith(k + "/")})
        for k in keys]
    reused = DirectSubproblem(spec, Scaling(), backend="hpipm")
    for d in records + records[::-1]:
        reused.update(d)
        a = reused.solve(SETTINGS)
        fresh = DirectSubproblem(spec, Scaling(), backend="hpipm")
        fresh.update(d)
        b = fresh.solve(SETTINGS)
        assert a.cost_total == b.cost_total
        np.testing.assert_array_equal(a.v, b.v)


def test_what_hpipm_cannot_solve_is_one_clear_error(references: dict[str, Reference]) -> None:
    """The planner's thrust box couples the attitude of both ends of an interval (no
    stage-wise form); the l2 thrust cost is a second-order cone: both refused with the
    reason, before any solve."""
    for name, match in (("planner", "thrust_box.*couples stages"),
                        ("rendezvous-fuel", "soc")):
        r = references[name]
        sub = DirectSubproblem(r.spec, r.scaling, backend="hpipm")
        sub.update(r.data)
        with pytest.raises(SubproblemError, match=match):
            sub.solve(SETTINGS)


def test_a_solution_at_the_pseudo_infinite_bound_is_refused(
        references: dict[str, Reference], monkeypatch: pytest.MonkeyPatch) -> None:
    """A variable or row near the value that stands for an infinite bound could have been
    held by it: the solve is refused, with the reason (here the guard lowered below the
    solution's own magnitudes)."""
    monkeypatch.setattr(hpipm, "INF_GUARD", 1e-3)
    r = references["ctrl-point"]
    sub = DirectSubproblem(r.spec, r.scaling, backend="hpipm")
    sub.update(r.data)
    with pytest.raises(SubproblemError, match="infinite bound"):
        sub.solve(SETTINGS)


def test_absent_casadi_is_skipped_by_the_study_and_one_error_in_a_solve(
        references: dict[str, Reference], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "casadi", None)  # import casadi raises ImportError
    vs, skipped = variants(["clarabel", "hpipm"])
    assert [v.name for v in vs] == ["clarabel"] and skipped == ["hpipm"]
    r = references["ctrl-point"]
    sub = DirectSubproblem(r.spec, r.scaling, backend="hpipm")
    sub.update(r.data)
    with pytest.raises(SubproblemError, match="pip install casadi"):
        sub.solve(SETTINGS)


def _truncated(r: Reference, n: int) -> tuple[SubproblemSpec, SubproblemData]:
    """The recorded subproblem cut to its first ``n`` intervals (every per-interval field to
    ``n`` rows, every per-node field to ``n + 1``)."""
    from dataclasses import fields, replace

    N = r.spec.n_intervals
    values = {}
    for f in fields(r.data):
        v = getattr(r.data, f.name)
        if isinstance(v, np.ndarray) and v.ndim and v.shape[0] in (N, N + 1):
            v = v[:n + (v.shape[0] - N)]
        values[f.name] = v
    return replace(r.spec, n_intervals=n), SubproblemData(**values)


@settings(max_examples=12)
@given(name=st.sampled_from(STAGE_WISE[4:]), n=st.integers(2, 12))
def test_hpipm_solves_what_clarabel_solves_on_any_horizon(references: dict[str, Reference],
                                                          name: str, n: int) -> None:
    """Every stage-wise case cut to 2-12 intervals (other horizons, other active sets; the
    penalized slacks keep each feasible): the structure is recovered and HPIPM's optimum is
    Clarabel's, both at 1e-8 (objective to 1e-7 of max(1, |J|))."""
    spec, d = _truncated(references[name], n)
    ref = DirectSubproblem(spec, references[name].scaling, backend=_clarabel_qp())
    ref.update(d)
    J = ref.solve(SolverSettings(name="clarabel", eps=1e-10, max_iter=500)).cost_total
    sub = DirectSubproblem(spec, references[name].scaling, backend="hpipm")
    sub.update(d)
    sol = sub.solve(SETTINGS)
    assert sub.last_problem is not None
    st_ = hpipm.structure(sub.last_problem)
    assert st_.N == n and st_.n_hp == sum(st_.nx) + sum(st_.nu)
    assert abs(sol.cost_total - J) <= 1e-7 * max(1.0, abs(J))


def _clarabel_qp() -> ClarabelBackend:
    """Clarabel on the problem a QP solver gets (the corridor's polyhedral form)."""
    b = ClarabelBackend()
    b.cones = QP
    return b
