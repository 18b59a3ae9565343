"""What a command line would use today, without running it: :func:`command_settings`.

The committed reports record the settings their jobs used (``reports/manifest.json``,
:func:`mpc_docking.jobs.regenerate.recorded_settings`); tests/test_committed_reports.py
holds them against this resolution of the command printed beside them, so a changed
default (a solver, a mode, the SCP iterations) fails a test until the reports are
regenerated.  The resolution follows each verb's own defaults (the same functions); a test
flies cheap commands and compares this with what their ``summary.json`` recorded.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from mpc_docking.cli.entry import build_parser
from mpc_docking.opt.solvers import mpc_solver, plan_solver
from mpc_docking.scenario import load_scenario

__all__ = ["command_settings"]


def command_settings(argv: Sequence[str]) -> dict[str, Any]:
    """The settings of ``mpc-docking ARGV`` (``run``, ``plan`` or ``campaign``) as
    :func:`~mpc_docking.jobs.regenerate.recorded_settings` names them: ``solver``,
    ``mode``, ``plant``, ``navigation`` (runs), ``cost`` (3-DOF), ``scp_iterations``.

    Raises
    ------
    ValueError
        For another verb.
    """
    args = build_parser().parse_args(list(argv))
    verb = args.command
    scn = load_scenario(args.scenario)
    out: dict[str, Any] = {}
    if verb == "plan":
        out["solver"] = args.solver or plan_solver(args.mode, scn.dof)
        if scn.dof == 3:
            out["cost"] = args.cost or scn.maneuver.cost
            return out
        from mpc_docking.guidance.synchronized import MultiStartSettings
        from mpc_docking.opt.scp import ScpSettings

        out["mode"] = args.mode
        out["scp_iterations"] = (MultiStartSettings().max_iterations
                                 if args.mode == "synchronized"
                                 else ScpSettings().max_iterations)
        return out
    if verb not in ("run", "campaign"):
        raise ValueError(f"no recorded settings for {verb!r} (run, plan and campaign have)")
    corridor = getattr(args, "corridor", None) is not None
    out["solver"] = args.solver or mpc_solver(scn.dof, corridor=corridor)
    if scn.dof == 3:
        out["cost"] = args.cost or scn.maneuver.cost
        out["navigation"] = "noise" if args.noise else "truth"
        return out
    out["mode"] = args.mode or "synchronized"
    out["plant"] = getattr(args, "plant", None) or scn.simulation.plant
    if verb == "run":
        out["navigation"] = "noise" if args.noise else "truth"
    out["scp_iterations"] = scn.mpc.scp_iterations
    return out
