"""The play-back study's PNG figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import hqp
import hqp.human

from .capture import trial_name
from .run import CASES, LAB_ANGLES, ReachAnalysis, TrialPlayback, _side_joint


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure_residuals(trials: dict[str, TrialPlayback], path: Path) -> None:
    """Per-segment orientation residual [deg] over each trial."""
    plt = _plt()
    fig, axes = plt.subplots(len(trials), 1, figsize=(8, 2.6 * len(trials)), squeeze=False)
    for ax, (code, tp) in zip(axes[:, 0], trials.items(), strict=True):
        t = tp.playback.time
        for seg in tp.playback.segments:
            ax.plot(t, np.degrees(tp.playback.residual[seg]), label=seg)
        ax.axvspan(tp.onset / tp.orientations.rate, tp.offset / tp.orientations.rate,
                   color="0.9", zorder=0)
        ax.set_title(f"{code} ({trial_name(code)}): residual orientation error")
        ax.set_ylabel("deg")
    axes[-1, 0].set_xlabel("time [s] (shaded: first movement)")
    axes[0, 0].legend(ncol=4, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_angles(robot: hqp.Robot, trials: dict[str, TrialPlayback], path: Path) -> None:
    """Played-back elbow flexion and pronation (referred to the static trial) vs the lab's."""
    plt = _plt()
    fig, axes = plt.subplots(len(trials), 2, figsize=(11, 2.8 * len(trials)), squeeze=False)
    for row, (code, tp) in enumerate(trials.items()):
        frames = tp.lab_frames
        for col, (name, (joint, column)) in enumerate(LAB_ANGLES.items()):
            ax = axes[row, col]
            j = robot.joint_index_v(_side_joint(joint, tp.side))
            ours = np.degrees(tp.playback.q[frames, j] - tp.static_q[j])
            t = np.arange(len(ours)) / tp.orientations.rate
            cmp = tp.comparison[name]
            ax.plot(t, ours, label="played back − static")
            ax.plot(t, tp.lab[column][: len(ours)], "--", label=f"lab: {column}")
            ax.set_title(f"{code} {name}: r = {cmp.correlation:.3f}, RMS {cmp.rms:.1f}° "
                         f"(static-referred {cmp.rms_static:.1f}°)", fontsize=9)
            ax.set_ylabel("deg")
            ax.legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("time from onset [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_paths(trials: dict[str, TrialPlayback], reaches: dict[str, ReachAnalysis],
                 path: Path) -> None:
    """First-movement hand paths: fingertip marker, played-back palm, simulated palm."""
    plt = _plt()
    fig, axes = plt.subplots(len(reaches), 2, figsize=(10, 3.6 * len(reaches)), squeeze=False)
    for row, (code, ra) in enumerate(reaches.items()):
        a, b = ra.window
        paths = {"fingertip (RFTP)": trials[code].fingertip[a:b + 1],
                 "played-back palm": ra.captured[2].hand_position}
        for case, sim in ra.simulated.items():
            paths[f"simulated, case {case}"] = sim.hand_position[sim.rows(0)]
        for col, (i, j, label) in enumerate(((0, 1, "top view: y"), (0, 2, "side view: z"))):
            ax = axes[row, col]
            for name, p in paths.items():
                rel = p - p[0]
                ax.plot(rel[:, i], rel[:, j], label=name)
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_xlabel("x forward from start [m]")
            ax.set_ylabel(f"{label.split(': ')[1]} [m]")
            ax.set_title(f"{code} first movement, {label.split(':')[0]}", fontsize=9)
        axes[row, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_global_sv(reaches: dict[str, ReachAnalysis], path: Path) -> None:
    """The 9 global singular values, played-back capture vs simulation (case 2)."""
    plt = _plt()
    fig, axes = plt.subplots(len(reaches), 2, figsize=(11, 2.8 * len(reaches)), squeeze=False,
                             sharey=True)
    for row, (code, ra) in enumerate(reaches.items()):
        sim = ra.simulated[2]
        series = {"played-back capture": ra.captured[2].global_singular_values,
                  "simulation": sim.global_singular_values[sim.rows(0)]}
        for col, (name, sv) in enumerate(series.items()):
            ax = axes[row, col]
            ax.plot(np.linspace(0, 1, len(sv)), sv)
            ax.set_title(f"{code}: {name}, 9 global singular values", fontsize=9)
        axes[row, 0].set_ylabel("σ")
    for ax in axes[-1]:
        ax.set_xlabel("normalised time")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_level_sv(reaches: dict[str, ReachAnalysis], path: Path) -> None:
    """Translation and orientation level singular values, cases 2 and 3, capture vs sim."""
    plt = _plt()
    panels = [("translation", 2), ("translation", 3), ("orientation", 2), ("orientation", 3)]
    fig, axes = plt.subplots(len(reaches), 4, figsize=(15, 2.8 * len(reaches)), squeeze=False)
    for row, (code, ra) in enumerate(reaches.items()):
        for col, (task, case) in enumerate(panels):
            ax = axes[row, col]
            cap, sim = ra.captured[case], ra.simulated[case]
            i = CASES[case].index(task)
            c = cap.level_singular_values[:, i, :3]
            s = sim.level_singular_values[sim.rows(0), i, :3]
            for p in range(3):
                line, = ax.plot(np.linspace(0, 1, len(c)), c[:, p])
                ax.plot(np.linspace(0, 1, len(s)), s[:, p], "--", color=line.get_color())
            ax.set_title(f"{code}: {task}, case {case} (— capture, -- sim)", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
