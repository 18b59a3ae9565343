"""``mpc-docking replay``: the scene's conventions, the interactive HTML, the video, the
campaign's worst runs and every kind of bad input.

The quick tests replay ``tests/data/run_small`` (the default scenario's run, 22 logged
steps, nothing flown); the slow ones encode videos (a few frames) and fly
``tests/data/short_docking.toml`` (50 steps of 4 s) or two runs of
``tests/data/campaign_short.toml``.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from cli_helpers import copy_dir as _copy
from cli_helpers import one_line as _one_line
from cli_helpers import run_cli as _main
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from mpc_docking.errors import ResultDirError
from mpc_docking.models.ports import PortFrame
from mpc_docking.replay import load_scene, missing_packages, render_replay, write_replay
from mpc_docking.replay.scene import (
    MIN_ASPECT,
    ReplayScene,
    body_shape,
    equivalent_box_proportions,
)
from mpc_docking.scenario import load_scenario
from mpc_docking.util.io import read_run_log

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).parent / "data"
RUN = DATA / "run_small"
PLAN = DATA / "plan_n20"
SHORT = DATA / "short_docking.toml"
CAMPAIGN = DATA / "campaign_short.toml"
HAVE_PLOTLY = not missing_packages(html=True, video=None)
HAVE_FFMPEG = not missing_packages(html=False, video="mp4")
needs_plotly = pytest.mark.skipif(not HAVE_PLOTLY, reason="needs the replay extra (plotly)")
needs_ffmpeg = pytest.mark.skipif(not HAVE_FFMPEG,
                                  reason="needs the replay extra (imageio-ffmpeg)")





def _listing(d: Path) -> list[str]:
    return sorted(str(p.relative_to(d)) for p in d.rglob("*")) if d.is_dir() else []


@pytest.fixture(scope="module")
def scene() -> ReplayScene:
    return load_scene(RUN)


def _lvlh_from_inertial(t: float, n: float) -> np.ndarray:
    """``C(t)``: inertial (= LVLH at t = 0) to LVLH, LVLH turning about z at n."""
    c, s = math.cos(n * t), math.sin(n * t)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


# --------------------------------------------------------------------------------------
# the scene's conventions


def test_the_drawn_port_frame_is_the_scenarios() -> None:
    """The replay draws the scenario's port frames (mpc_docking.models.ports): a port on +y
    (the seed scenarios) has up = body +x."""
    shape = body_shape((1000.0, 2000.0, 1000.0), 1.0, PortFrame.of((0.0, 1.01, 0.0)))
    np.testing.assert_array_equal(shape.port_axis_body, [0.0, 1.0, 0.0])
    np.testing.assert_array_equal(shape.up_body, [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(shape.port_body_m, [0.0, 1.01, 0.0])


@settings(max_examples=60)
@given(sides=st.tuples(*[st.floats(0.3, 4.0)] * 3), mass=st.floats(1.0, 1e4),
       radius=st.floats(0.2, 5.0))
def test_the_body_box_is_the_uniform_box_of_its_inertia(
        sides: tuple[float, float, float], mass: float, radius: float) -> None:
    """A uniform box's inertia gives back its proportions (sides within 1:5 of each other:
    the drawn box keeps each side at least MIN_ASPECT of the longest), scaled so that the
    half-diagonal is the safety radius."""
    a = np.array(sides)
    J = mass / 12.0 * np.array([a[1] ** 2 + a[2] ** 2, a[0] ** 2 + a[2] ** 2,
                                a[0] ** 2 + a[1] ** 2])
    p = equivalent_box_proportions(J)
    expected = np.maximum(a / a.max(), MIN_ASPECT)
    np.testing.assert_allclose(p, expected, rtol=1e-6, atol=1e-9)
    shape = body_shape(tuple(J), radius, PortFrame.of((0.0, 1.0, 0.0)))
    assert np.linalg.norm(shape.half_extents_m) == pytest.approx(radius)


def test_a_plate_like_inertia_stays_a_visible_slab() -> None:
    """diag(1000, 2000, 1000) is a thin plate in x-z: drawn 1 : 0.2 : 1 in the safety
    sphere of 1 m."""
    shape = body_shape((1000.0, 2000.0, 1000.0), 1.0, PortFrame.of((0.0, 1.01, 0.0)))
    h = shape.half_extents_m
    np.testing.assert_allclose(h / h.max(), [1.0, MIN_ASPECT, 1.0])
    assert np.linalg.norm(h) == pytest.approx(1.0)


def test_the_scene_states_are_the_logged_truth(scene: ReplayScene) -> None:
    """States at 0 (the scenario's start) and at the end of each logged period; the readout
    figures computed from them agree with the log's own columns."""
    log = read_run_log(RUN)
    Ts = scene.control_period_s
    np.testing.assert_allclose(scene.t_s, np.r_[0.0, log["t"] + Ts])
    snap = scene.logged()
    np.testing.assert_allclose(snap.rho_m[1:], log["rho"], atol=1e-12)
    np.testing.assert_allclose(snap.docking_error_m[1:],
                               np.linalg.norm(log["docking_position_error"], axis=1),
                               rtol=0.0, atol=1e-8)  # the plant's ECI rounding: ~1e-9 m
    np.testing.assert_allclose(snap.attitude_error_deg[1:], log["attitude_error_deg"],
                               atol=1e-6)
    np.testing.assert_allclose(snap.range_m, np.linalg.norm(snap.rho_m, axis=1))
    assert snap.range_m[0] == pytest.approx(10.0)


@settings(max_examples=40)
@given(max_frames=st.integers(2, 40))
def test_frame_indices_keep_the_ends_and_the_capture(scene: ReplayScene,
                                                     max_frames: int) -> None:
    idx = scene.frame_indices(max_frames)
    assert len(idx) <= max(max_frames, 3)
    assert idx[0] == 0 and idx[-1] == scene.t_s.size - 1
    assert np.all(np.diff(idx) > 0)
    cap = scene.capture_index()
    assert cap is not None and cap in idx


@settings(max_examples=30)
@given(t=st.floats(0.0, 430.0))
def test_sampling_interpolates_between_states_and_is_exact_at_them(
        scene: ReplayScene, t: float) -> None:
    snap = scene.sample(np.array([t]))
    R = snap.R_servicer[0]
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
    k = int(np.searchsorted(scene.t_s, min(t, scene.t_end_s)))
    lo = scene.x_lvlh[max(k - 1, 0), :3]
    hi = scene.x_lvlh[min(k, scene.t_s.size - 1), :3]
    assert np.all(snap.rho_m[0] >= np.minimum(lo, hi) - 1e-9)
    assert np.all(snap.rho_m[0] <= np.maximum(lo, hi) + 1e-9)
    exact = scene.sample(scene.t_s)
    np.testing.assert_array_equal(exact.rho_m, scene.x_lvlh[:, :3])


# --------------------------------------------------------------------------------------
# the interactive HTML


@needs_plotly
def test_the_html_is_one_self_contained_file_with_frames_and_a_slider(tmp_path: Path) -> None:
    d = _copy(RUN, tmp_path / "run")
    paths = write_replay(d, html=True, video=None)
    assert [p.name for p in paths] == ["replay.html"]
    text = (d / "replay.html").read_text(encoding="utf-8")
    assert not re.search(r"<script[^>]*\bsrc\s*=", text), "an external script"
    assert not re.search(r"<link[^>]*\bhref\s*=", text), "an external style sheet"
    assert "Plotly.newPlot" in text and "Plotly.addFrames" in text
    assert '"sliders"' in text and '"updatemenus"' in text
    assert text.count('"name":"k') >= 22  # one frame per state (23 states)
    assert 1e6 < len(text) < 12e6
    assert sorted(p.name for p in d.iterdir()) == sorted(
        [*(p.name for p in RUN.iterdir()), "replay.html"])


def _trace(fig: Any, name_start: str, frame: Any = None) -> Any:
    """The trace of ``fig`` (or its animated copy in ``frame``) whose name starts so."""
    data = list(fig.data)
    if frame is not None:
        for tid, tr in zip(frame.traces, frame.data, strict=True):
            data[tid] = tr
    hits = [tr for tr in data if (tr.name or "").startswith(name_start)]
    assert hits, name_start
    return hits[0]


@needs_plotly
def test_the_bodies_are_drawn_at_the_logged_attitude(scene: ReplayScene) -> None:
    """A corner of each box in a frame is the body corner rotated by the log's quaternion
    (scipy, scalar last, body -> inertial) and by C(t) into LVLH, about the CoM (servicer:
    rho; target: the origin)."""
    from mpc_docking.replay.html import replay_figure

    fig = replay_figure(scene)
    log = read_run_log(RUN)
    sc = load_scenario(RUN / "scenario.toml")
    n = sc.orbit.mean_motion_radps
    assert len(fig.frames) == scene.t_s.size
    for k in (5, 14, 22):
        frame = fig.frames[k]
        row = k - 1  # frame 0 is the start, frame k the end of logged period k - 1
        t = float(log["t"][row]) + scene.control_period_s
        for who, name, centre in (("servicer", "servicer,", log["rho"][row]),
                                  ("target", "target,", np.zeros(3))):
            q = log[f"xa_{who}"][row, 3:]
            R = _lvlh_from_inertial(t, n) @ Rotation.from_quat(q).as_matrix()
            shape = scene.servicer if who == "servicer" else scene.target
            corner = shape.half_extents_m * np.array([-1.0, -1.0, -1.0])  # corner 0
            mesh = _trace(fig, name, frame)
            got = np.array([mesh.x[0], mesh.y[0], mesh.z[0]])
            np.testing.assert_allclose(got, centre + R @ corner, atol=2e-6)  # float32
    # the frame's readout names its time
    assert "t = 420.0 s" in fig.frames[-1].layout.annotations[0].text
    assert "CAPTURED" in fig.frames[-1].layout.annotations[0].text
    assert "CAPTURED" not in fig.frames[-2].layout.annotations[0].text


@needs_plotly
def test_the_capture_is_marked_at_t_capture(scene: ReplayScene) -> None:
    """The capture point is the target's docking point at t_capture; a line at t_capture
    on both time plots; the capture button jumps to that frame."""
    from mpc_docking.replay.html import replay_figure

    summary = json.loads((RUN / "summary.json").read_text())
    t_cap = summary["t_capture_s"]
    fig = replay_figure(scene)
    marker = _trace(fig, "capture point")
    log = read_run_log(RUN)
    sc = load_scenario(RUN / "scenario.toml")
    k = int(np.argmin(np.abs(log["t"] + scene.control_period_s - t_cap)))
    R = _lvlh_from_inertial(t_cap, sc.orbit.mean_motion_radps) @ Rotation.from_quat(
        log["xa_target"][k, 3:]).as_matrix()
    assert sc.target.body is not None
    expected = R @ np.array(sc.target.body.docking_point_body_m)
    np.testing.assert_allclose([marker.x[0], marker.y[0], marker.z[0]], expected, atol=1e-9)
    assert f"t = {t_cap:g} s" in marker.name
    lines = [s for s in fig.layout.shapes if s.x0 == t_cap and s.x1 == t_cap]
    assert {s.xref for s in lines} == {"x", "x2"}
    capture_button = fig.layout.updatemenus[0].buttons[2]
    name = capture_button.args[0][0]
    frame = next(f for f in fig.frames if f.name == name)
    assert "CAPTURED" in frame.layout.annotations[0].text


@needs_plotly
def test_html_frames_are_subsampled_to_the_limit(scene: ReplayScene) -> None:
    from mpc_docking.replay.html import replay_figure

    fig = replay_figure(scene, max_frames=8)
    assert len(fig.frames) <= 8 and len(fig.layout.sliders[0].steps) == len(fig.frames)
    assert "CAPTURED" in fig.frames[-1].layout.annotations[0].text


# --------------------------------------------------------------------------------------
# the video


def test_video_frame_times_play_the_flight_then_hold_the_end(scene: ReplayScene) -> None:
    from mpc_docking.replay.animation import frame_times, hold_frames

    for fps, seconds in ((25, 8.0), (5, 2.0), (1, 2.0), (60, 0.5)):
        frames = round(fps * seconds)
        t = frame_times(scene, frames, fps)
        assert t.size == frames and t[0] == 0.0 and t[-1] == scene.t_end_s
        assert np.all(np.diff(t) >= 0.0)
        hold = hold_frames(frames, fps)
        assert np.all(t[frames - hold:] == scene.t_end_s)
        assert hold <= max(1, frames // 5)


@pytest.mark.slow
@needs_ffmpeg
def test_the_mp4_has_the_frames_and_duration_asked_for(tmp_path: Path) -> None:
    import imageio_ffmpeg

    d = _copy(RUN, tmp_path / "run")
    rc, out, err = _main(["replay", str(d), "--no-html", "--fps", "10", "--seconds", "1.5",
                          "--quiet"])
    assert rc == 0, err
    path = d / "replay.mp4"
    assert f"wrote {path}" in out and not (d / "replay.html").exists()
    frames, secs = imageio_ffmpeg.count_frames_and_secs(str(path))
    assert frames == 15 and secs == pytest.approx(1.5, abs=0.05)
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    assert tuple(meta["size"]) == (1280, 720) and meta["fps"] == pytest.approx(10.0)
    gen.close()
    assert not list(d.glob(".*.tmp"))


@pytest.mark.slow
def test_the_gif_fallback(tmp_path: Path) -> None:
    from PIL import Image

    d = _copy(RUN, tmp_path / "run")
    out = tmp_path / "elsewhere"
    rc, _, err = _main(["replay", str(d), "--no-html", "--format", "gif", "--fps", "4",
                        "--seconds", "1", "--out", str(out), "--quiet"])
    assert rc == 0, err
    from PIL import ImageSequence

    with Image.open(out / "replay.gif") as im:
        # Pillow stores identical consecutive frames (the held capture) as one frame with
        # their durations summed: the video's length is the check, not the frame count
        durations = [f.info["duration"] for f in ImageSequence.Iterator(im)]
        assert 1 <= len(durations) <= 4 and im.size == (960, 540)
        assert sum(durations) == pytest.approx(1000.0, abs=1.0)
    assert sorted(p.name for p in d.iterdir()) == sorted(p.name for p in RUN.iterdir())


# --------------------------------------------------------------------------------------
# bad input: one line, exit 2, nothing written


def _damaged(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    cases: dict[str, tuple[Path, str]] = {}
    cases["missing dir"] = (tmp_path / "missing", "no such directory")
    (tmp_path / "empty").mkdir()
    cases["empty dir"] = (tmp_path / "empty", "neither a run directory")
    cases["a file"] = (RUN / "summary.json", "not a directory")
    cases["a plan"] = (PLAN, "holds a plan's results")
    d = _copy(RUN, tmp_path / "truncated")
    (d / "summary.json").write_bytes((RUN / "summary.json").read_bytes()[:200])
    cases["truncated summary"] = (d, "not valid JSON")
    d = _copy(RUN, tmp_path / "braces")
    (d / "summary.json").write_text("{}")
    cases["{}"] = (d, "not a run summary")
    d = _copy(RUN, tmp_path / "list")
    (d / "summary.json").write_text("[1, 2]")
    cases["a list"] = (d, "not a run summary")
    d = _copy(RUN, tmp_path / "no_status")
    (d / "summary.json").write_text('{"scenario": "x"}')
    cases["no status"] = (d, "no status")
    d = _copy(RUN, tmp_path / "corrupt_npz")
    (d / "log.npz").write_bytes((RUN / "log.npz").read_bytes()[:300])
    cases["corrupt log.npz"] = (d, "log.npz: unreadable or corrupt")
    d = _copy(RUN, tmp_path / "corrupt_parquet")
    (d / "log.npz").unlink()
    (d / "log.parquet").write_bytes(b"PAR1 not really")
    cases["corrupt log.parquet"] = (d, "log.parquet: unreadable or corrupt")
    d = _copy(RUN, tmp_path / "no_log")
    (d / "log.npz").unlink()
    cases["no log"] = (d, "no run log")
    d = _copy(RUN, tmp_path / "bad_field")
    summary = json.loads((RUN / "summary.json").read_text())
    (d / "summary.json").write_text(json.dumps(summary | {"t_capture_s": "soon"}))
    cases["a field of the wrong type"] = (d, "t_capture_s")
    d = tmp_path / "campaign_nothing"
    d.mkdir()
    (d / "campaign.json").write_text("{")
    cases["campaign.json truncated"] = (d, "not valid JSON")
    return cases


@needs_plotly
def test_damaged_or_wrong_directories(tmp_path: Path) -> None:
    for name, (directory, needle) in _damaged(tmp_path).items():
        before = _listing(directory)
        argv = ["replay", str(directory), "--no-video"]
        if name.startswith("campaign"):
            argv += ["--worst", "1"]
        rc, out, err = _main(argv)
        assert rc == 2, (name, err)
        _one_line(err, needle)
        assert out == "" and _listing(directory) == before, name


@pytest.mark.parametrize("argv,needle", [
    (["--fps", "0"], "--fps"), (["--fps", "61"], "--fps"), (["--fps", "2.5"], "--fps"),
    (["--seconds", "0"], "--seconds"), (["--seconds", "nan"], "--seconds"),
    (["--seconds", "1e9"], "--seconds"), (["--frames", "1"], "--frames"),
    (["--worst", "0"], "--worst"), (["--worst", "2"], "needs a campaign directory"),
    (["--format", "avi"], "--format"), (["--no-html", "--no-video"], "nothing to write"),
    (["--fps", "1", "--seconds", "1"], "less than two frames"),
    (["--out", "/proc/x"], "under /proc"), (["--bogus"], "unrecognized"),
])
def test_bad_options_are_one_line_and_write_nothing(argv: list[str], needle: str,
                                                    tmp_path: Path) -> None:
    d = _copy(RUN, tmp_path / "run")
    before = _listing(d)
    rc, out, err = _main(["replay", str(d), *argv])
    assert rc == 2, err
    _one_line(err, needle)
    assert out == "" and _listing(d) == before


def test_an_out_that_is_a_file_is_refused(tmp_path: Path) -> None:
    d = _copy(RUN, tmp_path / "run")
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    rc, _, err = _main(["replay", str(d), "--out", str(a_file)])
    assert rc == 2
    _one_line(err, "exists and is not a directory")
    assert a_file.read_text() == "x"


def test_without_the_extra_one_error_names_it(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    for name in ("plotly", "imageio_ffmpeg"):  # blocked, as Python's import honours it
        monkeypatch.setitem(sys.modules, name, None)
    d = _copy(RUN, tmp_path / "run")
    before = _listing(d)
    rc, _, err = _main(["replay", str(d)])
    assert rc == 2
    line = _one_line(err, "'replay' extra", "pip install 'mpc-docking[replay]'", "plotly",
                     "imageio-ffmpeg")
    assert "Traceback" not in line and _listing(d) == before
    rc, _, err = _main(["replay", str(d), "--no-html", "--format", "gif", "--fps", "2",
                        "--seconds", "1", "--quiet"])
    assert rc == 0 and (d / "replay.gif").is_file(), err  # a GIF needs neither package


@needs_plotly
def test_a_failure_mid_render_leaves_no_file(tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    """The HTML is rendered, the video fails at its third frame: nothing is written (both
    are rendered before either is written), no temporary file is left; one line, exit 1."""
    from mpc_docking.replay import animation

    real = animation.replay_animation_figure

    def failing(*args: Any, **kwargs: Any) -> Any:
        fig, draw = real(*args, **kwargs)

        def draw_then_fail(i: int) -> None:
            if i == 2:
                raise RuntimeError("disk on fire")
            draw(i)

        return fig, draw_then_fail

    monkeypatch.setattr(animation, "replay_animation_figure", failing)
    d = _copy(RUN, tmp_path / "run")
    before = _listing(d)
    rc, _, err = _main(["replay", str(d), "--format", "gif", "--fps", "4", "--seconds", "1"])
    assert rc == 1
    _one_line(err, "disk on fire")
    assert _listing(d) == before


def test_help_and_bad_input_import_nothing_heavy() -> None:
    """`replay --help` and a bad directory are answered without matplotlib, plotly or the
    solvers (the CLI answers at once)."""
    code = ("import sys; from mpc_docking.cli import main\n"
            "rc = main(['replay', '/nonexistent/dir'])\n"
            "heavy = [m for m in ('matplotlib', 'plotly', 'cvxpy', 'pyarrow', 'numba')"
            " if m in sys.modules]\n"
            "print(rc, heavy)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=False)
    assert done.stdout.strip() == "2 []", (done.stdout, done.stderr)
    _one_line(done.stderr, "no such directory")


# --------------------------------------------------------------------------------------
# campaigns


def _rows(statuses_errors: list[tuple[str, float]]) -> list[dict[str, Any]]:
    return [{"index": i, "status": s, "reason": "", "docking_position_error_m": e}
            for i, (s, e) in enumerate(statuses_errors)]


def test_the_worst_runs_come_by_status_then_by_position_error() -> None:
    from mpc_docking.replay.campaign import worst_runs

    rows = _rows([("docked", 0.001), ("docked", 0.009), ("timeout", 0.5),
                  ("collision", 0.02), ("docked", math.nan), ("safe_hold", 3.0),
                  ("not_dockable", 1.0), ("safe_hold", 4.0), ("docked", 0.004)])
    got = [r.index for r in worst_runs(rows, 9, position_tol_m=0.01, success="docked")]
    assert got == [3, 7, 5, 2, 6, 4, 1, 8, 0]
    assert [r.index for r in worst_runs(rows, 2, position_tol_m=0.01,
                                        success="docked")] == [3, 7]


@settings(max_examples=40)
@given(st.permutations(list(range(8))), st.integers(1, 8))
def test_the_worst_runs_do_not_depend_on_the_row_order(order: list[int], k: int) -> None:
    from mpc_docking.replay.campaign import worst_runs

    rows = _rows([("docked", 0.001 * i) for i in range(6)] + [("error", math.nan),
                                                               ("collision", 0.1)])
    shuffled = [rows[i] for i in order]
    a = [r.index for r in worst_runs(rows, k, position_tol_m=0.01, success="docked")]
    b = [r.index for r in worst_runs(shuffled, k, position_tol_m=0.01, success="docked")]
    assert a == b and a[0] == 7


def _campaign_dir(tmp_path: Path, rows: list[dict[str, Any]] | None = None,
                  runs: int = 3) -> Path:
    from mpc_docking.campaign.results import ResultStore
    from mpc_docking.campaign.spec import CampaignSpec

    spec = CampaignSpec(load_scenario(CAMPAIGN), CAMPAIGN.read_text(), str(CAMPAIGN),
                        runs=runs, seed=3, mode="synchronized", time_budget_s=math.inf)
    d = tmp_path / "campaign"
    store = ResultStore(d)
    store.prepare(spec.identity(), spec.scenario_text)
    if rows:
        store.write_part(rows)
    return d


def test_the_campaign_spec_is_rebuilt_from_its_directory(tmp_path: Path) -> None:
    from mpc_docking.replay.campaign import campaign_spec

    d = _campaign_dir(tmp_path, _rows([("docked", 0.001)]))
    spec = campaign_spec(d)
    assert spec.identity() == json.loads((d / "campaign.json").read_text())
    assert spec.time_budget_s == math.inf and spec.runs == 3 and spec.seed == 3
    (d / "scenario.toml").write_text(CAMPAIGN.read_text().replace("mass_kg = 100.0",
                                                                  "mass_kg = 101.0"))
    with pytest.raises(ResultDirError, match="scenario_sha256"):
        campaign_spec(d)


def test_campaign_bad_input(tmp_path: Path) -> None:
    empty = _campaign_dir(tmp_path / "a")
    rc, _, err = _main(["replay", str(empty), "--worst", "1"])
    assert rc == 2
    _one_line(err, "no finished runs")
    d = _campaign_dir(tmp_path / "b", _rows([("docked", 0.001), ("timeout", 1.0)]))
    before = _listing(d)
    rc, _, err = _main(["replay", str(d)])
    assert rc == 2
    _one_line(err, "campaign directory", "--worst K")
    rc, _, err = _main(["replay", str(d), "--worst", "3"])
    assert rc == 2
    _one_line(err, "--worst 3", "2 finished runs")
    part = next((d / "runs").glob("part-*.parquet"))
    part.write_bytes(b"PAR1 garbage")
    rc, _, err = _main(["replay", str(d), "--worst", "1"])
    assert rc == 2
    _one_line(err, "unreadable or corrupt")
    assert _listing(d) == before


# --------------------------------------------------------------------------------------
# flown runs (slow)


@pytest.fixture(scope="module")
def short_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``tests/data/short_docking.toml`` flown in closed loop (synchronized), its run
    directory as ``mpc-docking run`` writes it."""
    from mpc_docking.jobs.run import execute_run, write_run_outputs

    scenario = load_scenario(SHORT)
    d = tmp_path_factory.mktemp("short_run")
    write_run_outputs(execute_run(scenario), scenario, d)
    return d


@pytest.mark.slow
@needs_plotly
@needs_ffmpeg
def test_replay_of_a_flown_run(short_run: Path, tmp_path: Path) -> None:
    import imageio_ffmpeg

    out = tmp_path / "out"
    rc, _, err = _main(["replay", str(short_run), "--out", str(out), "--fps", "8",
                        "--seconds", "2", "--quiet"])
    assert rc == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["replay.html", "replay.mp4"]
    assert imageio_ffmpeg.count_frames_and_secs(str(out / "replay.mp4"))[0] == 16
    summary = json.loads((short_run / "summary.json").read_text())
    scene = load_scene(short_run)
    assert scene.status == summary["status"]
    if summary["t_capture_s"] is not None:
        assert scene.t_capture_s == summary["t_capture_s"]
        assert scene.t_s[scene.capture_index() or 0] == pytest.approx(summary["t_capture_s"])
    files = render_replay(scene, html=True, video=None, max_frames=10)
    assert set(files) == {"replay.html"}


@pytest.mark.slow
@needs_plotly
def test_campaign_worst_runs_are_flown_again_and_replayed(tmp_path: Path) -> None:
    """Two runs of campaign_short flown as a campaign flies them; --worst 1 re-flies the
    worse, matches its row and replays it into replay/run-INDEX beside its run outputs."""
    from mpc_docking.campaign.runner import fly_row
    from mpc_docking.campaign.spec import CampaignSpec

    spec = CampaignSpec(load_scenario(CAMPAIGN), CAMPAIGN.read_text(), str(CAMPAIGN),
                        runs=2, seed=3, mode="synchronized", time_budget_s=math.inf)
    rows = [fly_row(spec, i) for i in range(2)]
    d = _campaign_dir(tmp_path, rows, runs=2)
    rc, out, err = _main(["replay", str(d), "--worst", "1", "--no-video", "--quiet"])
    from mpc_docking.replay.campaign import worst_runs

    worst = worst_runs(rows, 1, position_tol_m=spec.scenario.capture.position_tol_m,
                       success="docked")[0]
    run_dir = d / "replay" / f"run-{worst.index}"
    assert rc == 0, err
    assert "matches the campaign's row" in out
    for name in ("summary.json", "log.parquet", "scenario.toml", "replay.html"):
        assert (run_dir / name).is_file(), name
    text = (run_dir / "replay.html").read_text(encoding="utf-8")
    assert "Plotly.addFrames" in text
