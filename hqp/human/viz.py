"""Figures (matplotlib) and offline animations (meshcat) of recorded motions.

Both libraries are optional extras: ``pip install hqp[plot]`` for matplotlib,
``hqp[bench]`` for meshcat. The functions import them when called and raise
an :class:`ImportError` that says what to install when one is missing.

Figures are built with the non-interactive Agg back-end and returned as
matplotlib ``Figure`` objects; :func:`save_figure` writes a PNG.

:func:`export_animation_html` writes a self-contained HTML file that plays a
joint trajectory in meshcat's WebGL viewer with no network and no server: the
scene is encoded with meshcat's own command classes and embedded, with
meshcat's viewer script, exactly as ``meshcat.Visualizer().static_html()``
does (that method only asks its zmq server to do this same packing). The
robot is drawn as cylinders between successive joint centres, plus optional
boxes and spheres fixed to named frames.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from hqp.errors import InvalidInputError
from hqp.robot import Robot
from hqp.visualize import msgpack_ready, static_html

__all__ = [
    "AttachedBox",
    "AttachedSphere",
    "Scene",
    "bar_figure",
    "export_animation_html",
    "hand_path_figure",
    "level_singular_value_figure",
    "orientation_figure",
    "save_figure",
    "singular_value_figure",
]

FRAME_PADDING = 0.15
"""Room [m] left around the joint centres when the camera frames an animation (limbs,
hands and head reach past them)."""

# A palette that stays readable in print and for colour-blind readers (Okabe-Ito).
_COLORS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442",
           "#000000")


# ----------------------------------------------------------------- matplotlib
def _pyplot():
    """matplotlib.pyplot on the Agg back-end, or a clear ImportError."""
    try:
        import matplotlib
    except ImportError as exc:
        raise ImportError("hqp.human.viz figures need matplotlib, which is not installed; install "
                          "it with `pip install matplotlib` (or `pip install hqp[plot]`)") from exc
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: str | os.PathLike, dpi: int = 100) -> str:
    """Write a figure as PNG and close it.

    Args:
        fig: A matplotlib Figure.
        path: Destination file (``.png``).
        dpi: Resolution [dots per inch]; 100 keeps files small.

    Returns:
        The path written.
    """
    plt = _pyplot()
    path = os.fspath(path)
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return path


def _grid(n: int, columns: int) -> tuple[int, int]:
    cols = max(1, min(columns, n))
    return int(np.ceil(n / cols)), cols


def hand_path_figure(paths: Mapping[str, np.ndarray], points: Mapping[str, Sequence[float]],
                     segments: Sequence[tuple[str, str]] = (), *, columns: int = 5,
                     xlabel: str = "X [cm]", ylabel: str = "Y [cm]", title: str = ""):
    """Hand paths in a plane, one panel per path, with labelled points and segments.

    Args:
        paths: Label → path in plane coordinates, shape (k, 2).
        points: Name → (x, y) of the labelled points.
        segments: Pairs of point names joined by a dashed straight line (the
            reference paths).
        columns: Panels per row.
        xlabel: Label of the horizontal axis.
        ylabel: Label of the vertical axis.
        title: Figure title.

    Returns:
        The matplotlib Figure.
    """
    plt = _pyplot()
    if not paths:
        raise InvalidInputError("hand_path_figure needs at least one path")
    rows, cols = _grid(len(paths), columns)
    fig, axes = plt.subplots(rows, cols, figsize=(3.1 * cols, 3.0 * rows), squeeze=False,
                             sharex=True, sharey=True)
    pts = {k: np.asarray(v, float) for k, v in points.items()}
    for ax, (label, path) in zip(axes.flat, paths.items(), strict=False):
        for a, b in segments:
            ax.plot(*np.column_stack([pts[a], pts[b]]), color="0.65", lw=1.0, ls="--", zorder=1)
        xy = np.asarray(path, float)
        ax.plot(xy[:, 0], xy[:, 1], color=_COLORS[0], lw=1.4, zorder=2)
        for name, p in pts.items():
            ax.plot(*p, "o", color="k", ms=3.5, zorder=3)
            ax.annotate(name, p, xytext=(4, 4), textcoords="offset points", fontsize=9)
        ax.set_title(label, fontsize=10)
        ax.set_aspect("equal", adjustable="box")
        ax.grid(True, lw=0.3, alpha=0.5)
    for ax in axes.flat[len(paths):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel(xlabel)
    for ax in axes[:, 0]:
        ax.set_ylabel(ylabel)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def _boundaries(ax, boundaries: Sequence[int], labels: Sequence[str]) -> None:
    for b in boundaries:
        ax.axvline(b, color="0.7", lw=0.7, zorder=0)
    if labels:
        edges = list(boundaries)
        for i, name in enumerate(labels):
            if i + 1 < len(edges):
                mid = 0.5 * (edges[i] + edges[i + 1])
                ax.text(mid, 1.01, name, transform=ax.get_xaxis_transform(), ha="center",
                        va="bottom", fontsize=8)


def singular_value_figure(series: Mapping[str, np.ndarray], *, boundaries: Sequence[int] = (),
                          boundary_labels: Sequence[str] = (),
                          reference: Sequence[float] = (), ylabel: str = "singular value",
                          title: str = ""):
    """Singular values against the step, one panel per series (the paper's Table VI).

    Args:
        series: Label → values, shape (k, p); NaN entries are gaps.
        boundaries: Steps where movements start (vertical lines); include
            the last step to label the last movement.
        boundary_labels: A name per movement, written between boundaries.
        reference: Values drawn as dotted horizontal lines (e.g. the paper's).
        ylabel: Vertical axis label.
        title: Figure title.
    """
    plt = _pyplot()
    n = len(series)
    fig, axes = plt.subplots(n, 1, figsize=(9.0, 2.8 * n), squeeze=False, sharex=True)
    for ax, (label, values) in zip(axes[:, 0], series.items(), strict=True):
        v = np.asarray(values, float)
        steps = np.arange(v.shape[0])
        for j in range(v.shape[1]):
            ax.plot(steps, v[:, j], lw=1.1, color=_COLORS[(j // 3) % len(_COLORS)],
                    alpha=1.0 - 0.25 * (j % 3))
        for r in reference:
            ax.axhline(r, color="k", ls=":", lw=0.8)
        _boundaries(ax, boundaries, boundary_labels)
        ax.set_ylabel(ylabel)
        ax.set_title(label, fontsize=10, loc="left", pad=14)
        ax.grid(True, axis="y", lw=0.3, alpha=0.5)
    axes[-1, 0].set_xlabel("step")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def level_singular_value_figure(panels: Mapping[tuple[str, str], np.ndarray], *,
                                bands: Mapping[tuple[str, str], tuple[float, float]]
                                | None = None, boundaries: Sequence[int] = (),
                                boundary_labels: Sequence[str] = (), title: str = ""):
    """A grid of singular-value panels: rows and columns named by the keys.

    Args:
        panels: (row, column) → values (k, p); e.g. ``("translation", "case 2")``.
        bands: (row, column) → (low, high) drawn as a shaded band (the paper's
            ranges).
        boundaries: Movement starts (vertical lines).
        boundary_labels: A name per movement.
        title: Figure title.
    """
    plt = _pyplot()
    rows = list(dict.fromkeys(k[0] for k in panels))
    cols = list(dict.fromkeys(k[1] for k in panels))
    fig, axes = plt.subplots(len(rows), len(cols), figsize=(5.0 * len(cols), 2.9 * len(rows)),
                             squeeze=False, sharex=True)
    for (r, c), values in panels.items():
        ax = axes[rows.index(r), cols.index(c)]
        v = np.asarray(values, float)
        for j in range(v.shape[1]):
            ax.plot(np.arange(v.shape[0]), v[:, j], lw=1.1, color=_COLORS[j % len(_COLORS)],
                    label=f"σ{j + 1}")
        if bands and (r, c) in bands:
            lo, hi = bands[(r, c)]
            ax.axhspan(lo, hi, color="0.85", zorder=0, label="paper's range")
        _boundaries(ax, boundaries, boundary_labels)
        ax.set_title(f"{r}, {c}", fontsize=10, loc="left", pad=14)
        ax.grid(True, axis="y", lw=0.3, alpha=0.5)
    for ax in axes[-1]:
        ax.set_xlabel("step")
    axes[0, -1].legend(fontsize=8, loc="upper right")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def orientation_figure(curves: Mapping[str, np.ndarray], reference: np.ndarray | None = None,
                       *, reference_label: str = "geodesic",
                       names: Sequence[str] = ("yaw", "pitch", "roll"), title: str = ""):
    """Angle curves (e.g. hand yaw/pitch/roll in degrees) against normalised time.

    Args:
        curves: Label → angles, shape (k, 3), over one movement.
        reference: The reference curve (k', 3) (e.g. the geodesic), dashed.
        reference_label: Legend text of the reference.
        names: The three angle names.
        title: Figure title.
    """
    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(12.0, 3.2), squeeze=False)
    for a, ax in enumerate(axes[0]):
        if reference is not None:
            ref = np.asarray(reference, float)
            ax.plot(np.linspace(0, 1, ref.shape[0]), ref[:, a], "k--", lw=1.2,
                    label=reference_label)
        for i, (label, values) in enumerate(curves.items()):
            v = np.asarray(values, float)
            ax.plot(np.linspace(0, 1, v.shape[0]), v[:, a], lw=1.2,
                    color=_COLORS[i % len(_COLORS)], label=label)
        ax.set_title(names[a], fontsize=10)
        ax.set_xlabel("normalised time")
        ax.set_ylabel("deg")
        ax.grid(True, lw=0.3, alpha=0.5)
    axes[0, -1].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def bar_figure(panels: Mapping[str, Mapping[str, float]], *,
               lines: Mapping[str, float] | None = None,
               bands: Mapping[str, tuple[float, float]] | None = None, ylabel: str = "",
               line_label: str = "reference", band_label: str = "reference range",
               columns: int = 2, title: str = ""):
    """One bar chart per panel (e.g. LI of each run), with optional reference line / band.

    Args:
        panels: Panel title → (bar label → value); NaN bars are left empty.
        lines: Panel title → value drawn as a horizontal line.
        bands: Panel title → (low, high) drawn as a shaded band.
        ylabel: Vertical axis label.
        line_label: Legend text of the lines.
        band_label: Legend text of the bands.
        columns: Panels per row.
        title: Figure title.
    """
    plt = _pyplot()
    rows, cols = _grid(len(panels), columns)
    fig, axes = plt.subplots(rows, cols, figsize=(5.5 * cols, 2.8 * rows), squeeze=False)
    for ax, (name, bars) in zip(axes.flat, panels.items(), strict=False):
        x = np.arange(len(bars))
        ax.bar(x, list(bars.values()), color=_COLORS[0])
        if lines and name in lines:
            ax.axhline(lines[name], color=_COLORS[1], lw=1.5, label=line_label)
        if bands and name in bands:
            ax.axhspan(*bands[name], color="0.85", zorder=0, label=band_label)
        ax.set_xticks(x, list(bars), rotation=45, ha="right", fontsize=8)
        ax.set_ylabel(ylabel)
        ax.set_title(name, fontsize=10, loc="left")
        ax.grid(True, axis="y", lw=0.3, alpha=0.5)
    for ax in axes.flat[len(panels):]:
        ax.set_visible(False)
    if lines or bands:
        axes.flat[0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


# -------------------------------------------------------------------- meshcat
def _meshcat():
    try:
        with warnings.catch_warnings():
            # meshcat imports its zmq server module, which pyzmq flags as deprecated;
            # no server is used here.
            warnings.simplefilter("ignore", DeprecationWarning)
            import meshcat  # noqa: F401
        import meshcat.animation as animation
        import meshcat.commands as commands
        import meshcat.geometry as geometry
        import umsgpack
        from meshcat.path import Path
    except ImportError as exc:
        raise ImportError("hqp.human.viz animations need meshcat, which is not installed; install "
                          "it with `pip install meshcat` (or `pip install hqp[bench]`)") from exc
    return geometry, commands, animation, Path, umsgpack


@dataclass(frozen=True)
class AttachedBox:
    """A box fixed to a frame.

    Attributes:
        frame: Frame name.
        size: Edge lengths (3,) [m] along the frame's axes.
        offset: Box centre in frame coordinates (3,) [m].
        color: RGB as 0xRRGGBB.
    """

    frame: str
    size: tuple[float, float, float]
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    color: int = 0xD55E00


@dataclass(frozen=True)
class AttachedSphere:
    """A sphere at a point of a frame.

    Attributes:
        frame: Frame name.
        radius: [m].
        offset: Centre in frame coordinates (3,) [m].
        color: RGB as 0xRRGGBB.
    """

    frame: str
    radius: float
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    color: int = 0xE69F00


@dataclass
class Scene:
    """Static objects drawn once in world coordinates.

    Attributes:
        points: Name → position (3,) [m]: small spheres (target points).
        segments: Pairs of positions ((3,), (3,)) drawn as lines.
        boxes: (centre (3,), size (3,), color) boxes, e.g. a table top.
        paths: Polylines (k, 3) drawn as lines (e.g. the recorded hand path).
    """

    points: Mapping[str, np.ndarray] | None = None
    segments: Sequence[tuple[np.ndarray, np.ndarray]] = ()
    boxes: Sequence[tuple[np.ndarray, np.ndarray, int]] = ()
    paths: Sequence[np.ndarray] = ()


def _align_y(direction: np.ndarray) -> np.ndarray:
    """A rotation whose y column is ``direction`` (meshcat cylinders run along y)."""
    d = direction / np.linalg.norm(direction)
    helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(d, helper)
    x /= np.linalg.norm(x)
    z = np.cross(x, d)
    return np.column_stack([x, d, z])


def _bone(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Transform (4, 4) of a y-axis cylinder centred between a and b."""
    T = np.eye(4)
    T[:3, :3] = _align_y(b - a)
    T[:3, 3] = 0.5 * (a + b)
    return T


def _homogeneous(M: pin.SE3) -> np.ndarray:
    return np.array(M.homogeneous)


def export_animation_html(robot: Robot, trajectories: Mapping[str, np.ndarray],
                          path: str | os.PathLike, *, fps: float = 25.0, stride: int = 1,
                          offsets: Mapping[str, Sequence[float]] | None = None,
                          scenes: Mapping[str, Scene] | None = None,
                          frame_segments: Sequence[str] = (),
                          boxes: Sequence[AttachedBox] = (),
                          spheres: Sequence[AttachedSphere] = (),
                          radius: float = 0.022, repetitions: int = 1) -> str:
    """Write a self-contained meshcat HTML animation of joint trajectories.

    Each trajectory is drawn as its own copy of the robot, shifted by its
    offset, so several runs can be compared side by side. The scene mirrors
    the kinematic tree (one node per joint, its geometry fixed to it), so the
    animation stores only the rotations of the joints that move; the file is
    meshcat's viewer script (about 0.9 MB) plus ~0.1 MB per copy and opens
    offline. The camera is fitted to every copy's joints over all frames
    (:func:`hqp.visualize.camera_commands`).

    Args:
        robot: The robot (revolute joints are animated by their rotation).
        trajectories: Label → configurations (k, nq); every label gets a copy.
        path: Destination ``.html`` file.
        fps: Playback rate [frames/s].
        stride: Keep every ``stride``-th configuration (file size ∝ frames).
        offsets: Label → world translation (3,) [m] of that copy.
        scenes: Label → static objects of that copy (drawn with its offset).
        frame_segments: Frame names drawn as a cylinder from their parent
            joint's centre (e.g. ``"head"``, ``"right_palm"``), besides the
            joint-to-joint skeleton.
        boxes: Boxes fixed to frames (e.g. the hands).
        spheres: Spheres fixed to frames (e.g. the head).
        radius: Radius of the skeleton cylinders [m].
        repetitions: How many times the animation plays.

    Returns:
        The path written.

    Raises:
        ImportError: meshcat is not installed.
        OSError: The file cannot be written.
    """
    geometry, commands, animation, Path, umsgpack = _meshcat()
    if not trajectories:
        raise InvalidInputError("export_animation_html needs at least one trajectory")
    stride = max(1, int(stride))
    model = robot.model
    data = model.createData()
    cmds: list[dict] = []
    anim = animation.Animation(default_framerate=fps)
    bone_mat = geometry.MeshLambertMaterial(color=0x9AA4B1)
    joint_mat = geometry.MeshLambertMaterial(color=0x5A6470)
    children: dict[int, list[int]] = {j: [] for j in range(model.njoints)}
    for j in range(1, model.njoints):
        children[model.parents[j]].append(j)
    lows: list[np.ndarray] = []
    highs: list[np.ndarray] = []
    for label, qs in trajectories.items():
        qs = np.atleast_2d(np.asarray(qs, float))[::stride]
        if qs.ndim != 2 or qs.shape[1] != robot.nq:
            raise InvalidInputError(f"trajectory {label!r} has shape {qs.shape}, expected "
                                    f"(k, nq = {robot.nq})")
        offset = np.zeros(3) if offsets is None or label not in offsets else \
            np.asarray(offsets[label], float)
        root = Path(("meshcat", _safe(label)))
        cmds.append(commands.SetTransform(_translation(offset), root).lower())
        nodes = {0: root}
        for j in range(1, model.njoints):  # parents come before children in pinocchio
            nodes[j] = nodes[model.parents[j]].append(f"j{j}")
        # Geometry fixed to each joint: bones to its children, a ball where it
        # does not coincide with its parent, then the frames' extras.
        for j in range(model.njoints):
            for c in children[j]:
                tip = np.array(model.jointPlacements[c].translation)
                if np.linalg.norm(tip) > 1e-4:
                    cmds += _solid(commands, geometry.Cylinder(float(np.linalg.norm(tip)), radius),
                                   bone_mat, nodes[j].append(f"bone{c}"), _bone(np.zeros(3), tip))
            if j and np.linalg.norm(model.jointPlacements[j].translation) > 1e-4:
                cmds += _solid(commands, geometry.Sphere(radius * 1.2), joint_mat,
                               nodes[j].append("ball"), np.eye(4))
        for n, name in enumerate(frame_segments):
            fr = model.frames[robot.frame_id(name)]
            tip = np.array(fr.placement.translation)
            if np.linalg.norm(tip) > 1e-4:
                cmds += _solid(commands, geometry.Cylinder(float(np.linalg.norm(tip)), radius),
                               bone_mat, nodes[fr.parentJoint].append(f"fseg{n}"),
                               _bone(np.zeros(3), tip))
        for n, item in enumerate(list(boxes) + list(spheres)):
            fr = model.frames[robot.frame_id(item.frame)]
            T = _homogeneous(fr.placement) @ _translation(np.asarray(item.offset, float))
            shape = (geometry.Box(list(item.size)) if isinstance(item, AttachedBox)
                     else geometry.Sphere(item.radius))
            cmds += _solid(commands, shape, geometry.MeshLambertMaterial(color=item.color),
                           nodes[fr.parentJoint].append(f"attached{n}"), T)
        if scenes and label in scenes:
            cmds.extend(_scene_commands(scenes[label], root, geometry, commands))
        # Joint nodes: the local placement at the first frame, then a rotation
        # track for each joint whose angle changes.
        moving = np.ptp(qs, axis=0) > 1e-9
        pin.forwardKinematics(model, data, qs[0])
        for j in range(1, model.njoints):
            cmds.append(commands.SetTransform(_homogeneous(data.liMi[j]), nodes[j]).lower())
        animated = [j for j in range(1, model.njoints)
                    if np.any(moving[model.joints[j].idx_q:
                                     model.joints[j].idx_q + model.joints[j].nq])]
        for f, q in enumerate(qs):
            pin.forwardKinematics(model, data, q)
            joints = np.array([data.oMi[j].translation for j in range(1, model.njoints)])
            lows.append(joints.min(axis=0) + offset - FRAME_PADDING)
            highs.append(joints.max(axis=0) + offset + FRAME_PADDING)
            for j in animated:
                clip = animation.AnimationFrameVisualizer(anim, nodes[j], f).get_clip()
                quat = pin.Quaternion(data.liMi[j].rotation)
                clip.set_property(f, "quaternion", "quaternion",
                                  [float(quat.x), float(quat.y), float(quat.z), float(quat.w)])
    from hqp.visualize import camera_commands

    cmds += camera_commands(np.min(lows, axis=0), np.max(highs, axis=0))
    cmds.append(commands.SetAnimation(anim, play=True, repetitions=repetitions).lower())
    blobs = [umsgpack.packb(msgpack_ready(c), force_float_precision="single") for c in cmds]
    html = static_html(blobs)
    path = os.fspath(path)
    with open(path, "w", encoding="utf-8") as f:
        f.write(html)
    return path


def _solid(commands, shape, material, path, T: np.ndarray) -> list[dict]:
    return [commands.SetObject(shape, material, path).lower(),
            commands.SetTransform(T, path).lower()]


def _scene_commands(scene: Scene, root, geometry, commands) -> list[dict]:
    out = []
    if scene.points:
        for name, p in scene.points.items():
            path = root.append(f"point_{_safe(name)}")
            out.append(commands.SetObject(geometry.Sphere(0.012),
                                          geometry.MeshLambertMaterial(color=0x000000),
                                          path).lower())
            out.append(commands.SetTransform(_translation(np.asarray(p, float)), path).lower())
    lines = [np.asarray(a, float) for seg in scene.segments for a in seg]
    if lines:
        pts = np.column_stack(lines).astype(np.float32)
        out.append(commands.SetObject(geometry.LineSegments(
            geometry.PointsGeometry(pts), geometry.LineBasicMaterial(color=0x777777)),
            path=root.append("segments")).lower())
    for n, poly in enumerate(scene.paths):
        P = np.asarray(poly, float)
        if P.shape[0] < 2:
            continue
        pts = np.column_stack([P[:-1], P[1:]]).reshape(-1, 3).T.astype(np.float32)
        out.append(commands.SetObject(geometry.LineSegments(
            geometry.PointsGeometry(pts), geometry.LineBasicMaterial(color=0x0072B2)),
            path=root.append(f"path{n}")).lower())
    for n, (centre, size, color) in enumerate(scene.boxes):
        path = root.append(f"scenebox{n}")
        out.append(commands.SetObject(geometry.Box(list(np.asarray(size, float))),
                                      geometry.MeshLambertMaterial(color=color, opacity=0.6,
                                                                   transparent=True),
                                      path).lower())
        out.append(commands.SetTransform(_translation(np.asarray(centre, float)), path).lower())
    return out


def _translation(p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _safe(label: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in str(label))
