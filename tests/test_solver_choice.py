"""A solver in the backend registry is a solver the user can pick (issue 13).

:data:`~mpc_docking.opt.solvers.SOLVERS` is the one list of choosable solvers: equal to the
direct backends of :data:`~mpc_docking.opt.backends.REGISTRY`, and accepted by every entry
point (every ``--solver`` flag, the API's settings, the campaign, the controller's, the
planner's and the rendezvous' settings).  A solver that is not installed is one line, exit
status 2, before any work; a QP-only solver asked for the ``fuel`` SOCP says so.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import run_cli as _main

from mpc_docking import api, cli
from mpc_docking.campaign.spec import CampaignSpec
from mpc_docking.control.docking import MpcController, mpc_solver_settings
from mpc_docking.guidance.planner import Planner
from mpc_docking.guidance.rendezvous import RendezvousError, RendezvousPlanner, rendezvous_settings
from mpc_docking.opt.backends import REGISTRY, make, solves_socp
from mpc_docking.opt.problem import ConeKind
from mpc_docking.opt.solvers import (
    DEFAULT_SETTINGS,
    MPC_SOLVER,
    POINT_PLAN_SOLVER,
    SOLVER_INFO,
    SOLVERS,
    SolverSettings,
    SolverUnavailableError,
    default_settings,
    mpc_solver,
    plan_solver,
    planner_solver_settings,
    require_solver,
)
from mpc_docking.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
TUMBLING = ROOT / "scenarios" / "tumbling_target.toml"
BEVILACQUA = ROOT / "scenarios" / "bevilacqua2008_case1.toml"
PIQP_ABSENT = "error: PIQP is not installed: pip install piqp"



def _solver_actions() -> dict[str, argparse.Action]:
    """Every subcommand's ``--solver`` option, by subcommand."""
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    out = {}
    for name, p in sub.choices.items():
        for action in p._actions:
            if "--solver" in action.option_strings:
                out[name] = action
    return out


def test_the_choosable_solvers_are_the_registry_and_every_table_has_them() -> None:
    assert set(SOLVERS) == set(REGISTRY) and SOLVERS[0] == "clarabel"
    assert set(SOLVER_INFO) == set(SOLVERS) and set(DEFAULT_SETTINGS) == set(SOLVERS)


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_every_registry_backend_is_accepted_by_every_settings_entry_point(name: str) -> None:
    assert SolverSettings(name=name).name == name  # type: ignore[arg-type]
    for settings in (default_settings(name), planner_solver_settings(name),  # type: ignore[arg-type]
                     mpc_solver_settings(name), rendezvous_settings(name)):  # type: ignore[arg-type]
        assert settings.name == name
        assert settings.cvxpy_name == SOLVER_INFO[name].cvxpy_name  # type: ignore[index]
        assert settings.cvxpy_options()["max_iter"] > 0
    assert make(name).name == name
    assert api.PlanSettings(solver=name).solver == name  # type: ignore[arg-type]
    assert api.FlightSettings(solver=name).solver == name  # type: ignore[arg-type]


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_every_registry_backend_is_accepted_by_every_solver_flag(name: str) -> None:
    actions = _solver_actions()
    assert {"plan", "run", "campaign", "crossval", "bench"} <= set(actions)
    parser = cli.build_parser()
    for command, action in actions.items():
        if action.choices is not None:
            assert tuple(action.choices) == SOLVERS, command
            assert name in (action.help or ""), command
        extra = ["--runs", "1", "--out", "x"] if command == "campaign" else []
        first = ["run"] if command == "bench" else [str(TUMBLING)]
        args = parser.parse_args([command, *first, *extra, "--solver", name])
        assert args.solver == name


def test_an_unknown_solver_is_refused_everywhere_with_the_choices() -> None:
    with pytest.raises(ValueError, match="clarabel, osqp, piqp"):
        SolverSettings(name="gurobi")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="clarabel, osqp, piqp"):
        api.FlightSettings(solver="gurobi")  # type: ignore[arg-type]
    rc, _, err = _main(["run", str(TUMBLING), "--solver", "gurobi"])
    assert rc == 2 and "piqp" in err and "Traceback" not in err
    rc, _, err = _main(["bench", "run", "--solver", "clarabel,gurobi"])
    assert rc == 2 and "clarabel, osqp, piqp" in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_the_campaign_accepts_every_installed_solver(name: str) -> None:
    pytest.importorskip(SOLVER_INFO[name].module)  # type: ignore[index]
    spec = CampaignSpec(scenario=load_scenario(TUMBLING), scenario_text="", scenario_path="",
                        runs=1, seed=0, solver=name)  # type: ignore[arg-type]
    assert spec.identity()["solver"] == name


@pytest.fixture
def no_piqp(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "piqp", None)  # `import piqp` raises ImportError


@pytest.mark.parametrize("argv", [
    ["run", str(TUMBLING), "--solver", "piqp"],
    ["plan", str(TUMBLING), "--solver", "piqp", "--tf", "420"],
    ["plan", str(TUMBLING), "--tf", "420"],  # the point-mode planner's default
    ["plan", str(BEVILACQUA), "--solver", "piqp", "--cost", "energy"],
    ["campaign", str(TUMBLING), "--runs", "1", "--solver", "piqp"],
    ["bench", "run", "--solver", "piqp"],
])
def test_absent_piqp_is_one_line_exit_2_before_any_work(
        no_piqp: None, tmp_path: Path, argv: list[str]) -> None:
    out = tmp_path / "out"
    rc, stdout, err = _main([*argv, "--out", str(out)] if argv[0] != "bench" else argv)
    assert rc == 2 and err.strip() == PIQP_ABSENT and stdout == ""
    assert not out.exists() or not any(out.iterdir())


def test_absent_piqp_in_the_api_and_the_models(no_piqp: None) -> None:
    with pytest.raises(SolverUnavailableError, match=r"^PIQP is not installed: pip install"):
        require_solver("piqp")
    sc = load_scenario(TUMBLING)
    with pytest.raises(SolverUnavailableError, match="pip install piqp"):
        api.fly(sc, solver="piqp")
    with pytest.raises(SolverUnavailableError):
        api.plan(sc, solver="piqp", n_intervals=20, tf_s=420.0)
    with pytest.raises(SolverUnavailableError):
        MpcController(sc, t_dock=420.0, solver="piqp")
    with pytest.raises(SolverUnavailableError):
        Planner(sc, 20, "piqp")
    with pytest.raises(SolverUnavailableError):
        Planner(sc, 20)  # the point-mode planner's default
    with pytest.raises(SolverUnavailableError):
        api.plan(sc, n_intervals=20, tf_s=420.0)
    with pytest.raises(SolverUnavailableError):
        RendezvousPlanner(load_scenario(BEVILACQUA), 20, "piqp")
    assert require_solver("clarabel") == "clarabel"


def test_the_socp_check_follows_the_backends_cones() -> None:
    for name in REGISTRY:
        assert solves_socp(name) == (ConeKind.SOC in make(name).cones)
    assert solves_socp("clarabel") and not solves_socp("osqp") and not solves_socp("piqp")


def test_piqp_refuses_the_fuel_socp_with_one_line() -> None:
    pytest.importorskip("piqp")
    pl = RendezvousPlanner(load_scenario(BEVILACQUA), 20, "piqp")
    with pytest.raises(RendezvousError, match=r"second-order-cone program and piqp solves QPs"):
        pl.solve_fixed_tf(3000.0, "fuel")
    rc, stdout, err = _main(["plan", str(BEVILACQUA), "--solver", "piqp", "--cost", "fuel",
                             "--N", "20"])
    assert rc == 2 and stdout == "" and len(err.splitlines()) == 1
    assert "piqp solves QPs only" in err and "--cost fuel_l1" in err


@pytest.mark.parametrize("cost", ["energy", "fuel_l1"])
def test_piqp_solves_the_rendezvous_qp_and_lp_as_clarabel_does(cost: str) -> None:
    # both interior-point methods at eps = 1e-8 of their own residual measures; the
    # normalized objective is O(1), so 1e-6 relative is 100 x their tolerance
    pytest.importorskip("piqp")
    sc = load_scenario(BEVILACQUA)
    c = RendezvousPlanner(sc, 40).solve_fixed_tf(3000.0, cost, verify=False)  # type: ignore[arg-type]
    p = RendezvousPlanner(sc, 40, "piqp").solve_fixed_tf(3000.0, cost, verify=False)  # type: ignore[arg-type]
    assert p.cost_value == pytest.approx(c.cost_value, rel=1e-6)
    umax = float(np.max(np.abs(c.u)))
    np.testing.assert_allclose(p.u, c.u, rtol=0.0, atol=1e-4 * umax)


def test_the_default_plan_solver_by_kind_of_plan() -> None:
    """PIQP (with its Clarabel fallback) only for the dof-6 point-mode planner."""
    assert plan_solver("point") == POINT_PLAN_SOLVER == Planner.solver == "piqp"
    assert plan_solver("synchronized") == "clarabel"
    assert plan_solver("point", dof=3) == "clarabel"
    assert planner_solver_settings("piqp").fallback == planner_solver_settings("clarabel")
    assert planner_solver_settings("clarabel").fallback is None


def test_the_default_closed_loop_solver_by_kind_of_run() -> None:
    """PIQP (its Clarabel fallback, its MPC iteration limit) for every dof-6 docking closed
    loop -- the API, the campaign, the controller, the command line's run, campaign and
    crossval --; Clarabel for a dof-3 rendezvous (its fuel cost is an SOCP)."""
    import inspect

    from mpc_docking.control.docking import MPC_PIQP_MAX_ITER
    from mpc_docking.sim.flight import FlightOptions

    assert mpc_solver(6) == MPC_SOLVER == "piqp" and mpc_solver(3) == "clarabel"
    assert mpc_solver(6, corridor=True) == "clarabel"
    assert api.FlightSettings().solver is None  # resolved by mpc_solver
    assert CampaignSpec.__dataclass_fields__["solver"].default == MPC_SOLVER
    assert inspect.signature(MpcController.__init__).parameters["solver"].default is None
    assert FlightOptions.__dataclass_fields__["solver"].default is None
    s = mpc_solver_settings(MPC_SOLVER)
    assert s.max_iter == MPC_PIQP_MAX_ITER and s.fallback == mpc_solver_settings("clarabel")
    parser = cli.build_parser()
    assert parser.parse_args(["campaign", "x.toml", "--runs", "1", "--out", "o"]).solver == "piqp"
    assert parser.parse_args(["crossval", "x.toml"]).solver == "piqp"
    assert parser.parse_args(["run", "x.toml"]).solver is None  # resolved by the dof
    # the controller resolves it: PIQP, Clarabel when it flies an approach corridor
    from mpc_docking.guidance.docking import CorridorSettings

    sc = load_scenario(ROOT / "tests" / "data" / "short_docking.toml")
    plain = MpcController(sc, t_dock=200.0, mode="point")
    cone = MpcController(sc, t_dock=200.0, mode="point", corridor=CorridorSettings(20.0, 40.0))
    assert plain.solver == mpc_solver_settings("piqp")
    assert cone.solver == mpc_solver_settings("clarabel")
    assert MpcController(sc, t_dock=200.0, mode="point", solver="osqp").solver.name == "osqp"
