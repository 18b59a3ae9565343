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
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "atomic_savefig",
    "atomic_savez",
    "atomic_write_bytes",
    "atomic_write_text",
    "write_json",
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
