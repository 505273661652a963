"""Offline animations of any robot's motion: meshcat's viewer in one self-contained HTML file.

:func:`export_animation_html` writes a page that plays joint trajectories in
meshcat's WebGL viewer with no network and no server. The robot is drawn
with its own ``<visual>`` geometry, as pinocchio's meshcat visualizer shows
it (``pinocchio.buildGeomFromUrdfString(..., VISUAL)`` with the robot's
package folders): mesh files (STL, OBJ, DAE) are embedded as they are, with
the URDF's scale and colour, and boxes, spheres and cylinders become meshcat
primitives. Every joint that carries geometry is a scene node animated by
its pose in the world (position and quaternion tracks), so free-flyer bases
and multi-dof joints move as the trajectory says. The camera is fitted to
the bounding box of everything animated, over every frame and copy.

``geometry="collision"`` draws :attr:`hqp.Robot.collision_model` instead
(meshes, convex hulls and primitives), ``"skeleton"`` cylinders between
joint centres (for a robot without visual geometry).

meshcat is an optional extra (``pip install hqp[bench]``); the function
imports it when called. :mod:`hqp.human.viz` keeps the study's figures.
"""

from __future__ import annotations

import base64
import os
import warnings
from collections.abc import Mapping, Sequence

import numpy as np
import pinocchio as pin

from hqp.errors import InvalidInputError, MissingDependencyError, ModelError
from hqp.robot import Robot

__all__ = ["camera_commands", "export_animation_html", "static_html", "visual_model"]

GEOMETRIES = ("visual", "collision", "skeleton")
"""What :func:`export_animation_html` can draw."""

CAMERA_FOV = 75.0
"""Vertical field of view of meshcat's default camera [deg]."""

CAMERA_DIRECTION = np.array([1.0, 0.45, 0.4])
"""Direction from the scene's centre to the camera (world axes; robots face +x)."""

CAMERA_MARGIN = 1.15
"""How much larger than the bounding sphere of the scene the camera's view is."""

_MESH_FILES = {".stl": "StlMeshGeometry", ".obj": "ObjMeshGeometry", ".dae": "DaeMeshGeometry"}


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
        raise MissingDependencyError(
            "hqp.visualize needs meshcat, which is not installed; install it with `pip "
            "install meshcat` (or `pip install hqp[bench]`)") from exc
    return geometry, commands, animation, Path, umsgpack


def visual_model(robot: Robot, package_dirs: Sequence[str | os.PathLike] | None = None
                 ) -> pin.GeometryModel:
    """The robot's ``<visual>`` geometry, loaded from its URDF text.

    Args:
        robot: A robot built from a URDF (:meth:`hqp.Robot.from_urdf` keeps the text
            and the package folders).
        package_dirs: Folders where ``package://`` mesh paths resolve; by
            default the ones the robot was loaded with.

    Raises:
        ModelError: The robot has no URDF text, the URDF has no visual
            element, or a mesh cannot be found.
    """
    if robot.urdf is None:
        raise ModelError("the robot has no URDF text (built from a pinocchio model), so no "
                         "visual geometry; pass geometry='collision' or 'skeleton'")
    if "<visual" not in robot.urdf:
        raise ModelError("the robot's URDF has no <visual> element; pass geometry='collision' "
                         "or 'skeleton'")
    if robot.locked_joints:
        raise ModelError("visual geometry of a robot with locked joints is not supported (the "
                         "URDF describes the full model); pass geometry='collision' (reduced "
                         "with the model) or 'skeleton'")
    recipe = getattr(robot, "_recipe", None) or {}
    dirs = [os.fspath(d) for d in (package_dirs if package_dirs is not None
                                   else recipe.get("package_dirs", ()))]
    try:
        return pin.buildGeomFromUrdfString(robot.model, robot.urdf, pin.GeometryType.VISUAL,
                                           package_dirs=dirs)
    except ValueError as exc:
        raise ModelError(f"could not load the robot's visual geometry: {exc} (looked in "
                         f"package_dirs={dirs}); pass package_dirs=[folder containing the "
                         "package folder]") from exc


def export_animation_html(robot: Robot, trajectories: Mapping[str, np.ndarray],
                          path: str | os.PathLike, *, geometry: str = "visual",
                          package_dirs: Sequence[str | os.PathLike] | None = None,
                          fps: float = 25.0, stride: int = 1,
                          offsets: Mapping[str, Sequence[float]] | None = None,
                          spacing: float = 1.5,
                          markers: Mapping[str, Sequence[Sequence[float]]] | None = None,
                          repetitions: int = 1) -> str:
    """Write a self-contained meshcat HTML animation of joint trajectories.

    Each trajectory is drawn as its own copy of the robot; without
    ``offsets`` the copies stand in a row along the world y axis,
    ``spacing`` apart. The page embeds meshcat's viewer script (~0.9 MB)
    and the robot's meshes once per copy, and opens offline.

    Args:
        robot: The robot.
        trajectories: Label → configurations (k, nq) [rad, m; free-flyer
            ``x y z qx qy qz qw`` first].
        path: Destination ``.html`` file.
        geometry: ``"visual"`` (the URDF's visual elements), ``"collision"``
            (:attr:`hqp.Robot.collision_model`) or ``"skeleton"``.
        package_dirs: Where the visual meshes' ``package://`` paths resolve
            (default: the robot's own).
        fps: Playback rate [frames/s].
        stride: Keep every ``stride``-th configuration.
        offsets: Label → world translation (3,) [m] of that copy.
        spacing: Distance [m] between copies along y when ``offsets`` is None.
        markers: Label → world points (3,) [m] drawn as small black spheres
            (e.g. targets), moved with that copy.
        repetitions: How many times the animation plays.

    Returns:
        The path written.

    Raises:
        InvalidInputError: No trajectory, a trajectory of the wrong shape, or
            an unknown ``geometry``.
        ModelError: The geometry asked for cannot be loaded or drawn.
        MissingDependencyError: meshcat is not installed.
    """
    if geometry not in GEOMETRIES:
        raise InvalidInputError(f"geometry must be one of {GEOMETRIES}, got {geometry!r}")
    if not trajectories:
        raise InvalidInputError("export_animation_html needs at least one trajectory")
    stride = max(1, int(stride))
    runs = {}
    for label, qs in trajectories.items():
        arr = np.atleast_2d(np.asarray(qs, dtype=float))
        if arr.ndim != 2 or arr.shape[1] != robot.nq or not np.all(np.isfinite(arr)):
            raise InvalidInputError(f"trajectory {label!r} has shape {arr.shape} (or non-finite "
                                    f"entries), expected finite (k, nq = {robot.nq})")
        runs[str(label)] = arr[::stride]
    mc = _meshcat()
    gmodel = (visual_model(robot, package_dirs) if geometry == "visual"
              else robot.collision_model if geometry == "collision" else None)
    if geometry == "collision" and gmodel is None:
        raise ModelError("the robot has no collision model; pass geometry='visual' or "
                         "'skeleton'")
    placed = {str(k): np.asarray(v, float) for k, v in (offsets or {}).items()}
    shifts = {label: placed.get(label, np.array([0.0, spacing * i, 0.0]))
              for i, label in enumerate(runs)}
    scene = _Scene(robot, gmodel, mc, fps)
    for label, qs in runs.items():
        scene.add_copy(label, qs, shifts[label],
                       [np.asarray(p, float) for p in (markers or {}).get(label, ())])
    html = scene.page(repetitions)
    path = os.fspath(path)
    with open(path, "w", encoding="utf-8") as f:
        f.write(html)
    return path


class _Scene:
    """The commands of one page: the copies, their animation and the camera."""

    def __init__(self, robot: Robot, gmodel: pin.GeometryModel | None, mc, fps: float):
        self.robot, self.gmodel = robot, gmodel
        self.geometry, self.commands, animation, self.Path, self.umsgpack = mc
        self.animation = animation
        self.anim = animation.Animation(default_framerate=fps)
        self.cmds: list[dict] = []
        self.lows: list[np.ndarray] = []
        self.highs: list[np.ndarray] = []
        model = robot.model
        if gmodel is not None:
            from hqp.collision import bounding_spheres

            self.centres, self.radii = bounding_spheres(gmodel)
            self.joints = sorted({int(o.parentJoint) for o in gmodel.geometryObjects} - {0})
        else:
            self.joints = list(range(1, model.njoints))

    # ------------------------------------------------------------- objects
    def _set(self, shape, material, path, T: np.ndarray) -> None:
        self.cmds.append(self.commands.SetObject(shape, material, path).lower())
        self.cmds.append(self.commands.SetTransform(T, path).lower())

    def _shape(self, obj) -> tuple[object, np.ndarray]:
        """The meshcat geometry of a pinocchio geometry object, and its transform in the joint."""
        g = self.geometry
        T = np.array(obj.placement.homogeneous)
        shape = obj.geometry
        kind = type(shape).__name__
        ext = os.path.splitext(obj.meshPath)[1].lower() if obj.meshPath else ""
        if kind.startswith("BVHModel") and ext in _MESH_FILES and os.path.isfile(obj.meshPath):
            T[:3, :3] = T[:3, :3] @ np.diag(np.asarray(obj.meshScale, float))
            return getattr(g, _MESH_FILES[ext]).from_file(obj.meshPath), T
        if kind == "Box":
            return g.Box([float(v) for v in 2 * np.asarray(shape.halfSide)]), T
        if kind == "Sphere":
            return g.Sphere(float(shape.radius)), T
        if kind == "Cylinder":  # coal's runs along z, meshcat's along y
            T = T @ _rotation_x(np.pi / 2)
            return g.Cylinder(float(2 * shape.halfLength), float(shape.radius)), T
        if kind.startswith("BVHModel") or kind == "Convex":
            vertices, faces = _triangles(shape)
            return g.TriangularMeshGeometry(vertices, faces), T
        raise ModelError(f"cannot draw geometry {obj.name!r} ({kind}); pass "
                         "geometry='skeleton'")

    def _geometry(self, root) -> None:
        """Each joint's geometry, fixed to its node (world-fixed geometry to the root)."""
        g = self.geometry
        for k, obj in enumerate(self.gmodel.geometryObjects):
            shape, T = self._shape(obj)
            rgba = np.asarray(obj.meshColor, float)
            color = int(np.clip(rgba[0], 0, 1) * 255) << 16 | int(
                np.clip(rgba[1], 0, 1) * 255) << 8 | int(np.clip(rgba[2], 0, 1) * 255)
            if not np.any(rgba[:3]):
                color = 0x9AA4B1  # pinocchio leaves a mesh without colour black
            material = g.MeshLambertMaterial(color=color, opacity=float(rgba[3]) or 1.0,
                                             transparent=bool(rgba[3] < 1.0))
            node = root if obj.parentJoint == 0 else root.append(f"j{obj.parentJoint}")
            self._set(shape, material, node.append(f"g{k}"), T)

    def _skeleton(self, root) -> None:
        model, g = self.robot.model, self.geometry
        bone = g.MeshLambertMaterial(color=0x9AA4B1)
        ball = g.MeshLambertMaterial(color=0x5A6470)
        for j in range(1, model.njoints):
            node = root.append(f"j{j}")
            for c in (c for c in range(j + 1, model.njoints) if model.parents[c] == j):
                tip = np.array(model.jointPlacements[c].translation)
                length = float(np.linalg.norm(tip))
                if length > 1e-4:
                    self._set(g.Cylinder(length, 0.02), bone, node.append(f"bone{c}"),
                              _bone(tip))
            self._set(g.Sphere(0.03), ball, node.append("ball"), np.eye(4))

    def add_copy(self, label: str, qs: np.ndarray, shift: np.ndarray,
                 markers: Sequence[np.ndarray]) -> None:
        """One copy of the robot playing ``qs``, shifted by ``shift`` (3,) [m]."""
        root = self.Path(("meshcat", "hqp", _safe(label)))
        self.cmds.append(self.commands.SetTransform(_translation(shift), root).lower())
        if self.gmodel is None:
            self._skeleton(root)
        else:
            self._geometry(root)
        black = self.geometry.MeshLambertMaterial(color=0x000000)
        for n, p in enumerate(markers):
            self._set(self.geometry.Sphere(0.015), black, root.append(f"marker{n}"),
                      _translation(p))
            self._extend(p + shift - 0.015, p + shift + 0.015)
        model = self.robot.model
        data = model.createData()
        for f, q in enumerate(qs):
            pin.forwardKinematics(model, data, q)
            for j in self.joints:
                M = data.oMi[j]
                clip = self.animation.AnimationFrameVisualizer(
                    self.anim, root.append(f"j{j}"), f).get_clip()
                quat = pin.Quaternion(M.rotation)
                clip.set_property(f, "position", "vector3", [float(v) for v in M.translation])
                clip.set_property(f, "quaternion", "quaternion",
                                  [float(quat.x), float(quat.y), float(quat.z), float(quat.w)])
            self._bounds(data, shift)

    def _bounds(self, data: pin.Data, shift: np.ndarray) -> None:
        """Grow the scene's box by every drawn piece at this frame."""
        if self.gmodel is None:
            points = np.array([data.oMi[j].translation for j in self.joints]) + shift
            self._extend(points.min(axis=0) - 0.05, points.max(axis=0) + 0.05)
            return
        centres = np.array([(data.oMi[o.parentJoint] * o.placement).act(c) for o, c in
                            zip(self.gmodel.geometryObjects, self.centres, strict=True)])
        centres += shift
        self._extend((centres - self.radii[:, None]).min(axis=0),
                     (centres + self.radii[:, None]).max(axis=0))

    def _extend(self, low: np.ndarray, high: np.ndarray) -> None:
        self.lows.append(np.asarray(low, float))
        self.highs.append(np.asarray(high, float))

    # --------------------------------------------------------------- page
    def _camera(self) -> list[dict]:
        return camera_commands(np.min(self.lows, axis=0), np.max(self.highs, axis=0))

    def page(self, repetitions: int) -> str:
        cmds = self.cmds + self._camera()
        cmds.append(self.commands.SetAnimation(self.anim, play=True,
                                               repetitions=repetitions).lower())
        blobs = [self.umsgpack.packb(msgpack_ready(c), force_float_precision="single")
                 for c in cmds]
        return static_html(blobs)


def camera_commands(low: Sequence[float], high: Sequence[float]) -> list[dict]:
    """The meshcat commands (lowered) that frame the world box ``[low, high]`` (3,) [m].

    The viewer orbits the origin, so the scene (``/meshcat``) is moved to put
    the box's centre there, the grid and axes to the box's floor; the camera
    stands along :data:`CAMERA_DIRECTION`, far enough for the box's bounding
    sphere to fit the vertical field of view (:data:`CAMERA_MARGIN`).
    """
    _, commands, _, P, _ = _meshcat()
    low, high = np.asarray(low, float), np.asarray(high, float)
    centre = 0.5 * (low + high)
    radius = max(0.5 * float(np.linalg.norm(high - low)), 0.1)
    distance = CAMERA_MARGIN * radius / np.sin(np.radians(CAMERA_FOV) / 2)
    eye = distance * CAMERA_DIRECTION / np.linalg.norm(CAMERA_DIRECTION)
    out = [commands.SetTransform(_translation(-centre), P(("meshcat",))).lower()]
    floor = _translation(np.array([-centre[0], -centre[1], low[2] - centre[2]]))
    for name in ("Grid", "Axes"):
        out.append(commands.SetTransform(floor, P((name,))).lower())
    # The camera node is rotated +90° about x: its local (x, y, z) is the world's
    # (x, -z, y), so a world position (X, Y, Z) is (X, Z, -Y) there.
    out.append(commands.SetProperty("position", [float(eye[0]), float(eye[2]), float(-eye[1])],
                                    P(("Cameras", "default", "rotated", "<object>"))).lower())
    return out


def _triangles(shape) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) and triangle indices (m, 3) of a coal mesh or convex hull."""
    if type(shape).__name__ == "Convex":
        points = np.array(shape.points(), dtype=float).reshape(-1, 3)
        faces = np.array([[int(shape.polygons(i)[k]) for k in range(3)]
                          for i in range(shape.num_polygons)], dtype=np.uint32)
        return points.astype(np.float32), faces
    vertices = np.array(shape.vertices(), dtype=float).reshape(-1, 3)
    faces = np.array([[int(shape.tri_indices(i)[k]) for k in range(3)]
                      for i in range(shape.num_tris)], dtype=np.uint32)
    return vertices.astype(np.float32), faces


def _rotation_x(angle: float) -> np.ndarray:
    T = np.eye(4)
    c, s = np.cos(angle), np.sin(angle)
    T[1:3, 1:3] = [[c, -s], [s, c]]
    return T


def _bone(tip: np.ndarray) -> np.ndarray:
    """Transform (4, 4) of a y-axis cylinder from the origin to ``tip``."""
    d = tip / np.linalg.norm(tip)
    helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(d, helper)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, d, np.cross(x, d)])
    T[:3, 3] = 0.5 * tip
    return T


def _translation(p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _safe(label: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in str(label))


def msgpack_ready(obj):
    """Numpy scalars/arrays → Python types that umsgpack packs (float32/uint32 arrays stay)."""
    if isinstance(obj, dict):
        return {k: msgpack_ready(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [msgpack_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        if obj.dtype in (np.float32, np.uint32, np.uint8):
            return obj  # meshcat packs its own typed-array ext types
        return msgpack_ready(obj.tolist())
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def static_html(blobs: Sequence[bytes]) -> str:
    """The page meshcat's ``static_html()`` builds: viewer script + embedded commands.

    meshcat's own page feeds each command through an asynchronous
    ``fetch()`` of a data URL, which does not guarantee their order; here the
    base64 blobs are decoded synchronously, so objects exist before their
    transforms and the animation arrive.
    """
    import meshcat

    viewer = os.path.join(os.path.dirname(meshcat.__file__), "viewer", "dist", "main.min.js")
    with open(viewer, encoding="utf-8") as f:
        script = f.read()
    calls = "".join(f'run("{base64.b64encode(b).decode("ascii")}");\n' for b in blobs)
    return ("<!DOCTYPE html>\n<html>\n<head><meta charset=utf-8><title>hqp animation</title>"
            "</head>\n<body>\n<div id=\"meshcat-pane\"></div>\n<script>\n" + script
            + "\n</script>\n<script>\nvar viewer = new MeshCat.Viewer("
            "document.getElementById(\"meshcat-pane\"));\n"
            "function run(b64) {\n  var bin = atob(b64), bytes = new Uint8Array(bin.length);\n"
            "  for (var i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);\n"
            "  viewer.handle_command_bytearray(bytes);\n}\n" + calls
            + "</script>\n<style>body {margin: 0; } #meshcat-pane {width: 100vw; height: 100vh; "
            "overflow: hidden;}</style>\n</body>\n</html>\n")
