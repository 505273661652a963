"""Every tolerance is defined once: a second module-level definition of a name fails."""

from __future__ import annotations

import ast
from collections import defaultdict

from conftest import REPO

import hqp

TOLERANCE_WORDS = ("TOLERANCE", "_TOL", "RCOND", "EPS")


def _numeric_constants() -> dict[str, list[str]]:
    """Module-level ``NAME = <number>`` assignments in hqp/ and tasks/: name -> modules."""
    found: dict[str, list[str]] = defaultdict(list)
    for folder in ("hqp", "tasks"):
        for path in sorted((REPO / folder).rglob("*.py")):
            tree = ast.parse(path.read_text(encoding="utf-8"))
            for node in tree.body:
                targets = node.targets if isinstance(node, ast.Assign) else (
                    [node.target] if isinstance(node, ast.AnnAssign) and node.value else [])
                value = getattr(node, "value", None)
                if isinstance(value, ast.UnaryOp):
                    value = value.operand
                if not (isinstance(value, ast.Constant) and isinstance(value.value, float)):
                    continue
                for target in targets:
                    if isinstance(target, ast.Name):
                        found[target.id].append(str(path.relative_to(REPO)))
    return found


def test_no_tolerance_is_defined_twice():
    """A tolerance name assigned a number in two modules is two tolerances under one name."""
    twice = {name: where for name, where in _numeric_constants().items()
             if len(where) > 1 and any(w in name for w in TOLERANCE_WORDS)}
    assert twice == {}, f"tolerances defined more than once: {twice}"


def test_the_step_tolerances_live_in_constants():
    """The step's tolerances are read from hqp/executors/constants.py by both executors,
    the diagnosis and the contract test (no copy of them elsewhere)."""
    where = _numeric_constants()
    constants = "hqp/executors/constants.py"
    for name in ("RANK_TOLERANCE", "FEASIBILITY_TOLERANCE", "CLIP_TOLERANCE",
                 "ACTIVE_BOUND_TOLERANCE", "MET_TOLERANCE", "DIAGNOSIS_ACTIVE_TOLERANCE",
                 "EXACT_FEASIBILITY_TOLERANCE", "EXACT_CLIP_TOLERANCE",
                 "JACOBIAN_TOLERANCE", "TARGET_TOLERANCE", "GJK_TOLERANCE"):
        assert where[name] == [constants], (name, where[name])


def test_the_documented_defaults_are_the_code_s():
    """README and the back-end docs name the defaults the code uses (read from the code)."""
    from hqp.executors.constants import NULL_DAMPING
    from hqp.schemes.base import LINEARITY_RATIO
    from hqp.schemes.hqp import DEFAULT_BACKEND, HqpScheme

    readme = (REPO / "README.md").read_text(encoding="utf-8")
    assert f'`"{DEFAULT_BACKEND}"` (default' in readme
    stated = readme.split("`null_damping`, default ")[1].split(";")[0]
    assert float(stated) == NULL_DAMPING
    import inspect

    params = inspect.signature(HqpScheme.__init__).parameters
    assert params["backend"].default == DEFAULT_BACKEND
    assert params["linearity_ratio"].default == LINEARITY_RATIO
    assert f"LINEARITY_RATIO` = {LINEARITY_RATIO:g}" in inspect.getsource(HqpScheme)
    qp_docs = " ".join(inspect.getdoc(m) or "" for m in (hqp.qp, hqp.qp.base))
    assert f"{DEFAULT_BACKEND} (default)" in qp_docs or f'``"{DEFAULT_BACKEND}"``' in qp_docs
    assert "proxsuite (default" not in qp_docs and '"proxsuite"`` (default' not in qp_docs
    assert hqp.make_backend().name == DEFAULT_BACKEND
