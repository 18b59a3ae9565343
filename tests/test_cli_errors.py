"""Bad input never gives a traceback: the measured cases of issue 12 and fuzzing.

Every case ends in one line ``error: ...`` on stderr naming the problem, exit status 2 for
bad input (1 for a failure of the work or an unexpected internal error), and no output.
The fuzzers draw command lines from a grammar of the commands' options and values, and
corrupt result directories for ``report``; the heavy jobs are stubbed out, so a command
line that passes every check ends at the stub (exit 1, one line) instead of computing.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from cli_helpers import copy_dir as _copy
from cli_helpers import one_line as _one_line
from cli_helpers import run_cli as _main
from hypothesis import given, settings
from hypothesis import strategies as st

import mpc_docking
from mpc_docking import cli, report
from mpc_docking.errors import MpcDockingError
from mpc_docking.scenario import PLAN_BYTES_PER_INTERVAL, max_n_intervals, memory_bytes

ROOT = Path(__file__).resolve().parents[1]
TUMBLING = ROOT / "scenarios" / "tumbling_target.toml"
BEVILACQUA = ROOT / "scenarios" / "bevilacqua2008_case1.toml"
DATA = Path(__file__).parent / "data"
RUN = DATA / "run_small"
PLAN = DATA / "plan_n20"





class Reached(MpcDockingError):
    """Raised by the stubbed jobs: every check passed and the work would start here."""


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch) -> None:
    """Stub every job so that no command computes anything (or writes anything)."""
    _stub_jobs(monkeypatch)


# --------------------------------------------------------------------------------------
# the measured cases


def test_version() -> None:
    rc, out, err = _main(["--version"])
    assert rc == 0 and out.strip() == f"mpc-docking {mpc_docking.__version__}" and err == ""


def test_plan_n_too_large_is_refused_before_any_work(no_work: None) -> None:
    rc, out, err = _main(["plan", str(TUMBLING), "--N", "100000"])
    assert rc == 2 and out == ""
    line = _one_line(err, "--N 100000", "too large to solve in memory", f"N = {max_n_intervals()}")
    assert "GiB" in line


def test_memory_limit_is_derived_from_the_bytes_per_interval() -> None:
    assert max_n_intervals(10 * 2**30) == int(0.8 * 10 * 2**30 // PLAN_BYTES_PER_INTERVAL)
    assert max_n_intervals(1) == 2
    assert max_n_intervals() == max_n_intervals(memory_bytes())
    # the seed grids fit any machine with 1 GiB
    assert max_n_intervals(2**30) >= 420


def test_validate_rejects_n_intervals_above_the_limit(tmp_path: Path) -> None:
    big = tmp_path / "big.toml"
    n = max_n_intervals() + 1
    big.write_text(TUMBLING.read_text().replace("n_intervals = 210", f"n_intervals = {n}"))
    rc, _, err = _main(["validate", str(big)])
    assert rc == 2
    _one_line(err, "maneuver.n_intervals", str(n), "too large to solve in memory")


def test_run_n_is_explained(no_work: None) -> None:
    for argv in (["run", "--N", "10", str(TUMBLING)], ["run", str(TUMBLING), "--N", "10"]):
        rc, out, err = _main(argv)
        assert rc == 2 and out == ""
        _one_line(err, "run has no --N", "control_period_s")


@pytest.mark.parametrize("command", ["plan", "run", "predict"])
def test_out_is_checked_before_any_work(command: str, tmp_path: Path, no_work: None) -> None:
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    for out, needle in [(a_file, "exists and is not a directory"),
                        (a_file / "sub", "is a file, not a directory"),
                        (Path("/proc/x"), "under /proc")]:
        rc, _, err = _main([command, str(TUMBLING), "--out", str(out)])
        assert rc == 2, err
        _one_line(err, str(out), needle)
    assert a_file.read_text() == "x"
    rc, _, err = _main([command, str(TUMBLING), "--out", str(tmp_path / "new" / "dir")])
    assert rc == 1 and "stub: the work would start here" in _one_line(err)
    assert not (tmp_path / "new").exists()


def test_out_holding_another_kind_of_result_is_refused(tmp_path: Path, no_work: None) -> None:
    """A run written over a plan's files (or a plan over a run's, either over a campaign)
    left a directory neither report could read: refused before any work, naming what the
    directory holds; the same kind is written over as before."""
    kinds = {"plan": "trajectory.npz", "run": "log.parquet", "campaign": "campaign.json"}
    for held, marker in kinds.items():
        d = tmp_path / held
        d.mkdir()
        (d / marker).write_bytes(b"")
        for command in ("plan", "run"):
            rc, _, err = _main([command, str(TUMBLING), "--out", str(d)])
            if command == held:
                assert rc == 1 and "stub: the work would start here" in _one_line(err)
            else:
                assert rc == 2, err
                _one_line(err, str(d), f"holds a {held}'s results", "choose another")
        assert sorted(p.name for p in d.iterdir()) == [marker]


def test_campaign_out_is_checked_before_any_work(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """As run's and plan's: an existing file as --out is bad input (exit 2, one line)."""
    from mpc_docking.campaign import runner

    def reached(*_a: object, **_k: object) -> None:
        raise Reached("stub: the work would start here")

    monkeypatch.setattr(runner, "run_campaign", reached)
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    for out, needle in [(a_file, "exists and is not a directory"),
                        (Path("/proc/x"), "under /proc")]:
        rc, _, err = _main(["campaign", str(TUMBLING), "--runs", "2", "--out", str(out)])
        assert rc == 2, err
        _one_line(err, str(out), needle)
    assert a_file.read_text() == "x"
    rc, _, err = _main(["campaign", str(TUMBLING), "--runs", "2", "--out",
                        str(tmp_path / "new")])
    assert rc == 1 and "stub: the work would start here" in _one_line(err)


def _damaged(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    cases: dict[str, tuple[Path, str]] = {}
    d = _copy(RUN, tmp_path / "truncated")
    (d / "summary.json").write_bytes((RUN / "summary.json").read_bytes()[:200])
    cases["truncated summary"] = (d, "not valid JSON")
    d = _copy(RUN, tmp_path / "braces")
    (d / "summary.json").write_text("{}")
    cases["{}"] = (d, "empty summary")
    d = _copy(RUN, tmp_path / "list")
    (d / "summary.json").write_text("[1, 2]")
    cases["a list"] = (d, "not an object")
    d = _copy(RUN, tmp_path / "corrupt_npz")
    (d / "log.npz").write_bytes((RUN / "log.npz").read_bytes()[:300])
    cases["corrupt log.npz"] = (d, "log.npz: unreadable or corrupt")
    d = _copy(RUN, tmp_path / "corrupt_parquet")
    (d / "log.npz").unlink()
    (d / "log.parquet").write_bytes(b"PAR1 not really")
    cases["corrupt log.parquet"] = (d, "log.parquet: unreadable or corrupt")
    d = _copy(PLAN, tmp_path / "corrupt_trajectory")
    (d / "trajectory.npz").write_bytes(b"\x00" * 64)
    cases["corrupt trajectory.npz"] = (d, "trajectory.npz: unreadable or corrupt")
    d = _copy(RUN, tmp_path / "no_log")
    (d / "log.npz").unlink()
    cases["no log"] = (d, "neither trajectory.npz nor log.parquet")
    cases["missing dir"] = (tmp_path / "missing", "no such directory")
    (tmp_path / "empty").mkdir()
    cases["empty dir"] = (tmp_path / "empty", "empty directory")
    cases["a file"] = (RUN / "summary.json", "not a directory")
    return cases


def test_report_on_damaged_directories(tmp_path: Path) -> None:
    for name, (directory, needle) in _damaged(tmp_path).items():
        before = sorted(p.name for p in directory.iterdir()) if directory.is_dir() else None
        rc, out, err = _main(["report", str(directory)])
        assert rc == 2, (name, err)
        _one_line(err, needle)
        assert out == ""
        if before is not None:  # no partial output
            assert sorted(p.name for p in directory.iterdir()) == before, name


def test_unexpected_error_is_one_line_with_a_hint(monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(*_a: object, **_k: object) -> None:
        raise RuntimeError("something\nbroke")

    monkeypatch.setattr(cli.validate, "scenario_summary", boom)
    rc, _, err = _main(["validate", str(TUMBLING)])
    assert rc == 1
    _one_line(err, "unexpected RuntimeError: something broke", "--debug")
    with pytest.raises(RuntimeError, match="broke"):
        cli.main(["validate", str(TUMBLING), "--debug"])


def test_usage_errors_are_one_line() -> None:
    for argv, needle in [([], "required: COMMAND"), (["frob"], "invalid choice"),
                         (["plan"], "required: FILE"),
                         (["plan", str(TUMBLING), "--N", "x"], "invalid int value"),
                         (["run", str(TUMBLING), "--mode", "fast"], "invalid choice"),
                         (["run", str(TUMBLING), "--bogus"], "unrecognized arguments")]:
        rc, _, err = _main(argv)
        assert rc == 2
        _one_line(err, needle)


def test_help_agrees_with_the_readme() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    plan_help = cli.build_parser()._subparsers._group_actions[0].choices["plan"]  # type: ignore[union-attr]
    text = " ".join(plan_help.format_help().split())
    assert "default: the scenario's n_intervals, 210 for the seed scenarios" in text
    assert "`--N N` (default: the scenario's `n_intervals`, 210 for the seed scenarios)" in readme
    for name in cli.COMMANDS:
        assert f"`mpc-docking {name}" in readme, name
    assert "`mpc-docking --version`" in readme


def test_cli_overrides_are_the_options_given() -> None:
    got = cli.explicit_options(["run", str(TUMBLING), "--solver", "osqp", "--noise",
                                "--out", "x", "--quiet"])
    assert got == {"solver": "osqp", "noise": True, "out": "x"}
    assert cli.explicit_options(["run", str(TUMBLING)]) == {}


# --------------------------------------------------------------------------------------
# fuzzing the command line


def _values(tmp: Path) -> dict[str, st.SearchStrategy[str]]:
    number = st.one_of(
        st.sampled_from(["0", "-1", "1e9", "5", "nan", "inf", "-inf", "1e-300", "abc", "",
                         "2", "420", "100000", "3.5", "0x10", "1,2"]),
        st.integers(-10**7, 10**7).map(str),
        st.floats(allow_nan=True, allow_infinity=True).map(repr),
        st.text(max_size=6))
    path = st.sampled_from([str(TUMBLING), str(BEVILACQUA), str(tmp / "missing.toml"),
                            str(tmp), "/proc/x", "", "-", str(RUN / "summary.json")])
    return {"num": number, "path": path,
            "out": st.sampled_from([str(tmp / "o"), "/proc/x", str(RUN / "summary.json"),
                                    str(tmp / "f" / "x"), ""])}


OPTIONS: dict[str, list[tuple[str, str | None]]] = {
    "validate": [],
    "predict": [("--out", "out"), ("--dt", "num")],
    "plan": [("--N", "num"), ("--solver", "solver"), ("--tf", "num"), ("--compare", "num"),
             ("--cost", "cost"), ("--out", "out")],
    "run": [("--solver", "solver"), ("--mode", "mode"), ("--tf", "num"), ("--noise", None),
            ("--record-subproblems", None), ("--cost", "cost"), ("--corridor", "num"),
            ("--N", "num"), ("--out", "out")],
    "report": [],
    "bench": [("--runs", "num"), ("--N", "num"), ("--solver", "solver"), ("--no-ipopt", None)],
}
"""The grammar: each command's options and the kind of value each takes."""


@st.composite
def command_lines(draw: st.DrawFn, tmp: Path) -> list[str]:
    values = _values(tmp) | {
        "solver": st.sampled_from(["clarabel", "osqp", "ecos", "clarabel,osqp", ""]),
        "mode": st.sampled_from(["point", "synchronized", "x"]),
        "cost": st.sampled_from(["fuel", "fuel_l1", "energy", "time_fuel", "bolza"]),
    }
    command = draw(st.sampled_from([*OPTIONS, "frob", "--version", "--help", ""]))
    argv = [command] if command else []
    if command in ("report",):
        argv.append(draw(st.sampled_from([str(RUN), str(PLAN), str(tmp), str(tmp / "no"),
                                          str(RUN / "summary.json")])))
    elif command == "bench":
        argv.append(draw(st.sampled_from(["plan", "run", "rendezvous", "x"])))
    elif command in OPTIONS:
        if draw(st.booleans()) or command == "validate":
            argv.append(draw(values["path"]))
    grammar = OPTIONS.get(command) or [("--out", "out"), ("--x", "num")]
    for option, kind in draw(st.lists(st.sampled_from(grammar), max_size=4)):
        argv.append(option)
        if kind is not None and draw(st.booleans() if option == "--corridor" else st.just(True)):
            argv.append(draw(values[kind]))
    if draw(st.booleans()):
        argv.append(draw(st.sampled_from(["--quiet", "-q", "--bogus", "extra"])))
    return argv


@settings(max_examples=150)
@given(data=st.data())
def test_fuzz_command_lines_never_trace_back(data: st.DataObject, tmp_path_factory:
                                             pytest.TempPathFactory) -> None:
    tmp = tmp_path_factory.getbasetemp() / "fuzz_cli"
    tmp.mkdir(exist_ok=True)
    argv = data.draw(command_lines(tmp))
    with pytest.MonkeyPatch.context() as mp:
        _stub_jobs(mp)
        rc, _, err = _main(argv)
    assert rc in (0, 1, 2), (argv, rc, err)
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) <= 1, (argv, err)
    if rc != 0:
        assert len(lines) == 1 and lines[0].startswith("error: "), (argv, err)
        assert "--debug" not in lines[0], (argv, err)
    assert not (tmp / "o").exists() and not (tmp / "f").exists(), argv


def _stub_jobs(mp: pytest.MonkeyPatch) -> None:
    from mpc_docking.jobs import plan as plan_job
    from mpc_docking.jobs import rendezvous as rendezvous_job
    from mpc_docking.jobs import run as run_job
    from mpc_docking.studies import bench

    def reached(*_a: object, **_k: object) -> None:
        raise Reached("stub: the work would start here")

    for module, name in [(plan_job, "execute_plan"), (run_job, "execute_run"),
                         (rendezvous_job, "execute_rendezvous_plan"),
                         (rendezvous_job, "execute_rendezvous_run"),
                         (cli.predict, "predict_scenario_target"), (bench, "bench_plan"),
                         (bench, "bench_run"), (bench, "bench_rendezvous"),
                         (report, "write_plan_report"), (report, "write_run_report"),
                         (report, "write_rendezvous_report")]:
        mp.setattr(module, name, reached)


# --------------------------------------------------------------------------------------
# fuzzing result directories


def _corruptions() -> st.SearchStrategy[tuple[str, str, object]]:
    files = st.sampled_from(["summary.json", "log.npz", "scenario.toml", "trajectory.npz"])
    json_values = st.recursive(
        st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(),
        lambda kids: st.lists(kids, max_size=3) | st.dictionaries(st.text(max_size=5), kids,
                                                                  max_size=3), max_leaves=6)
    return st.one_of(
        st.tuples(st.just("truncate"), files, st.floats(0.0, 0.999)),
        st.tuples(st.just("garbage"), files, st.binary(max_size=64)),
        st.tuples(st.just("delete"), files, st.none()),
        st.tuples(st.just("summary"), st.just("summary.json"), json_values),
        st.tuples(st.just("field"), st.sampled_from(["status", "steps", "t_dock_s", "solver",
                                                     "scenario", "N", "tf_s", "created_utc",
                                                     "scenario_file"]), json_values),
    )


@settings(max_examples=80)
@given(which=st.sampled_from(["run", "plan"]), damage=st.lists(_corruptions(), min_size=1,
                                                                max_size=3))
def test_fuzz_damaged_result_directories(which: str, damage: list[tuple[str, str, object]],
                                         tmp_path_factory: pytest.TempPathFactory) -> None:
    base = tmp_path_factory.mktemp("dir")
    d = _copy(RUN if which == "run" else PLAN, base / which)
    for kind, name, arg in damage:
        path = d / name
        if kind == "truncate" and path.is_file():
            data = path.read_bytes()
            path.write_bytes(data[: int(len(data) * float(arg))])  # type: ignore[arg-type]
        elif kind == "garbage":
            path.write_bytes(arg)  # type: ignore[arg-type]
        elif kind == "delete":
            path.unlink(missing_ok=True)
        elif kind == "summary":
            path.write_text(json.dumps(arg))
        elif kind == "field" and (d / "summary.json").is_file():
            try:
                summary = json.loads((d / "summary.json").read_text())
            except ValueError:
                continue
            if isinstance(summary, dict):
                summary[name] = arg
                (d / "summary.json").write_text(json.dumps(summary))
    before = sorted(p.name for p in d.iterdir())

    loaded: list[object] = []

    def load_only(result_dir: Path, out: Path | None = None) -> Path:
        # the real loaders, without the (slow) rendering
        loader = {"plan": report.load_plan_result, "run": report.load_run_record}
        loaded.append(loader[which](result_dir))
        return Path(result_dir) / "report.pdf"

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(report, "write_plan_report", load_only)
        mp.setattr(report, "write_run_report", load_only)
        rc, _, err = _main(["report", str(d)])
    assert rc in (0, 1, 2), (damage, rc, err)
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip()]
    if rc == 0:
        assert lines == [] and loaded, (damage, err)
    else:
        assert len(lines) == 1 and lines[0].startswith("error: "), (damage, err)
        assert "--debug" not in lines[0], (damage, err)
    assert sorted(p.name for p in d.iterdir()) == before


@pytest.mark.parametrize(("argv", "needle"), [
    (["bench", "plan", "--N", "0", "--runs", "1"], "--N must be at least 2"),
    (["bench", "plan", "--N", "100000000", "--runs", "1"], "too large to solve in memory"),
    (["bench", "rendezvous", "--solver", "osqp"], "bench rendezvous has no --solver"),
    (["crossval", str(ROOT / "tests" / "data" / "short_rendezvous.toml")],
     "crossval flies dof-6 dockings"),
    (["run", str(ROOT / "tests" / "data" / "short_rendezvous.toml"), "--record-subproblems"],
     "--record-subproblems records the docking MPC's subproblems"),
    (["compare-solvers", str(TUMBLING), "--solvers", "osqp,nope"], "unknown solver 'nope'"),
    (["compare-solvers", str(TUMBLING), "--solvers", " , "], "no solver to compare"),
])
def test_options_no_command_can_use_are_refused_before_any_work(
        argv: list[str], needle: str, no_work: None, monkeypatch: pytest.MonkeyPatch) -> None:
    """Found by a new user's sweep: each was work done and then a crash (bench --N 0), an
    out-of-memory kill (bench --N 1e8), silently ignored (bench rendezvous --solver, a
    dof-3 run's --record-subproblems, a misspelt compare-solvers solver) or a message about
    an option not given (crossval of a rendezvous named --plant)."""
    from mpc_docking.studies import solver_study

    def reached(*_a: object, **_k: object) -> None:
        raise Reached("stub: the work would start here")

    monkeypatch.setattr(solver_study, "compare_solvers", reached)
    rc, _, err = _main(argv)
    assert rc == 2, err
    _one_line(err, needle)


def test_options_a_scenario_cannot_use_are_refused(tmp_path: Path, no_work: None) -> None:
    """Options that were silently ignored: --noise on a scenario without navigation noise
    (flew without noise, printing "noise on"), a dof-3 run's --mode point and plan's
    --ipopt."""
    quiet = tmp_path / "quiet.toml"
    short = ROOT / "tests" / "data" / "short_docking.toml"
    quiet.write_text("\n".join(line for line in short.read_text().splitlines()
                               if "sigma" not in line) + "\n")
    rc, _, err = _main(["run", str(quiet), "--noise", "--out", str(tmp_path / "a")])
    assert rc == 2
    _one_line(err, "--noise", "has no navigation noise")
    case1 = ROOT / "scenarios" / "bevilacqua2008_case1.toml"
    rc, _, err = _main(["run", str(case1), "--mode", "point", "--out", str(tmp_path / "b")])
    assert rc == 2
    _one_line(err, "--mode point", "dof-3 rendezvous")
    rc, _, err = _main(["plan", str(case1), "--ipopt", "--out", str(tmp_path / "c")])
    assert rc == 2
    _one_line(err, "--ipopt", "dof-3 rendezvous")
    assert not any(tmp_path.glob("[abc]"))


def test_a_docking_too_far_ahead_for_the_horizon_is_refused(tmp_path: Path,
                                                           no_work: None) -> None:
    """The controller's horizon grows with the docking time (its attitude RK4 must stay
    stable at the target's tumble rate); past MAX_HORIZON_INTERVALS the run is refused up
    front, naming the latest time that fits, instead of flying a step far over its budget."""
    import mpc_docking as mpc

    rc, _, err = _main(["run", str(TUMBLING), "--tf", "30000"])
    assert rc == 2
    _one_line(err, "--tf", "horizon intervals", "more than 400", "schedule it before")
    with pytest.raises(ValueError, match="horizon intervals"):
        mpc.fly(TUMBLING, tf_s=30000.0)
    # a campaign's nominal docking time likewise, before any run
    long = tmp_path / "long.toml"
    long.write_text(TUMBLING.read_text().replace("tf_max_s = 420.0", "tf_max_s = 30000.0"))
    rc, _, err = _main(["campaign", str(long), "--runs", "2", "--out", str(tmp_path / "c")])
    assert rc == 2
    _one_line(err, "horizon intervals", "schedule it before")
    with pytest.raises(ValueError, match="horizon intervals"):
        mpc.run_campaign(long, runs=2, out=tmp_path / "c")
    assert not (tmp_path / "c").exists()
