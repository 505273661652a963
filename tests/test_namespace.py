"""``import hqp`` is the IK library: a small namespace that loads no study module."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import example_robot_urdf

import hqp

HEAVY = ("hqp.human", "hqp_benchmarks", "hqp_tasks", "numba", "pinocchio", "scipy",
         "hqp.executors.native")


def _modules_after(code: str) -> set[str]:
    out = subprocess.run([sys.executable, "-c", f"{code}\nimport json, sys\n"
                          "print(json.dumps(sorted(sys.modules)))"],
                         capture_output=True, text=True, check=True).stdout
    return set(json.loads(out.splitlines()[-1]))


def _loaded(modules: set[str], prefix: str) -> bool:
    return any(m == prefix or m.startswith(prefix + ".") for m in modules)


def test_import_hqp_loads_no_study_module_nor_the_native_core():
    """A fresh `import hqp` imports none of the study, the benchmarks, the built-in tasks,
    numba, pinocchio, scipy or the native core."""
    modules = _modules_after("import hqp")
    assert [p for p in HEAVY if _loaded(modules, p)] == []


def test_no_scheme_loads_numba_nor_the_back_end_path_until_needed():
    """Building and stepping a scheme, on either executor, never imports numba (there is no
    JIT), nor scipy on the native executor; an hqp step loads the QP back-end path only
    with ``active_set=False`` (UR5 from example-robot-data, a translation task: the numpy
    task rows)."""
    urdf = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    if urdf is None:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    code = ("import hqp\n"
            "robot = hqp.Robot.from_urdf({!r})\n"
            "q = robot.neutral()\n"
            "t = hqp.make_task('translation', 'tool0', target=[0.3, 0.2, 0.4])\n"
            "p = hqp.make_task('posture', target=q + 0.1)\n"
            "hqp.make_scheme({!r}, robot, [[t], [p]], executor={!r}{}).step(q)")
    backend_path = "hqp.executors.backend_path"
    for scheme in ("stack", "hqp"):
        for executor in ("native", "reference"):
            modules = _modules_after(code.format(urdf, scheme, executor, ""))
            assert not _loaded(modules, "numba"), (scheme, executor)
            assert not _loaded(modules, backend_path), (scheme, executor)
            if executor == "native":  # scipy (≈ 0.3 s to import): the reference's LAPACK
                assert not _loaded(modules, "scipy"), scheme
    modules = _modules_after(code.format(urdf, "hqp", "native", ", active_set=False"))
    assert _loaded(modules, backend_path) and not _loaded(modules, "numba")


def test_public_namespace_is_small_and_complete():
    """About 25 public names, each resolvable; errors live in hqp.errors, not at the top."""
    assert 20 <= len(hqp.__all__) <= 30
    for name in hqp.__all__:
        assert getattr(hqp, name) is not None
    assert "HqpError" not in hqp.__all__ and "register_task" not in dir(hqp)
    assert issubclass(hqp.errors.TaskNotFound, hqp.errors.HqpError)
    assert json.dumps(sorted(hqp.__all__))  # plain strings
