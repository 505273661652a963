"""Many independent schemes stepped in one call, across threads.

For batch work — retargeting many capture trials, parameter sweeps,
sampling-based planners — :func:`step_batch` steps a list of schemes, each
at its own configuration, and returns their results in order. Each scheme
must be independent of the others: its own robot (:meth:`hqp.Robot.copy`),
its own tasks and its own QP back-end instance.

When every scheme takes the fused native step (an hqp scheme on built-in
tasks, :mod:`hqp.executors.native.step`), the Python before the native call
(checks, targets handed over) runs for every scheme and each step is
queued (``_kinematics.StepBatch``); ``threads - 1`` threads of the
process's native pool (started at the first batch that needs them and kept,
idle, for the next ones) run the queued steps with the GIL released while
the calling thread builds the results in order, running a queued step
itself when the next result is not ready. Otherwise the schemes are split
into ``threads`` contiguous shares, one per worker thread calling
:meth:`hqp.Scheme.step`, whose native calls release the GIL while their
Python takes turns on it. Either way each
scheme's step is exactly :meth:`hqp.Scheme.step`: the results, warm starts
and next configurations are bit-identical to stepping the schemes one
after the other.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from hqp.concurrency import _scheme_guards, release_all, take_all
from hqp.errors import ConcurrentUseError, InvalidInputError
from hqp.executors.native import _kinematics
from hqp.problem import StepResult

_pools: dict[int, ThreadPoolExecutor] = {}
_pools_lock = threading.Lock()


def step_batch(schemes: Sequence, qs: Sequence[np.ndarray] | np.ndarray,
               threads: int = 2) -> list[StepResult]:
    """Step every scheme at its configuration, ``threads`` at a time.

    Every configuration is checked before any scheme steps: bad input
    raises and leaves every scheme as it was. A step that fails afterwards
    (a task or solver error) raises the error of the first failing scheme
    in list order once every worker has finished; the schemes before it in
    its share have stepped (their warm starts moved on), as in a serial loop
    (every scheme but the failing ones, when all took one native call; a
    task refused while the targets are handed over, such as one without a
    target, then raises before any scheme steps).

    Args:
        schemes: The schemes (:func:`hqp.make_scheme`), each on its own robot.
        qs: One configuration (nq,) per scheme, in the same order; a (B, nq)
            array when the robots have the same nq.
        threads: Worker threads (1: the calling thread steps them all, in
            order). More threads than schemes are not started.

    Returns:
        ``[scheme.step(q) for scheme, q in zip(schemes, qs)]``, in that order.

    Raises:
        InvalidInputError: ``threads`` is not a positive integer, or ``qs``
            does not have one configuration per scheme, or an entry of
            ``schemes`` is not a scheme on a robot.
        ConcurrentUseError: Two entries share a scheme, a robot, a task or
            a QP back-end instance (their steps would overwrite each other's
            state); the message names the two indices.
        ConfigurationError, NonFiniteError: A configuration is malformed
            (the message names its index).
        HqpError: A step failed (see :meth:`hqp.Scheme.step`).
    """
    from hqp.schemes.base import Scheme

    if isinstance(threads, bool) or not isinstance(threads, int | np.integer) or threads < 1:
        raise InvalidInputError(f"threads must be a positive integer, got {threads!r}")
    schemes = list(schemes)
    qs = list(qs)
    if len(qs) != len(schemes):
        raise InvalidInputError(f"step_batch needs one configuration per scheme: got "
                                f"{len(schemes)} schemes and {len(qs)} configurations")
    for i, scheme in enumerate(schemes):
        if not isinstance(scheme, Scheme) or scheme.robot is None:
            raise InvalidInputError(
                f"schemes[{i}] is {type(scheme).__name__}"
                f"{' without a robot' if isinstance(scheme, Scheme) else ''}; step_batch "
                "steps schemes built on a robot (hqp.make_scheme(name, robot, stack))")
    _check_independent(schemes)
    checked = []
    for i, (scheme, q) in enumerate(zip(schemes, qs, strict=True)):
        try:
            checked.append(scheme._checked(q))
        except InvalidInputError as exc:
            raise type(exc)(f"qs[{i}]: {exc}") from None
    threads = min(int(threads), len(schemes))
    if threads <= 1:
        return [scheme.step(q) for scheme, q in zip(schemes, checked, strict=True)]
    results = _fused_batch(schemes, checked, threads)
    if results is not None:
        return results
    shares = np.array_split(np.arange(len(schemes)), threads)
    pool = _pool(threads)
    futures = [pool.submit(_step_share, [schemes[i] for i in share],
                           [checked[i] for i in share]) for share in shares]
    results: list[StepResult] = []
    error: BaseException | None = None
    for future in futures:
        done, failure = future.result()
        results.extend(done)
        if failure is not None and error is None:
            error = failure
    if error is not None:
        raise error
    return results


def _fused_batch(schemes: list, qs: list[np.ndarray], threads: int) -> list[StepResult] | None:
    """Every step in one native call when every scheme takes the fused step, else None.

    The steps' guards (:func:`hqp.concurrency.exclusive_step`'s) are held from
    the first scheme's targets to the last result.
    """
    taken = []
    try:
        for scheme in schemes:
            taken.append(take_all(*_scheme_guards(scheme)))
        fused = [scheme._fused_step() for scheme in schemes]
        if any(f is None for f in fused):
            return None
        handles = [f.prepared(scheme) for f, scheme in zip(fused, schemes, strict=True)]
        arguments = [f.arguments(scheme, q) for f, scheme, q in zip(fused, schemes, qs,
                                                                    strict=True)]
        batch = _kinematics.StepBatch(threads - 1)
        try:
            for handle, args in zip(handles, arguments, strict=True):
                batch.submit(handle, args)
            results: list[StepResult] = []
            error: BaseException | None = None
            for i, (f, scheme, q) in enumerate(zip(fused, schemes, qs, strict=True)):
                # While this result is built, the workers run the steps after it.
                try:
                    result = f.finish(scheme, q, batch.wait(i))
                    results.append(scheme._pipeline_step(q) if result is None else result)
                except Exception as exc:  # raised once every scheme has stepped
                    error = exc if error is None else error
        finally:
            batch.stop()
        if error is not None:
            raise error
        return results
    finally:
        for locks in reversed(taken):
            release_all(locks)


def _step_share(schemes: list, qs: list[np.ndarray]) -> tuple[list[StepResult],
                                                               BaseException | None]:
    """One worker's schemes stepped in order; stops at the first error and returns it."""
    out = []
    for scheme, q in zip(schemes, qs, strict=True):
        try:
            out.append(scheme.step(q))
        except BaseException as exc:  # handed to the caller's thread, which raises it
            return out, exc
    return out, None


def _check_independent(schemes: list) -> None:
    """Refuse two entries that share a scheme, robot, task or back-end instance."""
    from hqp.qp.base import QpBackend

    owner: dict[int, int] = {}
    for i, scheme in enumerate(schemes):
        backends = [getattr(scheme, "backend", None), *getattr(scheme, "backends", ())]
        parts = (scheme, scheme.robot, *scheme.stack.tasks,
                 *(b for b in backends if isinstance(b, QpBackend)))
        for obj in parts:
            j = owner.setdefault(id(obj), i)
            if j != i:
                raise ConcurrentUseError(
                    f"schemes[{j}] and schemes[{i}] share a {_part_name(scheme, obj)}: "
                    "step_batch steps independent schemes only; build each on its own robot "
                    "and tasks (robot.copy(), new tasks) and back-end instance")


def _part_name(scheme, obj) -> str:
    """What ``obj`` is to ``scheme``, for a message (its repr only when it is a task)."""
    if obj is scheme:
        return "scheme"
    if obj is scheme.robot:
        return "robot"
    if any(obj is task for task in scheme.stack.tasks):
        return f"task {obj!r}"
    return "QP back-end instance"


def _pool(threads: int) -> ThreadPoolExecutor:
    """The process's pool of ``threads`` workers (made at the first batch of that size)."""
    with _pools_lock:
        pool = _pools.get(threads)
        if pool is None:
            pool = _pools[threads] = ThreadPoolExecutor(threads, thread_name_prefix="hqp-batch")
        return pool


__all__ = ["step_batch"]
