"""The README a new user meets: a Quick start of exactly two commands that makes and uses a
virtual environment, and whose test command is the one CI runs (``.ci/run``), literally."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def quick_start_commands():
    """The command lines of the README's ``## Quick start`` code block."""
    text = (ROOT / "README.md").read_text()
    section = text.split("\n## Quick start", 1)[1].split("\n## ", 1)[0]
    block = re.search(r"```bash\n(.*?)```", section, re.DOTALL).group(1)
    return [line for line in block.splitlines() if line.strip()]


def test_quick_start_is_two_commands_in_a_virtual_environment():
    install, test = quick_start_commands()
    assert install.startswith("python3 -m venv .venv && ")
    # Everything after the venv runs inside it: no bare python3/pip of the system.
    steps = install.split(" && ")[1:] + [test]
    assert steps and all(s.startswith(".venv/bin/python -m ") for s in steps), steps
    assert "pip install -e " in install and "washfit analyze" in install


def test_ci_runs_the_readme_test_command_literally():
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    _, test = quick_start_commands()
    assert test in ci
    assert "python3 -m venv .venv" in ci  # the same environment the README makes
    assert ".venv*/" in (ROOT / ".gitignore").read_text().splitlines()
