"""Run a sweep of independent jobs serially, on a process pool or on a dask cluster.

:func:`run_parallel` is the one way the studies fan work out: the same
function and job list give the same results, in the same order, whichever
executor runs them (jobs must be deterministic and picklable for the pool
and the cluster).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import hqp

__all__ = ["make_executor", "run_parallel"]


@contextlib.contextmanager
def make_executor(scheduler: str | None = None, workers: int = 2,
                  context: str | None = None) -> Iterator[cf.Executor]:
    """A process pool of ``workers``, or a dask.distributed executor on ``scheduler``.

    Args:
        scheduler: A dask.distributed scheduler address (``"tcp://host:8786"``),
            or None for a local :class:`concurrent.futures.ProcessPoolExecutor`.
        workers: Processes of the local pool (at least 1).
        context: The local pool's multiprocessing start method (``"spawn"``,
            ``"fork"``; None: the platform's default).

    Raises:
        hqp.errors.MissingDependencyError: ``scheduler`` given without dask.distributed.
    """
    if scheduler is None:
        mp_context = None if context is None else multiprocessing.get_context(context)
        with cf.ProcessPoolExecutor(max_workers=max(1, int(workers)), mp_context=mp_context) as ex:
            yield ex
        return
    try:
        from distributed import Client
    except ImportError as exc:
        raise hqp.errors.MissingDependencyError(
            f"--scheduler {scheduler} needs dask.distributed, which is not installed; install "
            "it with: pip install 'dask[distributed]' (or the hqp[bench] extra)") from exc
    with Client(scheduler) as client:
        yield client.get_executor()


def _progress(total: int, desc: str, enabled: bool):
    if not enabled:
        return contextlib.nullcontext(None)
    try:
        from tqdm import tqdm
    except ImportError as exc:
        raise hqp.errors.MissingDependencyError(
            "progress bars need tqdm, which is not installed; install it with: pip install "
            "tqdm (or the hqp[bench] extra), or run without progress") from exc
    return tqdm(total=total, desc=desc, unit="job", dynamic_ncols=True)


def run_parallel(fn: Callable[..., Any], jobs: Sequence[tuple], *, workers: int = 2,
                 scheduler: str | None = None, executor: cf.Executor | None = None,
                 progress: bool = False, desc: str = "", context: str | None = None) -> list[Any]:
    """``[fn(*job) for job in jobs]``, on the executor chosen.

    Args:
        fn: A module-level function (picklable), deterministic in its arguments.
        jobs: Positional argument tuples, one per call.
        workers: 1 (or less) runs the jobs in this process, one after the
            other; more runs them on a local process pool of that many
            workers (ignored with ``scheduler`` or ``executor``).
        scheduler: A dask.distributed scheduler address: the jobs run on
            that cluster.
        executor: An open :class:`concurrent.futures.Executor` to use instead
            (e.g. one :func:`make_executor` shared by several sweeps).
        progress: Show a tqdm progress bar (on stderr).
        desc: The progress bar's label.
        context: The local pool's start method (see :func:`make_executor`).

    Returns:
        The results, in the order of ``jobs``. An exception raised by a job
        propagates (after the running jobs finish); catch what a job may
        normally raise inside ``fn``.

    Raises:
        hqp.errors.InvalidInputError: ``jobs`` is not a sequence of tuples.
        hqp.errors.MissingDependencyError: ``scheduler`` without dask.distributed,
            or ``progress`` without tqdm.
    """
    jobs = list(jobs)
    bad = [i for i, j in enumerate(jobs) if not isinstance(j, tuple)]
    if bad:
        raise hqp.errors.InvalidInputError(
            f"jobs must be tuples of positional arguments; job {bad[0]} is a "
            f"{type(jobs[bad[0]]).__name__}: wrap it as (arg,)")
    with _progress(len(jobs), desc, progress) as bar:
        if executor is None and scheduler is None and workers <= 1:
            serial = []
            for job in jobs:
                serial.append(fn(*job))
                if bar is not None:
                    bar.update(1)
            return serial
        with contextlib.ExitStack() as stack:
            ex = executor if executor is not None else stack.enter_context(
                make_executor(scheduler, workers, context))
            futures = [ex.submit(fn, *job) for job in jobs]
            index = {f: i for i, f in enumerate(futures)}
            out: list[Any] = [None] * len(jobs)
            for f in cf.as_completed(futures):
                out[index[f]] = f.result()
                if bar is not None:
                    bar.update(1)
            return out
