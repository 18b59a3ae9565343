"""What code produced a result: the package version and the git commit of its checkout.

Light (no plotting imports): a campaign worker stamps every row with :func:`code_version`,
the reports' cover facts use :func:`git_commit` too.
"""

from __future__ import annotations

import functools
import os
import subprocess
import time
from pathlib import Path

from mpc_docking._version import __version__


@functools.cache
def git_commit() -> str:
    """``git describe --always --dirty`` of the package's checkout (the short commit, with
    ``-dirty`` when the working tree has changes), or ``"unavailable"`` (an installed wheel,
    no git)."""
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty", "--abbrev=7"],
                             cwd=Path(__file__).resolve().parents[1],
                             capture_output=True, text=True, timeout=5.0, check=False)
    except (OSError, subprocess.SubprocessError):
        return "unavailable"
    return out.stdout.strip() if out.returncode == 0 and out.stdout.strip() else "unavailable"


def code_version() -> str:
    """``"<package version> (git <commit>)"``."""
    return f"{__version__} (git {git_commit()})"


_IMPORTED_AT = time.perf_counter()


def process_age_s() -> float:
    """Seconds since this process started, s: the kernel's record of its start
    (``/proc/self/stat``'s start time, in clock ticks since boot, against the boot-time
    clock; 10 ms resolution), else -- where there is no ``/proc`` -- since this module was
    first imported (the interpreter's own start-up, about 20 ms, then not counted).

    A job's ``startup_s`` (summary.json ``timing``) is this age when its work starts: the
    imports, the compiled kernels' cache, the scenario and the checks of the command line.
    """
    try:
        stat = Path("/proc/self/stat").read_text(encoding="ascii")
        # field 22 (starttime) counted after the command name, which may hold spaces
        start_ticks = int(stat[stat.rindex(")") + 2:].split()[19])
        age = time.clock_gettime(time.CLOCK_BOOTTIME) - start_ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, AttributeError):
        return time.perf_counter() - _IMPORTED_AT
    return age if age >= 0.0 else time.perf_counter() - _IMPORTED_AT
