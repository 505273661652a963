"""``python -m hqp_benchmarks playback``: UE-ADL captures played back on the manikin (paper §IV.B).

Data: the vendored UE-ADL subset (:func:`hqp_benchmarks.data.default_data_dir`,
ADL001 static + FR1, AR1, FL1, AL1) or ``--data DIR``, any folder in the
database's layout (e.g. ``../shared/data/ue-adl``); ``--subjects`` and
``--trials all`` (every trial with an ``*angles.csv``) choose what is played.

Every trial is compared with the lab's ``*angles.csv`` in the lab's
conventions (:data:`hqp.human.playback.UE_ADL_ANGLES`: sign, zero and forearm-twist
source per column), per participant. The detailed analysis below runs on the
first participant's ``--detail`` trials (default FR1, AR1, DR1 when present):

1. segment orientations from the marker clusters (static-trial calibration,
   subject world, thorax kept still, forearm twist from the hand), played
   back on a manikin of the subject's stature by :func:`hqp.human.playback.adapt`;
2. per-segment residuals (median) and the played-back elbow flexion and
   forearm pronation against the lab's ``*angles.csv``, aligned on the
   movement onset (first sample above 3 % of the peak fingertip speed, RFTP
   low-passed at 10 Hz as the lab did): correlation and RMS difference, raw
   and with the manikin's angles referred to the static trial;
3. the reach (onset to the first stop) analysed like a simulation: hand path
   LI / DI, the 9 global singular values of gaze + TCP translation + hand
   orientation (gaze on the reach target, the final hand position; the
   capture has no head markers, so the played-back head is aimed at it by a
   lowest-priority gaze level) and per level in the paper's cases 2
   (gaze, translation, orientation) and 3 (gaze, orientation, translation),
   beside a closed-loop stack-of-tasks simulation of the same start and end
   (straight line and geodesic on a minimum-jerk law, same duration).

With ``--follow`` (implies ``--scaled``) every trial also gets the hand's
error budget and the play-back's position options
(:mod:`hqp_benchmarks.playback.follow`), the palm compared with the fingertip
marker and with the person's palm (the same point of the hand). With
``--per-side`` the scaled manikin gives each arm its own segment lengths and
carrying angle (``scaled_manikin(per_side=True)``; default: the mean of the
sides).

With ``--girdle`` (implies ``--scaled``) every trial is also played back on
the scaled manikin with a shoulder girdle whose shoulder centre follows the
person's (:mod:`hqp_benchmarks.playback.girdle`): fingertip paths, lab angles
and joints at a limit without and with it, in a section of its own.

Writes ``playback.md`` and PNG figures into the results directory.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path

import hqp
import hqp.human
from hqp.human.playback import (
    adapt,
    manikin_for_subject,
    read_subject_info,
    read_vicon_csv,
)
from hqp.human.scaling import scaled_manikin

from ..common.cli import Study, study_main
from ..common.status import exit_status
from ..data import default_data_dir, find_subjects, parse_trial_code
from .capture import find_trials, trial_side
from .figures import (
    figure_angles,
    figure_global_sv,
    figure_level_sv,
    figure_paths,
    figure_residuals,
)
from .follow import FollowTrial, follow_section, follow_trial
from .girdle import GirdleTrial, girdle_section, girdle_trial
from .report import conventions_section, report
from .run import TrialPlayback, analyse_reach, play_trial
from .scaling import palm_to_fingertip_mm, scaled_section

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_DATA = default_data_dir()
DEFAULT_OUT = ROOT / "benchmarks" / "results" / "playback"
#: Trials given the detailed analysis (those present in the data folder).
TRIALS = ("FR1", "AR1", "DR1")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of the ``playback`` command."""
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA,
                        help="a UE-ADL folder in the database's layout (default: the vendored "
                             "subset, hqp_benchmarks/data/ue-adl)")
    parser.add_argument("--subjects", nargs="+", default=None, metavar="ID",
                        help="participants (default: every <id>/ with <id>_static.csv)")
    parser.add_argument("--subject", default=None, help="one participant (= --subjects ID)")
    parser.add_argument("--trials", nargs="+", default=["all"], metavar="CODE",
                        help="trial codes compared with the lab's angles, or 'all' (default: "
                             "every trial with an *angles.csv)")
    parser.add_argument("--detail", nargs="*", default=list(TRIALS), metavar="CODE",
                        help="right-hand trials of the first participant given the detailed "
                             "analysis (default: FR1 AR1 DR1, those present)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="results directory")
    parser.add_argument("--scheme", default="stack", help="play-back scheme (stack or hqp)")
    parser.add_argument("--stature", type=float, default=None,
                        help="manikin stature [m] (default: the subject's height)")
    parser.add_argument("--scaled", action="store_true",
                        help="manikin scaled to the person from the static trial's markers "
                             "(hqp.human.scaling), not from stature alone")
    parser.add_argument("--per-side", action="store_true",
                        help="with the scaled manikin: each arm its own segment lengths and "
                             "carrying angle from the static trial (default: the mean of the "
                             "sides)")
    parser.add_argument("--girdle", action="store_true",
                        help="also play every trial back with the shoulder girdle (implies "
                        "--scaled) and report both")
    parser.add_argument("--follow", action="store_true",
                        help="also report the hand's error budget and the play-back's "
                             "position options (trunk translation, girdle, joint centres; "
                             "implies --scaled)")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the play-back analysis and write ``playback.md`` and figures.

    Args:
        argv: Command-line arguments (without the program and subcommand).

    Returns:
        The exit status: 0 when every trial was played back, 2 when the data
        are missing or a named trial is unknown, ``100 + n`` when n trials
        (or participants) were skipped (:func:`exit_status`; reasons in
        playback.md).
    """
    return study_main(PLAYBACK, argv)


def run(args: argparse.Namespace, parser: argparse.ArgumentParser, raw: list[str]) -> int:
    """Run the play-back analysis on parsed options (see :func:`main`)."""
    info_path = args.data / "ADLinfo.xlsx"
    if not args.data.is_dir() or not info_path.is_file():
        print(f"playback: UE-ADL data not found at {args.data} (need ADLinfo.xlsx and "
              "<id>/<id>_static.csv); pass --data DIR")
        return 2
    subjects = ([args.subject] if args.subject else args.subjects) or find_subjects(args.data)
    missing = [s for s in subjects if not (args.data / s / f"{s}_static.csv").is_file()]
    if missing or not subjects:
        print(f"playback: no participant {', '.join(missing) or '(none found)'} in "
              f"{args.data} (need <id>/<id>_static.csv); pass --subjects ID ...")
        return 2
    every: dict[str, dict[str, TrialPlayback]] = {}
    trials, reaches = {}, {}
    scalings: dict = {}
    scaled_distances: dict[str, dict[str, float]] = {}
    stature_distances: dict[str, dict[str, float]] = {}
    skipped: list[tuple[str, str]] = []  # (subject + code, reason)
    girdles: list[GirdleTrial] = []
    follows: list[FollowTrial] = []
    args.scaled = args.scaled or args.girdle or args.follow
    robot = info = None
    for subject in subjects:
        try:
            s_info = read_subject_info(info_path, subject)
            s_robot = manikin_for_subject(s_info, stature=args.stature)
            if args.scaled:
                stature_robot = s_robot
                static = read_vicon_csv(args.data / subject / f"{subject}_static.csv")
                s_robot, scalings[subject] = scaled_manikin(static, s_info,
                                                            stature=args.stature,
                                                            per_side=args.per_side)
                if args.girdle or args.follow:
                    girdle_robot, scalings[subject] = scaled_manikin(
                        static, s_info, stature=args.stature, girdle=True,
                        per_side=args.per_side)
        except hqp.errors.HqpError as exc:
            skipped.append((subject, f"no manikin for the participant: {exc}"))
            continue
        available = find_trials(args.data, subject)
        codes = available if args.trials == ["all"] else list(args.trials)
        unknown = [c for c in codes if c not in available]
        if unknown and args.trials != ["all"]:
            print(f"playback: {subject} has no trial {', '.join(unknown)} with an angles file "
                  f"in {args.data} (available: {', '.join(available)})")
            return 2
        readable = []
        for code in codes:
            try:
                parse_trial_code(code)
                readable.append(code)
            except hqp.errors.InvalidInputError as exc:
                skipped.append((f"{subject}{code}", str(exc)))
        first = robot is None
        detail = [c for c in args.detail if c in readable and trial_side(c) == "R"] \
            if first else []
        every[subject] = {}
        for code in dict.fromkeys(readable + detail):
            start = time.perf_counter()
            try:
                tp = play_trial(args.data, subject, code, s_robot, scheme=args.scheme,
                                pronation_variants=("forearm",))
                if code in detail:
                    reaches[code] = analyse_reach(s_robot, tp, args.scheme)
            except hqp.errors.HqpError as exc:
                skipped.append((f"{subject}{code}", f"{type(exc).__name__}: {exc}"))
                print(f"playback: {subject} {code} skipped: {exc}", flush=True)
                continue
            if code in readable:
                every[subject][code] = tp
                if args.scaled:
                    scaled_distances.setdefault(subject, {})[code] = \
                        palm_to_fingertip_mm(s_robot, tp)
                    stature_distances.setdefault(subject, {})[code] = palm_to_fingertip_mm(
                        stature_robot, tp, adapt(stature_robot, tp.orientations,
                                                 scheme=args.scheme).q)
                if args.girdle:
                    girdles.append(girdle_trial(args.data, tp, s_robot, girdle_robot,
                                                args.scheme))
                if args.follow:
                    try:
                        follows.append(follow_trial(args.data, tp, s_robot, girdle_robot,
                                                    args.scheme))
                    except hqp.errors.HqpError as exc:
                        skipped.append((f"{subject}{code} (--follow)",
                                        f"{type(exc).__name__}: {exc}"))
            if code in detail:
                trials[code] = tp
            print(f"playback: {subject} {code} done in {time.perf_counter() - start:.1f} s",
                  flush=True)
        if first:
            robot, info, detail_subject = s_robot, s_info, subject
    if robot is None:
        print(f"playback: no participant could be played back: {skipped}")
        return exit_status(len(skipped))
    args.out.mkdir(parents=True, exist_ok=True)
    figures = []
    if not args.no_figures and trials:
        for name, draw in (("residuals.png", lambda p: figure_residuals(trials, p)),
                           ("angles.png", lambda p: figure_angles(robot, trials, p)),
                           ("hand_paths.png", lambda p: figure_paths(trials, reaches, p)),
                           ("singular_values_global.png", lambda p: figure_global_sv(reaches, p)),
                           ("singular_values_levels.png", lambda p: figure_level_sv(reaches, p))):
            draw(args.out / name)
            figures.append(name)
    vendored = args.data.resolve() == DEFAULT_DATA.resolve()
    data = "the vendored subset hqp_benchmarks/data/ue-adl" if vendored else \
        f"{args.data.name}/ ({', '.join(subjects)})"
    command = "python -m hqp_benchmarks playback" + "".join(f" {a}" for a in raw)
    if not vendored:  # no machine-specific absolute path in the report
        command = command.replace(str(args.data), f".../{args.data.name}")
    robot_info = {"subject": detail_subject, "stature": float(args.stature or info["height"]),
                  "sex": "female" if info.get("gender") == "F" else "male",
                  "mass": float(info.get("mass") or float("nan")),
                  "scheme": args.scheme, "joints": robot.joint_names, "data": data,
                  "command": command}
    text = report(robot_info, trials, reaches, figures,
                  conventions=conventions_section(every, data))
    if args.scaled:
        text = text.replace("## Residual orientation error", "\n".join(
            scaled_section(scalings, scaled_distances, stature_distances))
            + "\n## Residual orientation error", 1)
    if args.girdle and girdles:
        text = text.replace("## Residual orientation error", "\n".join(
            girdle_section(girdles)) + "\n## Residual orientation error", 1)
    if args.follow and follows:
        text = text.replace("## Residual orientation error", "\n".join(
            follow_section(follows)) + "\n## Residual orientation error", 1)
    if skipped:
        text += "\n## Skipped\n\n" + "".join(f"- {what}: {why}\n" for what, why in skipped)
    (args.out / "playback.md").write_text(text, encoding="utf-8")
    print(f"playback: wrote {args.out / 'playback.md'}"
          + (f"; {len(skipped)} skipped (listed there)" if skipped else ""))
    return exit_status(len(skipped))


PLAYBACK = Study("playback", "UE-ADL captures played back on the manikin",
                 __doc__.splitlines()[0], add_arguments, run)

if __name__ == "__main__":
    raise SystemExit(main())
