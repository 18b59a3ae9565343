"""What the reports' tables are made of: columns, cells, group rows, and the states of the
checks and of page 1's key results.

* :class:`Column`, :class:`Cell` (colour, weight), :class:`Group` (a bold heading row);
  rows are :data:`RowLike`.
* :func:`check_cell` (PASS/FAIL marks); :data:`State` and :func:`state_cell`, the marks of
  the key results.
* :class:`KeyResult`: a row of page 1's key-results box ``(label, value, tolerance /
  reference, state, reason)``; :func:`status_state` colours a run's or plan's status.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from mpc_docking.report.style import STYLE, ReportStyle

__all__ = [
    "STATE_TEXT",
    "STATUS_STATE",
    "Cell",
    "CellLike",
    "Column",
    "Group",
    "KeyResult",
    "KeyResultLike",
    "RowLike",
    "State",
    "check_cell",
    "state_cell",
    "status_state",
]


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
