"""The per-run NEES consistency test (mpc_docking.nav.consistency) on synthetic filters
whose truth is known: errors drawn from the covariance (consistent), from twice and from
half of it, white and correlated in time as a closed loop's are; and the translation
filter's input-dependent process noise."""

from __future__ import annotations

import numpy as np
import pytest

from mpc_docking.nav.consistency import integrated_time, nees_consistency
from mpc_docking.nav.translation import RelativeTranslationFilter

N_MEAN = 0.001062


def _ar1_nees(rng: np.random.Generator, steps: int, dof: int, phi: float,
              variance_ratio: float = 1.0) -> np.ndarray:
    """NEES of errors e_k = phi e_k-1 + sqrt(1 - phi^2) w_k (unit marginal covariance: a
    filter whose P is the truth's), scaled so that the true covariance is variance_ratio P."""
    e = np.zeros((steps, dof))
    e[0] = rng.standard_normal(dof)
    c = np.sqrt(1.0 - phi**2)
    for k in range(1, steps):
        e[k] = phi * e[k - 1] + c * rng.standard_normal(dof)
    out: np.ndarray = variance_ratio * np.sum(e * e, axis=1)
    return out


@pytest.mark.parametrize("phi", [0.0, 0.5, 0.9])
def test_integrated_time_of_an_ar1_series(phi: float) -> None:
    """tau of AR(1) is (1 + phi) / (1 - phi); 4000 samples: within 25 % (the estimator's
    spread at this length, about 2 sqrt(2 M / K) relative with the window M = 5 tau)."""
    rng = np.random.default_rng(1)
    e = np.zeros(4000)
    for k in range(1, 4000):
        e[k] = phi * e[k - 1] + np.sqrt(1 - phi**2) * rng.standard_normal()
    assert integrated_time(e) == pytest.approx((1 + phi) / (1 - phi), rel=0.25)
    assert integrated_time(np.ones(10)) == pytest.approx(10.0)  # one effective sample


@pytest.mark.parametrize(("dof", "phi"), [(6, 0.0), (6, 0.95), (8, 0.98)])
def test_a_consistent_filter_passes_and_a_wrong_one_fails(dof: int, phi: float) -> None:
    """Over 200 seeded runs of 400 samples: errors drawn from P pass the time-average test in
    at least 85 % of the runs (99 % nominal, less with strong correlation: tau estimated
    from 400 samples falls short of the truth's, so the interval is too narrow); errors of
    twice P's variance are judged optimistic, of half of it conservative, in at least 93 %
    of the runs (measured 96-100 %)."""
    rng = np.random.default_rng(5)
    verdicts: dict[float, list[str]] = {1.0: [], 2.0: [], 0.5: []}
    for _ in range(200):
        for ratio in verdicts:
            block = nees_consistency(_ar1_nees(rng, 400, dof, phi, ratio), dof)
            verdicts[ratio].append(str(block["verdict"]))
    assert np.mean([v == "consistent" for v in verdicts[1.0]]) >= 0.85
    assert np.mean([v == "optimistic" for v in verdicts[2.0]]) >= 0.93
    assert np.mean([v == "conservative" for v in verdicts[0.5]]) >= 0.93


def test_nees_block_without_samples_and_with_nan() -> None:
    empty = nees_consistency([], 6)
    assert empty["samples"] == 0 and empty["consistent"] is None
    block = nees_consistency([np.nan, 6.0, 5.0, 7.0, np.nan], 6)
    assert block["samples"] == 3 and block["mean"] == pytest.approx(6.0)
    lo, hi = block["bounds"]  # type: ignore[misc]
    assert lo == pytest.approx(1.2373, abs=1e-4) and hi == pytest.approx(14.449, abs=1e-3)


def test_process_noise_of_the_known_input_error() -> None:
    """q = q0 + (delta |u| / M)^2 dt / 3: the velocity block of Qd over a short step against
    the covariance of the velocity error that sampled input errors make (mass, scale and
    misalignment errors whose combined relative sigma is delta), within the sampling error
    of 20000 draws (3 sigma of a variance: 3 sqrt(2 / n))."""
    rng = np.random.default_rng(2)
    M, dt, q0 = 100.0, 0.5, 1e-13
    sm, ss, st = 0.02, 0.02, np.radians(0.5)
    delta = float(np.sqrt(sm**2 + ss**2 + 2 * st**2))
    kf = RelativeTranslationFilter(N_MEAN, M, q0, delta)
    u = np.array([0.06, -0.03, 0.02])
    n = 20000
    dv = np.empty((n, 3))
    for i in range(n):
        theta = st * rng.standard_normal(3)
        err = (sm * rng.standard_normal() * u + ss * rng.standard_normal(3) * u
               + np.cross(theta, u))
        dv[i] = err / M * dt
    sampled = float(np.trace(np.cov(dv.T)))
    Q1 = kf.matrices(dt)[2]
    modelled = (kf.process_psd(dt, u) - q0) * float(np.trace(Q1[3:, 3:]))
    assert modelled == pytest.approx(sampled, rel=3 * np.sqrt(2 / n) + 1e-3)
    assert kf.process_psd(dt, np.zeros(3)) == q0
    with pytest.raises(ValueError, match="thrust_error_sigma"):
        RelativeTranslationFilter(N_MEAN, M, q0, -0.1)
