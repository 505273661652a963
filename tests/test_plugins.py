"""Plugin discovery: an outside package registering under ``hqp.tasks``."""

from __future__ import annotations

import importlib
import sys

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


def _write_distribution(folder, name: str) -> None:
    """A minimal installed distribution in ``folder`` with one ``hqp.tasks`` entry point."""
    info = folder / f"{name}-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(f"[hqp.tasks]\n{name} = hqp_tasks.posture:Posture\n")


def test_distribution_installed_while_running_is_found(tmp_path):
    """A distribution appearing in a sys.path folder that holds distributions is found at
    the next look-up; in a folder that held none, after importlib.invalidate_caches()
    (Python's own rule for code installed while it runs); a new sys.path entry at once."""
    with_one, empty, added = tmp_path / "with_one", tmp_path / "empty", tmp_path / "added"
    for folder in (with_one, empty, added):
        folder.mkdir()
    _write_distribution(with_one, "hqp_first_test")
    sys.path[:0] = [str(with_one), str(empty)]
    try:
        assert "hqp_first_test" in hqp.plugins.available("task")
        _write_distribution(with_one, "hqp_second_test")
        assert "hqp_second_test" in hqp.plugins.available("task")
        _write_distribution(empty, "hqp_third_test")
        importlib.invalidate_caches()
        assert "hqp_third_test" in hqp.plugins.available("task")
        assert hqp.plugins.get("task", "hqp_third_test").__name__ == "Posture"
        _write_distribution(empty, "hqp_fifth_test")  # a folder with distributions now
        assert "hqp_fifth_test" in hqp.plugins.available("task")
        _write_distribution(added, "hqp_fourth_test")
        sys.path.insert(0, str(added))
        assert "hqp_fourth_test" in hqp.plugins.available("task")
    finally:
        for folder in (with_one, empty, added):
            if str(folder) in sys.path:
                sys.path.remove(str(folder))
        importlib.invalidate_caches()
    assert "hqp_first_test" not in hqp.plugins.available("task")
