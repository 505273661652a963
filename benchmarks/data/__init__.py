"""Data shipped with :mod:`hqp_benchmarks`: a small subset of the UE-ADL database.

``ue-adl/`` holds, in the database's own layout (see its README.md), the
participant sheet ``ADLinfo.xlsx``, the MIT ``LICENSE`` and, for participant
ADL001, the static calibration trial and four reaching trials (forward and
across, each hand) with their ``*angles.csv``. Any folder in the same layout
(e.g. the full database) can be used instead: the benchmarks take ``--data DIR``.

Trial codes. A dynamic trial is ``<id><code>.csv`` with ``<code>`` =
``<activity><hand><n>``: activity ``F`` (reach forward), ``A`` (reach across
the body), ``D`` (drinking) or ``C`` (combing the hair), hand ``L`` or ``R``,
repetition ``n`` (e.g. ``FR1``, ``AL3``, ``DR1``, ``DL2``, ``CR5``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import hqp

__all__ = ["ACTIVITIES", "UE_ADL_SUBJECTS", "UE_ADL_TRIALS", "TrialCode", "default_data_dir",
           "find_subjects", "parse_trial_code", "trial_files"]

#: Participants in the vendored subset.
UE_ADL_SUBJECTS = ("ADL001",)
#: Dynamic trials vendored for each participant (each with ``<id><code>angles.csv``).
UE_ADL_TRIALS = ("FR1", "AR1", "FL1", "AL1")
#: Activity letter of a trial code -> activity.
ACTIVITIES = {"F": "forward", "A": "across", "D": "drinking", "C": "comb"}
_CODE = re.compile(r"^(?P<activity>[FADC])(?P<hand>[LR])(?P<n>[0-9]+)$")


@dataclass(frozen=True)
class TrialCode:
    """A parsed UE-ADL trial code.

    Attributes:
        code: The code, e.g. ``"DL2"``.
        activity: ``"forward"``, ``"across"``, ``"drinking"`` or ``"comb"``.
        side: The moving hand, ``"L"`` or ``"R"``.
        number: The repetition (1, 2, ...).
    """

    code: str
    activity: str
    side: str
    number: int

    @property
    def hand(self) -> str:
        """``"left"`` or ``"right"``."""
        return "left" if self.side == "L" else "right"


def parse_trial_code(code: str) -> TrialCode:
    """Parse a trial code ``<F|A|D|C><L|R><n>`` (see the module docstring).

    Raises:
        hqp.errors.InvalidInputError: ``code`` is not of that form.
    """
    m = _CODE.match(code) if isinstance(code, str) else None
    if m is None:
        raise hqp.errors.InvalidInputError(
            f"trial code {code!r} is not a UE-ADL code; expected <activity><hand><n> with "
            "activity F (forward), A (across), D (drinking) or C (comb), hand L or R and a "
            "repetition number (e.g. FR1, AL3, DR1, DL2, CR5)")
    return TrialCode(code, ACTIVITIES[m["activity"]], m["hand"], int(m["n"]))


def trial_files(data_dir: Path, subject: str) -> dict[str, Path]:
    """Every dynamic trial file of a participant folder, by the code in its name.

    ``<data_dir>/<subject>/<subject><code>.csv``, the static trial and the
    lab's ``*angles.csv`` left out; the codes are not checked here (use
    :func:`parse_trial_code`), so a file of an unknown activity is listed too.

    Returns:
        Code -> path, sorted by code.
    """
    folder = Path(data_dir) / subject
    out = {}
    for p in folder.glob(f"{subject}*.csv"):
        code = p.name[len(subject):-len(".csv")]
        if code and code != "_static" and not code.endswith("angles"):
            out[code] = p
    return dict(sorted(out.items()))


def default_data_dir() -> Path:
    """The vendored UE-ADL folder (``<id>/`` participant folders and ``ADLinfo.xlsx``).

    Returns:
        Absolute path of ``hqp_benchmarks/data/ue-adl`` (inside the checkout
        or the installed package).
    """
    return Path(__file__).resolve().parent / "ue-adl"


def find_subjects(data_dir: Path) -> list[str]:
    """Participant folders of a UE-ADL folder (those holding ``<id>_static.csv``), sorted.

    Args:
        data_dir: A folder in the database's layout.
    """
    return sorted(p.name for p in Path(data_dir).iterdir()
                  if p.is_dir() and (p / f"{p.name}_static.csv").is_file())
