"""Shared by the examples: the ``--fast`` mode and the output directory.

Every example takes ``--fast`` (or the environment variable ``MPC_DOCKING_FAST=1``): a
shorter docking -- the default scenario from 6 m instead of 10 m, in 200 s with a 4 s control
period (50 steps instead of 210) and a 50-interval plan -- so the tests can run each example
in seconds to a minute; and ``--out DIR`` (default ``out/examples/<example>``).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

import mpc_docking as mpc

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
FAST_CHANGES: dict[str, dict[str, Any]] = {
    "servicer": {"position_lvlh_m": [0.0, -6.0, 0.0]},
    "maneuver": {"n_intervals": 50, "tf_min_s": 100.0, "tf_max_s": 200.0},
    "mpc": {"control_period_s": 4.0},
    "dispersions": None,  # the default scenario's campaign dispersions assume its 420 s
}
"""The fast variant of a scenario (the test case ``tests/data/short_docking.toml``)."""


def arguments(name: str, description: str) -> argparse.Namespace:
    """``--fast`` and ``--out`` for example ``name``."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--fast", action="store_true",
                        default=os.environ.get("MPC_DOCKING_FAST", "") not in ("", "0"),
                        help="a short docking (about a quarter of the work)")
    parser.add_argument("--out", type=Path, default=Path("out") / "examples" / name,
                        help="output directory")
    return parser.parse_args()


def scenario(file: str, fast: bool, **changes: Any) -> mpc.Scenario:
    """A seed scenario, its fast variant with ``--fast``, with ``changes`` (tables) on top."""
    tables: dict[str, Any] = ({k: None if v is None else dict(v) for k, v in FAST_CHANGES.items()}
                              if fast else {})
    for key, value in changes.items():
        if isinstance(value, dict):
            tables[key] = tables.get(key, {}) | value
        else:
            tables[key] = value
    if not tables:
        return mpc.load_scenario(SCENARIOS / file)
    return mpc.scenario_with(SCENARIOS / file, **tables)
