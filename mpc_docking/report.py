"""PDF reports a GNC engineer can hand to a colleague: reusable page builder and the plan report.

Reusable building blocks (the closed-loop ``run``, solver-study and Monte Carlo reports are
meant to be built from these, adding only their own content functions):

* :data:`STYLE` (:class:`ReportStyle`): page size (A4 portrait), margins, fonts, colours and
  matplotlib rcParams (TrueType fonts embedded, ``pdf.fonttype = 42``), in one place;
  :func:`style_context` applies them -- create report figures inside it.
* :class:`ReportBuilder`: collects pages and renders ONE PDF, deterministically (fixed
  metadata, no dates) and atomically (:meth:`ReportBuilder.write`: rendered into memory, then
  :func:`~mpc_docking.io.atomic_write_bytes`).  Page helpers: :meth:`~ReportBuilder.cover_page`
  (title, verdict, facts, table of contents), :meth:`~ReportBuilder.table_page` (rows of
  :class:`Column`\\ s, wrapped to the column width and split across pages when long),
  :meth:`~ReportBuilder.figure_page` (any matplotlib :class:`~matplotlib.figure.Figure`,
  scaled to the page, with a caption), :meth:`~ReportBuilder.text_page`.
* :class:`Cell` and :func:`check_cell` (PASS/FAIL marks), :func:`dataclass_rows` (name, value,
  unit, description of any settings dataclass, the unit parsed from the field-name suffix by
  :func:`unit_of`), :func:`provenance_rows` (package, dependency and git versions).

A later report is a short function::

    with style_context():
        b = ReportBuilder("Closed-loop run report", footer="run: " + name)
        b.cover_page(name, verdict=check_cell(ok), facts=[...] + provenance_rows())
        b.table_page("1 Settings", PARAMETER_COLUMNS, dataclass_rows(scenario.mpc, "mpc"))
        b.figure_page("2 Tracking error", fig, caption="...")
    b.write(out_dir / "report.pdf")

The plan report (:func:`plan_report`, :func:`write_plan_report`) is rebuilt from the files of
``mpc-docking plan`` alone (``summary.json``, ``trajectory.npz``, ``scenario.toml``), without
re-running any optimization.  This module draws; the only quantities it derives are the
displayed ones (port misalignment, separation margin, control utilisation).
"""

from __future__ import annotations

import ast
import functools
import importlib.metadata
import inspect
import io
import itertools
import json
import platform
import re
import subprocess
import textwrap
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, fields, is_dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal

import matplotlib
import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties
from matplotlib.layout_engine import ConstrainedLayoutEngine, TightLayoutEngine
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle
from matplotlib.textpath import TextToPath
from matplotlib.typing import RcKeyType
from numpy.typing import NDArray

import mpc_docking
from mpc_docking.docking import DockingModel, docking_model
from mpc_docking.figures import (
    COMPONENT_STYLES,
    figure_control_comparison,
    figure_controls,
    figure_cost_vs_tf,
    figure_docking_points,
    figure_trajectory_3d,
)
from mpc_docking.io import atomic_write_bytes
from mpc_docking.models.frames import body_to_lvlh, point_lvlh
from mpc_docking.opt.scp import ScpIteration, ScpSettings
from mpc_docking.opt.solvers import SOLVERS, SolverName, default_settings
from mpc_docking.plan_job import PAPER_TABLE2_S, TOLERANCES, PlanSummary
from mpc_docking.scenario import Scenario, load_scenario
from mpc_docking.verify import Resimulation

__all__ = [
    "PARAMETER_COLUMNS",
    "STYLE",
    "Cell",
    "Column",
    "Group",
    "PlanResult",
    "Provenance",
    "ReportBuilder",
    "ReportStyle",
    "RowLike",
    "build_plan_report",
    "check_cell",
    "collect_provenance",
    "dataclass_rows",
    "field_docs",
    "figure_attitude",
    "figure_margins",
    "format_value",
    "load_plan_result",
    "max_misalignment_deg",
    "plan_report",
    "port_misalignment_deg",
    "provenance_rows",
    "style_context",
    "unit_of",
    "wrap_text",
    "write_plan_report",
]

FloatArray = NDArray[np.float64]
MM = 1.0 / 25.4


@dataclass(frozen=True)
class ReportStyle:
    """Layout and typography of every report page (lengths in inches, sizes in points)."""

    page_in: tuple[float, float] = (210.0 * MM, 297.0 * MM)
    """A4 portrait."""
    margin_in: tuple[float, float, float, float] = (0.75, 0.75, 0.65, 0.6)
    """Left, right, top, bottom."""
    font_family: str = "DejaVu Sans"
    """Ships with matplotlib, so every machine renders (and embeds) the same glyphs."""
    title_pt: float = 22.0
    heading_pt: float = 13.0
    body_pt: float = 9.5
    table_pt: float = 8.0
    caption_pt: float = 9.0
    small_pt: float = 7.5
    line_spacing: float = 1.3
    table_line_spacing: float = 1.2
    cell_pad_in: float = 0.04
    text: str = "black"
    muted: str = "0.38"
    rule: str = "0.55"
    header_fill: str = "0.86"
    zebra_fill: str = "0.955"
    pass_color: str = "#17692f"
    fail_color: str = "#b3131b"

    def rc(self) -> dict[RcKeyType, Any]:
        """matplotlib rcParams of the reports: embedded TrueType fonts, one font family."""
        return {
            "pdf.fonttype": 42, "ps.fonttype": 42, "font.family": "sans-serif",
            "font.sans-serif": [self.font_family], "axes.unicode_minus": True,
            "font.size": 10.0,
        }


STYLE = ReportStyle()
"""The one style of all reports."""


@contextmanager
def style_context(style: ReportStyle = STYLE) -> Iterator[None]:
    """Apply the report rcParams; build report figures inside it (fonts are fixed at creation)."""
    with matplotlib.rc_context(style.rc()):
        yield


# --------------------------------------------------------------------------------------
# text measurement and wrapping

_TEXT_TO_PATH = TextToPath()


@functools.lru_cache(maxsize=8192)
def _width_pt(text: str, size: float, bold: bool, family: str) -> float:
    prop = FontProperties(family=family, size=size, weight="bold" if bold else "normal")
    width, _h, _d = _TEXT_TO_PATH.get_text_width_height_descent(text, prop, ismath=False)
    return float(width)


def wrap_text(text: str, width_pt: float, size: float, *, bold: bool = False,
              style: ReportStyle = STYLE) -> list[str]:
    """Greedy word wrap of ``text`` to ``width_pt`` (measured glyph widths; long words broken)."""

    def fits(s: str) -> bool:
        return _width_pt(s, size, bold, style.font_family) <= width_pt

    lines: list[str] = []
    for paragraph in text.split("\n"):
        current = ""
        for word in paragraph.split(" "):
            candidate = f"{current} {word}" if current else word
            if fits(candidate):
                current = candidate
                continue
            if current:
                lines.append(current)
            while len(word) > 1 and not fits(word):
                lo, hi = 1, len(word) - 1  # longest fitting prefix, by bisection
                while lo < hi:
                    mid = (lo + hi + 1) // 2
                    lo, hi = (mid, hi) if fits(word[:mid]) else (lo, mid - 1)
                k = lo
                soft = max(word.rfind(c, 0, k) for c in "_/.,-")  # break after a separator
                k = soft + 1 if soft > 0 else k
                lines.append(word[:k])
                word = word[k:]
            current = word
        lines.append(current)
    return lines


# --------------------------------------------------------------------------------------
# tables


@dataclass(frozen=True)
class Column:
    """One table column: header, relative width, alignment."""

    header: str
    width: float = 1.0
    align: Literal["left", "right"] = "left"


@dataclass(frozen=True)
class Cell:
    """A table cell with optional colour and weight (plain ``str`` cells are black, regular)."""

    text: str
    color: str | None = None
    bold: bool = False


CellLike = str | Cell


@dataclass(frozen=True)
class Group:
    """A table row spanning all columns: the bold heading of the rows below it."""

    text: str


RowLike = Sequence[CellLike] | Group


def check_cell(passed: bool, style: ReportStyle = STYLE) -> Cell:
    """A bold green ``PASS`` or red ``FAIL``."""
    return Cell("PASS", style.pass_color, True) if passed else Cell("FAIL", style.fail_color, True)


@dataclass(frozen=True)
class _Row:
    cells: tuple[Cell, ...]
    lines: tuple[tuple[str, ...], ...]
    height_in: float
    group: bool = False


# --------------------------------------------------------------------------------------
# the builder


@dataclass
class _Page:
    figure: Figure
    contents_top_in: float | None = None
    """Where the cover draws the table of contents (known only when all pages are added)."""


class ReportBuilder:
    """Collects A4 pages and renders them into one deterministic PDF.

    Parameters
    ----------
    title : str
        Document title (PDF metadata and the running header of every page but the cover).
    footer : str
        Left-hand footer text of every page (the page number is on the right).
    subject, keywords : str
        PDF metadata.
    style : ReportStyle
    """

    def __init__(self, title: str, *, footer: str = "", subject: str = "", keywords: str = "",
                 style: ReportStyle = STYLE) -> None:
        self.title, self.footer, self.subject, self.keywords = title, footer, subject, keywords
        self.style = style
        self._pages: list[_Page] = []
        self._sections: list[tuple[str, int]] = []
        self._rendered: tuple[int, bytes] | None = None

    # geometry ----------------------------------------------------------------------
    @property
    def page_count(self) -> int:
        """Pages added so far."""
        return len(self._pages)

    @property
    def pages(self) -> list[Figure]:
        """The page figures so far (footers are drawn only while rendering)."""
        return [p.figure for p in self._pages]

    @property
    def sections(self) -> list[tuple[str, int]]:
        """``(title, page number)`` of every section, in order (page numbers from 1)."""
        return list(self._sections)

    @property
    def _content_width_in(self) -> float:
        return self.style.page_in[0] - self.style.margin_in[0] - self.style.margin_in[1]

    @property
    def _content_bottom_in(self) -> float:
        """Lowest usable y (from the top), above the footer."""
        return self.style.page_in[1] - self.style.margin_in[3] - 0.25

    @property
    def _table_line_in(self) -> float:
        return self.style.table_pt * self.style.table_line_spacing / 72.0

    def _line_in(self, size: float) -> float:
        return size * self.style.line_spacing / 72.0

    # drawing primitives (y measured downward from the top of the page, inches) ---------
    def _text(self, fig: Figure, x: float, y: float, s: str, *, size: float, bold: bool = False,
              color: str | None = None, ha: str = "left", italic: bool = False) -> Artist:
        W, H = self.style.page_in
        return fig.text(x / W, 1.0 - y / H, s, fontsize=size, ha=ha, va="top",
                        fontweight="bold" if bold else "normal", color=color or self.style.text,
                        fontstyle="italic" if italic else "normal", parse_math=False)

    def _rule(self, fig: Figure, y: float, *, x0: float | None = None, x1: float | None = None,
              lw: float = 0.6) -> None:
        W, H = self.style.page_in
        a = self.style.margin_in[0] if x0 is None else x0
        b = W - self.style.margin_in[1] if x1 is None else x1
        fig.add_artist(Line2D([a / W, b / W], [1 - y / H, 1 - y / H], transform=fig.transFigure,
                              lw=lw, color=self.style.rule))

    def _fill(self, fig: Figure, x: float, y: float, w: float, h: float, color: str) -> None:
        W, H = self.style.page_in
        fig.add_artist(Rectangle((x / W, 1 - (y + h) / H), w / W, h / H, transform=fig.transFigure,
                                 facecolor=color, edgecolor="none", zorder=-1))

    def _paragraph(self, fig: Figure, text: str, y: float, *, size: float | None = None,
                   color: str | None = None, italic: bool = False) -> float:
        """Draw wrapped text from ``y``; return the y below it."""
        size = size or self.style.body_pt
        x = self.style.margin_in[0]
        for line in wrap_text(text, self._content_width_in * 72.0, size, style=self.style):
            self._text(fig, x, y, line, size=size, color=color, italic=italic)
            y += self._line_in(size)
        return y + 0.5 * self._line_in(size)

    def _paragraph_height(self, text: str, size: float) -> float:
        n = len(wrap_text(text, self._content_width_in * 72.0, size, style=self.style))
        return (n + 0.5) * self._line_in(size) if text else 0.0

    def _new_page(self, heading: str, *, section: bool,
                  fig: Figure | None = None) -> tuple[Figure, float]:
        """A page (blank, or ``fig`` resized to the page) with the running header and
        ``heading``; returns it and the y where its content starts."""
        st = self.style
        if fig is None:
            fig = Figure(figsize=st.page_in)
        else:
            fig.set_size_inches(*st.page_in)
        y = st.margin_in[2]
        self._text(fig, st.margin_in[0], y - 0.25, self.title, size=st.small_pt, color=st.muted)
        y += 0.05
        self._text(fig, st.margin_in[0], y, heading, size=st.heading_pt, bold=True)
        y += self._line_in(st.heading_pt) + 0.02
        self._rule(fig, y)
        if section:
            self._sections.append((heading, len(self._pages) + 1))
        self._pages.append(_Page(fig))
        return fig, y + 0.15

    # tables ----------------------------------------------------------------------------
    def _column_widths(self, columns: Sequence[Column]) -> list[float]:
        total = sum(c.width for c in columns)
        return [self._content_width_in * c.width / total for c in columns]

    def _layout_row(self, cells: RowLike, widths: Sequence[float], bold: bool = False) -> _Row:
        st = self.style
        if isinstance(cells, Group):
            heading = wrap_text(cells.text, (sum(widths) - 2 * st.cell_pad_in) * 72.0,
                                st.table_pt, bold=True, style=st)
            return _Row((Cell(cells.text, bold=True),), (tuple(heading),),
                        len(heading) * self._table_line_in + 2 * st.cell_pad_in, True)
        if len(cells) != len(widths):
            raise ValueError(f"row has {len(cells)} cells, the table {len(widths)} columns")
        norm = tuple(c if isinstance(c, Cell) else Cell(c, bold=bold) for c in cells)
        lines = tuple(tuple(wrap_text(c.text, (w - 2 * st.cell_pad_in) * 72.0, st.table_pt,
                                      bold=c.bold, style=st))
                      for c, w in zip(norm, widths, strict=True))
        n = max(len(cl) for cl in lines)
        return _Row(norm, lines, n * self._table_line_in + 2 * st.cell_pad_in)

    def _draw_row(self, fig: Figure, row: _Row, columns: Sequence[Column],
                  widths: Sequence[float], y: float, fill: str | None) -> float:
        st = self.style
        x = st.margin_in[0]
        if fill:
            self._fill(fig, x, y, self._content_width_in, row.height_in, fill)
        if row.group:
            self._rule(fig, y, lw=0.4)
            for k, line in enumerate(row.lines[0]):
                self._text(fig, x + st.cell_pad_in, y + st.cell_pad_in
                           + k * self._table_line_in, line, size=st.table_pt, bold=True)
            return y + row.height_in
        for col, w, cell, lines in zip(columns, widths, row.cells, row.lines, strict=True):
            tx = x + w - st.cell_pad_in if col.align == "right" else x + st.cell_pad_in
            ty = y + st.cell_pad_in
            for line in lines:
                self._text(fig, tx, ty, line, size=st.table_pt, bold=cell.bold, color=cell.color,
                           ha=col.align)
                ty += self._table_line_in
            x += w
        return y + row.height_in

    def _draw_table(self, fig: Figure, columns: Sequence[Column], rows: Sequence[_Row],
                    y: float, header: _Row | None) -> float:
        widths = self._column_widths(columns)
        if header is not None:
            y = self._draw_row(fig, header, columns, widths, y, self.style.header_fill)
        stripe = 0
        for row in rows:
            stripe = 0 if row.group else stripe + 1
            y = self._draw_row(fig, row, columns, widths, y,
                               self.style.zebra_fill if stripe % 2 == 0 and not row.group
                               else None)
        self._rule(fig, y, lw=0.8)
        return y + 0.12

    def table_page(self, title: str, columns: Sequence[Column],
                   rows: Sequence[RowLike], *, intro: str = "", note: str = "") -> int:
        """Add a table, split over as many pages as it needs (header repeated); return pages.

        Cells are wrapped to their column width, so no text overlaps; a :class:`Group` row
        heads the rows below it (never left alone at the foot of a page); ``intro`` goes
        above the table on its first page, ``note`` below it on its last.
        """
        st = self.style
        widths = self._column_widths(columns)
        header = self._layout_row([c.header for c in columns], widths, bold=True)
        pending = [self._layout_row(r, widths) for r in rows]
        note_h = self._paragraph_height(note, st.caption_pt)
        pages, first = 0, True
        while first or pending:
            fig, y = self._new_page(title if first else f"{title} (continued)", section=first)
            pages += 1
            if first and intro:
                y = self._paragraph(fig, intro, y)
            first = False
            room = self._content_bottom_in - y - header.height_in - 0.12
            total = sum(r.height_in for r in pending)
            if total <= room and total > room - note_h:
                room -= note_h  # leave the note a page of its own rows rather than overflow
            chunk: list[_Row] = []
            while pending and (not chunk or sum(r.height_in for r in chunk)
                               + pending[0].height_in <= room):
                chunk.append(pending.pop(0))
            if pending and len(pending) < 3 and len(chunk) >= 6:  # no widowed last rows
                for _ in range(3 - len(pending)):
                    pending.insert(0, chunk.pop())
            if pending and len(chunk) > 1 and chunk[-1].group:
                pending.insert(0, chunk.pop())
            y = self._draw_table(fig, columns, chunk, y, header)
            if not pending and note:
                self._paragraph(fig, note, y, size=st.caption_pt, color=st.muted)
        return pages

    # other pages -------------------------------------------------------------------------
    def cover_page(self, title: str, *, subtitle: str = "", verdict: Cell | None = None,
                   facts: Sequence[tuple[str, str]] = (), contents: bool = True) -> None:
        """The title page: title, subtitle, verdict, a two-column fact table, contents."""
        st = self.style
        fig = Figure(figsize=st.page_in)
        x, y = st.margin_in[0], st.margin_in[2] + 0.5
        self._text(fig, x, y, self.title, size=st.heading_pt, color=st.muted)
        y += self._line_in(st.heading_pt) + 0.1
        for line in wrap_text(title, self._content_width_in * 72.0, st.title_pt, bold=True,
                              style=st):
            self._text(fig, x, y, line, size=st.title_pt, bold=True)
            y += self._line_in(st.title_pt)
        y += 0.05
        if subtitle:
            y = self._paragraph(fig, subtitle, y, size=st.body_pt + 1, color=st.muted)
        if verdict is not None:
            self._text(fig, x, y + 0.05, verdict.text, size=st.heading_pt + 1, bold=True,
                       color=verdict.color)
            y += self._line_in(st.heading_pt + 1) + 0.2
        self._rule(fig, y)
        y += 0.12
        cols = (Column("", 0.34), Column("", 0.66))
        widths = self._column_widths(cols)
        rows = [self._layout_row([Cell(k, bold=True), v], widths) for k, v in facts]
        y = self._draw_table(fig, cols, rows, y, None)
        self._pages.append(_Page(fig, y + 0.1 if contents else None))

    def text_page(self, title: str, paragraphs: Sequence[str]) -> None:
        """A page of wrapped paragraphs (no overflow check: keep it to one page of text)."""
        fig, y = self._new_page(title, section=True)
        for p in paragraphs:
            y = self._paragraph(fig, p, y)

    def figure_page(self, title: str, fig: Figure, caption: str = "") -> None:
        """Embed ``fig`` as a full page: scaled to the page width (aspect kept), captioned.

        The figure itself becomes the page (vector output), so it must not be reused.  Its
        suptitle, if any, is drawn as a sub-heading above the plot.
        """
        st = self.style
        W, H = st.page_in
        w0, h0 = (float(v) for v in fig.get_size_inches())
        sup = fig.get_suptitle()
        if sup:  # constrained layout would put it at the top of the page, over the header
            for t in fig.texts:
                if t.get_text() == sup:
                    t.set_visible(False)
                    t.set_in_layout(False)
        _, y = self._new_page(title, section=True, fig=fig)
        if sup:
            y = self._paragraph(fig, sup, y, size=st.body_pt + 0.5)
        cap_h = self._paragraph_height(caption, st.caption_pt)
        room_h = self._content_bottom_in - y - cap_h - 0.1
        scale = min(self._content_width_in / w0, room_h / h0)
        w, h = scale * w0, scale * h0
        rect = ((W - w) / 2 / W, 1 - (y + h) / H, w / W, h / H)
        engine = fig.get_layout_engine()
        if isinstance(engine, ConstrainedLayoutEngine | TightLayoutEngine):
            engine.set(rect=rect)
        else:
            for ax in fig.axes:
                p = ax.get_position()
                ax.set_position((rect[0] + p.x0 * rect[2], rect[1] + p.y0 * rect[3],
                                 p.width * rect[2], p.height * rect[3]))
        if caption:
            self._paragraph(fig, caption, y + h + 0.1, size=st.caption_pt)

    # output --------------------------------------------------------------------------------
    def _decorate(self, index: int) -> list[Artist]:
        """Footer (and the cover's contents), drawn at render time and removed afterwards."""
        st = self.style
        page = self._pages[index]
        fig = page.figure
        y = st.page_in[1] - st.margin_in[3]
        added = [self._text(fig, st.margin_in[0], y, self.footer, size=st.small_pt,
                            color=st.muted),
                 self._text(fig, st.page_in[0] - st.margin_in[1], y,
                            f"page {index + 1} of {len(self._pages)}", size=st.small_pt,
                            color=st.muted, ha="right")]
        if page.contents_top_in is not None and self._sections:
            cy = page.contents_top_in
            added.append(self._text(fig, st.margin_in[0], cy, "Contents", size=st.body_pt + 1,
                                    bold=True))
            cy += self._line_in(st.body_pt + 1) + 0.04
            for name, number in self._sections:
                added.append(self._text(fig, st.margin_in[0] + 0.1, cy, name, size=st.body_pt))
                added.append(self._text(fig, st.page_in[0] - st.margin_in[1], cy, str(number),
                                        size=st.body_pt, ha="right"))
                cy += self._line_in(st.body_pt)
        return added

    def render(self) -> bytes:
        """The PDF as bytes: same pages, same bytes (no dates in the metadata).

        A second call without new pages returns the first result (the layout engines are
        not re-run, which could move a 3-D view by a rounding error).
        """
        if not self._pages:
            raise ValueError("the report has no pages")
        if self._rendered is not None and self._rendered[0] == len(self._pages):
            return self._rendered[1]
        buf = io.BytesIO()
        metadata = {"Title": self.title, "Subject": self.subject, "Keywords": self.keywords,
                    "Author": "mpc-docking", "Creator": f"mpc_docking {mpc_docking.__version__}",
                    "CreationDate": None, "ModDate": None}
        with style_context(self.style), PdfPages(buf, metadata=metadata) as pdf:
            for i, page in enumerate(self._pages):
                added = self._decorate(i)
                try:
                    pdf.savefig(page.figure)
                finally:
                    for artist in added:
                        artist.remove()
        self._rendered = (len(self._pages), buf.getvalue())
        return self._rendered[1]

    def write(self, path: Path) -> Path:
        """Render, then write atomically: on any error no (partial) file is left at ``path``."""
        return atomic_write_bytes(path, self.render())


# --------------------------------------------------------------------------------------
# dataclass walking, units, provenance

_UNIT_SUFFIXES = {
    "m3ps2": "m³/s²", "kgm2": "kg m²", "radps": "rad/s", "degps": "deg/s", "mps": "m/s",
    "Nm": "N m", "kg": "kg", "N": "N", "m": "m", "s": "s", "rad": "rad", "deg": "deg",
}
UNIT_OVERRIDES = {"mu_tf": "1/s", "mu_v": "1/(N² s)", "mu_m": "1/(N² m² s)"}
"""Fields whose name has no unit suffix (``mu_m`` would otherwise read as metres)."""
PARAMETER_COLUMNS = (Column("parameter", 0.33), Column("value", 0.22), Column("unit", 0.11),
                     Column("description", 0.34))
"""Columns of :func:`dataclass_rows` tables."""


def unit_of(name: str) -> str:
    """The SI unit a field name's suffix states (``max_thrust_N`` -> ``N``), else ``""``."""
    if name in UNIT_OVERRIDES:
        return UNIT_OVERRIDES[name]
    return _UNIT_SUFFIXES.get(name.rsplit("_", 1)[-1], "") if "_" in name else ""


@functools.cache
def field_docs(cls: type[Any]) -> dict[str, str]:
    """Per-field descriptions of a dataclass: attribute docstrings, else numpydoc Attributes."""
    docs: dict[str, str] = {}
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError, SyntaxError):
        return docs
    body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
    for a, b in itertools.pairwise(body):
        if (isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name)
                and isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant)
                and isinstance(b.value.value, str)):
            docs[a.target.id] = _plain(b.value.value)
    doc = inspect.getdoc(cls) or ""
    for m in re.finditer(r"^([\w, ]+) : [^\n]*\n((?:    [^\n]*\n?)+)", doc, re.MULTILINE):
        for name in m.group(1).split(","):
            docs.setdefault(name.strip(), _plain(m.group(2)))
    return docs


def _plain(doc: str) -> str:
    """A docstring as one line of plain text (reST literals and roles unwrapped)."""
    text = re.sub(r":\w+:`~?([^`]+)`", r"\1", " ".join(doc.split()))
    return text.replace("``", "")


def format_value(value: object) -> str:
    """Compact display of a parameter value (8 significant digits, vectors bracketed)."""
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.8g}"
    if isinstance(value, tuple | list):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    return str(value)


def dataclass_rows(obj: Any, prefix: str = "") -> list[list[CellLike]]:
    """Rows ``[name, value, unit, description]`` of a dataclass instance (see PARAMETER_COLUMNS).

    Nested dataclasses are flattened into the same prefix (as the scenario TOML does for the
    ``body`` of servicer and target); the unit comes from the field-name suffix.
    """
    if not is_dataclass(obj) or isinstance(obj, type):
        raise TypeError(f"expected a dataclass instance, not {type(obj).__name__}")
    docs = field_docs(type(obj))
    rows: list[list[CellLike]] = []
    for f in fields(obj):
        value = getattr(obj, f.name)
        if is_dataclass(value) and not isinstance(value, type):
            rows += dataclass_rows(value, prefix)
            continue
        name = f"{prefix}.{f.name}" if prefix else f.name
        rows.append([name, format_value(value), unit_of(f.name) or "—", docs.get(f.name, "")])
    return rows


@dataclass(frozen=True)
class Provenance:
    """What produced a report: package, git commit, interpreter and dependency versions."""

    package_version: str
    git_commit: str
    python: str
    dependencies: tuple[tuple[str, str], ...]


DEPENDENCIES = ("numpy", "scipy", "cvxpy", "osqp", "clarabel", "control", "matplotlib")


@functools.cache
def _git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"],
                             cwd=Path(mpc_docking.__file__).resolve().parent,
                             capture_output=True, text=True, timeout=5.0, check=False)
    except (OSError, subprocess.SubprocessError):
        return "unavailable"
    return out.stdout.strip() if out.returncode == 0 and out.stdout.strip() else "unavailable"


def collect_provenance() -> Provenance:
    """Versions of the package and its dependencies, and the git commit (if in a checkout)."""
    deps = []
    for name in DEPENDENCIES:
        try:
            deps.append((name, importlib.metadata.version(name)))
        except importlib.metadata.PackageNotFoundError:
            deps.append((name, "not installed"))
    return Provenance(mpc_docking.__version__, _git_commit(), platform.python_version(),
                      tuple(deps))


def provenance_rows(prov: Provenance | None = None) -> list[tuple[str, str]]:
    """Cover facts: package version, git commit, Python and dependency versions."""
    p = prov or collect_provenance()
    return [("mpc_docking", f"{p.package_version} (git {p.git_commit})"),
            ("Python", p.python),
            ("Dependencies", ", ".join(f"{n} {v}" for n, v in p.dependencies))]


# --------------------------------------------------------------------------------------
# the plan result, reloaded


@dataclass(frozen=True)
class PlanResult:
    """A plan directory as written by ``mpc-docking plan``, reloaded (nothing re-solved)."""

    result_dir: Path
    summary: PlanSummary
    extra: dict[str, Any]
    """Keys of summary.json that :class:`PlanSummary` does not know (newer plan jobs)."""
    arrays: dict[str, FloatArray]
    scenario: Scenario
    model: DockingModel
    resim: Resimulation
    """Built from the saved dense arrays and the verified figures of summary.json."""
    date: str

    def comparison(self) -> dict[int, tuple[FloatArray, FloatArray, FloatArray, FloatArray]]:
        """Fig. 4 grids: ``{N: (t_nodes, v, xa_nodes, m)}`` (the plan's own grid included)."""
        out = {}
        for key in self.arrays:
            if (m := re.fullmatch(r"cmp(\d+)_t", key)) is not None:
                n = int(m.group(1))
                out[n] = tuple(self.arrays[f"cmp{n}_{s}"] for s in ("t", "v", "xa", "m"))
        return out  # type: ignore[return-value]

    def search(self) -> tuple[FloatArray, FloatArray] | None:
        """The free-final-time search ``(tf_s, cost)``, if one was run."""
        if "search_tf_s" in self.arrays:
            return self.arrays["search_tf_s"], self.arrays["search_cost"]
        if self.summary.tf_search_tf_s:
            return (np.asarray(self.summary.tf_search_tf_s, dtype=float),
                    np.asarray(self.summary.tf_search_cost, dtype=float))
        return None


def _require(path: Path) -> Path:
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing; is {path.parent} the output directory of "
                                "`mpc-docking plan`?")
    return path


def load_plan_result(result_dir: Path) -> PlanResult:
    """Reload a plan directory: summary.json, trajectory.npz and the scenario copy.

    The report date is summary.json's ``created_utc`` if the plan job recorded one, else the
    file's modification time (UTC) -- so the same files always give the same report.

    Raises
    ------
    FileNotFoundError
        If summary.json, trajectory.npz or the scenario file is missing.
    ScenarioError
        If the scenario copy does not load.
    """
    result_dir = Path(result_dir)
    summary_path = _require(result_dir / "summary.json")
    data: dict[str, Any] = json.loads(summary_path.read_text(encoding="utf-8"))
    known = {f.name for f in fields(PlanSummary)}
    missing = sorted(known - set(data))
    if missing:
        raise ValueError(f"{summary_path}: not a plan summary (missing {', '.join(missing)})")
    summary = PlanSummary(**{k: data[k] for k in known})
    extra = {k: v for k, v in data.items() if k not in known}
    with np.load(_require(result_dir / "trajectory.npz"), allow_pickle=False) as npz:
        arrays = {k: np.asarray(npz[k], dtype=float) for k in npz.files}
    scenario_path = result_dir / "scenario.toml"
    if not scenario_path.is_file():
        scenario_path = _require(Path(summary.scenario_file))
    scenario = load_scenario(scenario_path)
    model = docking_model(scenario)
    resim = Resimulation(
        t=arrays["t_dense"], x=arrays["x_dense"], xa_servicer=arrays["xa_servicer_dense"],
        xa_target=arrays["xa_target_dense"],
        docking_position_error_m=summary.docking_position_error_m,
        docking_velocity_error_mps=summary.docking_velocity_error_mps,
        min_separation_m=summary.min_separation_m, max_body_thrust_N=summary.max_body_thrust_N,
        max_torque_Nm=summary.max_torque_Nm,
    )
    if "created_utc" in extra:
        date = str(extra["created_utc"])
    else:
        mtime = datetime.fromtimestamp(summary_path.stat().st_mtime, tz=UTC)
        date = mtime.strftime("%Y-%m-%d %H:%M:%S UTC") + " (summary.json modified)"
    return PlanResult(result_dir, summary, extra, arrays, scenario, model, resim, date)


# --------------------------------------------------------------------------------------
# analysis figures (not in the paper)


def port_misalignment_deg(res: Resimulation, model: DockingModel) -> FloatArray:
    """Angle between the servicer port axis ``C R_S d_S`` and ``-C R_T d_T`` over time, deg."""
    args = (res.t, model.mean_motion, model.attitude_frame)
    a = point_lvlh(res.xa_servicer[:, 3:], model.port_servicer_body, *args)
    b = -point_lvlh(res.xa_target[:, 3:], model.port_target_body, *args)
    angle: FloatArray = np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=1),
                                              np.einsum("ki,ki->k", a, b)))
    return angle


def max_misalignment_deg(model: DockingModel) -> float:
    """Largest port misalignment at which the docking points can meet outside the keep-out.

    With the points coincident, ``rho = C R_T d_T - C R_S d_S``, and ``|rho| >= r`` gives
    ``cos(angle) >= (r^2 - |d_S|^2 - |d_T|^2) / (2 |d_S| |d_T|)``, deg.
    """
    a = float(np.linalg.norm(model.port_servicer_body))
    b = float(np.linalg.norm(model.port_target_body))
    if a == 0.0 or b == 0.0:
        return 180.0
    c = (model.keepout_m**2 - a * a - b * b) / (2.0 * a * b)
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def _legend_above(ax: Axes) -> None:
    ax.legend(ncols=3, loc="lower right", bbox_to_anchor=(1.0, 1.0), fontsize=8,
              frameon=False, borderaxespad=0.1)


def figure_attitude(res: Resimulation, model: DockingModel, tol_deg: float) -> Figure:
    """Port misalignment (deg) and servicer / target body rates (deg/s) over time."""
    fig = Figure(figsize=(7.0, 7.6), layout="constrained")
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
    angle = port_misalignment_deg(res, model)
    ax1.plot(res.t, angle, "-", color="k", lw=1.2, label=f"misalignment ({angle[-1]:.3g} deg "
             "at tf)")
    ax1.axhline(tol_deg, color="0.5", ls=":", lw=0.9, label=f"capture tol. {tol_deg:g} deg")
    ax1.axhline(max_misalignment_deg(model), color="tab:red", ls="--", lw=0.8,
                label="keep-out limit at docking")
    ax1.set_ylabel("port misalignment [deg]")
    ax1.set_ylim(bottom=0.0)
    _legend_above(ax1)
    for ax, xa, who in ((ax2, res.xa_servicer, "servicer"), (ax3, res.xa_target, "target")):
        for i in range(3):
            ax.plot(res.t, np.degrees(xa[:, i]), COMPONENT_STYLES[i], color="k", lw=1.0,
                    label=f"w{i + 1}")
        ax.set_ylabel(f"{who} body rate [deg/s]")
        _legend_above(ax)
    ax3.set_xlabel("time t [s]")
    for ax in (ax1, ax2, ax3):
        ax.grid(alpha=0.3)
    return fig


def figure_margins(res: Resimulation, model: DockingModel, t_nodes: FloatArray, v: FloatArray,
                   m: FloatArray, min_separation_m: float) -> Figure:
    """Keep-out margin (m) and thrust / torque utilisation per body axis over time."""
    fig = Figure(figsize=(7.0, 7.6), layout="constrained")
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
    margin = np.linalg.norm(res.x[:, :3], axis=1) - model.keepout_m
    ax1.plot(res.t, margin, "-", color="k", lw=1.2,
             label=f"margin (minimum {min_separation_m - model.keepout_m:+.3g} m)")
    ax1.axhline(0.0, color="tab:red", lw=0.8, label="keep-out")
    ax1.axhline(TOLERANCES["min_separation_margin_m"], color="0.5", ls=":", lw=0.9,
                label="tolerance")
    _legend_above(ax1)
    ax1.set_yscale("symlog", linthresh=1e-2)
    ax1.set_ylabel("|rho| - (r_S + r_T) [m]")
    interval = np.clip(np.searchsorted(t_nodes, res.t, side="left") - 1, 0, len(v) - 1)
    R = body_to_lvlh(res.xa_servicer[:, 3:], res.t, model.mean_motion, model.attitude_frame)
    v_body = np.einsum("kji,kj->ki", R, v[interval])
    for i in range(3):
        ax2.plot(res.t, np.abs(v_body[:, i]) / model.max_thrust_N, COMPONENT_STYLES[i],
                 color="k", lw=1.0, label=f"axis {i + 1}")
        ax3.step(t_nodes[:-1], np.abs(m[:, i]) / model.max_torque_Nm, COMPONENT_STYLES[i],
                 where="post", color="k", lw=1.0, label=f"axis {i + 1}")
    for ax, what in ((ax2, "thrust |v_body,i| / v_max"), (ax3, "torque |m_i| / m_max")):
        ax.axhline(1.0, color="tab:red", lw=0.8)
        ax.set_ylim(0.0, 1.1 * max(1.0, float(ax.get_ylim()[1])))
        ax.set_ylabel(what)
        _legend_above(ax)
    ax3.set_xlabel("time t [s]")
    for ax in (ax1, ax2, ax3):
        ax.grid(alpha=0.3)
    return fig


# --------------------------------------------------------------------------------------
# the plan report

_STYLE_NOTE = "Line styles as in the paper: {a} dashed, {b} dash-dotted, {c} solid."


def _verdict_rows(res: PlanResult) -> tuple[list[RowLike], bool]:
    s, mdl, tol = res.summary, res.model, TOLERANCES
    slack = 1.0 + 1e-6
    checks: list[tuple[str, str, str, bool]] = [
        ("Docking-point position error at tf, |rho + C R_S d_S - C R_T d_T|",
         f"{s.docking_position_error_m:.3g} m", f"≤ {tol['docking_position_error_m']:g} m",
         s.docking_position_error_m <= tol["docking_position_error_m"]),
        ("Docking-point relative velocity at tf", f"{s.docking_velocity_error_mps:.3g} m/s",
         f"≤ {tol['docking_velocity_error_mps']:g} m/s",
         s.docking_velocity_error_mps <= tol["docking_velocity_error_mps"]),
        ("Minimum separation |rho| over the continuous trajectory",
         f"{s.min_separation_m:.6f} m (margin {s.min_separation_m - s.keepout_m:+.2e} m)",
         f"≥ r_S + r_T - {-tol['min_separation_margin_m']:g} m = "
         f"{s.keepout_m + tol['min_separation_margin_m']:.6g} m",
         s.min_separation_m - s.keepout_m >= tol["min_separation_margin_m"]),
        ("Maximum body-axis thrust, max_t ||(C R_S)^T v||_inf", f"{s.max_body_thrust_N:.4g} N",
         f"≤ v_max = {mdl.max_thrust_N:g} N", s.max_body_thrust_N <= mdl.max_thrust_N * slack),
        ("Maximum torque, max ||m||_inf", f"{s.max_torque_Nm:.4g} N m",
         f"≤ m_max = {mdl.max_torque_Nm:g} N m", s.max_torque_Nm <= mdl.max_torque_Nm * slack),
        ("SCP convergence", s.status, "converged", s.status == "converged"),
        ("Verified (the plan job's verdict)", str(s.verified).lower(), "true", s.verified),
    ]
    rows: list[RowLike] = [Group("Verification checks")]
    rows += [[q, v, r, check_cell(ok)] for q, v, r, ok in checks]
    info = Cell("info", STYLE.muted)
    tf_how = (f"searched in [{res.scenario.maneuver.tf_min_s:g}, "
              f"{res.scenario.maneuver.tf_max_s:g}] s" if s.tf_free else "fixed")
    paper = s.paper_time_s if s.paper_time_s is not None else PAPER_TABLE2_S.get(s.N)
    informational = [
        ("Largest nonlinear violation of the discrete solution", f"{s.max_violation:.3g}",
         f"SCP tolerance {ScpSettings().tol_violation:g}"),
        ("Cost J = mu_tf tf + mu_v int||v||² dt + mu_m int||m||² dt", f"{s.cost:.6g}", ""),
        ("Cost, thrust part int ||v||² dt", f"{s.cost_thrust:.6g} N² s", ""),
        ("Cost, torque part int ||m||² dt", f"{s.cost_torque:.6g} N² m² s", ""),
        ("Final time tf", f"{s.tf_s:.4f} s", tf_how),
        ("Delta-v, int ||v|| / M dt", f"{s.delta_v_mps:.5g} m/s", ""),
        ("SCP iterations", str(s.iterations), ""),
        ("Wall time of the whole plan (build, compile, tf search)", f"{s.solve_time_s:.3f} s", ""),
        ("Wall time of a warm re-solve at the found tf", f"{s.resolve_time_s:.3f} s", ""),
    ]
    if paper is not None:
        informational += [
            (f"Paper's computing time for N = {s.N} (Table 2, OCPID-DAE1 SQP)", f"{paper:g} s",
             ""),
            ("Speed-up over the paper (different hardware)",
             f"\u00d7{paper / s.solve_time_s:.3g} (whole plan), "
             f"\u00d7{paper / s.resolve_time_s:.3g} (re-solve)",
             "")]
    else:
        informational.append(("Paper's computing time (Table 2)", "not listed for this N",
                              "Table 2 lists N = " + ", ".join(map(str, PAPER_TABLE2_S))))
    angle = float(port_misalignment_deg(res.resim, mdl)[-1])
    tol_deg = res.scenario.capture.attitude_tol_deg
    informational.append((
        "Port misalignment at tf (not constrained by the plan)", f"{angle:.3g} deg",
        f"capture tolerance {tol_deg:g} deg; keep-out allows ≤ "
        f"{max_misalignment_deg(mdl):.3g} deg"))
    rows.append(Group("Figures of the plan (informational)"))
    rows += [[q, v, r, info] for q, v, r in informational]
    return rows, all(ok for *_, ok in checks)


def _paper_figures(b: ReportBuilder, res: PlanResult) -> None:
    s, mdl, sim = res.summary, res.model, res.resim
    a = res.arrays
    b.figure_page("4.1 Fig. 1: relative motion of the docking points",
                  figure_docking_points(mdl, sim),
                  "Counterpart of Michael et al. (2013), Fig. 1, which shows the relative "
                  "position and velocity of the two docking points over the manoeuvre, both "
                  "reaching zero at the docking time tf. Drawn here from the dense re-simulation "
                  "of the plan's zero-order-hold controls on the continuous nonlinear model (not "
                  "from the optimizer's nodes): servicer-minus-target docking-point position "
                  "(top, m) and velocity (bottom, m/s) in target LVLH axes. "
                  + _STYLE_NOTE.format(a="x", b="y", c="z"))
    b.figure_page("4.2 Fig. 2: controls in servicer body axes",
                  figure_controls(mdl, a["t"], a["v"], a["m"], a["xa"]),
                  "Counterpart of the paper's Fig. 2: position control (thrust, top, N) and "
                  "attitude control (torque, bottom, N m) in servicer body axes, constant over "
                  f"each of the N = {s.N} control intervals. The per-axis bounds "
                  f"±v_max = ±{mdl.max_thrust_N:g} N and ±m_max = ±{mdl.max_torque_Nm:g} N m "
                  "are dotted grey; when the controls stay well inside a bound the axis is "
                  "zoomed and the bound noted as off scale. "
                  + _STYLE_NOTE.format(a="body axis 1", b="2", c="3"))
    b.figure_page("4.3 Fig. 3: trajectory in LVLH", figure_trajectory_3d(mdl, sim),
                  "Counterpart of the paper's Fig. 3: the servicer's centre-of-mass path in "
                  "target LVLH (black), the keep-out sphere of radius r_S + r_T = "
                  f"{mdl.keepout_m:g} m (grey wireframe), the target (red) and servicer (blue) "
                  "at tf with their docking vectors d_T (red, solid) and d_S (blue, "
                  "dash-dotted), and intermediate servicer positions with their port "
                  "directions. The body spheres are schematic (half the keep-out radius).")
    grids = res.comparison()
    if len(grids) > 1:
        b.figure_page("4.4 Fig. 4: thrust for different control grids",
                      figure_control_comparison(grids, mdl),
                      "Counterpart of the paper's Fig. 4, which compares the 1-position control "
                      "(body-axis-1 thrust) for control grids N = 50, 210 and 420 at the same "
                      "final time and finds it nearly independent of the grid. Here N = "
                      + ", ".join(map(str, sorted(grids))) + f" at tf = {s.tf_s:.2f} s, each "
                      "solved warm-started from the resampled plan. Line styles as in the "
                      "paper: N = 50 dashed, 210 dash-dotted, 420 solid; any other N dotted.")
    search = res.search()
    if search is not None:
        n_sweep = int(res.extra.get("tf_search_n_intervals", min(s.N, 50)))
        fig = figure_cost_vs_tf(search[0], search[1], s.tf_s)
        cost = search[1][np.isfinite(search[1])]
        log = bool(cost.size and cost.min() > 0 and cost.max() > 20 * cost.min())
        if log:  # a bad early sample would flatten the interesting part on a linear axis
            fig.axes[0].set_yscale("log")
        b.figure_page("4.5 Optimal cost against the final time", fig,
                      ("Logarithmic cost axis. " if log else "")
                      + "No counterpart figure in the paper. J*(tf) of the fixed-final-time "
                      "solves of the free-final-time search (a coarse sweep over [tf_min, "
                      "tf_max] from tf_max down, then a bounded Brent refinement around the best "
                      f"sample, on N = {n_sweep} intervals; dots are the solves). J*(tf) "
                      "oscillates with the target's tumble, hence the global sweep. The dashed "
                      f"red line is the selected tf = {s.tf_s:.2f} s (Bolza weight mu_tf = "
                      f"{mdl.mu_tf:g} 1/s).")


def _analysis(b: ReportBuilder, res: PlanResult) -> None:
    mdl, sim, a, sc = res.model, res.resim, res.arrays, res.scenario
    b.figure_page("5.1 Attitude: port alignment and body rates",
                  figure_attitude(sim, mdl, sc.capture.attitude_tol_deg),
                  "Not in the paper. Top: misalignment of the docking ports, the angle between "
                  "the servicer's port axis C R_S d_S and the reversed target port axis "
                  "-C R_T d_T (0 deg when the ports face each other); the dotted line is the "
                  f"capture tolerance attitude_tol_deg = {sc.capture.attitude_tol_deg:g} deg. "
                  "The paper's docking condition matches the docking points only, not the port "
                  "axes: with |d_S|, |d_T| and the keep-out radius of this scenario the points "
                  f"can meet up to {max_misalignment_deg(mdl):.3g} deg apart (red dashed). "
                  "Middle and bottom: body rates of servicer and target w.r.t. the attitude "
                  f"reference frame ('{sc.attitude_frame}'), deg/s, from the dense "
                  "re-simulation. " + _STYLE_NOTE.format(a="w1", b="w2", c="w3"))
    b.figure_page("5.2 Constraint margins",
                  figure_margins(sim, mdl, a["t"], a["v"], a["m"], res.summary.min_separation_m),
                  "Not in the paper. Top: keep-out margin |rho| - (r_S + r_T) over the dense "
                  "re-simulation (symmetric-log axis, linear below 1e-2 m): negative values "
                  "enter the keep-out sphere; the red line is zero, the dotted line the "
                  f"verification tolerance {TOLERANCES['min_separation_margin_m']:g} m. Middle: "
                  "thrust utilisation |v_body,i| / v_max per servicer body axis (the interval's "
                  "LVLH thrust seen in the re-simulated attitude). Bottom: torque utilisation "
                  "|m_i| / m_max per interval. The red line at 1 is the bound. "
                  + _STYLE_NOTE.format(a="axis 1", b="2", c="3"))


def _history_value(value: object) -> str:
    if isinstance(value, bool | int | str) or value is None:
        return format_value(value)
    return f"{float(value):.3g}" if isinstance(value, float) else str(value)


def _scp_history(b: ReportBuilder, res: PlanResult) -> None:
    history = res.extra.get("scp_history")
    if not isinstance(history, list) or not history:
        return
    names = [f.name for f in fields(ScpIteration)]
    cols = [Column("it", 0.4, "right")] + [Column(n.replace("_", " "), 1.0, "right")
                                           for n in names]
    rows: list[list[CellLike]] = [
        [str(i + 1), *(_history_value(it.get(n)) for n in names)]
        for i, it in enumerate(history) if isinstance(it, dict)]
    b.table_page("6 SCP iterations", cols, rows)


def build_plan_report(res: PlanResult, provenance: Provenance | None = None) -> ReportBuilder:
    """All pages of the plan report of a reloaded plan (figures built in the report style)."""
    s, sc = res.summary, res.scenario
    with style_context():
        b = ReportBuilder("mpc-docking plan report", footer=f"plan report: {s.scenario}, "
                          f"N = {s.N}, {s.solver}", subject=sc.description,
                          keywords="docking, tumbling target, successive convexification")
        verdict_rows, passed = _verdict_rows(res)
        verdict = (Cell("ALL CHECKS PASS", STYLE.pass_color) if passed
                   else Cell("CHECKS FAILED: see section 3", STYLE.fail_color))
        solver_name: SolverName = s.solver if s.solver in SOLVERS else "clarabel"
        facts = [
            ("Scenario", s.scenario), ("Description", sc.description or "—"),
            ("Scenario file", f"{s.scenario_file} (copy: scenario.toml)"),
            ("Result directory", str(res.result_dir)),
            ("Problem", f"{sc.dof}-DOF docking, attitude model '{s.attitude_frame}', cost "
                        f"'{sc.maneuver.cost}'"),
            ("Grid and final time", f"N = {s.N} intervals, tf = {s.tf_s:.2f} s"
                                    + (" (searched)" if s.tf_free else " (fixed)")),
            ("Solver", f"{s.solver}, {s.iterations} SCP iterations"),
            ("Outcome", f"{s.status}, verified = {str(s.verified).lower()}"),
            ("Report date", res.date),
            *provenance_rows(provenance),
        ]
        b.cover_page(f"Docking plan: {s.scenario}", subtitle=(
            "Open-loop optimal docking to a tumbling target (Michael et al. 2013), solved by "
            "successive convexification and verified by re-simulation on the continuous "
            "nonlinear model. Rebuilt from summary.json, trajectory.npz and scenario.toml."),
            verdict=verdict, facts=facts)
        b.table_page("1 Scenario parameters", PARAMETER_COLUMNS, _scenario_rows(sc),
                     intro="Every field of the scenario as loaded and validated (quaternions "
                           "normalized); units from the field-name suffixes.")
        b.table_page("2 Solver and SCP settings", PARAMETER_COLUMNS,
                     [Group(f"convex solver ({solver_name})"),
                      *dataclass_rows(default_settings(solver_name), "solver"),
                      Group("successive convexification"),
                      *dataclass_rows(ScpSettings(), "scp")],
                     intro="The plan job does not save its settings; shown are this package "
                           "version's defaults, which mpc-docking plan uses (it has no "
                           "options to change them).")
        b.table_page("3 Outcome and verification", [
            Column("quantity", 0.42), Column("value", 0.26), Column("requirement", 0.22),
            Column("result", 0.10)], verdict_rows,
            intro="Checks on the dense re-simulation of the plan's controls on the continuous "
                  "nonlinear model (DOP853, rtol 1e-11), against the plan job's tolerances; "
                  "informational rows below them.",
            note="Thrust and torque bounds are checked with a relative slack of 1e-6, as the "
                 "plan job does. Wall times are of the machine that ran the plan.")
        _paper_figures(b, res)
        _analysis(b, res)
        _scp_history(b, res)
    return b


def _scenario_rows(sc: Scenario) -> list[RowLike]:
    docs = field_docs(Scenario)
    rows: list[RowLike] = [Group("scenario")]
    for f in fields(sc):
        value = getattr(sc, f.name)
        if f.name == "source":
            continue
        if is_dataclass(value) and not isinstance(value, type):
            rows += [Group(f"[{f.name}]"), *dataclass_rows(value, f.name)]
        else:
            rows.append([f.name, format_value(value), unit_of(f.name) or "—",
                         docs.get(f.name, "")])
    rows += [Group("derived"),
             ["orbit.mean_motion_radps", format_value(sc.orbit.mean_motion_radps), "rad/s",
              "Mean motion n = sqrt(GM / a^3)."],
             ["keepout_radius_m", format_value(sc.keepout_radius_m), "m",
              "Keep-out distance ||rho|| >= r_S + r_T."]]
    return rows


def plan_report(result_dir: Path, *, provenance: Provenance | None = None) -> bytes:
    """The PDF report of a plan directory, as bytes (same files -> same bytes).

    Nothing is re-solved: see :func:`load_plan_result`.  ``provenance`` defaults to
    :func:`collect_provenance`.
    """
    return build_plan_report(load_plan_result(result_dir), provenance).render()


def write_plan_report(result_dir: Path, out: Path | None = None) -> Path:
    """Write the plan report atomically to ``out`` (default ``result_dir / "report.pdf"``).

    On any error nothing is written: the report is rendered completely in memory first.
    """
    result_dir = Path(result_dir)
    return atomic_write_bytes(out or result_dir / "report.pdf", plan_report(result_dir))
