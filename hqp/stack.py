"""Stack and Level: tasks ordered by priority.

``Stack([[t1], [t2, t3]])`` has two levels: ``t1`` first; ``t2`` and ``t3``
share the second level, weighted by their ``weight`` (rows scaled by
``sqrt(weight)``). Order is meaning: level 1 is never disturbed by level 2.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

from hqp.errors import EmptyLevelError, InvalidInputError, TaskDefinitionError
from hqp.filtering import Filter
from hqp.task import Task


class Level:
    """One priority level: tasks that share it, and the level's filter.

    Args:
        tasks: One task or an iterable of tasks.
        filter: Singular-value filter of this level; None uses the scheme's
            default filter.
        name: Label for reports; the task labels joined by ``+`` by default.

    Raises:
        EmptyLevelError: No task given.
        TaskDefinitionError: An item is not a :class:`hqp.Task`, or the same
            task object appears twice.
    """

    def __init__(self, tasks: Task | Iterable[Task], filter: Filter | None = None,
                 name: str | None = None):
        items = [tasks] if isinstance(tasks, Task) else list(tasks)
        if not items:
            raise EmptyLevelError("a level needs at least one task; drop the empty level or "
                                  "put a task in it")
        for t in items:
            if not isinstance(t, Task):
                raise TaskDefinitionError(
                    f"level item {t!r} is a {type(t).__name__}, expected an hqp.Task "
                    "(build one with hqp.make_task(name, ...))"
                )
        if len({id(t) for t in items}) != len(items):
            raise TaskDefinitionError("the same task object appears twice in one level")
        if filter is not None and not isinstance(filter, Filter):
            raise InvalidInputError(f"filter must be an hqp.Filter, got {type(filter).__name__}")
        self.tasks: tuple[Task, ...] = tuple(items)
        self.filter = filter
        self.name = name or "+".join(t.label for t in items)

    @property
    def dim(self) -> int:
        """Total number of rows of the level."""
        return sum(t.dim for t in self.tasks)

    def __iter__(self) -> Iterator[Task]:
        return iter(self.tasks)

    def __len__(self) -> int:
        return len(self.tasks)

    def __repr__(self) -> str:
        return f"Level({list(self.tasks)!r}, filter={self.filter!r})"


class Stack:
    """Priority levels, highest first.

    Args:
        levels: Each item is a :class:`Level`, a task (a level of one), or
            an iterable of tasks (a shared level).

    Raises:
        EmptyLevelError: No level, or a level with no task.
        TaskDefinitionError: A task object appears in two levels.
    """

    def __init__(self, levels: Iterable[Level | Task | Iterable[Task]]):
        built = [lv if isinstance(lv, Level) else Level(lv) for lv in levels]
        if not built:
            raise EmptyLevelError("a stack needs at least one level, e.g. "
                                  "hqp.Stack([[task]])")
        seen: set[int] = set()
        for lv in built:
            for t in lv.tasks:
                if id(t) in seen:
                    raise TaskDefinitionError(f"task {t!r} appears in two levels")
                seen.add(id(t))
        self.levels: tuple[Level, ...] = tuple(built)

    @property
    def tasks(self) -> list[Task]:
        """Every task, in priority order."""
        return [t for lv in self.levels for t in lv.tasks]

    def __iter__(self) -> Iterator[Level]:
        return iter(self.levels)

    def __len__(self) -> int:
        return len(self.levels)

    def __getitem__(self, i: int) -> Level:
        return self.levels[i]

    def __repr__(self) -> str:
        return f"Stack({list(self.levels)!r})"
