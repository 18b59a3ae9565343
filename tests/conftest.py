"""Test configuration: hypothesis profiles and the quick/slow tiers.

Hypothesis profiles (``HYPOTHESIS_PROFILE`` selects one):

* ``ci`` (the default, used by ``.ci/run`` and the README's test command): derandomized, no
  example database — every machine draws the same examples on every run, so a run that
  passes once passes again (a flaky property cannot reject a submission at random);
* ``random``: fresh random examples on every run, with the local example database, for
  exploring beyond the fixed draw (``HYPOTHESIS_PROFILE=random python -m pytest``); a
  failure it finds is replayed from the database and should become an explicit example.

Tiers: tests marked ``slow`` (long closed-loop runs, IPOPT cross-checks, full reports) are
skipped by ``python -m pytest -m "not slow"`` (the quick tier).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from mpc_docking.opt.problem import (
    Scaling,
    SubproblemData,
    SubproblemSolution,
    SubproblemSpec,
    data_from_record,
)

settings.register_profile(
    "ci", derandomize=True, database=None, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("random", deadline=None, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


# --- recorded subproblems and the old formulation's solutions of them ------------------
REFERENCE_FILE = Path(__file__).resolve().parent / "data" / "reference_solutions.npz"
"""Recorded subproblems with the deleted cvxpy formulation's high-accuracy solutions
(``tests/data/make_reference_solutions.py``; provenance in the file's ``meta``)."""


@dataclass(frozen=True)
class Reference:
    """One recorded subproblem and the old formulation's solutions of it (by form: ``soc``,
    and ``qp`` -- the polyhedral corridor OSQP solves -- where that is another problem)."""

    name: str
    spec: SubproblemSpec
    scaling: Scaling
    data: SubproblemData
    forms: dict[str, SubproblemSolution]
    max_violation: dict[str, float]

    def solution(self, cones: bool = True) -> SubproblemSolution:
        """The reference of the problem a backend with (``cones``) or without second-order
        cones solves."""
        return self.forms["soc" if cones or "qp" not in self.forms else "qp"]


def load_references() -> dict[str, Reference]:
    """Every case of :data:`REFERENCE_FILE`, by name."""
    z = np.load(REFERENCE_FILE, allow_pickle=False)
    meta = json.loads(str(z["meta"]))
    out: dict[str, Reference] = {}
    for name in meta["cases"]:
        def group(key: str, name: str = name) -> dict[str, Any]:
            prefix = f"{name}/{key}/"
            return {k[len(prefix):]: z[k] for k in z.files if k.startswith(prefix)}

        spec = SubproblemSpec(**{k: v.item() for k, v in group("spec").items()})
        scaling = Scaling(**{k: float(v) for k, v in group("scaling").items()})
        forms, worst = {}, {}
        for form in ("soc", "qp"):
            arrays = group(form)
            if not arrays:
                continue
            worst[form] = float(arrays.pop("max_violation"))
            values: dict[str, Any] = {f.name: None for f in fields(SubproblemSolution)}
            values.update(status="optimal", solve_time_s=0.0)
            for k, v in arrays.items():
                values[k] = float(v) if v.ndim == 0 else v
            values["iterations"] = int(values["iterations"])
            forms[form] = SubproblemSolution(**values)
        out[name] = Reference(name, spec, scaling, data_from_record(group("data")), forms,
                              worst)
    return out


@pytest.fixture(scope="session")
def references() -> dict[str, Reference]:
    return load_references()
