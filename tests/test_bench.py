"""The benchmark tables' derived columns (speed itself is measured by ``mpc-docking bench``,
never asserted in tests)."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace
from typing import Any, cast

import pytest
from hypothesis import given
from hypothesis import strategies as st

from mpc_docking import load_scenario
from mpc_docking.studies.bench import bench_run, outside_solver_share

SHORT = Path(__file__).resolve().parent / "data" / "short_docking.toml"


@given(st.lists(st.tuples(st.floats(1e-4, 1.0), st.floats(0.0, 1.0)), min_size=1, max_size=40))
def test_outside_share_is_the_median_of_each_steps_share(times: list[tuple[float, float]]) -> None:
    steps = [SimpleNamespace(step_time_s=t, solve_time_s=f * t) for t, f in times]
    shares = sorted(100.0 * (1.0 - f) for _, f in times)
    n = len(shares)
    want = shares[n // 2] if n % 2 else 0.5 * (shares[n // 2 - 1] + shares[n // 2])
    got = outside_solver_share(cast(Any, steps))
    assert 0.0 <= got <= 100.0
    assert got == pytest.approx(want, rel=1e-12, abs=1e-12)


def test_outside_share_of_no_timed_step_is_nan() -> None:
    assert math.isnan(outside_solver_share([]))
    assert math.isnan(outside_solver_share(cast(Any, [SimpleNamespace(step_time_s=0.0,
                                                                      solve_time_s=0.0)])))


def test_bench_run_prints_the_share_outside_the_solver() -> None:
    lines = bench_run(load_scenario(SHORT), solvers=["clarabel"]).splitlines()
    assert "outside [%]" in lines[1]
    row = lines[2].split()
    # solver, status, steps, step med/p95/max, solve med/p95, p95/Ts, outside, wall, ...
    assert 0.0 < float(row[9]) < 100.0
    assert "outside = the median over the steps" in lines[-1]
