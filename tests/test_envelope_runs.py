"""Envelope draws that the controller once lost, flown as the campaign flies them.

Slow tier (each run flies 600 s of closed loop, ~10 s).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from mpc_docking import load_scenario
from mpc_docking.campaign.runner import fly_draw
from mpc_docking.campaign.spec import CampaignSpec

ENVELOPE = Path(__file__).resolve().parents[1] / "scenarios" / "envelope.toml"


@pytest.mark.slow
def test_a_step_too_long_for_the_model_does_not_lose_the_window() -> None:
    """Draw 16 of seed 0 (2.4 deg/s, torque box 0.69 N m, 99 m off the port axis): its
    real-time SCP rejected every step from t = 0 at the configured trust weight and the
    plan only shifted until the window was lost (safe hold at t = 582 s).  With the trust
    region carried across control steps it docks at the scheduled time, every criterion
    within its tolerance."""
    spec = CampaignSpec(load_scenario(ENVELOPE), ENVELOPE.read_text(), str(ENVELOPE), 24, 0)
    _draw, _cell, result, error = fly_draw(spec, 16)
    assert not error and result is not None
    s = result.summary
    assert s.status == "docked", s.reason
    assert s.t_capture_s == pytest.approx(600.0)
    assert all(c["met"] for c in s.capture.values())
