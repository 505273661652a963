"""The experiment's figures (PNG) and animations (meshcat HTML), via :mod:`hqp.human.viz`.

Figures (``figures/``):

- ``hand_paths.png``: the TCP path in the table plane per run, with the
  straight segments and the labelled points (paper Fig. 2 / Table IV);
- ``global_singular_values.png``: the 9 singular values of the three tasks
  stacked, over the sequence (Table VI);
- ``level_singular_values.png``: translation- and orientation-level singular
  values for orders 2 and 3 of the stack (Tables VIII-IX), with the paper's
  ranges shaded;
- ``orientation_E-A.png``, ``orientation_D-F.png``: hand yaw, pitch and roll
  (relative to the grasp) against the geodesic;
- ``li_di.png``: LI and DI of E→A and D→F per run beside the paper's values.

Animations (``animations/``): one HTML file per scheme, its runs side by side.
"""

from __future__ import annotations

import os

import numpy as np

from hqp.human import viz

from . import published
from .outcome import (
    ORIENTATION_RUNS,
    Experiment,
    geodesic_angles,
    hand_angles,
    level_spectrum,
    movement_metrics,
    movement_window,
    sequence_rows,
)

#: Spacing of the copies in an animation, along world -y [m].
COPY_SPACING = 1.2


def _ok(exp: Experiment):
    return [r for r in exp.results if r.status == "ok" and r.recording is not None]


def _recorded(exp: Experiment):
    """Complete and partial (failed) runs, with a title saying which."""
    return [(r, r.spec.title + ("" if r.status == "ok" else f" — failed in {r.movement}"))
            for r in exp.results if r.recording is not None]


def write_figures(exp: Experiment) -> None:
    """Write every figure into ``<out>/figures`` and list them in ``exp.figures``."""
    folder = os.path.join(exp.out, "figures")
    ok = _ok(exp)
    if not ok:
        return
    placement = exp.scenario.placement
    points = exp.scenario.table_points()
    seq = list(exp.sequence)
    segments = list(zip(seq[:-1], seq[1:], strict=True))

    paths = {title: placement.to_paper(r.recording.hand_position[sequence_rows(r.recording)])
             for r, title in _recorded(exp)}
    fig = viz.hand_path_figure(paths, points, segments,
                               title="TCP path in the table plane (paper Fig. 2 / Table IV)")
    exp.figures["hand_paths"] = _save(fig, folder, "hand_paths.png")

    series = {}
    for label in ("global", "stack-2", "hqp-2"):
        rec = exp.recording(label)
        if rec is not None:
            series[f"{exp.result(label).spec.title}: global Jacobian (3 tasks stacked)"] = \
                rec.global_singular_values[sequence_rows(rec)]
    if series:
        first = exp.recording("global") or ok[0].recording
        bounds, names = _boundaries(first)
        fig = viz.singular_value_figure(
            series, boundaries=bounds, boundary_labels=names,
            reference=[g[0] for g in published.GLOBAL_GROUPS],
            title="Singular values of the global Jacobian (paper Table VI; dotted: 2.1, 1.3, 0.4)")
        exp.figures["global_singular_values"] = _save(fig, folder,
                                                      "global_singular_values.png")

    panels, bands = {}, {}
    for level in ("translation", "orientation"):
        for case in (2, 3):
            rec = exp.recording(f"stack-{case}")
            spec = level_spectrum(rec, level) if rec is not None else None
            if spec is not None:
                key = (level, f"stack case {case}")
                panels[key] = spec
                bands[key] = published.LEVEL_RANGES[level][case]
    if panels:
        ref = exp.recording("stack-2") or exp.recording("stack-3")
        bounds, names = _boundaries(ref)
        fig = viz.level_singular_value_figure(
            panels, bands=bands, boundaries=bounds, boundary_labels=names,
            title="Singular values of the projected level Jacobians J_i P_(i-1) "
                  "(paper Tables VIII-IX; grey: the paper's range)")
        exp.figures["level_singular_values"] = _save(fig, folder, "level_singular_values.png")

    base = exp.scenario.hand.base
    for move in ("E→A", "D→F"):
        curves, reference = {}, None
        for label in ORIENTATION_RUNS:
            rec = exp.recording(label)
            rows = movement_window(rec, move) if rec is not None else None
            if rows is None:
                continue
            curves[exp.result(label).spec.title] = hand_angles(rec, rows, base)
            if reference is None:
                reference = geodesic_angles(rec, rows, base, exp.settings.time_law)
                ref_label = f"geodesic ({exp.result(label).spec.title}'s ends)"
        if curves:
            fig = viz.orientation_figure(
                curves, reference, reference_label=ref_label,
                title=f"{move}: hand yaw / pitch / roll relative to the grasp, against the "
                      "geodesic between the movement's end orientations")
            key = f"orientation_{move.replace('→', '-')}"
            exp.figures[key] = _save(fig, folder, key + ".png")

    fig = _li_di_figure(exp)
    if fig is not None:
        exp.figures["li_di"] = _save(fig, folder, "li_di.png")


def _boundaries(rec) -> tuple[list[int], list[str]]:
    """Movement starts relative to the sequence start (plus the end), and names."""
    starts = rec.movement_starts()
    first = int(starts[1]) if starts.size > 1 else 0
    bounds = [int(s) - first for s in starts[1:]] + [len(rec) - 1 - first]
    return bounds, list(rec.movement_names[1:])


def _save(fig, folder: str, name: str) -> str:
    viz.save_figure(fig, os.path.join(folder, name), dpi=100)
    return os.path.join("figures", name)


def _li_di_figure(exp: Experiment):
    ok = _ok(exp)
    panels, lines, bands = {}, {}, {}
    for move in ("E→A", "D→F"):
        if not any(move in r.recording.movement_names for r in ok):
            continue
        for idx, what in enumerate(("LI", "DI")):
            name = f"{move} {what}"
            bars = {}
            for r in ok:
                d = movement_metrics(r.recording, move)
                bars[r.spec.label] = np.nan if d is None else 100 * (d.li, d.di)[idx]
            panels[name] = bars
            lines[name] = 100 * published.CAPTURED[move][idx]
            sim = [100 * published.STACK_SIMULATED[c][move][idx] for c in published.CASES]
            bands[name] = (min(sim), max(sim))
    if not panels:
        return None
    return viz.bar_figure(panels, lines=lines, bands=bands, ylabel="%", line_label="captured",
                          band_label="paper's stack (cases 1-4)",
                          title="LI and DI per run beside the paper's values")


# ----------------------------------------------------------------- animations
def write_animations(exp: Experiment) -> None:
    """One HTML file per scheme in ``<out>/animations``; runs side by side."""
    folder = os.path.join(exp.out, "animations")
    by_scheme: dict[str, list] = {}
    for r, title in _recorded(exp):
        by_scheme.setdefault(r.spec.scheme, []).append((r, title))
    scene = _scene(exp)
    for scheme, results in by_scheme.items():
        trajectories, offsets, scenes = {}, {}, {}
        for i, (r, label) in enumerate(results):
            trajectories[label] = r.recording.q
            offsets[label] = (0.0, -COPY_SPACING * i, 0.0)
            scenes[label] = viz.Scene(points=scene.points, segments=scene.segments,
                                      boxes=scene.boxes, paths=[r.recording.hand_position])
        path = os.path.join(folder, f"{scheme}.html")
        viz.export_animation_html(
            exp.robot, trajectories, path, fps=25.0, stride=2, offsets=offsets, scenes=scenes,
            frame_segments=("head", "right_palm", "left_palm"),
            boxes=[viz.AttachedBox(side + "_hand", (0.17, 0.075, 0.025), (0.085, 0.0, 0.0))
                   for side in ("right", "left")],
            spheres=[viz.AttachedSphere("head", 0.09, (-0.06, 0.0, 0.03), color=0xE8C39E)])
        exp.animations[scheme] = (os.path.join("animations", f"{scheme}.html"),
                                  [title for _, title in results])


def _scene(exp: Experiment) -> viz.Scene:
    """Target points, straight segments and the table top, in world coordinates."""
    sc = exp.scenario
    names = list(dict.fromkeys(exp.sequence))
    pts = {n: sc.waypoint(n).position for n in sc.points}
    seq = list(exp.sequence)
    segments = [(sc.waypoint(a).position, sc.waypoint(b).position)
                for a, b in zip(seq[:-1], seq[1:], strict=True)]
    allp = np.array([pts[n] for n in (names if names else pts)] + list(pts.values()))
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    centre = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, sc.placement.height - 0.035])
    size = np.array([hi[0] - lo[0] + 0.3, hi[1] - lo[1] + 0.4, 0.02])
    return viz.Scene(points=pts, segments=segments, boxes=[(centre, size, 0xC8B89A)])
