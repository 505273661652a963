"""hqp.visualize: offline meshcat pages of any robot — what they contain, and what a browser shows.

The page is decoded back into meshcat's commands (the robot's visual meshes embedded, the
free-flyer animated in the world, the camera set), and one page is rendered in headless
Chromium: the screenshot shows the robots' meshes, framed inside the picture.
"""

from __future__ import annotations

import base64
import re
import shutil
import subprocess

import numpy as np
import pinocchio as pin
import pytest

import hqp

pytest.importorskip("meshcat", reason='meshcat is not installed (pip install "hqp[bench]")')
import umsgpack  # noqa: E402  (meshcat's dependency)
from conftest import talos_half_sitting

from hqp import visualize  # noqa: E402

CHROMIUM = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")
                 if shutil.which(n)), None)


@pytest.fixture(scope="module")
def talos():
    return talos_half_sitting()


def walk(q0: np.ndarray, frames: int = 6) -> np.ndarray:
    """The base sliding 30 cm forward and turning, the first arm joint swinging."""
    qs = np.repeat(q0[None], frames, axis=0)
    for k in range(frames):
        qs[k, 0] += 0.3 * k / (frames - 1)
        qs[k, 3:7] = pin.Quaternion(pin.exp3(np.array([0.0, 0.0, 0.3 * k / frames]))).coeffs()
        qs[k, 7 + 14] += 0.5 * k / frames
    return qs


def commands(path) -> list[dict]:
    """The meshcat commands a page embeds, decoded."""
    text = open(path, encoding="utf-8").read()
    return [umsgpack.unpackb(base64.b64decode(b)) for b in re.findall(r'run\("([^"]+)"\)', text)]


def test_page_embeds_the_visual_meshes_and_animates_the_free_flyer(talos, tmp_path):
    """Two copies of Talos: every visual geometry of the URDF is a mesh or primitive under its
    joint in each copy (the STL files embedded), the base joint's world position track follows
    q[:3] (plus the copy's offset), and the camera is placed."""
    robot, q0 = talos
    qs = walk(q0)
    page = visualize.export_animation_html(robot, {"a": qs, "b": qs[::-1]}, tmp_path / "t.html")
    cmds = commands(page)
    visual = visualize.visual_model(robot)
    objects = [c for c in cmds if c["type"] == "set_object"]
    for label in ("a", "b"):
        mine = [c for c in objects if c["path"].startswith(f"/meshcat/hqp/{label}/")]
        assert len(mine) == visual.ngeoms
    meshes = [c for c in objects if c["object"]["geometries"][0]["type"] == "_meshfile"]
    assert len(meshes) >= 2 * 40 and {m["object"]["geometries"][0]["format"]
                                     for m in meshes} == {"stl"}
    (animation,) = [c for c in cmds if c["type"] == "set_animation"]
    base = [a for a in animation["animations"] if a["path"] == "/meshcat/hqp/a/j1"]
    tracks = {t["name"]: t for t in base[0]["clip"]["tracks"]}
    xs = np.array([k["value"] for k in tracks[".position"]["keys"]])
    np.testing.assert_allclose(xs, qs[:, :3], atol=1e-6)
    cams = [c for c in cmds if c["type"] == "set_property"
            and c["path"] == "/Cameras/default/rotated/<object>"]
    assert len(cams) == 1 and np.linalg.norm(cams[0]["value"]) > 1.0


def test_other_geometries_and_bad_input(ur5_collision, tmp_path):
    """The collision model (convex hulls) and the skeleton draw too; a trajectory of the wrong
    width, none at all, or an unknown geometry are InvalidInputErrors; a robot without URDF
    text has no visual geometry (ModelError)."""
    robot = ur5_collision
    qs = np.linspace(robot.neutral(), robot.neutral() + 0.5, 4)
    for geometry in ("collision", "skeleton"):
        page = visualize.export_animation_html(robot, {"run": qs}, tmp_path / f"{geometry}.html",
                                               geometry=geometry)
        assert any(c["type"] == "set_animation" for c in commands(page))
    with pytest.raises(hqp.errors.InvalidInputError, match="nq"):
        visualize.export_animation_html(robot, {"run": qs[:, :3]}, tmp_path / "x.html")
    with pytest.raises(hqp.errors.InvalidInputError):
        visualize.export_animation_html(robot, {}, tmp_path / "x.html")
    with pytest.raises(hqp.errors.InvalidInputError, match="geometry"):
        visualize.export_animation_html(robot, {"run": qs}, tmp_path / "x.html", geometry="x")
    bare = hqp.Robot.from_model(robot.model)
    with pytest.raises(hqp.errors.ModelError, match="URDF"):
        visualize.export_animation_html(bare, {"run": qs}, tmp_path / "x.html")


def foreground(png: np.ndarray) -> np.ndarray:
    """Pixels of the robots (the mask (h, w)): meshcat's background is a blue gradient and its
    grid thin grey lines; Talos' meshes are light and dark grey, its grippers orange."""
    rgb = png[..., :3].astype(float)
    if rgb.max() > 1.0:
        rgb /= 255.0
    spread = rgb.max(axis=-1) - rgb.min(axis=-1)
    light = rgb.mean(axis=-1)
    neutral = (spread < 0.05) & ((light > 0.6) | (light < 0.3))
    orange = (rgb[..., 0] > 0.6) & ((rgb[..., 0] - rgb[..., 2]) > 0.3)
    mask = neutral | orange
    solid = mask.copy()  # drop one-pixel lines (the grid's axes): keep full 3 x 3 blocks
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            solid &= np.roll(np.roll(mask, dy, axis=0), dx, axis=1)
    return solid


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium binary (apt-get install chromium)")
def test_headless_chromium_shows_the_framed_robots(talos, tmp_path):
    """A page of two walking Talos copies rendered by headless Chromium (software WebGL):
    the screenshot is not one colour, shows light and dark mesh pixels (Talos' two visual
    colours) over a sizeable area, and their bounding box sits inside the picture."""
    robot, q0 = talos
    qs = walk(q0, frames=3)
    page = visualize.export_animation_html(robot, {"a": qs, "b": qs}, tmp_path / "p.html")
    shot = tmp_path / "shot.png"
    subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
                    "--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--hide-scrollbars",
                    "--window-size=1280,720", "--virtual-time-budget=8000",
                    f"--screenshot={shot}", f"file://{page}"],
                   check=True, capture_output=True, timeout=300)
    import matplotlib.image

    png = matplotlib.image.imread(shot)
    h, w = png.shape[:2]
    assert (h, w) == (720, 1280)
    assert np.ptp(png[..., :3].reshape(-1, 3), axis=0).max() > 0.2  # not one colour
    mask = foreground(png)
    mask[:30, w - 260:] = False  # meshcat's "Open Controls" button
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    assert mask.sum() > 0.01 * h * w
    rgb = png[..., :3].mean(axis=-1)
    assert (mask & (rgb > 0.6)).sum() > 1000 and (mask & (rgb < 0.3)).sum() > 1000
    assert rows[0] > 2 and rows[-1] < h - 3 and cols[0] > 2 and cols[-1] < w - 3  # framed
    assert rows[-1] - rows[0] > 0.25 * h  # not a speck
