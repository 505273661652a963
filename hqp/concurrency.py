"""Detecting objects shared between threads: a scheme, its robot, its tasks.

One scheme per thread, each on its own robot and tasks, is safe: schemes
share nothing mutable at module level (the native core keeps no state
between calls, and the solvers' workspaces belong to the scheme's own
back-end instance). What a step mutates is

* the scheme: its warm start (and the back-end's solver objects);
* the robot: pinocchio's ``Data`` (the kinematics of the step's ``q``),
  read back by every task while the step is assembled;
* the tasks: the cached reference to the frame pose inside that ``Data``.

Shared between threads, any of them gives wrong steps silently, so
:meth:`hqp.Scheme.step` takes a :class:`UseGuard` of each for the duration
of the step and raises :class:`hqp.errors.ConcurrentUseError` — it never waits —
when another thread holds one. The guards are re-entrant (a null-space term
may call ``robot.update`` inside a step) and are not copied: a pickled or
copied object gets a fresh one. They live in this module, keyed by the
object's identity and dropped with the object (a weak reference), never in
the guarded object's own attributes.

The guards add two lock operations per guarded object to a step (a
non-blocking ``RLock.acquire`` and a ``release``, ≈ 0.2 µs per object).
"""

from __future__ import annotations

import functools
import re
import threading
import weakref
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from hqp.errors import ConcurrentUseError

_CREATE = threading.RLock()  # serialises the guard table (re-entrant: GC callbacks take it)
_GUARDS: dict[int, tuple[weakref.ref, UseGuard]] = {}
"""id(object) -> (a weak reference to it, its guard); an entry leaves with its object."""

F = TypeVar("F", bound=Callable[..., Any])


class UseGuard:
    """A re-entrant, non-blocking ownership lock of one object.

    Pickling or copying gives a new, free guard (the lock is never shared).
    """

    __slots__ = ("_lock",)

    def __init__(self) -> None:
        self._lock = threading.RLock()

    def __reduce__(self):
        return (UseGuard, ())

    def take(self) -> bool:
        """Take the guard without waiting; False when another thread holds it."""
        return self._lock.acquire(False)

    def release(self) -> None:
        """Give the guard back (once per successful :meth:`take`)."""
        self._lock.release()

    @property
    def owner(self) -> str:
        """Name of the thread holding the guard ("" when free or unknown)."""
        match = re.search(r"owner=(\d+)", repr(self._lock))
        ident = int(match.group(1)) if match else 0
        for thread in threading.enumerate():
            if ident and thread.ident == ident:
                return thread.name
        return ""


def _entry(table: dict, obj: object):
    """``table``'s value for ``obj`` (None when absent or left by a dead object of that id)."""
    entry = table.get(id(obj))
    if entry is not None and entry[0]() is obj:
        return entry[1]
    return None


def _store(table: dict, obj: object, value) -> None:
    key = id(obj)

    def forget(ref, key=key, table=table):
        with _CREATE:
            entry = table.get(key)
            if entry is not None and entry[0] is ref:  # not a newer object's entry
                del table[key]

    table[key] = (weakref.ref(obj, forget), value)


def guard_of(obj: object) -> UseGuard:
    """The :class:`UseGuard` of ``obj``, created on first use (thread-safe).

    Args:
        obj: Any object that supports weak references (a robot, a task, a
            scheme, a back-end).
    """
    guard = _entry(_GUARDS, obj)
    if guard is None:
        with _CREATE:
            guard = _entry(_GUARDS, obj)
            if guard is None:
                guard = UseGuard()
                _store(_GUARDS, obj, guard)
    return guard


def _refuse(obj: object, role: str, guard: UseGuard) -> ConcurrentUseError:
    here = threading.current_thread().name
    advice = {
        "scheme": "a scheme holds a warm start and its robot's kinematics, so it serves one "
                  "thread: build one scheme per thread, each on its own robot (robot.copy()) "
                  "and its own tasks",
        "robot": "a robot holds the pinocchio data of its last update, so two schemes on one "
                 "robot cannot step at the same time: give each thread its own robot "
                 "(robot.copy()) and build that thread's tasks and scheme on it",
        "task": "a task caches a reference into its robot's kinematic data, so one task object "
                "cannot serve two stacks stepping at the same time: build each thread's tasks "
                "anew (or copy.deepcopy the stack)",
        "QP back-end": "a back-end instance keeps its solver objects between calls: give each "
                       "scheme its own back-end (pass the back-end's name, not an instance)",
    }[role]
    return ConcurrentUseError(
        f"{role} {obj!r} is in use in another thread (thread {guard.owner!r}) while thread "
        f"{here!r} tried to use it; hqp refuses rather than return a wrong step: {advice}",
        obj=repr(obj))


def take_all(items: Sequence[tuple[object, str, UseGuard]],
             locks: Sequence[Any] | None = None) -> Sequence[Any]:
    """Take every guard, or none: raise on the first one held by another thread.

    Args:
        items: ``(object, role, guard)`` triples; ``role`` names the object
            in the message (``"scheme"``, ``"robot"``, ``"task"``, ``"QP back-end"``).
        locks: The guards' locks, in the same order (computed when None).

    Returns:
        The locks taken, to :func:`release_all` after use.

    Raises:
        ConcurrentUseError: A guard is held by another thread (none is kept).
    """
    if locks is None:
        locks = tuple(guard._lock for _, _, guard in items)
    for i, lock in enumerate(locks):
        if not lock.acquire(False):
            for held in reversed(locks[:i]):
                held.release()
            obj, role, guard = items[i]
            raise _refuse(obj, role, guard)
    return locks


def release_all(taken: Sequence[Any]) -> None:
    """Release the locks taken by :func:`take_all`, last first."""
    for lock in reversed(taken):
        lock.release()


def exclusive_robot(method: F) -> F:
    """Decorate a :class:`hqp.Robot` method that mutates the kinematic data."""

    @functools.wraps(method)
    def guarded(self, *args, **kwargs):
        guard = guard_of(self)
        if not guard.take():
            raise _refuse(self, "robot", guard)
        try:
            return method(self, *args, **kwargs)
        finally:
            guard.release()

    return guarded  # type: ignore[return-value]


class _StepGuards:
    """A scheme's cached guard list, kept in the scheme's own ``__dict__``.

    It pickles and copies as an empty one (rebuilt on use).
    """

    __slots__ = ("robot", "stack", "items", "locks")

    def __init__(self, robot=None, stack=None, items=(), locks=()):
        self.robot, self.stack, self.items, self.locks = robot, stack, items, locks

    def __reduce__(self):
        return (_StepGuards, ())


def _scheme_guards(scheme) -> tuple[tuple[tuple[object, str, UseGuard], ...], tuple]:
    """What a scheme's step takes: scheme, robot, tasks, back-end, and their locks (cached)."""
    d = scheme.__dict__
    robot, stack = d.get("_robot"), d.get("_stack")
    cached = d.get("_hqp_step_guards")
    if cached is not None and cached.robot is robot and cached.stack is stack and cached.items:
        return cached.items, cached.locks
    from hqp.qp.base import QpBackend

    items = [(scheme, "scheme", guard_of(scheme))]
    if robot is not None:
        items.append((robot, "robot", guard_of(robot)))
    if stack is not None:
        items.extend((task, "task", guard_of(task)) for task in stack.tasks)
    backend = d.get("backend")
    if isinstance(backend, QpBackend):
        items.append((backend, "QP back-end", guard_of(backend)))
    items = tuple(items)
    locks = tuple(guard._lock for _, _, guard in items)
    d["_hqp_step_guards"] = _StepGuards(robot, stack, items, locks)
    return items, locks


def exclusive_step(method: F) -> F:
    """Decorate a :class:`hqp.Scheme` method that steps (mutates scheme, robot, tasks).

    Raises:
        ConcurrentUseError: The scheme, its robot, one of its tasks or its
            back-end instance is in use in another thread.
    """

    @functools.wraps(method)
    def guarded(self, *args, **kwargs):
        taken = take_all(*_scheme_guards(self))
        try:
            return method(self, *args, **kwargs)
        finally:
            release_all(taken)

    return guarded  # type: ignore[return-value]


__all__ = ["UseGuard", "exclusive_robot", "exclusive_step", "guard_of", "release_all",
           "take_all"]
