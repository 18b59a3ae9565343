"""Atomic file output: a file is either fully written or left as it was.

Every writer here renders its content into memory first, then writes it to a temporary file
in the destination's directory, flushes and ``fsync``\\ s it, and moves it over the
destination with :func:`os.replace` (atomic on POSIX and Windows within one file system).
If anything fails, the temporary file is removed and the destination is untouched, so an
error never leaves a half-written file behind.  Missing parent directories are created.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mpc_docking.errors import MpcDockingError

if TYPE_CHECKING:
    import pyarrow as pa
    from matplotlib.figure import Figure

__all__ = [
    "LOG_COLUMNS",
    "OutputPathError",
    "atomic_savefig",
    "atomic_savez",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_output_dir",
    "log_columns",
    "log_table",
    "read_log_parquet",
    "read_run_log",
    "table_to_log",
    "write_json",
    "write_log_parquet",
]


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_NEW_FILE_MODE = 0o666 & ~_current_umask()
"""Permissions of a newly created file (as ``open`` would give), read once at import."""


def _fsync_directory(directory: Path) -> None:
    """Make the rename durable (POSIX); a no-op where directories cannot be opened."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        with contextlib.suppress(OSError):
            os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically and return the path.

    The file keeps the permissions of the file it replaces, or gets the default
    ``0o666 & ~umask`` when new.

    Raises
    ------
    OSError
        If the directory cannot be created or the file cannot be written; ``path`` is then
        unchanged and no temporary file remains.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    try:
        mode = target.stat().st_mode & 0o7777
    except FileNotFoundError:
        mode = _NEW_FILE_MODE
    fd, tmp_name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_directory(target.parent)
    return target


def atomic_write_text(path: str | Path, text: str, *, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (newlines written as given)."""
    return atomic_write_bytes(path, text.encode(encoding))


def atomic_savez(path: str | Path, **arrays: ArrayLike) -> Path:
    """Save arrays to an uncompressed ``.npz`` archive at exactly ``path``, atomically.

    Unlike :func:`numpy.savez`, no ``.npz`` suffix is appended.  Object arrays are refused
    (``allow_pickle=False`` on reading must work).
    """
    buf = io.BytesIO()
    np.savez(buf, allow_pickle=False, **{k: np.asarray(v) for k, v in arrays.items()})
    return atomic_write_bytes(path, buf.getvalue())


def atomic_savefig(fig: Figure, path: str | Path, *, dpi: float = 150.0) -> Path:
    """Render a matplotlib figure and save it atomically.

    The format is taken from the suffix of ``path`` (``.png``, ``.pdf``, ``.svg``, ...).
    The figure is rendered into memory first, so a rendering error writes nothing.
    """
    target = Path(path)
    fmt = target.suffix.lstrip(".").lower()
    if not fmt:
        raise ValueError(f"{target}: cannot infer the figure format without a suffix")
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=dpi)
    return atomic_write_bytes(target, buf.getvalue())


def _json_default(obj: object) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"object of type {type(obj).__name__} is not JSON serializable")


def write_json(path: str | Path, obj: object) -> Path:
    """Write ``obj`` as JSON (sorted keys, indent 2, trailing newline), atomically.

    numpy arrays and scalars and :class:`~pathlib.Path` objects are converted.  NaN and
    infinities are refused (:class:`ValueError`): they are not JSON.
    """
    text = json.dumps(obj, sort_keys=True, indent=2, allow_nan=False, default=_json_default)
    return atomic_write_text(path, text + "\n")


# --------------------------------------------------------------------------------------
# output directories


class OutputPathError(MpcDockingError):
    """An output directory cannot be used (it is a file, not writable, a virtual file system)."""


VIRTUAL_ROOTS = (Path("/proc"), Path("/sys"), Path("/dev"))
"""Kernel file systems no result is ever written under."""


ResultKind = Literal["plan", "run", "rendezvous plan", "rendezvous run", "campaign",
                     "solver study"]


def result_kind(directory: str | Path) -> str | None:
    """What a result directory holds, by its files: ``campaign`` (campaign.json), ``solver
    study`` (comparison.json), ``rendezvous plan``/``rendezvous run`` (summary.json's
    kind), ``plan`` (trajectory.npz), ``run`` (a run log), ``plan and run`` (both: a mixed
    directory), or None (none of them)."""
    d = Path(directory)
    if not d.is_dir():
        return None
    if (d / "campaign.json").is_file():
        return "campaign"
    if (d / "comparison.json").is_file():
        return "solver study"
    try:
        kind = json.loads((d / "summary.json").read_text(encoding="utf-8")).get("kind")
    except (OSError, ValueError, AttributeError):
        kind = None
    if kind in ("rendezvous_plan", "rendezvous_run"):
        return str(kind).replace("_", " ")
    plan = (d / "trajectory.npz").is_file()
    run = (d / "log.parquet").is_file() or (d / "log.npz").is_file()
    return "plan and run" if plan and run else "plan" if plan else "run" if run else None


def check_output_dir(path: str | Path, kind: ResultKind | None = None) -> Path:
    """Check, before any work, that results can be written to the directory ``path``.

    Nothing is created: the nearest existing ancestor must be a writable directory (probed
    with an anonymous temporary file that is never linked), and ``path`` itself, if it
    exists, a directory -- with ``kind``, one holding no other kind of result
    (:func:`result_kind`: a run written over a plan's files left a directory neither report
    could read).  Returns ``path``.

    Raises
    ------
    OutputPathError
        Naming the path and the problem (an existing file, a non-directory ancestor, not
        writable, under /proc, /sys or /dev, another kind of result).
    """
    target = Path(path)
    absolute = Path(os.path.abspath(target))
    for root in VIRTUAL_ROOTS:
        if absolute == root or root in absolute.parents:
            raise OutputPathError(f"--out {target}: under {root}, a kernel file system; "
                                  "choose a directory on disk")
    if target.exists() and not target.is_dir():
        raise OutputPathError(f"--out {target}: exists and is not a directory")
    held = result_kind(target) if kind is not None else None
    if held is not None and held != kind:
        raise OutputPathError(f"--out {target}: holds a {held}'s results; a {kind} written "
                              "there would mix them: choose another directory or empty it")
    ancestor = absolute
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputPathError(f"--out {target}: {ancestor} is a file, not a directory")
    try:
        with tempfile.TemporaryFile(dir=ancestor):
            pass
    except OSError as exc:
        raise OutputPathError(f"--out {target}: cannot write in {ancestor} "
                              f"({exc.strerror or exc})") from None
    return target


# --------------------------------------------------------------------------------------
# run logs as Parquet


_XYZ = ("x", "y", "z")


def _vec(prefix: str, frame: str, unit: str) -> tuple[str, ...]:
    return tuple(f"{prefix}_{c}_{frame}_{unit}" for c in _XYZ)


def _attitude(who: str) -> tuple[str, ...]:
    return (*(f"{who}_w{i}_body_radps" for i in (1, 2, 3)),
            *(f"{who}_q{c}_body_to_inertial" for c in ("i", "j", "k", "l")))


LOG_COLUMNS: dict[str, tuple[str, ...]] = {
    "t": ("t_s",),
    "rho": _vec("rho", "lvlh", "m"),
    "rho_dot": _vec("rho_dot", "lvlh", "mps"),
    "rho_est": _vec("rho_est", "lvlh", "m"),
    "rho_dot_est": _vec("rho_dot_est", "lvlh", "mps"),
    "force_lvlh_cmd": _vec("force_cmd", "lvlh", "N"),
    "force_body": _vec("force", "body", "N"),
    "torque_body_cmd": _vec("torque_cmd", "body", "Nm"),
    "torque_body": _vec("torque", "body", "Nm"),
    "clipped": ("clipped",),
    "status": ("status",),
    "reason": ("reason",),
    "scp_iterations": ("scp_iterations",),
    "solve_time_s": ("solve_time_s",),
    "step_time_s": ("step_time_s",),
    "t_dock": ("t_dock_s",),
    "terminal_slack": (*_vec("terminal_slack_pos", "lvlh", "m"),
                       *_vec("terminal_slack_vel", "lvlh", "mps"),
                       *_vec("terminal_slack_att", "body", "rad"),
                       *_vec("terminal_slack_rate", "lvlh", "radps")),
    "keepout_slack_m": ("keepout_slack_m",),
    "separation_margin_m": ("separation_margin_m",),
    "thrust_utilisation": _vec("thrust_utilisation", "body", "1"),
    "docking_position_error": _vec("docking_position_error", "lvlh", "m"),
    "docking_velocity_error": _vec("docking_velocity_error", "lvlh", "mps"),
    "attitude_error_deg": ("attitude_error_deg",),
    "rate_error_degps": ("rate_error_degps",),
    "roll_error_deg": ("roll_error_deg",),
    "xa_servicer": _attitude("servicer"),
    "xa_target": _attitude("target"),
    "corridor_margin_deg": ("corridor_margin_deg",),
    "corridor_slack_m": ("corridor_slack_m",),
    # navigation = "filter" (mpc_docking.sim.flight.navigation): estimate minus truth at the
    # step's start (the estimate's time) and the filter's 3-sigma
    "rho_err_est": _vec("rho_est_err", "lvlh", "m"),
    "rho_3sigma": _vec("rho_est_3sigma", "lvlh", "m"),
    "rho_dot_err_est": _vec("rho_dot_est_err", "lvlh", "mps"),
    "rho_dot_3sigma": _vec("rho_dot_est_3sigma", "lvlh", "mps"),
    "target_attitude_err_est": _vec("target_att_est_err", "body", "rad"),
    "target_attitude_3sigma": _vec("target_att_est_3sigma", "body", "rad"),
    "target_rate_err_est": _vec("target_rate_est_err", "body", "radps"),
    "target_rate_3sigma": _vec("target_rate_est_3sigma", "body", "radps"),
    "inertia_ratios_est": ("inertia_ratio_J2_J1_est_1", "inertia_ratio_J3_J1_est_1"),
    "log_inertia_ratios_err_est": ("log_ratio_J2_J1_est_err_1", "log_ratio_J3_J1_est_err_1"),
    "log_inertia_ratios_3sigma": ("log_ratio_J2_J1_est_3sigma_1",
                                  "log_ratio_J3_J1_est_3sigma_1"),
    "nees_translation": ("nees_translation_1",),
    "nees_attitude": ("nees_attitude_1",),
    "keepout_margin_m": ("keepout_margin_m",),
    # the dof-3 rendezvous run (run_rendezvous_closed_loop)
    "dt": ("dt_s",),
    "accel_lvlh": _vec("accel", "lvlh", "mps2"),
    "t_final": ("t_final_s",),
    "position_error_m": ("position_error_m",),
    "velocity_error_mps": ("velocity_error_mps",),
    "horizon_real_intervals": ("horizon_real_intervals",),
}
"""Parquet column names of the known run-log keys of
:func:`~mpc_docking.sim.flight.manager.run_closed_loop` and of the dof-3
:func:`~mpc_docking.sim.rendezvous_loop.run_rendezvous_closed_loop`: the unit is the last part of
every name (``_m``, ``_mps``, ``_N``, ``_Nm``, ``_s``, ``_radps``, ``_deg``, ``_degps``; ``_1`` for
a dimensionless ratio; the quaternion ``_body_to_inertial``, scalar last), the frame before it
(``_lvlh``, ``_body``); vector keys are flattened to one column per component (``terminal_slack``
has 6 columns in point mode -- position, velocity -- and 12 in synchronized mode, with the port
axis and the angular velocity)."""

_SCHEMA_KEY = b"mpc_docking.log_columns"
"""Parquet schema metadata: JSON ``{key: {"columns": [...], "shape": [...]}}`` mapping the
table back to the in-memory log."""


def log_columns(key: str, trailing_shape: tuple[int, ...]) -> tuple[str, ...]:
    """Column names of log key ``key`` whose rows have shape ``trailing_shape``.

    A known key (:data:`LOG_COLUMNS`) gets its unit-bearing names (the first
    ``prod(trailing_shape)`` of them); any other key keeps its own name, suffixed
    ``_0``, ``_1``, ... per flattened component.
    """
    size = int(np.prod(trailing_shape)) if trailing_shape else 1
    known = LOG_COLUMNS.get(key)
    if known is not None and len(known) >= size and (size > 1) == (len(known) > 1):
        return known[:size]
    if not trailing_shape:
        return (key,)
    return tuple(f"{key}_{i}" for i in range(size))


def log_table(log: dict[str, Any]) -> pa.Table:
    """The per-step run log (``{key: array of rows}``) as a flat :class:`pyarrow.Table`.

    One column per scalar key or vector component (:func:`log_columns`); the schema's
    metadata maps the columns back to the keys (:func:`table_to_log`).

    Raises
    ------
    ValueError
        If the keys' row counts differ or two keys would give the same column.
    """
    import pyarrow as pa

    columns: dict[str, Any] = {}
    meta: dict[str, dict[str, Any]] = {}
    rows: int | None = None
    for key, value in log.items():
        arr = np.asarray(value)
        if arr.ndim == 0:
            raise ValueError(f"log key {key!r} is a scalar, not a column")
        if rows is not None and arr.shape[0] != rows:
            raise ValueError(f"log key {key!r} has {arr.shape[0]} rows, not {rows}")
        rows = arr.shape[0]
        names = log_columns(key, arr.shape[1:])
        flat = arr.reshape(arr.shape[0], len(names))
        for i, name in enumerate(names):
            if name in columns:
                raise ValueError(f"log column {name!r} (from {key!r}) is given twice")
            col = flat[:, i]
            columns[name] = (pa.array(col.tolist(), type=pa.string()) if col.dtype.kind == "U"
                             else pa.array(col))
        meta[key] = {"columns": list(names), "shape": list(arr.shape[1:])}
    table = pa.table(columns)
    return table.replace_schema_metadata({_SCHEMA_KEY: json.dumps(meta).encode()})


def table_to_log(table: pa.Table) -> dict[str, NDArray[Any]]:
    """The in-memory log of a table written by :func:`log_table` (keys and row shapes).

    A table without the mapping (written elsewhere) gives one array per column.
    """
    raw = (table.schema.metadata or {}).get(_SCHEMA_KEY)
    data = {name: table.column(name).to_numpy(zero_copy_only=False)
            for name in table.column_names}
    out: dict[str, NDArray[Any]] = {}

    def as_array(col: NDArray[Any]) -> NDArray[Any]:
        if col.dtype == object:
            return np.array([str(v) for v in col], dtype=str)
        return np.asarray(col)

    if raw is None:
        return {name: as_array(col) for name, col in data.items()}
    meta = json.loads(raw)
    for key, spec in meta.items():
        cols = [as_array(data[name]) for name in spec["columns"]]
        shape = tuple(int(s) for s in spec["shape"])
        if not shape:
            out[key] = cols[0]
        else:
            out[key] = np.stack(cols, axis=1).reshape((table.num_rows, *shape))
    return out


def write_log_parquet(path: str | Path, log: dict[str, Any]) -> Path:
    """Write the per-step run log as Parquet at ``path``, atomically (:func:`log_table`).

    Readable by pandas (``pd.read_parquet``), polars, duckdb and pyarrow; the column names
    carry the units and frames (:data:`LOG_COLUMNS`).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    buf = pa.BufferOutputStream()
    pq.write_table(log_table(log), buf)
    return atomic_write_bytes(path, buf.getvalue().to_pybytes())


def read_log_parquet(path: str | Path) -> dict[str, NDArray[Any]]:
    """Read a run log written by :func:`write_log_parquet` back into ``{key: array}``.

    Raises
    ------
    OSError
        If the file is missing or is not Parquet (pyarrow's error, an ``OSError``), or a
        ``ValueError`` / ``KeyError`` if its column mapping does not match its columns.
    """
    import pyarrow.parquet as pq

    return table_to_log(pq.read_table(path))


def read_run_log(result_dir: str | Path) -> dict[str, NDArray[Any]]:
    """The per-step log of a run directory: ``log.parquet``, else (older runs) ``log.npz``.

    Raises
    ------
    FileNotFoundError
        If the directory has neither file.
    OSError, ValueError, KeyError
        If the file is not a readable log (see :func:`read_log_parquet`; an npz that is
        not a zip archive or holds pickled data raises ``ValueError`` or ``OSError``).
    """
    d = Path(result_dir)
    if (d / "log.parquet").is_file():
        return read_log_parquet(d / "log.parquet")
    if (d / "log.npz").is_file():
        with np.load(d / "log.npz", allow_pickle=False) as npz:
            return {k: np.asarray(npz[k]) for k in npz.files}
    raise FileNotFoundError(f"{d / 'log.npz'}: missing, and no log.parquet either; is {d} the "
                            "output directory of `mpc-docking run`?")
