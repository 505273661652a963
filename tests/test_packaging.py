"""What ``pip install hqp`` puts on the path: three top-level packages, a light ``import hqp``."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from importlib import metadata
from pathlib import Path

from conftest import REPO

TOP_LEVEL = {"hqp", "hqp_tasks", "hqp_benchmarks"}
FOLDERS = {"hqp": "hqp", "hqp_tasks": "tasks", "hqp_benchmarks": "benchmarks"}


def distribution() -> metadata.Distribution:
    """The installed hqp (pip's INSTALLER file), not an ``hqp.egg-info`` left in the tree
    by a build, which would come first on ``sys.path`` when run from the checkout."""
    installed = [d for d in metadata.distributions(name="hqp")
                 if d.read_text("INSTALLER") is not None]
    assert installed, "hqp is not installed (pip install -e .)"
    return installed[0]


def test_top_level_packages_are_exactly_hqp_and_its_two_namespaced_folders(tmp_path):
    """The installation provides hqp, hqp_tasks and hqp_benchmarks, and no top-level
    ``tasks``, ``benchmarks`` (or any other folder of the checkout) that would collide
    with other projects: checked by importing, from outside the checkout."""
    folders = sorted(p.name for p in REPO.iterdir()
                     if p.is_dir() and not p.name.startswith(".") and p.name.isidentifier())
    candidates = sorted(TOP_LEVEL | set(folders))
    code = ("import importlib.util, sys; "
            f"print(sorted(n for n in {candidates!r} if importlib.util.find_spec(n)))")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, check=True,
                         capture_output=True, text=True).stdout.strip()
    assert out == repr(sorted(TOP_LEVEL)), f"importable top-level names: {out}"
    dist = distribution()
    installed = {Path(str(f)).parts[0] for f in dist.files or []
                 if "/" in str(f) and not str(f).startswith("..")
                 and ".dist-info" not in str(f) and "__pycache__" not in str(f)}
    assert installed <= TOP_LEVEL, f"the installation writes {sorted(installed)}"


def test_every_subpackage_is_installed():
    """Every package folder under hqp/, tasks/ and benchmarks/ (e.g. a new hqp/executors/)
    is importable from the installation, from this checkout's files."""
    dist = distribution()
    files = {str(f) for f in dist.files or []}
    editable = json.loads(dist.read_text("direct_url.json") or "{}").get(
        "dir_info", {}).get("editable", False)
    for package, folder in FOLDERS.items():
        for init in sorted((REPO / folder).rglob("__init__.py")):
            rel = init.parent.relative_to(REPO / folder).parts
            name = ".".join([package, *rel])
            if editable:
                spec = importlib.util.find_spec(name)
                assert spec is not None and spec.origin is not None, name
                assert Path(spec.origin).resolve() == init.resolve(), (name, spec.origin)
            else:
                assert "/".join([package, *rel, "__init__.py"]) in files, name


def test_import_hqp_loads_neither_placo_nor_matplotlib(tmp_path):
    """``import hqp`` (in a fresh interpreter) imports no optional library."""
    code = ("import sys, hqp; "
            "print(sorted(m for m in ('placo', 'matplotlib', 'meshcat', 'pink') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, check=True,
                         capture_output=True, text=True).stdout.strip()
    assert out == "[]", f"import hqp imported {out}"


def test_placo_is_an_extra_not_a_core_requirement():
    """placo (which pins pin==3.8.0) is only in the bench extra; pin is a range."""
    requires = distribution().requires or []
    core = [r for r in requires if "extra ==" not in r]
    assert not any(r.startswith("placo") for r in core), core
    assert any(r.startswith("placo") and 'extra == "bench"' in r for r in requires), requires
    pin = [r for r in core if r.replace(" ", "").startswith("pin>") or r.startswith("pin<")]
    assert pin and "==" not in pin[0], core
