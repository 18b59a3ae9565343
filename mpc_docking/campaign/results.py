"""Campaign results: the Parquet dataset, the resume check, the summary.

Layout of a campaign directory::

    campaign.json            the campaign's identity (scenario hash, runs, seed, mode, ...)
    scenario.toml            the scenario flown
    runs/part-<first>-<last>.parquet   one file per finished chunk (written atomically)
    summary.json             success rate (Wilson interval), counts, distributions
    report.pdf               the campaign report

A part file is written to a temporary name and renamed (:func:`mpc_docking.util.io.
atomic_write_bytes`), so a killed campaign leaves only complete parts; started again with
the same arguments it reads them, skips their runs and flies the rest.  Different
arguments are refused (:class:`CampaignMismatch`).
"""

from __future__ import annotations

import io
import json
import math
import re
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from mpc_docking.errors import MpcDockingError
from mpc_docking.sim.flight.records import success_status
from mpc_docking.util.io import atomic_write_bytes, atomic_write_text, write_json

_NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def reason_kind(reason: str) -> str:
    """A reason with its numbers as ``#``: the runs' reasons counted by kind (each run's
    figures made every reason its own entry)."""
    return _NUMBER.sub("#", reason)


CONFIDENCE = 0.95
WORST_RUNS = 10


class CampaignMismatch(MpcDockingError):
    """The directory holds a campaign with other arguments."""


def wilson_interval(successes: int, n: int, confidence: float = CONFIDENCE
                    ) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (Wilson 1927; Newcombe 1998, method 3).

    With ``p = k / n`` and ``z`` the two-sided normal quantile of ``confidence``::

        (p + z^2 / 2n +- z sqrt(p (1 - p) / n + z^2 / 4n^2)) / (1 + z^2 / n)

    ``(0, 1)`` for ``n = 0``.
    """
    from scipy.stats import norm

    if not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n, got {successes}, {n}")
    if n == 0:
        return 0.0, 1.0
    z = float(norm.ppf(0.5 + confidence / 2.0))
    p = successes / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2.0 * n)) / den
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n)) / den
    return max(0.0, centre - half), min(1.0, centre + half)


class ResultStore:
    """The campaign directory ``root`` (see the module docstring)."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.parts = self.root / "runs"

    def prepare(self, identity: dict[str, Any], scenario_text: str) -> None:
        """Start or resume: write ``campaign.json`` or check that it matches ``identity``."""
        path = self.root / "campaign.json"
        if path.exists():
            try:
                saved = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise CampaignMismatch(f"{path}: unreadable ({exc})") from exc
            diff = [k for k in sorted(set(saved) | set(identity))
                    if saved.get(k) != identity.get(k)]
            if diff:
                what = "; ".join(f"{k}: saved {saved.get(k)!r}, now {identity.get(k)!r}"
                                 for k in diff)
                raise CampaignMismatch(
                    f"{self.root} holds a campaign with other arguments ({what}); resume "
                    "with the same arguments or give another --out")
        else:
            if self.parts.exists() and any(self.parts.glob("part-*.parquet")):
                raise CampaignMismatch(f"{self.parts} has results but no campaign.json")
            write_json(path, identity)
            atomic_write_text(self.root / "scenario.toml", scenario_text)
        self.parts.mkdir(parents=True, exist_ok=True)
        for stale in self.parts.glob(".part-*.tmp"):  # a write cut by a kill
            stale.unlink(missing_ok=True)

    def part_files(self) -> list[Path]:
        """The finished part files, sorted by name."""
        return sorted(self.parts.glob("part-*.parquet")) if self.parts.exists() else []

    def write_part(self, rows: list[dict[str, Any]]) -> Path:
        """Write one chunk's rows as ``part-<first>-<last>.parquet`` atomically."""
        idx = [int(r["index"]) for r in rows]
        table = pa.Table.from_pylist(rows)
        i = table.schema.get_field_index("solve_times_ms")
        if i >= 0 and table.schema.field(i).type != pa.list_(pa.float64()):
            # a chunk of failed runs has only empty lists (type list<null>)
            table = table.set_column(i, "solve_times_ms",
                                     table.column(i).cast(pa.list_(pa.float64())))
        buf = io.BytesIO()
        pq.write_table(table, buf)
        return atomic_write_bytes(self.parts / f"part-{min(idx):06d}-{max(idx):06d}.parquet",
                                  buf.getvalue())

    def table(self) -> pa.Table | None:
        """All rows (sorted by index), or None before the first part."""
        files = self.part_files()
        if not files:
            return None
        table = pa.concat_tables([pq.read_table(f) for f in files], promote_options="default")
        return table.sort_by("index")

    def finished_indices(self) -> set[int]:
        """Indices of the runs already in the dataset."""
        files = self.part_files()
        out: set[int] = set()
        for f in files:
            out.update(int(i) for i in pq.read_table(f, columns=["index"])["index"].to_pylist())
        return out

    def count_status(self, status: str) -> int:
        """Rows with ``status``."""
        t = self.table()
        return 0 if t is None else sum(s == status for s in t["status"].to_pylist())


def json_safe(obj: Any) -> Any:
    """``obj`` with non-finite floats replaced by None (summary.json is strict JSON)."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _quantiles(values: np.ndarray) -> dict[str, float]:
    v = values[np.isfinite(values)]
    if v.size == 0:
        return {"n": 0}
    q = np.percentile(v, [5, 50, 95])
    return {"n": int(v.size), "min": float(v.min()), "p05": float(q[0]), "median": float(q[1]),
            "p95": float(q[2]), "max": float(v.max()), "mean": float(v.mean())}


def capture_margin(rows: dict[str, np.ndarray], tol: dict[str, float], mode: str) -> np.ndarray:
    """Largest error-to-tolerance ratio of each run (> 1: outside the capture box)."""
    ratios = [rows["docking_position_error_m"] / tol["position_tol_m"],
              rows["docking_velocity_error_mps"] / tol["velocity_tol_mps"]]
    if mode == "synchronized":
        ratios += [rows["attitude_error_deg"] / tol["attitude_tol_deg"],
                   rows["rate_error_degps"] / tol["rate_tol_degps"]]
        if tol.get("roll_tol_deg") is not None:  # not in a campaign flown before roll
            ratios.append(np.abs(rows["roll_error_deg"]) / tol["roll_tol_deg"])
    out: np.ndarray = np.nan_to_num(np.max(np.vstack(ratios), axis=0), nan=np.inf)
    return out


def _draw_text(cols: dict[str, list[Any]], i: int) -> str:
    """The draws that matter most for a run, in a few words."""
    def get(name: str) -> float:
        values = cols.get(name)
        return math.nan if values is None or values[i] is None else float(values[i])

    dpos = math.hypot(get("dpos_x_m"), get("dpos_y_m"), get("dpos_z_m"))
    dvel = math.hypot(get("dvel_x_mps"), get("dvel_y_mps"), get("dvel_z_mps"))
    text = f"|w_T| {get('target_rate_norm_degps'):.3g} deg/s, start offset {dpos:.3g} m, " \
        f"drift {1e3 * dvel:.3g} mm/s"
    axis = get("failed_axis")
    if math.isfinite(axis) and axis >= 0:
        text += (f", thruster axis {int(axis) + 1} at {100.0 * get('failure_remaining'):.0f} % "
                 f"from {get('failure_time_s'):.0f} s")
    return text


def campaign_summary(table: pa.Table, *, total: int, identity: dict[str, Any],
                     capture: dict[str, float], commands: dict[int, str]) -> dict[str, Any]:
    """``summary.json`` of a campaign: counts, success rate with its Wilson interval, the
    distributions, the solve-time p99 over all steps and the worst runs.

    ``commands``: the re-fly command of each index (for the worst runs).
    """
    cols = table.to_pydict()
    status = [str(s) for s in cols["status"]]
    reason = [str(r) for r in cols["reason"]]
    n = len(status)
    ok_status = success_status(identity.get("mode"))
    k = sum(s == ok_status for s in status)
    lo, hi = wilson_interval(k, n)
    num = {name: np.asarray(cols.get(name, [math.nan] * n), dtype=float) for name in (
        "docking_position_error_m", "docking_velocity_error_mps", "attitude_error_deg",
        "rate_error_degps", "roll_error_deg", "min_separation_m", "delta_v_mps", "cost",
        "fallbacks", "wall_time_s", "cpu_time_s", "solve_time_p99_ms")}
    steps = np.concatenate([np.asarray(v, dtype=float) for v in cols["solve_times_ms"]]
                           or [np.zeros(0)])
    margin = capture_margin(num, capture, str(identity.get("mode")))
    order = sorted(range(n), key=lambda i: (status[i] == ok_status, -margin[i]))
    worst = [{"index": int(cols["index"][i]), "seed": int(cols["seed"][i]),
              "status": status[i], "reason": reason[i],
              "capture_error_ratio": float(margin[i]), "draw": _draw_text(cols, i),
              "command": commands.get(int(cols["index"][i]), "")} for i in order[:WORST_RUNS]]
    by_reason = Counter(f"{s}: {reason_kind(r)}" if r else s
                        for s, r in zip(status, reason, strict=True))
    out: dict[str, Any] = json_safe({
        "campaign": identity,
        "runs_total": total, "runs_finished": n,
        "success_status": ok_status, "successes": k,
        "success_rate": k / n if n else math.nan,
        "success_rate_ci95": [lo, hi],
        "status_counts": dict(Counter(status).most_common()),
        "reason_counts": dict(by_reason.most_common(30)),
        "collisions": sum(s == "collision" for s in status),
        "errors": sum(s == "error" for s in status),
        "runs_with_time_budget_fallbacks": int(sum(
            1 for b in cols.get("budget_fallbacks", []) if b is not None and b > 0)),
        "capture_tolerances": capture,
        "distributions": {name: _quantiles(v) for name, v in num.items()},
        "solve_time_p99_all_steps_ms": float(np.percentile(steps, 99)) if steps.size
        else math.nan,
        "solve_steps": int(steps.size),
        "code_versions": dict(Counter(
            str(c) if c is not None else "unrecorded (flown before rows had a code column)"
            for c in cols.get("code", [None] * n)).most_common()),
        "worst_runs": worst,
        "navigation": navigation_summary(cols, status),
    })
    return out


def navigation_summary(cols: dict[str, list[Any]], status: list[str]) -> dict[str, Any] | None:
    """The campaign's navigation block (None without filter runs): how many runs flew the
    filter, their observation times, and per filter (and both) how many runs' NEES passed
    the time-average test (:func:`~mpc_docking.nav.consistency.nees_consistency`), how many
    were optimistic (the unsafe side) and conservative."""
    n = len(status)
    obs = np.asarray(cols.get("observation_s", [math.nan] * n), dtype=float)
    filtered = np.isfinite(obs)
    m = int(filtered.sum())
    if m == 0:
        return None
    out: dict[str, Any] = {"runs": m, "observation_s": _quantiles(obs[filtered])}
    both = np.ones(m, dtype=bool)
    for name in ("translation", "attitude"):
        ok = np.asarray(cols.get(f"nees_{name}_consistent", [math.nan] * n), dtype=float)
        opt = np.asarray(cols.get(f"nees_{name}_optimistic", [math.nan] * n), dtype=float)
        ok, opt = ok[filtered], opt[filtered]
        tested = np.isfinite(ok)
        good = tested & (ok == 1.0)
        both &= good
        out[f"nees_{name}"] = {
            "tested": int(tested.sum()), "consistent": int(good.sum()),
            "optimistic": int((tested & (opt == 1.0)).sum()),
            "conservative": int((tested & (ok == 0.0) & (opt == 0.0)).sum()),
            "mean": _quantiles(np.asarray(cols.get(f"nees_{name}_mean", [math.nan] * n),
                                          dtype=float)[filtered])}
    out["nees_both_consistent"] = int(both.sum())
    out["nees_both_consistent_fraction"] = float(both.mean())
    return out
