"""``mpc-docking predict FILE``: the tumbling target's docking port over [0, tf_max]."""

from __future__ import annotations

import argparse
import io
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mpc_docking.cli.base import (
    EXIT_OK,
    MAX_PREDICTION_POINTS,
    CommandError,
    add_scenario_argument,
    command,
    output_dir,
    positive_seconds,
)
from mpc_docking.scenario import Scenario, load_scenario

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from mpc_docking.models.target import TargetPrediction


def _predict_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_argument(parser)
    parser.add_argument(
        "--out", type=Path, metavar="DIR", default=None,
        help="output directory (default: reports/<scenario name>/prediction)",
    )
    parser.add_argument(
        "--dt", type=positive_seconds, metavar="SECONDS", default=None,
        help="largest grid step, s (default: tf_max / N of the scenario)",
    )


def prediction_grid(tf_max_s: float, dt_s: float) -> np.ndarray:
    """Uniform grid on ``[0, tf_max]`` with step at most ``dt`` that ends exactly at tf_max, s."""
    intervals = max(1, math.ceil(tf_max_s / dt_s * (1.0 - 1e-12)))
    if intervals + 1 > MAX_PREDICTION_POINTS:
        raise CommandError(
            f"--dt {dt_s:g} s gives {intervals + 1} grid points over {tf_max_s:g} s "
            f"(at most {MAX_PREDICTION_POINTS})"
        )
    return np.linspace(0.0, tf_max_s, intervals + 1)


def predict_scenario_target(scn: Scenario, t: np.ndarray) -> TargetPrediction:
    """Run :func:`~mpc_docking.models.target.predict_target` from a scenario's target."""
    from mpc_docking.models.target import predict_target

    body = scn.target.body
    if scn.dof != 6 or body is None:
        raise CommandError(
            f"predict needs a dof = 6 scenario (with target attitude); {scn.name!r} has "
            f"dof = {scn.dof}"
        )
    return predict_target(
        body.quaternion, body.rate_body_radps, body.inertia_kgm2, body.docking_point_body_m, t,
        mean_motion=scn.orbit.mean_motion_radps, attitude_frame=scn.attitude_frame,
    )


PREDICTION_CSV_COLUMNS = (
    "t_s", "q_i", "q_j", "q_k", "q_l", "w1_radps", "w2_radps", "w3_radps",
    "port_x_m", "port_y_m", "port_z_m", "port_vx_mps", "port_vy_mps", "port_vz_mps",
)
"""Columns of ``target_prediction.csv`` (quaternion scalar last; port in target LVLH)."""


def prediction_csv(pred: TargetPrediction) -> str:
    """The prediction as CSV text with a header row; values round-trip (17 digits)."""
    table = np.column_stack(
        [pred.t, pred.quaternion, pred.rate_body, pred.port_lvlh, pred.port_velocity_lvlh]
    )
    buf = io.StringIO()
    np.savetxt(buf, table, delimiter=",", fmt="%.17g", header=",".join(PREDICTION_CSV_COLUMNS),
               comments="")
    return buf.getvalue()


def prediction_figure(pred: TargetPrediction, title: str) -> Figure:
    """Docking-port position and velocity components in LVLH versus time (Agg canvas)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 6.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax_p, ax_v = fig.subplots(2, 1, sharex=True)
    for i, axis in enumerate(("x (radial)", "y (along-track)", "z (orbit normal)")):
        ax_p.plot(pred.t, pred.port_lvlh[:, i], label=axis)
        ax_v.plot(pred.t, pred.port_velocity_lvlh[:, i], label=axis)
    ax_p.set_ylabel("port position, LVLH [m]")
    ax_v.set_ylabel("port velocity, LVLH [m/s]")
    ax_v.set_xlabel("time t [s]")
    for ax in (ax_p, ax_v):
        ax.grid(True, alpha=0.3)
    ax_p.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncols=3, frameon=False)
    fig.suptitle(title)
    return fig


@command("predict", help="predict the target's docking port over [0, tf_max]",
         arguments=_predict_arguments)
def predict(args: argparse.Namespace) -> int:
    """Predict the tumbling target's docking port over [0, tf_max] (dof 6 scenarios).

    Writes target_prediction.npz (t, quaternion, rate_body, port_lvlh, port_velocity_lvlh),
    target_prediction.csv and target_prediction.png to the output directory.
    """
    from mpc_docking.util.io import atomic_savez, atomic_write_bytes, atomic_write_text

    scn = load_scenario(args.scenario)
    out = output_dir(scn, args.out, "prediction")
    dt = args.dt if args.dt is not None else scn.maneuver.tf_max_s / scn.maneuver.n_intervals
    pred = predict_scenario_target(scn, prediction_grid(scn.maneuver.tf_max_s, dt))

    # Render everything in memory first: a failure here writes nothing.
    csv_text = prediction_csv(pred)
    fig = prediction_figure(
        pred, f"{scn.name}: target docking port ({scn.attitude_frame} attitude model)"
    )
    png = io.BytesIO()
    fig.savefig(png, format="png", dpi=120)

    paths = [
        atomic_savez(
            out / "target_prediction.npz", t=pred.t, quaternion=pred.quaternion,
            rate_body=pred.rate_body, port_lvlh=pred.port_lvlh,
            port_velocity_lvlh=pred.port_velocity_lvlh,
        ),
        atomic_write_text(out / "target_prediction.csv", csv_text),
        atomic_write_bytes(out / "target_prediction.png", png.getvalue()),
    ]
    for path in paths:
        print(f"wrote {path}")
    return EXIT_OK


