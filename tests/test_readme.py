"""The README's two set-up commands are the ones CI and users run."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _shell_blocks() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return [b.strip() for b in re.findall(r"```sh\n(.*?)```", text, flags=re.S)]


def test_readme_has_exactly_two_commands() -> None:
    blocks = _shell_blocks()
    assert len(blocks) == 2
    assert all("\n" not in b for b in blocks), "each set-up step is one command line"


def test_ci_runs_the_readme_test_command() -> None:
    test_command = _shell_blocks()[1]
    assert "pytest" in test_command
    ci_lines = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert test_command in ci_lines


def test_main_command_uses_the_default_scenario() -> None:
    main_command = _shell_blocks()[0]
    assert "scenarios/tumbling_target.toml" in main_command
    assert (ROOT / "scenarios" / "tumbling_target.toml").is_file()
