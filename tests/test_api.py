"""The public Python API (mpc_docking.api) and the Parquet run log.

The closed-loop tests fly ``tests/data/short_docking.toml`` (the default scenario from 6 m
in 200 s with a 4 s control period: 50 steps); the README's five-line snippet flies the
default scenario and is marked slow.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import runpy
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mpc_docking as mpc
from mpc_docking.util import io as mio
from mpc_docking.util.progress import ProgressEvent

ROOT = Path(__file__).resolve().parents[1]
SHORT = Path(__file__).parent / "data" / "short_docking.toml"
TUMBLING = ROOT / "scenarios" / "tumbling_target.toml"
RUN = Path(__file__).parent / "data" / "run_small"


# --------------------------------------------------------------------------------------
# settings


@pytest.mark.parametrize("cls", [mpc.PlanSettings, mpc.FlightSettings])
def test_settings_are_keyword_only_frozen_and_reject_unknown_keywords(cls: type) -> None:
    s = cls()
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.solver = "osqp"
    with pytest.raises(TypeError):
        cls("osqp")
    with pytest.raises(TypeError, match="bogus"):
        cls(bogus=1)


@pytest.mark.parametrize("kwargs", [dict(solver="ecos"), dict(tf_s=-1.0), dict(tf_s=float("nan")),
                                    dict(n_intervals=1), dict(n_intervals=10**9),
                                    dict(compare=(50, 1)), dict(n_intervals=True),
                                    dict(mode="fast"),
                                    dict(mode="synchronized", compare=(20,))])
def test_plan_settings_are_validated(kwargs: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        mpc.PlanSettings(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("kwargs", [dict(mode="fast"), dict(timeout_s=0.0),
                                    dict(tf_s=float("inf")), dict(corridor=(20.0, 40.0))])
def test_flight_settings_are_validated(kwargs: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        mpc.FlightSettings(**kwargs)  # type: ignore[arg-type]


def test_plan_and_fly_reject_unknown_keywords_before_any_work() -> None:
    scn = mpc.load_scenario(SHORT)
    with pytest.raises(TypeError, match="N"):
        mpc.plan(scn, N=50)
    with pytest.raises(TypeError, match="noise"):
        mpc.fly(scn, noise=True)
    with pytest.raises(ValueError, match="dof-6"):
        mpc.fly(mpc.load_scenario(ROOT / "scenarios" / "bevilacqua2008_case1.toml"))


# --------------------------------------------------------------------------------------
# scenarios in code


def test_scenario_with_replaces_fields_and_round_trips(tmp_path: Path) -> None:
    base = mpc.load_scenario(TUMBLING)
    fast = mpc.scenario_with(TUMBLING, name="fast_triaxial",
                             target={"inertia_kgm2": [800.0, 1500.0, 2200.0],
                                     "rate_body_radps": [0.01, 0.05, 0.02]})
    assert fast.name == "fast_triaxial" and fast.source == ""
    assert fast.target.body is not None and base.target.body is not None
    assert fast.target.body.inertia_kgm2 == (800.0, 1500.0, 2200.0)
    assert fast.servicer == base.servicer and fast.orbit == base.orbit
    saved = mpc.scenario_with(mpc.scenario_dict(TUMBLING), save_as=tmp_path / "s.toml")
    assert saved.source == str(tmp_path / "s.toml")
    assert dataclasses.replace(saved, source=base.source) == base
    with pytest.raises(mpc.ScenarioError, match=r"target\.inertia_kgm2"):
        mpc.scenario_with(TUMBLING, target={"inertia_kgm2": [1.0, -2.0, 3.0]})
    # a notebook's NumPy values are taken as the numbers and lists they hold
    np_made = mpc.scenario_with(TUMBLING, target={"inertia_kgm2": np.array([800.0, 1500.0,
                                                                            2200.0])},
                                maneuver={"n_intervals": np.int64(40)})
    assert np_made.target.body is not None
    assert np_made.target.body.inertia_kgm2 == (800.0, 1500.0, 2200.0)
    assert np_made.maneuver.n_intervals == 40


@settings(max_examples=40)
@given(text=st.text())
def test_any_description_is_saved_as_valid_toml(tmp_path_factory: pytest.TempPathFactory,
                                                text: str) -> None:
    """Any text (newlines, control characters, quotes, backslashes, DEL, non-ASCII) is
    written as a TOML string that reads back as the same text (a raw newline was written
    as is: an invalid file left on disk)."""
    path = tmp_path_factory.mktemp("sw") / "s.toml"
    saved = mpc.scenario_with(TUMBLING, description=text, save_as=path)
    assert saved.description == text


# --------------------------------------------------------------------------------------
# Parquet run log


def _log() -> dict[str, np.ndarray]:
    with np.load(RUN / "log.npz") as npz:
        return {k: npz[k] for k in npz.files}


def test_parquet_log_round_trips_with_units_in_the_names(tmp_path: Path) -> None:
    log = _log()
    path = mio.write_log_parquet(tmp_path / "log.parquet", log)
    back = mio.read_log_parquet(path)
    assert set(back) == set(log)
    for key, value in log.items():
        assert back[key].shape == value.shape and back[key].dtype.kind == value.dtype.kind, key
        np.testing.assert_array_equal(back[key], value, err_msg=key)
    import pandas as pd

    df = pd.read_parquet(path)
    assert len(df) == len(log["t"])
    for name in ("t_s", "rho_x_lvlh_m", "rho_dot_z_lvlh_mps", "force_y_body_N",
                 "torque_z_body_Nm", "servicer_ql_body_to_inertial", "target_w3_body_radps",
                 "docking_position_error_x_lvlh_m", "terminal_slack_vel_z_lvlh_mps",
                 "status", "solve_time_s", "t_dock_s"):
        assert name in df.columns, name
    np.testing.assert_array_equal(df["rho_y_lvlh_m"].to_numpy(), log["rho"][:, 1])
    assert df["status"].tolist() == [str(s) for s in log["status"]]


def test_parquet_log_is_read_by_polars_and_duckdb(tmp_path: Path) -> None:
    path = mio.write_log_parquet(tmp_path / "log.parquet", _log())
    polars = pytest.importorskip("polars")
    assert polars.read_parquet(path)["t_s"].to_list() == _log()["t"].tolist()
    duckdb = pytest.importorskip("duckdb")
    n, t_max = duckdb.sql(f"select count(*), max(t_s) from '{path}'").fetchall()[0]
    assert n == len(_log()["t"]) and t_max == pytest.approx(float(_log()["t"].max()), rel=0)


def test_parquet_log_unknown_keys_and_bad_logs(tmp_path: Path) -> None:
    log = {"t": np.arange(3.0), "new_thing": np.ones((3, 2, 2)), "flag": np.array([1, 0, 1]) > 0}
    back = mio.read_log_parquet(mio.write_log_parquet(tmp_path / "a.parquet", log))
    assert back["new_thing"].shape == (3, 2, 2) and back["flag"].dtype == bool
    assert mio.log_columns("new_thing", (2, 2)) == tuple(f"new_thing_{i}" for i in range(4))
    # an aborted run's log: no rows, or no columns at all
    empty = {"t": np.zeros(0), "rho": np.zeros((0, 3)), "status": np.array([], dtype=str)}
    back = mio.read_log_parquet(mio.write_log_parquet(tmp_path / "e.parquet", empty))
    assert {k: v.shape for k, v in back.items()} == {"t": (0,), "rho": (0, 3), "status": (0,)}
    assert mio.read_log_parquet(mio.write_log_parquet(tmp_path / "n.parquet", {})) == {}
    with pytest.raises(ValueError, match="rows"):
        mio.log_table({"t": np.arange(3.0), "rho": np.zeros((2, 3))})
    with pytest.raises(ValueError, match="given twice"):
        mio.log_table({"t": np.arange(2.0), "t_s": np.arange(2.0)})


def test_report_reads_a_parquet_run_directory(tmp_path: Path) -> None:
    from mpc_docking import report

    d = tmp_path / "run"
    d.mkdir()
    for name in ("summary.json", "scenario.toml"):
        (d / name).write_bytes((RUN / name).read_bytes())
    mio.write_log_parquet(d / "log.parquet", _log())
    assert report.report_kind(d) == "run"
    record = report.load_result(d)
    assert isinstance(record, report.RunRecord)
    for key, value in _log().items():
        np.testing.assert_array_equal(record.log[key], value)


# --------------------------------------------------------------------------------------
# plan and fly


@pytest.fixture(scope="module")
def short_plan() -> mpc.PlanResult:
    return mpc.plan(mpc.load_scenario(SHORT), tf_s=200.0)


@pytest.mark.slow
def test_plan_result(short_plan: mpc.PlanResult) -> None:
    p = short_plan
    assert p.status == "converged" and p.verified and p.tf_s == 200.0
    assert p.to_dict()["cost"] == p.summary.cost
    df = p.to_dataframe()
    assert len(df) == p.summary.N + 1 == 51
    np.testing.assert_array_equal(df["t_s"].to_numpy(), p.t)
    assert np.isnan(df["force_x_lvlh_N"].iloc[-1]) and np.isfinite(df["force_x_lvlh_N"][:-1]).all()
    json.dumps(p.to_dict())  # the summary.json content


@pytest.mark.slow
def test_a_plan_in_the_lvlh_attitude_model_names_its_quaternion_so() -> None:
    """The paper's scenario models attitude relative to LVLH: the plan's quaternion columns
    say body_to_lvlh (they said body_to_inertial)."""
    p = mpc.plan(ROOT / "scenarios" / "michael2013_tumbling.toml", n_intervals=20,
                 tf_s=300.0)
    cols = list(p.to_dataframe().columns)
    assert "servicer_qi_body_to_lvlh" in cols and "servicer_ql_body_to_lvlh" in cols
    assert not any("body_to_inertial" in c for c in cols)


@pytest.mark.slow
def test_a_synchronized_plan_through_the_api() -> None:
    """``plan(mode="synchronized")``: the synchronized open-loop optimum at the fixed tf,
    as ``mpc-docking plan --mode synchronized`` gives it."""
    p = mpc.plan(mpc.load_scenario(SHORT), tf_s=200.0, n_intervals=20, mode="synchronized")
    assert p.settings.mode == "synchronized" and p.tf_s == 200.0 and p.summary.N == 20
    assert p.to_dict()["mode"] == "synchronized" and p.status == "converged"


@pytest.mark.slow
def test_fly_from_a_given_plan(short_plan: mpc.PlanResult, tmp_path: Path) -> None:
    scn = mpc.load_scenario(SHORT)
    events: list[ProgressEvent] = []
    flight = mpc.fly(scn, plan=short_plan, mode="point", progress=events.append)
    assert flight.status == "point_reached", flight.reason  # point mode: not "docked"
    assert flight.initial_plan is short_plan and flight.summary.t_dock_s == short_plan.tf_s
    # one progress event per control step, to the steps of the scheduled docking time
    assert [e.done for e in events] == list(range(1, flight.summary.steps + 1))
    assert all(e.stage == "closed_loop" and e.total == 50 for e in events)
    assert events[-1].t_s == pytest.approx(flight.summary.steps * 4.0)
    df = flight.to_dataframe()
    assert len(df) == flight.summary.steps and "rho_x_lvlh_m" in df.columns
    paths = mpc.write_outputs(flight, tmp_path / "run")
    names = {p.name for p in paths}
    assert {"summary.json", "log.parquet", "report.pdf"} <= names and "log.npz" not in names
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == flight.status and summary["steps"] == flight.summary.steps
    assert mpc.write_report(tmp_path / "run", tmp_path / "again.pdf").stat().st_size > 0


@pytest.mark.slow
def test_start_from_skips_the_controllers_initial_plan(short_plan: mpc.PlanResult,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    from mpc_docking.control.docking import MpcController

    def forbidden(*_a: object, **_k: object) -> None:
        raise AssertionError("initialize() called although a plan was given")

    monkeypatch.setattr(MpcController, "initialize", forbidden)
    flight = mpc.fly(mpc.load_scenario(SHORT), plan=short_plan, mode="point")
    assert flight.status == "point_reached", flight.reason
    assert flight.summary.steps >= 1
    # the given plan is recorded as the run's initial plan (the report's J/J_init)
    assert flight.summary.initial_plan["tf_s"] == pytest.approx(short_plan.tf_s)
    assert flight.summary.events[0]["kind"] == "initial_plan"
    assert "given plan" in str(flight.summary.events[0]["detail"])


@pytest.mark.slow
def test_a_plan_of_another_mode_or_start_is_refused(short_plan: mpc.PlanResult) -> None:
    """fly(plan=...) flew any plan silently: one of another mode, or from another start."""
    with pytest.raises(ValueError, match="a point plan for a synchronized flight"):
        mpc.fly(SHORT, plan=short_plan, mode="synchronized")
    moved = mpc.scenario_with(SHORT, servicer={"position_lvlh_m": [0.0, -10.0, 0.0]})
    with pytest.raises(ValueError, match="plan this scenario"):
        mpc.fly(moved, plan=short_plan, mode="point")


@pytest.mark.slow
def test_readme_snippet_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The README's Python block (the closed loop in five lines) runs as written."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "README has a ```python block"
    code = blocks[0]
    assert len([line for line in code.splitlines() if line.strip()]) <= 5
    monkeypatch.chdir(ROOT)
    script = tmp_path / "snippet.py"
    script.write_text(code.replace('"out/run"', repr(str(tmp_path / "out"))))
    ns = runpy.run_path(str(script))
    assert ns["flight"].status == "docked"


def test_bad_arguments_raise_one_clear_error_before_any_work(tmp_path: Path) -> None:
    """A new user's sweep: a path where a Scenario was expected gave an AttributeError, an
    unknown campaign mode flew point mode, /proc as out a raw FileNotFoundError, an unknown
    compare_solvers solver a numpy error after the corpus was recorded."""
    from mpc_docking.api import _scenario
    from mpc_docking.scenario import ScenarioError
    from mpc_docking.studies.solver_study import check_solver_names
    from mpc_docking.util.io import OutputPathError

    assert _scenario(str(SHORT)) == mpc.load_scenario(SHORT) == _scenario(SHORT)
    with pytest.raises(TypeError, match="scenario must be a Scenario"):
        mpc.fly(None)  # type: ignore[arg-type]
    with pytest.raises(ScenarioError, match="No such file"):
        mpc.plan(tmp_path / "missing.toml")
    with pytest.raises(ValueError, match="mode must be 'point' or 'synchronized'"):
        mpc.run_campaign(SHORT, runs=1, out=tmp_path / "c", mode="nope")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="solver must be one of"):
        mpc.run_campaign(SHORT, runs=1, out=tmp_path / "c", solver="nope")  # type: ignore[arg-type]
    with pytest.raises(OutputPathError, match="under /proc"):
        mpc.run_campaign(SHORT, runs=1, out="/proc/x")
    for budget in (-1.0, 0.0, math.nan):  # the CLI's --time-budget refuses them too
        with pytest.raises(ValueError, match="time_budget_s must be a positive"):
            mpc.run_campaign(SHORT, runs=1, out=tmp_path / "c", time_budget_s=budget)
    assert not (tmp_path / "c").exists()
    with pytest.raises(ValueError, match="unknown solver 'nope'"):
        mpc.compare_solvers(SHORT, solvers=("nope",), closed_loop=False)
    assert check_solver_names([" OSQP", "osqp", "clarabel", ""]) == ["osqp", "clarabel"]
