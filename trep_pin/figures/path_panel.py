"""Panel (a) of a figure: the end-tip path in the task plane against the reference.

Equal aspect; a one-axis task shows the tip coordinate against time instead.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.ticker import MaxNLocator

from ..experiment import Experiment
from ..paths import sample_many
from ..task import POSITION_AXES
from ..trajectory import Trajectory
from .styles import REFERENCE, Run

__all__ = [
    "draw_path",
    "dress_path_panel",
    "first_position",
    "frame_path",
    "plane",
    "reference",
]

#: Rows of the reference path drawn per second.
_REFERENCE_RATE = 200.0


def reference(exp: Experiment) -> tuple[np.ndarray, np.ndarray]:
    """Times [s] and task coordinates [m] of the whole planned path."""
    count = max(2, int(math.ceil(exp.duration * _REFERENCE_RATE)) + 1)
    t = np.linspace(0.0, exp.duration, count)
    return t, sample_many(exp.path, t)[0]


def plane(exp: Experiment) -> tuple[str, str] | None:
    """The two position axes of the task the path panel shows (None for fewer than two).

    The plane of an arc, else the two position axes along which the reference
    moves most.  Orientation axes are never drawn as a path.
    """
    axes = exp.robot.task.axes
    position = [i for i, a in enumerate(axes) if a in POSITION_AXES]
    if len(position) < 2:
        return None
    arc_plane = getattr(exp.path, "plane", None)
    if arc_plane is not None and len(arc_plane) == 2 and set(arc_plane) <= set(position):
        return axes[arc_plane[0]], axes[arc_plane[1]]
    _, pd = reference(exp)
    order = np.argsort(-np.ptp(pd[:, position], axis=0), kind="stable")[:2]
    i, j = sorted(position[int(x)] for x in order)
    return axes[i], axes[j]


def first_position(exp: Experiment) -> int:
    """Index of the task's first position axis (0 for a task of orientation axes only)."""
    axes = exp.robot.task.axes
    return next((i for i, a in enumerate(axes) if a in POSITION_AXES), 0)


def draw_path(ax, exp0: Experiment, tr: Trajectory, exp: Experiment, line: dict, first: bool):
    """One run's reference and actual path in the plane of ``exp0`` (the first run's).

    The first run also marks the start; a run that stopped ends in a cross.
    """
    shown = plane(exp0)
    axes = exp.robot.task.axes
    if shown is None:
        t_ref, pd = reference(exp)
        i = first_position(exp)
        ax.plot(t_ref, pd[:, i], **REFERENCE)
        if tr.t.shape[0]:
            ax.plot(tr.t, tr.p[:, i], **line)
        return
    if not all(a in axes for a in shown):
        return  # a task without these axes: nothing to draw in this plane
    i, j = axes.index(shown[0]), axes.index(shown[1])
    _, pd = reference(exp)
    ax.plot(pd[:, i], pd[:, j], **REFERENCE)
    if first:
        ax.plot(pd[0, i], pd[0, j], "o", mfc="white", mec="0.3", ms=6, zorder=5)
        ax.annotate(
            "start",
            (pd[0, i], pd[0, j]),
            xytext=(6, -10),
            textcoords="offset points",
            fontsize=8,
            color="0.3",
        )
    if tr.t.shape[0] == 0:
        return
    ax.plot(tr.p[:, i], tr.p[:, j], **line)
    if not tr.completed:
        ok = np.flatnonzero(np.isfinite(tr.p).all(axis=1))
        if ok.size:
            k = ok[-1]
            ax.plot(tr.p[k, i], tr.p[k, j], "x", color=line["color"], ms=7, mew=1.8, zorder=4)


def frame_path(ax, runs: Sequence[Run], shown: tuple[str, str]) -> None:
    """Limits around the references, widened for the actual paths up to a point.

    A run that diverges can throw the tip far away; the panel then stays on
    the reference (with at most its own size of margin) instead of shrinking
    it to a dot.
    """
    ref, actual = [], []
    for _, tr, exp in runs:
        axes = exp.robot.task.axes
        if not all(a in axes for a in shown):
            continue
        cols = [axes.index(a) for a in shown]
        ref.append(reference(exp)[1][:, cols])
        p = tr.p[:, cols]
        actual.append(p[np.isfinite(p).all(axis=1)])
    if not ref:
        return
    ref = np.vstack(ref)
    lo, hi = ref.min(axis=0), ref.max(axis=0)
    size = np.maximum(hi - lo, 1e-3)
    pts = np.vstack([ref, *actual])
    lo = np.maximum(pts.min(axis=0), lo - size)
    hi = np.minimum(pts.max(axis=0), hi + size)
    pad = 0.08 * np.max(hi - lo)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)


def dress_path_panel(ax, runs: Sequence[Run]) -> None:
    """Labels, title, limits and ticks of the path panel, in the first run's plane."""
    exp0 = runs[0][2]
    shown = plane(exp0)
    if shown is None:
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"{exp0.robot.task.axes[first_position(exp0)]} [m]")
        ax.set_title("(a) End-tip position", loc="left")
    else:
        ax.set_aspect("equal", adjustable="box")
        ax.set_anchor("N")
        ax.set_xlabel(f"{shown[0]} [m]")
        ax.set_ylabel(f"{shown[1]} [m]")
        ax.set_title("(a) End-tip path", loc="left")
        frame_path(ax, runs, shown)
        ax.xaxis.set_major_locator(MaxNLocator(nbins=5, steps=[1, 2, 2.5, 5, 10]))
        ax.yaxis.set_major_locator(MaxNLocator(nbins=6, steps=[1, 2, 2.5, 5, 10]))
    ax.grid(True, lw=0.4, alpha=0.5)
