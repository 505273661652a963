"""BVH (Biovision hierarchy) motion files: read, forward kinematics, write.

Conventions (those of the BVH format as read by common tools):

* A joint's rotation channels are Euler angles in degrees, composed in the
  order the CHANNELS line lists them, as intrinsic rotations:
  "Zrotation Xrotation Yrotation" gives ``R = Rz(z) @ Rx(x) @ Ry(y)``.
* ``R`` maps the joint's frame to its parent's: a point with coordinates
  ``x_joint`` in the joint frame has ``x_parent = offset + translation +
  R @ x_joint`` in the parent frame, where ``translation`` is the joint's
  position channels (zero when it has none). For a root the parent frame is
  the file's world frame, so its world position is OFFSET plus its position
  channels (OFFSET is usually zero).
* Lengths are in the file's units (BVH states none; CMU files are in inches
  times a scale, others in cm): nothing is converted.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from hqp.errors import CaptureFormatError, InvalidInputError, NonFiniteError, ShapeError

__all__ = ["BVH_CHANNELS", "BvhMotion", "bvh_from_rotations", "read_bvh", "write_bvh"]

#: The six channel names of the BVH format.
BVH_CHANNELS = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
_CANONICAL = {c.lower(): c for c in BVH_CHANNELS}


def _is_rotation(channel: str) -> bool:
    return channel.endswith("rotation")


@dataclass
class BvhMotion:
    """A BVH skeleton and its motion.

    Joints are in file order (depth first), so a parent always comes before
    its children.

    Attributes:
        names: Joint names, length n.
        parents: Index of each joint's parent in ``names``, -1 for a root.
        offsets: Joint offsets in the parent frame, shape (n, 3), file units.
        channels: Channel names of each joint in file order, e.g.
            ``("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation",
            "Yrotation")``.
        frame_time: Time between frames [s].
        motion: Channel values, shape (k, n_channels), columns in file order
            (joint by joint, each joint's channels in order); rotations in
            degrees, positions in file units.
        end_sites: Offset (3,) of the End Site of each joint that has one, by
            joint name.
        path: The file it was read from, if any.
    """

    names: list[str]
    parents: list[int]
    offsets: np.ndarray
    channels: list[tuple[str, ...]]
    frame_time: float
    motion: np.ndarray
    end_sites: dict[str, np.ndarray] = field(default_factory=dict)
    path: Path | None = None

    def __post_init__(self) -> None:
        self.offsets = np.asarray(self.offsets, dtype=float)
        self.motion = np.asarray(self.motion, dtype=float)
        self.channels = [tuple(c) for c in self.channels]
        n = len(self.names)
        if len(set(self.names)) != n:
            dup = sorted({x for x in self.names if self.names.count(x) > 1})
            raise InvalidInputError(f"BVH joint names must be unique; repeated: {dup}")
        if len(self.parents) != n or len(self.channels) != n or self.offsets.shape != (n, 3):
            raise ShapeError(
                f"{n} joint names need {n} parents, {n} channel tuples and offsets (n, 3); got "
                f"{len(self.parents)}, {len(self.channels)}, {self.offsets.shape}"
            )
        for j, p in enumerate(self.parents):
            if not -1 <= p < j:
                raise InvalidInputError(
                    f"parent of joint {self.names[j]!r} is {p}; parents must come before "
                    "their children (depth-first file order), -1 for a root"
                )
        for name, chans in zip(self.names, self.channels, strict=True):
            bad = [c for c in chans if c not in BVH_CHANNELS]
            if bad:
                raise InvalidInputError(f"joint {name!r} has unknown channel(s) {bad}; "
                                        f"valid: {', '.join(BVH_CHANNELS)}")
            for kind in ("position", "rotation"):
                axes = [c[0] for c in chans if c.endswith(kind)]
                if len(set(axes)) != len(axes):
                    raise InvalidInputError(f"joint {name!r} repeats a {kind} axis: {chans}")
        n_ch = sum(len(c) for c in self.channels)
        if self.motion.ndim != 2 or self.motion.shape[1] != n_ch:
            raise ShapeError(f"motion must have shape (k, {n_ch}) for these channels, got "
                             f"{self.motion.shape}")
        unknown = set(self.end_sites) - set(self.names)
        if unknown:
            raise InvalidInputError(f"end sites of unknown joints: {sorted(unknown)}")
        if not (np.isfinite(self.frame_time) and self.frame_time > 0):
            raise InvalidInputError(f"frame_time must be > 0 [s], got {self.frame_time}")

    # ----------------------------------------------------------- accessors
    @property
    def n_frames(self) -> int:
        """Number of frames k."""
        return int(self.motion.shape[0])

    def _first_column(self) -> list[int]:
        """Column in :attr:`motion` of each joint's first channel."""
        return np.concatenate(([0], np.cumsum([len(c) for c in self.channels])))[:-1].tolist()

    def channel(self, joint: str, channel: str) -> np.ndarray:
        """Values of one channel of one joint, shape (k,).

        Raises:
            InvalidInputError: The joint has no such channel (or no such joint).
        """
        if joint not in self.names:
            raise InvalidInputError(f"no joint {joint!r}; joints: {', '.join(self.names)}")
        j = self.names.index(joint)
        if channel not in self.channels[j]:
            raise InvalidInputError(f"joint {joint!r} has channels {self.channels[j]}, "
                                    f"not {channel!r}")
        return self.motion[:, self._first_column()[j] + self.channels[j].index(channel)].copy()

    # ------------------------------------------------------------ kinematics
    def _local_rotation(self, j: int, col: int) -> np.ndarray:
        chans = self.channels[j]
        rot = [i for i, c in enumerate(chans) if _is_rotation(c)]
        if not rot:
            return np.broadcast_to(np.eye(3), (self.n_frames, 3, 3)).copy()
        seq = "".join(chans[i][0] for i in rot)  # upper case: intrinsic
        angles = self.motion[:, [col + i for i in rot]]
        return Rotation.from_euler(seq, angles, degrees=True).as_matrix().reshape(-1, 3, 3)

    def _local_translation(self, j: int, col: int) -> np.ndarray:
        out = np.tile(self.offsets[j], (self.n_frames, 1))
        for i, c in enumerate(self.channels[j]):
            if not _is_rotation(c):
                out[:, "XYZ".index(c[0])] += self.motion[:, col + i]
        return out

    def local_rotations(self) -> dict[str, np.ndarray]:
        """Each joint's rotation relative to its parent.

        Returns:
            Joint name -> rotation matrices, shape (k, 3, 3) (identity for a
            joint without rotation channels); Euler angles composed in the order
            the channels list them, intrinsic (see the module docstring).
        """
        cols = self._first_column()
        return {name: self._local_rotation(j, cols[j]) for j, name in enumerate(self.names)}

    def world_rotations(self) -> dict[str, np.ndarray]:
        """Each joint's rotation in the file's world frame, name -> (k, 3, 3)."""
        local = self.local_rotations()
        world: dict[str, np.ndarray] = {}
        for j, name in enumerate(self.names):
            p = self.parents[j]
            world[name] = local[name] if p < 0 else world[self.names[p]] @ local[name]
        return world

    def world_positions(self, end_sites: bool = True) -> dict[str, np.ndarray]:
        """Each joint's origin in the file's world frame.

        Args:
            end_sites: Also return the End Sites, under the key
                ``"<joint>/end"``.

        Returns:
            Name -> positions, shape (k, 3), file units.
        """
        cols = self._first_column()
        rot = self.world_rotations()
        pos: dict[str, np.ndarray] = {}
        for j, name in enumerate(self.names):
            t = self._local_translation(j, cols[j])
            p = self.parents[j]
            if p < 0:
                pos[name] = t
            else:
                parent = self.names[p]
                pos[name] = pos[parent] + np.einsum("kij,kj->ki", rot[parent], t)
        if end_sites:
            for name, offset in self.end_sites.items():
                pos[f"{name}/end"] = pos[name] + rot[name] @ offset
        return pos


# ------------------------------------------------------------------- reader
class _Tokens:
    """Whitespace-separated tokens of the hierarchy with their line numbers."""

    def __init__(self, lines: list[str], path: Path):
        self.items: list[tuple[str, int]] = []
        self.path = path
        self.pos = 0
        for i, line in enumerate(lines):
            if line.strip().upper() == "MOTION":
                self.items.append(("MOTION", i + 1))
                self.motion_line = i  # 0-based index of the MOTION line
                return
            self.items.extend((tok, i + 1) for tok in line.split())
        self.motion_line = None

    def next(self, what: str) -> tuple[str, int]:
        if self.pos >= len(self.items):
            last = self.items[-1][1] if self.items else 1
            raise CaptureFormatError(f"the file ends where {what} was expected; it is "
                                     "truncated", path=self.path, line=last)
        tok = self.items[self.pos]
        self.pos += 1
        return tok

    def expect(self, word: str) -> int:
        tok, line = self.next(repr(word))
        if tok != word:
            raise CaptureFormatError(f"expected {word!r}, got {tok!r}", path=self.path, line=line)
        return line

    def number(self, what: str) -> float:
        tok, line = self.next(what)
        try:
            return float(tok)
        except ValueError:
            raise CaptureFormatError(f"expected a number ({what}), got {tok!r}", path=self.path,
                                     line=line) from None


class _Skeleton:
    """Joints gathered while parsing the hierarchy."""

    def __init__(self) -> None:
        self.names: list[str] = []
        self.parents: list[int] = []
        self.offsets: list[list[float]] = []
        self.channels: list[tuple[str, ...]] = []
        self.end_sites: dict[str, np.ndarray] = {}


def _parse_channels(tok: _Tokens, joint: str) -> tuple[str, ...]:
    n_tok, line = tok.next("the channel count")
    if not n_tok.isdigit():
        raise CaptureFormatError(f"CHANNELS of joint {joint!r} must start with a count, got "
                                 f"{n_tok!r}", path=tok.path, line=line)
    chans = []
    for _ in range(int(n_tok)):
        name, line = tok.next(f"a channel name of joint {joint!r}")
        if name.lower() not in _CANONICAL:
            raise CaptureFormatError(
                f"unknown channel {name!r} in joint {joint!r}; valid channels: "
                f"{', '.join(BVH_CHANNELS)}", path=tok.path, line=line,
            )
        chans.append(_CANONICAL[name.lower()])
    for kind in ("position", "rotation"):
        axes = [c[0] for c in chans if c.endswith(kind)]
        if len(set(axes)) != len(axes):
            raise CaptureFormatError(f"joint {joint!r} repeats a {kind} axis: {chans}",
                                     path=tok.path, line=line)
    return tuple(chans)


def _parse_joint(tok: _Tokens, sk: _Skeleton, parent: int) -> None:
    """Parse ``name { OFFSET .. CHANNELS .. children }`` after ROOT/JOINT."""
    name, line = tok.next("a joint name")
    if name in sk.names:
        raise CaptureFormatError(f"joint name {name!r} is used twice", path=tok.path, line=line)
    index = len(sk.names)
    sk.names.append(name)
    sk.parents.append(parent)
    tok.expect("{")
    tok.expect("OFFSET")
    sk.offsets.append([tok.number(f"OFFSET of {name!r}") for _ in range(3)])
    tok.expect("CHANNELS")
    sk.channels.append(_parse_channels(tok, name))
    while True:
        word, line = tok.next(f"JOINT, End Site or '}}' closing joint {name!r}")
        if word == "}":
            return
        if word == "JOINT":
            _parse_joint(tok, sk, index)
        elif word == "End":
            tok.expect("Site")
            tok.expect("{")
            tok.expect("OFFSET")
            sk.end_sites[name] = np.array([tok.number("End Site OFFSET") for _ in range(3)])
            tok.expect("}")
        else:
            raise CaptureFormatError(f"expected JOINT, End Site or '}}' in joint {name!r}, got "
                                     f"{word!r}", path=tok.path, line=line)


def _motion_header(lines: list[str], start: int, path: Path) -> tuple[int, float]:
    """Parse "Frames: N" and "Frame Time: t" after the MOTION line."""
    def get(i: int, what: str) -> str:
        if i >= len(lines):
            raise CaptureFormatError(f"the file ends where {what!r} was expected; it is "
                                     "truncated", path=path, line=len(lines))
        return lines[i].strip()

    frames_line = get(start + 1, "Frames: N")
    key, _, value = frames_line.partition(":")
    if key.strip() != "Frames" or not value.strip().isdigit():
        raise CaptureFormatError(f"expected 'Frames: N', got {frames_line[:40]!r}", path=path,
                                 line=start + 2)
    n_frames = int(value)
    time_line = get(start + 2, "Frame Time: t")
    key, _, value = time_line.partition(":")
    try:
        frame_time = float(value)
    except ValueError:
        frame_time = float("nan")
    if key.strip() != "Frame Time" or not (np.isfinite(frame_time) and frame_time > 0):
        raise CaptureFormatError(f"expected 'Frame Time: t' with t > 0 [s], got "
                                 f"{time_line[:40]!r}", path=path, line=start + 3)
    return n_frames, frame_time


def _motion_rows(lines: list[str], first: int, n_frames: int, n_ch: int, path: Path,
                 ends_with_newline: bool) -> np.ndarray:
    rows = lines[first:]
    while rows and not rows[-1].strip():
        rows.pop()  # trailing blank lines
    if len(rows) < n_frames:
        raise CaptureFormatError(f"'Frames: {n_frames}' but only {len(rows)} frame lines; the "
                                 "file is truncated", path=path, line=first + len(rows))
    if len(rows) > n_frames:
        raise CaptureFormatError(f"'Frames: {n_frames}' but {len(rows)} frame lines follow; "
                                 "fix the Frames count", path=path, line=first + n_frames + 1)
    split = [row.split() for row in rows]
    counts = np.fromiter((len(s) for s in split), dtype=int, count=len(split))
    if np.any(counts != n_ch):
        j = int(np.flatnonzero(counts != n_ch)[0])
        cut = j == len(rows) - 1 and not ends_with_newline and counts[j] < n_ch
        why = "the file is truncated" if cut else "the line does not match the hierarchy"
        raise CaptureFormatError(f"frame line has {counts[j]} values, the hierarchy declares "
                                 f"{n_ch} channels; {why}", path=path, line=first + j + 1)
    try:
        return np.array(split, dtype=float).reshape(n_frames, n_ch)
    except ValueError:
        for j, s in enumerate(split):
            for v in s:
                try:
                    float(v)
                except ValueError:
                    raise CaptureFormatError(f"{v[:30]!r} is not a number", path=path,
                                             line=first + j + 1) from None
        raise  # pragma: no cover


def read_bvh(path: str | Path) -> BvhMotion:
    """Read a BVH file.

    Understands HIERARCHY, ROOT (one or several), JOINT, End Site, OFFSET,
    CHANNELS, MOTION, "Frames:" and "Frame Time:". Channel names are matched
    case-insensitively and stored in canonical form ("Xrotation").

    Args:
        path: The .bvh file.

    Returns:
        The :class:`BvhMotion` (lengths in the file's units, angles in degrees).

    Raises:
        CaptureFormatError: Unknown keyword or channel, missing brace, a
            malformed number, a frame line of the wrong length, fewer or more
            frame lines than "Frames:", or a truncated file; the message names
            the file and line.
    """
    path = Path(path)
    text = path.read_text(encoding="utf-8-sig")
    lines = [line.rstrip("\r") for line in text.split("\n")]
    tok = _Tokens(lines, path)
    tok.expect("HIERARCHY")
    sk = _Skeleton()
    while True:
        word, line = tok.next("ROOT or MOTION")
        if word == "MOTION":
            break
        if word != "ROOT":
            raise CaptureFormatError(f"expected ROOT or MOTION, got {word!r}", path=path,
                                     line=line)
        _parse_joint(tok, sk, -1)
    if not sk.names:
        raise CaptureFormatError("the hierarchy has no ROOT joint", path=path, line=line)
    n_frames, frame_time = _motion_header(lines, tok.motion_line, path)
    n_ch = sum(len(c) for c in sk.channels)
    motion = _motion_rows(lines, tok.motion_line + 3, n_frames, n_ch, path,
                          text.endswith("\n"))
    return BvhMotion(names=sk.names, parents=sk.parents, offsets=np.array(sk.offsets),
                     channels=sk.channels, frame_time=frame_time, motion=motion,
                     end_sites=sk.end_sites, path=path)


# ------------------------------------------------------------------- writer
def _fmt(values: np.ndarray) -> str:
    # 10 decimals: a written angle is within 5e-11 degree of the value, so a
    # read-back rotation matches to ~1e-12.
    return " ".join(f"{v:.10f}" for v in values)


def _write_joint(out: list[str], motion: BvhMotion, j: int, children: list[list[int]],
                 depth: int) -> None:
    pad = "\t" * depth
    keyword = "ROOT" if motion.parents[j] < 0 else "JOINT"
    out.append(f"{pad}{keyword} {motion.names[j]}")
    out.append(f"{pad}{{")
    out.append(f"{pad}\tOFFSET {_fmt(motion.offsets[j])}")
    chans = motion.channels[j]
    out.append(f"{pad}\tCHANNELS {len(chans)}" + "".join(f" {c}" for c in chans))
    for c in children[j]:
        _write_joint(out, motion, c, children, depth + 1)
    name = motion.names[j]
    if name in motion.end_sites:
        out += [f"{pad}\tEnd Site", f"{pad}\t{{",
                f"{pad}\t\tOFFSET {_fmt(motion.end_sites[name])}", f"{pad}\t}}"]
    out.append(f"{pad}}}")


def write_bvh(path: str | Path, motion: BvhMotion) -> None:
    """Write a :class:`BvhMotion` as a BVH file (tab-indented, 10 decimals).

    Joints are written depth first; if ``motion``'s joints are not already in
    that order, the file's order (and hence its channel columns) differs from
    ``motion``'s, but reading it back gives the same rotations per joint name.

    Args:
        path: The file to write (overwritten).
        motion: The skeleton and motion; joint names must be non-empty and
            hold no whitespace or braces.

    Raises:
        InvalidInputError: A joint name cannot be written, or the motion holds
            NaN or infinite values.
    """
    for name in motion.names:
        if not name or any(ch.isspace() or ch in "{}" for ch in name):
            raise InvalidInputError(f"joint name {name!r} cannot be written to BVH (no spaces "
                                    "or braces allowed)")
    if not np.all(np.isfinite(motion.motion)):
        bad = np.flatnonzero(~np.isfinite(motion.motion).all(axis=1))
        raise NonFiniteError(f"motion holds NaN/inf in {len(bad)} frames (first: {bad[0]}); "
                             "BVH cannot represent untracked frames: fill or drop them first")
    children: list[list[int]] = [[] for _ in motion.names]
    for j, p in enumerate(motion.parents):
        if p >= 0:
            children[p].append(j)
    order: list[str] = []
    out = ["HIERARCHY"]
    cols = motion._first_column()
    col_order: list[int] = []

    def visit(j: int) -> None:
        order.append(motion.names[j])
        col_order.extend(range(cols[j], cols[j] + len(motion.channels[j])))
        for c in children[j]:
            visit(c)

    for j, p in enumerate(motion.parents):
        if p < 0:
            _write_joint(out, motion, j, children, 0)
            visit(j)
    out += ["MOTION", f"Frames: {motion.n_frames}", f"Frame Time: {motion.frame_time:.10f}"]
    data = motion.motion[:, col_order]
    out += [_fmt(row) for row in data]
    Path(path).write_text("\n".join(out) + "\n", encoding="utf-8")


# ---------------------------------------------------- from segment rotations
def _as_rotations(rotations: Mapping[str, np.ndarray] | Sequence[np.ndarray],
                  names: Sequence[str], k: int) -> list[np.ndarray]:
    """The (k, 3, 3) rotation array of each joint, checked."""
    if isinstance(rotations, Mapping):
        missing = [n for n in names if n not in rotations]
        if missing:
            raise InvalidInputError(f"no rotations given for joint(s) {missing}; given: "
                                    f"{sorted(rotations)}")
        arrays = [np.asarray(rotations[n], dtype=float) for n in names]
    else:
        arrays = [np.asarray(r, dtype=float) for r in rotations]
        if len(arrays) != len(names):
            raise ShapeError(f"{len(names)} joints but {len(arrays)} rotation arrays")
    for name, r in zip(names, arrays, strict=True):
        if r.shape != (k, 3, 3):
            raise ShapeError(f"rotations of {name!r} must have shape ({k}, 3, 3), got {r.shape}")
        if not np.all(np.isfinite(r)):
            bad = np.flatnonzero(~np.isfinite(r).all(axis=(1, 2)))
            raise NonFiniteError(
                f"rotations of {name!r} hold NaN/inf in {len(bad)} frames (first: {bad[0]}); "
                "BVH cannot represent untracked frames: fill or drop them first"
            )
        err = np.abs(np.einsum("kji,kjl->kil", r, r) - np.eye(3)).max()
        if err > 1e-6 or np.any(np.linalg.det(r) <= 0):
            raise InvalidInputError(f"rotations of {name!r} are not proper rotation matrices "
                                    f"(|R^T R - I| up to {err:.2g} or det <= 0)")
    return arrays


def bvh_from_rotations(
    names: Sequence[str],
    parents: Sequence[int],
    offsets: np.ndarray,
    root_positions: np.ndarray,
    rotations: Mapping[str, np.ndarray] | Sequence[np.ndarray],
    frame_time: float,
    order: str = "ZXY",
    rotations_frame: str = "world",
    end_sites: Mapping[str, np.ndarray] | None = None,
) -> BvhMotion:
    """Build a :class:`BvhMotion` from segment orientations, e.g. to export them.

    The root gets channels ``Xposition Yposition Zposition`` then three
    rotations in ``order``; every other joint gets the three rotations only.
    Euler angles are extracted with scipy (intrinsic ``order``) and unwrapped
    over time (no 360-degree jumps); at gimbal lock the angles are still an
    exact decomposition of the rotation.

    Args:
        names: Joint names, parents first (depth-first order), length n.
        parents: Parent index of each joint; exactly one root (-1), first.
        offsets: Offsets in the parent frame, shape (n, 3), any length unit.
        root_positions: World position of the root joint's origin per frame,
            shape (k, 3), same unit (the root OFFSET is subtracted to get the
            position channels).
        rotations: Joint name -> (k, 3, 3), or a sequence aligned with
            ``names``; world orientations or parent-relative ones (see
            ``rotations_frame``). Must be finite proper rotations.
        frame_time: Time between frames [s].
        order: Rotation channel order, three distinct axes, e.g. "ZXY", "XYZ".
        rotations_frame: "world" (joint orientation in the world frame) or
            "local" (relative to the parent joint).
        end_sites: Optional End Site offset (3,) by joint name.

    Returns:
        The motion; ``write_bvh`` then exports it.

    Raises:
        InvalidInputError: Bad order, hierarchy or non-rotation matrices.
        ShapeError: Arrays of the wrong shape.
        NonFiniteError: NaN in rotations or root positions (untracked frames).
    """
    order = order.upper()
    if len(order) != 3 or set(order) != set("XYZ"):
        raise InvalidInputError(f"order must be a permutation of 'XYZ', got {order!r}")
    if rotations_frame not in ("world", "local"):
        raise InvalidInputError(f"rotations_frame must be 'world' or 'local', got "
                                f"{rotations_frame!r}")
    names = list(names)
    parents = [int(p) for p in parents]
    if not parents or parents[0] != -1 or any(p < 0 for p in parents[1:]):
        raise InvalidInputError("bvh_from_rotations needs exactly one root, first "
                                f"(parents[0] == -1); got parents {parents}")
    root_positions = np.asarray(root_positions, dtype=float)
    if root_positions.ndim != 2 or root_positions.shape[1] != 3:
        raise ShapeError(f"root_positions must have shape (k, 3), got {root_positions.shape}")
    if not np.all(np.isfinite(root_positions)):
        raise NonFiniteError("root_positions hold NaN/inf; fill or drop those frames first")
    offsets = np.asarray(offsets, dtype=float)
    if offsets.shape != (len(names), 3) or len(parents) != len(names):
        raise ShapeError(f"{len(names)} joints need {len(names)} parents and offsets of shape "
                         f"({len(names)}, 3); got {len(parents)} and {offsets.shape}")
    k = len(root_positions)
    arrays = _as_rotations(rotations, names, k)
    rot_channels = tuple(f"{a}rotation" for a in order)
    columns = [root_positions - offsets[0]]
    for j, r in enumerate(arrays):
        p = parents[j]
        local = r if rotations_frame == "local" or p < 0 else (
            np.swapaxes(arrays[p], 1, 2) @ r)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # gimbal lock: still exact
            angles = Rotation.from_matrix(local).as_euler(order, degrees=True)
        columns.append(np.unwrap(angles, period=360.0, axis=0))
    channels = [("Xposition", "Yposition", "Zposition") + rot_channels] + \
        [rot_channels] * (len(names) - 1)
    return BvhMotion(names=names, parents=parents, offsets=offsets, channels=channels,
                     frame_time=float(frame_time), motion=np.hstack(columns),
                     end_sites={n: np.asarray(o, dtype=float)
                                for n, o in (end_sites or {}).items()})
