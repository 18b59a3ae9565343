"""Record the old cvxpy formulation's solutions of the recorded subproblems (run once).

The convex subproblem used to be written twice: a compiled cvxpy problem
(``mpc_docking/opt/subproblem.py``, ``ConvexSubproblem``) and the block description
(:mod:`mpc_docking.opt.blocks`).  The cvxpy one was deleted; this script keeps its
independent value: it loads the old module from the git history (commit :data:`OLD_COMMIT`,
so the script still runs after the deletion), solves every case below with both of its
formulations at high accuracy (Clarabel through cvxpy, tolerances :data:`TOLERANCES`) and
writes the data, the spec, the scaling and the solutions to
``tests/data/reference_solutions.npz``.  The tests compare the backends on the description
against these references (``tests/test_backends.py``, ``tests/test_direct.py``).

Forms: ``soc`` is the old Clarabel formulation (the corridor as second-order cones); ``qp``
the old OSQP formulation (slacks in units of 1/penalty, the corridor by its polyhedral inner
approximation), recorded where it is a different problem (the corridor cases).

Cases:
* ``mpc-k0000{0..3}``: ``tests/data/tumbling_mpc_subproblems.npz`` (closed-loop MPC records);
* ``planner``, ``planner-virtual``: the paper case at N = 20 after 3 SCP iterations at
  tf = 420 s (coupled thrust box; the second with virtual control);
* ``rendezvous-{energy,fuel_l1,fuel}``: the 3-DOF programs of ``short_rendezvous.toml``
  (N = 20, tf = 800 s): QP, LP, SOCP;
* ``ctrl-{point,synchronized,corridor}``: the MPC controller's subproblem after three control
  steps on ``short_docking.toml`` (point mode; synchronized mode; point mode with the
  default corridor).

Usage (from the repository root, so that this checkout's package is the one imported):
``PYTHONPATH=. python tests/data/make_reference_solutions.py``.  The data are produced by the
checkout's code (its commit is recorded as ``data_commit``), the solutions by the old
formulation.
"""

from __future__ import annotations

import importlib.util
import io
import json
import subprocess
import sys
import tempfile
from dataclasses import asdict, fields, replace
from pathlib import Path
from types import ModuleType
from typing import Any

import cvxpy as cp
import numpy as np

import mpc_docking
from mpc_docking import load_scenario
from mpc_docking.control.docking import MpcController
from mpc_docking.guidance.docking import CorridorSettings
from mpc_docking.guidance.planner import Planner
from mpc_docking.guidance.rendezvous import RendezvousPlanner
from mpc_docking.opt.problem import (
    Scaling,
    SubproblemData,
    SubproblemSolution,
    SubproblemSpec,
    data_from_record,
    record_data,
)
from mpc_docking.opt.scp import ScpSettings
from mpc_docking.sim.navigation import Navigator
from mpc_docking.sim.plant import TruthPlant, initial_truth_state, plant_parameters_from_scenario
from mpc_docking.util.io import atomic_write_bytes

DATA = Path(__file__).resolve().parent
ROOT = DATA.parents[1]
OUT = DATA / "reference_solutions.npz"
OLD_COMMIT = "888f610794cabb9385cf6831444050ba8ee568cc"
OLD_MODULE = "mpc_docking/opt/subproblem.py"
TOLERANCES = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10, "max_iter": 500}
"""Clarabel's tolerances for the reference solves."""
Case = tuple[SubproblemSpec, Scaling, SubproblemData]


def checkout_commit() -> str:
    """The commit of this checkout (``+changes`` when files of that commit were changed or
    deleted); exits when ``mpc_docking`` is imported from elsewhere (an editable install of
    another checkout)."""
    package = Path(mpc_docking.__file__).resolve().parent
    if package != ROOT / "mpc_docking":
        raise SystemExit(f"mpc_docking is imported from {package}, not from this checkout: "
                         f"run `PYTHONPATH=. python {Path(sys.argv[0])}` in {ROOT}")

    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(ROOT), *args], check=True,
                              capture_output=True, text=True).stdout.strip()

    changed = git("diff", "HEAD", "--name-only", "--diff-filter=MDR")
    return git("rev-parse", "HEAD") + ("+changes" if changed else "")


def old_module() -> tuple[ModuleType, str]:
    """The old ``opt/subproblem.py`` of :data:`OLD_COMMIT`, imported, and its blob id."""
    source = subprocess.run(["git", "-C", str(ROOT), "show", f"{OLD_COMMIT}:{OLD_MODULE}"],
                            check=True, capture_output=True, text=True).stdout
    blob = subprocess.run(["git", "-C", str(ROOT), "rev-parse", f"{OLD_COMMIT}:{OLD_MODULE}"],
                          check=True, capture_output=True, text=True).stdout.strip()
    path = Path(tempfile.mkdtemp()) / "old_subproblem.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location("old_subproblem", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["old_subproblem"] = module  # dataclasses look the module up
    spec.loader.exec_module(module)
    return module, blob


def recorded() -> dict[str, Case]:
    z = np.load(DATA / "tumbling_mpc_subproblems.npz")
    spec = SubproblemSpec(**{k[5:]: (z[k].item() if z[k].dtype.kind != "U" else str(z[k]))
                             for k in z.files if k.startswith("spec_")})
    keys = sorted({k.split("/")[0] for k in z.files if "/" in k})
    return {f"mpc-{k}": (spec, Scaling(), data_from_record(
        {f.split("/")[1]: z[f] for f in z.files if f.startswith(k + "/")})) for k in keys}


def planner() -> dict[str, Case]:
    sc = load_scenario(ROOT / "scenarios" / "michael2013_tumbling.toml")
    pl = Planner(sc, 20, coarse_intervals=None)
    pl.plan_fixed_tf(420.0, settings=ScpSettings(max_iterations=3))
    sub = pl.subproblem
    assert sub._data is not None
    return {"planner": (sub.spec, sub.scaling, sub._data),
            "planner-virtual": (replace(sub.spec, virtual_control=True), sub.scaling,
                                sub._data)}


def rendezvous() -> dict[str, Case]:
    pl = RendezvousPlanner(load_scenario(DATA / "short_rendezvous.toml"), 20)
    out: dict[str, Case] = {}
    for cost in ("energy", "fuel_l1", "fuel"):
        sub = pl.subproblem(cost)  # type: ignore[arg-type]
        sub.recorder = []
        pl.solve_fixed_tf(800.0, cost, verify=False)  # type: ignore[arg-type]
        out[f"rendezvous-{cost}"] = (sub.spec, sub.scaling, data_from_record(sub.recorder[-1]))
    return out


def controller() -> dict[str, Case]:
    out: dict[str, Case] = {}
    for name, mode, corridor in (("point", "point", None),
                                 ("synchronized", "synchronized", None),
                                 ("corridor", "point", CorridorSettings())):
        sc = load_scenario(DATA / "short_docking.toml")
        plant = TruthPlant(plant_parameters_from_scenario(sc), initial_truth_state(sc))
        nav = Navigator(sc.attitude_frame, None)
        ctrl = MpcController(sc, t_dock=200.0, mode=mode,  # type: ignore[arg-type]
                             keepout_margin_m=1e-3, corridor=corridor)
        for _ in range(3):
            step = ctrl.step(nav.estimate(plant.truth))
            plant.step(step.force_lvlh, step.torque_body, step.interval_s)
        assert ctrl.subproblem._data is not None
        out[f"ctrl-{name}"] = (ctrl.subproblem.spec, ctrl.subproblem.scaling,
                               ctrl.subproblem._data)
    return out


def solve_old(module: ModuleType, spec: SubproblemSpec, scaling: Scaling,
              d: SubproblemData, form: str) -> tuple[SubproblemSolution, float]:
    """The old formulation ``form`` (``clarabel``: cones; ``osqp``: the QP form) solved by
    Clarabel at :data:`TOLERANCES`; the solution and its largest constraint residual (the
    formulation's internal units)."""
    sub = module.ConvexSubproblem(spec, scaling)
    sub.update(d)
    c = sub._get(form)
    c.assign(d)
    c.problem.solve(solver=cp.CLARABEL, **TOLERANCES)
    status = str(c.problem.status)
    if status != cp.OPTIMAL:
        raise RuntimeError(f"reference solve ended {status!r}")
    worst = max(float(np.max(con.violation(), initial=0.0)) for con in c.problem.constraints)
    return c.solution(status, 0.0, int(c.problem.solver_stats.num_iters)), worst


def main() -> None:
    data_commit = checkout_commit()
    module, blob = old_module()
    cases = {**recorded(), **planner(), **rendezvous(), **controller()}
    arrays: dict[str, Any] = {}
    for name, (spec, scaling, d) in cases.items():
        for k, v in asdict(spec).items():
            arrays[f"{name}/spec/{k}"] = np.array(v)
        for k, v in asdict(scaling).items():
            arrays[f"{name}/scaling/{k}"] = np.array(v)
        for k, v in record_data(d).items():
            arrays[f"{name}/data/{k}"] = v
        forms = {"soc": "clarabel"}
        if spec.corridor:
            forms["qp"] = "osqp"
        for key, form in forms.items():
            sol, worst = solve_old(module, spec, scaling, d, form)
            prefix = f"{name}/{key}/"
            arrays[prefix + "max_violation"] = np.array(worst)
            for f in fields(sol):
                value = getattr(sol, f.name)
                if value is not None and f.name not in ("status", "solve_time_s"):
                    arrays[prefix + f.name] = np.asarray(value, dtype=float)
            print(f"{name:22s} {key}: J = {sol.cost_total:.12g}, "
                  f"{sol.iterations} iterations, max residual {worst:.2e}")
    import clarabel

    meta = {
        "produced_by": "tests/data/make_reference_solutions.py",
        "data_commit": data_commit,
        "formulation": f"ConvexSubproblem of {OLD_MODULE} at commit {OLD_COMMIT} "
                       f"(blob {blob}), loaded from the git history",
        "forms": {"soc": "the Clarabel formulation (corridor: second-order cones)",
                  "qp": "the OSQP formulation (slacks in units of 1/penalty, polyhedral "
                        "corridor), solved here by Clarabel"},
        "solver": f"Clarabel {clarabel.__version__} through cvxpy {cp.__version__}",
        "tolerances": TOLERANCES,
        "max_violation": "largest residual of the formulation's cvxpy constraints at the "
                         "solution (cvxpy Constraint.violation, the formulation's scaled units)",
        "cases": sorted(cases),
    }
    write_reference(OUT, arrays, meta)


def write_reference(path: Path, arrays: dict[str, Any], meta: dict[str, Any]) -> None:
    """``arrays`` and ``meta`` (as JSON, key ``meta``) to a compressed ``.npz``, atomically."""
    buf = io.BytesIO()
    np.savez_compressed(buf, allow_pickle=False, meta=np.array(json.dumps(meta)), **arrays)
    atomic_write_bytes(path, buf.getvalue())
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
