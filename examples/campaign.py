"""A small campaign: a few closed-loop dockings under dispersed initial conditions and
actuator errors, summarized (``mpc_docking.campaign``).

    python examples/campaign.py [--fast] [--out DIR]

Needs the campaign API (``mpc_docking.campaign``); until it is part of the installed
package this example says so and exits with status 0.
"""

from __future__ import annotations

import sys

import _common

import mpc_docking as mpc


def main() -> int:
    args = _common.arguments("campaign", __doc__ or "")
    campaign = getattr(mpc, "campaign", None)
    if campaign is None:
        try:
            from mpc_docking.campaign import campaign  # type: ignore[no-redef]
        except ImportError:
            print("skipped: this version of mpc_docking has no campaign API "
                  "(mpc_docking.campaign)")
            return 0
    scenario = _common.scenario("tumbling_target.toml", args.fast)
    result = campaign(scenario, runs=4 if args.fast else 20, out=args.out)
    print(result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
