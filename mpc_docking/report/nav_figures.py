"""The navigation page of the run report (``[navigation] mode = "filter"``): the filters'
estimate minus the truth with their 3-sigma envelopes, drawn from the per-step log (the
columns of :data:`~mpc_docking.sim.flight.navigation.NAV_LOG_KEYS`, at the step's start:
the estimate's time).  Matplotlib only; the function computes nothing but what it draws."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from mpc_docking.report.figures import fixed_layout, legend_above
from mpc_docking.report.plan_figures import COMPONENT_STYLES

__all__ = ["figure_navigation_errors"]

FloatArray = NDArray[np.float64]


def figure_navigation_errors(
    t: FloatArray, panels: list[tuple[str, FloatArray, FloatArray, tuple[str, ...]]], *,
    t_approach_s: float | None = None,
) -> Figure:
    """One panel per ``(ylabel, error (K, n), three_sigma (K, n), component labels)``: each
    component's estimate minus truth (black, the paper's line styles) inside its +-3-sigma
    envelope (grey); ``t_approach_s``: the end of the observation hold (dotted line)."""
    fig = Figure(figsize=(7.0, 2.2 * len(panels) + 0.6))
    axes = np.atleast_1d(fig.subplots(len(panels), 1, sharex=True))
    for ax, (label, err, sig, names) in zip(axes, panels, strict=True):
        for i, name in enumerate(names):
            style = COMPONENT_STYLES[i % len(COMPONENT_STYLES)]
            ax.plot(t, err[:, i], style, color="k", lw=1.0, label=name)
            ax.plot(t, sig[:, i], style, color="0.6", lw=0.8)
            ax.plot(t, -sig[:, i], style, color="0.6", lw=0.8)
        finite = np.concatenate([np.abs(err[np.isfinite(err)]), sig[np.isfinite(sig)]])
        if finite.size:  # the steady state in view: the prior's sigma would flatten it
            top = float(np.percentile(finite, 95)) * 1.5 or 1.0
            ax.set_ylim(-top, top)
        ax.set_ylabel(label)
        if t_approach_s is not None:
            ax.axvline(t_approach_s, color="tab:blue", ls=":", lw=0.8)
        legend_above(ax, ncols=len(names))
    axes[-1].set_xlabel("time t [s]")
    for ax in axes:
        ax.grid(True, lw=0.3)
    fixed_layout(fig)
    return fig
