"""The one registry mechanism: tasks, schemes, QP back-ends and filter profiles."""

from __future__ import annotations

import numpy as np
import pytest

import hqp
import hqp.human
from hqp import plugins as registry
from hqp.filtering import BUILTIN_PROFILES, step_profile
from hqp.plugins import PROFILES, make_backend
from hqp.qp import QpBackend


class CountingBackend(QpBackend):
    """daqp, counting its calls (a registered back-end the tests can observe)."""

    name = "counting"
    calls = 0

    def __init__(self):
        self.inner = make_backend("daqp")

    def solve(self, H, g, C, l, u, x0=None):
        type(self).calls += 1
        return self.inner.solve(H, g, C, l, u, x0)


@pytest.fixture
def counting():
    CountingBackend.calls = 0
    hqp.plugins.register("backend", "counting_test", CountingBackend)
    yield "counting_test"
    registry.BACKENDS.unregister("counting_test")


def bounded_levels(rng, n=10):
    levels = []
    for m in (3, 3):
        levels.append(hqp.LevelProblem(rng.normal(size=(m, n)), rng.normal(size=m)))
    lower, upper = -np.full(n, 0.05), np.full(n, 0.05)
    return levels, lower, upper


@pytest.mark.parametrize(("call", "error", "listed"), [
    (lambda: hqp.make_task("no_such_task"), hqp.errors.TaskNotFound, "task"),
    (lambda: hqp.plugins.get("scheme", "no_such_scheme"), hqp.errors.SchemeNotFound, "scheme"),
    (lambda: hqp.make_backend("no_such_backend"), hqp.errors.BackendNotFound, "backend"),
    (lambda: hqp.Filter(1.0, 0.1, profile="no_such_profile"), hqp.errors.ProfileNotFound,
     "filter_profile"),
])
def test_unknown_names_list_every_registered_name(call, error, listed):
    """Each registry's unknown name raises its NameNotFound subclass listing every name."""
    with pytest.raises(error) as info:
        call()
    names = hqp.plugins.available(listed)
    assert names and set(info.value.available) == set(names)
    for name in names:
        assert name in str(info.value)
    assert isinstance(info.value, hqp.errors.HqpError) and isinstance(info.value, LookupError)


def test_explicit_task_registration_wins_and_is_listed():
    """register_task adds a name; replacing needs replace=True; it wins over an entry point."""
    Translation = hqp.plugins.get("task", "translation")

    class Shadow(Translation):
        name = "translation"

    try:
        hqp.plugins.register("task", "translation", Shadow)
        assert hqp.plugins.get("task", "translation") is Shadow
        with pytest.raises(hqp.errors.InvalidInputError, match="replace=True"):
            hqp.plugins.register("task", "translation", Translation)
        hqp.plugins.register("task", "my_translation_test", Translation)
        assert "my_translation_test" in hqp.plugins.available("task")
        assert isinstance(hqp.make_task("my_translation_test", "right_palm"), Translation)
    finally:
        registry.TASKS.unregister("translation")
        registry.TASKS.unregister("my_translation_test")
    assert hqp.plugins.get("task", "translation") is Translation


def test_registration_checks_the_base_class():
    """A non-Task, non-Scheme or non-QpBackend is refused with the expected base named."""
    with pytest.raises(hqp.errors.InvalidInputError, match="hqp.task.Task"):
        hqp.plugins.register("task", "bad_test", dict)
    with pytest.raises(hqp.errors.InvalidInputError, match="Scheme"):
        hqp.plugins.register("scheme", "bad_test", dict)
    with pytest.raises(hqp.errors.InvalidInputError, match="QpBackend"):
        hqp.plugins.register("backend", "bad_test", dict)
    with pytest.raises(hqp.errors.InvalidInputError, match="':'"):
        hqp.plugins.register("backend", "a:b", CountingBackend)


def test_explicit_scheme_registration(manikin):
    """A registered scheme class is built by make_scheme."""
    Stack = hqp.plugins.get("scheme", "stack")

    class MyStack(Stack):
        name = "my_stack_test"

    hqp.plugins.register("scheme", "my_stack_test", MyStack)
    try:
        q = hqp.human.rest_configuration(manikin)
        scheme = hqp.make_scheme("my_stack_test", manikin,
                                 [[hqp.make_task("posture", target=q)]])
        assert isinstance(scheme, MyStack)
    finally:
        registry.SCHEMES.unregister("my_stack_test")
    assert "my_stack_test" not in hqp.plugins.available("scheme")


def test_registered_backend_is_used_by_solve_levels(counting, rng):
    """solve_levels(..., backend=name, active_set=False) calls the registered back-end and
    gives daqp's step."""
    assert counting in hqp.plugins.available("backend")
    levels, lower, upper = bounded_levels(rng)
    res = hqp.solve_levels(levels, scheme="hqp", backend=counting, active_set=False,
                           lower=lower, upper=upper)
    assert CountingBackend.calls > 0
    ref = hqp.solve_levels(levels, scheme="hqp", backend="daqp", active_set=False,
                           lower=lower, upper=upper)
    np.testing.assert_allclose(res.dq, ref.dq, atol=1e-9)


def test_registered_backend_is_used_by_make_scheme(counting, manikin):
    """make_scheme("hqp", robot, stack, backend=name) builds the registered back-end."""
    q = hqp.human.rest_configuration(manikin)
    palm = manikin.frame_pose(q, "right_palm").translation
    hand = hqp.make_task("translation", "right_palm", target=palm + [1.0, -0.3, 0.2])
    scheme = hqp.make_scheme("hqp", manikin, [[hand]], backend=counting, active_set=False)
    assert isinstance(scheme.backend, CountingBackend)
    scheme.step(q)
    assert CountingBackend.calls > 0


def test_make_backend_takes_an_instance_and_qpsolvers_names():
    """An instance is returned as is; 'qpsolvers:<solver>' goes through the family factory."""
    b = CountingBackend()
    assert make_backend(b) is b
    assert hqp.make_backend is make_backend
    for name in hqp.plugins.available("backend"):
        assert make_backend(name).name == name or name.startswith("counting")


def test_backend_whose_library_is_missing_is_not_listed(monkeypatch):
    """An entry point whose module cannot be imported is left out of available_backends and
    named, with the ImportError, in the not-found message."""
    from importlib import metadata

    real = registry._entry_points

    def with_missing(group):
        eps = dict(real(group))
        if group == registry.BACKEND_GROUP:
            eps["missing_test"] = metadata.EntryPoint(
                name="missing_test", value="hqp_no_such_module_test:Backend", group=group)
        return eps

    monkeypatch.setattr(registry, "_entry_points", with_missing)
    assert "missing_test" not in hqp.plugins.available("backend")
    with pytest.raises(hqp.errors.BackendNotFound, match="hqp_no_such_module_test") as info:
        make_backend("missing_test")
    assert "not loadable" in str(info.value)


def test_entry_points_cached_by_value(monkeypatch):
    """A name whose entry point comes to point elsewhere is loaded anew (cache keyed by
    the entry point's value, not by name)."""
    from importlib import metadata

    group = registry.TASK_GROUP
    first = {"moving_test": metadata.EntryPoint("moving_test", "hqp_tasks.posture:Posture",
                                                group)}
    second = {"moving_test": metadata.EntryPoint("moving_test", "hqp_tasks.gaze:Gaze", group)}
    monkeypatch.setattr(registry, "_entry_points", lambda g: first)
    assert hqp.plugins.get("task", "moving_test").__name__ == "Posture"
    monkeypatch.setattr(registry, "_entry_points", lambda g: second)
    assert hqp.plugins.get("task", "moving_test").__name__ == "Gaze"


def _runs_native(filt: hqp.Filter) -> bool:
    """Whether a step with this filter runs on the native core (else on the reference)."""
    level = hqp.LevelProblem(np.eye(2), np.ones(2), filter=filt)
    executor = hqp.solve_levels([level], "stack").executor
    assert executor == "native" or executor.startswith("reference"), executor
    return executor == "native"


def test_filter_keeps_the_profile_it_resolved():
    """register_profile never changes an existing Filter; a re-registered built-in name is
    not the built-in; the built-in function under its name restores it."""
    before = hqp.Filter(0.5, 0.3, profile="step")
    assert before.spec.compiled_code == 1 and _runs_native(before)
    try:
        with pytest.warns(hqp.errors.SlowPathWarning, match="no compiled code"):
            spec = hqp.plugins.register("filter_profile", "step",
                                        lambda s, e, l: np.full_like(s, l**2), replace=True)
        assert spec.compiled_code is None and spec.scalar is None
        after = hqp.Filter(0.5, 0.3, profile="step")
        assert after.spec is spec and not _runs_native(after)
        assert after != before and before.spec.compiled_code == 1
        sigma = np.array([2.0, 0.1])
        np.testing.assert_allclose(before.damping(sigma), [0.0, 0.09])
        np.testing.assert_allclose(after.damping(sigma), [0.09, 0.09])
    finally:
        hqp.plugins.register("filter_profile", "step", step_profile, replace=True)
    assert hqp.Filter(0.5, 0.3, profile="step") == before
    assert PROFILES.get("step") is BUILTIN_PROFILES[1]


def test_custom_profile_spec_and_filter_equality():
    """A custom profile has no compiled code; Filters compare threshold, λ and the spec."""
    def flat(s, e, l):
        return np.full_like(s, 0.01)

    try:
        with pytest.warns(hqp.errors.SlowPathWarning, match="flat_test"):
            hqp.plugins.register("filter_profile", "flat_test", flat)
        f = hqp.Filter(0.2, 0.1, profile="flat_test")
        with pytest.warns(hqp.errors.SlowPathWarning):
            assert f.spec == hqp.filtering.FilterProfile("flat_test", flat, None, None)
        assert not _runs_native(f)
        assert f == hqp.Filter(0.2, 0.1, profile="flat_test") and hash(f) == hash(
            hqp.Filter(0.2, 0.1, profile="flat_test"))
        assert f != hqp.Filter(0.3, 0.1, profile="flat_test")
        assert hqp.Filter(0.2, 0.1) != hqp.Filter(0.2, 0.1, profile="step")
        with pytest.raises(hqp.errors.InvalidInputError, match="replace=True"):
            hqp.plugins.register("filter_profile", "flat_test", flat)
        with pytest.raises(hqp.errors.InvalidInputError, match="callable"):
            hqp.plugins.register("filter_profile", "bad_test", 3.0)
    finally:
        PROFILES.unregister("flat_test")


def test_task_without_its_methods_is_refused_naming_them():
    """A Task subclass with neither compute nor error/jacobian is refused at registration
    (InvalidInputError naming the missing method) and at construction."""

    class OnlyError(hqp.Task):
        dim = 1

        def error(self, robot):
            return np.zeros(1)

    class Nothing(hqp.Task):
        dim = 1

    with pytest.raises(hqp.errors.InvalidInputError, match=r"missing jacobian"):
        hqp.plugins.register("task", "only_error_test", OnlyError)
    with pytest.raises(hqp.errors.InvalidInputError, match=r"missing error, jacobian"):
        hqp.plugins.register("task", "nothing_test", Nothing)
    with pytest.raises(hqp.errors.TaskDefinitionError, match="missing jacobian"):
        OnlyError()
    assert "only_error_test" not in hqp.plugins.available("task")


def test_unknown_plugin_kind_is_refused():
    """A kind that is not one of the four raises InvalidInputError listing the kinds."""
    for call in (lambda: hqp.plugins.available("solver"),
                 lambda: hqp.plugins.register("solver", "x", object),
                 lambda: hqp.plugins.get("tasks", "translation")):
        with pytest.raises(hqp.errors.InvalidInputError, match="'filter_profile'"):
            call()


def test_profile_registered_from_outside_code_warns_and_is_used():
    """A profile registered in-process is one object; it warns that it has no compiled form,
    and the stack scheme's result says it ran on the reference executor."""
    def half(s, e, l):
        return np.where(s < e, 0.5 * l**2, 0.0)

    with pytest.warns(hqp.errors.SlowPathWarning, match="half_test"):
        profile = hqp.plugins.register("filter_profile", "half_test", half)
    try:
        assert isinstance(profile, hqp.filtering.FilterProfile)
        assert hqp.plugins.get("filter_profile", "half_test") is profile
        J = np.array([[1.0, 0.0, 0.0], [0.0, 1e-3, 0.0]])
        f = hqp.Filter(0.1, 0.2, profile="half_test")
        result = hqp.solve_levels([hqp.LevelProblem(J, np.ones(2), filter=f)])
        assert result.executor.startswith("reference")
        np.testing.assert_allclose(result.dq, hqp.filtered_pinv(J, f) @ np.ones(2), atol=1e-12)
    finally:
        hqp.plugins.unregister("filter_profile", "half_test")
