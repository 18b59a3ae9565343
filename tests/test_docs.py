"""The documentation: the pdoc API reference builds without warnings, the theory page ties
its equations to the seed paper, and the project files (LICENSE, CITATION.cff, CHANGELOG)
agree with pyproject.toml."""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import mpc_docking

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_api_reference_builds_without_warnings(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, str(ROOT / "docs" / "build"), str(tmp_path)],
                          capture_output=True, text=True, timeout=600, check=False, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    api = (tmp_path / "mpc_docking" / "api.html").read_text(encoding="utf-8")
    for name in mpc_docking.__all__:
        assert name in (tmp_path / "mpc_docking.html").read_text(encoding="utf-8"), name
    for name in ("fly", "plan", "write_outputs", "FlightResult", "to_dataframe"):
        assert name in api


def test_public_api_is_documented() -> None:
    for name in mpc_docking.__all__:
        obj = getattr(mpc_docking, name)
        assert (obj.__doc__ or "").strip(), f"mpc_docking.{name} has no docstring"


def test_theory_page_cites_the_seed_equations() -> None:
    text = (ROOT / "docs" / "theory.md").read_text(encoding="utf-8")
    for ref in ("**Eq. (1)**", "**Eq. (2)**", "**Eq. (3)**", "**Problem (4)**", "**Sec. 2.4**",
                "**Sec. 2.5**", "**Sec. 2.6**"):
        assert ref in text, ref
    for topic in ("Frames and conventions", "exact HCW discretization", "Trust region",
                  "Second-order correction", "Convergence test", "Shrinking horizon",
                  "Soft terminal conditions", "Fallback", "statuses"):
        assert topic.lower() in text.lower(), topic
    for status in ("docked", "point_reached", "not_dockable", "safe_hold", "collision",
                   "timeout", "error"):
        assert f"`{status}`" in text, status


def test_license_citation_changelog_agree_with_pyproject() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    assert project["license"] == "BSD-3-Clause"
    license_text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert "Redistribution and use in source and binary forms" in license_text
    assert "Neither the name of the copyright holder" in license_text
    cff = (ROOT / "CITATION.cff").read_text(encoding="utf-8")
    assert re.search(r"^cff-version: 1\.2\.0$", cff, flags=re.M)
    assert f'version: "{project["version"]}"' in cff
    assert "license: BSD-3-Clause" in cff
    assert f"## [{project['version']}]" in (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    assert project["version"] == mpc_docking.__version__


DOTTED = re.compile(r"`(mpc_docking(?:\.[A-Za-z_][A-Za-z0-9_]*)+)")


@pytest.mark.parametrize("doc", ["README.md", "docs/theory.md", "reports/README.md",
                                 "examples/README.md"])
def test_every_dotted_name_in_the_docs_exists(doc: str) -> None:
    """A moved module or a renamed function leaves no stale ``mpc_docking.x.y`` in the
    prose: each resolves to a module, or to an attribute of the longest module prefix."""
    import importlib

    path = ROOT / doc
    if not path.exists():
        pytest.skip(f"{doc} absent")
    missing = []
    for name in sorted(set(DOTTED.findall(path.read_text(encoding="utf-8")))):
        parts = name.split(".")
        for i in range(len(parts), 0, -1):
            try:
                obj: object = importlib.import_module(".".join(parts[:i]))
            except ImportError:
                continue
            for attr in parts[i:]:
                obj = getattr(obj, attr, None)
                if obj is None:
                    break
            if obj is None:
                missing.append(name)
            break
        else:
            missing.append(name)
    assert not missing, f"{doc}: {missing}"
