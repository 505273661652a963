"""Result tables: pandas DataFrames written as markdown (``DataFrame.to_markdown``) and CSV.

Every report table is a DataFrame of preformatted cells (strings: the report
decides digits and units); :func:`markdown` writes it as a compact GitHub
table (``| a | b |`` rows under a ``|---|---|`` rule, cells unpadded, so the
committed reports keep their text), with tabulate's number parsing and
alignment off so that a cell is written exactly as given.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import pandas as pd
from tabulate import DataRow, TableFormat

__all__ = ["DASH", "frame", "markdown", "number", "percent", "table", "write_csv"]

#: The cell of a missing value.
DASH = "—"

_COMPACT = TableFormat(
    lineabove=None,
    linebelowheader=lambda widths, aligns: "|" + "|".join("---" for _ in widths) + "|",
    linebetweenrows=None, linebelow=None,
    headerrow=DataRow("|", "|", "|"), datarow=DataRow("|", "|", "|"),
    padding=1, with_header_hide=None)


def frame(header: Sequence[str], rows: Sequence[Sequence[object]]) -> pd.DataFrame:
    """A DataFrame of ``rows`` under ``header``, every cell as its ``str``."""
    return pd.DataFrame([[str(c) for c in r] for r in rows], columns=list(header), dtype=object)


def markdown(df: pd.DataFrame) -> list[str]:
    """The markdown lines of ``df`` (header, rule, one line per row; no index)."""
    text = df.to_markdown(index=False, tablefmt=_COMPACT, disable_numparse=True,
                          stralign=None, numalign=None, preserve_whitespace=True)
    return text.split("\n")


def table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> list[str]:
    """The markdown lines of ``rows`` under ``header`` (:func:`frame`, then :func:`markdown`)."""
    return markdown(frame(header, rows))


def percent(x: float | None, digits: int = 2) -> str:
    """A fraction as a percentage cell (``0.0416`` → ``"4.16 %"``); :data:`DASH` if missing."""
    return DASH if x is None or not math.isfinite(x) else f"{100 * x:.{digits}f} %"


def number(x: float | None, digits: int = 2) -> str:
    """A number cell with ``digits`` decimals; :data:`DASH` if missing or not finite."""
    return DASH if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def write_csv(df: pd.DataFrame, path: str | Path) -> None:
    """Write ``df`` to ``path`` as CSV: no index, UTF-8, the csv module's dialect.

    CRLF line ends and minimal quoting (what ``csv.writer`` writes); a
    missing value (NaN or None) is written ``nan``, as ``str(float("nan"))``.
    """
    df.to_csv(path, index=False, lineterminator="\r\n", na_rep="nan", encoding="utf-8")
