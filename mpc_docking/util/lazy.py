"""Names that a package exports but loads on first use (PEP 562): the package's import
costs nothing, the first use of a name imports the module it lives in; and whether an
optional module is installed, looked up without importing it."""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable, Mapping
from typing import Any


def lazy_names(package: str, where: Mapping[str, str], namespace: dict[str, Any],
               ) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module-level ``__getattr__`` and ``__dir__`` of ``package``: ``where`` maps each
    lazy name to the module that defines it; a name once loaded is kept in ``namespace``
    (the package's ``globals()``)."""

    def __getattr__(name: str) -> Any:
        module = where.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted([*namespace, *where])

    return __getattr__, __dir__


def installed(module: str) -> bool:
    """Whether ``module`` can be imported, looked up without importing it (the optional
    dependencies: solvers, CasADi, the replay's packages); ``sys.modules[module] = None``
    blocks it, as Python's own import does."""
    if module in sys.modules:
        return sys.modules[module] is not None
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False
