"""The reports' typography: page geometry, fonts, colours, and the text set on a page.

* :data:`STYLE` (:class:`ReportStyle`): page size (A4 portrait), margins, fonts, colours and
  matplotlib rcParams (the PDF core font Helvetica by default, :attr:`ReportStyle.core_fonts`;
  else TrueType embedded, ``pdf.fonttype = 42``), in one place; :func:`style_context`
  applies them -- create report figures inside it.
* :func:`core_text` (text in the core fonts' repertoire) and :func:`ensure_core_fonts`;
  glyph widths from the fonts' metrics.
* :func:`wrap_text`: greedy word wrap to a width, on measured glyph widths.
* :class:`PageText`: one line of the page's own text, drawn without a second layout pass.
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib
from matplotlib.artist import Artist
from matplotlib.font_manager import FontProperties
from matplotlib.textpath import TextToPath

RcParams = dict[Any, Any]
"""matplotlib rcParams by key (the keys are ``matplotlib.typing.RcKeyType`` from matplotlib
3.11, plain ``str`` in 3.10, which Basilisk's pins keep: both accept this)."""

__all__ = [
    "CORE_FAMILY",
    "MM",
    "STYLE",
    "PageText",
    "RcParams",
    "ReportStyle",
    "core_text",
    "ensure_core_fonts",
    "style_context",
    "wrap_text",
]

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
