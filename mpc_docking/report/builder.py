"""Reusable report building blocks: style, text wrapping, tables, pages, provenance.

* :data:`STYLE` (:class:`ReportStyle`): page size (A4 portrait), margins, fonts, colours and
  matplotlib rcParams (the PDF core font Helvetica by default, :attr:`ReportStyle.core_fonts`;
  else TrueType embedded, ``pdf.fonttype = 42``), in one place; :func:`style_context`
  applies them -- create report figures inside it; :func:`fixed_layout` places a column of
  axes without the constrained layout's measuring pass.
* :class:`ReportBuilder`: collects pages and renders ONE PDF, deterministically (fixed
  metadata, no dates) and atomically (:meth:`ReportBuilder.write`: rendered into memory, then
  :func:`~mpc_docking.util.io.atomic_write_bytes`).  Page helpers: :meth:`~ReportBuilder.cover_page`
  (title, verdict, facts, table of contents), :meth:`~ReportBuilder.table_page` (rows of
  :class:`Column`\\ s, wrapped to the column width and split across pages when long),
  :meth:`~ReportBuilder.figure_page` (any matplotlib :class:`~matplotlib.figure.Figure`,
  scaled to the page, with a caption), :meth:`~ReportBuilder.text_page`.
* :class:`Cell` and :func:`check_cell` (PASS/FAIL marks), :func:`dataclass_rows` (name, value,
  unit, description of any settings dataclass, the unit parsed from the field-name suffix by
  :func:`unit_of`), :func:`settings_rows` (the same for settings saved as a dict),
  :func:`scenario_rows`, :func:`provenance_rows` (package, dependency and git versions).
* Small helpers shared by the reports: :func:`require_file`, :func:`report_date`,
  :func:`legend_above`, :data:`STYLE_NOTE`.

* Page 1 of every report is :meth:`ReportBuilder.key_results_page`: the status with its
  reason (coloured by :func:`status_state`), the key-results box -- rows of
  :class:`KeyResult` ``(label, value, tolerance / reference, state, reason)`` with ``state``
  one of ``ok | warn | fail | info | not_required`` (unmet rows red, cautions amber, a
  criterion the mode does not require shown as "not required", never as a pass) -- short
  notes, a few facts and the contents.  Every section is an entry of the PDF outline
  (bookmarks); sections named ``A.1 ...`` are nested under "Appendix".
* :class:`PageText` (the page's own text, drawn without a second layout pass) and
  :func:`render_workers` (pages drawn by two processes at once where two CPUs are free).

A report is a short function (the campaign and solver-study reports use the same page 1)::

    with style_context():
        b = ReportBuilder(f"mpc-docking campaign report: {name}",
                          footer=f"campaign report · {name} · git {commit}")
        b.key_results_page(f"Campaign: {name}", [
            KeyResult("Docked", "97 of 100", "≥ 95 %", "ok"),
            KeyResult("Worst port misalignment", "2.4 deg", "≤ 2 deg", "fail",
                      "run 17: thruster axis 2 failed"),
            ("Median delta-v", "0.089 m/s", "plan 0.0885 m/s", "info", ""),
        ], status="docked", reason="3 runs in safe hold (see 2)", facts=[...])
        b.figure_page("1 Delta-v distribution", fig, caption="...")
        b.table_page("A.1 Settings", PARAMETER_COLUMNS, dataclass_rows(scenario.mpc, "mpc"))
    b.write(out_dir / "report.pdf")
"""

from __future__ import annotations

import ast
import functools
import importlib
import importlib.metadata
import inspect
import io
import itertools
import os
import platform
import re
from collections.abc import Iterator, Mapping, Sequence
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
from matplotlib.text import Text
from matplotlib.textpath import TextToPath
from matplotlib.ticker import Formatter
from numpy.typing import NDArray

from mpc_docking._version import __version__
from mpc_docking.scenario import Scenario
from mpc_docking.util.io import atomic_write_bytes
from mpc_docking.util.provenance import git_commit

RcParams = dict[Any, Any]
"""matplotlib rcParams by key (the keys are ``matplotlib.typing.RcKeyType`` from matplotlib
3.11, plain ``str`` in 3.10, which Basilisk's pins keep: both accept this)."""

__all__ = [
    "PARAMETER_COLUMNS",
    "STATUS_STATE",
    "STYLE",
    "STYLE_NOTE",
    "Cell",
    "CellLike",
    "Column",
    "Group",
    "KeyResult",
    "KeyResultLike",
    "PageText",
    "Provenance",
    "ReportBuilder",
    "ReportStyle",
    "RowLike",
    "State",
    "check_cell",
    "cli_override_rows",
    "cli_override_text",
    "cli_overrides",
    "collect_provenance",
    "dataclass_rows",
    "display_path",
    "field_docs",
    "fixed_layout",
    "format_value",
    "legend_above",
    "provenance_or_default",
    "provenance_rows",
    "report_date",
    "require_file",
    "scenario_rows",
    "settings_rows",
    "state_cell",
    "status_state",
    "style_context",
    "unit_of",
    "wrap_text",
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
    core_fonts: bool = True
    """Set the text in the PDF standard font Helvetica (:data:`CORE_FAMILY`; metrics from the
    AFM files that ship with matplotlib, the font itself not embedded: every PDF viewer has
    it, metric-compatible), instead of embedding a subset of the TrueType ``font_family``.
    Measured on the main job's run report: shaping every string with FreeType, then
    subsetting and embedding the fonts, was a third of the rendering's CPU time.  Text is
    passed through :func:`core_text` (``≤`` -> ``<=``: the core fonts' WinAnsi encoding has
    no such glyphs).  False: DejaVu Sans, embedded as TrueType (Type 42)."""
    font_family: str = "DejaVu Sans"
    """The embedded TrueType family when ``core_fonts`` is off; ships with matplotlib, so
    every machine renders (and embeds) the same glyphs."""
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
    warn_color: str = "#9a5b00"
    """Amber, dark enough to read on white."""
    box_fill: str = "0.97"

    @property
    def family(self) -> str:
        """The font family the text is set in: :data:`CORE_FAMILY` or ``font_family``."""
        return CORE_FAMILY if self.core_fonts else self.font_family

    def shown(self, text: str) -> str:
        """``text`` as it is drawn: :func:`core_text` with the core fonts, else unchanged."""
        return core_text(text) if self.core_fonts else text

    def rc(self) -> RcParams:
        """matplotlib rcParams of the reports: one font family, the PDF core fonts
        (``pdf.use14corefonts``, ASCII minus) or embedded TrueType (``pdf.fonttype = 42``)."""
        rc: RcParams = {
            "pdf.fonttype": 42, "ps.fonttype": 42, "font.family": "sans-serif",
            "font.sans-serif": [self.family], "axes.unicode_minus": not self.core_fonts,
            "font.size": 10.0, "pdf.use14corefonts": self.core_fonts,
        }
        if self.core_fonts:  # PNG figures drawn inside the context (Agg) use TrueType
            rc["font.sans-serif"] = [self.family, self.font_family]
        return rc


CORE_FAMILY = "Helvetica"
"""The PDF standard (base-14) sans-serif family of :attr:`ReportStyle.core_fonts`."""
_CORE_TEXT = str.maketrans({"≤": "<=", "≥": ">=", "\u2212": "-", "‖": "||", "→": "->", "←": "<-",
                            "≈": "~", "≠": "!=", "∞": "inf", "√": "sqrt", "\u2009": " ",
                            "\u202f": " ", "∓": "-/+", "∈": "in"})


def core_text(text: str) -> str:
    """``text`` in the core fonts' WinAnsi (cp1252) repertoire: the few mathematical signs
    the reports use spelled in ASCII (``≤`` -> ``<=``, ``≥`` -> ``>=``, ``−`` -> ``-``), any
    other character outside it as ``?`` (as matplotlib would draw it)."""
    out = text.translate(_CORE_TEXT)
    try:
        out.encode("cp1252")
    except UnicodeEncodeError:
        out = out.encode("cp1252", "replace").decode("cp1252")
    return out


def ensure_core_fonts() -> None:
    """Make matplotlib's font manager know the core fonts' AFM files: registered if its
    font cache lists none (measured: a cache written by matplotlib 3.11.0 holds no AFM
    fonts, and ``pdf.use14corefonts`` then fails with "Failed to find font Helvetica"), and
    the regular faces also under the weight "normal" (their AFM files say "Medium": asking
    for the default weight logged a font-matching warning for every lookup)."""
    import dataclasses

    from matplotlib import font_manager

    fm = font_manager.fontManager
    changed = False
    for (bold, _italic), name in _CORE_AFM.items():
        entries = [f for f in fm.afmlist if Path(f.fname).name == name]
        if not entries:
            fm.addfont(str(_core_dir() / name))
            entries = [f for f in fm.afmlist if Path(f.fname).name == name]
        if not bold and entries and not any(f.weight in ("normal", 400) for f in entries):
            fm.afmlist.append(dataclasses.replace(entries[0], weight="normal"))
            changed = True
    if changed:
        fm._findfont_cached.cache_clear()  # type: ignore[attr-defined]


_CORE_AFM = {(False, False): "Helvetica.afm", (True, False): "Helvetica-Bold.afm",
             (False, True): "Helvetica-Oblique.afm", (True, True): "Helvetica-BoldOblique.afm"}


def _core_dir() -> Path:
    return Path(matplotlib.get_data_path()) / "fonts" / "pdfcorefonts"


@functools.cache
def _core_metrics(bold: bool, italic: bool) -> tuple[dict[str, float], float]:
    """Advance widths by glyph name (1/1000 em) and the ascent of "lp" of a core font."""
    # the parser the PDF backend itself uses (a private module, typed only from matplotlib
    # 3.11: held as Any so that both 3.10, which Basilisk's pins keep, and 3.11 check)
    afm_parser: Any = importlib.import_module("matplotlib._afm").AFM
    with (_core_dir() / _CORE_AFM[(bold, italic)]).open("rb") as fh:
        afm = afm_parser(fh)
    widths = {name: float(m.width) for name, m in afm._metrics_by_name.items()}
    _left, _miny, _w, _h, _d = afm.get_str_bbox_and_descent("lp")
    return widths, float(_h - _d)


def _core_width_pt(text: str, size: float, bold: bool, italic: bool = False) -> float:
    """Width of ``text`` in a core font as the PDF backend draws it (no kerning), pt."""
    from matplotlib._mathtext_data import uni2type1

    widths, _ascent = _core_metrics(bold, italic)
    q = widths["question"]
    return size / 1000.0 * sum(widths.get(uni2type1.get(ord(c), ""), q) for c in text)


STYLE = ReportStyle()
"""The one style of all reports."""


@contextmanager
def style_context(style: ReportStyle = STYLE) -> Iterator[None]:
    """Apply the report rcParams; build report figures inside it (fonts are fixed at creation)."""
    if style.core_fonts:
        ensure_core_fonts()
    with matplotlib.rc_context(style.rc()):
        yield


# --------------------------------------------------------------------------------------
# text measurement and wrapping

_TEXT_TO_PATH = TextToPath()


@functools.lru_cache(maxsize=8192)
def _width_pt(text: str, size: float, bold: bool, family: str) -> float:
    if family == CORE_FAMILY:
        return _core_width_pt(text, size, bold)
    prop = FontProperties(family=family, size=size, weight="bold" if bold else "normal")
    width, _h, _d = _TEXT_TO_PATH.get_text_width_height_descent(text, prop, ismath=False)
    return float(width)


def wrap_text(text: str, width_pt: float, size: float, *, bold: bool = False,
              style: ReportStyle = STYLE) -> list[str]:
    """Greedy word wrap of ``text`` to ``width_pt`` (measured glyph widths; long words broken)."""

    def width(s: str) -> float:
        return _width_pt(s, size, bold, style.family)

    text = style.shown(text)

    def fits(s: str) -> bool:
        return width(s) <= width_pt

    space = width("a a") - 2.0 * width("a")
    lines: list[str] = []
    for paragraph in text.split("\n"):
        current, current_w = "", 0.0
        for word in paragraph.split(" "):
            # the line's width as the sum of its words' and spaces' (each word shaped once:
            # shaping grows with the string, so measuring every candidate line was quadratic)
            word_w = width(word)
            candidate_w = current_w + space + word_w if current else word_w
            if candidate_w <= width_pt:
                current = f"{current} {word}" if current else word
                current_w = candidate_w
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
            current, current_w = word, width(word)
        lines.append(current)
    return lines


@functools.lru_cache(maxsize=64)
def _ascent_pt(size: float, bold: bool, italic: bool, family: str) -> float:
    """Height of the top of a line above its baseline (as matplotlib's ``va="top"``:
    the ascent of "lp"), pt."""
    if family == CORE_FAMILY:
        return size / 1000.0 * _core_metrics(bold, italic)[1]
    prop = FontProperties(family=family, size=size, weight="bold" if bold else "normal",
                          style="italic" if italic else "normal")
    _w, h, d = _TEXT_TO_PATH.get_text_width_height_descent("lp", prop, ismath=False)
    return float(h - d)


class PageText(Artist):
    """One line of page text (headers, tables, captions), placed by the builder.

    The builder wraps and positions every line itself (:func:`wrap_text`), so the line
    needs none of :class:`~matplotlib.text.Text`'s layout: it is drawn straight with the
    renderer's ``draw_text`` (the glyphs shaped once, not measured again first), which
    halves the cost of the text-heavy pages.  ``x, y`` : left (or right, ``ha="right"``)
    and top of the line, inches from the page's top left corner.
    """

    def __init__(self, x: float, y: float, text: str, *, size: float, bold: bool,
                 italic: bool, color: str, ha: str, style: ReportStyle) -> None:
        super().__init__()
        self._x, self._y, self._s, self._size = x, y, style.shown(text), size
        self._bold, self._italic, self._color, self._ha = bold, italic, color, ha
        self._family = style.family
        self._prop = FontProperties(family=style.family, size=size,
                                    weight="bold" if bold else "normal",
                                    style="italic" if italic else "normal")
        self._page_h = style.page_in[1]

    def get_text(self) -> str:
        """The line's text."""
        return self._s

    def _anchor_px(self) -> tuple[float, float, float]:
        """Left x, baseline y and width of the line, pixels."""
        fig = self.get_figure(root=True)
        dpi = float(fig.dpi) if fig is not None else 72.0
        width = _width_pt(self._s, self._size, self._bold, self._family) * dpi / 72.0
        x = self._x * dpi - (width if self._ha == "right" else 0.0)
        top = (self._page_h - self._y) * dpi
        base = top - _ascent_pt(self._size, self._bold, self._italic, self._family) * dpi / 72.0
        return x, base, width

    def get_window_extent(self, renderer: Any = None) -> Any:
        """Bounding box of the line (ascent above, 0.25 size below the baseline), pixels."""
        from matplotlib.transforms import Bbox

        x, base, width = self._anchor_px()
        fig = self.get_figure(root=True)
        dpi = float(fig.dpi) if fig is not None else 72.0
        up = _ascent_pt(self._size, self._bold, self._italic, self._family) * dpi / 72.0
        return Bbox.from_extents(x, base - 0.25 * self._size * dpi / 72.0, x + width, base + up)

    def draw(self, renderer: Any) -> None:
        """Draw the line with the renderer's ``draw_text``."""
        if not self.get_visible() or not self._s:
            return
        x, base, _width = self._anchor_px()
        gc = renderer.new_gc()
        gc.set_foreground(self._color)
        renderer.draw_text(gc, x, base, self._s, self._prop, 0.0, ismath=False)
        gc.restore()
        self.stale = False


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


State = Literal["ok", "warn", "fail", "info", "not_required"]
"""State of a key result: ``ok`` (met), ``warn`` (amber: met only in part, or a caveat),
``fail`` (red: not met), ``info`` (no requirement), ``not_required`` (a criterion the run's
mode does not require; shown plainly, never as a pass)."""
STATE_TEXT: dict[str, str] = {"ok": "met", "warn": "caution", "fail": "NOT MET", "info": "",
                              "not_required": "not required"}


def state_cell(state: State, style: ReportStyle = STYLE) -> Cell:
    """The coloured mark of a key-result state (:data:`State`)."""
    color = {"ok": style.pass_color, "warn": style.warn_color, "fail": style.fail_color}
    return Cell(STATE_TEXT[state], color.get(state, style.muted), state in color)


@dataclass(frozen=True)
class KeyResult:
    """One row of the page-1 key-results box.

    Attributes
    ----------
    label : str
        What is measured (``"Port misalignment at contact"``).
    value : str
        The measured value with its unit.
    reference : str
        The tolerance, bound or reference it is held against (``"<= 2 deg"``,
        ``"plan J = 0.5003 (J/J_plan = 1.005)"``); empty for plain information.
    state : State
        ``ok`` | ``warn`` | ``fail`` | ``info`` | ``not_required``.
    reason : str
        Why: shown beside the state, in its colour when the state is ``warn`` or ``fail``.
    """

    label: str
    value: str
    reference: str = ""
    state: State = "info"
    reason: str = ""


KeyResultLike = KeyResult | tuple[str, str, str, State, str]

STATUS_STATE: dict[str, State] = {
    "docked": "ok", "converged": "ok", "verified": "ok", "reached": "ok", "optimal": "ok",
    "captured": "ok",
    "point_reached": "warn", "not_dockable": "fail", "safe_hold": "fail", "collision": "fail",
    "timeout": "fail", "error": "fail", "aborted": "fail", "failed": "fail",
    "requirements met": "ok", "requirements not met": "fail", "incomplete": "warn",
    "compared": "info"}
"""Page-1 colour of a run or plan status (unknown statuses: ``fail``)."""


def status_state(status: str) -> State:
    """:data:`STATUS_STATE` of ``status`` (its first word, so ``"converged, verified"``
    reads as ``converged``; ``fail`` for an unknown one or any "NOT" in it)."""
    if "NOT " in status:
        return "fail"
    return STATUS_STATE.get(status.split(",")[0].strip(), "fail")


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
        artist = PageText(x, y, s, size=size, bold=bold, italic=italic,
                          color=color or self.style.text, ha=ha, style=self.style)
        fig.add_artist(artist)
        return artist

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
    def key_results_page(self, title: str, rows: Sequence[KeyResultLike], *, status: str,
                         reason: str = "", subtitle: str = "",
                         facts: Sequence[tuple[str, str]] = (), notes: Sequence[str] = (),
                         contents: bool = True) -> None:
        """Page 1 of every report: title, the status with its reason, the key-results box,
        short notes, a few facts and the table of contents.

        ``rows`` are :class:`KeyResult` or tuples ``(label, value, reference, state,
        reason)``; unmet rows (``fail``) are red, ``warn`` amber, ``not_required`` grey with
        those words (never a pass).  The status line is coloured by :func:`status_state`.
        The page is the outline's first entry, "Key results".
        """
        st = self.style
        fig = Figure(figsize=st.page_in)
        x, y = st.margin_in[0], st.margin_in[2]
        self._text(fig, x, y, self.title, size=st.body_pt + 1, color=st.muted)
        y += self._line_in(st.body_pt + 1) + 0.04
        for line in wrap_text(title, self._content_width_in * 72.0, st.title_pt - 4,
                              bold=True, style=st):
            self._text(fig, x, y, line, size=st.title_pt - 4, bold=True)
            y += self._line_in(st.title_pt - 4)
        if subtitle:
            y = self._paragraph(fig, subtitle, y + 0.02, size=st.body_pt, color=st.muted)
        state = status_state(status)
        cell = state_cell(state)
        self._text(fig, x, y + 0.04, f"Status: {status}", size=st.heading_pt + 1, bold=True,
                   color=cell.color if state != "info" else st.text)
        y += self._line_in(st.heading_pt + 1) + 0.06
        if reason:
            y = self._paragraph(fig, reason, y, size=st.body_pt,
                                color=cell.color if state in ("warn", "fail") else None)
        y += 0.04
        self._text(fig, x, y, "Key results", size=st.body_pt + 1, bold=True)
        y += self._line_in(st.body_pt + 1) + 0.08
        cols = (Column("key result", 0.29), Column("value", 0.17),
                Column("tolerance / reference", 0.24), Column("state", 0.30))
        widths = self._column_widths(cols)
        header = self._layout_row([c.header for c in cols], widths, bold=True)
        laid: list[_Row] = []
        for r in rows:
            k = r if isinstance(r, KeyResult) else KeyResult(*r)
            mark = state_cell(k.state)
            note = mark.text + (": " if mark.text and k.reason else "") + k.reason
            laid.append(self._layout_row(
                [Cell(k.label, bold=True), Cell(k.value, mark.color if k.state in
                                                ("warn", "fail") else None),
                 k.reference, Cell(note, mark.color, mark.bold)], widths))
        box_h = header.height_in + sum(r.height_in for r in laid)
        self._fill(fig, x - 0.06, y - 0.06, self._content_width_in + 0.12, box_h + 0.12,
                   st.box_fill)
        y = self._draw_table(fig, cols, laid, y, header)
        for n in notes:
            y = self._paragraph(fig, n, y, size=st.caption_pt)
        if facts:
            fcols = (Column("", 0.25), Column("", 0.75))
            fwidths = self._column_widths(fcols)
            frows = [self._layout_row([Cell(k, bold=True), v], fwidths) for k, v in facts]
            y = self._draw_table(fig, fcols, frows, y, None)
        self._sections.append(("Key results", len(self._pages) + 1))
        self._pages.append(_Page(fig, y + 0.05 if contents else None))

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
        _plain_log_ticks(fig)
        if st.core_fonts:  # labels, titles, legends: in the core fonts' repertoire
            for artist in _fixed_texts(fig):
                text = artist.get_text()
                if core_text(text) != text:
                    artist.set_text(core_text(text))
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
            entries = [(n, k) for n, k in self._sections if k != index + 1]
            size = st.body_pt
            room = self._content_bottom_in - cy
            ncols = 1 if len(entries) * self._line_in(size) <= room else 2
            if ncols == 2:
                size = st.small_pt
            per_col = -(-len(entries) // ncols)
            col_w = self._content_width_in / ncols
            for j, (name, number) in enumerate(entries):
                x0 = st.margin_in[0] + (j // per_col) * col_w
                yj = cy + (j % per_col) * self._line_in(size)
                added.append(self._text(fig, x0 + 0.1, yj, name, size=size))
                added.append(self._text(fig, x0 + col_w - 0.15 * (ncols - 1), yj, str(number),
                                        size=size, ha="right"))
        return added

    def _metadata(self) -> dict[str, Any]:
        return {"Title": self.title, "Subject": self.subject, "Keywords": self.keywords,
                "Author": "mpc-docking", "Creator": f"mpc_docking {__version__}",
                "CreationDate": None, "ModDate": None}

    def _render_pages(self, indices: Sequence[int]) -> bytes:
        """A PDF of the pages ``indices`` (footers numbered within the whole report)."""
        buf = io.BytesIO()
        with style_context(self.style), PdfPages(buf, metadata=self._metadata()) as pdf:
            for i in indices:
                added = self._decorate(i)
                try:
                    pdf.savefig(self._pages[i].figure)
                finally:
                    for artist in added:
                        artist.remove()
        return buf.getvalue()

    def render(self) -> bytes:
        """The PDF as bytes: same pages, same bytes (no dates in the metadata).

        The pages are drawn in :data:`RENDER_PARTS` interleaved groups (every other page),
        each into its own PDF, then joined: with :func:`render_workers` > 1 the groups are
        drawn by forked processes at once (drawing the text is most of a report's cost), else
        one after the other -- the bytes are the same either way.  A second call without new
        pages returns the first result (the layout engines are not re-run, which could move
        a 3-D view by a rounding error).
        """
        if not self._pages:
            raise ValueError("the report has no pages")
        if self._rendered is not None and self._rendered[0] == len(self._pages):
            return self._rendered[1]
        n = len(self._pages)
        parts_n = min(RENDER_PARTS, n)
        groups = [list(range(k, n, parts_n)) for k in range(parts_n)]
        parts = self._render_groups(groups, parallel=render_workers() > 1)
        order = sorted((page, (k, j)) for k, g in enumerate(groups) for j, page in enumerate(g))
        pdf = self._join(parts, [kj for _page, kj in order])
        self._rendered = (n, self._with_outline(pdf))
        return self._rendered[1]

    def _render_groups(self, groups: list[list[int]], *, parallel: bool) -> list[bytes]:
        """PDFs of ``groups``: ``groups[1:]`` in forked children while this process draws
        ``groups[0]`` (``parallel``), else all here; a failed child's group is redrawn here."""
        children: list[tuple[int, int, list[int]]] = []
        for g in groups[1:] if parallel else []:
            read_fd, write_fd = os.pipe()
            try:
                pid = os.fork()
            except OSError:
                os.close(read_fd)
                os.close(write_fd)
                break
            if pid == 0:  # the child: draw, send, leave without any cleanup of the parent's
                code = 1
                try:
                    os.close(read_fd)
                    data = self._render_pages(g)
                    with os.fdopen(write_fd, "wb") as pipe:
                        pipe.write(data)
                    code = 0
                finally:
                    os._exit(code)
            os.close(write_fd)
            children.append((pid, read_fd, g))
        parts = [self._render_pages(groups[0])]
        for pid, read_fd, g in children:
            with os.fdopen(read_fd, "rb") as pipe:
                data = pipe.read()
            _, status = os.waitpid(pid, 0)
            parts.append(data if status == 0 and data.startswith(b"%PDF")
                         else self._render_pages(g))
        parts += [self._render_pages(g) for g in groups[1 + len(children):]]
        return parts

    def _join(self, parts: list[bytes], order: list[tuple[int, int]]) -> bytes:
        """One PDF of ``parts``' pages in ``order`` (``(part, page within it)``)."""
        if len(parts) == 1:
            return parts[0]
        import pypdf

        readers = [pypdf.PdfReader(io.BytesIO(p)) for p in parts]
        writer = pypdf.PdfWriter()
        for k, j in order:
            writer.add_page(readers[k].pages[j])
        writer.add_metadata({f"/{k}": v for k, v in self._metadata().items() if v is not None})
        out = io.BytesIO()
        writer.write(out)
        return out.getvalue()

    def _with_outline(self, pdf: bytes) -> bytes:
        """The PDF with an outline (bookmarks): one entry per section, appendix sections
        (``A.1 ...``) nested under "Appendix"; the viewer opens with the outline shown.

        matplotlib's PdfPages writes no outline, so pypdf adds it (deterministically: no
        dates, no random file identifier).
        """
        import pypdf

        reader = pypdf.PdfReader(io.BytesIO(pdf))
        writer = pypdf.PdfWriter(clone_from=reader)
        appendix = None
        for name, number in self._sections:
            parent = None
            if re.match(r"[A-Z]\.\d", name):
                if appendix is None:
                    appendix = writer.add_outline_item(title="Appendix", page_number=number - 1)
                parent = appendix
            writer.add_outline_item(title=name, page_number=number - 1, parent=parent)
        writer.page_mode = "/UseOutlines"
        out = io.BytesIO()
        writer.write(out)
        return out.getvalue()

    def write(self, path: Path) -> Path:
        """Render, then write atomically: on any error no (partial) file is left at ``path``."""
        return atomic_write_bytes(path, self.render())


RENDER_PARTS = 2
"""Interleaved page groups a report is drawn in (fixed, so the bytes do not depend on the
number of processes)."""


def render_workers() -> int:
    """Processes that draw a report's pages: ``MPC_DOCKING_REPORT_WORKERS`` if set (1 turns
    the parallel drawing off), else ``min(2, CPUs available)``; 1 where fork is missing."""
    if not hasattr(os, "fork"):
        return 1
    env = os.environ.get("MPC_DOCKING_REPORT_WORKERS", "").strip()
    if env:
        try:
            return max(1, int(env))
        except ValueError:
            return 1
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(2, cpus))


def _fixed_texts(artist: Artist) -> Iterator[Text]:
    """The texts of ``artist`` and its children but the tick labels (made by the formatters
    at draw time): ``findobj`` would make every axis create its ticks first (measured:
    0.4 s a report)."""
    from matplotlib.axis import Axis

    for child in artist.get_children():
        if isinstance(child, Axis):
            yield child.label
            continue
        if isinstance(child, Text):
            yield child
        yield from _fixed_texts(child)


def signed_log_formatter(*, label_only_base: bool = True) -> Formatter:
    """A plain ``1e-05`` log formatter that keeps the sign below zero (matplotlib's
    :class:`~matplotlib.ticker.LogFormatter` labels ``abs(x)``, so a symmetric-log axis read
    ``1e-06`` for -1e-6 m: a keep-out penetration looked like clearance)."""
    from matplotlib.ticker import LogFormatter

    class _Signed(LogFormatter):
        def __call__(self, x: float, pos: int | None = None) -> str:
            text = str(super().__call__(x, pos))
            return str(self.fix_minus("-" + text)) if x < 0 and text not in ("", "0") else text

    return _Signed(labelOnlyBase=label_only_base)


def margin_linthresh(margins: FloatArray, tolerance: float) -> float:
    """The linear band of a margin's symmetric-log axis (m): the tolerance, or half the
    smallest non-zero ``|margin|`` below it, so the deepest penetration and the tolerance
    both sit on the log part and can be read (a fixed 1e-2 m band hid a -2e-6 m one)."""
    m = np.asarray(margins, dtype=float)
    m = m[np.isfinite(m)]
    small = np.abs(m[(m != 0.0) & (np.abs(m) < tolerance)])
    return float(0.5 * np.min(small)) if small.size else float(tolerance)


def symlog_margin_axis(ax: Axes, margins: FloatArray, tolerance: float) -> float:
    """A symmetric-log y axis for a margin (m) that must stay above ``-tolerance``, linear
    within :func:`margin_linthresh`, the tolerance kept in view.  Returns the band (m)."""
    m = np.asarray(margins, dtype=float)
    m = m[np.isfinite(m)]
    linthresh = margin_linthresh(m, tolerance)
    ax.set_yscale("symlog", linthresh=linthresh)
    low = float(np.min(m)) if m.size else 0.0
    ax.set_ylim(bottom=min(-10.0 * tolerance, 1.5 * low))
    return linthresh


def _plain_log_ticks(fig: Figure) -> None:
    """Log and symlog axes labelled ``1e-05`` (``-1e-05`` below zero) instead of mathtext
    ``10^-5`` (parsing mathtext cost more than a second per report); minor ticks labelled
    only on axes spanning less than a decade."""
    from matplotlib.ticker import LogFormatterSciNotation

    for ax in fig.axes:
        if getattr(ax, "name", "") == "3d":
            continue
        for axis, scale in ((ax.xaxis, ax.get_xscale()), (ax.yaxis, ax.get_yscale())):
            if scale in ("log", "symlog"):
                if isinstance(axis.get_major_formatter(), LogFormatterSciNotation):
                    axis.set_major_formatter(signed_log_formatter())
                if isinstance(axis.get_minor_formatter(), LogFormatterSciNotation):
                    axis.set_minor_formatter(signed_log_formatter(label_only_base=False))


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
def _module_tree(path: str) -> ast.Module | None:
    """The parsed source file ``path`` (parsed once: ``inspect.getsource`` of a class parses
    its whole module on every call, measured 45 ms a class, half a second a report)."""
    try:
        return ast.parse(Path(path).read_text(encoding="utf-8"))
    except (OSError, SyntaxError, UnicodeDecodeError):
        return None


def _class_node(cls: type[Any]) -> ast.ClassDef | None:
    """The class statement of ``cls`` in its module's parsed source (by qualified name)."""
    try:
        path = inspect.getsourcefile(cls)
    except TypeError:
        return None
    tree = _module_tree(path) if path else None
    body: list[ast.stmt] = tree.body if tree is not None else []
    node: ast.ClassDef | None = None
    for part in cls.__qualname__.split("."):
        node = next((n for n in body if isinstance(n, ast.ClassDef) and n.name == part), None)
        if node is None:
            return None
        body = node.body
    return node


@functools.cache
def field_docs(cls: type[Any]) -> dict[str, str]:
    """Per-field descriptions of a dataclass: attribute docstrings, else numpydoc Attributes."""
    docs: dict[str, str] = {}
    node = _class_node(cls)
    body = node.body if node is not None else []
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


def collect_provenance() -> Provenance:
    """Versions of the package and its dependencies, and the git commit (if in a checkout)."""
    deps = []
    for name in DEPENDENCIES:
        try:
            deps.append((name, importlib.metadata.version(name)))
        except importlib.metadata.PackageNotFoundError:
            deps.append((name, "not installed"))
    return Provenance(__version__, git_commit(), platform.python_version(),
                      tuple(deps))


def provenance_or_default(prov: Provenance | None) -> Provenance:
    """``prov``, else :func:`collect_provenance` (looked up here, so tests can fix it)."""
    return prov if prov is not None else collect_provenance()


def report_footer(kind: str, scenario: str, variant: str,
                  provenance: Provenance | None) -> str:
    """Footer of every page: report kind, scenario, variant, rendering commit."""
    p = provenance_or_default(provenance)
    return f"{kind} report · {scenario} · {variant} · mpc_docking {p.package_version} git " \
           f"{p.git_commit}"


@contextmanager
def report_scaffold(kind: str, scenario: str, variant: str, provenance: Provenance | None,
                    *, subject: str, keywords: str) -> Iterator[ReportBuilder]:
    """The one page scaffold of every result report (plan, run, rendezvous plan and run):
    the report style, the builder with its title ``mpc-docking KIND report: SCENARIO
    (VARIANT)`` and the footer of :func:`report_footer` on every page; the caller adds page
    1 (:meth:`ReportBuilder.key_results_page`), its sections and the appendix
    (:func:`scenario_page`, its settings, :func:`checks_page`)."""
    with style_context():
        yield ReportBuilder(f"mpc-docking {kind} report: {scenario} ({variant})",
                            footer=report_footer(kind, scenario, variant, provenance),
                            subject=subject, keywords=keywords)


SCENARIO_INTRO = ("Every field of the scenario as loaded and validated (quaternions "
                  "normalized); units from the field-name suffixes.")
CHECK_COLUMNS = (Column("quantity", 0.40), Column("value", 0.25), Column("requirement", 0.25),
                 Column("result", 0.10))
"""Columns of every report's checks table (A.3)."""


def scenario_page(b: ReportBuilder, scenario: Scenario, note: str = "",
                  overrides: Sequence[RowLike] = ()) -> None:
    """Appendix A.1 of every report: ``overrides`` (the command line's options, first) and
    every field of the scenario, with :data:`SCENARIO_INTRO` and ``note``."""
    b.table_page("A.1 Scenario parameters", PARAMETER_COLUMNS,
                 [*overrides, *scenario_rows(scenario)],
                 intro=f"{SCENARIO_INTRO} {note}".strip())


def checks_page(b: ReportBuilder, title: str, rows: Sequence[RowLike], *, intro: str,
                note: str = "") -> None:
    """Appendix A.3 of every report: each check's value against its requirement."""
    b.table_page(title, CHECK_COLUMNS, rows, intro=intro, note=note)


def provenance_rows(prov: Provenance | None = None) -> list[tuple[str, str]]:
    """Cover facts: package version, git commit, Python and dependency versions."""
    p = prov or collect_provenance()
    return [("mpc_docking", f"{p.package_version} (git {p.git_commit})"),
            ("Python", p.python),
            ("Dependencies", ", ".join(f"{n} {v}" for n, v in p.dependencies))]




# --------------------------------------------------------------------------------------
# helpers shared by the reports

STYLE_NOTE = "Line styles as in the paper: {a} dashed, {b} dash-dotted, {c} solid."
"""Caption sentence for component plots (format with the names of the three components)."""


def legend_above(ax: Axes, ncols: int = 3) -> None:
    """A frameless legend just above the top right of ``ax`` (outside the data)."""
    ax.legend(ncols=ncols, loc="lower right", bbox_to_anchor=(1.0, 1.0), fontsize=8,
              frameon=False, borderaxespad=0.1)


def fixed_layout(fig: Figure, *, left_in: float = 0.85, right_in: float = 0.15,
                 bottom_in: float = 0.5, top_in: float = 0.4, hspace_in: float = 0.42) -> None:
    """A fixed layout for a column of axes (``fig.subplots(n, 1, sharex=True)``): margins
    and the gap between axes in inches, room for the tick labels and y label on the left,
    the x label below and a :func:`legend_above` or a small title above every axes.

    Instead of matplotlib's constrained layout, which measures every tick label of every
    axes before drawing them (measured: a quarter of drawing the run report's figures); the
    margins hold the widest labels the report figures have (``-1e-06`` and a 10 pt label).
    """
    axes = [ax for ax in fig.axes if ax.get_subplotspec() is not None]
    if not axes:
        return
    spec = axes[0].get_subplotspec()
    assert spec is not None
    rows = spec.get_gridspec().nrows
    w, h = (float(v) for v in fig.get_size_inches())
    fig.set_layout_engine("none")
    ax_h = (h - top_in - bottom_in - (rows - 1) * hspace_in) / rows
    fig.subplots_adjust(left=left_in / w, right=1.0 - right_in / w, bottom=bottom_in / h,
                        top=1.0 - top_in / h, hspace=hspace_in / ax_h)


def cli_overrides(extra: Mapping[str, Any], scenario: Scenario, *,
                  t_dock_s: float | None = None,
                  fixed_tf_s: float | None = None) -> tuple[dict[str, str], bool]:
    """The command-line options a job was given: summary.json's ``cli_overrides`` (newer
    jobs; ``True`` second), else what the files imply (``False``): a run's docking time
    ``t_dock_s`` that is not the scenario's (``tf_s``, else ``tf_max_s``), or a plan's fixed
    final time ``fixed_tf_s`` where the scenario leaves tf free, was given with ``--tf``."""
    saved = extra.get("cli_overrides")
    if isinstance(saved, Mapping):  # paths (--out) as display_path shows them: no temp dirs
        return {str(k): display_path(v) if k == "out" else format_value(v)
                for k, v in saved.items()}, True
    out: dict[str, str] = {}
    m = scenario.maneuver
    default = m.tf_s if m.tf_s is not None else m.tf_max_s
    if fixed_tf_s is not None and (m.tf_s is None or abs(fixed_tf_s - m.tf_s) > 1e-9):
        t_dock_s, default = fixed_tf_s, float("nan")
    if t_dock_s is not None and not abs(float(t_dock_s) - float(default)) <= 1e-9:
        out["tf"] = (f"{float(t_dock_s):g} s (inferred: the scenario's tf_s is "
                     f"{format_value(m.tf_s)}{' (free)' if m.tf_s is None else ''})")
    return out, False


def command_line(verb: str, scenario_file: str, options: Mapping[str, Any]) -> str:
    """A runnable ``mpc-docking`` command (shell-quoted: an empty ``--compare`` reads
    ``--compare ''``, not ``--compare ,``): a flag given as ``True`` alone, ``False`` left
    out, a list joined by commas, paths as :func:`display_path` shows them."""
    import shlex

    words = ["mpc-docking", verb, display_path(scenario_file)]
    for key, value in options.items():
        flag = "--" + key.replace("_", "-")
        if isinstance(value, bool):
            words += [flag] if value else []
            continue
        if isinstance(value, tuple | list):
            value = ",".join(str(v) for v in value)
        elif key == "out":
            value = display_path(str(value))
        words += [flag, shlex.quote(format_value(value) if isinstance(value, float)
                                    else str(value))]
    return " ".join(words)


def cli_override_text(extra: Mapping[str, Any], scenario: Scenario, *,
                      t_dock_s: float | None = None, fixed_tf_s: float | None = None,
                      verb: str | None = None, scenario_file: str | None = None) -> str:
    """One line for page 1: the runnable command (``mpc-docking plan scenarios/x.toml --tf
    420``) when summary.json recorded the options and ``verb`` is given, else the options
    (``--tf 420, --mode synchronized``) or what could be inferred."""
    import shlex

    saved_raw = extra.get("cli_overrides")
    if verb is not None and isinstance(saved_raw, Mapping):
        source = str(scenario_file or extra.get("scenario_file") or scenario.source
                     or "SCENARIO")
        return command_line(verb, source, saved_raw)
    opts, saved = cli_overrides(extra, scenario, t_dock_s=t_dock_s, fixed_tf_s=fixed_tf_s)
    # a value in words (an inferred tf) is shown as is, a plain value shell-quoted
    text = ", ".join(f"--{k.replace('_', '-')} {v if '(' in v else shlex.quote(v)}"
                     for k, v in opts.items()) or "no options"
    return text if saved else f"{text} (not recorded by this job's version; inferred)"



def cli_override_rows(extra: Mapping[str, Any], scenario: Scenario, *,
                      t_dock_s: float | None = None,
                      fixed_tf_s: float | None = None) -> list[RowLike]:
    """Parameter-table rows of :func:`cli_overrides` under a group heading."""
    opts, saved = cli_overrides(extra, scenario, t_dock_s=t_dock_s, fixed_tf_s=fixed_tf_s)
    rows: list[RowLike] = [Group("command-line options" + (" (summary.json cli_overrides)"
                                                           if saved else " (inferred)"))]
    rows += [[f"--{k.replace('_', '-')}", v, "—", "Overrides the scenario file."]
             for k, v in opts.items()]
    if not opts:
        rows.append(["(none)", "—", "—", "The scenario file's values were used."])
    return rows


def display_path(path: str | Path) -> str:
    """A path as a report may print it: relative paths as given (``scenarios/x.toml``);
    absolute ones (a temporary result or scenario directory) by their file name only."""
    p = Path(str(path))
    return p.name if p.is_absolute() else str(path)


def require_file(path: Path, job: str) -> Path:
    """``path`` if it is a file, else a :class:`FileNotFoundError` naming the job's output."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing; is {path.parent} the output directory of "
                                f"`mpc-docking {job}`?")
    return path


def report_date(extra: Mapping[str, Any], summary_path: Path | None) -> str:
    """The report date: ``created_utc`` of the summary, else its modification time (UTC).

    Either way the same files give the same report.
    """
    if "created_utc" in extra:
        return str(extra["created_utc"])
    if summary_path is None:
        return "unknown"
    mtime = datetime.fromtimestamp(summary_path.stat().st_mtime, tz=UTC)
    return mtime.strftime("%Y-%m-%d %H:%M:%S UTC") + " (summary.json modified)"


def settings_rows(saved: Mapping[str, Any], cls: type | None,
                  prefix: str = "") -> list[list[CellLike]]:
    """Rows ``[name, value, unit, description]`` of settings saved as a dict (``asdict``).

    Descriptions and the row order come from the settings dataclass ``cls``; keys it does
    not know follow, with an empty description (a newer job).  Nested dicts are
    flattened under ``prefix.key``.
    """
    docs = field_docs(cls) if cls is not None else {}
    order = [f.name for f in fields(cls)] if cls is not None and is_dataclass(cls) else []
    keys = [k for k in order if k in saved] + [k for k in saved if k not in order]
    rows: list[list[CellLike]] = []
    for key in keys:
        value = saved[key]
        name = f"{prefix}.{key}" if prefix else key
        if isinstance(value, Mapping):  # a nested settings object (no class to document it)
            rows += settings_rows(value, None, name)
            continue
        shown = tuple(value) if isinstance(value, list) else value
        rows.append([name, format_value(shown), unit_of(key) or "—", docs.get(key, "")])
    return rows


_SIX_DOF_ONLY = ("capture.attitude_tol_deg", "capture.rate_tol_degps", "attitude_frame",
                 "servicer.max_torque_Nm", "servicer.body", "target.body", "maneuver.mu_tf",
                 "maneuver.mu_v", "maneuver.mu_m")
"""Scenario fields that mean nothing to a 3-DOF (translation-only) scenario."""
_PAPER_NOTE = re.compile(r"\s*\((?:Michael et al\.|the paper)[^)]*\)")


def scenario_rows(sc: Scenario) -> list[RowLike]:
    """Every field of a scenario, grouped by section, with the derived keep-out and mean
    motion.  A 3-DOF scenario drops the 6-DOF fields (the port-alignment and rate capture
    tolerances, in deg), the descriptions' 6-DOF paper values ("Michael et al.: 7 071
    000"), and states what its thrust bound stands for: the paper's acceleration bound
    ``F / M`` (m/s², the scenarios give a unit mass)."""
    docs = field_docs(Scenario)
    three = sc.dof == 3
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
    if three:
        kept: list[RowLike] = []
        for row in rows:
            if isinstance(row, list) and row and row[0] in _SIX_DOF_ONLY:
                continue
            if isinstance(row, list) and len(row) == 4 and isinstance(row[3], str):
                row = [*row[:3], _PAPER_NOTE.sub("", row[3])]
            if isinstance(row, list) and row and row[0] == "servicer.max_thrust_N":
                u_max = float(np.max(sc.servicer.max_thrust_N)) / sc.servicer.mass_kg
                kept += [[row[0], row[1], "N", "Per-axis thrust bound F."],
                         ["  = acceleration bound u_max", format_value(u_max), "m/s²",
                          "F / M: the paper's per-axis control-acceleration bound."]]
                continue
            kept.append(row)
        rows = kept
    rows += [Group("derived"),
             ["orbit.mean_motion_radps", format_value(sc.orbit.mean_motion_radps), "rad/s",
              "Mean motion n = sqrt(GM / a^3)."],
             ["keepout_radius_m", format_value(sc.keepout_radius_m), "m",
              "Keep-out distance ||rho|| >= r_S + r_T."]]
    return rows
