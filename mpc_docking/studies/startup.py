"""``mpc-docking bench startup``: how fast the command line answers, against Python itself.

Each command is run as a whole process (``python -m mpc_docking ...``: what the
``mpc-docking`` script runs), the commands of one round one after the other and the rounds
repeated, so that a drift of the machine's speed touches every command alike; the figure
of each is its median wall time and the ratio of that median to the baseline's, the
baseline being ``python -c "import numpy, scipy"`` in the same rounds.  The goal (issue:
"a CLI that answers at once") is a ratio of at most 2 for ``--version``, ``--help``,
``validate`` and every bad-input error.

With ``--main-job`` the default scenario's closed loop is flown once more and its
``startup_s`` (summary.json ``timing``: from the process start to the start of the flight,
:func:`~mpc_docking.util.provenance.process_age_s`) is printed beside the flight's time.

``--against DIR`` times another checkout in the same rounds, with its own environment
(``DIR/.venv/bin/python``, where that checkout is installed), for before/after ratios
measured in one run.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "tumbling_target.toml"
BASELINE = ("-c", "import numpy, scipy")
GOAL_RATIO = 2.0
"""At most this multiple of the baseline's median (the issue's goal)."""


@dataclass(frozen=True)
class StartupCase:
    """One command line to time (arguments after ``python``) and its expected exit status."""

    name: str
    args: tuple[str, ...]
    exit_status: int


def startup_cases(scenario: Path = SCENARIO) -> tuple[StartupCase, ...]:
    """The baseline, the answers that must come at once, and the bad inputs of each kind
    (a bad option, a missing scenario, a malformed value, an unusable ``--out``)."""
    m = ("-m", "mpc_docking")
    missing = str(Path(tempfile.gettempdir()) / "mpc-docking-no-such-scenario.toml")
    return (
        StartupCase("python -c 'import numpy, scipy'", BASELINE, 0),
        StartupCase("--version", (*m, "--version"), 0),
        StartupCase("--help", (*m, "--help"), 0),
        StartupCase("run --help", (*m, "run", "--help"), 0),
        StartupCase("validate FILE", (*m, "validate", str(scenario)), 0),
        StartupCase("bad option (run --bogus)", (*m, "run", str(scenario), "--bogus"), 2),
        StartupCase("missing scenario (run)", (*m, "run", missing), 2),
        StartupCase("bad value (run --tf -1)", (*m, "run", str(scenario), "--tf", "-1"), 2),
        StartupCase("unusable --out (run)", (*m, "run", str(scenario), "--out", "/proc/x"), 2),
        StartupCase("bad value (plan --N 1)", (*m, "plan", str(scenario), "--N", "1"), 2),
        StartupCase("bad value (campaign --runs 0)",
                    (*m, "campaign", str(scenario), "--runs", "0", "--out",
                     str(Path(tempfile.gettempdir()) / "mpc-docking-bench-campaign")), 2),
    )


def _time_once(python: str, args: tuple[str, ...], cwd: Path) -> tuple[float, int]:
    """One whole process, run from ``cwd``: ``python -m`` puts the working directory first
    on the path, so each checkout must be timed from its own root (from another, its
    interpreter would import that one's package)."""
    t0 = time.perf_counter()
    done = subprocess.run([python, *args], capture_output=True, check=False, cwd=cwd)
    return time.perf_counter() - t0, done.returncode


def checkout_python(checkout: Path) -> Path:
    """The interpreter of another checkout's environment, ``DIR/.venv/bin/python``."""
    python = Path(checkout) / ".venv" / "bin" / "python"
    if not python.exists():
        raise FileNotFoundError(f"{checkout}: no .venv/bin/python (install that checkout "
                                "into its own venv first)")
    return python


def bench_startup(*, rounds: int = 5, against: Path | None = None,
                  main_job: bool = False) -> str:
    """The start-up table (see the module docstring): medians over ``rounds`` rounds after
    one warm-up round, ratios to the baseline; with ``against``, that checkout's figures
    and the ratio this/that per command (median of the pair-by-pair ratios)."""
    cases = startup_cases()
    envs: dict[str, tuple[str, Path]] = {"this": (sys.executable, ROOT)}
    if against is not None:
        envs["other"] = (str(checkout_python(against)), Path(against).resolve())
    times: dict[tuple[str, str], list[float]] = {}
    bad: list[str] = []
    # each checkout validates its own copy of the scenario (an older one may not know a
    # newer scenario's fields)
    own = {label: startup_cases(cwd / "scenarios" / SCENARIO.name)
           for label, (_, cwd) in envs.items()}
    for r in range(rounds + 1):
        for i, case in enumerate(cases):
            for label, (python, cwd) in envs.items():
                if case.args == BASELINE and label != "this":
                    continue
                dt, status = _time_once(python, own[label][i].args, cwd)
                if status != case.exit_status:
                    bad.append(f"{case.name} ({label}): exit {status}, expected "
                               f"{case.exit_status}")
                if r > 0:  # round 0 warms the file cache
                    times.setdefault((case.name, label), []).append(dt)
    base = statistics.median(times[(cases[0].name, "this")])
    head = f"{'command':<34} {'median [s]':>10} {'x baseline':>10}"
    if against is not None:
        head += f" {'before [s]':>10} {'x baseline':>10} {'after/before':>12}"
    lines = [f"start-up: {rounds} rounds (after one warm-up), each command a whole process; "
             f"goal: at most {GOAL_RATIO:g} x the baseline", head, "-" * len(head)]
    for case in cases:
        t = statistics.median(times[(case.name, "this")])
        row = f"{case.name:<34} {t:>10.3f} {t / base:>10.2f}"
        if against is not None and case.args != BASELINE:
            other = times[(case.name, "other")]
            o = statistics.median(other)
            pairs = statistics.median(a / b for a, b in zip(times[(case.name, "this")], other,
                                                             strict=True))
            row += f" {o:>10.3f} {o / base:>10.2f} {pairs:>12.3f}"
        lines.append(row)
    if main_job:
        lines.append(_main_job_line())
    lines += [f"  unexpected exit status: {b}" for b in bad]
    return "\n".join(lines)


def _main_job_line() -> str:
    """The main job flown once: its ``startup_s`` and ``flight_s`` from summary.json."""
    with tempfile.TemporaryDirectory(prefix="mpc-docking-bench-") as tmp:
        out = Path(tmp) / "run"
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "mpc_docking", "run", str(SCENARIO), "--out",
                        str(out), "--quiet"], capture_output=True, check=False)
        wall = time.perf_counter() - t0
        try:
            timing = json.loads((out / "summary.json").read_text(encoding="utf-8"))["timing"]
        except (OSError, ValueError, KeyError):
            return "main job: no summary.json written"
    startup = timing.get("startup_s", float("nan"))
    return (f"main job (run {SCENARIO.name}): start-up {startup:.2f} s, flight "
            f"{timing['flight_s']:.2f} s, report {timing['report_s']:.2f} s, whole process "
            f"{wall:.2f} s")
