"""Plugin discovery: an outside package registering under ``hqp.tasks``."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import REPO, installed_example

import hqp
import hqp.human

PLUGIN = REPO / "examples" / "custom_task_plugin"


@pytest.fixture(scope="module")
def installed_plugin(tmp_path_factory):
    """The example package examples/custom_task_plugin, pip-installed for this module."""
    with installed_example(tmp_path_factory, "custom_task_plugin") as target:
        yield target


def test_outside_plugin_is_discovered_and_used(installed_plugin, manikin):
    """After pip install the example task is listed, built by name and solved in a stack."""
    assert "frame_height" in hqp.plugins.available("task")
    q = hqp.human.rest_configuration(manikin)
    z0 = manikin.frame_pose(q, "right_palm").translation[2]
    height = hqp.make_task("frame_height", "right_palm", height=z0 + 0.05)
    gaze = hqp.make_task("gaze", "head", target=[0.5, 0.0, 0.3])
    scheme = hqp.make_scheme("stack", manikin, [[height], [gaze]])
    for _ in range(5):
        q = manikin.integrate(q, scheme.step(q).dq)
    assert abs(manikin.frame_pose(q, "right_palm").translation[2] - (z0 + 0.05)) < 1e-6


def test_unknown_task_lists_available():
    """An unknown task name raises TaskNotFound naming the registered tasks."""
    with pytest.raises(hqp.errors.TaskNotFound, match="translation") as info:
        hqp.make_task("translaton", "right_palm")
    assert "closest: translation" in str(info.value)


def test_unknown_scheme_lists_available(manikin):
    """An unknown scheme name raises SchemeNotFound naming the registered schemes."""
    with pytest.raises(hqp.errors.SchemeNotFound, match="stack"):
        hqp.make_scheme("stak", manikin, [[hqp.make_task("posture", target=manikin.neutral())]])


def test_plugin_that_is_not_a_task_is_reported(monkeypatch):
    """An entry point that loads something other than a Task raises PluginError."""
    from importlib import metadata

    from hqp import plugins as registry

    fake = metadata.EntryPoint(name="bogus", value="numpy:zeros", group=registry.TASK_GROUP)
    monkeypatch.setattr(registry, "_entry_points", lambda group: {"bogus": fake})
    with pytest.raises(hqp.errors.PluginError, match="not a subclass"):
        hqp.plugins.get("task", "bogus")


def test_builtin_tasks_use_only_public_api():
    """The tasks package imports nothing from hqp but its top-level public names."""
    for path in (REPO / "tasks").glob("*.py"):
        text = path.read_text()
        assert "from hqp." not in text and "import hqp." not in text, path.name
    used = np.unique([w.split(".")[1].split("(")[0] for path in (REPO / "tasks").glob("*.py")
                      for w in path.read_text().split() if w.startswith("hqp.")])
    missing = [name for name in used if not hasattr(hqp, name.rstrip(":,)"))]
    assert not missing
