"""Plugins: one registry for every kind (tasks, schemes, QP back-ends, filter profiles).

Register a plugin in one of two ways, the same for every kind:

* in the ``pyproject.toml`` of the distribution that provides it, under the
  kind's entry-point group (hqp's own built-ins do exactly the same)::

      [project.entry-points."hqp.tasks"]
      my_task = "my_package.module:MyTask"

* or in a running process, with :func:`register`::

      hqp.plugins.register("task", "my_task", MyTask)

====================  =========================  ==========================================
kind                  entry-point group          what is registered
====================  =========================  ==========================================
``"task"``            ``hqp.tasks``              a :class:`hqp.Task` subclass
``"scheme"``          ``hqp.schemes``            a :class:`hqp.Scheme` subclass
``"backend"``         ``hqp.backends``           a :class:`hqp.qp.QpBackend` subclass
``"filter_profile"``  ``hqp.filter_profiles``    a :class:`hqp.filtering.FilterProfile` (or
                                                 a damping function, wrapped into one)
====================  =========================  ==========================================

:func:`available` lists the names of a kind, :func:`get` returns the plugin.
:func:`hqp.make_task`, :func:`hqp.make_scheme` and :func:`hqp.make_backend`
build one by name.

Rules, the same for every kind:

* the entry-point group is read again whenever ``sys.path`` changed, the
  modification time of one of its folders that hold distributions changed
  (installing a distribution creates its ``.dist-info`` folder there), or
  :func:`importlib.invalidate_caches` ran since the last look-up, so a plugin
  installed while a process runs is found (into a folder that held no
  distribution before, such as a new ``--target`` folder already on
  ``sys.path``: after ``importlib.invalidate_caches()``, as Python's own
  imports ask); otherwise the last reading is reused (reading every
  distribution's metadata costs about 0.1 s, which a scheme built per solve
  would pay each time);
* an explicit registration wins over an entry point of the same name;
* a loaded entry point is cached under its value (``"module:attr"``), so a
  name that comes to point elsewhere is loaded anew;
* a plugin is checked when registered or loaded: of the kind's base class,
  and a task implements :meth:`hqp.Task.compute` or both
  :meth:`hqp.Task.error` and :meth:`hqp.Task.jacobian` (the message names
  the missing method);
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
    ProfileNotFound,
    SchemeNotFound,
    TaskNotFound,
)

TASK_GROUP = "hqp.tasks"
SCHEME_GROUP = "hqp.schemes"
BACKEND_GROUP = "hqp.backends"
PROFILE_GROUP = "hqp.filter_profiles"

T = TypeVar("T")


_ENTRY_POINTS: dict[str, tuple[tuple, dict[str, metadata.EntryPoint]]] = {}
"""group -> (the sys.path state it was read at, its entry points by name)."""

_REGISTRATIONS = [0]
"""How many explicit registrations and removals this process has made (any kind)."""


_WATCHED: list = [None]
"""[(the ``sys.path`` tuple the watched folders were chosen for, the watched folders)], or
[None]: choose them again (one assignment, so a thread never sees one without the other)."""

_INVALIDATIONS = [0]
"""How many times :func:`importlib.invalidate_caches` ran since this module loaded."""


class _InvalidationHook:
    """A meta-path finder that finds nothing: it hears :func:`importlib.invalidate_caches`.

    Python's rule for code that appears while the interpreter runs is to call
    ``importlib.invalidate_caches()``; this makes that call also choose the
    watched folders of :func:`_path_state` again (a folder that held no
    distribution when they were chosen is watched from then on).
    """

    @staticmethod
    def find_spec(name, path=None, target=None):
        return None

    @staticmethod
    def invalidate_caches() -> None:
        _INVALIDATIONS[0] += 1
        _WATCHED[0] = None


if not any(finder is _InvalidationHook for finder in sys.meta_path):
    sys.meta_path.append(_InvalidationHook)


def _holds_distributions(entry: str) -> bool:
    """Whether a ``sys.path`` entry may hold entry points now.

    A zip file, or a folder with a ``.dist-info`` or ``.egg-info`` in it (where
    :mod:`importlib.metadata` finds them).
    """
    folder = entry or "."
    if os.path.isfile(folder):
        return True
    try:
        with os.scandir(folder) as names:
            return any(n.name.endswith((".dist-info", ".egg-info")) for n in names)
    except OSError:
        return False


def _path_state() -> tuple:
    """``sys.path``, the invalidations so far, and each watched folder's modification time.

    The watched folders are the ``sys.path`` entries that held a distribution when
    ``sys.path`` last changed (or :func:`importlib.invalidate_caches` last ran):
    installing a distribution creates its ``.dist-info`` folder in one of them,
    which changes its modification time. One ``os.stat`` per watched folder (a
    ``stat`` costs several µs here, the step-free :func:`hqp.solve_levels` reads
    this at every call), not per ``sys.path`` entry.
    """
    path = tuple(sys.path)
    watched = _WATCHED[0]
    if watched is None or watched[0] != path:
        watched = _WATCHED[0] = (path, tuple(entry for entry in path
                                             if _holds_distributions(entry)))
    times = []
    for entry in watched[1]:
        try:
            times.append(os.stat(entry or ".").st_mtime_ns)
        except OSError:
            times.append(None)
    return path, _INVALIDATIONS[0], tuple(times)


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


def state() -> tuple:
    """A value that changes whenever a plugin is registered or removed, or code may have appeared.

    The explicit registrations made so far, ``sys.path`` and the
    :func:`importlib.invalidate_caches` calls so far (Python's rule for code
    installed while the interpreter runs): while it is unchanged, a caller may
    keep what it built from the plugins (:func:`hqp.solve_levels` keeps its
    built-in solvers). No file system access, so that a per-call check costs
    well under a µs; a distribution written into a ``sys.path`` folder without
    that call changes it at the next :func:`importlib.invalidate_caches`, while
    :func:`get` and :func:`available` find it at once (they look at the folders).
    """
    return _REGISTRATIONS[0], tuple(sys.path), _INVALIDATIONS[0]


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
        check: ``check(obj) -> problem`` run after the base-class check: a
            text saying what is wrong (e.g. a missing method), or None.
    """

    def __init__(self, kind: str, group: str | None, base: type | str | None = None, *,
                 not_found: type[NameNotFound] = NameNotFound, hint: str = "",
                 probe: bool = False, instances: bool = False,
                 check: Callable[[Any], str | None] | None = None):
        self.kind = kind
        self._extra_check = check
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
        self.check_name(name, replace)
        try:
            self._check(name, obj, origin="registered explicitly")
        except PluginError as exc:
            raise InvalidInputError(str(exc)) from None
        self._explicit[name] = obj
        _REGISTRATIONS[0] += 1
        return obj

    def check_name(self, name: str, replace: bool = False) -> None:
        """Raise InvalidInputError unless :meth:`register` may take ``name``."""
        if not isinstance(name, str) or not name or ":" in name:
            raise InvalidInputError(f"a {self.kind} name must be a non-empty string without "
                                    f"':', got {name!r}")
        if name in self._explicit and not replace:
            raise InvalidInputError(f"{self.kind} {name!r} is already registered "
                                    f"({self._explicit[name]!r}); pass replace=True to "
                                    "replace it")

    def unregister(self, name: str) -> None:
        """Remove an explicit registration (entry points are untouched; no-op if absent)."""
        if self._explicit.pop(name, None) is not None:
            _REGISTRATIONS[0] += 1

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
        problem = self._extra_check(obj) if self._extra_check is not None else None
        if problem:
            raise PluginError(f"{self.kind} {name!r} ({origin}) {problem}")


def _task_problem(cls: type) -> str | None:
    from hqp.task import missing_methods

    missing = missing_methods(cls)
    if not missing:
        return None
    return (f"({cls.__module__}.{cls.__qualname__}) implements neither compute() nor the pair "
            f"error()/jacobian(): missing {', '.join(missing)}; define error(robot) and "
            "jacobian(robot), or compute(robot) -> TaskTerm")


TASKS: Registry[type] = Registry(
    "task", TASK_GROUP, "hqp.task:Task", not_found=TaskNotFound, check=_task_problem,
    hint=f"plugins register under the entry-point group {TASK_GROUP!r} or with "
         "hqp.plugins.register('task', name, cls)")
SCHEMES: Registry[type] = Registry(
    "scheme", SCHEME_GROUP, "hqp.schemes.base:Scheme", not_found=SchemeNotFound,
    hint=f"plugins register under the entry-point group {SCHEME_GROUP!r} or with "
         "hqp.plugins.register('scheme', name, cls)")
BACKENDS: Registry[type] = Registry(
    "QP back-end", BACKEND_GROUP, "hqp.qp.base:QpBackend", not_found=BackendNotFound,
    probe=True,
    hint=("install a solver with e.g. `pip install daqp` or `pip install "
          "qpsolvers[open_source_solvers]`; names are 'proxsuite', 'daqp', "
          "'qpsolvers:<solver>' or a back-end registered under the entry-point group "
          f"{BACKEND_GROUP!r} (or with hqp.plugins.register('backend', name, cls))"))
PROFILES: Registry[Any] = Registry(
    "filter profile", PROFILE_GROUP, "hqp.filtering:FilterProfile", not_found=ProfileNotFound,
    instances=True,
    hint=f"plugins register under the entry-point group {PROFILE_GROUP!r} or with "
         "hqp.plugins.register('filter_profile', name, profile)")

REGISTRIES: dict[str, Registry] = {"task": TASKS, "scheme": SCHEMES, "backend": BACKENDS,
                                   "filter_profile": PROFILES}
"""The registry of each plugin kind."""


def _registry(kind: str) -> Registry:
    registry = REGISTRIES.get(kind) if isinstance(kind, str) else None
    if registry is None:
        raise InvalidInputError(f"unknown plugin kind {kind!r}; kinds: "
                                f"{', '.join(repr(k) for k in REGISTRIES)}")
    return registry


def register(kind: str, name: str, obj: Any, *, replace: bool = False) -> Any:
    """Register a plugin of ``kind`` under ``name`` in this process.

    Args:
        kind: ``"task"``, ``"scheme"``, ``"backend"`` or ``"filter_profile"``.
        name: A non-empty name without ``":"`` (reserved for back-end
            families, ``"qpsolvers:<solver>"``).
        obj: The plugin: a :class:`hqp.Task`, :class:`hqp.Scheme` or
            :class:`hqp.qp.QpBackend` subclass, or for a filter profile a
            :class:`hqp.filtering.FilterProfile` or a damping function
            ``(sigma, threshold, max_damping) -> alpha²`` (wrapped into one).
        replace: Allow replacing an explicit registration of ``name``.

    Returns:
        What was registered (for a filter profile, the FilterProfile).

    Raises:
        InvalidInputError: An unknown kind, a bad name, a name already
            registered without ``replace=True``, or an object that is not a
            plugin of the kind (a task missing both ``compute`` and
            ``error``/``jacobian`` is refused with the missing method named).
    """
    registry = _registry(kind)
    if registry is PROFILES:
        from hqp.filtering import as_profile

        registry.check_name(name, replace)  # before wrapping (which may warn)
        obj = as_profile(name, obj)
    return registry.register(name, obj, replace=replace)


def unregister(kind: str, name: str) -> None:
    """Remove an explicit registration (entry points are untouched; no-op if absent)."""
    _registry(kind).unregister(name)


def available(kind: str) -> list[str]:
    """Every name of ``kind`` usable here, sorted.

    For ``"backend"``, a back-end whose library is not installed is left out
    and a family is listed as its variants (``"qpsolvers:daqp"``, ...).

    Raises:
        InvalidInputError: An unknown kind.
    """
    registry = _registry(kind)
    if registry is not BACKENDS:
        return registry.names()
    names: list[str] = []
    for name in BACKENDS.names():
        variants = BACKENDS.get(name).variants()
        if variants is None:
            names.append(name)
        else:
            names += [f"{name}:{v}" for v in variants]
    return names


def get(kind: str, name: str) -> Any:
    """The plugin of ``kind`` registered as ``name``.

    Raises:
        InvalidInputError: An unknown kind.
        NameNotFound: (the kind's subclass: TaskNotFound, SchemeNotFound,
            BackendNotFound, ProfileNotFound) no such name; the message lists
            every registered name.
        PluginError: The entry point failed to load (its library is not
            installed, or it raised), or is not a plugin of the kind.
    """
    return _registry(kind).get(name)


# ------------------------------------------------------------- builders
def make_task(name: str, *args: Any, **kwargs: Any):
    """Build a task plugin by name: ``make_task("translation", "right_palm")``.

    Args:
        name: A name from ``available("task")``.
        *args: The task class's positional arguments.
        **kwargs: Its keyword arguments.

    Raises:
        TaskNotFound: No such task (the message lists the registered ones).
    """
    return TASKS.get(name)(*args, **kwargs)


def make_scheme(name: str, robot, stack, **kwargs: Any):
    """Build a scheme by name: ``make_scheme("stack", robot, stack)``.

    Args:
        name: ``"global"``, ``"stack"``, ``"hqp"``, ``"placo"`` or a plugin
            (``available("scheme")``).
        robot: The :class:`hqp.Robot`.
        stack: A :class:`hqp.Stack` (or what ``Stack(...)`` accepts).
        **kwargs: Scheme options (W, filter, null_space, backend, ...).

    Raises:
        SchemeNotFound: No such scheme (the message lists the registered ones).
    """
    return SCHEMES.get(name)(robot, stack, **kwargs)


def make_backend(name: Any = None, **options: Any):
    """Build a QP back-end by name (or return a :class:`hqp.qp.QpBackend` instance as is).

    Args:
        name: A name from ``available("backend")`` (``"daqp"``,
            ``"proxsuite"``, ``"qpsolvers:<solver>"``, a plugin), an
            instance, or None for the hqp scheme's default
            (:data:`hqp.schemes.hqp.DEFAULT_BACKEND`).
        **options: Passed to the back-end class.

    Raises:
        BackendNotFound: The name is not installed; the message lists what
            is, and how to install more.
    """
    if name is None:
        from hqp.schemes.hqp import DEFAULT_BACKEND

        name = DEFAULT_BACKEND
    base = _resolve(BACKENDS._base)
    if isinstance(name, base):
        return name
    if not isinstance(name, str):
        BACKENDS.raise_not_found(repr(name), available("backend"))
    family, sep, variant = name.partition(":")
    if family not in BACKENDS:
        BACKENDS.raise_not_found(name, available("backend"))
    try:
        cls = BACKENDS.get(family)
    except PluginError as exc:
        BACKENDS.raise_not_found(name, available("backend"), hint=f"{exc}. {BACKENDS.hint}")
    variants = cls.variants()
    if variants is None and sep:
        BACKENDS.raise_not_found(name, available("backend"),
                                 hint=f"{family!r} is not a family: use {family!r} alone")
    if variants is not None:
        if variant not in variants:
            BACKENDS.raise_not_found(name, available("backend"),
                                     hint=f"{family!r} is a family: name one of its solvers, "
                                          f"'{family}:<solver>'. {BACKENDS.hint}")
        return cls(variant, **options)
    return cls(**options)
