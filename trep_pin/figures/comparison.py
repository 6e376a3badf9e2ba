r"""The figure of runs side by side: the end-tip path and the time series of Figs. 6 and 7.

:func:`plot_runs` draws several runs, one line per run; :func:`plot_run`
one run the same way.  Panel (a) is :mod:`~trep_pin.figures.path_panel`,
panels (b)-(e) :mod:`~trep_pin.figures.time_panels`.
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..experiment import Experiment
from ..trajectory import Trajectory
from .path_panel import draw_path, dress_path_panel
from .styles import REFERENCE, Run, run_style
from .time_panels import (
    TimePanels,
    deflection_is_log,
    draw_series,
    dress_time_panels,
    path_end,
    time_span,
)

__all__ = ["comparison_figure", "plot_run", "plot_runs"]

_DPI = 150
#: Space kept under the legend, and above it for the path panel with its titles [in].
_MARGIN, _PATH_PANEL = 0.1, 5.0


def plot_runs(path_png: Path | str, runs: Sequence[Run], title: str = "", note: str = "") -> None:
    """Write the Figs. 6/7-style comparison of several runs as a PNG.

    Args:
        path_png: Output file; its folder must exist.
        runs: ``(label, trajectory, experiment)`` per run; the label goes in
            the legend (:func:`trep_pin.outputs.figure_label` adds a run's
            warnings to it).
        title: Figure title (none if empty).
        note: A last line of the legend, e.g. whether the runs' convergence was
            checked (:func:`trep_pin.outputs.convergence_note`); none if empty.
    """
    fig = comparison_figure(runs, title, note)
    fig.savefig(path_png, dpi=_DPI)


def plot_run(
    path_png: Path | str,
    name: str,
    tr: Trajectory,
    exp: Experiment,
    warnings: Sequence[str] = (),
    note: str = "",
) -> None:
    """Write the figure of one run (a Fig. 6 or Fig. 7 equivalent) as a PNG, titled with
    how the run ended and, for a run that completed with ``warnings`` (their codes), that it
    is not a clean result; ``note`` as in :func:`plot_runs`."""
    fig = comparison_figure([(name, tr, exp)], f"{name}: {_status(tr, warnings)}", note)
    fig.savefig(path_png, dpi=_DPI)


def comparison_figure(runs: Sequence[Run], title: str = "", note: str = "") -> Figure:
    """The figure of :func:`plot_runs`, to save or to add to.

    Raises:
        ValueError: ``runs`` is empty.
    """
    if not runs:
        raise ValueError("comparison_figure: no runs to draw")
    show_jvs = any(np.isfinite(tr.det_Jvs).any() for _, tr, _ in runs)
    show_rot = any(tr.robot.task.orientation_axes for _, tr, _ in runs)
    magnitude = any(tr.robot.k > 1 for _, tr, _ in runs)
    fig, ax_path, panels = _layout(show_jvs, show_rot, deflection_is_log(runs), magnitude)

    handles = [Line2D([], [], **REFERENCE, label="reference")]
    peaks = []
    for i, (label, tr, exp) in enumerate(runs):
        line = dict(run_style(i), linewidth=1.3, zorder=3)
        stopped = not tr.completed and tr.t.shape[0] > 0
        text = label if tr.completed else f"{label} ({_stopped(tr)})"
        handles.append(Line2D([], [], **line, label=_wrapped(text)))
        draw_path(ax_path, runs[0][2], tr, exp, line, first=i == 0)
        if tr.t.shape[0] == 0:
            continue
        peak = draw_series(panels, tr, line, stopped)
        if peak is not None:
            peaks.append(peak)

    dress_path_panel(ax_path, runs)
    end = path_end(runs, time_span(runs))
    dress_time_panels(panels, runs, peaks, end)
    legend = _legend(ax_path, handles, runs, end, note)
    if title:
        fig.suptitle(title, fontsize=12)
    _fit_legend(fig, legend)
    return fig


def _fit_legend(fig: Figure, legend) -> None:
    """Make the figure taller where the legend under the path panel (the runs' labels, their
    warnings, the note) would squeeze the path panel or run past the figure's lower edge."""
    fig.draw_without_rendering()  # the layout, to measure the legend: no pixels drawn
    box = legend.get_window_extent()
    width, height = fig.get_size_inches()
    needed = max(box.height / fig.dpi + _PATH_PANEL, height + _MARGIN - box.y0 / fig.dpi)
    if needed > height:
        fig.set_size_inches(width, needed)


def _layout(jvs: bool, rot: bool, log: bool, magnitude: bool) -> tuple[Figure, object, TimePanels]:
    """The path panel on the left, the time panels stacked on the right, shared x."""
    n_time = 3 + jvs + rot
    fig = Figure(figsize=(11.0, 1.75 * n_time + 0.9), layout="constrained")
    FigureCanvasAgg(fig)
    left, right = fig.subfigures(1, 2, width_ratios=[1.0, 1.45], wspace=0.02)
    ax_path = left.add_subplot(1, 1, 1)
    heights = [1.35] + [1.0] * (n_time - 1)
    grid = right.add_gridspec(n_time, 1, height_ratios=heights)
    axes = [right.add_subplot(grid[0])]
    axes += [right.add_subplot(grid[i], sharex=axes[0]) for i in range(1, n_time)]
    ax_jvs = axes[2] if jvs else None
    ax_err = axes[2 + jvs]
    panels = TimePanels(axes[0], axes[1], ax_jvs, ax_err, axes[-1] if rot else None, log, magnitude)
    return fig, ax_path, panels


def _legend(ax_path, handles: list, runs: Sequence[Run], end: float | None, note: str):
    """The runs, the reference, the end of the path, the stop cross and the note, under the
    path panel."""
    if end is not None:
        handles.append(
            Line2D([], [], color="0.45", lw=0.8, ls=(0, (1, 2)), label=f"end of path ({end:g} s)")
        )
    if any(not tr.completed and tr.t.shape[0] for _, tr, _ in runs):
        handles.append(
            Line2D([], [], color="0.2", marker="x", ls="none", ms=7, mew=1.8, label="run stopped")
        )
    if note:
        handles.append(Line2D([], [], ls="none", label=_wrapped(note)))
    return ax_path.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.17),
        frameon=False,
        fontsize=9,
        handlelength=3.2,
        borderaxespad=0.0,
    )


#: Characters of a line of the legend under the path panel (fontsize 9).
_LEGEND_WIDTH = 46


def _wrapped(text: str) -> str:
    """``text`` with each of its lines broken at spaces to :data:`_LEGEND_WIDTH` characters
    at most, so that the legend stays as wide as the path panel."""
    return "\n".join(
        textwrap.fill(line, _LEGEND_WIDTH, break_on_hyphens=False, subsequent_indent=" ") or line
        for line in text.split("\n")
    )


def _status(tr: Trajectory, warnings: Sequence[str] = ()) -> str:
    if tr.completed:
        codes = ", ".join(dict.fromkeys(warnings))
        return f"completed, not clean ({codes})" if codes else "completed"
    return _stopped(tr)


def _stopped(tr: Trajectory) -> str:
    """How and when a run that did not complete stopped: ``diverged at 6.08 s``, ``failed
    at 0.039 s``, ``interrupted ...``, ``failed before its first step``."""
    if not tr.t.shape[0]:
        return f"{tr.status} before its first step"
    return f"{tr.status} at {tr.t[-1]:.3g} s"
