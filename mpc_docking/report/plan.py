"""The plan report: a PDF of one ``mpc-docking plan`` directory, rebuilt from its files.

:func:`plan_report` / :func:`write_plan_report` reload ``summary.json``, ``trajectory.npz``
and ``scenario.toml`` (:func:`load_plan_result`) without re-running any optimization.  This
module draws; the only quantities it derives are the displayed ones (port misalignment,
separation margin, control utilisation).

Pages: cover (verdict, facts, provenance, contents); 1 scenario parameters; 2 solver and SCP
settings (as saved by the plan job; this version's defaults, said so, for older files);
3 outcome and verification; 4.1-4.5 the paper's Figs. 1-4 and J*(tf); 5.1 attitude;
5.2 constraint margins; 6.1 SCP convergence and 6.2 SCP iterations (when the history is
saved).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from mpc_docking.guidance.docking import DockingModel, docking_model
from mpc_docking.guidance.plan_summary import (
    PAPER_TABLE2_S,
    SYNC_TOLERANCES,
    TOLERANCES,
    PlanSummary,
)
from mpc_docking.guidance.verify import Resimulation
from mpc_docking.models.attitude import rotation_matrix
from mpc_docking.models.frames import body_to_lvlh, point_lvlh
from mpc_docking.models.ports import relative_port_attitude
from mpc_docking.opt.scp import ScpIteration, ScpSettings
from mpc_docking.opt.solvers import SOLVERS, SolverName, SolverSettings, default_settings
from mpc_docking.report.builder import ReportBuilder
from mpc_docking.report.figures import (
    STYLE_NOTE,
    legend_above,
    margin_linthresh,
    symlog_margin_axis,
)
from mpc_docking.report.outcome import capture_criteria, criterion_rows, pct
from mpc_docking.report.parameters import (
    PARAMETER_COLUMNS,
    dataclass_rows,
    format_value,
    settings_rows,
)
from mpc_docking.report.plan_figures import (
    COMPONENT_STYLES,
    figure_control_comparison,
    figure_controls,
    figure_cost_vs_tf,
    figure_docking_points,
    figure_trajectory_3d,
    tf_search_text,
)
from mpc_docking.report.plan_scp import figure_scp_history
from mpc_docking.report.scaffold import (
    Provenance,
    checks_page,
    cli_override_rows,
    cli_override_text,
    display_path,
    provenance_or_default,
    report_date,
    report_scaffold,
    require_file,
    scenario_page,
)
from mpc_docking.report.style import STYLE
from mpc_docking.report.tables import (
    Cell,
    CellLike,
    Column,
    Group,
    KeyResult,
    RowLike,
    State,
    check_cell,
)
from mpc_docking.report.views import add_geometry_views
from mpc_docking.scenario import Capture, Scenario, load_scenario
from mpc_docking.util.io import atomic_write_bytes

ATTITUDE_MODEL_NOTE = {
    "lvlh": "the paper's model (LVLH treated as inertial for attitude): the paper's Figs. 1-4 "
            "are this option's. The physical option ('inertial', LVLH turning at n) gives the "
            "same qualitative plan (x and z rise in the first half, main torque on body "
            "axis 3) at a different cost.",
    "inertial": "physical (quaternions to an inertial frame, LVLH turning at n); the paper's "
                "figures use the 'lvlh' simplification, which gives the same qualitative plan "
                "at a different cost.",
}
"""Which attitude model the paper's figures match.  The cost difference is computed from
the two plans when the counterpart is given (:func:`build_plan_report`), never typed."""

__all__ = [
    "PlanResult",
    "build_plan_report",
    "figure_attitude",
    "figure_margins",
    "figure_scp_history",
    "load_plan_result",
    "max_misalignment_deg",
    "plan_report",
    "port_misalignment_deg",
    "write_plan_report",
]

FloatArray = NDArray[np.float64]
_LATER_FIELDS: dict[str, Any] = {
    "tf_search_n_intervals": None, "created_utc": "", "solver_settings": {},
    "scp_settings": {}, "scp_history": [], "coarse_iterations": 0, "tf_search_converged": [],
    "scp_reason": "", "mode": "point", "fallback_solves": 0, "verification": "",
}
"""PlanSummary fields that older plan jobs did not write, with their stand-ins."""


# --------------------------------------------------------------------------------------
# the plan result, reloaded


@dataclass(frozen=True)
class PlanResult:
    """A plan directory as written by ``mpc-docking plan``, reloaded (nothing re-solved)."""

    result_dir: Path
    summary: PlanSummary
    extra: dict[str, Any]
    """Keys of summary.json that :class:`PlanSummary` does not know (newer plan jobs)."""
    arrays: dict[str, FloatArray]
    scenario: Scenario
    model: DockingModel
    resim: Resimulation
    """Built from the saved dense arrays and the verified figures of summary.json."""
    date: str
    absent: tuple[str, ...] = ()
    """Summary fields missing from summary.json (an older plan job): stand-ins are used."""

    def comparison(self) -> dict[int, tuple[FloatArray, FloatArray, FloatArray, FloatArray]]:
        """Fig. 4 grids: ``{N: (t_nodes, v, xa_nodes, m)}`` (the plan's own grid included)."""
        out = {}
        for key in self.arrays:
            if (m := re.fullmatch(r"cmp(\d+)_t", key)) is not None:
                n = int(m.group(1))
                out[n] = tuple(self.arrays[f"cmp{n}_{s}"] for s in ("t", "v", "xa", "m"))
        return out  # type: ignore[return-value]

    def search(self) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]] | None:
        """The free-final-time search ``(tf_s, cost, converged)``, if one was run (older
        summaries without the flags: all taken as converged)."""
        s = self.summary
        if not s.tf_search_tf_s:
            return None
        tf = np.asarray(s.tf_search_tf_s, dtype=float)
        flags = (np.asarray(s.tf_search_converged, dtype=bool) if s.tf_search_converged
                 else np.ones(tf.shape, dtype=bool))
        return tf, np.asarray(s.tf_search_cost, dtype=float), flags

    @property
    def solver_name(self) -> SolverName:
        """The convex solver of the plan (Clarabel if the summary names an unknown one)."""
        name = self.summary.solver
        return name if name in SOLVERS else "clarabel"

    @property
    def scp_settings(self) -> ScpSettings:
        """The SCP settings of the plan: saved ones, else this version's defaults."""
        saved = dict(self.summary.scp_settings)
        known = {f.name for f in fields(ScpSettings)}
        if "trust_weight_bounds" in saved:
            saved["trust_weight_bounds"] = tuple(saved["trust_weight_bounds"])
        try:
            return ScpSettings(**{k: v for k, v in saved.items() if k in known})
        except (TypeError, ValueError):
            return ScpSettings()


def load_plan_result(result_dir: Path) -> PlanResult:
    """Reload a plan directory: summary.json, trajectory.npz and the scenario copy.

    The report date is summary.json's ``created_utc`` if the plan job recorded one, else the
    file's modification time (UTC) -- so the same files always give the same report.  Files
    of older plan jobs, without the saved settings, SCP history and date, still load
    (:attr:`PlanResult.absent` lists what is missing).

    Raises
    ------
    FileNotFoundError
        If summary.json, trajectory.npz or the scenario file is missing.
    ValueError
        If summary.json is not a plan summary.
    ScenarioError
        If the scenario copy does not load.
    """
    result_dir = Path(result_dir)
    summary_path = require_file(result_dir / "summary.json", "plan")
    data: dict[str, Any] = json.loads(summary_path.read_text(encoding="utf-8"))
    known = {f.name for f in fields(PlanSummary)}
    absent = tuple(sorted(k for k in _LATER_FIELDS if k not in data))
    missing = sorted(known - set(data) - set(_LATER_FIELDS))
    if missing:
        raise ValueError(f"{summary_path}: not a plan summary (missing {', '.join(missing)})")
    date = report_date(data, summary_path)
    values: dict[str, Any] = {k: data.get(k, _LATER_FIELDS.get(k)) for k in known}
    values["created_utc"] = date
    summary = PlanSummary(**values)
    extra = {k: v for k, v in data.items() if k not in known}
    with np.load(require_file(result_dir / "trajectory.npz", "plan"),
                 allow_pickle=False) as npz:
        arrays = {k: np.asarray(npz[k], dtype=float) for k in npz.files}
    scenario_path = result_dir / "scenario.toml"
    if not scenario_path.is_file():
        scenario_path = require_file(Path(summary.scenario_file), "plan")
    scenario = load_scenario(scenario_path)
    model = docking_model(scenario)
    resim = Resimulation(
        t=arrays["t_dense"], x=arrays["x_dense"], xa_servicer=arrays["xa_servicer_dense"],
        xa_target=arrays["xa_target_dense"],
        docking_position_error_m=summary.docking_position_error_m,
        docking_velocity_error_mps=summary.docking_velocity_error_mps,
        min_separation_m=summary.min_separation_m, max_body_thrust_N=summary.max_body_thrust_N,
        max_torque_Nm=summary.max_torque_Nm,
    )
    return PlanResult(result_dir, summary, extra, arrays, scenario, model, resim, date, absent)


# --------------------------------------------------------------------------------------
# analysis figures (not in the paper)


def port_misalignment_deg(res: Resimulation, model: DockingModel) -> FloatArray:
    """Angle between the servicer port axis ``C R_S a_S`` and ``-C R_T a_T`` over time, deg
    (the port frames' axes, :mod:`mpc_docking.models.ports`)."""
    args = (res.t, model.mean_motion, model.attitude_frame)
    port_s, port_t = model.ports
    a = point_lvlh(res.xa_servicer[:, 3:], port_s.axis_body, *args)
    b = -point_lvlh(res.xa_target[:, 3:], port_t.axis_body, *args)
    angle: FloatArray = np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=1),
                                              np.einsum("ki,ki->k", a, b)))
    return angle


def port_roll_at_tf_rad(res: Resimulation, model: DockingModel) -> float:
    """The servicer's roll from the mated clocking about the port axis at tf, rad (signed,
    :func:`~mpc_docking.models.ports.relative_port_attitude`)."""
    R_S = rotation_matrix(res.xa_servicer[-1, 3:])
    R_T = rotation_matrix(res.xa_target[-1, 3:])
    return relative_port_attitude(R_S, R_T, *model.ports, model.roll_offset_rad)[1]


def max_misalignment_deg(model: DockingModel) -> float:
    """Largest port misalignment at which the docking points can meet outside the keep-out.

    With the points coincident, ``rho = C R_T d_T - C R_S d_S``, and ``|rho| >= r`` gives
    ``cos(angle) >= (r^2 - |d_S|^2 - |d_T|^2) / (2 |d_S| |d_T|)``, deg.
    """
    a = float(np.linalg.norm(model.port_servicer_body))
    b = float(np.linalg.norm(model.port_target_body))
    if a == 0.0 or b == 0.0:
        return 180.0
    c = (model.keepout_m**2 - a * a - b * b) / (2.0 * a * b)
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def rate_mismatch_degps(res: Resimulation) -> FloatArray:
    """Norm of ``R_S w_S - R_T w_T`` (body rates taken to the attitude reference frame), deg/s."""
    from scipy.spatial.transform import Rotation

    w_s = Rotation.from_quat(res.xa_servicer[:, 3:]).apply(res.xa_servicer[:, :3])
    w_t = Rotation.from_quat(res.xa_target[:, 3:]).apply(res.xa_target[:, :3])
    out: FloatArray = np.degrees(np.linalg.norm(w_s - w_t, axis=1))
    return out


def _in_view(ax: Any, *levels: float) -> None:
    """Widen a log y axis so the tolerance / limit lines ``levels`` are inside it."""
    lo, hi = ax.get_ylim()
    ax.set_ylim(min(lo, 0.5 * min(levels)), max(hi, 2.0 * max(levels)))


def figure_attitude(res: Resimulation, model: DockingModel, tol_deg: float,
                    rate_tol_degps: float = 0.1) -> Figure:
    """Port misalignment (deg) and rate mismatch (deg/s) on logarithmic axes with their
    capture tolerances, and the servicer's body rates (deg/s)."""
    fig = Figure(figsize=(7.0, 7.6), layout="constrained")
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
    angle = port_misalignment_deg(res, model)
    ax1.plot(res.t, angle, "-", color="k", lw=1.2, label=f"misalignment ({angle[-1]:.3g} deg "
             "at tf)")
    ax1.axhline(tol_deg, color="0.5", ls=":", lw=0.9, label=f"capture tol. {tol_deg:g} deg")
    ax1.axhline(max_misalignment_deg(model), color="tab:red", ls="--", lw=0.8,
                label="keep-out limit at docking")
    ax1.set_yscale("log")
    _in_view(ax1, tol_deg, max_misalignment_deg(model))
    ax1.set_ylabel("port misalignment [deg]")
    legend_above(ax1)
    rate = rate_mismatch_degps(res)
    ax2.plot(res.t, rate, "-", color="k", lw=1.2, label=f"|w_S - w_T| ({rate[-1]:.3g} deg/s "
             "at tf)")
    ax2.axhline(rate_tol_degps, color="0.5", ls=":", lw=0.9,
                label=f"capture tol. {rate_tol_degps:g} deg/s")
    ax2.set_yscale("log")
    _in_view(ax2, rate_tol_degps)
    ax2.set_ylabel("rate mismatch [deg/s]")
    legend_above(ax2, ncols=2)
    for i in range(3):
        ax3.plot(res.t, np.degrees(res.xa_servicer[:, i]), COMPONENT_STYLES[i], color="k",
                 lw=1.0, label=f"w{i + 1}")
    ax3.set_ylabel("servicer body rate [deg/s]")
    legend_above(ax3)
    ax3.set_xlabel("time t [s]")
    for ax in (ax1, ax2, ax3):
        ax.grid(alpha=0.3)
    return fig


def figure_margins(res: Resimulation, model: DockingModel, t_nodes: FloatArray, v: FloatArray,
                   m: FloatArray, min_separation_m: float) -> Figure:
    """Keep-out margin (m) and thrust / torque utilisation per body axis over time."""
    fig = Figure(figsize=(7.0, 7.6), layout="constrained")
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
    margin = np.linalg.norm(res.x[:, :3], axis=1) - model.keepout_m
    ax1.plot(res.t, margin, "-", color="k", lw=1.2,
             label=f"margin (minimum {min_separation_m - model.keepout_m:+.3g} m)")
    ax1.axhline(0.0, color="tab:red", lw=0.8, label="keep-out")
    ax1.axhline(TOLERANCES["min_separation_margin_m"], color="0.5", ls=":", lw=0.9,
                label="tolerance")
    legend_above(ax1)
    symlog_margin_axis(ax1, margin, -TOLERANCES["min_separation_margin_m"])
    ax1.set_ylabel("|rho| - (r_S + r_T) [m]")
    interval = np.clip(np.searchsorted(t_nodes, res.t, side="left") - 1, 0, len(v) - 1)
    R = body_to_lvlh(res.xa_servicer[:, 3:], res.t, model.mean_motion, model.attitude_frame)
    v_body = np.einsum("kji,kj->ki", R, v[interval])
    for i in range(3):
        ax2.plot(res.t, np.abs(v_body[:, i]) / model.max_thrust_N, COMPONENT_STYLES[i],
                 color="k", lw=1.0, label=f"axis {i + 1}")
        ax3.step(t_nodes[:-1], np.abs(m[:, i]) / model.max_torque_Nm, COMPONENT_STYLES[i],
                 where="post", color="k", lw=1.0, label=f"axis {i + 1}")
    for ax, what in ((ax2, "thrust |v_body,i| / v_max"), (ax3, "torque |m_i| / m_max")):
        ax.axhline(1.0, color="tab:red", lw=0.8)
        ax.set_ylim(0.0, 1.1 * max(1.0, float(ax.get_ylim()[1])))
        ax.set_ylabel(what)
        legend_above(ax)
    ax3.set_xlabel("time t [s]")
    for ax in (ax1, ax2, ax3):
        ax.grid(alpha=0.3)
    return fig


# --------------------------------------------------------------------------------------
# the plan report


def _sync_checks(res: PlanResult) -> list[tuple[str, str, str, bool]]:
    """A synchronized plan's terminal checks (port frames mated, rates matched at tf: what
    its verification tests, :data:`SYNC_TOLERANCES`); none for a point-mode plan."""
    if res.summary.mode != "synchronized":
        return []
    angle = float(np.radians(port_misalignment_deg(res.resim, res.model)[-1]))
    roll = abs(port_roll_at_tf_rad(res.resim, res.model))
    rate = float(np.radians(rate_mismatch_degps(res.resim)[-1]))
    a_tol, r_tol = SYNC_TOLERANCES["attitude_rad"], SYNC_TOLERANCES["rate_radps"]
    return [("Port misalignment at tf (constrained: synchronized plan)", f"{angle:.3g} rad",
             f"≤ {a_tol:g} rad", angle <= a_tol),
            ("Port roll at tf, from the mated clocking (constrained)", f"{roll:.3g} rad",
             f"≤ {a_tol:g} rad", roll <= a_tol),
            ("Angular-rate mismatch at tf, |R_S w_S - R_T w_T|", f"{rate:.3g} rad/s",
             f"≤ {r_tol:g} rad/s", rate <= r_tol)]


def _checks(res: PlanResult) -> list[tuple[str, str, str, bool]]:
    """The verification checks of A.3: ``(quantity, value, requirement, met)``."""
    s, mdl, tol = res.summary, res.model, TOLERANCES
    slack = 1.0 + 1e-6
    checks: list[tuple[str, str, str, bool]] = [
        ("Docking-point position error at tf, |rho + C R_S d_S - C R_T d_T|",
         f"{s.docking_position_error_m:.3g} m", f"≤ {tol['docking_position_error_m']:g} m",
         s.docking_position_error_m <= tol["docking_position_error_m"]),
        ("Docking-point relative velocity at tf", f"{s.docking_velocity_error_mps:.3g} m/s",
         f"≤ {tol['docking_velocity_error_mps']:g} m/s",
         s.docking_velocity_error_mps <= tol["docking_velocity_error_mps"]),
        ("Minimum separation |rho| over the continuous trajectory",
         f"{s.min_separation_m:.6f} m (margin {s.min_separation_m - s.keepout_m:+.2e} m)",
         f"≥ r_S + r_T - {-tol['min_separation_margin_m']:g} m = "
         f"{s.keepout_m + tol['min_separation_margin_m']:.6g} m",
         s.min_separation_m - s.keepout_m >= tol["min_separation_margin_m"]),
        ("Maximum body-axis thrust, max_t ||(C R_S)^T v||_inf", f"{s.max_body_thrust_N:.4g} N",
         f"≤ v_max = {mdl.max_thrust_N:g} N",
         s.max_body_thrust_N <= float(np.max(mdl.max_thrust_N)) * slack),
        ("Maximum torque, max ||m||_inf", f"{s.max_torque_Nm:.4g} N m",
         f"≤ m_max = {mdl.max_torque_Nm:g} N m", s.max_torque_Nm <= mdl.max_torque_Nm * slack),
        *_sync_checks(res),
        ("SCP convergence", s.status, "converged", s.status == "converged"),
        ("Verified (the plan job's verdict)", str(s.verified).lower(), "true", s.verified),
    ]
    return checks


def cost_tf_section(res: PlanResult) -> str:
    """The number of the J*(tf) page: 1.5 after the paper's Fig. 4, 1.4 when the plan has
    no grid comparison (``--compare ''``), so the section numbers run without a gap."""
    return "1.5" if len(res.comparison()) > 1 else "1.4"


def tf_search_words(res: PlanResult) -> tuple[str, State, str]:
    """Page 1's final-time reference: fixed, or what the search shows -- the best of the
    samples that converged, over which part of the range, and that it is not shown to be
    the best over the whole range when samples did not converge."""
    s, mu = res.summary, res.scenario.maneuver
    if not s.tf_free:
        return "fixed", "info", ""
    tf = np.asarray(s.tf_search_tf_s or [], dtype=float)
    ok = np.asarray(s.tf_search_converged or [True] * tf.size, dtype=bool)
    grid = f"N = {s.tf_search_n_intervals} search" if s.tf_search_n_intervals else "search"
    if not tf.size:
        return f"searched in [{mu.tf_min_s:g}, {mu.tf_max_s:g}] s", "info", ""
    where = (f"best of {int(ok.sum())} converged samples in [{tf[ok].min():.4g}, "
             f"{tf[ok].max():.4g}] s ({grid})" if ok.any() else "no sample converged")
    if ok.all():
        return where, "info", f"every sample of [{mu.tf_min_s:g}, {mu.tf_max_s:g}] s converged"
    return where, "warn", (f"{int((~ok).sum())} of {tf.size} samples did not converge: "
                              f"not shown to be the best over [{mu.tf_min_s:g}, "
                              f"{mu.tf_max_s:g}] s (section {cost_tf_section(res)})")


def _verdict_rows(res: PlanResult) -> tuple[list[RowLike], bool]:
    s, mdl = res.summary, res.model
    checks = _checks(res)
    rows: list[RowLike] = [Group("Verification checks")]
    rows += [[q, v, r, check_cell(ok)] for q, v, r, ok in checks]
    info = Cell("info", STYLE.muted)
    tf_how = (f"searched in [{res.scenario.maneuver.tf_min_s:g}, "
              f"{res.scenario.maneuver.tf_max_s:g}] s" if s.tf_free else "fixed")
    paper = s.paper_time_s if s.paper_time_s is not None else PAPER_TABLE2_S.get(s.N)
    # a fixed-tf plan has no search: its time is the solve at that tf
    what, which = ("tf search", "found") if s.tf_free else ("solve at the fixed tf", "fixed")
    informational = [
        ("Largest nonlinear violation of the discrete solution", f"{s.max_violation:.3g}",
         f"SCP tolerance {res.scp_settings.tol_violation:g}"),
        ("Cost J = mu_tf tf + mu_v int||v||² dt + mu_m int||m||² dt", f"{s.cost:.6g}", ""),
        ("Cost, thrust part int ||v||² dt", f"{s.cost_thrust:.6g} N² s", ""),
        ("Cost, torque part int ||m||² dt", f"{s.cost_torque:.6g} N² m² s", ""),
        ("Final time tf", f"{s.tf_s:.4f} s", tf_how),
        ("Delta-v, int ||v|| / M dt", f"{s.delta_v_mps:.5g} m/s", ""),
        ("SCP iterations", str(s.iterations),
         f"after {s.coarse_iterations} on the coarse grid" if s.coarse_iterations else ""),
        (f"Wall time of the plan (build, compile, {what})", f"{s.solve_time_s:.3f} s", ""),
        (f"Wall time of a warm re-solve at the {which} tf, measured separately afterwards",
         f"{s.resolve_time_s:.3f} s", "not part of the plan's time"),
        ("Wall time of both", f"{s.solve_time_s + s.resolve_time_s:.3f} s", ""),
    ]
    if paper is not None:
        informational += [
            (f"Paper's computing time for N = {s.N} (Table 2, OCPID-DAE1 SQP)", f"{paper:g} s",
             ""),
            ("Speed-up over the paper (different hardware)",
             f"\u00d7{paper / s.solve_time_s:.3g} (whole plan), "
             f"\u00d7{paper / s.resolve_time_s:.3g} (re-solve)",
             "")]
    else:
        informational.append(("Paper's computing time (Table 2)", "not listed for this N",
                              "Table 2 lists N = " + ", ".join(map(str, PAPER_TABLE2_S))))
    if s.mode != "synchronized":
        angle = float(port_misalignment_deg(res.resim, mdl)[-1])
        tol_deg = res.scenario.capture.attitude_tol_deg
        informational.append((
            "Port misalignment at tf (not constrained by a point-mode plan)",
            f"{angle:.3g} deg", f"a run's capture tolerance {tol_deg:g} deg; keep-out allows "
            f"≤ {max_misalignment_deg(mdl):.3g} deg"))
    rows.append(Group("Figures of the plan (informational)"))
    rows += [[q, v, r, info] for q, v, r in informational]
    return rows, all(ok for *_, ok in checks)


def _paper_figures(b: ReportBuilder, res: PlanResult) -> None:
    s, mdl, sim = res.summary, res.model, res.resim
    a = res.arrays
    b.figure_page("1.1 Fig. 1: relative motion of the docking points",
                  figure_docking_points(mdl, sim),
                  "Counterpart of Michael et al. (2013), Fig. 1, which shows the relative "
                  "position and velocity of the two docking points over the manoeuvre, both "
                  "reaching zero at the docking time tf. Drawn here from the dense re-simulation "
                  "of the plan's zero-order-hold controls on the continuous nonlinear model (not "
                  "from the optimizer's nodes): servicer-minus-target docking-point position "
                  "(top, m) and velocity (bottom, m/s) in target LVLH axes. "
                  + STYLE_NOTE.format(a="x", b="y", c="z"))
    b.figure_page("1.2 Fig. 2: controls in servicer body axes",
                  figure_controls(mdl, a["t"], a["v"], a["m"], a["xa"]),
                  "Counterpart of the paper's Fig. 2: position control (thrust, top, N) and "
                  "attitude control (torque, bottom, N m) in servicer body axes, constant over "
                  f"each of the N = {s.N} control intervals. The per-axis bounds "
                  f"±v_max = ±{mdl.max_thrust_N:g} N and ±m_max = ±{mdl.max_torque_Nm:g} N m "
                  "are dotted grey; when the controls stay well inside a bound the axis is "
                  "zoomed and the bound noted as off scale. "
                  + STYLE_NOTE.format(a="body axis 1", b="2", c="3"))
    b.figure_page("1.3 Fig. 3: trajectory in LVLH", figure_trajectory_3d(mdl, sim),
                  "Counterpart of the paper's Fig. 3. Left, on equal axes: the servicer's "
                  "centre-of-mass path in target LVLH (black), the keep-out sphere of radius "
                  f"r_S + r_T = {mdl.keepout_m:g} m (grey wireframe) and the servicer's port "
                  "direction at intermediate positions (blue). Right: a close-up at tf (equal "
                  "axes) with the target's docking vector d_T from its centre (red, solid) and "
                  "the servicer's d_S from its centre (blue, dash-dotted), which meet at the "
                  "docking point.")
    grids = res.comparison()
    if len(grids) > 1:
        b.figure_page("1.4 Fig. 4: thrust for different control grids",
                      figure_control_comparison(grids, mdl),
                      "Counterpart of the paper's Fig. 4, which compares the 1-position control "
                      "(body-axis-1 thrust) for control grids N = 50, 210 and 420 at the same "
                      "final time and finds it nearly independent of the grid. Here N = "
                      + ", ".join(map(str, sorted(grids))) + f" at tf = {s.tf_s:.2f} s, each "
                      "solved warm-started from the resampled plan. Line styles as in the "
                      "paper (N = 50 dashed, 210 dash-dotted, 420 solid; any other N dotted); "
                      "the grids also differ in grey level, width and markers (filled and "
                      "open alternately), so they stay apart in monochrome where they overlap.")
    search = res.search()
    if search is not None:
        n_sweep = s.tf_search_n_intervals or min(s.N, 50)
        mu = res.scenario.maneuver
        # the sub-heading says what the page's heading does not (the heading names the plot)
        fig = figure_cost_vs_tf(search[0], search[1], s.tf_s, converged=search[2],
                                title=f"J*(tf) of the {len(search[0])} samples of the "
                                      f"free-final-time search over [{mu.tf_min_s:g}, "
                                      f"{mu.tf_max_s:g}] s, N = {n_sweep}")
        cost = search[1][np.isfinite(search[1]) & search[2]]
        log = bool(cost.size and cost.min() > 0 and cost.max() > 20 * cost.min())
        if log:  # a bad early sample would flatten the interesting part on a linear axis
            fig.axes[0].set_yscale("log")
        n_bad = int(np.sum(~search[2]))
        b.figure_page(f"{cost_tf_section(res)} Optimal cost against the final time", fig,
                      ("Logarithmic cost axis (top). " if log else "")
                      + "No counterpart figure in the paper. J*(tf) of the fixed-final-time "
                      f"solves of the free-final-time search, all {len(search[0])} samples: a "
                      "coarse sweep over [tf_min, tf_max] from tf_max down, each point to "
                      "screening tolerances, capped, or abandoned when clearly worse than the "
                      "best so far, then a bounded Brent refinement around the best sample, on "
                      f"N = {n_sweep} intervals. Top: the {int(np.sum(search[2]))} converged "
                      "solves (optima, joined in tf order). "
                      + (f"Bottom, on their own axis: the {n_bad} capped or abandoned samples "
                         "(open circles), whose cost is no optimum, with the converged ones "
                         "in light grey for orientation. " if n_bad else "")
                      + tf_search_text(search[0], search[1], search[2],
                                       mu.tf_min_s, mu.tf_max_s)
                      + f"The dashed red line is the selected tf = {s.tf_s:.2f} s (Bolza weight "
                      f"mu_tf = {mdl.mu_tf:g} 1/s).")


def _target_rate_text(sim: Resimulation) -> str:
    """The target's body rates in words: constant (to 1e-6 deg/s) or their ranges."""
    w = np.degrees(sim.xa_target[:, :3])
    if float(np.max(np.ptp(w, axis=0))) <= 1e-6:
        return "constant, w = " + format_value(tuple(round(float(v), 6) for v in w[0])) + \
            " deg/s (torque-free, not drawn)"
    return "between " + ", ".join(f"{lo:.3g}..{hi:.3g}" for lo, hi in
                                  zip(w.min(axis=0), w.max(axis=0), strict=True)) + \
        " deg/s (w1, w2, w3; not drawn)"


def attitude_mode_text(res: PlanResult) -> str:
    """What the plan's docking conditions say about the ports and rates, by its mode."""
    if res.summary.mode == "synchronized":
        return ("This synchronized plan constrains both at tf: the port frames mated (axes "
                "opposed, roll included) and the angular velocities equal, verified on the "
                "re-simulation to "
                f"{SYNC_TOLERANCES['attitude_rad']:g} rad and "
                f"{SYNC_TOLERANCES['rate_radps']:g} rad/s (A.3); the red dashed line is the "
                "largest misalignment at which the docking points could meet outside the "
                f"keep-out ({max_misalignment_deg(res.model):.3g} deg), for scale.")
    return ("The paper's docking condition (point mode) matches the docking points only, not "
            "the port axes: with |d_S|, |d_T| and the keep-out radius of this scenario the "
            f"points can meet up to {max_misalignment_deg(res.model):.3g} deg apart (red "
            "dashed).")


def _analysis(b: ReportBuilder, res: PlanResult) -> None:
    mdl, sim, a, sc = res.model, res.resim, res.arrays, res.scenario
    b.figure_page("2.1 Attitude: port alignment and body rates",
                  figure_attitude(sim, mdl, sc.capture.attitude_tol_deg,
                                  sc.capture.rate_tol_degps),
                  "Not in the paper. Top (logarithmic): misalignment of the docking ports, the "
                  "angle between the servicer's port axis C R_S d_S and the reversed target "
                  "port axis -C R_T d_T (0 deg when the ports face each other); the dotted line "
                  f"is a run's capture tolerance attitude_tol_deg = "
                  f"{sc.capture.attitude_tol_deg:g} deg. " + attitude_mode_text(res)
                  + " Middle (logarithmic): the rate mismatch |R_S w_S - R_T w_T| with a run's "
                  f"capture tolerance rate_tol_degps = {sc.capture.rate_tol_degps:g} deg/s."
                  " Bottom: the servicer's body rates w.r.t. the attitude reference frame "
                  f"('{sc.attitude_frame}'), deg/s, from the dense re-simulation (the target's "
                  f"are {_target_rate_text(sim)}). " + STYLE_NOTE.format(a="w1", b="w2", c="w3"))
    keep_tol = -TOLERANCES["min_separation_margin_m"]
    sim_margin = np.linalg.norm(sim.x[:, :3], axis=1) - mdl.keepout_m
    b.figure_page("2.2 Constraint margins",
                  figure_margins(sim, mdl, a["t"], a["v"], a["m"], res.summary.min_separation_m),
                  "Not in the paper. Top: keep-out margin |rho| - (r_S + r_T) over the dense "
                  "re-simulation (symmetric-log axis, linear within "
                  f"±{margin_linthresh(sim_margin, keep_tol):.2g} m; negative ticks are inside "
                  "the sphere): the red line is zero, the dotted line the keep-out rule "
                  f"-{keep_tol:g} m (the same for plans and runs). Middle: "
                  "thrust utilisation |v_body,i| / v_max per servicer body axis (the interval's "
                  "LVLH thrust seen in the re-simulated attitude). Bottom: torque utilisation "
                  "|m_i| / m_max per interval. The red line at 1 is the bound. "
                  + STYLE_NOTE.format(a="axis 1", b="2", c="3"))
    add_geometry_views(b, sim, mdl, t_dock_s=res.summary.tf_s,
                       t_contact_s=float(sim.t[-1]), first=3, prefix="2",
                       source="the dense re-simulation",
                       position_tol_m=sc.capture.position_tol_m,
                       velocity_tol_mps=sc.capture.velocity_tol_mps)


def _history_value(value: object) -> str:
    if isinstance(value, bool | int | str) or value is None:
        return format_value(value)
    return f"{float(value):.3g}" if isinstance(value, float) else str(value)


def _scp_pages(b: ReportBuilder, res: PlanResult) -> None:
    history = [h for h in res.summary.scp_history if isinstance(h, dict)]
    if not history:
        return
    settings = res.scp_settings
    accepted = sum(bool(h.get("accepted", True)) for h in history)
    b.figure_page("A.4 SCP convergence", figure_scp_history(history, settings),
                  "Not in the paper. The successive convexification of the final plan (at the "
                  f"selected tf, N = {res.summary.N}), one point per iteration, {accepted} of "
                  f"{len(history)} accepted (rejected ones, whose merit did not decrease "
                  "enough, are red crosses). From the top: the merit (cost plus exact penalty "
                  "on virtual control and slacks) and its excess over the smallest accepted "
                  "merit; the predicted decrease of the convex model and the actual "
                  "decrease of the merit; the largest nonlinear constraint violation of the "
                  "iterate; the scaled step between iterates. Logarithmic axes (zero and "
                  "negative values are not drawn); dotted lines are the convergence "
                  "tolerances of the SCP settings (A.2), the decrease tolerance as the SCP "
                  "tests it: relative, tol_decrease x max(1, |merit|) of the iteration's "
                  "reference.")
    names = [f.name for f in fields(ScpIteration)]
    cols = [Column("it", 0.4, "right")] + [Column(n.replace("_", " "), 1.0, "right")
                                           for n in names]
    rows: list[list[CellLike]] = [
        [str(i + 1), *(_history_value(h.get(n)) for n in names)]
        for i, h in enumerate(history)]
    b.table_page("A.5 SCP iterations", cols, rows,
                 intro="The values behind section A.4, as saved in summary.json "
                       "(scp_history); times are wall times of the convex solves, s.")


def _fallback_note(s: PlanSummary) -> str:
    """How many subproblems the fallback solver solved again (empty when none)."""
    if not s.fallback_solves:
        return ""
    fallback = s.solver_settings.get("fallback") or {}
    n = s.fallback_solves
    return (f" ({n} subproblem{'s' if n != 1 else ''} solved again by the fallback solver "
            f"{fallback.get('name', '')}".rstrip() + ")")


def _settings_page(b: ReportBuilder, res: PlanResult) -> None:
    s, name = res.summary, res.solver_name
    saved = bool(s.solver_settings) and bool(s.scp_settings)
    if saved:
        rows: list[RowLike] = [
            Group(f"convex solver ({name})"),
            *settings_rows(s.solver_settings, SolverSettings, "solver"),
            Group("successive convexification"),
            *settings_rows(s.scp_settings, ScpSettings, "scp")]
        intro = ("The settings the plan job used, as saved in summary.json (solver_settings, "
                 "scp_settings).")
    else:
        rows = [Group(f"convex solver ({name})"),
                *dataclass_rows(default_settings(name), "solver"),
                Group("successive convexification"),
                *dataclass_rows(ScpSettings(), "scp")]
        intro = ("This summary.json predates saved settings (no solver_settings / "
                 "scp_settings): shown are this package version's defaults, which "
                 "mpc-docking plan uses (it has no options to change them); the plan may "
                 "have been computed with others.")
    b.table_page("A.2 Solver and SCP settings", PARAMETER_COLUMNS, rows, intro=intro)


def _cross_check(extra: dict[str, Any]) -> tuple[str, float] | None:
    """An IPOPT (or other NLP) cross-check of the plan saved in summary.json, if any."""
    for key in ("cross_check", "ipopt"):
        entry = extra.get(key)
        if isinstance(entry, dict) and "cost" in entry:
            return str(entry.get("solver", key)), float(entry["cost"])
    if "ipopt_cost" in extra:
        return "ipopt", float(extra["ipopt_cost"])
    return None


def plan_tolerances(capture: Capture, mode: str) -> Capture:
    """The tolerances a plan's terminal conditions are held to on page 1: those of its
    verification (:data:`TOLERANCES` for the docking points; in synchronized mode
    :data:`SYNC_TOLERANCES` for the ports -- axes and roll -- and rates, in deg), not the closed
    loop's capture tolerances -- page 1 and appendix A.3 apply one rule.  A point-mode plan
    does not constrain the ports and rates: they keep the capture tolerances, shown as what a
    run would need ("not required")."""
    out = replace(capture, position_tol_m=TOLERANCES["docking_position_error_m"],
                  velocity_tol_mps=TOLERANCES["docking_velocity_error_mps"])
    if mode != "synchronized":
        return out
    return replace(out, attitude_tol_deg=float(np.degrees(SYNC_TOLERANCES["attitude_rad"])),
                   roll_tol_deg=float(np.degrees(SYNC_TOLERANCES["attitude_rad"])),
                   rate_tol_degps=float(np.degrees(SYNC_TOLERANCES["rate_radps"])))


def convergence_words(res: PlanResult) -> str:
    """What "converged" means for this plan: the SCP's stopping test with its settings,
    and when they are looser than the defaults (the synchronized plans'), by how much."""
    cfg, default = res.scp_settings, ScpSettings()
    text = (f"Converged: predicted merit decrease below {cfg.tol_decrease:g} relative with "
            f"the nonlinear violation below {cfg.tol_violation:g}")
    if (cfg.tol_decrease, cfg.tol_violation) != (default.tol_decrease, default.tol_violation):
        text += (f" (looser than the point plans' {default.tol_decrease:g} and "
                 f"{default.tol_violation:g})")
    return text + "."


def plan_key_results(res: PlanResult,
                     counterpart: PlanResult | None = None) -> tuple[str, str, list[KeyResult]]:
    """Status, reason and the page-1 rows of a plan."""
    s, sc, sim = res.summary, res.scenario, res.resim
    angle = port_misalignment_deg(sim, res.model)
    rate = rate_mismatch_degps(sim)
    summary = {"docking_position_error_m": s.docking_position_error_m,
               "docking_velocity_error_mps": s.docking_velocity_error_mps,
               "attitude_error_deg": float(angle[-1]), "rate_error_degps": float(rate[-1]),
               "roll_error_deg": float(np.degrees(port_roll_at_tf_rad(sim, res.model))),
               **res.extra}
    criteria = capture_criteria(summary, plan_tolerances(sc.capture, s.mode), s.mode)
    rows = criterion_rows(criteria, "at tf (re-simulated)")
    if rows:
        rows[0] = replace(rows[0], reason=(
            (rows[0].reason + "; " if rows[0].reason else "") + "tolerances here: the plan's "
            "verification (A.3); a run's capture tolerance is "
            f"{sc.capture.position_tol_m:g} m"))
    verified = all(ok for q, *_, ok in _checks(res) if q != "SCP convergence")
    status = s.status + (", verified" if verified else ", NOT verified")
    reason = "" if verified else (
        f"not verified: {s.verification}" if s.verification
        else "the re-simulation does not meet the verification checks (A.3)"
        + ("; the job recorded 'verified' against older, looser tolerances (the keep-out "
           "rule was -1e-3 m for plans)" if s.verified else ""))
    if any(not c.required and not c.met for c in criteria):
        reason = ("Point mode (the paper's docking condition): the docking points meet; the "
                  "port axes and rates are not constrained by the plan. " + reason).strip()
    elif s.mode == "synchronized":
        reason = ("Synchronized mode: the port frames mated (axes opposed, roll included) and "
                  "the rates matched at tf, constrained. " + reason).strip()
    if s.status == "converged":
        reason = (reason + " " + convergence_words(res)).strip()
    margin = np.linalg.norm(sim.x[:, :3], axis=1) - res.model.keepout_m
    k = int(np.argmin(margin))
    tol = TOLERANCES["min_separation_margin_m"]
    contact = (f"at tf the centres are {margin[-1]:+.3g} m outside the sphere: the contact "
               "geometry, fixed by the docking points"
               + (" (the minimum is that contact, not a near miss of the approach)"
                  if k == margin.size - 1 else ""))
    rows.append(KeyResult("Minimum keep-out margin |rho| - (r_S + r_T)",
                          f"{s.min_separation_m - s.keepout_m:+.3g} m at t = {sim.t[k]:.4g} s",
                          f"≥ {tol:g} m (the keep-out rule of plans and runs)",
                          "ok" if s.min_separation_m - s.keepout_m >= tol else "fail", contact))
    rows.append(KeyResult("Delta-v, int ||v|| / M dt", f"{s.delta_v_mps:.4g} m/s"))
    mu = sc.maneuver
    split = (f"thrust {mu.mu_v * s.cost_thrust:.4g} ({pct(mu.mu_v * s.cost_thrust, s.cost)}), "
             f"torque {mu.mu_m * s.cost_torque:.4g} ({pct(mu.mu_m * s.cost_torque, s.cost)})")
    check = _cross_check(res.extra)
    ref = (f"{check[0]} J = {check[1]:.6g}; J/J_{check[0]} = {s.cost / check[1]:.6g}"
           if check is not None else "no IPOPT cross-check in this plan's files")
    rows.append(KeyResult("Cost J", f"{s.cost:.6g}", ref, "info", split))
    if counterpart is not None:
        c = counterpart.summary
        rows.append(KeyResult(
            f"Cost with the '{c.attitude_frame}' attitude model", f"{c.cost:.6g}",
            f"this plan's J / that J = {s.cost / c.cost:.4g}", "info",
            f"this model costs {pct(abs(s.cost - c.cost), c.cost)} "
            f"{'less' if s.cost < c.cost else 'more'} (N = {c.N}, tf = {c.tf_s:g} s)"))
    rows.append(KeyResult("Final time tf", f"{s.tf_s:.4f} s", *tf_search_words(res)))
    rows.append(KeyResult(
        "Compute: plan / warm re-solve / both", f"{s.solve_time_s:.3g} / "
        f"{s.resolve_time_s:.3g} / {s.solve_time_s + s.resolve_time_s:.3g} s",
        f"{s.iterations} SCP iterations, N = {s.N}", "info",
        "the re-solve is timed separately, after the plan"))
    rows.append(KeyResult("Largest nonlinear violation", f"{s.max_violation:.3g}",
                          f"≤ {res.scp_settings.tol_violation:g} (SCP tolerance)",
                          "ok" if s.max_violation <= res.scp_settings.tol_violation else "warn"))
    return status, reason, rows


def build_plan_report(res: PlanResult, provenance: Provenance | None = None, *,
                      counterpart: PlanResult | None = None) -> ReportBuilder:
    """All pages of the plan report of a reloaded plan (figures built in the report style).

    ``counterpart``: the plan of the same case with the other attitude model; the cost
    difference is then computed and shown on page 1.
    """
    s, sc = res.summary, res.scenario
    variant = ("synchronized, " if s.mode == "synchronized" else "") + \
        f"N = {s.N}, tf {'searched' if s.tf_free else f'{s.tf_s:g} s'}, {s.solver}, " \
        f"attitude '{s.attitude_frame}'"
    prov = provenance_or_default(provenance)
    with report_scaffold("plan", s.scenario, variant, prov, subject=sc.description,
                         keywords="docking, tumbling target, successive convexification") as b:
        status, reason, rows = plan_key_results(res, counterpart)
        cli = cli_override_text(res.extra, sc, fixed_tf_s=None if s.tf_free else s.tf_s,
                                verb="plan", scenario_file=s.scenario_file)
        facts = [
            ("Scenario", f"{s.scenario}: {sc.description or '—'} "
                         f"({display_path(s.scenario_file)})"),
            ("Problem", f"{sc.dof}-DOF docking, cost '{sc.maneuver.cost}', N = {s.N} "
                        f"intervals, solver {s.solver}" + _fallback_note(s)),
            ("Attitude model", ATTITUDE_MODEL_NOTE[s.attitude_frame]),
            ("Command line", cli),
            ("Plan computed", res.date),
            ("Report rendered by", f"mpc_docking {prov.package_version} (git "
                                   f"{prov.git_commit}), Python {prov.python}"),
        ]
        b.key_results_page(f"Docking plan: {s.scenario}", rows, status=status, reason=reason,
                           subtitle=(
            "Open-loop optimal docking to a tumbling target (Michael et al. 2013), solved by "
            "successive convexification and verified by re-simulation on the continuous "
            "nonlinear model."), facts=facts)
        _paper_figures(b, res)
        _analysis(b, res)
        scenario_page(b, sc, "Command-line options first (they override the scenario's "
                      "values).", overrides=cli_override_rows(
                          res.extra, sc, fixed_tf_s=None if s.tf_free else s.tf_s))
        _settings_page(b, res)
        verdict_rows, _passed = _verdict_rows(res)
        checks_page(b, "A.3 Outcome and verification", verdict_rows,
            intro="Checks on the dense re-simulation of the plan's controls on the continuous "
                  "nonlinear model (DOP853, rtol 1e-11), against the plan job's verification "
                  "tolerances; informational rows below them.",
            note="Thrust and torque bounds are checked with a relative slack of 1e-6, as the "
                 "plan job does. Wall times are of the machine that ran the plan.")
        _scp_pages(b, res)
    return b


def plan_report(result_dir: Path, *, provenance: Provenance | None = None) -> bytes:
    """The PDF report of a plan directory, as bytes (same files -> same bytes).

    Nothing is re-solved: see :func:`load_plan_result`.  ``provenance`` defaults to
    :func:`~mpc_docking.report.scaffold.collect_provenance`.
    """
    return build_plan_report(load_plan_result(result_dir), provenance).render()


def write_plan_report(result_dir: Path, out: Path | None = None, *,
                      provenance: Provenance | None = None) -> Path:
    """Write the plan report atomically to ``out`` (default ``result_dir / "report.pdf"``).

    On any error nothing is written: the report is rendered completely in memory first.
    """
    result_dir = Path(result_dir)
    return atomic_write_bytes(out or result_dir / "report.pdf",
                              plan_report(result_dir, provenance=provenance))
