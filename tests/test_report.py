"""The PDF plan report and its reusable building blocks.

Fixture ``tests/data/plan_n20``: the output of
``mpc-docking plan scenarios/michael2013_tumbling.toml --N 20 --compare 20,50`` (free-final-time
search, a Fig. 4 comparison, saved settings and SCP history, so every optional page is
present), without its PNGs and report.
"""

from __future__ import annotations

import io
import json
import shutil
from collections.abc import Iterator
from itertools import combinations
from pathlib import Path
from typing import Any

import numpy as np
import pypdf
import pypdfium2 as pdfium
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.transforms import Bbox

from mpc_docking import report
from mpc_docking.opt.scp import ScpSettings
from mpc_docking.report import Cell, Column, Group, Provenance, ReportBuilder
from mpc_docking.report import plan as plan_module
from mpc_docking.report import scaffold as scaffold_module
from mpc_docking.report.style import PageText

DATA = Path(__file__).parent / "data" / "plan_n20"
PROVENANCE = Provenance("0.1.0", "abc1234", "3.11.0", (("numpy", "2.0.0"),))
"""Fixed provenance, so the bytes do not depend on the checkout or the environment."""
A4_PT = (595.276, 841.890)
MAX_BYTES = 3 * 1024 * 1024
PAGES = 20  # 2.3-2.6: range and closing speed, projections, relative attitude, port frame;
# A.1 on four pages since the roll capture tolerances
"""Key results, 5 paper figures, 2 analysis, 3 parameter pages, settings, checks, 2 SCP."""
LATER_KEYS = ("solver_settings", "scp_settings", "scp_history", "tf_search_n_intervals",
              "created_utc", "coarse_iterations", "tf_search_converged", "scp_reason",
              "mode", "fallback_solves", "verification")
"""summary.json keys that older plan jobs did not write."""


def _copy_fixture(dest: Path) -> Path:
    dest.mkdir(parents=True, exist_ok=True)
    for f in DATA.iterdir():
        shutil.copy2(f, dest / f.name)  # copy2 keeps the mtime: the report date
    return dest


@pytest.fixture(scope="module")
def result_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _copy_fixture(tmp_path_factory.mktemp("plan") / "plan_n20")


@pytest.fixture(scope="module")
def built(result_dir: Path) -> tuple[ReportBuilder, bytes]:
    builder = report.build_plan_report(report.load_plan_result(result_dir), PROVENANCE)
    return builder, builder.render()


@pytest.fixture(scope="module")
def reader(built: tuple[ReportBuilder, bytes]) -> pypdf.PdfReader:
    return pypdf.PdfReader(io.BytesIO(built[1]))


@pytest.fixture(scope="module")
def page_texts(reader: pypdf.PdfReader) -> list[str]:
    return [p.extract_text() for p in reader.pages]


def _norm(text: str) -> str:
    return " ".join(text.split())


def _section(page_texts: list[str], number: str) -> str:
    """The text of every page of the section whose title starts with ``number`` (its
    continuation pages included), normalized."""
    heads = [" ".join(p.split()) for p in page_texts]
    return " ".join(h for h in heads if f") {number}" in h[:250])


# --------------------------------------------------------------------------------------
# the plan report


def test_pages_and_sections(built: tuple[ReportBuilder, bytes], page_texts: list[str]) -> None:
    builder, _ = built
    titles = [t for t, _ in builder.sections]
    expected = ["Key results", "1.1 Fig. 1", "1.2 Fig. 2", "1.3 Fig. 3", "1.4 Fig. 4",
                "1.5 Optimal cost", "2.1 Attitude", "2.2 Constraint margins",
                "2.3 Range and closing speed", "2.4 Projections in LVLH",
                "2.5 Relative attitude before contact",
                "2.6 Approach in the target's port frame", "A.1 Scenario parameters",
                "A.2 Solver and SCP settings",
                "A.3 Outcome and verification", "A.4 SCP convergence", "A.5 SCP iterations"]
    assert len(titles) == len(expected)
    for want, got in zip(expected, titles, strict=True):
        assert got.startswith(want)
    assert len(page_texts) == builder.page_count == PAGES
    cover = _norm(page_texts[0])
    assert "Contents" in cover and "michael2013_tumbling" in cover
    for title, number in builder.sections:  # the contents' page numbers are right
        assert _norm(title) in _norm(page_texts[number - 1])
        assert f"page {number} of {PAGES}" in page_texts[number - 1]
    assert "(continued)" in page_texts[13]  # the parameter table split over two pages


def test_outline(reader: pypdf.PdfReader, built: tuple[ReportBuilder, bytes]) -> None:
    """Bookmarks: every section at its page, the appendix nested."""
    top = reader.outline
    flat = [o for o in top if not isinstance(o, list)]
    nested = next(o for o in top if isinstance(o, list))
    titles = [o.title for o in flat] + [o.title for o in nested]
    assert set(titles) == {t for t, _ in built[0].sections} | {"Appendix"}
    for o in flat + nested:
        if o.title != "Appendix":
            number = dict(built[0].sections)[o.title]
            assert reader.get_destination_page_number(o) == number - 1
    assert [o.title[:2] for o in nested] == ["A."] * 5


def test_key_figures_as_text(page_texts: list[str]) -> None:
    """Page 1: status, the criteria against the plan's verification tolerances (the ports of
    this point-mode plan are misaligned: 'not required', never PASS), margin, J, tf,
    compute.  This N = 20 plan enters the keep-out sphere by 3.5e-4 m: the job (an older
    version) verified it at -1e-3 m; under the one keep-out rule (1e-6 m) it is NOT
    verified, and page 1 says so and why."""
    summary = json.loads((DATA / "summary.json").read_text())
    page1 = _norm(page_texts[0])
    assert "Status: converged, NOT verified" in page1
    assert "older, looser tolerances" in page1
    assert f"{summary['docking_position_error_m']:.3g} m <= 0.01 m" not in page1
    assert f"{summary['docking_position_error_m']:.3g} m <= 1e-06 m met" in page1
    assert "Port misalignment at tf (re-simulated)" in page1
    assert "deg <= 2 deg caution: not required in point mode" in page1
    assert "PASS" not in page1
    margin = summary["min_separation_m"] - summary["keepout_m"]
    assert f"{margin:+.3g} m at t =" in page1
    assert f"Cost J {summary['cost']:.6g}" in page1
    both = summary["solve_time_s"] + summary["resolve_time_s"]
    assert (f"{summary['solve_time_s']:.3g} / {summary['resolve_time_s']:.3g} / {both:.3g} s"
            in page1)
    assert f"Plan computed {summary['created_utc']}" in page1
    assert "/tmp" not in page1
    checks = _section(page_texts, "A.3 ")
    assert f"{summary['min_separation_m']:.6f} m" in checks
    assert checks.count("PASS") == 6 and checks.count("FAIL") == 1  # the keep-out
    params = _section(page_texts, "A.1 ")
    for fragment in ("servicer.max_thrust_N 0.1 N", "orbit.semi_major_axis_m 7071000 m",
                     "maneuver.tf_max_s 420 s", "target.inertia_kgm2 [1000, 2000, 1000] kg m²"):
        assert fragment in params
    settings = _section(page_texts, "A.2 ")
    assert "as saved in summary.json" in settings
    assert f"solver.eps {summary['solver_settings']['eps']:g}" in settings
    assert f"scp.max_iterations {summary['scp_settings']['max_iterations']}" in settings
    # saved order is alphabetical; the table follows the dataclass field order
    assert settings.index("solver.name") < settings.index("solver.eps")
    history = _section(page_texts, "A.5 ")
    assert f"{len(summary['scp_history'])} " in history and "accepted" in history


def test_every_page_renders(built: tuple[ReportBuilder, bytes]) -> None:
    doc = pdfium.PdfDocument(built[1])
    try:
        assert len(doc) == PAGES
        for i in range(len(doc)):
            image = doc[i].render(scale=0.25).to_numpy()
            assert image.ndim == 3 and image.shape[0] > image.shape[1]  # portrait
            assert np.ptp(image) > 100, f"page {i + 1} is blank"
    finally:
        doc.close()


CORE_FONTS = ("/Helvetica", "/Helvetica-Bold", "/Helvetica-Oblique", "/Helvetica-BoldOblique")
"""The core fonts of ``ReportStyle.core_fonts`` (the default), not embedded."""


def test_pdf_format(built: tuple[ReportBuilder, bytes], reader: pypdf.PdfReader) -> None:
    data = built[1]
    assert data.startswith(b"%PDF-") and len(data) < MAX_BYTES
    meta = reader.metadata
    assert meta is not None and meta.title.startswith("mpc-docking plan report: "
                                                      "michael2013_tumbling (N = 20")
    assert "/CreationDate" not in meta and "/ModDate" not in meta
    for page in reader.pages:
        width, height = float(page.mediabox.width), float(page.mediabox.height)
        assert width == pytest.approx(A4_PT[0], abs=0.5)
        assert height == pytest.approx(A4_PT[1], abs=0.5)
        assert len(page.images) == 0  # vector graphics only
        resources: Any = page["/Resources"]
        fonts = resources["/Font"]
        for ref in fonts.values():
            font = ref.get_object()
            assert font["/Subtype"] != "/Type3"
            if font["/Subtype"] == "/Type1":  # a PDF standard font: every viewer has it
                assert font["/BaseFont"] in CORE_FONTS
                continue
            if font["/Subtype"] == "/Type0":
                font = font["/DescendantFonts"][0].get_object()
            assert "/FontFile2" in font["/FontDescriptor"]  # TrueType, embedded


@pytest.mark.slow
def test_write_is_deterministic(result_dir: Path, built: tuple[ReportBuilder, bytes],
                                monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(scaffold_module, "collect_provenance", lambda: PROVENANCE)
    out = report.write_plan_report(result_dir)
    assert out == result_dir / "report.pdf"
    assert out.read_bytes() == built[1]  # a second, independent render: the same bytes
    assert sorted(p.name for p in result_dir.iterdir()) == [
        "report.pdf", "scenario.toml", "summary.json", "trajectory.npz"]


@pytest.fixture
def fresh_dir(tmp_path: Path) -> Path:
    return _copy_fixture(tmp_path / "plan")


def _boom(*_args: object, **_kwargs: object) -> Figure:
    raise RuntimeError("figure failed")


def test_failure_while_building_writes_nothing(fresh_dir: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(plan_module, "figure_trajectory_3d", _boom)
    before = sorted(fresh_dir.iterdir())
    with pytest.raises(RuntimeError, match="figure failed"):
        report.write_plan_report(fresh_dir)
    assert sorted(fresh_dir.iterdir()) == before  # no report.pdf, no temporary file


@pytest.mark.slow
def test_failure_while_rendering_keeps_old_report(fresh_dir: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    old = fresh_dir / "report.pdf"
    old.write_bytes(b"previous report")
    original = ReportBuilder._decorate

    def failing(self: ReportBuilder, index: int) -> list[object]:
        if index == 6:
            raise RuntimeError("render failed")
        return original(self, index)  # type: ignore[return-value]

    monkeypatch.setattr(ReportBuilder, "_decorate", failing)
    before = sorted(fresh_dir.iterdir())
    with pytest.raises(RuntimeError, match="render failed"):
        report.write_plan_report(fresh_dir)
    assert sorted(fresh_dir.iterdir()) == before
    assert old.read_bytes() == b"previous report"


def _edit_summary(result_dir: Path, **changes: Any) -> dict[str, Any]:
    summary: dict[str, Any] = json.loads((result_dir / "summary.json").read_text())
    summary |= changes
    (result_dir / "summary.json").write_text(json.dumps(summary))
    return summary


def test_optional_pages(fresh_dir: Path) -> None:
    """No Fig. 4 / J*(tf) pages without their arrays, no SCP pages without a history."""
    with np.load(fresh_dir / "trajectory.npz") as npz:
        arrays = {k: npz[k] for k in npz.files
                  if not k.startswith(("cmp50_", "search_"))}
    np.savez(fresh_dir / "trajectory.npz", **arrays)
    _edit_summary(fresh_dir, tf_search_tf_s=[], tf_search_cost=[], scp_history=[])
    titles = [t for t, _ in report.build_plan_report(report.load_plan_result(fresh_dir),
                                                     PROVENANCE).sections]
    assert not any(t.startswith(("1.4", "1.5", "A.4", "A.5")) for t in titles)
    assert titles[-1].startswith("A.3")


@pytest.mark.slow
def test_older_summary_falls_back_to_defaults(fresh_dir: Path) -> None:
    """A summary.json without saved settings, history and date still gives a report."""
    summary = json.loads((fresh_dir / "summary.json").read_text())
    for key in LATER_KEYS:
        summary.pop(key, None)  # the committed fixture predates some of them
    (fresh_dir / "summary.json").write_text(json.dumps(summary))
    res = report.load_plan_result(fresh_dir)
    assert res.absent == tuple(sorted(LATER_KEYS))
    assert res.date.endswith("(summary.json modified)")
    assert res.scp_settings == ScpSettings()
    b = report.build_plan_report(res, PROVENANCE)
    titles = [t for t, _ in b.sections]
    # without the two history pages; the defaults' settings table (every SolverSettings
    # field, with its description) runs onto a continuation page
    assert titles[-1].startswith("A.3") and b.page_count == PAGES - 1
    texts = [_norm(p.extract_text()) for p in pypdf.PdfReader(io.BytesIO(b.render())).pages]
    settings = _section(texts, "A.2 ")
    assert "predates saved settings" in settings
    assert f"scp.max_iterations {ScpSettings().max_iterations}" in settings
    assert "on N = 20 intervals" in texts[5]  # the sweep grid: min(N, 50) when not saved


def test_scp_history_figure_tolerates_odd_values() -> None:
    """Rejected, zero and negative entries (not drawable on a log axis) do not break it."""
    history = [{"step": 0.0, "merit": 2.0, "predicted_decrease": -0.5,
                "actual_decrease": 0.0, "accepted": False, "trust_weight": 1e-3,
                "max_violation": 0.0, "solve_time_s": 0.01, "solver_iterations": 12}] * 2
    fig = report.figure_scp_history(history, ScpSettings())
    assert len(fig.axes) == 4
    FigureCanvasAgg(fig).draw()  # type: ignore[no-untyped-call]


def test_not_a_plan_summary(fresh_dir: Path) -> None:
    summary = json.loads((fresh_dir / "summary.json").read_text())
    del summary["tf_s"]
    (fresh_dir / "summary.json").write_text(json.dumps(summary))
    with pytest.raises(ValueError, match="missing tf_s"):
        report.load_plan_result(fresh_dir)


def test_missing_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"summary\.json"):
        report.plan_report(tmp_path)


# --------------------------------------------------------------------------------------
# building blocks


def _text_boxes(fig: Figure) -> Iterator[tuple[str, Bbox]]:
    """Extents of the page's own texts (the header, footer, table and caption texts)."""
    renderer = FigureCanvasAgg(fig).get_renderer()  # type: ignore[no-untyped-call]
    texts = [a for a in fig.artists if isinstance(a, PageText)] + list(fig.texts)
    assert texts
    for t in texts:
        if t.get_visible() and t.get_text().strip():
            yield t.get_text(), t.get_window_extent(renderer)


def _assert_no_overlap(fig: Figure) -> None:
    for (s1, b1), (s2, b2) in combinations(list(_text_boxes(fig)), 2):
        assert not b1.overlaps(b2), f"{s1!r} overlaps {s2!r}"


def test_table_pages_have_no_overlapping_text(built: tuple[ReportBuilder, bytes]) -> None:
    builder, _ = built
    for _, number in builder.sections[:3]:
        _assert_no_overlap(builder.pages[number - 1])


def test_long_table_splits_without_overlap() -> None:
    b = ReportBuilder("test report", footer="footer")
    cols = [Column("name", 1.0), Column("value", 0.6, "right"), Column("note", 2.0)]
    rows: list[report.RowLike] = [Group("first group")]
    rows += [[f"row_{i}_with_a_rather_long_unbreakable_identifier_{i}", f"{i * 1.5:.3g}",
              Cell("wrapped " * (i % 7 + 1), color="#aa0000")] for i in range(90)]
    pages = b.table_page("Long table", cols, rows, intro="Intro text.", note="Closing note.")
    assert pages == b.page_count > 2
    assert [t for t, _ in b.sections] == ["Long table"]
    for fig in b.pages:
        _assert_no_overlap(fig)
    text = " ".join(p.extract_text() for p in pypdf.PdfReader(io.BytesIO(b.render())).pages)
    flat = text.replace("\n", "")
    for i in (0, 45, 89):
        assert f"row_{i}_with_a_rather_long_unbreakable_identifier_{i}" in flat
    assert "Closing note." in text and f"page {pages} of {pages}" in text


def test_figure_page_scales_figure_to_page() -> None:
    b = ReportBuilder("test report")
    fig = Figure(figsize=(7.0, 3.0), layout="constrained")
    fig.subplots().plot([0, 1], [0, 1])
    fig.suptitle("a suptitle")
    b.figure_page("Figure", fig, caption="A caption. " * 30)
    assert b.page_count == 1
    assert tuple(fig.get_size_inches()) == pytest.approx(report.STYLE.page_in)
    data = b.render()
    assert b.render() is data  # cached: a second call does not re-run the layout
    text = _norm(pypdf.PdfReader(io.BytesIO(data)).pages[0].extract_text())
    assert "a suptitle" in text and "A caption." in text


@pytest.mark.parametrize(("name", "unit"), [
    ("mass_kg", "kg"), ("max_thrust_N", "N"), ("max_torque_Nm", "N m"),
    ("gravitational_parameter_m3ps2", "m³/s²"), ("inertia_kgm2", "kg m²"),
    ("velocity_lvlh_mps", "m/s"), ("rate_body_radps", "rad/s"), ("tf_s", "s"),
    ("mu_m", "1/(N² m² s)"), ("quaternion", ""), ("n_intervals", ""), ("tol_step", ""),
])
def test_unit_of(name: str, unit: str) -> None:
    assert report.unit_of(name) == unit


def test_dataclass_rows_cover_every_field() -> None:
    rows = report.dataclass_rows(ScpSettings(), "scp")
    assert [r[0] for r in rows][:2] == ["scp.max_iterations", "scp.trust_weight"]
    assert len(rows) == 7
    described = {str(r[0]): str(r[3]) for r in rows}
    assert described["scp.penalty"].startswith("Exact-penalty weight")
    with pytest.raises(TypeError):
        report.dataclass_rows(ScpSettings)


def test_empty_report_is_refused() -> None:
    with pytest.raises(ValueError, match="no pages"):
        ReportBuilder("empty").render()


def test_cost_vs_tf_shows_every_sample() -> None:
    """Unconverged samples get their own axis (open circles), the optima the top one."""
    from mpc_docking.report.plan_figures import figure_cost_vs_tf

    tf = np.linspace(120.0, 420.0, 13)
    cost = 1.0 + 0.3 * np.sin(tf / 20.0)
    ok = np.array([True, False] * 6 + [True])
    fig = figure_cost_vs_tf(tf, np.where(ok, cost, 50.0 * cost), 300.0, converged=ok)
    top, bottom = fig.axes
    assert len(top.lines[0].get_xdata()) == int(ok.sum())  # the optima, joined
    open_circles = [ln for ln in bottom.lines if ln.get_markerfacecolor() == "none"]
    assert len(open_circles) == 1 and len(open_circles[0].get_xdata()) == int((~ok).sum())


def test_figure_defects_fixed(result_dir: Path) -> None:
    """Fig. 3 on equal axes with a close-up; Fig. 4 grids apart in monochrome; bounds
    named above the axes, not on the data."""
    from mpc_docking.report import plan_figures as figures

    res = report.load_plan_result(result_dir)
    fig3 = figures.figure_trajectory_3d(res.model, res.resim)
    for ax in fig3.axes:
        spans = [np.ptp(lim) for lim in (ax.get_xlim(), ax.get_ylim(), ax.get_zlim())]
        assert spans == pytest.approx([spans[0]] * 3)
    assert fig3.axes[1].get_xlim()[1] < fig3.axes[0].get_xlim()[1]  # the close-up
    fig4 = figures.figure_control_comparison(res.comparison(), res.model)
    keys = {(ln.get_linestyle(), str(ln.get_color()), ln.get_marker())
            for ln in fig4.axes[0].get_legend().get_lines()}
    assert len(keys) == len(res.comparison())  # style, grey level and marker all differ
    fig2 = figures.figure_controls(res.model, res.arrays["t"], res.arrays["v"], res.arrays["m"],
                                   res.arrays["xa"])
    assert all(ax.get_title(loc="left").startswith("bound") for ax in fig2.axes)
