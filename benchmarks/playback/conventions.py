"""``python -m hqp_benchmarks lab-conventions``: which decomposition matches the lab's angles?

A search for the UE-ADL lab's undocumented shoulder and wrist conventions, on
the captured segment frames themselves (no manikin): for every trial with an
``*angles.csv``, the relative rotations thorax -> upper arm and forearm ->
hand (the hand in the forearm's reference-posture axes; the forearm's twist
from the hand or from its own cluster) are decomposed in each of the 12
Euler / Cardan sequences, as they are or referred to the static trial, left
sides mirrored; each angle of each decomposition is correlated with each lab
column over the lab's frames (aligned on the movement onset, as
``python -m hqp_benchmarks playback`` does). A candidate's sign is fixed once
per column (the sign of its median r); it is ranked by its smallest r over
the trials. Writes ``conventions_search.md``.
"""

from __future__ import annotations

import argparse
import itertools
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from hqp.human.playback import read_lab_angles, read_vicon_csv, segment_orientations
from hqp.human.playback.segments import _HAND_IN_FOREARM

from ..common.cli import Study, study_main
from ..data import default_data_dir, find_subjects
from .capture import find_trials, fingertip, movement_window, speed, trial_side

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_OUT = ROOT / "benchmarks" / "results" / "playback_scaled"
SEQUENCES = ["".join(p) for p in itertools.permutations("XYZ")] + [
    "XYX", "XZX", "YXY", "YZY", "ZXZ", "ZYZ"]
SHOULDER = ("Shoulder horiz abd-adduction", "Shoulder flexion-extension",
            "Shoulder internal-external rotation")
WRIST = ("wrist flexion-extension", "wrist radial-ulnar deviation")


def _relative(static, trial, side: str, twist: str) -> tuple[dict, dict, int]:
    """Relative rotations over the trial and in the static, and the onset index."""
    so = segment_orientations(static, trial, side=side, world="subject", thorax="still",
                              pronation=twist)
    ss = segment_orientations(static, static, side=side, world="subject", thorax="still",
                              pronation=twist)
    h = _HAND_IN_FOREARM[side]
    rel = {"shoulder": so.relative("thorax", "upper_arm"),
           f"wrist ({twist} twist)": so.relative("forearm", "hand") @ h.T}
    ref = {"shoulder": ss.relative("thorax", "upper_arm")[0],
           f"wrist ({twist} twist)": ss.relative("forearm", "hand")[0] @ h.T}
    onset, _ = movement_window(speed(fingertip(trial, so.world_rotation,
                                               marker=f"{side}FTP"), trial.rate))
    return rel, ref, onset


def search(data: Path, subjects: Sequence[str]) -> dict[tuple, list[float]]:
    """(column, relative, zero, sequence, angle index) -> r per trial."""
    out: dict[tuple, list[float]] = {}
    for subject in subjects:
        static = read_vicon_csv(data / subject / f"{subject}_static.csv")
        for code in find_trials(data, subject):
            side = trial_side(code)
            trial = read_vicon_csv(data / subject / f"{subject}{code}.csv")
            lab = read_lab_angles(data / subject / f"{subject}{code}angles.csv")
            rel, ref = {}, {}
            for twist in ("hand", "forearm"):
                r, z, onset = _relative(static, trial, side, twist)
                rel.update(r)
                ref.update(z)
            mirror = np.diag([1.0, -1.0, 1.0]) if side == "L" else np.eye(3)
            for key, rots in rel.items():
                n = len(lab[SHOULDER[0]])
                rots = mirror @ rots[onset:onset + n] @ mirror
                ok = np.isfinite(rots).all(axis=(1, 2))
                columns = SHOULDER if key == "shoulder" else WRIST
                for zero in ("none", "static"):
                    r0 = mirror @ ref[key] @ mirror
                    mats = rots if zero == "none" else r0.T @ rots
                    for seq in SEQUENCES:
                        ang = np.full((len(mats), 3), np.nan)
                        ang[ok] = Rotation.from_matrix(mats[ok]).as_euler(seq)
                        for col in columns:
                            y = lab[col][:len(mats)]
                            for c in range(3):
                                m = np.isfinite(ang[:, c]) & np.isfinite(y)
                                if m.sum() >= 5:
                                    r = float(np.corrcoef(ang[m, c], y[m])[0, 1])
                                    out.setdefault((col, key, zero, seq, c), []).append(r)
    return out


def report(results: dict[tuple, list[float]], best: int = 3) -> str:
    """Markdown: the best candidates of each lab column by their smallest r."""
    lines = ["# Searching the UE-ADL lab's shoulder and wrist conventions", "",
             __doc__.split("\n\n", 1)[1].strip(), "",
             "| lab column | relative rotation | zero | sequence | angle | sign | median r | "
             "min r | trials |", "|---|---|---|---|---|---|---|---|---|"]
    for col in SHOULDER + WRIST:
        ranked = []
        for key, rs in results.items():
            if key[0] != col:
                continue
            rs = np.asarray(rs)
            sign = 1.0 if np.median(rs) >= 0 else -1.0
            ranked.append((float(np.min(sign * rs)), float(np.median(sign * rs)), sign, key,
                           len(rs)))
        ranked.sort(key=lambda x: -x[0])
        for low, med, sign, key, n in ranked[:best]:
            lines.append(f"| {col} | {key[1]} | {key[2]} | {key[3]} | {key[4] + 1} | "
                         f"{sign:+.0f} | {med:.3f} | {low:.3f} | {n} |")
    return "\n".join(lines) + "\n"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of the ``lab-conventions`` command."""
    parser.add_argument("--data", type=Path, default=default_data_dir())
    parser.add_argument("--subjects", nargs="+", default=None)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the search (module docstring); 0 on success, 2 without data."""
    return study_main(LAB_CONVENTIONS, argv)


def run(args: argparse.Namespace, parser: argparse.ArgumentParser, argv: list[str]) -> int:
    """Run the search on parsed options (see :func:`main`)."""
    if not (args.data / "ADLinfo.xlsx").is_file():
        print(f"lab-conventions: no UE-ADL data at {args.data}; pass --data DIR")
        return 2
    subjects = args.subjects or find_subjects(args.data)
    text = report(search(args.data, subjects))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "conventions_search.md").write_text(text, encoding="utf-8")
    print(f"lab-conventions: wrote {args.out / 'conventions_search.md'}")
    return 0


LAB_CONVENTIONS = Study("lab-conventions", "search the UE-ADL lab's angle conventions",
                        __doc__.splitlines()[0], add_arguments, run)

if __name__ == "__main__":
    raise SystemExit(main())
