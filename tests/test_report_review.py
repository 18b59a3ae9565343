"""The review findings of the reports (issue 32) that a test can tell: section numbers
without a gap and no repeated title, the units of every parameter row, the navigation a run
flew in A.1, margins that stay inches on the page, time labels off the path, riding the
keep-out sphere on page 1, the close-up clipped to its axes, the campaign's scatter zoomed
and its J22 label, and no tf search in the A.3 of a fixed-tf plan.

Fixtures: ``tests/data/plan_n20`` (a free-tf plan with a Fig. 4 comparison, see
``test_report.py``) and ``tests/data/run_small`` (a synchronized run, see
``test_run_report.py``).
"""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.text import Text

from mpc_docking import report
from mpc_docking.report import Group, Provenance, ReportBuilder, campaign_views
from mpc_docking.report import plan as plan_module
from mpc_docking.report import run as run_module
from mpc_docking.report.figures import fixed_layout
from mpc_docking.report.parameters import CLI_UNITS, scenario_rows, unit_of
from mpc_docking.report.plan_figures import clip_to_box
from mpc_docking.report.scaffold import (
    cli_override_rows,
    flown_scenario_rows,
    scenario_page,
)
from mpc_docking.report.style import PageText
from mpc_docking.report.views import label_marks
from mpc_docking.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).parent / "data"
PROVENANCE = Provenance("0.1.0", "abc1234", "3.11.0", (("numpy", "2.0.0"),))


def _plan_dir(tmp_path: Path) -> Path:
    dest = tmp_path / "plan"
    dest.mkdir(parents=True)
    for f in (DATA / "plan_n20").iterdir():
        shutil.copy2(f, dest / f.name)
    return dest


def _edit_summary(result_dir: Path, **changes: Any) -> None:
    summary = json.loads((result_dir / "summary.json").read_text())
    (result_dir / "summary.json").write_text(json.dumps(summary | changes))


def _cells(rows: list[Any]) -> list[list[Any]]:
    return [r for r in rows if isinstance(r, list)]


# --------------------------------------------------------------------------------------
# 1: the sections of a tf-search plan without a Fig. 4 comparison


def test_sections_run_without_a_gap_and_no_title_twice(tmp_path: Path) -> None:
    """``--compare ''``: no Fig. 4, so J*(tf) is 1.4 (it was 1.5 after 1.3), page 1 points
    to it, and the page's sub-heading is not its title again."""
    d = _plan_dir(tmp_path)
    with np.load(d / "trajectory.npz") as npz:
        arrays = {k: npz[k] for k in npz.files if not k.startswith("cmp")}
    np.savez(d / "trajectory.npz", **arrays)
    res = report.load_plan_result(d)
    b = report.build_plan_report(res, PROVENANCE)
    titles = [t for t, _ in b.sections]
    first = [t.split()[0] for t in titles if t[:2] == "1."]
    assert first == ["1.1", "1.2", "1.3", "1.4"]
    assert titles[4].startswith("1.4 Optimal cost against the final time")
    assert plan_module.cost_tf_section(res) == "1.4"
    page = b.pages[dict(b.sections)[titles[4]] - 1]
    texts = [t.get_text() for t in page.findobj(lambda a: isinstance(a, Text | PageText))
             if t.get_visible()]
    assert sum("Optimal cost against the final time" in t for t in texts) == 1  # the title
    _, state, reason = plan_module.tf_search_words(res)
    assert state != "warn" or "section 1.4" in reason


def test_with_the_comparison_j_of_tf_stays_1_5(tmp_path: Path) -> None:
    res = report.load_plan_result(_plan_dir(tmp_path))
    assert plan_module.cost_tf_section(res) == "1.5"


# --------------------------------------------------------------------------------------
# 3: units


def test_every_parameter_row_has_its_unit() -> None:
    """Every row has a unit cell; the percentages, the impulse bit and --tf have theirs."""
    sc = load_scenario(ROOT / "scenarios" / "tumbling_target.toml")
    rows = _cells(scenario_rows(sc))
    assert rows and all(len(r) == 4 and r[2] for r in rows)
    units = {r[0]: r[2] for r in rows}
    pct = [n for n in units if n.endswith("_pct")]
    assert pct and all(units[n] == "%" for n in pct)
    assert units["servicer.min_impulse_bit_Ns"] == "N s"
    assert unit_of("inertia_error_pct") == "%" and unit_of("min_impulse_bit_Ns") == "N s"
    cli = _cells(cli_override_rows({"cli_overrides": {"tf": 420.0, "mode": "point"}}, sc))
    assert {r[0]: r[2] for r in cli} == {"--tf": "s", "--mode": "—"}
    inferred = _cells(cli_override_rows({}, sc, t_dock_s=300.0))
    assert inferred[0][0] == "--tf" and inferred[0][2] == CLI_UNITS["tf"] == "s"


# --------------------------------------------------------------------------------------
# 4: the navigation flown


def test_a1_shows_the_navigation_flown() -> None:
    """A --noise run of a scenario whose file says truth: A.1's navigation.mode is noise,
    and says the file's truth was overridden."""
    rec = report.load_run_record(DATA / "run_small")
    assert rec.scenario.navigation.mode == "truth"
    assert run_module.flown_fields(rec) == {}
    noisy = replace(rec, summary=replace(rec.summary, navigation_noise=True,
                                         navigation={"mode": "noise"}))
    flown = run_module.flown_fields(noisy)
    assert flown["navigation.mode"][0] == "noise"
    rows = {r[0]: r for r in _cells(flown_scenario_rows(rec.scenario, flown))}
    assert rows["navigation.mode"][1] == "noise"
    assert "the scenario file: truth" in str(rows["navigation.mode"][3])
    file_rows = {r[0]: r for r in _cells(scenario_rows(rec.scenario))}
    assert file_rows["navigation.mode"][1] == "truth"  # the scenario's own rows unchanged
    b = ReportBuilder("t")
    scenario_page(b, rec.scenario, flown=flown)
    assert b.page_count >= 1


# --------------------------------------------------------------------------------------
# 5: label overlaps


def test_fixed_margins_stay_inches_on_the_page() -> None:
    """A tall column of axes scaled down onto a page keeps its gaps and bottom margin in
    inches (scaled, the x label ran into the caption and the legends into the axes
    above)."""
    fig = Figure(figsize=(7.0, 13.2))
    axes = fig.subplots(5, 1, sharex=True)
    fixed_layout(fig)
    b = ReportBuilder("t")
    b.figure_page("5.2 slacks", fig, "caption")
    H = b.style.page_in[1]
    boxes = [ax.get_position() for ax in axes]
    gaps_in = [(lower.y0 - upper.y1) * H for upper, lower in zip(boxes[1:], boxes[:-1],
                                                                 strict=True)]
    assert gaps_in == pytest.approx([0.42] * 4)


def test_time_labels_sit_off_the_path() -> None:
    """Each time label is offset across the path (its normal), not along it."""
    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    s = np.linspace(0.0, 1.0, 50)
    path = np.column_stack([s, 1.0 + 0.0 * s])  # a horizontal line above the origin
    done = label_marks(ax, path, np.array([10, 25, 40]), ["a", "b", "c"], span=1.0)
    assert done == [10, 25, 40]
    for text in ax.texts:
        dx, dy = text.xyann  # type: ignore[attr-defined]
        assert abs(dx) < 1e-9 and dy > 0  # straight up: away from the origin, off the line
    crowded = label_marks(ax, path, np.array([10, 11]), ["x", "y"], span=1.0)
    assert crowded == [10]  # too close to the first: a dot, no label


# --------------------------------------------------------------------------------------
# 6: riding the keep-out sphere


def test_page1_says_how_long_the_run_rides_the_sphere() -> None:
    """From the log: the last periods within the capture position tolerance of the
    sphere (the fixture is a point-mode run, which rides it to contact); none for a run
    that ends outside that band."""
    from mpc_docking.report.run_tables import run_key_results, sphere_ride

    rec = report.load_run_record(DATA / "run_small")
    assert rec.summary.mode == "point"
    t, period = rec.column("t"), rec.summary.control_period_s
    margin = rec.column("separation_margin_m")
    near = margin <= rec.scenario.capture.position_tol_m
    first = int(np.flatnonzero(~near)[-1]) + 1
    ride = sphere_ride(rec)
    assert ride is not None and ride.within_m == rec.scenario.capture.position_tol_m
    assert ride.t_start_s == pytest.approx(t[first])
    assert ride.t_end_s == pytest.approx(t[-1] + period)
    row = next(r for r in run_key_results(rec)[2] if r.label.startswith("Minimum keep-out"))
    assert (f"rides the sphere the last {ride.duration_s:g} s (t ≥ {t[first]:g} s, margin "
            "≤ 0.01 m") in row.reason and "point mode" in row.reason
    outside = replace(rec, log=dict(rec.log) | {"separation_margin_m": margin + 0.02})
    assert sphere_ride(outside) is None
    assert not any("rides the sphere" in r.reason for r in run_key_results(outside)[2])


# --------------------------------------------------------------------------------------
# 7: the close-up clipped


def test_close_up_path_is_clipped_to_its_box() -> None:
    path = np.array([[-3.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.5, 0.0], [3.0, 0.5, 0.0]])
    out = clip_to_box(path, np.full(3, -2.0), np.full(3, 2.0))
    drawn = out[np.all(np.isfinite(out), axis=1)]
    assert np.all(np.abs(drawn) <= 2.0 + 1e-12)
    assert [-2.0, 0.0, 0.0] in drawn.tolist() and [2.0, 0.5, 0.0] in drawn.tolist()


# --------------------------------------------------------------------------------------
# 2, 8: the campaign report


def _campaign(n: int = 60) -> tuple[dict[str, list[object]], dict[str, object]]:
    rng = np.random.default_rng(3)
    tol = {"position_tol_m": 0.01, "velocity_tol_mps": 0.001, "attitude_tol_deg": 2.0,
           "rate_tol_degps": 0.1}
    cols: dict[str, list[object]] = {
        "index": list(range(n)), "status": ["docked"] * n, "failed_axis": [-1] * n,
        "docking_position_error_m": list(rng.uniform(1e-3, 8e-3, n)),
        "docking_velocity_error_mps": list(rng.uniform(1e-5, 5e-4, n)),
        "attitude_error_deg": list(rng.uniform(0.01, 0.2, n)),
        "rate_error_degps": list(rng.uniform(1e-3, 0.02, n)),
        "target_inertia_2_kgm2": list(rng.normal(2000.0, 60.0, n)),
        "design_target_inertia_3_kgm2": list(rng.normal(1000.0, 60.0, n)),
    }
    summary: dict[str, object] = {"capture_tolerances": tol, "success_status": "docked",
                                  "campaign": {"mode": "synchronized"}}
    return cols, summary


def test_capture_scatter_is_zoomed_on_the_runs() -> None:
    """The axes span the runs and the tolerance (1), not the whole [1e-6, 1] box."""
    cols, summary = _campaign()
    ratio = np.asarray(cols["docking_position_error_m"], dtype=float) / 0.01
    ax = campaign_views.errors_figure(cols, summary).axes[0]
    lo, hi = ax.get_xlim()
    assert lo < ratio.min() and hi > 1.0
    assert lo > 10 * campaign_views.FLOOR and lo > ratio.min() / 3


def test_target_second_moment_is_named_with_its_unit() -> None:
    cols, _ = _campaign()
    labels = list(campaign_views.drawn_parameters(cols))
    assert "target inertia J22 [kg m^2]" in labels
    assert "target inertia J33 [kg m^2] (design)" in labels
    assert not any("J2 " in label for label in labels)


# --------------------------------------------------------------------------------------
# 9: a fixed-tf plan's A.3


def test_fixed_tf_plan_has_no_tf_search_in_a3(tmp_path: Path) -> None:
    d = _plan_dir(tmp_path)
    _edit_summary(d, tf_free=False, tf_search_tf_s=[], tf_search_cost=[],
                  tf_search_converged=[])
    res = report.load_plan_result(d)
    rows, _ = plan_module._verdict_rows(res)
    text = " ".join(str(c) for r in rows if not isinstance(r, Group) for c in r)
    assert "tf search" not in text and "found tf" not in text
    assert "solve at the fixed tf" in text and "re-solve at the fixed tf" in text
    free, _ = plan_module._verdict_rows(report.load_plan_result(_plan_dir(tmp_path / "f")))
    free_text = " ".join(str(c) for r in free if not isinstance(r, Group) for c in r)
    assert "tf search" in free_text


def test_the_contents_fit_page_one() -> None:
    """Page 1's contents: every section when they fit (one column, then two), else one entry
    per numbered group, never past the footer (a point-mode page 1 with nine capture rows
    overflowed)."""
    from mpc_docking.report.run import build_run_report

    b = build_run_report(report.load_run_record(DATA / "run_small"))
    line = b._line_in(b.style.small_pt)
    n = len(b._sections) - 1  # page 1's own entry is left out
    every, _, cols = b._contents_layout(0, 100.0)
    assert len(every) == n and cols == 1
    two, _, cols = b._contents_layout(0, -(-n // 2) * line)
    assert len(two) == n and cols == 2
    grouped, _, cols = b._contents_layout(0, -(-n // 2) * line - 0.01)
    names = [name for name, _ in grouped]
    assert cols == 2 and len(grouped) < n and "Appendix A.1-A.3" in names
    assert any(name.startswith("Sections 4.1-") for name in names)
    assert [k for _, k in grouped] == sorted(k for _, k in grouped)
