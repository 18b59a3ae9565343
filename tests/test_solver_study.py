"""The solver study (``compare-solvers``): profiles, variants, re-solved corpora, the CLI."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from mpc_docking.cli import main
from mpc_docking.opt.problem import Scaling, SubproblemSpec, data_from_record
from mpc_docking.studies.solver_study import (
    Corpus,
    performance_profile,
    resolve_corpus,
    solved,
    subsample,
    summarize,
    variants,
)

DATA = Path(__file__).resolve().parent / "data"


def _row(record: int, variant: str, t: float, ok: bool = True) -> dict[str, object]:
    return {"mode": "point", "record": record, "variant": variant, "status": "optimal",
            "total_time_s": t, "objective_gap": 0.0 if ok else 1.0, "max_violation": 0.0}


def test_performance_profile_by_hand() -> None:
    # problem 0: a 1 s, b 2 s; problem 1: a 4 s, b 1 s; problem 2: a solves, b fails
    rows = [_row(0, "a", 1.0), _row(0, "b", 2.0), _row(1, "a", 4.0), _row(1, "b", 1.0),
            _row(2, "a", 3.0), _row(2, "b", 1.0, ok=False)]
    tau, prof = performance_profile(rows, ["a", "b"])
    at = {t: i for i, t in enumerate(tau)}
    assert tau[0] == 1.0 and tau[-1] == pytest.approx(4.0)
    assert prof["a"][at[1.0]] == pytest.approx(2 / 3)  # fastest on problems 0 and 2
    assert prof["b"][at[1.0]] == pytest.approx(1 / 3)
    i2 = int(np.searchsorted(tau, 2.0))
    assert prof["b"][i2] == pytest.approx(2 / 3) and prof["b"][-1] == pytest.approx(2 / 3)
    assert prof["a"][-1] == pytest.approx(1.0)
    assert not solved(rows[-1])


def test_absent_optional_solvers_are_skipped() -> None:
    vs, skipped = variants(["osqp", "clarabel", "no-such-solver"])
    names = [v.name for v in vs]
    assert names[:4] == ["osqp", "osqp-cold", "osqp-nopolish", "osqp-tight"]
    assert "clarabel" in names and skipped == ["no-such-solver"]


def test_a_recorded_corpus_is_re_solved_against_the_reference() -> None:
    z = np.load(DATA / "tumbling_mpc_subproblems.npz")
    spec = SubproblemSpec(**{k[5:]: (z[k].item() if z[k].dtype.kind != "U" else str(z[k]))
                             for k in z.files if k.startswith("spec_")})
    records = [data_from_record({f.split("/")[1]: z[f] for f in z.files
                                 if f.startswith(f"k{i:05d}/")}) for i in range(2)]
    vs, _ = variants(["clarabel", "osqp"])
    rows = resolve_corpus(Corpus("point", spec, Scaling(), records), vs)
    assert len(rows) == 2 * len(vs)
    s = summarize(rows, [v.name for v in vs])
    # Clarabel at 1e-8 against Clarabel at 1e-10: every record solved, gap << 1e-5
    assert s["clarabel"]["solved"] == 2 and s["clarabel"]["objective_gap"]["max"] < 1e-7
    assert all(r["total_time_s"] >= r["solver_time_s"] for r in rows if solved(r))


def test_cli_rejects_bad_modes_cleanly(capsys: pytest.CaptureFixture[str],
                                       tmp_path: Path) -> None:
    code = main(["compare-solvers", str(DATA / "short_docking.toml"), "--modes", "nope",
                 "--out", str(tmp_path)])
    assert code != 0
    assert "--modes" in capsys.readouterr().err


@pytest.mark.parametrize("n,k", [(453, 100), (10, 3), (10, 10), (10, 0), (5, 9), (1, 1), (7, 2)])
def test_subsample_spreads_the_kept_records_evenly(n: int, k: int) -> None:
    idx = subsample(n, k)
    if k == 0 or k >= n:
        assert idx == list(range(n))
        return
    assert len(idx) == k and idx[0] == 0 and idx[-1] == n - 1
    gaps = np.diff(idx)
    assert gaps.min() >= 1 and gaps.max() - gaps.min() <= 1  # even spacing, rounded


def test_the_legacy_osqp_variant_is_the_backend_without_the_new_settings() -> None:
    from mpc_docking.opt.backends.osqp import OsqpBackend
    from mpc_docking.studies.solver_study import _subproblem

    vs, _ = variants(["osqp"])
    legacy = next(v for v in vs if v.name == "osqp-legacy")
    z = np.load(DATA / "tumbling_mpc_subproblems.npz")
    spec = SubproblemSpec(**{k[5:]: (z[k].item() if z[k].dtype.kind != "U" else str(z[k]))
                             for k in z.files if k.startswith("spec_")})
    sub = _subproblem(Corpus("point", spec, Scaling(), []), legacy)
    backend = sub.backend(legacy.settings)
    assert isinstance(backend, OsqpBackend)
    assert backend.row_scale == {} and backend.kkt_steps is None
    assert OsqpBackend().kkt_steps is not None and OsqpBackend().row_scale


def test_cli_rejects_a_negative_max_subproblems_cleanly(capsys: pytest.CaptureFixture[str],
                                                        tmp_path: Path) -> None:
    code = main(["compare-solvers", str(DATA / "short_docking.toml"), "--max-subproblems",
                 "-1", "--out", str(tmp_path)])
    assert code != 0
    assert "--max-subproblems" in capsys.readouterr().err


def test_saved_study_re_renders_from_its_json_and_csv(tmp_path: Path) -> None:
    """write_outputs -> load_outputs gives back the rows, summary and variants, so the PDF
    can be re-rendered without re-solving; page 1 names the fastest median and the fastest
    variant that solved every subproblem (not an 'accurate' one that missed some)."""
    from pypdf import PdfReader

    from mpc_docking import load_scenario
    from mpc_docking.studies.solver_study import (
        StudyResult,
        load_outputs,
        report_pdf,
        write_outputs,
    )

    vs, _ = variants(["clarabel", "osqp"])
    vs = [v for v in vs if v.name in ("clarabel", "osqp")]
    rows = [{**_row(k, "clarabel", 0.02 + 0.001 * k), "solver_time_s": 0.01, "iterations": 17,
             "thrust_difference_N": 0.0, "detail": ""} for k in range(3)]
    rows += [{**_row(k, "osqp", 0.01, ok=k != 2), "solver_time_s": 0.005, "iterations": 25,
              "thrust_difference_N": 0.0, "detail": ""} for k in range(3)]
    result = StudyResult(rows=rows, summary=summarize(rows, ["clarabel", "osqp"]),
                         closed_loop=[], variants=vs, skipped=[], corpus_sizes={"point": 3},
                         recorded_sizes={"point": 3})
    sc = load_scenario(DATA / "short_docking.toml")
    write_outputs(result, sc, tmp_path)
    import pandas as pd

    table = pd.read_parquet(tmp_path / "comparison.parquet")  # the same rows, typed
    assert table.to_dict("records") == rows
    assert table["iterations"].dtype.kind == "i" and table["total_time_s"].dtype.kind == "f"
    back = load_outputs(tmp_path)
    assert back.summary == result.summary and back.corpus_sizes == {"point": 3}
    assert [v.name for v in back.variants] == ["clarabel", "osqp"]
    assert [(r["record"], r["variant"], r["total_time_s"]) for r in back.rows] == [
        (r["record"], r["variant"], r["total_time_s"]) for r in rows]
    # the corridor flies point mode: point_reached is its success (it was held against docked)
    loop = [{"mode": mode, "solver": "clarabel", "status": status, "reason": "", "cost": 1.0,
             "fallbacks": 0, "step_time_median_ms": 1.0, "step_time_p95_ms": 2.0,
             "docking_position_error_m": 0.0, "docking_velocity_error_mps": 0.0,
             "attitude_error_deg": 0.0, "rate_error_degps": 0.0}
            for mode, status in (("corridor", "point_reached"), ("synchronized", "docked"))]
    back = dataclasses.replace(back, closed_loop=loop)
    (tmp_path / "again.pdf").write_bytes(report_pdf(back, sc))
    text = PdfReader(tmp_path / "again.pdf").pages[0].extract_text()
    flat = " ".join(text.split())
    assert ("closed loop / clarabel (corridor / synchronized) point_reached / docked "
            "point_reached / docked met") in flat, flat
    # the verdict per corpus: the fastest that solves all wins; a faster one that leaves
    # records unsolved is named with how many
    assert "point (3 subproblems): clarabel wins among the variants that solve all" in flat
    assert "osqp is faster (0.48 x) but leaves 1 of 3 unsolved" in flat, flat


def test_page_one_names_the_commit_machine_and_versions(tmp_path: Path) -> None:
    """The study records where and with what it ran (kept through a re-render) and says
    so on page 1, beside the settings table's page."""
    from pypdf import PdfReader

    from mpc_docking import load_scenario
    from mpc_docking.studies.solver_study import (
        StudyResult,
        load_outputs,
        study_provenance,
        write_outputs,
    )

    vs = [v for v in variants(["clarabel"])[0] if v.name == "clarabel"]
    rows = [{**_row(k, "clarabel", 0.02), "solver_time_s": 0.01, "iterations": 17,
             "thrust_difference_N": 0.0, "detail": ""} for k in range(2)]
    prov = study_provenance()
    assert set(prov) == {"git_commit", "machine", "python", "versions", "date_utc"}
    assert prov["versions"]["clarabel"] != "not installed"
    result = StudyResult(rows=rows, summary=summarize(rows, ["clarabel"]), closed_loop=[],
                         variants=vs, skipped=[], corpus_sizes={"point": 2},
                         provenance=prov)
    write_outputs(result, load_scenario(DATA / "short_docking.toml"), tmp_path)
    assert load_outputs(tmp_path).provenance == prov
    pages = PdfReader(tmp_path / "comparison.pdf").pages
    flat = " ".join(pages[0].extract_text().split())
    assert f"commit {prov['git_commit']}" in flat
    assert f"clarabel {prov['versions']['clarabel']}" in flat
    assert "Solver settings" in " ".join(pages[1].extract_text().split())
