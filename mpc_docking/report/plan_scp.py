"""The SCP history figure of a plan report (A.4): merit, decreases against the decrease
tolerance as the SCP tests it (relative to the reference's merit), violation and step."""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from mpc_docking.opt.scp import ScpSettings
from mpc_docking.report.figures import legend_above

FloatArray = NDArray[np.float64]

__all__ = ["decrease_tolerance", "figure_scp_history"]


def decrease_tolerance(merit: FloatArray, accepted: NDArray[np.bool_],
                       tol_decrease: float) -> FloatArray:
    """The decrease tolerance each SCP iteration was tested against:
    ``tol_decrease * max(1, |merit of its reference|)`` (:func:`mpc_docking.opt.scp.solve_scp`),
    the reference being the last accepted iterate before it (the first iteration's
    reference, the initial guess, is not in the history: its own merit stands in)."""
    ref = np.empty_like(merit)
    current = float(merit[0]) if merit.size else np.nan
    for k, value in enumerate(merit):
        ref[k] = current
        if bool(accepted[k]) and np.isfinite(value):
            current = float(value)
    return tol_decrease * np.maximum(1.0, np.abs(ref))


def figure_scp_history(history: list[dict[str, Any]], settings: ScpSettings) -> Figure:
    """Merit, decreases, nonlinear violation and step per SCP iteration (log axes).

    Rejected iterations are marked by red crosses; the convergence tolerances are dotted.
    """
    it = np.arange(1, len(history) + 1)

    def col(name: str) -> FloatArray:
        return np.array([float(h.get(name, np.nan)) for h in history], dtype=float)

    accepted = np.array([bool(h.get("accepted", True)) for h in history])
    fig = Figure(figsize=(7.0, 8.6), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    merit, step, violation = col("merit"), col("step"), col("max_violation")
    predicted, actual = col("predicted_decrease"), col("actual_decrease")
    reference = merit[np.isfinite(merit) & (accepted if accepted.any() else True)]
    excess = merit - (reference.min() if reference.size else np.nan)
    panels: list[tuple[str, list[tuple[FloatArray, str, str]], float | None, str]] = [
        ("merit (penalized cost)", [(merit, "o-", "merit"),
                                    (excess, "s--", "merit - its minimum")], None, ""),
        ("decrease of the merit", [(np.abs(predicted), "o--", "|predicted|"),
                                   (np.abs(actual), "s-.", "|actual|")],
         settings.tol_decrease, "tol_decrease"),
        ("largest nonlinear violation", [(violation, "o-", "max violation")],
         settings.tol_violation, "tol_violation"),
        ("step (scaled)", [(step, "o-", "step")], settings.tol_step, "tol_step"),
    ]
    for ax, (label, series, tol, tol_name) in zip(axes, panels, strict=True):
        positive = False
        for values, fmt, name in series:
            ax.plot(it, values, fmt, color="k", lw=1.0, ms=3, label=name)
            positive |= bool(np.any(values[np.isfinite(values)] > 0))
        for k, (values, _fmt, _name) in enumerate(series):
            bad = ~accepted & np.isfinite(values) & (values > 0 if positive else True)
            if bad.any():
                ax.plot(it[bad], values[bad], "x", color="tab:red", ms=7, mew=1.5,
                        label="rejected" if k == 0 else None)
        if tol_name == "tol_decrease":  # relative to the reference's merit, as the SCP tests it
            rel = decrease_tolerance(merit, accepted, settings.tol_decrease)
            ax.step(it, rel, ":", where="mid", color="0.4", lw=1.1,
                    label=f"tol_decrease {settings.tol_decrease:g} x max(1, |merit|)"
                          f" ({rel[-1]:.2g} at the end)")
        elif tol is not None:
            ax.axhline(tol, color="0.5", ls=":", lw=0.9, label=f"{tol_name} {tol:g}")
        if positive:
            ax.set_yscale("log", nonpositive="mask")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        legend_above(ax, ncols=4)
    axes[-1].set_xlabel("SCP iteration")
    axes[-1].xaxis.get_major_locator().set_params(integer=True)
    return fig
