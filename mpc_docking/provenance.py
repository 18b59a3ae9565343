"""What code produced a result: the package version and the git commit of its checkout.

Light (no plotting imports): a campaign worker stamps every row with :func:`code_version`,
the reports' cover facts use :func:`git_commit` too.
"""

from __future__ import annotations

import functools
import subprocess
from pathlib import Path

import mpc_docking


@functools.cache
def git_commit() -> str:
    """``git describe --always --dirty`` of the package's checkout (the short commit, with
    ``-dirty`` when the working tree has changes), or ``"unavailable"`` (an installed wheel,
    no git)."""
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty", "--abbrev=7"],
                             cwd=Path(mpc_docking.__file__).resolve().parent,
                             capture_output=True, text=True, timeout=5.0, check=False)
    except (OSError, subprocess.SubprocessError):
        return "unavailable"
    return out.stdout.strip() if out.returncode == 0 and out.stdout.strip() else "unavailable"


def code_version() -> str:
    """``"<package version> (git <commit>)"``."""
    return f"{mpc_docking.__version__} (git {git_commit()})"
