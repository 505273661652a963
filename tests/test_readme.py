"""The README's usage example runs, and CI runs the README's test command."""

from __future__ import annotations

import re

from conftest import REPO

README = (REPO / "README.md").read_text(encoding="utf-8")


def test_usage_example_runs(capsys):
    """The python block of the README executes and prints a per-level report."""
    code = re.findall(r"```python\n(.*?)```", README, re.S)[0]
    exec(compile(code, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "1. translation" in out and "rank" in out


def test_ci_runs_the_readme_test_command():
    """.ci/run contains the README's test command verbatim."""
    commands = re.findall(r"^(python3 -m venv .*pytest.*)$", README, re.M)
    assert len(commands) == 1
    assert commands[0] in (REPO / ".ci" / "run").read_text(encoding="utf-8")
