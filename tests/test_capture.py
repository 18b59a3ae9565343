"""Capture statuses, the not-dockable certificates and the passively safe hold.

Quick tier: each closed loop here ends at t = 0 (not dockable) and flies only the safe
hold (one orbit of coast in the truth plant, ~1 s).
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpc_docking import cli, load_scenario
from mpc_docking.jobs.run import write_run_outputs
from mpc_docking.models.hcw import cw_state_transition
from mpc_docking.sim.capture import Alignment, capture_criteria, truth_criteria
from mpc_docking.sim.flight.manager import run_closed_loop
from mpc_docking.sim.flight.phases import capture_verdict
from mpc_docking.sim.flight.records import RUN_STATUSES
from mpc_docking.sim.safety import design_safe_hold, momentum_reason, translation_reason

SHORT = Path(__file__).resolve().parent / "data" / "short_docking.toml"


def test_capture_criteria_docked_only_when_every_one_holds() -> None:
    cap = load_scenario(SHORT).capture
    small, axis = np.full(3, 1e-4), np.array([0.0, 1.0, 0.0])
    c = capture_criteria(small, small, Alignment(14.3, 2.7, 40.0), axis, cap, "point")
    assert c["position_m"]["met"] and c["velocity_mps"]["met"]
    assert not c["attitude_deg"]["met"] and not c["attitude_deg"]["required"]
    assert not c["roll_deg"]["met"] and not c["roll_deg"]["required"]
    assert capture_verdict(c) is not None and capture_verdict(c)[0] == "point_reached"
    c = capture_criteria(small, small, Alignment(1.0, 0.05, -1.5), axis, cap, "synchronized")
    assert all(v["met"] and v["required"] for v in c.values())
    assert capture_verdict(c) == ("docked", f"all {len(c)} capture criteria hold")
    assert c["position_m"]["value"] == pytest.approx(math.sqrt(3) * 1e-4)
    assert c["attitude_deg"]["tolerance"] == cap.attitude_tol_deg
    # the split along / across the port axis: axial 1e-4, lateral sqrt(2) 1e-4
    assert c["axial_m"]["value"] == pytest.approx(1e-4, rel=1e-12)
    assert c["lateral_m"]["value"] == pytest.approx(math.sqrt(2) * 1e-4, rel=1e-12)
    assert c["roll_deg"]["value"] == 1.5  # the criterion is the roll's magnitude


def test_aligned_port_axes_with_a_wrong_roll_are_not_docked() -> None:
    """Port axes opposed, docking points and rates matched, the servicer rolled about its
    port axis by a little more than the tolerance: not docked (synchronized), while the
    same state with the roll inside the tolerance is; the truth's port alignment reads
    the roll back exactly."""
    from scipy.spatial.transform import Rotation

    from mpc_docking.guidance.docking import docking_model
    from mpc_docking.sim.capture import port_alignment
    from mpc_docking.sim.interface import PlantTruth
    from mpc_docking.sim.plant import plant_parameters_from_scenario

    sc = load_scenario(SHORT)
    params = plant_parameters_from_scenario(sc)
    model = docking_model(sc)
    port_s, port_t = params.ports
    q_t = Rotation.from_rotvec([0.3, -0.2, 0.9])
    w_t = np.array([0.01, 0.03, -0.02])
    for roll_deg, docked in ((0.0, True), (1.9, True), (-2.1, False), (5.0, False)):
        q_s = (q_t * Rotation.from_quat(model.mating)
               * Rotation.from_rotvec(np.radians(roll_deg) * port_s.axis_body))
        # the servicer's CoM where its port meets the target's, its rate the target's
        R_s, R_t = q_s.as_matrix(), q_t.as_matrix()
        rho = R_t @ port_t.position_body_m - R_s @ port_s.position_body_m
        w_s = R_s.T @ R_t @ w_t
        truth = PlantTruth(t=0.0, rho_lvlh=rho, rho_dot_lvlh=np.cross(R_t @ w_t, rho),
                           x_att_servicer=np.r_[w_s, q_s.as_quat()],
                           x_att_target=np.r_[w_t, q_t.as_quat()],
                           lvlh_from_eci=np.eye(3), omega_lvlh=np.zeros(3))
        al = port_alignment(truth, params)
        assert al.attitude_deg == pytest.approx(0.0, abs=1e-6)
        assert al.rate_degps == pytest.approx(0.0, abs=1e-12)
        assert al.roll_deg == pytest.approx(roll_deg, abs=1e-9)
        crit, _ = truth_criteria(truth, params, sc.capture, "synchronized")
        assert crit["position_m"]["value"] < 1e-12 and crit["velocity_mps"]["value"] < 1e-12
        assert (capture_verdict(crit) is not None) is docked, (roll_deg, crit["roll_deg"])


def test_a_docking_time_too_short_is_not_dockable_then_the_servicer_holds_safely() -> None:
    sc = load_scenario(SHORT)
    s = run_closed_loop(sc, t_dock=8.0).summary  # two control periods of 4 s
    assert s.status == "not_dockable"
    assert "cannot be reached in 8 s" in s.reason
    assert [e["kind"] for e in s.events] == ["not_dockable", "safe_hold"]
    assert s.steps == 0 and s.t_capture_s is None
    assert not s.capture["position_m"]["met"] and capture_verdict(s.capture) is None
    assert s.safe_hold["truth_min_separation_m"] >= s.keepout_m


@pytest.mark.parametrize("state", [
    [0.0, -2.6, 0.0, 0.0, 0.01, 0.0],  # along-track, closing
    pytest.param([2.5, 0.3, 0.0, -0.01, 0.0, 0.0], marks=pytest.mark.slow),  # radial
    pytest.param([0.5, -1.0, 2.3, 0.0, 0.004, -0.008], marks=pytest.mark.slow),  # oblique
])
def test_the_safe_hold_avoids_a_collision_course_checked_in_the_truth_plant(
        state: list[float]) -> None:
    """From ~2.5 m closing at ~1 cm/s the free drift would enter the keep-out within a
    minute; the hold burn keeps the truth outside it for a whole orbit."""
    sc = load_scenario(SHORT)
    x0 = np.array(state)
    sc = replace(sc, servicer=replace(sc.servicer, position_lvlh_m=tuple(x0[:3]),
                                      velocity_lvlh_mps=tuple(x0[3:])))
    n = sc.orbit.mean_motion_radps
    # without a burn the (HCW) drift collides
    coast = design_safe_hold(x0, mean_motion=n, mass_kg=sc.servicer.mass_kg, max_force_N=0.0,
                             control_period_s=sc.mpc.control_period_s)
    assert coast.predicted_min_separation_m < 2.0
    s = run_closed_loop(sc, t_dock=5.0).summary
    assert s.status == "not_dockable", s.reason
    hold = s.safe_hold
    assert float(np.linalg.norm(hold["burn_force_lvlh_N"])) > 0.0
    assert max(abs(f) for f in hold["burn_force_lvlh_N"]) <= sc.servicer.max_thrust_N
    assert hold["coast_s"] >= 2 * math.pi / n
    assert hold["truth_min_separation_m"] >= s.keepout_m
    assert s.min_separation_m >= s.keepout_m
    # the truth agrees with the CW prediction it was designed on (HCW model error only)
    assert hold["truth_min_separation_m"] == pytest.approx(
        hold["predicted_min_separation_m"], rel=0.05)


@settings(max_examples=15, deadline=None)
@given(st.floats(2.3, 30.0), st.floats(0.0, 2 * math.pi), st.floats(-0.02, 0.02),
       st.floats(-0.02, 0.02))
def test_the_hold_burn_never_predicts_less_separation_than_coasting(
        r: float, angle: float, vx: float, vy: float) -> None:
    n = 0.00106
    x0 = np.array([r * math.sin(angle), -r * math.cos(angle), 0.0, vx, vy, 0.0])
    kw = dict(mean_motion=n, mass_kg=100.0, control_period_s=2.0)
    coast = design_safe_hold(x0, max_force_N=0.0, **kw)
    hold = design_safe_hold(x0, max_force_N=0.1, **kw)
    assert hold.predicted_min_separation_m >= coast.predicted_min_separation_m
    assert float(np.linalg.norm(hold.force_lvlh_N)) <= 0.1
    # the predicted minimum is the minimum over the burn and one orbit of the CW drift
    assert hold.coast_s == pytest.approx(2 * math.pi / n)
    assert hold.predicted_min_separation_m <= r + 1e-12


@settings(max_examples=30, deadline=None)
@given(st.floats(0.5, 50.0), st.floats(1e-4, 1e-2), st.sampled_from([0.98, 1.02]))
def test_the_translation_certificate_is_tight_for_the_double_integrator(
        distance: float, accel: float, factor: float) -> None:
    """Rest to rest over ``distance`` with ``|a| <= accel`` takes ``2 sqrt(d / a)``
    (bang-bang); with a negligible mean motion the certificate fires 2 % below that time
    and never 2 % above it (it is only a necessary condition: it must never fire for a
    feasible case)."""
    t_min = 2.0 * math.sqrt(distance / accel)
    xc = np.array([distance, 0.0, 0.0, 0.0, 0.0, 0.0])
    reason = translation_reason(np.zeros(6), xc, dr_m=0.0, dv_mps=0.0,
                                time_left_s=factor * t_min, mean_motion=1e-9,
                                max_accel_mps2=accel)
    assert bool(reason) == (factor < 1.0), reason


def test_the_translation_certificate_never_fires_on_a_reachable_hcw_state() -> None:
    """A state reached by an admissible control (HCW, |a| <= A) is never declared
    unreachable: drive the CW dynamics with a random bounded control and ask."""
    rng = np.random.default_rng(3)
    n, A, T, K = 0.00106, 1e-3, 400.0, 200
    for _ in range(5):
        x = rng.normal(0.0, [5.0, 5.0, 5.0, 0.01, 0.01, 0.01])
        x0 = x.copy()
        h = T / K
        for _k in range(K):
            a = rng.normal(size=3)
            a *= A * rng.uniform(0.5, 1.0) / np.linalg.norm(a)
            # exact ZOH of the CW dynamics over h (Phi and its integral by a fine sum)
            x = cw_state_transition(n, h) @ x + sum(
                cw_state_transition(n, h - (j + 0.5) * h / 20)[:, 3:] @ a * h / 20
                for j in range(20))
        assert translation_reason(x0, x, dr_m=0.0, dv_mps=0.0, time_left_s=T,
                                  mean_motion=n, max_accel_mps2=A * 1.001) == ""


def test_the_momentum_certificate() -> None:
    J = np.array([1000.0, 2000.0, 1000.0])
    # 3.4 deg/s to match with 1 N m per axis: 59 N m s need 34 s at least (sqrt 3 N m)
    w = math.radians(3.4)
    kw = dict(inertia_servicer=J, rate_servicer_radps=np.zeros(3), rate_target_at_dock_radps=w,
              rate_tol_radps=0.0, max_torque_Nm=1.0)
    t_min = 1000.0 * w / math.sqrt(3.0)
    assert "to gain" in momentum_reason(time_left_s=0.99 * t_min, **kw)
    assert momentum_reason(time_left_s=1.01 * t_min, **kw) == ""


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_the_momentum_certificate_counts_the_servicers_own_spin(axis: int) -> None:
    """A servicer that starts spinning (33 deg/s about one axis, 2000 kg m^2) must shed
    what the target's rate does not need, whatever the axis: with 1 N m per axis that takes
    (|H_0| - lambda_max |w_T|) / (sqrt 3 N m) at least; its spin never counts as help."""
    J = np.array([1000.0, 2000.0, 1500.0])
    w0 = np.zeros(3)
    w0[axis] = math.radians(33.0)
    w_t = math.radians(2.0)
    kw = dict(inertia_servicer=J, rate_servicer_radps=w0, rate_target_at_dock_radps=w_t,
              rate_tol_radps=0.0, max_torque_Nm=1.0)
    t_min = (J[axis] * w0[axis] - 2000.0 * w_t) / math.sqrt(3.0)
    assert "to shed" in momentum_reason(time_left_s=0.99 * t_min, **kw)
    assert momentum_reason(time_left_s=1.01 * t_min, **kw) == ""


@pytest.mark.parametrize("case", [pytest.param("not_dockable", marks=pytest.mark.slow),
                                  "empty_log_error"])
def test_every_status_writes_its_summary_and_a_report(tmp_path: Path, case: str,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """A run that ends at t = 0 -- not dockable, or the controller cannot even be built
    (an ``error`` with an empty log) -- still writes summary.json, log.npz and a report that
    says what happened."""
    from pypdf import PdfReader

    sc = load_scenario(SHORT)
    if case == "empty_log_error":
        from mpc_docking.sim.flight import manager

        def broken(*a: object, **k: object) -> None:
            raise RuntimeError("injected: cannot build the controller")
        monkeypatch.setattr(manager, "MpcController", broken)
    result = run_closed_loop(sc, t_dock=5.0)
    s = result.summary
    assert s.status in RUN_STATUSES and s.status == (
        "not_dockable" if case == "not_dockable" else "error")
    paths = write_run_outputs(result, sc, tmp_path)
    assert {p.name for p in paths} >= {"summary.json", "log.parquet", "report.pdf"}
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == s.status and summary["reason"] == s.reason
    assert set(summary["capture"]) == {
        "position_m", "velocity_mps", "attitude_deg", "rate_degps", "roll_deg", "axial_m",
        "lateral_m", "closing_mps", "lateral_velocity_mps"}
    assert isinstance(summary["events"], list) and "faults" in summary
    text = " ".join(page.extract_text() for page in PdfReader(tmp_path / "report.pdf").pages)
    assert s.status in text


@pytest.mark.slow
def test_cli_run_with_an_impossible_tf_writes_a_not_dockable_result(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "short"
    assert cli.main(["run", str(SHORT), "--tf", "5", "--out", str(out)]) == cli.EXIT_FAILURE
    printed = capsys.readouterr().out
    assert "NOT_DOCKABLE" in printed and "Traceback" not in printed
    assert json.loads((out / "summary.json").read_text())["status"] == "not_dockable"
    assert (out / "report.pdf").is_file()


def test_cli_run_with_an_absurd_tf_is_bad_input(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    absurd = tmp_path / "absurd"
    assert cli.main(["run", str(SHORT), "--tf", "1e9", "--out", str(absurd)]) == cli.EXIT_USAGE
    err = capsys.readouterr().err
    assert err.startswith("error: --tf:") and "control steps" in err
    assert not absurd.exists()
