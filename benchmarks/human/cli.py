"""``python -m hqp_benchmarks human``: the command line and the executor.

Usage::

    python -m hqp_benchmarks human [--data DIR] [--subjects ID ...] [--out DIR]
                                   [--scheduler ADDR] [--quick] [--fit]

The trials run on a :mod:`concurrent.futures` executor: a local process pool
(``--workers``, default 2) or, with ``--scheduler ADDR``, a dask.distributed
cluster (``Client(ADDR).get_executor()``). Exit status 0 when everything ran,
1 when some trial or model failed (reported), 2 for missing data or a bad
argument.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import contextlib
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

import hqp

from ..data import default_data_dir
from .evaluate import evaluate_trial
from .fit import cross_validate, fit_variants
from .models import MODELS, available_models
from .report import write_outputs
from .trials import list_trials

ROOT = Path(__file__).resolve().parents[2]
#: The vendored subset, as for ``playback`` (the same default on every machine; the
#: committed results come from ``--data ../shared/data/ue-adl``, both participants).
DEFAULT_DATA = default_data_dir()
DEFAULT_OUT = ROOT / "benchmarks" / "results" / "human"


@contextlib.contextmanager
def make_executor(scheduler: str | None = None, workers: int = 2) -> Iterator[cf.Executor]:
    """A process pool of ``workers``, or a dask.distributed executor on ``scheduler``.

    Raises:
        hqp.errors.MissingDependencyError: ``scheduler`` given without dask.distributed.
    """
    if scheduler is None:
        with cf.ProcessPoolExecutor(max_workers=max(1, workers)) as ex:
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


def run(data: Path, subjects: list[str] | None, executor: cf.Executor, *,
        models: list[str] | None = None, fit: bool = False, quick: bool = False,
        progress: bool = True) -> dict:
    """Evaluate every trial (and the fit grid) on ``executor``.

    Returns:
        ``{"subjects", "models", "trials": [evaluate_trial results], "fit": [...],
        "elapsed_s"}``.
    """
    start = time.perf_counter()
    specs = list_trials(data, subjects)
    if quick:  # one forward and one across reach per subject
        seen, kept = set(), []
        for s in specs:
            if (s.subject, s.task) not in seen:
                seen.add((s.subject, s.task))
                kept.append(s)
        specs = kept
    names = models or available_models()
    variants = [(n, n, {}) for n in names]
    fitted = [MODELS[n] for n in names if MODELS[n].grid] if fit else []
    variants += fit_variants(fitted)
    futures = [executor.submit(evaluate_trial, s, str(data), variants) for s in specs]
    trials = []
    for i, f in enumerate(futures):
        trials.append(f.result())
        if progress:
            print(f"human: {i + 1}/{len(futures)} {specs[i].label} "
                  f"({time.perf_counter() - start:.0f} s)", file=sys.stderr)
    subjects_run = sorted({s.subject for s in specs})
    folds = [[s] for s in subjects_run] if len(subjects_run) > 1 else []
    cv = [fold for m in fitted for fold in cross_validate(m, trials, folds)]
    return {"subjects": subjects_run, "models": names, "trials": trials, "fit": cv,
            "elapsed_s": time.perf_counter() - start}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser."""
    p = argparse.ArgumentParser(prog="python -m hqp_benchmarks human",
                                description="Simulate every captured reach and compare it "
                                            "with the capture.")
    p.add_argument("--data", type=Path, default=DEFAULT_DATA, metavar="DIR",
                   help=f"a folder in the UE-ADL layout (default {DEFAULT_DATA})")
    p.add_argument("--subjects", nargs="+", metavar="ID", help="participants (default: all)")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, metavar="DIR",
                   help=f"output folder (default {DEFAULT_OUT})")
    p.add_argument("--scheduler", metavar="ADDR", help="dask.distributed scheduler address")
    p.add_argument("--workers", type=int, default=2, metavar="N",
                   help="local worker processes (default 2)")
    p.add_argument("--models", nargs="+", metavar="NAME",
                   help=f"models (default: all available: {', '.join(available_models())})")
    p.add_argument("--quick", action="store_true",
                   help="one forward and one across reach per subject")
    p.add_argument("--fit", action="store_true",
                   help="fit the free parameters on each subject, test on the others")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; returns the exit status (see the module docstring)."""
    args = build_parser().parse_args(list(argv) if argv is not None else None)
    unknown = [m for m in args.models or [] if m not in MODELS]
    if unknown:
        print(f"human: error: unknown models {unknown}; known: {', '.join(MODELS)}",
              file=sys.stderr)
        return 2
    command = "python -m hqp_benchmarks human " + " ".join(
        sys.argv[2:] if argv is None else list(argv))
    try:
        with make_executor(args.scheduler, args.workers) as ex:
            result = run(args.data, args.subjects, ex, models=args.models, fit=args.fit,
                         quick=args.quick, progress=not args.quiet)
    except hqp.errors.HqpError as exc:
        print(f"human: error: {exc}", file=sys.stderr)
        return 2
    try:
        written = write_outputs(result, args.out, figures=not args.no_figures, command=command,
                                data=str(args.data))
    except OSError as exc:
        print(f"human: error: cannot write to {args.out}: {exc}; choose another --out DIR",
              file=sys.stderr)
        return 2
    print(f"human: wrote {', '.join(str(w) for w in written)} ({result['elapsed_s']:.0f} s)",
          file=sys.stderr)
    failed = [t for t in result["trials"] if "error" in t or t.get("errors")]
    for t in failed:
        print(f"human: {t['subject']}{t['trial']}: {t.get('error') or t['errors']}",
              file=sys.stderr)
    return 1 if failed else 0
