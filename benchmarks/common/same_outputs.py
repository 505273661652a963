"""Compare two output folders of a study bit for bit, but for run times, dates and the folder.

``python -m hqp_benchmarks.common.same_outputs BASE NEW`` prints every file that
differs (or exists on one side only) and exits 0 when none does. A refactoring
of a study is checked by running its command into two folders, before and after.

Masked before comparing (everything else must match to the byte): the two
folders' own paths; ISO dates and times; meshcat's random uuid1s inside the
animations' base64 messages; numbers with a time unit (``s``, ``ms``, ``µs``,
``min``); cells of a markdown column and JSON values whose header or key names
a time (``time``, ``[s]``, ``seconds``, ``elapsed``). In ``.npz`` files every
array must be equal (NaN equal to NaN) but those whose key names a time.
"""

from __future__ import annotations

import base64
import difflib
import io
import re
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["differences", "main"]

_DATE = re.compile(
    r"\d{4}-\d{2}-\d{2}([ T]\d{2}:\d{2}(:\d{2}(\.\d+)?)?)?([+-]\d{2}:?\d{2}|Z| UTC)?")
_UUID = re.compile(rb"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")
_DURATION = re.compile(r"\d+(\.\d+)?(e[-+]?\d+)? ?(s|ms|µs|us|min)\b")
_TIME_HEADER = re.compile(r"time|\[s\]|seconds|elapsed", re.I)
_TIME_KEY = re.compile(r'("[\w ]*(seconds|time|elapsed)[\w ]*": )[-+0-9.e]+', re.I)
_MESHCAT = re.compile(r'run\("([A-Za-z0-9+/=]+)"\)')


def _time_columns(text: str) -> str:
    """Markdown tables: the cells under a header that names a time become ``<time>``."""
    out: list[str] = []
    columns: set[int] = set()
    for line in text.split("\n"):
        if line.startswith("|") and line.endswith("|") and not set(line) <= set("|-: "):
            cells = line[1:-1].split("|")
            if not (out and out[-1].startswith("|")):  # a header row
                columns = {i for i, c in enumerate(cells) if _TIME_HEADER.search(c)}
            elif columns:
                line = "|" + "|".join("<time>" if i in columns else c
                                      for i, c in enumerate(cells)) + "|"
        out.append(line)
    return "\n".join(out)


def _masked(text: str, root: Path, html: bool) -> str:
    if html:
        text = _MESHCAT.sub(lambda m: "run(" + repr(_UUID.sub(
            b"<uuid>", base64.b64decode(m.group(1)))) + ")", text)
    text = text.replace(str(root), "<out>")
    text = _TIME_KEY.sub(lambda m: m.group(1) + "<time>", text)
    text = _time_columns(text)
    return _DURATION.sub("<time>", _DATE.sub("<date>", text))


def _same_arrays(a: bytes, b: bytes) -> list[str]:
    """Keys of two ``.npz`` files whose arrays differ (times left out)."""
    za, zb = np.load(io.BytesIO(a), allow_pickle=True), np.load(io.BytesIO(b), allow_pickle=True)
    bad = []
    for key in sorted(set(za.files) | set(zb.files)):
        if "time" in key:
            continue
        if key not in za.files or key not in zb.files:
            bad.append(key)
            continue
        try:
            equal = np.array_equal(za[key], zb[key], equal_nan=True)
        except TypeError:  # not a numeric array
            equal = np.array_equal(za[key], zb[key])
        if not equal:
            bad.append(key)
    return bad


def differences(base: str | Path, new: str | Path) -> list[str]:
    """One line per file of ``base`` and ``new`` that differs under the masks.

    Args:
        base: The reference output folder.
        new: The folder to compare with it.

    Returns:
        ``"only in base: PATH"``, ``"PATH: arrays [...]"``, ``"PATH: binary"`` or
        ``"PATH: N lines"`` followed by the first differing lines; empty when
        the folders hold the same outputs.
    """
    base, new = Path(base), Path(new)
    files = {name: {p.relative_to(root) for p in root.rglob("*") if p.is_file()}
             for name, root in (("base", base), ("new", new))}
    out = [f"only in {name}: {p}" for name in files for p in sorted(files[name])
           if p not in files["new" if name == "base" else "base"]]
    for p in sorted(files["base"] & files["new"]):
        a, b = (base / p).read_bytes(), (new / p).read_bytes()
        if a == b:
            continue
        if p.suffix == ".npz":
            keys = _same_arrays(a, b)
            out += [f"{p}: arrays {keys}"] if keys else []
            continue
        try:
            ta = _masked(a.decode(), base, p.suffix == ".html")
            tb = _masked(b.decode(), new, p.suffix == ".html")
        except UnicodeDecodeError:
            out.append(f"{p}: binary")
            continue
        if ta != tb:
            lines = [line for line in difflib.unified_diff(
                ta.splitlines(), tb.splitlines(), lineterm="", n=0)
                if line[:1] in "+-" and not line.startswith(("+++", "---"))]
            out += [f"{p}: {len(lines)} lines"] + ["    " + line[:200] for line in lines[:12]]
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Print the differences of two folders; 0 when there are none, 1 otherwise, 2 on usage."""
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 2 or not all(Path(a).is_dir() for a in args):
        print("usage: python -m hqp_benchmarks.common.same_outputs BASE_DIR NEW_DIR",
              file=sys.stderr)
        return 2
    found = differences(*args)
    print("\n".join(found) if found else "same outputs (under the masks)")
    return 1 if found else 0


if __name__ == "__main__":
    raise SystemExit(main())
