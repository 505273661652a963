"""Enumerate the reaching trials of a UE-ADL data folder.

The database layout: ``<data>/<subject>/<subject>_static.csv`` (static
calibration) and ``<data>/<subject>/<subject><T><S><n>.csv`` for the dynamic
trials, with task ``T`` = ``F`` (forward reach) or ``A`` (reach across the
body), hand ``S`` = ``L`` or ``R`` and trial number ``n``. The participant
sheet is ``<data>/ADLinfo.xlsx``. Other trials (drinking ``DR1``, the lab's
``*angles.csv``) are ignored.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import hqp

from ..data import find_subjects

TASKS = {"F": "forward", "A": "across"}
HANDS = {"L": "left", "R": "right"}
_TRIAL = re.compile(r"^(?P<subject>.+?)(?P<task>[FA])(?P<hand>[LR])(?P<n>\d+)\.csv$")


class DataNotFound(hqp.errors.HqpError):
    """The data folder, a subject or its static trial is missing."""


@dataclass(frozen=True)
class TrialSpec:
    """One reaching trial file.

    Attributes:
        subject: Participant code, e.g. ``"ADL002"``.
        trial: The code in the file name, e.g. ``"FL3"``.
        hand: ``"left"`` or ``"right"``.
        task: ``"forward"`` or ``"across"``.
        path: The trial's CSV file.
        static: The subject's static trial CSV file.
    """

    subject: str
    trial: str
    hand: str
    task: str
    path: Path
    static: Path

    @property
    def side(self) -> str:
        """``"L"`` or ``"R"`` (the capture's side code)."""
        return self.hand[0].upper()

    @property
    def label(self) -> str:
        """``"ADL002FL3"``."""
        return f"{self.subject}{self.trial}"


def list_subjects(data: Path) -> list[str]:
    """Subject folders of ``data`` that hold a ``<id>_static.csv``, sorted.

    Raises:
        DataNotFound: ``data`` is not a folder.
    """
    data = Path(data)
    if not data.is_dir():
        raise DataNotFound(f"data folder {str(data)!r} does not exist; pass --data DIR, the "
                           "folder holding <subject>/<subject>_static.csv and ADLinfo.xlsx")
    return find_subjects(data)


def list_trials(data: Path, subjects: list[str] | None = None) -> list[TrialSpec]:
    """Every forward and across reach of the named subjects (default: all), sorted.

    Args:
        data: The data folder (database layout, see the module docstring).
        subjects: Participant codes; None for every subject folder.

    Returns:
        The trials, by subject, task (forward first), hand and number.

    Raises:
        DataNotFound: The folder, a named subject or its static trial is
            missing, or a subject has no reaching trial.
    """
    data = Path(data)
    known = list_subjects(data)
    subjects = known if subjects is None else list(subjects)
    missing = [s for s in subjects if s not in known]
    if missing:
        raise DataNotFound(f"subjects {missing} not found in {str(data)!r} (need <id>/"
                           f"<id>_static.csv); found {known}")
    out = []
    for subject in subjects:
        folder = data / subject
        found = []
        for p in folder.iterdir():
            m = _TRIAL.match(p.name)
            if m and m["subject"] == subject:
                found.append(TrialSpec(subject, f"{m['task']}{m['hand']}{m['n']}",
                                       HANDS[m["hand"]], TASKS[m["task"]], p,
                                       folder / f"{subject}_static.csv"))
        if not found:
            raise DataNotFound(f"subject {subject!r} in {str(folder)!r} has no reaching trial "
                               "(<id>F|A L|R <n>.csv)")
        order = {"forward": 0, "across": 1}
        found.sort(key=lambda t: (order[t.task], t.hand, int(t.trial[2:])))
        out += found
    return out
