"""``python -m hqp_benchmarks human``: the command line and the sweep.

Usage::

    python -m hqp_benchmarks human [--data DIR] [--subjects ID ...] [--trials CODE ...]
                                   [--out DIR] [--workers N] [--scheduler ADDR]
                                   [--models NAME ...] [--quick] [--fit]
                                   [--playback {follow,orientations}] [--arm {arm,arm+girdle}]

Every trial (one job: its capture, then every model variant) runs through
:func:`hqp_benchmarks.common.parallel.run_parallel`: a local process pool
(``--workers``, default 2; 1 runs in this process) or, with ``--scheduler
ADDR``, a dask.distributed cluster, with a progress bar. The local pool's
workers are spawned with one BLAS thread each (:data:`BLAS_THREAD_VARIABLES`):
the optimal-control models' least-squares solver takes an SVD per iteration,
and two workers each threading it over two cores spent a third of a
composite-cost simulation waiting on each other. A trial is captured once:
the sweep of the trained models (``--fit``) gets the first sweep's captures.
Exit status
(:func:`hqp_benchmarks.common.status.exit_status`): 0 when everything ran,
1 when some model failed on some trial (reported), 2 for missing data or a
bad argument, ``100 + n`` when n reaching trials (or participants) were
skipped (bad or missing input), each with its reason in human.md. Trials of
the activities the benchmark does not simulate (drinking, combing) are
listed in human.md and not counted.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import contextlib
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

import hqp

from ..common.parallel import make_executor, run_parallel
from ..common.status import exit_status
from ..data import default_data_dir
from .capture import ARMS, PLAYBACKS, check_arm, check_playback
from .evaluate import evaluate_trial
from .fit import cross_validate, fit_variants
from .models import MODELS, available_models
from .report import write_outputs
from .trials import Skipped, survey_trials

ROOT = Path(__file__).resolve().parents[2]
#: The vendored subset, as for ``playback`` (the same default on every machine; the
#: committed results come from ``--data ../shared/data/ue-adl``, both participants).
DEFAULT_DATA = default_data_dir()
DEFAULT_OUT = ROOT / "benchmarks" / "results" / "human"

__all__ = ["BLAS_THREAD_VARIABLES", "build_parser", "main", "make_executor", "run"]

#: Environment variables that give a spawned worker's BLAS one thread.
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def sweep_executor(executor: cf.Executor | None, workers: int, scheduler: str | None):
    """The executor both sweeps of :func:`run` share.

    The given ``executor``; a dask cluster's (``scheduler``); None (serial)
    for ``workers`` <= 1; else a local pool of ``workers`` spawned processes
    with one BLAS thread each (:data:`BLAS_THREAD_VARIABLES`, read when a
    worker loads numpy; set in this process while the pool lives, then
    restored).
    """
    if executor is not None:
        yield executor
        return
    if scheduler is not None:
        with make_executor(scheduler) as ex:
            yield ex
        return
    if workers <= 1:
        yield None
        return
    saved = {k: os.environ.get(k) for k in BLAS_THREAD_VARIABLES}
    os.environ.update(dict.fromkeys(BLAS_THREAD_VARIABLES, "1"))
    try:
        with make_executor(None, workers, context="spawn") as ex:
            yield ex
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def run(data: Path, subjects: list[str] | None, executor: cf.Executor | None = None, *,
        models: list[str] | None = None, fit: bool = False, quick: bool = False,
        trials: list[str] | None = None, workers: int = 1, scheduler: str | None = None,
        progress: bool = True, playback: str = "follow", arm: str = "arm+girdle") -> dict:
    """Evaluate every trial (and the fit grid), then cross-validate the fits.

    Args:
        data: A folder in the database's layout.
        subjects: Participants (None: all).
        executor: An open executor to run the trials on; None: ``workers``
            / ``scheduler`` (:func:`run_parallel`).
        models: Model names (None: every available one).
        fit: Also run every grid variant and cross-validate.
        quick: One forward and one across reach per subject.
        trials: Trial codes to keep (None: all).
        workers: Local processes when no executor is given.
        scheduler: A dask.distributed address when no executor is given.
        progress: A progress bar on stderr.
        playback: The play-back the reaches stand on (:data:`.capture.PLAYBACKS`).
        arm: The joints the models move (:data:`.capture.ARMS`).

    Returns:
        ``{"subjects", "models", "trials": [evaluate_trial results],
        "skipped": [{"subject", "trial", "reason"}], "fit": [...], "elapsed_s"}``.
    """
    start = time.perf_counter()
    check_playback(playback)
    check_arm(arm)
    specs, skipped = survey_trials(data, subjects, trials)
    if quick:  # one forward and one across reach per subject
        seen, kept = set(), []
        for s in specs:
            if (s.subject, s.task) not in seen:
                seen.add((s.subject, s.task))
                kept.append(s)
        specs = kept
    names = models or available_models()
    variants = [(n, n, {}) for n in names if not MODELS[n].trained]
    fitted = [MODELS[n] for n in names if MODELS[n].grid] if fit else []
    variants += fit_variants(fitted)
    trained = [n for n, m in MODELS.items() if m.trained and (models is None or n in models)]
    keep = bool(fit and trained)  # the trained models' sweep reuses the captures
    with sweep_executor(executor, workers, scheduler) as ex:
        results = run_parallel(evaluate_trial, [(s, str(data), variants, True, None, keep,
                                                 playback, arm) for s in specs],
                               workers=workers, executor=ex, progress=progress, desc="human")
        reaches = {(r["subject"], r["trial"]): r.pop("reach") for r in results if "reach" in r}
        done = []
        for r in results:
            if "error" in r:
                skipped.append(Skipped(r["subject"], r["trial"], r["error"]))
            else:
                done.append(r)
        subjects_run = sorted({t["subject"] for t in done})
        folds = [[s] for s in subjects_run] if len(subjects_run) > 1 else []
        cv = [fold for m in fitted for fold in cross_validate(m, done, folds)]
        priors = []
        if fit and folds and trained:
            priors = _run_trained(trained, done, specs, data, folds, reaches, playback, arm,
                                  workers=workers,
                                  executor=ex, progress=progress)
            names = [*names, *[n for n in trained if n not in names]]
        else:
            names = [n for n in names if not MODELS[n].trained]
    return {"subjects": subjects_run, "models": names, "trials": done, "playback": playback,
            "arm": arm,
            "skipped": [s.as_dict() for s in skipped], "fit": cv, "fit_models":
            [m.name for m in fitted], "posture_priors": priors,
            "elapsed_s": time.perf_counter() - start}


def _run_trained(names: list[str], done: list[dict], specs: list, data: Path,
                 folds: list[list[str]], reaches: dict | None = None,
                 playback: str = "follow", arm: str = "arm+girdle", **parallel
                 ) -> list[dict]:
    """Run the trained models (posture-prior) on each fold's test subjects, in ``done``.

    Each fold's posture prior is fitted on its training subjects' played-back
    end postures (``end_posture_rad`` of each trial); the test trials are
    simulated again with it (one more sweep, on the first sweep's captures
    ``reaches``, (subject, trial) -> :class:`CapturedReach`, where given) and
    their entries merged into ``done``. Returns the priors (per fold: train, test, per task the mean
    and spread [deg] by joint).
    """
    from hqp.human.models.end_posture import PosturePrior

    by_key = {(t["subject"], t["trial"]): t for t in done}
    jobs, out = [], []
    for train in folds:
        rows = [t for t in done if t["subject"] in train]
        joints = list(rows[0]["end_posture_rad"])
        prior = PosturePrior.from_postures(
            [[t["end_posture_rad"][j] for j in joints] for t in rows],
            [t["task"] for t in rows], joints)
        test = sorted({t["subject"] for t in done} - set(train))
        out.append({"train": list(train), "test": test, "joints": joints,
                    "mean_deg": {k: np.degrees(v).round(2).tolist() for k, v in prior.mean.items()},
                    "spread_deg": {k: np.degrees(v).round(2).tolist()
                                   for k, v in prior.spread.items()}})
        variants = [(n, n, {"prior": prior}) for n in names]
        jobs += [(s, str(data), variants, True, (reaches or {}).get((s.subject, s.trial)),
                  False, playback, arm)
                 for s in specs if s.subject in test and (s.subject, s.trial) in by_key]
    for r in run_parallel(evaluate_trial, jobs, desc="human, trained on the other", **parallel):
        t = by_key[(r["subject"], r["trial"])]
        for key in ("simulated", "errors", "paths"):
            t[key].update({k: v for k, v in r.get(key, {}).items() if k in names})
        if "error" in r:
            t["errors"].update({n: r["error"] for n in names})
    return out


def build_parser() -> argparse.ArgumentParser:
    """The argument parser."""
    p = argparse.ArgumentParser(prog="python -m hqp_benchmarks human",
                                description="Simulate every captured reach and compare it "
                                            "with the capture.")
    p.add_argument("--data", type=Path, default=DEFAULT_DATA, metavar="DIR",
                   help=f"a folder in the UE-ADL layout (default {DEFAULT_DATA})")
    p.add_argument("--subjects", nargs="+", metavar="ID", help="participants (default: all)")
    p.add_argument("--trials", nargs="+", metavar="CODE",
                   help="trial codes to run, e.g. FR1 AL2 (default: all)")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, metavar="DIR",
                   help=f"output folder (default {DEFAULT_OUT})")
    p.add_argument("--scheduler", metavar="ADDR", help="dask.distributed scheduler address")
    p.add_argument("--workers", type=int, default=2, metavar="N",
                   help="local worker processes (default 2; 1: in this process)")
    p.add_argument("--models", nargs="+", metavar="NAME",
                   help=f"models (default: all available: {', '.join(available_models())})")
    p.add_argument("--quick", action="store_true",
                   help="one forward and one across reach per subject")
    p.add_argument("--fit", action="store_true",
                   help="fit the free parameters on each subject, test on the others")
    p.add_argument("--playback", choices=PLAYBACKS, default="follow",
                   help="the play-back the reaches stand on: follow (default: the girdle "
                        "manikin, the trunk's and shoulder's translations, the wrist centre and "
                        "the fingertip marker as position levels) or orientations (the 23-dof "
                        "manikin, segment orientations only)")
    p.add_argument("--arm", choices=ARMS, default="arm+girdle",
                   help="the joints the models move: the arm's 7, or with the girdle's 2 "
                        "(default arm+girdle; the same as arm on the 23-dof manikin)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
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
        result = run(args.data, args.subjects, models=args.models, fit=args.fit,
                     quick=args.quick, trials=args.trials, workers=args.workers,
                     scheduler=args.scheduler, progress=not args.quiet,
                     playback=args.playback, arm=args.arm)
    except hqp.errors.HqpError as exc:
        print(f"human: error: {exc}", file=sys.stderr)
        return 2
    counted = [s for s in result["skipped"] if s["covered"]]
    if not result["trials"]:
        for s in result["skipped"]:
            print(f"human: skipped {s['subject']}{s['trial']}: {s['reason']}", file=sys.stderr)
        print("human: error: no trial could be run (reasons above)", file=sys.stderr)
        return exit_status(max(len(counted), 1))
    try:
        written = write_outputs(result, args.out, figures=not args.no_figures, command=command,
                                data=str(args.data))
    except OSError as exc:
        print(f"human: error: cannot write to {args.out}: {exc}; choose another --out DIR",
              file=sys.stderr)
        return 2
    print(f"human: wrote {', '.join(str(w) for w in written)} ({result['elapsed_s']:.0f} s)",
          file=sys.stderr)
    for s in counted:
        print(f"human: skipped {s['subject']}{s['trial']}: {s['reason']}", file=sys.stderr)
    failed = [t for t in result["trials"] if t.get("errors")]
    for t in failed:
        print(f"human: {t['subject']}{t['trial']}: {t['errors']}", file=sys.stderr)
    if counted:
        print(f"human: {len(counted)} skipped (listed in human.md)", file=sys.stderr)
    return exit_status(len(counted), failed=bool(failed))
