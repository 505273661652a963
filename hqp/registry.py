"""One registry mechanism for every kind of plugin: tasks, schemes, QP back-ends.

A :class:`Registry` holds the objects registered explicitly
(:meth:`Registry.register`, e.g. :func:`register_task`) and finds the others
through an entry-point group, in the ``pyproject.toml`` of whatever
distribution provides them (hqp's own built-ins do exactly the same):

===============  ==================  ======================================
kind             entry-point group   public functions
===============  ==================  ======================================
task             ``hqp.tasks``       :func:`register_task`, :func:`make_task`
scheme           ``hqp.schemes``     :func:`register_scheme`, :func:`make_scheme`
QP back-end      ``hqp.backends``    :func:`register_backend`, :func:`make_backend`
filter profile   (none)              :func:`hqp.register_profile`
                                     (:mod:`hqp.filtering`)
===============  ==================  ======================================

Rules, the same for every kind:

* the entry-point group is read again whenever ``sys.path`` or the
  modification time of one of its folders changed since the last look-up
  (installing a distribution creates its ``.dist-info`` folder there), so a
  plugin installed while a process runs is found; otherwise the last reading
  is reused (reading every distribution's metadata costs about 0.1 s, which
  a scheme built per solve would pay each time);
* an explicit registration wins over an entry point of the same name;
* a loaded entry point is cached under its value (``"module:attr"``), so a
  name that comes to point elsewhere is loaded anew;
* an unknown name raises the kind's :class:`hqp.errors.NameNotFound`
  subclass, listing every registered name.
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Callable
from importlib import metadata
from typing import Any, Generic, TypeVar

from hqp.errors import (
    BackendNotFound,
    InvalidInputError,
    NameNotFound,
    PluginError,
    SchemeNotFound,
    TaskNotFound,
)

TASK_GROUP = "hqp.tasks"
SCHEME_GROUP = "hqp.schemes"
BACKEND_GROUP = "hqp.backends"

T = TypeVar("T")


_ENTRY_POINTS: dict[str, tuple[tuple, dict[str, metadata.EntryPoint]]] = {}
"""group -> (the sys.path state it was read at, its entry points by name)."""


def _path_state() -> tuple:
    """``sys.path`` with each folder's modification time (ns; None when missing)."""
    state = []
    for entry in sys.path:
        try:
            state.append((entry, os.stat(entry or ".").st_mtime_ns))
        except OSError:
            state.append((entry, None))
    return tuple(state)


def _entry_points(group: str) -> dict[str, metadata.EntryPoint]:
    """The entry points of ``group`` by name (first distribution wins, deterministically)."""
    state = _path_state()
    cached = _ENTRY_POINTS.get(group)
    if cached is not None and cached[0] == state:
        return cached[1]
    found: dict[str, metadata.EntryPoint] = {}
    for ep in metadata.entry_points(group=group):
        found.setdefault(ep.name, ep)
    _ENTRY_POINTS[group] = (state, found)
    return found


def _resolve(ref: type | str | None) -> type | None:
    """A base class given as a type or as ``"module:attr"`` (imported when first needed)."""
    if ref is None or isinstance(ref, type):
        return ref
    module, _, attr = ref.partition(":")
    return getattr(importlib.import_module(module), attr)


class Registry(Generic[T]):
    """Named plugins of one kind: explicit registrations plus an entry-point group.

    Args:
        kind: What the plugins are, for messages (``"task"``, ``"QP back-end"``).
        group: The entry-point group, or None for explicit registrations only.
        base: The class every plugin must be a subclass of (a type, or
            ``"module:attr"`` to import it lazily and keep this module free of
            import cycles), or None to accept any object.
        not_found: The :class:`NameNotFound` subclass raised for unknown names.
        hint: Appended to the not-found message (how to add a plugin).
        probe: When True, :meth:`names` loads every entry point and leaves out
            those whose library is not installed (ImportError at load), so
            the list holds only usable names. For kinds whose loading is
            cheap and whose availability matters (QP back-ends).
        instances: The plugins are instances of ``base`` (filter profiles),
            not subclasses of it (tasks, schemes, back-ends).
    """

    def __init__(self, kind: str, group: str | None, base: type | str | None = None, *,
                 not_found: type[NameNotFound] = NameNotFound, hint: str = "",
                 probe: bool = False, instances: bool = False):
        self.kind = kind
        self.instances = instances
        self.group = group
        self._base = base
        self.not_found = not_found
        self.hint = hint or (f"register one with the entry-point group {group!r}"
                             if group else "")
        self.probe = probe
        self._explicit: dict[str, T] = {}
        self._loaded: dict[str, T] = {}  # entry-point value -> object
        self._failed: dict[str, str] = {}  # entry-point value -> ImportError text

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}, group={self.group!r})"

    # ------------------------------------------------------------ explicit
    def register(self, name: str, obj: T, *, replace: bool = False) -> T:
        """Register ``obj`` under ``name`` (it wins over an entry point of that name).

        Args:
            name: A non-empty name without ``":"`` (reserved for families).
            obj: The plugin (a subclass of the registry's base class, if any).
            replace: Allow replacing an explicit registration of ``name``.

        Returns:
            ``obj`` (so the method works as a decorator's body).

        Raises:
            InvalidInputError: A bad name, a name already registered without
                ``replace=True``, or an object that is not of the base class.
        """
        if not isinstance(name, str) or not name or ":" in name:
            raise InvalidInputError(f"a {self.kind} name must be a non-empty string without "
                                    f"':', got {name!r}")
        if name in self._explicit and not replace:
            raise InvalidInputError(f"{self.kind} {name!r} is already registered "
                                    f"({self._explicit[name]!r}); pass replace=True to "
                                    "replace it")
        try:
            self._check(name, obj, origin="registered explicitly")
        except PluginError as exc:
            raise InvalidInputError(str(exc)) from None
        self._explicit[name] = obj
        return obj

    def unregister(self, name: str) -> None:
        """Remove an explicit registration (entry points are untouched; no-op if absent)."""
        self._explicit.pop(name, None)

    # ------------------------------------------------------------- look-up
    def entry_points(self) -> dict[str, metadata.EntryPoint]:
        """The group's entry points by name, read afresh ({} without a group)."""
        return _entry_points(self.group) if self.group else {}

    def names(self) -> list[str]:
        """Every registered name, sorted (with ``probe``: the loadable ones only)."""
        names = set(self._explicit)
        for name, ep in self.entry_points().items():
            if name in names:
                continue
            if self.probe:
                try:
                    self._load(name, ep)
                except (PluginError, ImportError):
                    continue
            names.add(name)
        return sorted(names)

    def unavailable(self) -> dict[str, str]:
        """Entry points whose library failed to import: name -> the ImportError text."""
        out = {}
        for name, ep in self.entry_points().items():
            if name in self._explicit:
                continue
            try:
                self._load(name, ep)
            except PluginError:
                if ep.value in self._failed:
                    out[name] = self._failed[ep.value]
        return out

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and (name in self._explicit or
                                          name in self.entry_points())

    def get(self, name: str) -> T:
        """The plugin registered as ``name``.

        Raises:
            NameNotFound: (the kind's subclass) no such name; the message lists
                every registered name.
            PluginError: The entry point failed to load (its library is not
                installed, or it raised), or is not of the base class.
        """
        if isinstance(name, str) and name in self._explicit:
            return self._explicit[name]
        eps = self.entry_points()
        if not isinstance(name, str) or name not in eps:
            self.raise_not_found(str(name))
        return self._load(name, eps[name])

    def raise_not_found(self, name: str, available: list[str] | None = None,
                        hint: str | None = None):
        """Raise the kind's NameNotFound for ``name``, listing what is registered."""
        available = self.names() if available is None else available
        text = self.hint if hint is None else hint
        missing = self.unavailable() if self.probe else {}
        if missing:
            text += ("; registered but not loadable here: "
                     + "; ".join(f"{n} ({why})" for n, why in sorted(missing.items())))
        raise self.not_found(name, available, hint=text)

    # ------------------------------------------------------------ internals
    def _load(self, name: str, ep: metadata.EntryPoint) -> T:
        if ep.value in self._loaded:
            return self._loaded[ep.value]
        dist = getattr(ep.dist, "name", "?") if ep.dist is not None else "?"
        where = f"{ep.value}, from distribution {dist!r}"
        try:
            obj = ep.load()
        except ImportError as exc:
            # Not cached: the library may be installed later in this process
            # (found after importlib.invalidate_caches()); the text is kept for
            # the not-found message.
            self._failed[ep.value] = f"{type(exc).__name__}: {exc}"
            raise PluginError(f"{self.kind} {name!r} ({where}) cannot be loaded: its library "
                              f"is not installed ({exc}); install it, or pick another "
                              f"{self.kind}") from exc
        except Exception as exc:
            raise PluginError(f"{self.kind} {name!r} ({where}) failed to load: {exc}") from exc
        self._failed.pop(ep.value, None)
        self._check(name, obj, origin=where)
        self._loaded[ep.value] = obj
        return obj

    def _check(self, name: str, obj: Any, origin: str) -> None:
        base = _resolve(self._base)
        if base is None:
            return
        if self.instances:
            if not isinstance(obj, base):
                raise PluginError(f"{self.kind} {name!r} ({origin}) is {obj!r}, not a "
                                  f"{base.__module__}.{base.__name__}")
        elif not (isinstance(obj, type) and issubclass(obj, base)):
            raise PluginError(f"{self.kind} {name!r} ({origin}) is {obj!r}, not a subclass of "
                              f"{base.__module__}.{base.__name__}")


TASKS: Registry[type] = Registry("task", TASK_GROUP, "hqp.task:Task", not_found=TaskNotFound,
                                 hint=f"plugins register under the entry-point group "
                                      f"{TASK_GROUP!r} or with hqp.register_task(name, cls)")
SCHEMES: Registry[type] = Registry("scheme", SCHEME_GROUP, "hqp.schemes.base:Scheme",
                                   not_found=SchemeNotFound,
                                   hint=f"plugins register under the entry-point group "
                                        f"{SCHEME_GROUP!r} or with hqp.register_scheme(name, "
                                        "cls)")
BACKENDS: Registry[type] = Registry(
    "QP back-end", BACKEND_GROUP, "hqp.qp.base:QpBackend", not_found=BackendNotFound,
    probe=True,
    hint=("install a solver with e.g. `pip install daqp` or `pip install "
          "qpsolvers[open_source_solvers]`; names are 'proxsuite', 'daqp', "
          "'qpsolvers:<solver>' or a back-end registered under the entry-point group "
          f"{BACKEND_GROUP!r} (or with hqp.register_backend(name, cls))"))


# ------------------------------------------------------------------ tasks
def register_task(name: str, cls: type, *, replace: bool = False) -> type:
    """Register a task class (a :class:`hqp.Task` subclass) under ``name``.

    The entry-point group ``hqp.tasks`` does the same from a package's
    ``pyproject.toml``; an explicit registration wins over it.
    """
    return TASKS.register(name, cls, replace=replace)


def available_tasks() -> list[str]:
    """Names of every registered task plugin, sorted."""
    return TASKS.names()


def task_class(name: str) -> type:
    """The task class registered as ``name``.

    Raises:
        TaskNotFound: No such plugin (the message lists the available ones).
        PluginError: The plugin failed to import or is not a Task.
    """
    return TASKS.get(name)


def make_task(name: str, *args: Any, **kwargs: Any):
    """Build a task plugin by name: ``make_task("translation", "right_palm")``."""
    return task_class(name)(*args, **kwargs)


# ---------------------------------------------------------------- schemes
def register_scheme(name: str, cls: type, *, replace: bool = False) -> type:
    """Register a scheme class (a :class:`hqp.Scheme` subclass) under ``name``."""
    return SCHEMES.register(name, cls, replace=replace)


def available_schemes() -> list[str]:
    """Names of every registered scheme plugin, sorted."""
    return SCHEMES.names()


def scheme_class(name: str) -> type:
    """The scheme class registered as ``name`` (see :func:`task_class`)."""
    return SCHEMES.get(name)


def make_scheme(name: str, robot, stack, **kwargs: Any):
    """Build a scheme by name: ``make_scheme("stack", robot, stack)``.

    Args:
        name: ``"global"``, ``"stack"``, ``"hqp"``, ``"placo"`` or a plugin.
        robot: The :class:`hqp.Robot`.
        stack: A :class:`hqp.Stack` (or what ``Stack(...)`` accepts).
        **kwargs: Scheme options (W, filter, null_space, backend, ...).
    """
    return scheme_class(name)(robot, stack, **kwargs)


# ------------------------------------------------------------- back-ends
def register_backend(name: str, cls: type | Callable[..., Any], *,
                     replace: bool = False) -> type:
    """Register a QP back-end class (a :class:`hqp.qp.QpBackend` subclass) under ``name``.

    ``make_backend(name)`` then calls ``cls()``; a family (``cls.variants()``
    not None) is reached as ``"name:<variant>"`` and called ``cls(variant)``.
    """
    return BACKENDS.register(name, cls, replace=replace)


def available_backends() -> list[str]:
    """Every back-end name usable here, sorted by registration name.

    A back-end whose library is not installed is left out; a family is
    listed as its variants (``"qpsolvers:daqp"``, ``"qpsolvers:proxqp"``, ...).
    """
    names: list[str] = []
    for name in BACKENDS.names():
        cls = BACKENDS.get(name)
        variants = cls.variants()
        if variants is None:
            names.append(name)
        else:
            names += [f"{name}:{v}" for v in variants]
    return names


def make_backend(name: Any = "proxsuite", **options: Any):
    """Build a back-end by name (or return a :class:`hqp.qp.QpBackend` instance as is).

    Args:
        name: A name from :func:`available_backends` (``"proxsuite"``,
            ``"daqp"``, ``"qpsolvers:<solver>"``, a plugin), or an instance.
        **options: Passed to the back-end class.

    Raises:
        BackendNotFound: The name is not installed; the message lists what
            is, and how to install more.
        PluginError: The back-end's entry point failed to load.
    """
    base = _resolve(BACKENDS._base)
    if isinstance(name, base):
        return name
    if not isinstance(name, str):
        BACKENDS.raise_not_found(repr(name), available_backends())
    family, sep, variant = name.partition(":")
    if family not in BACKENDS:
        BACKENDS.raise_not_found(name, available_backends())
    try:
        cls = BACKENDS.get(family)
    except PluginError as exc:
        BACKENDS.raise_not_found(name, available_backends(), hint=f"{exc}. {BACKENDS.hint}")
    variants = cls.variants()
    if variants is None and sep:
        BACKENDS.raise_not_found(name, available_backends(),
                                 hint=f"{family!r} is not a family: use {family!r} alone")
    if variants is not None:
        if variant not in variants:
            BACKENDS.raise_not_found(name, available_backends(),
                                     hint=f"{family!r} is a family: name one of its solvers, "
                                          f"'{family}:<solver>'. {BACKENDS.hint}")
        return cls(variant, **options)
    return cls(**options)
