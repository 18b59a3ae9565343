"""Read-only copies of arrays, checked: what frozen result and state dataclasses hold."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def frozen_array(value: ArrayLike, shape: tuple[int, ...], name: str, *,
                 finite: bool = True) -> NDArray[np.float64]:
    """``value`` as a new read-only float array of ``shape``; :class:`ValueError` naming
    ``name`` for another shape or (``finite``) a NaN or an infinity."""
    arr = np.array(value, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if finite and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    arr.flags.writeable = False
    return arr
