"""The ``mpc-docking`` command line and the atomic writers behind it."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mpc_docking import cli
from mpc_docking.models.target import predict_target
from mpc_docking.scenario import load_scenario
from mpc_docking.util import io as mio

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "scenarios"
SCENARIO_FILES = sorted(SCENARIO_DIR.glob("*.toml"))
MICHAEL = SCENARIO_DIR / "michael2013_tumbling.toml"
TUMBLING = SCENARIO_DIR / "tumbling_target.toml"
BEVILACQUA = SCENARIO_DIR / "bevilacqua2008_case1.toml"
OUTPUTS = ("target_prediction.npz", "target_prediction.csv", "target_prediction.png")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _bad_scenario(tmp_path: Path) -> Path:
    path = tmp_path / "bad.toml"
    path.write_text(MICHAEL.read_text().replace("mass_kg = 100.0", "mass_kg = -3.0"))
    return path


def _single_error_line(stderr: str, *needles: str) -> str:
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("error: "), stderr
    assert "Traceback" not in stderr
    for needle in needles:
        assert needle in lines[0], (needle, stderr)
    return lines[0]


# --------------------------------------------------------------------------------------
# validate


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=[p.stem for p in SCENARIO_FILES])
def test_validate_all_scenarios(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["validate", str(path)]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    scn = load_scenario(path)
    assert scn.name in out and f"dof {scn.dof}" in out
    assert f"attitude_frame {scn.attitude_frame}" in out
    assert f"n = {scn.orbit.mean_motion_radps:.6e} rad/s" in out
    assert f"N = {scn.maneuver.n_intervals}" in out
    assert f"tf in [{scn.maneuver.tf_min_s:.6g}, {scn.maneuver.tf_max_s:.6g}] s" in out
    assert f"thrust <= {scn.servicer.max_thrust_N:.6g} N" in out
    assert len(out.splitlines()) <= 10  # short


def test_validate_malformed_scenario(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = _bad_scenario(tmp_path)
    assert cli.main(["validate", str(bad)]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    _single_error_line(err, "servicer.mass_kg", "-3.0", "must be positive", str(bad))


@pytest.mark.parametrize("content, field", [
    ("name = 'x'\n[orbit\n", "not valid TOML"),
    (None, "No such file"),
])
def test_validate_unreadable_file(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                  content: str | None, field: str) -> None:
    path = tmp_path / "x.toml"
    if content is not None:
        path.write_text(content)
    assert cli.main(["validate", str(path)]) == 2
    _single_error_line(capsys.readouterr().err, field)


def test_usage_errors_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([]) == 2
    assert cli.main(["frobnicate"]) == 2
    assert cli.main(["predict", str(MICHAEL), "--dt", "-2"]) == 2
    assert cli.main(["predict", str(MICHAEL), "--dt", "nan"]) == 2
    assert "Traceback" not in capsys.readouterr().err
    assert cli.main(["--help"]) == 0
    assert "validate" in capsys.readouterr().out


# --------------------------------------------------------------------------------------
# predict


def test_predict_writes_files_equal_to_predict_target(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "pred"
    assert cli.main(["predict", str(TUMBLING), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(OUTPUTS)  # no temp files left
    assert capsys.readouterr().out.count("wrote ") == 3

    scn = load_scenario(TUMBLING)
    body = scn.target.body
    assert body is not None
    t = np.linspace(0.0, 420.0, 211)  # default step tf_max / N = 2 s
    ref = predict_target(body.quaternion, body.rate_body_radps, body.inertia_kgm2,
                         body.docking_point_body_m, t, mean_motion=scn.orbit.mean_motion_radps,
                         attitude_frame="inertial")
    with np.load(out / "target_prediction.npz", allow_pickle=False) as npz:
        assert sorted(npz.files) == sorted(
            ["t", "quaternion", "rate_body", "port_lvlh", "port_velocity_lvlh"])
        for key in npz.files:
            np.testing.assert_array_equal(npz[key], getattr(ref, key))  # deterministic: exact

    csv_path = out / "target_prediction.csv"
    header = csv_path.read_text().splitlines()[0].split(",")
    assert header == list(cli.predict.PREDICTION_CSV_COLUMNS)
    table = np.loadtxt(csv_path, delimiter=",", skiprows=1)
    expected = np.column_stack([ref.t, ref.quaternion, ref.rate_body, ref.port_lvlh,
                                ref.port_velocity_lvlh])
    np.testing.assert_array_equal(table, expected)  # %.17g round-trips doubles exactly

    png = (out / "target_prediction.png").read_bytes()
    assert png.startswith(PNG_SIGNATURE) and len(png) > 10_000


def test_predict_default_directory_and_dt(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert cli.main(["predict", str(MICHAEL), "--dt", "8"]) == 0
    out = tmp_path / "reports" / "michael2013_tumbling" / "prediction"
    assert sorted(p.name for p in out.iterdir()) == sorted(OUTPUTS)
    with np.load(out / "target_prediction.npz") as npz:
        t = npz["t"]
    # 420 / 8 = 52.5 -> 53 intervals of 7.92 s, ending exactly at tf_max
    assert t.size == 54 and t[0] == 0.0 and t[-1] == 420.0
    assert np.max(np.diff(t)) <= 8.0


def test_prediction_grid() -> None:
    np.testing.assert_array_equal(cli.predict.prediction_grid(420.0, 2.0), np.linspace(0, 420, 211))
    assert cli.predict.prediction_grid(420.0, 420.0).tolist() == [0.0, 420.0]
    assert cli.predict.prediction_grid(420.0, 1000.0).tolist() == [0.0, 420.0]
    with pytest.raises(cli.CommandError, match="grid points"):
        cli.predict.prediction_grid(420.0, 1e-6)


def test_predict_rejects_3dof_and_writes_nothing(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "pred"
    assert cli.main(["predict", str(BEVILACQUA), "--out", str(out)]) == 2
    _single_error_line(capsys.readouterr().err, "dof = 6", "bevilacqua2008_case1")
    assert not out.exists()


def test_predict_bad_scenario_writes_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    bad = _bad_scenario(tmp_path)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert cli.main(["predict", str(bad)]) == 2
    assert cli.main(["predict", str(bad), "--out", str(work / "explicit")]) == 2
    _, err = capsys.readouterr()
    assert err.count("error: ") == 2 and "servicer.mass_kg" in err
    assert list(work.iterdir()) == []  # not even the directory


def test_predict_render_failure_writes_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    def broken(*_args: object) -> object:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(cli.predict, "prediction_figure", broken)
    out = tmp_path / "pred"
    assert cli.main(["predict", str(MICHAEL), "--out", str(out)]) == 1
    _single_error_line(capsys.readouterr().err, "No space left on device")
    assert not out.exists()


def test_subcommand_registry_is_extensible(monkeypatch: pytest.MonkeyPatch,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(cli.base, "COMMANDS", dict(cli.COMMANDS))

    def hello_arguments(parser: argparse.ArgumentParser) -> None:
        cli.add_scenario_argument(parser)
        parser.add_argument("--times", type=int, default=1)

    @cli.command("hello", help="say hello", arguments=hello_arguments)
    def hello(args: argparse.Namespace) -> int:
        """Greet a scenario."""
        print(f"hello {load_scenario(args.scenario).name}" * args.times)
        return 7

    assert cli.main(["hello", str(MICHAEL), "--times", "2"]) == 7
    assert capsys.readouterr().out.count("hello michael2013_tumbling") == 2
    with pytest.raises(ValueError, match="already registered"):
        cli.command("hello", help="again", arguments=hello_arguments)(hello)
    assert list(cli.base.COMMANDS)[:2] == ["validate", "predict"]


@pytest.mark.slow
def test_python_dash_m_entry_point(tmp_path: Path) -> None:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    ok = subprocess.run([sys.executable, "-m", "mpc_docking", "validate", str(MICHAEL)],
                        capture_output=True, text=True, env=env, timeout=60, check=False)
    assert ok.returncode == 0, ok.stderr
    assert "michael2013_tumbling" in ok.stdout and ok.stderr == ""
    bad = subprocess.run([sys.executable, "-m", "mpc_docking", "validate",
                          str(_bad_scenario(tmp_path))],
                         capture_output=True, text=True, env=env, timeout=60, check=False)
    assert bad.returncode == 2
    _single_error_line(bad.stderr, "servicer.mass_kg")


# --------------------------------------------------------------------------------------
# atomic writers


def test_atomic_write_replaces_and_keeps_mode(tmp_path: Path) -> None:
    path = tmp_path / "sub" / "a.txt"
    mio.atomic_write_text(path, "one\n")
    assert path.read_text() == "one\n"
    os.chmod(path, 0o640)
    mio.atomic_write_bytes(path, b"two")
    assert path.read_bytes() == b"two"
    assert path.stat().st_mode & 0o777 == 0o640
    assert [p.name for p in path.parent.iterdir()] == ["a.txt"]


def test_atomic_write_failure_leaves_old_file_and_no_temp(tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "a.npz"
    mio.atomic_savez(path, x=np.arange(3.0))

    def failing_replace(src: str, dst: str) -> None:
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(OSError, match="Input/output"):
        mio.atomic_savez(path, x=np.arange(5.0))
    monkeypatch.undo()
    assert [p.name for p in tmp_path.iterdir()] == ["a.npz"]
    with np.load(path) as npz:
        np.testing.assert_array_equal(npz["x"], np.arange(3.0))


def test_atomic_savez_exact_path_and_no_pickle(tmp_path: Path) -> None:
    path = tmp_path / "data.bin"
    mio.atomic_savez(path, a=[1.0, 2.0], b=np.eye(2))
    assert [p.name for p in tmp_path.iterdir()] == ["data.bin"]  # no ".npz" appended
    with np.load(path, allow_pickle=False) as npz:
        np.testing.assert_array_equal(npz["b"], np.eye(2))
    with pytest.raises(ValueError):
        mio.atomic_savez(tmp_path / "obj.npz", o=np.array([{"a": 1}], dtype=object))
    assert not (tmp_path / "obj.npz").exists()


def test_atomic_savefig(tmp_path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure()
    fig.subplots().plot([0, 1], [1, 0])
    path = mio.atomic_savefig(fig, tmp_path / "f.png", dpi=50)
    assert path.read_bytes().startswith(PNG_SIGNATURE)
    with pytest.raises(ValueError, match="suffix"):
        mio.atomic_savefig(fig, tmp_path / "nosuffix")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.png"]


def test_write_json(tmp_path: Path) -> None:
    path = mio.write_json(tmp_path / "r.json",
                          {"b": np.float64(1.5), "a": np.arange(2), "p": Path("x/y")})
    text = path.read_text()
    assert text == '{\n  "a": [\n    0,\n    1\n  ],\n  "b": 1.5,\n  "p": "x/y"\n}\n'
    assert json.loads(text) == {"a": [0, 1], "b": 1.5, "p": "x/y"}
    with pytest.raises(ValueError):
        mio.write_json(tmp_path / "nan.json", {"x": float("nan")})
    with pytest.raises(TypeError):
        mio.write_json(tmp_path / "obj.json", {"x": object()})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]
