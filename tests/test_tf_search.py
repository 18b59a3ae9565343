"""The free-final-time search compares only plans solved to the full tolerances: a bound of
the search interval, scored in the sweep at the screening tolerances only, is re-solved
before it is compared with the refinement's points (issue 13: the bound tf, the true optimum,
lost to an interior point and the plan ended 0.16 % above the optimum)."""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace

import pytest

from mpc_docking.guidance.planner import SWEEP_TOL_DECREASE, Planner
from mpc_docking.opt.scp import ScpSettings, Trajectory

TF_MIN, TF_MAX = 200.0, 400.0
SCREENING_EXCESS = 0.01
"""How much higher a screening-tolerance cost is than the converged one (J ~ 1): larger than
J's change over the refinement's xatol = 1 s near the bound (1e-3), as in the measured case."""


class _FakePlanner:
    """``Planner._try_plan`` on a known J*(tf): full tolerances give J(tf), the screening
    tolerances J(tf) + :data:`SCREENING_EXCESS`."""

    def __init__(self, J: Callable[[float], float]) -> None:
        self.J = J
        self.calls: list[tuple[float, bool, object]] = []

    def __call__(self, tf: float, initial: Trajectory | None, settings: ScpSettings | None = None,
                 abandon: object = None) -> SimpleNamespace:
        screening = settings is not None and settings.tol_decrease == SWEEP_TOL_DECREASE
        self.calls.append((tf, screening, initial))
        cost = self.J(tf) + (SCREENING_EXCESS if screening else 0.0)
        return SimpleNamespace(tf_s=tf, cost=cost, trajectory=("plan", tf, screening),
                               scp=SimpleNamespace(converged=True, max_violation=0.0))


def _search(J: Callable[[float], float]) -> tuple[SimpleNamespace, _FakePlanner]:
    planner = object.__new__(Planner)  # no model or subproblem: only the search logic runs
    planner.scp, planner.coarse, planner.n_intervals = ScpSettings(), None, 10
    fake = _FakePlanner(J)
    planner._try_plan = fake  # type: ignore[method-assign]
    best, search = planner.search_tf(TF_MIN, TF_MAX, samples=9, xatol=1.0)
    assert search.tf_s.size == len(set(c[0] for c in fake.calls))
    return best, fake  # type: ignore[return-value]


@pytest.mark.parametrize("bound", [TF_MIN, TF_MAX])
def test_a_bound_optimum_is_solved_to_full_tolerance_and_wins(bound: float) -> None:
    def J(tf: float) -> float:
        return 1.0 + 1e-3 * abs(tf - bound)

    best, fake = _search(J)
    assert best.tf_s == bound and best.cost == pytest.approx(J(bound), abs=1e-15)
    # re-solved once at the full tolerances, from its own screening plan
    full = [c for c in fake.calls if c[0] == bound and not c[1]]
    assert len(full) == 1 and full[0][2] == ("plan", bound, True)


def test_an_interior_optimum_costs_no_extra_bound_solve() -> None:
    def J(tf: float) -> float:
        return 1.0 + 1e-3 * abs(tf - 301.0)

    best, fake = _search(J)
    assert abs(best.tf_s - 301.0) <= 1.0
    assert not [c for c in fake.calls if c[0] in (TF_MIN, TF_MAX) and not c[1]]
