"""One BLAS thread for the optimizers' dense linear algebra.

The dense matrices of the successive convexification are small: the Gram matrices of the
second-order correction (:meth:`~mpc_docking.guidance.docking.DockingLinearizer.project_corrected`,
tens to a few hundred rows), the sensitivity chains (6 or 7 rows by ``3 N`` columns), the
interval matrices.  BLAS threads do not pay on them, and where the cores are shared they
cost: OpenBLAS's threads wait for each other at every call when another process holds a
core.  Measured on the 2-core development machine with a campaign running: the N = 210
fixed-tf plan of the paper's case took 4.6 s wall (1.8 s CPU) with OpenBLAS's default two
threads, 2.6 s (1.05 s CPU) with one, the same plan to the last bit.  The convex solvers
(Clarabel, OSQP) do not use BLAS, so they are not affected.

:func:`single_blas_thread` limits BLAS to one thread for a block or a function (a decorator
too) through ``threadpoolctl``, and does nothing if that is not installed.  Nested uses cost
nothing: only the outermost enters the limit (entering and leaving it took about 0.1 ms, per
SCP call, that is per control step; the closed loops now hold it for the whole flight).  The
limit is the process's, as BLAS's thread count is.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

_CONTROLLER: list[Any] = []
"""The ``threadpoolctl.ThreadpoolController`` (made once: it inspects the loaded libraries,
about 1 ms; entering its limit then costs about 20 us), or ``None`` without threadpoolctl."""


def _controller() -> Any:
    if not _CONTROLLER:
        try:
            from threadpoolctl import ThreadpoolController
        except ImportError:  # optional: without it BLAS keeps its own thread count
            _CONTROLLER.append(None)
        else:
            _CONTROLLER.append(ThreadpoolController())
    return _CONTROLLER[0]


_DEPTH = [0]
"""How many :func:`single_blas_thread` blocks are open (the limit is entered at 0 only)."""


@contextmanager
def single_blas_thread() -> Iterator[None]:
    """Run the block (or the decorated function) with BLAS limited to one thread (inside
    another such block: as it is)."""
    ctl = _controller()
    if ctl is None or _DEPTH[0] > 0:
        _DEPTH[0] += 1
        try:
            yield
        finally:
            _DEPTH[0] -= 1
        return
    with ctl.limit(limits=1, user_api="blas"):
        _DEPTH[0] += 1
        try:
            yield
        finally:
            _DEPTH[0] -= 1
