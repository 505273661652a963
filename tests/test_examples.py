"""The example scripts run headless and show what they say they show."""

from __future__ import annotations

import re
import subprocess
import sys

from conftest import REPO


def test_reach_with_limits_example():
    """The reach example runs; hqp keeps every joint in range while meeting both hand tasks,
    and the stack (limits only through its null-space term) leaves the range."""
    out = subprocess.run([sys.executable, str(REPO / "examples" / "reach_with_limits.py")],
                         capture_output=True, text=True, timeout=300, check=True).stdout
    rows = dict(re.findall(r"^\s*(stack|hqp): (.*)$", out, flags=re.M))
    assert set(rows) == {"stack", "hqp"}, out

    def number(row, what):
        return float(re.search(rf"{what}\s+([\d.]+)", row).group(1))

    for name in ("stack", "hqp"):
        assert number(rows[name], "position error") < 1.0  # mm
        assert number(rows[name], "orientation error") < 1.0  # degrees
    assert number(rows["hqp"], "largest limit violation") == 0.0
    assert number(rows["stack"], "largest limit violation") > 1.0
