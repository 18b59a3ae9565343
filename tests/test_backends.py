"""One description, many backends: every block is in every backend's problem, a block a
backend cannot solve is an error (never a silent omission), and the backends agree with a
high-accuracy reference and with the cvxpy formulation they replace.

Cases: recorded closed-loop MPC subproblems (``tests/data/tumbling_mpc_subproblems.npz``,
four records of ``run scenarios/tumbling_target.toml --record-subproblems``), a mid-SCP
planner subproblem (coupled thrust box, with and without virtual control) and the three
3-DOF rendezvous programs (energy QP, fuel_l1 LP, fuel SOCP).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from mpc_docking import load_scenario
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
    data_from_record,
)
from mpc_docking.opt.scp import ScpSettings
from mpc_docking.opt.solvers import SolverSettings
from mpc_docking.opt.subproblem import ConvexSubproblem
from mpc_docking.planner import Planner
from mpc_docking.rendezvous import RendezvousPlanner
from mpc_docking.solver_study import violation

DATA = Path(__file__).resolve().parent / "data"
ROOT = DATA.parents[1]
CLARABEL = SolverSettings(name="clarabel", eps=1e-8)
OSQP = SolverSettings(name="osqp", eps=1e-6, max_iter=50_000)
REFERENCE = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10, "max_iter": 500}
"""Clarabel at 1e-10 through cvxpy: the high-accuracy reference."""
Case = tuple[str, SubproblemSpec, Scaling, SubproblemData]


def _recorded() -> list[Case]:
    z = np.load(DATA / "tumbling_mpc_subproblems.npz")
    spec = SubproblemSpec(**{k[5:]: (z[k].item() if z[k].dtype.kind != "U" else str(z[k]))
                             for k in z.files if k.startswith("spec_")})
    keys = sorted({k.split("/")[0] for k in z.files if "/" in k})
    return [(f"mpc-{k}", spec, Scaling(),
             data_from_record({f.split("/")[1]: z[f] for f in z.files if f.startswith(k + "/")}))
            for k in keys]


def _planner() -> list[Case]:
    sc = load_scenario(ROOT / "scenarios" / "michael2013_tumbling.toml")
    planner = Planner(sc, 20, coarse_intervals=None)
    planner.plan_fixed_tf(420.0, settings=ScpSettings(max_iterations=3))
    sub = planner.subproblem
    assert sub._data is not None
    return [("planner", sub.spec, sub.scaling, sub._data),
            ("planner-virtual", replace(sub.spec, virtual_control=True), sub.scaling, sub._data)]


def _rendezvous() -> list[Case]:
    sc = load_scenario(DATA / "short_rendezvous.toml")
    pl = RendezvousPlanner(sc, 20)
    out: list[Case] = []
    for cost in ("energy", "fuel_l1", "fuel"):
        sub = pl.subproblem(cost)  # type: ignore[arg-type]
        sub.recorder = []
        pl.solve_fixed_tf(800.0, cost, verify=False)  # type: ignore[arg-type]
        out.append((f"rendezvous-{cost}", sub.spec, sub.scaling,
                    data_from_record(sub.recorder[-1])))
    return out


@pytest.fixture(scope="module")
def cases() -> dict[str, Case]:
    return {c[0]: c for c in (*_recorded(), *_planner(), *_rendezvous())}


NAMES = ["mpc-k00000", "mpc-k00001", "mpc-k00002", "mpc-k00003", "planner", "planner-virtual",
         "rendezvous-energy", "rendezvous-fuel_l1", "rendezvous-fuel"]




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


@pytest.mark.parametrize("name", NAMES)
def test_backends_agree_with_the_high_accuracy_reference(cases: dict[str, Case],
                                                         name: str) -> None:
    """Clarabel (1e-8) and OSQP (1e-6, polished, at most 50 000 iterations) against
    Clarabel at 1e-10 on the same assembled data.

    Tolerances.  Clarabel: the objective to 10x its relative gap tolerance, 1e-7 of
    max(1, |J|); every row and cone to 1e-6 (scaled units, order-one data); thrust to 1e-5 N
    (1e-3 of the force scale; measured < 1e-6 N).  OSQP: ADMM's residuals are absolute, and
    on the keep-out-arc record (mpc-k00003, the last approach) it ends at its iteration cap
    short of a polished KKT point: measured objective 1.7e-6, rows 6.2e-7, thrust 6.4e-5 N
    there (< 1e-11, 2e-15, 4e-8 N on every other case), so 1e-5 of max(1, |J|), 1e-5 and
    1e-4 N (1e-2 of the force scale) -- the accuracy a capped ADMM solve has (issue 13:
    OSQP's weak spot)."""
    _, spec, scaling, d = cases[name]
    ref_sub = DirectSubproblem(spec, scaling, backend=CvxpyBackend("CLARABEL", REFERENCE))
    ref_sub.update(d)
    ref = ref_sub.solve(CLARABEL)
    J = ref.cost_total
    tolerances = {"clarabel": (1e-7, 1e-6, 1e-3), "osqp": (1e-5, 1e-5, 1e-2)}
    for settings in (CLARABEL, OSQP):
        if settings.name == "osqp" and spec.thrust_cost == "l2":
            continue
        rtol_J, tol_rows, tol_v = tolerances[settings.name]
        sub = DirectSubproblem(spec, scaling)
        sub.update(d)
        sol = sub.solve(settings)
        assert sub.last_problem is not None and sub.last_result is not None
        assert sol.status in ("optimal", "optimal_inaccurate"), (name, settings.name)
        assert abs(sol.cost_total - J) <= rtol_J * max(1.0, abs(J)), (name, settings.name)
        assert violation(sub.last_problem, sub.last_result.z) <= tol_rows
        np.testing.assert_allclose(sol.v, ref.v, rtol=0.0, atol=tol_v * scaling.force_N)


@pytest.mark.parametrize("name", NAMES)
def test_the_description_equals_the_cvxpy_formulation_it_replaces(cases: dict[str, Case],
                                                                  name: str) -> None:
    """The blocks state the same problem as the compiled cvxpy subproblem
    (:class:`~mpc_docking.opt.subproblem.ConvexSubproblem`, Clarabel at 1e-9 both): same
    objective (1e-7 relative), same controls and reported slacks."""
    _, spec, scaling, d = cases[name]
    tight = SolverSettings(name="clarabel", eps=1e-9)
    old = ConvexSubproblem(spec, scaling)
    old.update(d)
    a = old.solve(tight)
    new = DirectSubproblem(spec, scaling)
    new.update(d)
    b = new.solve(tight)
    assert b.cost_total == pytest.approx(a.cost_total, rel=1e-7, abs=1e-9)
    assert b.cost == pytest.approx(a.cost, rel=1e-6, abs=1e-9)
    np.testing.assert_allclose(b.v, a.v, rtol=0.0, atol=1e-3 * scaling.force_N)
    assert b.penalty_l1 == pytest.approx(a.penalty_l1, abs=1e-6)
    np.testing.assert_allclose(b.terminal_slack, a.terminal_slack, atol=1e-6)
