"""Entry-point discovery of task and scheme plugins.

Tasks register under the group ``hqp.tasks`` and schemes under
``hqp.schemes``, in the ``pyproject.toml`` of whatever distribution provides
them (hqp's own built-in tasks do exactly the same). Entry points are read
afresh on each look-up, so a plugin installed while a process runs is found
after ``importlib.invalidate_caches()``; loaded classes are cached.
"""

from __future__ import annotations

from importlib import metadata
from typing import Any

from hqp.errors import PluginError, SchemeNotFound, TaskNotFound

TASK_GROUP = "hqp.tasks"
SCHEME_GROUP = "hqp.schemes"

_loaded: dict[tuple[str, str, str], type] = {}


def _entry_points(group: str) -> dict[str, metadata.EntryPoint]:
    found: dict[str, metadata.EntryPoint] = {}
    for ep in metadata.entry_points(group=group):
        found.setdefault(ep.name, ep)  # first distribution wins, deterministically
    return found


def _load(group: str, name: str, base: type, not_found: type) -> type:
    eps = _entry_points(group)
    if name not in eps:
        raise not_found(name, eps, hint=f"plugins register under the entry-point group {group!r}")
    ep = eps[name]
    key = (group, name, ep.value)
    if key in _loaded:
        return _loaded[key]
    dist = getattr(ep.dist, "name", "?") if ep.dist is not None else "?"
    try:
        obj = ep.load()
    except Exception as exc:
        raise PluginError(f"plugin {name!r} ({ep.value}, from distribution {dist!r}) failed to "
                          f"load: {exc}") from exc
    if not (isinstance(obj, type) and issubclass(obj, base)):
        raise PluginError(f"plugin {name!r} ({ep.value}, from distribution {dist!r}) is "
                          f"{obj!r}, not a subclass of {base.__module__}.{base.__name__}")
    _loaded[key] = obj
    return obj


def available_tasks() -> list[str]:
    """Names of every installed task plugin, sorted."""
    return sorted(_entry_points(TASK_GROUP))


def available_schemes() -> list[str]:
    """Names of every installed scheme plugin, sorted."""
    return sorted(_entry_points(SCHEME_GROUP))


def task_class(name: str) -> type:
    """The task class registered as ``name``.

    Raises:
        TaskNotFound: No such plugin (the message lists the available ones).
        PluginError: The plugin failed to import or is not a Task.
    """
    from hqp.task import Task

    return _load(TASK_GROUP, name, Task, TaskNotFound)


def scheme_class(name: str) -> type:
    """The scheme class registered as ``name`` (see :func:`task_class`)."""
    from hqp.schemes.base import Scheme

    return _load(SCHEME_GROUP, name, Scheme, SchemeNotFound)


def make_task(name: str, *args: Any, **kwargs: Any):
    """Build a task plugin by name: ``make_task("translation", "right_palm")``."""
    return task_class(name)(*args, **kwargs)


def make_scheme(name: str, robot, stack, **kwargs: Any):
    """Build a scheme by name: ``make_scheme("stack", robot, stack)``.

    Args:
        name: ``"global"``, ``"stack"``, ``"hqp"``, ``"placo"`` or a plugin.
        robot: The :class:`hqp.Robot`.
        stack: A :class:`hqp.Stack` (or what ``Stack(...)`` accepts).
        **kwargs: Scheme options (W, filter, null_space, ...).
    """
    return scheme_class(name)(robot, stack, **kwargs)
