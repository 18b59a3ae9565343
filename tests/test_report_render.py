"""How reports are drawn: the PDF core fonts (and their text), the forked page groups.

Speed is measured, not asserted (see reports/README.md); these tests check that every way
of drawing gives the same, correct report.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import pypdf
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mpc_docking import report
from mpc_docking.report import Provenance, ReportBuilder, ReportStyle, style_context
from mpc_docking.report.parameters import PARAMETER_COLUMNS
from mpc_docking.report.style import (
    _core_width_pt,
    _width_pt,
    core_text,
    ensure_core_fonts,
    wrap_text,
)

DATA = Path(__file__).parent / "data"
RUN = DATA / "run_small"
PROVENANCE = Provenance("0.1.0", "abc1234", "3.11.0", (("numpy", "2.0.0"),))


def _norm(text: str) -> str:
    return " ".join(text.split())


@given(st.text())
def test_core_text_is_winansi(text: str) -> None:
    """Whatever the text, what the core fonts are given is in their WinAnsi (cp1252)
    repertoire, so matplotlib never substitutes a glyph silently."""
    core_text(text).encode("cp1252")


def test_core_text_spells_the_signs() -> None:
    assert core_text("≤ 2 deg, ≥ -1e-06 m, \u2212 3, ±0.1 N, m²") == (
        "<= 2 deg, >= -1e-06 m, - 3, ±0.1 N, m²")


def _table_pdf(style: ReportStyle) -> bytes:
    with style_context(style):
        b = ReportBuilder("core fonts", footer="footer", style=style)
        b.table_page("A.1 Signs", PARAMETER_COLUMNS,
                     [["tol", "≤ 2", "deg", "misalignment ≤ attitude_tol_deg " * 8]])
    return b.render()


@pytest.mark.parametrize("core", [True, False])
def test_fonts_and_text(core: bool) -> None:
    """Core fonts: Helvetica, not embedded, ``≤`` spelled ``<=``; otherwise DejaVu Sans
    embedded as TrueType with the sign itself.  The wrapped description fits either way."""
    style = ReportStyle(core_fonts=core)
    reader = pypdf.PdfReader(io.BytesIO(_table_pdf(style)))
    text = _norm(reader.pages[0].extract_text())
    assert ("<= 2" in text) == core and ("≤ 2" in text) != core
    fonts = [f.get_object() for f in reader.pages[0]["/Resources"]["/Font"].values()]
    if core:
        assert {str(f["/BaseFont"]) for f in fonts} <= {"/Helvetica", "/Helvetica-Bold"}
        assert all("/FontDescriptor" not in f for f in fonts)
    else:
        assert all(f["/Subtype"] == "/Type0" for f in fonts)  # embedded TrueType (Type 42)
    width = 200.0
    for line in wrap_text("misalignment ≤ attitude_tol_deg " * 8, width, 8.0, style=style):
        assert _width_pt(line, 8.0, False, style.family) <= width


def test_core_widths_match_the_pdf_backend() -> None:
    """The builder's core-font widths are those matplotlib's PDF backend lays text out with
    (its AFM metrics), to the kerning the backend does not apply either."""
    from matplotlib.backends.backend_pdf import RendererPdf
    from matplotlib.font_manager import FontProperties

    ensure_core_fonts()
    renderer = RendererPdf.__new__(RendererPdf)  # only its AFM lookup is used
    for s, bold in (("Docking-point position error", False), ("A.2 Run options", True)):
        prop = FontProperties(family="Helvetica", size=10.0,
                              weight="bold" if bold else "normal")
        afm = renderer._get_font_afm(prop)
        _l, _b, w, _h, _d = afm.get_str_bbox_and_descent(s)
        # the backend's bbox adds the AFM kerning pairs (a few of -15..-40/1000 em here)
        assert _core_width_pt(s, 10.0, bold) == pytest.approx(w / 100.0, rel=0.01)


@pytest.mark.slow
@pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork on this platform")
def test_forked_render_is_the_same_report(monkeypatch: pytest.MonkeyPatch) -> None:
    """The pages drawn by two forked processes or by one: the same bytes, page count and
    text (the page groups are fixed, not the number of processes)."""
    record = report.load_run_record(RUN)
    pdfs = []
    for workers in ("1", "2"):
        monkeypatch.setenv("MPC_DOCKING_REPORT_WORKERS", workers)
        pdfs.append(report.build_run_report(record, PROVENANCE).render())
    assert pdfs[0] == pdfs[1]
    reader = pypdf.PdfReader(io.BytesIO(pdfs[1]))
    assert len(reader.pages) == 20 and len(reader.outline) >= 14  # + the four views pages


def test_symlog_margin_ticks_keep_their_sign() -> None:
    """Issue 32: a keep-out margin axis labelled ``1e-06`` below zero read as clearance.
    Every tick label below zero starts with a minus; the linear band is chosen from the
    data, so a -2e-6 m penetration sits on the log part (below -linthresh)."""
    import numpy as np
    from matplotlib.figure import Figure

    from mpc_docking.report.figures import plain_log_ticks, symlog_margin_axis

    fig = Figure()
    ax = fig.subplots()
    margin = np.array([3.0, 0.5, 1e-3, -2.0e-6, 1e-4, 0.02])
    ax.plot(np.arange(margin.size), margin)
    linthresh = symlog_margin_axis(ax, margin, 1e-6)
    assert linthresh == 1e-6  # |-2e-6| is not below the tolerance: the band is the tolerance
    assert symlog_margin_axis(ax, np.array([1.0, -4e-7]), 1e-6) == pytest.approx(2e-7)
    symlog_margin_axis(ax, margin, 1e-6)
    plain_log_ticks(fig)
    fig.canvas.draw()
    formatter = ax.yaxis.get_major_formatter()
    ticks = [t for t in ax.get_yticks() if ax.get_ylim()[0] <= t <= ax.get_ylim()[1]]
    negative = [t for t in ticks if t < 0]
    assert negative, ticks
    for t in negative:
        label = formatter(t)
        assert label == "" or label[0] in "-\u2212", (t, label)
    assert any(formatter(t) for t in negative)
    assert all(not formatter(t).startswith(("-", "\u2212")) for t in ticks if t > 0)
