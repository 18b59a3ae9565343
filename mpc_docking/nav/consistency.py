"""Filter consistency of one run: the NEES of a filter against the truth, tested in time.

For a consistent filter each NEES sample ``e^T P^-1 e`` is chi-square with ``n`` degrees of
freedom (``n`` the error state's dimension).  Two figures of a run's samples
``eps_1 .. eps_K``:

* the fraction inside the two-sided chi-square interval of probability ``p`` (expected
  ``p`` whatever the samples' correlation, but a run's fraction scatters with it);
* the **time-average test** (Bar-Shalom, Li & Kirubarajan 2001, Sec. 5.4.2): the average
  ``eps_bar`` of ``K`` independent samples satisfies ``K eps_bar ~ chi2(K n)``.  The samples
  of a closed loop are not independent -- the filter's memory correlates them over tens of
  seconds -- so ``K`` is replaced by the effective sample size
  ``K_eff = K / tau`` with ``tau = 1 + 2 sum_k rho_k`` the integrated autocorrelation time of
  the series (Sokal's window: the smallest ``M >= c tau(M)``, ``c = 5``; the estimator of
  Goodman & Weare's ``emcee``).  The run is **consistent** when
  ``K_eff eps_bar`` lies inside the two-sided interval of probability
  :data:`RUN_PROBABILITY` of ``chi2(K_eff n)``: too high is an optimistic filter (its
  margins too small), too low a conservative one.

A filter that is slowly, persistently wrong (a parameter converging to a biased value with
a small covariance) gives a long autocorrelation time and a small ``K_eff``, so a wide
interval -- but its average is far outside any interval.  The test is approximate (the
chi-square of a correlated average is approximated by one of ``K_eff`` samples); it is the
per-run companion of the ensemble test over Monte Carlo runs.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.stats import chi2

FloatArray = NDArray[np.float64]

RUN_PROBABILITY = 0.99
"""Two-sided probability of the time-average test's interval: a run is called inconsistent
at the 1 % level, so that "consistent in at least 95 % of the runs" leaves room for the
test's own false alarms (measured on synthetic consistent filters, tests/
test_nav_consistency.py: 99 % pass with white samples, 88-92 % with a closed loop's
correlation, where ``tau`` estimated from 400 samples falls short of the truth's)."""

SOKAL_WINDOW = 5.0
"""Sokal's window constant ``c``: sum the autocorrelation up to ``M >= c tau``."""


def autocorrelation(x: ArrayLike) -> FloatArray:
    """The normalized autocorrelation ``rho_k`` (``rho_0 = 1``) of a series, by FFT; all ones
    for a constant series."""
    v = np.asarray(x, dtype=float).ravel()
    v = v - v.mean()
    n = v.size
    var = float(v @ v)
    if n == 0 or var == 0.0:
        return np.ones(max(n, 1))
    size = 1 << (2 * n - 1).bit_length()
    f = np.fft.rfft(v, size)
    acf = np.fft.irfft(f * np.conj(f), size)[:n]
    out: FloatArray = acf / acf[0]
    return out


def integrated_time(x: ArrayLike, c: float = SOKAL_WINDOW) -> float:
    """The integrated autocorrelation time ``tau`` (samples; 1 for white samples, at most
    the series' length) with Sokal's automatic window."""
    rho = autocorrelation(x)
    n = rho.size
    taus = 2.0 * np.cumsum(rho) - 1.0
    window = np.arange(n) >= c * taus
    m = int(np.argmax(window)) if np.any(window) else n - 1
    return float(min(max(taus[m], 1.0), n))


def nees_consistency(values: ArrayLike, dof: int, probability: float = 0.95,
                     run_probability: float = RUN_PROBABILITY) -> dict[str, object]:
    """The consistency figures of one run's NEES samples (module docstring): ``dof``,
    ``samples``, ``mean``, ``bounds`` (the per-sample two-sided interval of
    ``probability``), ``fraction_inside``, ``fraction_below_upper``, ``effective_samples``
    (``K_eff``), ``mean_bounds`` (the interval of the average, of ``run_probability``) and
    ``consistent`` with its ``verdict`` (``consistent``, ``optimistic``, ``conservative``);
    None values without samples."""
    v = np.asarray(values, dtype=float).ravel()
    v = v[np.isfinite(v)]
    lo, hi = (float(b) for b in chi2.ppf([(1 - probability) / 2, (1 + probability) / 2], dof))
    out: dict[str, object] = {"dof": int(dof), "samples": int(v.size), "bounds": [lo, hi],
                              "probability": float(probability),
                              "run_probability": float(run_probability)}
    if v.size == 0:
        return out | {"mean": None, "fraction_inside": None, "fraction_below_upper": None,
                      "effective_samples": None, "mean_bounds": None, "consistent": None,
                      "verdict": None}
    mean = float(v.mean())
    k_eff = max(1.0, v.size / integrated_time(v))
    m_lo, m_hi = (float(b) / k_eff for b in chi2.ppf(
        [(1 - run_probability) / 2, (1 + run_probability) / 2], dof * k_eff))
    verdict = ("optimistic" if mean > m_hi else "conservative" if mean < m_lo
               else "consistent")
    return out | {
        "mean": mean, "fraction_inside": float(np.mean((v >= lo) & (v <= hi))),
        "fraction_below_upper": float(np.mean(v <= hi)),
        "effective_samples": float(k_eff), "mean_bounds": [m_lo, m_hi],
        "consistent": verdict == "consistent", "verdict": verdict}
