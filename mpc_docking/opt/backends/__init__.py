"""Solver backends of the convex subproblem, in a registry.

One file per solver path, one lifecycle (:class:`~mpc_docking.opt.backends.base.Backend`):
``osqp``, ``clarabel`` and ``piqp`` on the directly assembled
data, ``cvxpy:<solver>`` through cvxpy (the reference oracle; any solver cvxpy has).  Adding
a solver is one file and one entry in :data:`REGISTRY`; to make it a user's choice
(``--solver``, the API) also its name and settings in :mod:`mpc_docking.opt.solvers`
(tested equal to this registry).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from mpc_docking.opt.backends.base import Backend, BackendResult, check_accepts
from mpc_docking.opt.problem import ConeKind


class _Lazy:
    """A factory of ``mpc_docking.opt.backends.<module>.<cls>`` that imports the module (and
    its solver) on first use: a flight with PIQP never loads cvxpy or CasADi."""

    def __init__(self, module: str, cls: str) -> None:
        self.module, self.__name__ = f"{__name__}.{module}", cls

    def __call__(self) -> Backend:
        made: Backend = getattr(importlib.import_module(self.module), self.__name__)()
        return made

    def available(self) -> bool:
        """Whether the backend's solver imports here (the module's ``available()``, where it
        has one: a study solver that ships inside another package, like CasADi's HPIPM)."""
        check = getattr(importlib.import_module(self.module), "available", None)
        return bool(check()) if callable(check) else True


def _lazy(module: str, cls: str) -> Callable[[], Backend]:
    return _Lazy(module, cls)


REGISTRY: dict[str, Callable[[], Backend]] = {
    "osqp": _lazy("osqp", "OsqpBackend"),
    "clarabel": _lazy("clarabel", "ClarabelBackend"),
    "piqp": _lazy("piqp", "PiqpBackend"),
}
"""Direct backends by solver name (``cvxpy:<SOLVER>`` names are made by :func:`make`)."""
STUDY_ONLY: dict[str, Callable[[], Backend]] = {
    "hpipm": _lazy("hpipm", "HpipmBackend"),
}
"""Direct backends of the solver study (and of checks) that are no ``--solver`` choice:
HPIPM takes only the stage-wise subproblems (not the planner's), see its module."""


def solves_socp(name: str) -> bool:
    """Whether backend ``name`` solves second-order-cone constraints (the ``fuel`` cost)."""
    return ConeKind.SOC in make(name).cones


def make(name: str) -> Backend:
    """A new backend by name: a :data:`REGISTRY` key or ``cvxpy:<solver>``."""
    if name.startswith("cvxpy:"):
        from mpc_docking.opt.backends.cvxpy import CvxpyBackend

        return CvxpyBackend(name.split(":", 1)[1])
    made = REGISTRY.get(name) or STUDY_ONLY.get(name)
    if made is None:
        raise ValueError(f"unknown backend {name!r}: one of "
                         f"{sorted(REGISTRY) + sorted(STUDY_ONLY)} or cvxpy:<solver>")
    return made()


__all__ = ["REGISTRY", "STUDY_ONLY", "Backend", "BackendResult", "check_accepts", "make",
           "solves_socp"]
