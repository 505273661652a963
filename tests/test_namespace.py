"""``import hqp`` is the IK library: a small namespace that loads no study module."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import example_robot_urdf

import hqp

HEAVY = ("hqp.human", "hqp_benchmarks", "hqp_tasks", "numba", "pinocchio", "scipy",
         "hqp.executors.compiled")


def _modules_after(code: str) -> set[str]:
    out = subprocess.run([sys.executable, "-c", f"{code}\nimport json, sys\n"
                          "print(json.dumps(sorted(sys.modules)))"],
                         capture_output=True, text=True, check=True).stdout
    return set(json.loads(out.splitlines()[-1]))


def _loaded(modules: set[str], prefix: str) -> bool:
    return any(m == prefix or m.startswith(prefix + ".") for m in modules)


def test_import_hqp_loads_no_study_module_nor_the_compiled_executor():
    """A fresh `import hqp` imports none of the study, the benchmarks, the built-in tasks,
    numba, pinocchio or scipy."""
    modules = _modules_after("import hqp")
    assert [p for p in HEAVY if _loaded(modules, p)] == []


def test_reference_scheme_does_not_load_the_compiled_executor():
    """Building and stepping a scheme on the reference executor never imports the compiled
    executor; the compiled one does, when it is built (UR5 from example-robot-data)."""
    urdf = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    if urdf is None:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    code = ("import hqp\n"
            "robot = hqp.Robot.from_urdf({!r})\n"
            "q = robot.neutral()\n"
            "t = hqp.make_task('posture', target=q + 0.1)\n"
            "hqp.make_scheme('stack', robot, [[t]], executor={!r}).step(q)")
    compiled = "hqp.executors.compiled"
    assert not _loaded(_modules_after(code.format(urdf, "reference")), compiled)
    assert _loaded(_modules_after(code.format(urdf, "compiled")), compiled)


def test_public_namespace_is_small_and_complete():
    """About 25 public names, each resolvable; errors live in hqp.errors, not at the top."""
    assert 20 <= len(hqp.__all__) <= 30
    for name in hqp.__all__:
        assert getattr(hqp, name) is not None
    assert "HqpError" not in hqp.__all__ and "register_task" not in dir(hqp)
    assert issubclass(hqp.errors.TaskNotFound, hqp.errors.HqpError)
    assert json.dumps(sorted(hqp.__all__))  # plain strings
