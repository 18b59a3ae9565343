"""The house's layering contract (pyproject.toml ``[tool.importlinter]``): no import climbs
a layer, no circle between layers, and every part of the package is in some layer."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONTRACT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))[
    "tool"]["importlinter"]["contracts"][0]


def test_no_import_climbs_a_layer() -> None:
    """import-linter's layers contract over every import of the package (function-level
    and type-checking imports included)."""
    lint = Path(sys.executable).with_name("lint-imports")
    if not lint.exists():
        pytest.skip("import-linter is not installed (the dev extra has it)")
    done = subprocess.run([str(lint), "--no-cache"], cwd=ROOT, capture_output=True,
                          text=True, check=False)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]
    assert "1 kept, 0 broken" in done.stdout


def test_every_package_and_module_is_in_a_layer() -> None:
    """A new subpackage or top-level module must be given its place in the contract (the
    entry points ``__main__`` and the version are above and below every layer)."""
    layered = {name.strip() for layer in CONTRACT["layers"] for name in layer.split("|")}
    package = ROOT / "mpc_docking"
    parts = {f"mpc_docking.{p.name}" for p in package.iterdir()
             if p.is_dir() and (p / "__init__.py").exists()}
    parts |= {f"mpc_docking.{p.stem}" for p in package.glob("*.py")
              if p.stem not in ("__init__", "__main__", "_version")}
    assert parts == layered, (sorted(parts - layered), sorted(layered - parts))
