"""The one array layout the compiled kernels are compiled for.

The numba kernels of the models, the optimization and the docking conditions are compiled
for writable, aligned, C-contiguous float64 arrays.  Any other layout (a read-only array, a
strided view) would compile a second machine-code version in the middle of a run
(measured: 10 s in the first campaign run of each worker), so their callers pass the
arrays through :func:`as_kernel_array`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def as_kernel_array(a: Any, shape: tuple[int, ...]) -> FloatArray:
    """``a`` as a writable, aligned, C-contiguous float64 array of ``shape`` (-1 allowed):
    ``a`` itself (reshaped) when it has that layout already, else a copy.  (The same as
    ``np.require(..., ("C", "W", "A"))``, without its cost on the common case: 0.6 us against
    2 us per call, about 40 calls per control step.)"""
    arr: FloatArray = np.asarray(a, dtype=np.float64).reshape(shape)
    flags = arr.flags
    if flags.c_contiguous and flags.writeable and flags.aligned:
        return arr
    return np.array(arr, dtype=np.float64, order="C")
