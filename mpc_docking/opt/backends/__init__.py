"""Solver backends of the convex subproblem, in a registry.

One file per solver path, one lifecycle (:class:`~mpc_docking.opt.backends.base.Backend`):
``osqp``, ``clarabel`` and ``piqp`` (optional: PIQP installed) on the directly assembled
data, ``cvxpy:<solver>`` through cvxpy (the reference oracle; any solver cvxpy has).  Adding
a solver is one file and one entry in :data:`REGISTRY`.
"""

from __future__ import annotations

from collections.abc import Callable

from mpc_docking.opt.backends.base import Backend, BackendResult, check_accepts
from mpc_docking.opt.backends.clarabel import ClarabelBackend
from mpc_docking.opt.backends.cvxpy import CvxpyBackend
from mpc_docking.opt.backends.osqp import OsqpBackend
from mpc_docking.opt.backends.piqp import PiqpBackend

REGISTRY: dict[str, Callable[[], Backend]] = {
    "osqp": OsqpBackend,
    "clarabel": ClarabelBackend,
    "piqp": PiqpBackend,
}
"""Direct backends by solver name (``cvxpy:<SOLVER>`` names are made by :func:`make`)."""


def make(name: str) -> Backend:
    """A new backend by name: a :data:`REGISTRY` key or ``cvxpy:<solver>``."""
    if name.startswith("cvxpy:"):
        return CvxpyBackend(name.split(":", 1)[1])
    if name not in REGISTRY:
        raise ValueError(f"unknown backend {name!r}: one of {sorted(REGISTRY)} or cvxpy:<solver>")
    return REGISTRY[name]()


__all__ = ["REGISTRY", "Backend", "BackendResult", "check_accepts", "make"]
