"""Replays of a campaign's worst runs (``mpc-docking replay CAMPAIGN_DIR --worst K``).

A campaign directory keeps one row per run, no trajectory.  The worst ``K`` rows
(:func:`worst_runs`) are flown again with the campaign's own machinery -- the
:class:`~mpc_docking.campaign.runner.CampaignSpec` rebuilt from the directory's
``campaign.json`` and ``scenario.toml`` (:func:`campaign_spec`; the identity must match, as
a resumed campaign's must), :func:`~mpc_docking.campaign.runner.fly_draw` for the run's
dispersed truth, :func:`~mpc_docking.campaign.runner.rows_equal` against the stored row --
into ``CAMPAIGN_DIR/replay/run-INDEX/`` with the run outputs ``campaign --only`` writes
there (:func:`~mpc_docking.jobs.run.write_run_outputs`) and the replay beside them.

The replay is drawn from the flight in memory with the run's *dispersed* scenario (its drawn
start, inertias): the directory's scenario.toml, as ``campaign --only`` writes it, is the
campaign's nominal scenario, so ``mpc-docking replay CAMPAIGN_DIR/replay/run-INDEX`` later
would start the first frame (t = 0) from the nominal start instead of the drawn one.

Order (:func:`worst_runs`): by status first -- collisions, safe holds, errors, timeouts,
not_dockable, any other unsuccessful status, then the successes (:data:`STATUS_ORDER`) --
then by the docking-point position error relative to its tolerance, largest first (a NaN
error counts as the largest), then by index.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mpc_docking.errors import ResultDirError

if TYPE_CHECKING:
    from mpc_docking.campaign.spec import CampaignSpec
    from mpc_docking.replay import VideoChoice

STATUS_ORDER = ("collision", "safe_hold", "error", "timeout", "not_dockable")
"""The statuses shown first, in this order; then the other unsuccessful ones, then the
campaign's success status."""


@dataclass(frozen=True)
class RankedRun:
    """One campaign row as ranked for a replay."""

    index: int
    status: str
    reason: str
    position_error_m: float
    position_ratio: float
    """Docking-point position error over its tolerance (inf for NaN)."""
    row: dict[str, Any]

    def describe(self) -> str:
        err = ("no docking error (not flown to the end)" if not math.isfinite(
            self.position_error_m) else f"docking-point error {self.position_error_m:.3g} m "
            f"= {self.position_ratio:.3g} x the tolerance")
        return f"run {self.index}: {self.status}" + (f" ({self.reason})" if self.reason
                                                      else "") + f"; {err}"


def _read_identity(directory: Path) -> dict[str, Any]:
    path = directory / "campaign.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise ResultDirError(f"{path}: unreadable ({exc})") from None
    except json.JSONDecodeError as exc:
        raise ResultDirError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno}); "
                             "the file is truncated or corrupt") from None
    keys = ("scenario_sha256", "runs", "seed", "mode", "solver", "grid", "time_budget_s")
    if not isinstance(data, dict) or any(k not in data for k in keys):
        raise ResultDirError(f"{path}: not a campaign's identity (needs {', '.join(keys)})")
    return data


def check_campaign_dir(directory: str | Path) -> Path:
    """The cheap checks of a campaign directory (no package beyond the standard library
    is imported): campaign.json an identity, scenario.toml present, finished runs.

    Raises
    ------
    ResultDirError
        Naming the file and the problem.
    """
    d = Path(directory)
    _read_identity(d)
    if not (d / "scenario.toml").is_file():
        raise ResultDirError(f"{d / 'scenario.toml'}: missing; the campaign's scenario is "
                             "needed to fly its runs again")
    parts = d / "runs"
    if not parts.is_dir() or not any(parts.glob("part-*.parquet")):
        raise ResultDirError(f"{parts}: no finished runs yet (no part-*.parquet)")
    return d


def campaign_spec(directory: str | Path) -> CampaignSpec:
    """The :class:`~mpc_docking.campaign.runner.CampaignSpec` that flew a campaign
    directory, rebuilt from campaign.json and scenario.toml (the arguments ``campaign``
    saved), its identity checked against the saved one.

    Raises
    ------
    ResultDirError
        A missing or damaged file, a scenario that does not load or is not the one flown
        (its hash), a solver that is not installed.
    """
    from mpc_docking.campaign.envelope import parse_grid_axis
    from mpc_docking.campaign.spec import CampaignSpec
    from mpc_docking.errors import MpcDockingError
    from mpc_docking.scenario import load_scenario

    d = check_campaign_dir(directory)
    saved = _read_identity(d)
    path = d / "scenario.toml"
    text = path.read_text(encoding="utf-8")
    try:
        scenario = load_scenario(path)
        budget = saved["time_budget_s"]
        spec = CampaignSpec(
            scenario=scenario, scenario_text=text, scenario_path=str(path),
            runs=int(saved["runs"]), seed=int(saved["seed"]), mode=saved["mode"],
            solver=saved["solver"], grid=tuple(parse_grid_axis(str(g)) for g in saved["grid"]),
            time_budget_s=None if budget == "scenario" else float(budget))
    except MpcDockingError as exc:
        raise ResultDirError(f"{d}: cannot rebuild the campaign ({exc})") from None
    except (TypeError, ValueError) as exc:
        raise ResultDirError(f"{d / 'campaign.json'}: not a campaign's identity "
                             f"({exc})") from None
    identity = spec.identity()
    diff = [k for k in sorted(set(saved) | set(identity)) if saved.get(k) != identity.get(k)]
    if diff:
        raise ResultDirError(f"{d}: campaign.json does not match the campaign rebuilt from it "
                             f"and scenario.toml (differs in {', '.join(diff)})")
    return spec


def campaign_rows(directory: str | Path) -> list[dict[str, Any]]:
    """Every stored row of a campaign directory, sorted by index.

    Raises
    ------
    ResultDirError
        A part file that is not Parquet or lacks the columns the ranking needs.
    """
    from mpc_docking.campaign.results import ResultStore

    d = check_campaign_dir(directory)
    try:
        table = ResultStore(d).table()
    except (OSError, ValueError) as exc:  # pyarrow's errors derive from these
        raise ResultDirError(f"{d / 'runs'}: a part file is unreadable or corrupt "
                             f"({' '.join(str(exc).split())[:200]})") from None
    if table is None:
        raise ResultDirError(f"{d / 'runs'}: no finished runs yet")
    rows: list[dict[str, Any]] = table.to_pylist()
    for name in ("index", "status", "docking_position_error_m"):
        if any(name not in r for r in rows[:1]):
            raise ResultDirError(f"{d / 'runs'}: the rows lack the column {name!r}")
    return rows


def worst_runs(rows: list[dict[str, Any]], k: int, *, position_tol_m: float,
               success: str) -> list[RankedRun]:
    """The ``k`` worst rows (module docstring: status, then the position error over its
    tolerance)."""
    ranked = []
    for r in rows:
        err = r.get("docking_position_error_m")
        err_f = float(err) if isinstance(err, int | float) else math.nan
        ratio = err_f / position_tol_m if math.isfinite(err_f) else math.inf
        ranked.append(RankedRun(int(r["index"]), str(r["status"]), str(r.get("reason") or ""),
                                err_f, ratio, r))

    def key(run: RankedRun) -> tuple[int, float, int]:
        if run.status in STATUS_ORDER:
            group = STATUS_ORDER.index(run.status)
        else:
            group = len(STATUS_ORDER) + (run.status == success)
        return group, -run.position_ratio, run.index

    return sorted(ranked, key=key)[:k]


@dataclass(frozen=True)
class ReplayedRun:
    """What replaying one campaign run gave."""

    run: RankedRun
    directory: Path
    paths: list[Path]
    matches_row: list[str]
    """The columns where the re-flight differs from the stored row (empty: identical)."""
    error: str
    """Why nothing was replayed (the re-flight raised), else empty."""


def replay_worst(directory: str | Path, k: int, out: str | Path | None = None, *,
                 html: bool = True, video: VideoChoice = "mp4", fps: int = 25,
                 seconds: float = 8.0, max_frames: int | None = None,
                 report: Callable[[str], None] = print,
                 progress: Callable[[str, int, int], None] | None = None
                 ) -> list[ReplayedRun]:
    """Fly the ``k`` worst runs of a campaign again and replay each into
    ``out/run-INDEX`` (default ``directory/replay``); ``report`` gets one line per step.

    Raises
    ------
    ResultDirError
        A damaged campaign directory (:func:`campaign_spec`, :func:`campaign_rows`).
    ValueError
        ``k`` outside ``[1, rows]``.
    """
    from mpc_docking.campaign.runner import fly_draw, result_row, rows_equal
    from mpc_docking.jobs.run import run_summary_dict, write_run_outputs
    from mpc_docking.replay import render_replay, require_replay, scene_of
    from mpc_docking.report.records import run_record
    from mpc_docking.sim.flight.records import success_status
    from mpc_docking.util.io import atomic_write_bytes, check_output_dir

    require_replay(html, video)
    d = Path(directory)
    spec = campaign_spec(d)
    rows = campaign_rows(d)
    if not 1 <= k <= len(rows):
        raise ValueError(f"--worst must lie in [1, {len(rows)}] (the campaign's finished "
                         f"runs), not {k}")
    root = Path(out) if out is not None else d / "replay"
    chosen = worst_runs(rows, k, position_tol_m=spec.scenario.capture.position_tol_m,
                        success=success_status(spec.mode))
    for run in chosen:
        check_output_dir(root / f"run-{run.index}", "run")
    done: list[ReplayedRun] = []
    for n, run in enumerate(chosen, 1):
        report(f"[{n}/{len(chosen)}] {run.describe()}: flying it again")
        draw, cell, result, error = fly_draw(spec, run.index)
        row = result_row(spec, draw, cell, result, error, math.nan)
        diff = rows_equal(run.row, row)
        report("  matches the campaign's row" if not diff else
               "  differs from the campaign's row: " + ", ".join(diff))
        target = root / f"run-{run.index}"
        if result is None:
            report(f"  the re-flight raised ({error}): no trajectory to replay")
            done.append(ReplayedRun(run, target, [], diff, error))
            continue
        summary = run_summary_dict(result, draw.scenario.source)
        scene = scene_of(run_record(summary, result.log, draw.scenario))
        files = render_replay(scene, html=html, video=video, fps=fps, seconds=seconds,
                              max_frames=max_frames, progress=progress)
        paths = write_run_outputs(result, draw.scenario, target)
        paths += [atomic_write_bytes(target / name, data) for name, data in files.items()]
        for p in paths:
            report(f"  wrote {p}")
        done.append(ReplayedRun(run, target, paths, diff, ""))
    return done
