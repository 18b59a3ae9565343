"""Keeping the garbage collector off a flight's hot loop."""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterator


@contextlib.contextmanager
def steady_collector() -> Iterator[None]:
    """Keep the garbage collector's full collections off the objects alive when a flight
    starts (:func:`gc.freeze`; unfrozen when it ends, so nothing is kept beyond it).

    The modules a run imports (numba, scipy, cvxpy, matplotlib) hold about 200 000 objects,
    and a full collection scans them all: measured, a 0.13 s pause inside one control step
    whose median is 11 ms.  Frozen, a collection scans only what the flight made.  Left as
    it is when someone else froze the heap already (their freeze is theirs to undo).
    """
    if gc.get_freeze_count():
        yield
        return
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
