"""Enumerate the reaching trials of a UE-ADL data folder.

The database layout: ``<data>/<subject>/<subject>_static.csv`` (static
calibration) and ``<data>/<subject>/<subject><T><S><n>.csv`` for the dynamic
trials, with task ``T`` = ``F`` (forward reach) or ``A`` (reach across the
body), hand ``S`` = ``L`` or ``R`` and trial number ``n``. The participant
sheet is ``<data>/ADLinfo.xlsx``. Every other dynamic trial file is read for
its code (:func:`hqp_benchmarks.data.parse_trial_code`) and listed as skipped
with the reason: an activity the benchmark does not simulate (drinking
``D<L|R><n>``, combing ``C<L|R><n>``) or a code that is not the database's.
The lab's ``*angles.csv`` are not trials.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import hqp

from ..data import find_subjects, parse_trial_code, trial_files

#: The activities the benchmark simulates (the reaches), in report order.
TASKS = ("forward", "across")
HANDS = {"L": "left", "R": "right"}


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


@dataclass(frozen=True)
class Skipped:
    """A trial (or a participant) left out of the run, and why.

    Attributes:
        subject: Participant code.
        trial: Trial code ("" for the whole participant).
        reason: Why, in words a user can act on.
        covered: False for a trial of an activity the benchmark does not
            simulate (listed, not an error); True for a trial it should have
            run (bad or missing input: counted in the exit status).
    """

    subject: str
    trial: str
    reason: str
    covered: bool = True

    def as_dict(self) -> dict[str, str | bool]:
        """``{"subject", "trial", "reason", "covered"}``."""
        return {"subject": self.subject, "trial": self.trial, "reason": self.reason,
                "covered": self.covered}


def survey_trials(data: Path, subjects: list[str] | None = None,
                  codes: list[str] | None = None) -> tuple[list[TrialSpec], list[Skipped]]:
    """Every trial file of the named subjects: the reaches to run, the rest skipped.

    Args:
        data: The data folder (database layout, see the module docstring).
        subjects: Participant codes; None for every subject folder.
        codes: Trial codes to keep (e.g. ``["FR1", "AL2"]``); None for all.

    Returns:
        (reaches sorted by subject, task (forward first), hand and number;
        the other trial files with the reason each is not simulated).

    Raises:
        DataNotFound: The folder or a named subject (or its static trial)
            is missing.
    """
    data = Path(data)
    known = list_subjects(data)
    subjects = known if subjects is None else list(subjects)
    missing = [s for s in subjects if s not in known]
    if missing:
        raise DataNotFound(f"subjects {missing} not found in {str(data)!r} (need <id>/"
                           f"<id>_static.csv); found {known}")
    out, skipped = [], []
    for subject in subjects:
        folder = data / subject
        found = []
        for code, path in trial_files(data, subject).items():
            if codes is not None and code not in codes:
                continue
            try:
                c = parse_trial_code(code)
            except hqp.errors.InvalidInputError as exc:
                skipped.append(Skipped(subject, code, str(exc)))
                continue
            if c.activity not in TASKS:
                skipped.append(Skipped(subject, code, f"{c.activity} trial: the benchmark "
                                       "simulates the forward and across reaches only",
                                       covered=False))
                continue
            found.append(TrialSpec(subject, code, c.hand, c.activity, path,
                                   folder / f"{subject}_static.csv"))
        if not found and codes is None:
            skipped.append(Skipped(subject, "", f"no reaching trial (<id>F|A L|R <n>.csv) in "
                                   f"{str(folder)!r}"))
        found.sort(key=lambda t: (TASKS.index(t.task), t.hand, int(t.trial[2:])))
        out += found
    return out, skipped


def list_trials(data: Path, subjects: list[str] | None = None) -> list[TrialSpec]:
    """Every forward and across reach of the named subjects (default: all), sorted.

    Args:
        data: The data folder (database layout, see the module docstring).
        subjects: Participant codes; None for every subject folder.

    Returns:
        The trials, by subject, task (forward first), hand and number
        (:func:`survey_trials` without the skipped files).

    Raises:
        DataNotFound: The folder, a named subject or its static trial is
            missing, or no subject has a reaching trial.
    """
    found, skipped = survey_trials(data, subjects)
    if not found:
        raise DataNotFound(f"no reaching trial (<id>F|A L|R <n>.csv) in {str(data)!r}: "
                           + "; ".join(f"{s.subject}{s.trial}: {s.reason}" for s in skipped))
    return found
