"""The two executors of every built-in scheme.

``"native"`` (the default) runs a step's cascade in C++ compiled at install
(:mod:`hqp.executors.native`: for ``hqp`` the reference's exact mathematics,
each level's QP warm-started from the previous step's working set and kept
only where it meets the KKT conditions; the QP back-ends,
:mod:`hqp.executors.backend_path`, only where its active set hits its cap or
with ``active_set=False``); ``"reference"`` is numpy written from the
mathematics and, for ``hqp``, exact. They share no code, so each checks the
other (``tests/test_executors.py``, ``tests/test_native_executor.py``); their
tolerances are all in :mod:`hqp.executors.constants`. A filter profile without
a compiled form runs on the reference executor, and the result says so
(``StepResult.executor``).
"""

from __future__ import annotations

from hqp.errors import InvalidInputError

EXECUTORS = ("native", "reference")
"""The executor names a built-in scheme accepts."""


def check_executor(name: str) -> str:
    """Return ``name`` if it names an executor.

    Raises:
        InvalidInputError: Unknown name (the message lists the known ones).
    """
    if not isinstance(name, str) or name not in EXECUTORS:
        raise InvalidInputError(f"executor {name!r} is not one of {list(EXECUTORS)}; "
                                "'native' (the default) is the C++ core, "
                                "'reference' the numpy check")
    return name
