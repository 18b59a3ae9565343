"""The per-run NEES consistency test (mpc_docking.nav.consistency) on synthetic filters
whose truth is known: errors drawn from the covariance (consistent), from twice and from
half of it, white and correlated in time as a closed loop's are; and the translation
filter's estimated input scale error (its NEES over a seeded Monte Carlo)."""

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


def test_the_input_scale_error_is_estimated_consistently() -> None:
    """A truth whose servicer is 2 % (1-sigma, drawn per run) lighter or heavier than the
    filter's mass, thrusting a known force: 60 runs of 200 steps of 2 s.  At five epochs the
    run-averaged NEES of [x, s] (7 dof) lies inside the chi-square interval of confidence
    1 - 0.01/5 (Bonferroni: 99 % overall) and at the end |s_hat - s| < 3 sigma in at least
    95 % of the runs, the scale's sigma well below its prior (thrust makes it observable)."""
    from scipy.stats import chi2

    from mpc_docking.models.hcw import hcw_discrete

    rng = np.random.default_rng(11)
    M, dt, steps, runs, sigma, sigma_s = 100.0, 2.0, 200, 60, 0.005, 0.02
    Ad, Bd = hcw_discrete(N_MEAN, M, dt)
    epochs = [20, 60, 100, 140, 199]
    nees = np.zeros((runs, len(epochs)))
    inside = 0
    final_sigma = []
    for r in range(runs):
        s_true = sigma_s * rng.standard_normal()
        kf = RelativeTranslationFilter(N_MEAN, M, 0.0, sigma_s)
        x = np.concatenate([10.0 * rng.standard_normal(3), 0.01 * rng.standard_normal(3)])
        kf.initialize(0.0, x + np.concatenate([sigma * rng.standard_normal(3),
                                               0.01 * rng.standard_normal(3)]),
                      np.diag([sigma**2] * 3 + [0.01**2] * 3))
        e_idx = 0
        for k in range(1, steps):
            u = 0.1 * rng.uniform(-1.0, 1.0, 3)
            x = Ad @ x + Bd @ u * (1.0 + s_true)
            kf.predict(k * dt, u)
            kf.update(x[:3] + sigma * rng.standard_normal(3), sigma**2 * np.eye(3))
            if k in epochs:
                e = np.concatenate([x - kf.x, [s_true - kf.input_scale]])
                nees[r, e_idx] = e @ np.linalg.solve(kf.augmented_covariance, e)
                e_idx += 1
        inside += abs(kf.input_scale - s_true) < 3.0 * np.sqrt(kf.input_scale_var)
        final_sigma.append(np.sqrt(kf.input_scale_var))
    alpha = 0.01 / len(epochs)
    lo, hi = chi2.ppf([alpha / 2, 1 - alpha / 2], 7 * runs) / runs
    for j in range(len(epochs)):
        assert lo <= nees[:, j].mean() <= hi, (epochs[j], nees[:, j].mean(), lo, hi)
    assert inside >= 0.95 * runs
    assert max(final_sigma) < 0.2 * sigma_s
    with pytest.raises(ValueError, match="input_scale_sigma"):
        RelativeTranslationFilter(N_MEAN, M, 0.0, -0.1)
