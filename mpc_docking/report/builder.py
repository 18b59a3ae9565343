"""The page machinery of every report: :class:`ReportBuilder`.

It collects A4 pages and renders ONE PDF, deterministically (fixed metadata, no dates) and
atomically (:meth:`ReportBuilder.write`: rendered into memory, then
:func:`~mpc_docking.util.io.atomic_write_bytes`).  Page helpers:

* :meth:`~ReportBuilder.key_results_page`, page 1 of every report: the status with its
  reason (coloured by :func:`~mpc_docking.report.tables.status_state`), the key-results box
  -- rows of :class:`~mpc_docking.report.tables.KeyResult` ``(label, value, tolerance /
  reference, state, reason)`` with ``state`` one of ``ok | warn | fail | info |
  not_required`` (unmet rows red, cautions amber, a criterion the mode does not require
  shown as "not required", never as a pass) -- short notes, a few facts and the contents;
* :meth:`~ReportBuilder.cover_page` (title, verdict, facts, table of contents);
* :meth:`~ReportBuilder.table_page` (rows of :class:`~mpc_docking.report.tables.Column`\\ s,
  wrapped to the column width and split across pages when long);
* :meth:`~ReportBuilder.figure_page` (any matplotlib :class:`~matplotlib.figure.Figure`,
  scaled to the page, with a caption); :meth:`~ReportBuilder.text_page`.

Every section is an entry of the PDF outline (bookmarks); sections named ``A.1 ...`` are
nested under "Appendix".  The pieces are apart: the style and the text set on a page in
:mod:`~mpc_docking.report.style`, the table vocabulary in :mod:`~mpc_docking.report.tables`,
the parameter tables in :mod:`~mpc_docking.report.parameters`, the figure helpers in
:mod:`~mpc_docking.report.figures`, the PDF file (parallel drawing, joining, outline) in
:mod:`~mpc_docking.report.pdf`, and the frame of the result reports (provenance, footer,
scaffold, appendix pages, command line) in :mod:`~mpc_docking.report.scaffold`.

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

import io
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from matplotlib.artist import Artist
from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.figure import Figure
from matplotlib.layout_engine import ConstrainedLayoutEngine, TightLayoutEngine
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

from mpc_docking._version import __version__
from mpc_docking.report.figures import fixed_texts, place_fixed_layout, plain_log_ticks
from mpc_docking.report.pdf import (
    RENDER_PARTS,
    join_parts,
    render_groups,
    render_workers,
    with_outline,
)
from mpc_docking.report.style import (
    STYLE,
    PageText,
    ReportStyle,
    core_text,
    style_context,
    wrap_text,
)
from mpc_docking.report.tables import (
    Cell,
    Column,
    Group,
    KeyResult,
    KeyResultLike,
    RowLike,
    state_cell,
    status_state,
)
from mpc_docking.util.io import atomic_write_bytes

__all__ = ["ReportBuilder"]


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
        plain_log_ticks(fig)
        if st.core_fonts:  # labels, titles, legends: in the core fonts' repertoire
            for artist in fixed_texts(fig):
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
        elif place_fixed_layout(fig, ((W - w) / 2, H - y - h, w, h)):
            pass  # its margins in inches of the page: the labels keep their room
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
            entries, size, ncols = self._contents_layout(index, self._content_bottom_in - cy)
            per_col = -(-len(entries) // ncols)
            col_w = self._content_width_in / ncols
            for j, (name, number) in enumerate(entries):
                x0 = st.margin_in[0] + (j // per_col) * col_w
                yj = cy + (j % per_col) * self._line_in(size)
                added.append(self._text(fig, x0 + 0.1, yj, name, size=size))
                added.append(self._text(fig, x0 + col_w - 0.15 * (ncols - 1), yj, str(number),
                                        size=size, ha="right"))
        return added

    def _contents_layout(self, index: int, room_in: float,
                         ) -> tuple[list[tuple[str, int]], float, int]:
        """The contents that fit in ``room_in`` inches below page ``index``'s last box:
        every section in one column, or two in the small size; if even that does not fit,
        one entry per group of numbered sections ("Sections 4.1-4.8", "Appendix A.1-A.3"),
        in two columns (the PDF outline keeps every section)."""
        st = self.style
        entries = [(n, k) for n, k in self._sections if k != index + 1]
        if len(entries) * self._line_in(st.body_pt) <= room_in:
            return entries, st.body_pt, 1
        if -(-len(entries) // 2) * self._line_in(st.small_pt) <= room_in:
            return entries, st.small_pt, 2
        groups: dict[str, list[tuple[str, int]]] = {}
        for name, number in entries:
            groups.setdefault(name.split(" ", 1)[0].split(".", 1)[0], []).append((name, number))
        top: list[tuple[str, int]] = []
        for head, items in groups.items():
            first, last = (n.split(" ", 1)[0] for n in (items[0][0], items[-1][0]))
            if len(items) == 1 and "." not in first:
                top.append(items[0])
            else:
                word = "Appendix" if head == "A" else "Sections"
                top.append((f"{word} {first}" + (f"-{last}" if last != first else ""),
                            items[0][1]))
        return top, st.small_pt, 2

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

        The pages are drawn in :data:`~mpc_docking.report.pdf.RENDER_PARTS` interleaved
        groups (every other page), each into its own PDF, then joined: with
        :func:`~mpc_docking.report.pdf.render_workers` > 1 the groups are drawn by forked
        processes at once (drawing the text is most of a report's cost), else one after the
        other -- the bytes are the same either way.  A second call without new pages returns
        the first result (the layout engines are not re-run, which could move
        a 3-D view by a rounding error).
        """
        if not self._pages:
            raise ValueError("the report has no pages")
        if self._rendered is not None and self._rendered[0] == len(self._pages):
            return self._rendered[1]
        n = len(self._pages)
        parts_n = min(RENDER_PARTS, n)
        groups = [list(range(k, n, parts_n)) for k in range(parts_n)]
        parts = render_groups(self._render_pages, groups, parallel=render_workers() > 1)
        order = sorted((page, (k, j)) for k, g in enumerate(groups) for j, page in enumerate(g))
        pdf = join_parts(parts, [kj for _page, kj in order], self._metadata())
        self._rendered = (n, with_outline(pdf, self._sections))
        return self._rendered[1]

    def write(self, path: Path) -> Path:
        """Render, then write atomically: on any error no (partial) file is left at ``path``."""
        return atomic_write_bytes(path, self.render())
