"""Parameter tables: the rows ``name | value | unit | description`` of settings dataclasses,
of settings saved as a dict, and of a scenario.

* :func:`dataclass_rows` (any settings dataclass; nested ones flattened),
  :func:`settings_rows` (the same for settings saved as a dict), :func:`scenario_rows`
  (every field of a scenario, grouped by section), in :data:`PARAMETER_COLUMNS`;
* :func:`unit_of` (the unit from a field name's suffix), :func:`field_docs` (the
  descriptions, from the attribute docstrings), :func:`format_value`.
"""

from __future__ import annotations

import ast
import functools
import inspect
import itertools
import re
from collections.abc import Mapping
from dataclasses import fields, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mpc_docking.report.tables import CellLike, Column, Group, RowLike
from mpc_docking.scenario import Scenario

__all__ = [
    "CLI_UNITS",
    "PARAMETER_COLUMNS",
    "UNIT_OVERRIDES",
    "dataclass_rows",
    "field_docs",
    "format_value",
    "scenario_rows",
    "settings_rows",
    "unit_of",
]

_UNIT_SUFFIXES = {
    "m3ps2": "m³/s²", "kgm2": "kg m²", "radps": "rad/s", "degps": "deg/s", "mps": "m/s",
    "Nm": "N m", "Ns": "N s", "kg": "kg", "N": "N", "m": "m", "s": "s", "rad": "rad",
    "deg": "deg", "pct": "%",
}
UNIT_OVERRIDES = {"mu_tf": "1/s", "mu_v": "1/(N² s)", "mu_m": "1/(N² m² s)"}
"""Fields whose name has no unit suffix (``mu_m`` would otherwise read as metres)."""
CLI_UNITS = {"tf": "s", "corridor": "deg, s"}
"""Units of the command-line options that take a quantity (``--tf SECONDS``, ``--corridor
DEG[,SECONDS]``); the others are names, flags, counts or paths."""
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


_SIX_DOF_ONLY = ("capture.attitude_tol_deg", "capture.rate_tol_degps", "capture.roll_tol_deg",
                 "capture.roll_offset_deg", "attitude_frame",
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
    # the unset split tolerances are the whole ones (the capture table lists each criterion
    # with the tolerance it was judged by)
    split = {f"capture.{k}" for k in ("axial_tol_m", "lateral_tol_m", "closing_tol_mps",
                                      "lateral_velocity_tol_mps")
             if getattr(sc.capture, k) is None}
    rows = [r for r in rows if not (isinstance(r, list) and r and r[0] in split)]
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
