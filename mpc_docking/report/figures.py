"""Helpers of every report's figures: the legend above an axes, a fixed layout for a column
of axes, plain log tick labels, the symmetric-log axis of a margin.

* :func:`legend_above`, :func:`fixed_layout`, :data:`STYLE_NOTE` (the caption sentence of
  component plots);
* :func:`signed_log_formatter`, :func:`plain_log_ticks` (``1e-05``, not mathtext),
  :func:`margin_linthresh`, :func:`symlog_margin_axis`;
* :func:`fixed_texts`: a figure's texts but its tick labels (what
  :meth:`~mpc_docking.report.builder.ReportBuilder.figure_page` spells in the core fonts).
"""

from __future__ import annotations

import weakref
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.text import Text
from matplotlib.ticker import Formatter
from numpy.typing import NDArray

__all__ = [
    "STYLE_NOTE",
    "fixed_layout",
    "fixed_texts",
    "legend_above",
    "margin_linthresh",
    "place_fixed_layout",
    "plain_log_ticks",
    "signed_log_formatter",
    "symlog_margin_axis",
]

FloatArray = NDArray[np.float64]

STYLE_NOTE = "Line styles as in the paper: {a} dashed, {b} dash-dotted, {c} solid."
"""Caption sentence for component plots (format with the names of the three components)."""


def legend_above(ax: Axes, ncols: int = 3) -> None:
    """A frameless legend just above the top right of ``ax`` (outside the data)."""
    ax.legend(ncols=ncols, loc="lower right", bbox_to_anchor=(1.0, 1.0), fontsize=8,
              frameon=False, borderaxespad=0.1)


@dataclass(frozen=True)
class FixedMargins:
    """The margins and gaps of a :func:`fixed_layout`, inches."""

    left_in: float
    right_in: float
    bottom_in: float
    top_in: float
    hspace_in: float
    wspace_in: float | None


_FIXED: weakref.WeakKeyDictionary[Figure, FixedMargins] = weakref.WeakKeyDictionary()
"""The fixed layout of each figure that has one (re-applied on the page, in its inches)."""


def fixed_layout(fig: Figure, *, left_in: float = 0.85, right_in: float = 0.15,
                 bottom_in: float = 0.5, top_in: float = 0.4, hspace_in: float = 0.42,
                 wspace_in: float | None = None) -> None:
    """A fixed layout for a column of axes (``fig.subplots(n, 1, sharex=True)``, or a grid
    with ``wspace_in``): margins and the gaps between axes in inches, room for the tick
    labels and y label on the left, the x label below and a :func:`legend_above` or a small
    title above every axes.

    Instead of matplotlib's constrained layout, which measures every tick label of every
    axes before drawing them (measured: a quarter of drawing the run report's figures); the
    margins hold the widest labels the report figures have (``-1e-06`` and a 10 pt label).
    The margins stay inches when a report page scales the figure (:func:`place_fixed_layout`):
    the labels keep their size, so scaled margins would let them overlap the next axes or
    the caption.
    """
    margins = FixedMargins(left_in, right_in, bottom_in, top_in, hspace_in, wspace_in)
    w, h = (float(v) for v in fig.get_size_inches())
    if _apply_fixed(fig, margins, (0.0, 0.0, w, h), (w, h)):
        _FIXED[fig] = margins


def _apply_fixed(fig: Figure, m: FixedMargins, rect_in: tuple[float, float, float, float],
                 size_in: tuple[float, float]) -> bool:
    """Lay the subplot grid of ``fig`` out with margins ``m`` inside ``rect_in`` (x0, y0
    from the bottom, width, height; inches of a figure of ``size_in``)."""
    axes = [ax for ax in fig.axes if ax.get_subplotspec() is not None]
    if not axes:
        return False
    spec = axes[0].get_subplotspec()
    assert spec is not None
    grid = spec.get_gridspec()
    rows, cols = grid.nrows, grid.ncols
    x0, y0, w, h = rect_in
    W, H = size_in
    fig.set_layout_engine("none")
    ax_h = (h - m.top_in - m.bottom_in - (rows - 1) * m.hspace_in) / rows
    extra: dict[str, float] = {}
    if m.wspace_in is not None:
        ax_w = (w - m.left_in - m.right_in - (cols - 1) * m.wspace_in) / cols
        extra["wspace"] = m.wspace_in / ax_w
    fig.subplots_adjust(left=(x0 + m.left_in) / W, right=(x0 + w - m.right_in) / W,
                        bottom=(y0 + m.bottom_in) / H, top=(y0 + h - m.top_in) / H,
                        hspace=m.hspace_in / ax_h, **extra)
    return True


def place_fixed_layout(fig: Figure, rect_in: tuple[float, float, float, float]) -> bool:
    """Re-apply the :func:`fixed_layout` of ``fig`` inside ``rect_in`` (x0, y0 from the
    bottom, width, height, inches of the figure as it is now, e.g. resized to a page), its
    margins in inches; False (nothing done) when it has none."""
    margins = _FIXED.get(fig)
    if margins is None:
        return False
    W, H = (float(v) for v in fig.get_size_inches())
    return _apply_fixed(fig, margins, rect_in, (W, H))


def fixed_texts(artist: Artist) -> Iterator[Text]:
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
        yield from fixed_texts(child)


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


def plain_log_ticks(fig: Figure) -> None:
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


def tol_line(ax: Axes, y: float, label: str | None = None) -> None:
    """A tolerance: dotted grey (the same in every report)."""
    ax.axhline(y, color="0.45", ls=":", lw=1.0, label=label)


def bound_line(ax: Axes, y: float, label: str | None = None) -> None:
    """A hard limit (bound, keep-out, control period): thin red."""
    ax.axhline(y, color="tab:red", ls="-", lw=0.8, label=label)
