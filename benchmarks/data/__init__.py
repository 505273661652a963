"""Data shipped with :mod:`hqp_benchmarks`: a small subset of the UE-ADL database.

``ue-adl/`` holds, in the database's own layout (see its README.md), the
participant sheet ``ADLinfo.xlsx``, the MIT ``LICENSE`` and, for participant
ADL001, the static calibration trial and four reaching trials (forward and
across, each hand) with their ``*angles.csv``. Any folder in the same layout
(e.g. the full database) can be used instead: the benchmarks take ``--data DIR``.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["UE_ADL_SUBJECTS", "UE_ADL_TRIALS", "default_data_dir", "find_subjects"]

#: Participants in the vendored subset.
UE_ADL_SUBJECTS = ("ADL001",)
#: Dynamic trials vendored for each participant (each with ``<id><code>angles.csv``).
UE_ADL_TRIALS = ("FR1", "AR1", "FL1", "AL1")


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
