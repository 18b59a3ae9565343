"""The SCP's acceptance and convergence depend on the accuracy of the solve; a stall is its
own status (issue 13: an OSQP run that accepted merit-increasing steps from capped solves and
ended "converged" only because the trust weight hit its bound)."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from mpc_docking.opt.problem import Scaling, SubproblemSolution
from mpc_docking.opt.scp import (
    Linearization,
    ScpResult,
    ScpSettings,
    ScpStatus,
    Trajectory,
    solve_scp,
)
from mpc_docking.opt.solvers import SolverSettings

W_HI = 1e3


class _Scripted:
    """A subproblem stand-in: every solve returns ``v_ref + dv`` with the given status and
    claims the predicted merit decrease ``predicted`` (merit = sum v^2, no slacks)."""

    scaling = Scaling()

    def __init__(self, status: str, dv: float, predicted: float) -> None:
        self.status, self.dv, self.predicted = status, dv, predicted
        self.ref_v = np.zeros((1, 3))
        self.weights: list[float] = []

    def update(self, data: SimpleNamespace) -> None:
        self.ref_v = data.v
        self.weights.append(float(data.w_trust))

    def solve(self, settings: SolverSettings) -> SubproblemSolution:
        v = self.ref_v + self.dv
        merit_ref = float(np.sum(self.ref_v**2))
        return SubproblemSolution(
            status=self.status, x=np.zeros((2, 6)), v=v, xa=None, m=None,
            virtual_control=None, keepout_slack_m=None, terminal_slack=np.zeros(6),
            cost_total=merit_ref - self.predicted, cost=merit_ref - self.predicted,
            penalty_l1=0.0, solve_time_s=0.0, iterations=1)


def _linearize(traj: Trajectory) -> Linearization:
    return Linearization(data=SimpleNamespace(v=traj.v.copy()),
                         cost=float(np.sum(traj.v**2)), violation=0.0, max_violation=0.0)


def _run(sub: _Scripted, v0: float, **kw: Any) -> ScpResult:
    ref = Trajectory(x=np.zeros((2, 6)), v=np.full((1, 3), v0))
    return solve_scp(sub, _linearize, ref, SolverSettings(),  # type: ignore[arg-type]
                     ScpSettings(trust_weight_bounds=(1e-7, W_HI), **kw))


# the measurement: predicted -6.8e-5, actual -0.0185 (a merit increase), OSQP capped
DV_INCREASE = float(np.sqrt(0.0185 / 3.0))
PREDICTED = -6.8e-5


def test_a_capped_solve_predicting_an_increase_is_rejected_and_ends_stalled() -> None:
    sub = _Scripted("optimal_inaccurate", DV_INCREASE, PREDICTED)
    res = _run(sub, 0.0, max_iterations=100)
    assert res.status is ScpStatus.STALLED and not res.converged
    assert "trust weight" in res.reason
    assert not any(h.accepted for h in res.history)
    np.testing.assert_array_equal(res.trajectory.v, 0.0)
    # the weight doubled (then 4x, 8x, ...) up to its bound and the SCP stopped there
    assert sub.weights[-1] == W_HI and sub.weights.count(W_HI) == 1
    assert len(res.history) < 100


def test_an_accurate_solve_predicting_a_small_increase_is_a_converged_small_step() -> None:
    # the same numbers from an accurate solve: the model's best, taken, converged
    sub = _Scripted("optimal", DV_INCREASE, PREDICTED)
    res = _run(sub, 0.0, max_iterations=100)
    assert res.status is ScpStatus.CONVERGED and res.iterations == 1


@pytest.mark.parametrize("at_cap", [False, True])
def test_a_small_step_from_an_inaccurate_solve_never_converges(at_cap: bool) -> None:
    # tiny merit-decreasing steps (1e-8 scaled, below tol_step) from capped solves: accepted,
    # but no evidence of stationarity; with the weight at its bound that is a stall
    dv = -1e-10
    actual = 3.0 * (1.0 - (1.0 + dv) ** 2)
    sub = _Scripted("optimal_inaccurate", dv, actual)
    res = _run(sub, 1.0, max_iterations=5, trust_weight=W_HI if at_cap else 1e-3)
    assert res.history[0].accepted and not res.converged
    if at_cap:
        assert res.status is ScpStatus.STALLED and res.iterations == 1
        assert "optimal_inaccurate" in res.reason
    else:
        assert res.status is ScpStatus.MAX_ITERATIONS
        assert all(h.accepted for h in res.history)
    # the same steps from accurate solves converge at once, at the cap or not
    accurate = _run(_Scripted("optimal", dv, actual), 1.0, max_iterations=5,
                    trust_weight=W_HI if at_cap else 1e-3)
    assert accurate.status is ScpStatus.CONVERGED


def test_the_trust_region_carries_over_to_a_continued_iteration() -> None:
    """A one-iteration SCP (the receding horizon's real-time iteration) whose step is
    rejected reports the grown weight and growth it would go on with; started from them,
    the next call solves with that weight and grows it further -- the same sequence as one
    SCP of several iterations (1e-3, 2e-3, 8e-3, ...)."""
    sub = _Scripted("optimal", DV_INCREASE, 1e-3)  # predicts a decrease, the merit rises
    res = _run(sub, 0.0, max_iterations=1, trust_weight=1e-3)
    assert not res.history[0].accepted and res.next_trust == (2e-3, 4.0)
    ref = Trajectory(x=np.zeros((2, 6)), v=np.zeros((1, 3)))
    again = solve_scp(sub, _linearize, ref, SolverSettings(),  # type: ignore[arg-type]
                      ScpSettings(max_iterations=1), trust=res.next_trust)
    assert again.history[0].trust_weight == 2e-3 and again.next_trust == (8e-3, 8.0)
    whole = _Scripted("optimal", DV_INCREASE, 1e-3)
    _run(whole, 0.0, max_iterations=3, trust_weight=1e-3)
    assert whole.weights == [1e-3, 2e-3, 8e-3]
    # an accepted step: Nielsen's update, the growth back to 2
    good = _Scripted("optimal", -0.1, 3.0 * (1.0 - 0.9**2))
    res = _run(good, 1.0, max_iterations=1, trust_weight=1e-3)
    assert res.history[0].accepted and res.next_trust is not None
    assert res.next_trust[1] == 2.0 and res.next_trust[0] < 1e-3
