"""Readers for Vicon marker exports and the UE-ADL database side files.

:func:`read_vicon_csv` reads the "Trajectories" section of a Vicon Nexus CSV
export into a :class:`MarkerData` (positions in metres, NaN in gaps).
:func:`read_lab_angles` reads the lab's processed joint angles
(``*angles.csv``) and :func:`read_subject_info` one participant's row of the
UE-ADL ``ADLinfo.xlsx`` sheet (standard library only: an xlsx file is a zip of
XML parts). :func:`fill_gaps` interpolates short gaps in a trajectory.

A Vicon "Trajectories" section looks like this (one line each)::

    Trajectories
    100                                  <- frame rate [Hz]
    ,,ADL001:RSHO1,,,ADL001:RSHO2,,,...  <- "Subject:Marker", one name per 3 columns
    Frame,Sub Frame,X,Y,Z,X,Y,Z,...
    ,,mm,mm,mm,mm,mm,mm,...              <- units of each coordinate column
    1,0,130.2,-277.1,354.0,...           <- one row per frame; an empty cell is a gap
"""

from __future__ import annotations

import re
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal
from xml.etree import ElementTree

import numpy as np

from hqp.errors import (
    CaptureFormatError,
    InvalidInputError,
    MarkerMissingError,
    NameNotFound,
    closest_names,
)

__all__ = [
    "GapReport",
    "MarkerData",
    "SubjectNotFound",
    "fill_gaps",
    "read_lab_angles",
    "read_subject_info",
    "read_vicon_csv",
]

#: Section headers a Vicon Nexus CSV export may contain.
VICON_SECTIONS = ("Devices", "Joints", "Model Outputs", "Segments", "Trajectories")

#: Length units accepted in the units line, as units per metre (a divisor, so
#: that "130.2 mm" becomes exactly the double nearest 0.1302 m).
_UNIT_SCALE = {"mm": 1000.0, "cm": 100.0, "m": 1.0}


# --------------------------------------------------------------------- gaps
@dataclass(frozen=True)
class GapReport:
    """What :func:`fill_gaps` did.

    Gaps are half-open row ranges ``(start, stop)``: rows ``start`` to
    ``stop - 1`` were missing.

    Attributes:
        filled: Gaps that were interpolated (interior and at most ``max_gap``
            rows long).
        unfilled: Gaps left NaN, because they are longer than ``max_gap`` or
            touch the first or last row (nothing to interpolate from).
    """

    filled: list[tuple[int, int]] = field(default_factory=list)
    unfilled: list[tuple[int, int]] = field(default_factory=list)

    @property
    def n_unfilled(self) -> int:
        """Number of rows still missing after filling."""
        return sum(stop - start for start, stop in self.unfilled)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Half-open ranges ``(start, stop)`` of the True runs of a 1-D mask."""
    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def fill_gaps(
    x: np.ndarray, max_gap: int, method: Literal["linear", "cubic"] = "linear"
) -> tuple[np.ndarray, GapReport]:
    """Interpolate the short gaps of a sampled trajectory.

    A row is missing when any of its values is NaN (a marker's three
    coordinates disappear together); the whole row is interpolated. Gaps longer
    than ``max_gap`` rows, and gaps touching the first or last row, are left NaN
    and reported: extrapolating a marker is guesswork.

    Args:
        x: Samples, shape (k,) or (k, d), e.g. one marker's (k, 3) positions.
            Rows are assumed equally spaced in time.
        max_gap: Longest gap to fill [rows/frames], >= 0.
        method: "linear" (exact on linear motion) or "cubic" (a cubic spline
            through all valid rows, scipy's ``CubicSpline``).

    Returns:
        ``(filled, report)``: a new array of the same shape as ``x``, and a
        :class:`GapReport`.

    Raises:
        InvalidInputError: ``x`` is not 1-D or 2-D, ``max_gap`` is negative or
            ``method`` unknown.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim not in (1, 2):
        raise InvalidInputError(f"fill_gaps expects shape (k,) or (k, d), got {x.shape}")
    if int(max_gap) != max_gap or max_gap < 0:
        raise InvalidInputError(f"max_gap must be a non-negative integer, got {max_gap!r}")
    if method not in ("linear", "cubic"):
        raise InvalidInputError(f"method must be 'linear' or 'cubic', got {method!r}")
    x2 = x.reshape(len(x), -1)
    missing = np.isnan(x2).any(axis=1)
    out = x2.copy()
    filled: list[tuple[int, int]] = []
    unfilled: list[tuple[int, int]] = []
    gaps = _runs(missing)
    valid = np.flatnonzero(~missing)
    for start, stop in gaps:
        if start == 0 or stop == len(x2) or stop - start > max_gap:
            unfilled.append((start, stop))
        else:
            filled.append((start, stop))
    if filled:
        rows = np.concatenate([np.arange(a, b) for a, b in filled])
        if method == "cubic" and len(valid) >= 4:
            from scipy.interpolate import CubicSpline

            out[rows] = CubicSpline(valid, x2[valid], axis=0)(rows)
        else:  # linear, or too few samples for a spline
            for j in range(x2.shape[1]):
                out[rows, j] = np.interp(rows, valid, x2[valid, j])
    # Rows that were only partly NaN and not filled become fully NaN: a marker
    # with one coordinate missing is not a position.
    for start, stop in unfilled:
        out[start:stop] = np.nan
    return out.reshape(x.shape), GapReport(filled=filled, unfilled=unfilled)


# --------------------------------------------------------------- MarkerData
@dataclass
class MarkerData:
    """Marker trajectories of one capture.

    Attributes:
        rate: Frame rate [Hz].
        frames: Frame numbers as in the file, shape (k,), int.
        names: Marker names without the "Subject:" prefix, length n.
        subject: The subject name of the prefix ("" when the file has none).
        positions: Marker positions [m], shape (k, n, 3), NaN where the marker
            was not seen (a gap).
        path: The file the data came from (None when built in memory).
    """

    rate: float
    frames: np.ndarray
    names: list[str]
    subject: str
    positions: np.ndarray
    path: Path | None = None

    def __post_init__(self) -> None:
        self._index = {name: i for i, name in enumerate(self.names)}

    @property
    def n_frames(self) -> int:
        """Number of frames k."""
        return int(self.positions.shape[0])

    def has(self, name: str) -> bool:
        """Whether a marker of this name is in the capture (seen or not)."""
        return name in self._index

    def index(self, name: str) -> int:
        """Column of marker ``name`` in :attr:`positions`.

        Raises:
            MarkerMissingError: No such marker; the message lists the closest
                names.
        """
        try:
            return self._index[name]
        except KeyError:
            close = closest_names(name, self.names)
            hint = f"; closest: {', '.join(close)}" if close else ""
            raise MarkerMissingError(
                f"no marker {name!r} in this capture{hint} "
                f"({len(self.names)} markers: {', '.join(self.names[:60])})",
                path=self.path,
            ) from None

    def marker(self, name: str) -> np.ndarray:
        """Positions of one marker.

        Args:
            name: Marker name without subject prefix, e.g. "RSHO1".

        Returns:
            A copy of its positions [m], shape (k, 3), NaN in gaps.

        Raises:
            MarkerMissingError: No such marker; the message lists the closest
                names.
        """
        return self.positions[:, self.index(name)].copy()

    def valid(self, name: str) -> np.ndarray:
        """Frames where marker ``name`` was seen, boolean shape (k,)."""
        return ~np.isnan(self.positions[:, self.index(name)]).any(axis=1)

    def gaps(self, name: str) -> list[tuple[int, int]]:
        """Gaps of one marker as half-open row ranges ``(start, stop)``.

        Rows are indices into :attr:`frames` (``frames[start]`` is the first
        missing frame number). A marker never seen has the single gap
        ``(0, k)``.
        """
        return _runs(~self.valid(name))

    def filled(self, max_gap: int) -> tuple[MarkerData, dict[str, GapReport]]:
        """A copy with every marker's short gaps filled by :func:`fill_gaps`.

        Args:
            max_gap: Longest gap to interpolate [frames].

        Returns:
            ``(data, reports)``: the new :class:`MarkerData` and one
            :class:`GapReport` per marker name.
        """
        positions = self.positions.copy()
        reports = {}
        for i, name in enumerate(self.names):
            positions[:, i], reports[name] = fill_gaps(self.positions[:, i], max_gap)
        data = MarkerData(self.rate, self.frames.copy(), list(self.names), self.subject,
                          positions, self.path)
        return data, reports

    def select(self, rows: slice | np.ndarray) -> MarkerData:
        """A copy holding only some frames (rows), e.g. ``data.select(slice(50, 180))``."""
        return MarkerData(self.rate, self.frames[rows].copy(), list(self.names), self.subject,
                          self.positions[rows].copy(), self.path)


# ----------------------------------------------------------- Vicon CSV file
def _split(line: str) -> list[str]:
    """Fields of one CSV line (Vicon never quotes), whitespace stripped."""
    return [c.strip() for c in line.split(",")]


def _strip_trailing_empty(fields: list[str]) -> list[str]:
    """Drop empty trailing fields (Vicon ends some header lines with commas)."""
    end = len(fields)
    while end > 0 and fields[end - 1] == "":
        end -= 1
    return fields[:end]


class _Lines:
    """The lines of a text file with 1-based numbering and clear errors at EOF."""

    def __init__(self, text: str, path: Path):
        self.lines = text.split("\n")
        if self.lines and self.lines[-1] == "":
            self.lines.pop()  # the newline that ends the last line
        self.lines = [line.rstrip("\r") for line in self.lines]
        self.ends_with_newline = text.endswith("\n")
        self.path = path

    def get(self, index: int, what: str) -> str:
        """Line at 0-based ``index``; a truncated file raises naming ``what``."""
        if index >= len(self.lines):
            raise CaptureFormatError(
                f"file ends after line {len(self.lines)} but {what} was expected on line "
                f"{index + 1}; the file is truncated (re-export it from Vicon Nexus)",
                path=self.path, line=index + 1,
            )
        return self.lines[index]


def _section_start(lines: _Lines) -> int:
    """0-based index of the "Trajectories" line, skipping earlier Vicon sections."""
    i = 0
    while True:
        first = _strip_trailing_empty(_split(lines.get(i, "a section header ('Trajectories')")))
        header = ",".join(first)
        if header == "Trajectories":
            return i
        if header not in VICON_SECTIONS:
            raise CaptureFormatError(
                f"expected a Vicon section header such as 'Trajectories', got {header[:60]!r}; "
                "this reader takes Vicon Nexus CSV exports (File > Export > CSV with "
                "'Trajectories' ticked)",
                path=lines.path, line=i + 1,
            )
        # Skip the other section up to its terminating blank line.
        i += 1
        while i < len(lines.lines) and lines.lines[i].strip(", ") != "":
            i += 1
        i += 1
        if i >= len(lines.lines):
            raise CaptureFormatError(
                "no 'Trajectories' section in the file (only "
                f"{header!r} and possibly other sections); re-export with trajectories",
                path=lines.path, line=None,
            )


def _parse_rate(line: str, path: Path, lineno: int) -> float:
    fields = _strip_trailing_empty(_split(line))
    try:
        rate = float(fields[0]) if fields else float("nan")
    except ValueError:
        rate = float("nan")
    if not np.isfinite(rate) or rate <= 0:
        raise CaptureFormatError(
            f"expected the frame rate in Hz (a positive number, e.g. '100'), got {line[:40]!r}",
            path=path, line=lineno,
        )
    return rate


def _parse_names(line: str, path: Path, lineno: int) -> tuple[list[str], str]:
    """Marker names (prefix removed) and the subject name from the names line."""
    fields = _strip_trailing_empty(_split(line))
    if len(fields) < 3 or any(fields[:2]):
        raise CaptureFormatError(
            "expected the marker-name line ',,Subject:Marker,,,Subject:Marker,,,...', got "
            f"{line[:60]!r}", path=path, line=lineno,
        )
    labels = fields[2::3]
    misplaced = [c for j, c in enumerate(fields[2:]) if j % 3 and c]
    if misplaced or not all(labels):
        raise CaptureFormatError(
            "marker names must come every third column (each marker spans X, Y, Z); found "
            f"{(misplaced or ['an empty name'])[0]!r} out of place", path=path, line=lineno,
        )
    subjects = {label.rpartition(":")[0] for label in labels}
    if len(subjects) == 1:
        subject = subjects.pop()
        names = [label.rpartition(":")[2] for label in labels]
    else:  # several subjects: keep "Subject:Marker" so names stay unique
        subject, names = "", labels
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise CaptureFormatError(f"duplicate marker names: {', '.join(dup)}", path=path,
                                 line=lineno)
    return names, subject


def _check_columns(line: str, n: int, path: Path, lineno: int) -> None:
    fields = _strip_trailing_empty(_split(line))
    expected = ["Frame", "Sub Frame"] + ["X", "Y", "Z"] * n
    if fields != expected:
        got = ",".join(fields[:8])
        raise CaptureFormatError(
            f"expected the column line 'Frame,Sub Frame,X,Y,Z,...' with {n} X,Y,Z triplets "
            f"(one per marker name), got {got!r}... ({len(fields)} columns, expected "
            f"{len(expected)})", path=path, line=lineno,
        )


def _parse_units(line: str, n: int, path: Path, lineno: int) -> np.ndarray:
    """Units per metre of each of the 3n coordinate columns."""
    fields = _strip_trailing_empty(_split(line))
    units = fields[2:]
    if len(units) != 3 * n or any(fields[:2]):
        raise CaptureFormatError(
            f"expected the units line ',,mm,mm,mm,...' with {3 * n} units, got "
            f"{len(units)}", path=path, line=lineno,
        )
    bad = sorted({u for u in units if u not in _UNIT_SCALE})
    if bad:
        raise CaptureFormatError(
            f"unknown length unit(s) {', '.join(map(repr, bad))}; accepted: "
            f"{', '.join(_UNIT_SCALE)}", path=path, line=lineno,
        )
    return np.array([_UNIT_SCALE[u] for u in units])


def _row_block(lines: _Lines, first: int) -> list[str]:
    """The data lines of the section: from ``first`` up to a blank line or EOF."""
    stop = first
    while stop < len(lines.lines) and lines.lines[stop].strip(", ") != "":
        stop += 1
    return lines.lines[first:stop]


def _cells(rows: list[str], width: int, lines: _Lines, first: int,
           layout: str = "Frame, Sub Frame and 3 per marker") -> np.ndarray:
    """The rows as a (k, width) array of strings; ragged or truncated rows raise."""
    counts = np.fromiter((row.count(",") + 1 for row in rows), dtype=int, count=len(rows))
    if np.any(counts != width):
        for j in np.flatnonzero(counts != width):
            fields = _split(rows[j])
            if counts[j] > width and not any(fields[width:]):
                continue  # trailing commas only
            lineno = first + int(j) + 1
            last = first + len(rows) == len(lines.lines)
            if counts[j] < width and last and j == len(rows) - 1 and not lines.ends_with_newline:
                raise CaptureFormatError(
                    f"the file is truncated: its last row has {counts[j]} of {width} fields; "
                    "re-export or copy the file again", path=lines.path, line=lineno,
                )
            raise CaptureFormatError(
                f"row has {counts[j]} fields, expected {width} ({layout}); the file is "
                "damaged or was edited", path=lines.path,
                line=lineno,
            )
    return np.array([row.split(",")[:width] for row in rows], dtype=str)


def _to_float(cells: np.ndarray, lines: _Lines, first: int) -> np.ndarray:
    """Convert a string block to float, empty cells to NaN; bad cells raise."""
    cells = np.char.strip(cells)
    try:
        return np.where(cells == "", "nan", cells).astype(float)
    except ValueError:
        pass
    for j, row in enumerate(cells):  # slow path only to locate the bad cell
        for c, cell in enumerate(row):
            try:
                float(cell or "nan")
            except ValueError:
                raise CaptureFormatError(
                    f"column {c + 1} holds {cell[:30]!r}, not a number",
                    path=lines.path, line=first + j + 1,
                ) from None
    raise AssertionError("unreachable")  # pragma: no cover


def _parse_header(lines: _Lines) -> tuple[int, float, list[str], str, np.ndarray]:
    """(section line, rate, names, subject, units per metre) of the Trajectories header."""
    path = lines.path
    s = _section_start(lines)
    rate = _parse_rate(lines.get(s + 1, "the frame rate"), path, s + 2)
    names, subject = _parse_names(lines.get(s + 2, "the marker-name line"), path, s + 3)
    n = len(names)
    _check_columns(lines.get(s + 3, "the column line 'Frame,Sub Frame,X,Y,Z,...'"), n, path,
                   s + 4)
    scale = _parse_units(lines.get(s + 4, "the units line ',,mm,mm,mm,...'"), n, path, s + 5)
    return s, rate, names, subject, scale


def read_vicon_csv(path: str | Path) -> MarkerData:
    """Read the "Trajectories" section of a Vicon Nexus CSV export.

    The header block is parsed strictly: section header, frame rate, marker
    names ("Subject:Marker", one every three columns), the column line
    ``Frame,Sub Frame,X,Y,Z,...`` and the units line. Sections that come before
    "Trajectories" (Devices, Joints, Model Outputs, Segments) are skipped. Only
    the first "Trajectories" section is read: it ends at the first blank line
    and anything after it (further sections such as "Model Outputs") is
    ignored. A cut-off file is only detected when the cut falls inside a row
    or the header (the format has no footer).

    Args:
        path: The .csv file. A UTF-8 byte-order mark and CRLF line ends are
            accepted.

    Returns:
        The :class:`MarkerData`, positions converted to metres (from mm, cm or
        m), NaN where a cell is empty (the marker was not seen). A marker with
        only some of its three cells empty in a frame is NaN in that frame.

    Raises:
        CaptureFormatError: Unknown first line, a malformed header line,
            unknown unit, a ragged or non-numeric row, non-increasing frame
            numbers, no frames, or a truncated file; the message names the file
            and line.
        FileNotFoundError: The file does not exist.
    """
    path = Path(path)
    lines = _Lines(path.read_text(encoding="utf-8-sig"), path)
    try:
        s, rate, names, subject, scale = _parse_header(lines)
    except CaptureFormatError as exc:
        # A header line that is the unterminated last line was most likely cut.
        if exc.line == len(lines.lines) and not lines.ends_with_newline:
            raise CaptureFormatError(
                f"the file is truncated inside the header ({exc.args[0].split(': ', 1)[-1]})",
                path=path, line=exc.line,
            ) from None
        raise
    n = len(names)
    first = s + 5
    rows = _row_block(lines, first)
    if not rows:
        raise CaptureFormatError("the Trajectories section has no frames", path=path,
                                 line=first + 1)
    cells = _cells(rows, 2 + 3 * n, lines, first)
    values = _to_float(cells, lines, first)
    frames_f = values[:, 0]
    if np.isnan(frames_f).any() or np.any(frames_f != np.round(frames_f)):
        j = int(np.flatnonzero(np.isnan(frames_f) | (frames_f != np.round(frames_f)))[0])
        raise CaptureFormatError("the Frame column must hold an integer frame number",
                                 path=path, line=first + j + 1)
    frames = frames_f.astype(int)
    if np.any(np.diff(frames) <= 0):
        j = int(np.flatnonzero(np.diff(frames) <= 0)[0]) + 1
        raise CaptureFormatError(
            f"frame numbers must increase; frame {frames[j]} follows {frames[j - 1]}",
            path=path, line=first + j + 1,
        )
    positions = (values[:, 2:] / scale).reshape(len(rows), n, 3)
    positions[np.isnan(positions).any(axis=2)] = np.nan
    return MarkerData(rate=rate, frames=frames, names=names, subject=subject,
                      positions=positions, path=path)


# ---------------------------------------------------------------- lab angles
def read_lab_angles(path: str | Path) -> dict[str, np.ndarray]:
    """Read a UE-ADL processed-angles file (``*angles.csv``).

    The file has one header line of column names, then one row per frame from
    movement onset to offset (onset and offset at 3 % of peak finger speed; the
    lab low-pass filtered the trajectories at 10 Hz, 4th-order Butterworth).
    Columns in ADL001: "Finger Velocity" (units not stated by the database),
    "Scap_X", "Scap_Y", "Scap_Z", "Shoulder horiz abd-adduction",
    "Shoulder flexion-extension", "Shoulder internal-external rotation",
    "elbow flexion-extension", "forearm pronation-supination",
    "wrist flexion-extension", "wrist radial-ulnar deviation". Angles are in
    degrees, as in the file (no conversion); their zero and sign conventions
    are the lab's and are not documented by the database.

    Args:
        path: The .csv file.

    Returns:
        Column name (as in the header, whitespace stripped) -> values, shape
        (k,), float, NaN in empty cells.

    Raises:
        CaptureFormatError: Empty file, empty or duplicate column names, a
            ragged or non-numeric row; the message names the file and line.
    """
    path = Path(path)
    lines = _Lines(path.read_text(encoding="utf-8-sig"), path)
    header = _strip_trailing_empty(_split(lines.get(0, "the header line of column names")))
    if not header or not all(header) or len(set(header)) != len(header):
        raise CaptureFormatError(
            "expected a header line of distinct, non-empty column names, got "
            f"{lines.lines[0][:60]!r}", path=path, line=1,
        )
    rows = _row_block(lines, 1)
    if not rows:
        raise CaptureFormatError("no data rows after the header", path=path, line=2)
    values = _to_float(_cells(rows, len(header), lines, 1, "one per header column"), lines, 1)
    return {name: values[:, j].copy() for j, name in enumerate(header)}


# -------------------------------------------------------------- subject info
class SubjectNotFound(NameNotFound):
    """A participant code is not in the subject-information sheet."""

    kind = "subject"


_XLSX_NS = {"m": "http://schemas.openxmlformats.org/spreadsheetml/2006/main"}

#: ADLinfo.xlsx header -> (key, divisor to SI or None for text). The sheet does
#: not state units: height is in m, weight in kg and the arm lengths are in mm
#: (values of 225-330 for ADL001-005), converted here to metres.
_SUBJECT_COLUMNS: dict[str, tuple[str, float | None]] = {
    "Participant": ("participant", None),
    "Age": ("age", 1.0),
    "Gender": ("gender", None),
    "Height": ("height", 1.0),
    "Weight": ("mass", 1.0),
    "Injury": ("injury", None),
    "Diagnosis": ("diagnosis", None),
    "HandednessScore": ("handedness_score", 1.0),
    "LUA": ("left_upper_arm_length", 1000.0),
    "LLA": ("left_forearm_length", 1000.0),
    "RUA": ("right_upper_arm_length", 1000.0),
    "RLA": ("right_forearm_length", 1000.0),
    "HandtoStart": ("start_hand", None),
    "Task1": ("task1", None),
    "Task2": ("task2", None),
    "Task3": ("task3", None),
    "Task4": ("task4", None),
    "Notes": ("notes", None),
}


def _xlsx_rows(path: Path) -> list[dict[str, str]]:
    """The cells of the first sheet: one dict column-letter -> text per row."""
    try:
        with zipfile.ZipFile(path) as zf:
            names = set(zf.namelist())
            strings: list[str] = []
            if "xl/sharedStrings.xml" in names:
                root = ElementTree.fromstring(zf.read("xl/sharedStrings.xml"))
                for si in root.findall("m:si", _XLSX_NS):
                    strings.append("".join(t.text or "" for t in si.iter(f"{{{_XLSX_NS['m']}}}t")))
            sheet = "xl/worksheets/sheet1.xml"
            if sheet not in names:
                raise CaptureFormatError("the workbook has no first worksheet "
                                         f"({sheet})", path=path)
            root = ElementTree.fromstring(zf.read(sheet))
    except (zipfile.BadZipFile, ElementTree.ParseError) as exc:
        raise CaptureFormatError(f"not a readable .xlsx workbook ({exc})", path=path) from None
    rows = []
    for row in root.iterfind("m:sheetData/m:row", _XLSX_NS):
        cells: dict[str, str] = {}
        for c in row.findall("m:c", _XLSX_NS):
            column = re.sub(r"\d+", "", c.get("r", ""))
            v = c.find("m:v", _XLSX_NS)
            if c.get("t") == "inlineStr":
                text = "".join(t.text or "" for t in c.iter(f"{{{_XLSX_NS['m']}}}t"))
            elif v is None or v.text is None:
                continue
            elif c.get("t") == "s":
                text = strings[int(v.text)]
            else:
                text = v.text
            cells[column] = text.strip()
        rows.append(cells)
    return rows


def _convert(text: str | None, divisor: float | None) -> str | float | None:
    """A cell's value: None if empty, float divided by ``divisor``, or the text."""
    if text is None or text == "":
        return None
    if divisor is None:
        return text
    try:
        return float(text) / divisor
    except ValueError:
        return text  # keep what the sheet says rather than guess


def read_subject_info(path: str | Path, subject: str) -> dict[str, str | float | None]:
    """One participant's row of the UE-ADL ``ADLinfo.xlsx`` sheet.

    Keys and units (the sheet states none; these were inferred from its values):
    ``participant`` (code, e.g. "ADL001"), ``age`` [years], ``gender``
    ("F"/"M"), ``height`` [m], ``mass`` [kg] (sheet column "Weight"),
    ``injury``, ``diagnosis`` ("No"/...), ``handedness_score`` (as in the
    sheet), ``left_upper_arm_length``, ``left_forearm_length``,
    ``right_upper_arm_length``, ``right_forearm_length`` [m] (sheet columns
    LUA, LLA, RUA, RLA in mm, tape measured; not the marker-based lengths),
    ``start_hand`` ("R"/"L", column "HandtoStart"), ``task1``-``task4`` (task
    order: "Forward", "Across", "Drink", "Comb"), ``notes``. An empty cell
    gives None. Columns the table above does not know are returned under their
    header text, unconverted.

    Args:
        path: The ADLinfo.xlsx file.
        subject: The participant code in the first column, e.g. "ADL001".

    Returns:
        The participant's values by key.

    Raises:
        CaptureFormatError: Not an xlsx workbook, or no "Participant" header.
        SubjectNotFound: No row for ``subject`` (the message lists close codes).
    """
    path = Path(path)
    rows = _xlsx_rows(path)
    if not rows or "Participant" not in rows[0].values():
        raise CaptureFormatError("expected a header row starting with 'Participant'",
                                 path=path, line=1)
    header = rows[0]
    key_col = next(col for col, text in header.items() if text == "Participant")
    by_code = {r.get(key_col): r for r in rows[1:] if r.get(key_col)}
    if subject not in by_code:
        raise SubjectNotFound(subject, by_code, hint=f"codes are in the first column of {path}")
    row = by_code[subject]
    info: dict[str, str | float | None] = {}
    for col, title in header.items():
        key, divisor = _SUBJECT_COLUMNS.get(title, (title, None))
        info[key] = _convert(row.get(col), divisor)
    return info

