"""A small campaign: a few closed-loop dockings under dispersed initial conditions and
actuator errors, summarized (``mpc_docking.campaign``).

    python examples/campaign.py [--fast] [--out DIR]

Uses the Python API (``mpc_docking.run_campaign``): Dask LocalCluster, one Parquet row per
run, summary.json and report.pdf in the output directory.
"""

from __future__ import annotations

import sys

import _common

import mpc_docking as mpc


def main() -> int:
    args = _common.arguments("campaign", __doc__ or "")
    # the default scenario with its [dispersions]; --fast flies 2 runs instead of 20
    scenario = mpc.load_scenario(_common.SCENARIOS / "tumbling_target.toml")
    result = mpc.run_campaign(scenario, runs=2 if args.fast else 20, out=args.out, workers=2)
    s = result.summary
    print(f"{s['successes']}/{s['runs_finished']} docked; statuses {s['status_counts']}")
    print(result.to_dataframe()[["index", "status", "reason"]].to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
