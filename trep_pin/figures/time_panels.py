r"""Panels (b)-(e) of a figure: the time series on one shared time axis.

(b) the base deflection :math:`\Delta\xi` [mm or mrad] (its norm for a base
with several coordinates), (c) :math:`\det(J J^T)`, (d) :math:`\det J_{vs}`
(left out when no run has a square :math:`J_{vs}`), (e) the position error
:math:`\|e_p\| = \|p_d - p\|` [mm] and, when a run's task has orientation axes,
(f) the orientation error :math:`\|e_o\|` [mrad], both on a log scale.  The
deflection is linear, or its magnitude on a log axis where the runs' peaks
differ by more than 20× (:func:`deflection_is_log`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from matplotlib.ticker import MaxNLocator

from ..robot import Robot
from ..trajectory import Trajectory
from .styles import Run
from .units import deflection_unit, det_JJt_unit, det_Jvs_unit, units

__all__ = [
    "TimePanels",
    "draw_series",
    "dress_time_panels",
    "deflection_is_log",
    "frame_log",
    "path_end",
    "time_span",
]


class TimePanels(NamedTuple):
    r"""The axes of the time panels, top to bottom (``det_Jvs``, ``orientation`` None when
    left out), whether the deflection is drawn as :math:`|\Delta\xi|` on a log axis, and
    whether as a magnitude (``magnitude``: a base of several coordinates among the runs,
    whose axis is :math:`\|\Delta\xi\|`, so a one-coordinate base's is drawn unsigned)."""

    deflection: object
    det_JJt: object
    det_Jvs: object | None
    error: object
    orientation: object | None = None
    log_deflection: bool = False
    magnitude: bool = False

    @property
    def all(self) -> list:
        return [ax for ax in self[:5] if ax is not None]

    @property
    def last(self):
        """The bottom panel, which carries the time labels."""
        return self.all[-1]


def deflection_is_log(runs: Sequence[Run], ratio: float = 20.0) -> bool:
    r"""The runs' peaks of :math:`|\Delta\xi|` differ by more than ``ratio``.

    On a linear axis a run that diverges flattens a run that suppresses the
    vibration into a line at zero; the deflection is then drawn as
    :math:`|\Delta\xi|` on a log axis, clearly labelled, where every run keeps
    its shape and its size.
    """
    peaks = []
    for _, tr, _ in runs:
        d = np.abs(deflection(tr))
        d = d[np.isfinite(d)]
        if d.size and d.max() > 0.0:
            peaks.append(float(d.max()))
    return len(peaks) >= 2 and max(peaks) > ratio * min(peaks)


def deflection(tr: Trajectory) -> np.ndarray:
    r""":math:`\Delta\xi` of a one-coordinate base, else :math:`\|\Delta\xi\|` [m or rad]."""
    return tr.dxi[:, 0] if tr.robot.k == 1 else np.linalg.norm(tr.dxi, axis=1)


def draw_series(panels: TimePanels, tr: Trajectory, line: dict, stopped: bool) -> float | None:
    r"""One run's lines in the time panels, ending in a cross if it stopped.

    Returns:
        The run's peak :math:`|\Delta\xi|` as plotted [mm or mrad], None without finite data.
    """
    t = tr.t
    defl = deflection(tr)
    finite = np.abs(defl[np.isfinite(defl)])
    peak = float(finite.max()) * 1e3 if finite.size else None
    if panels.log_deflection:
        shown = np.maximum(np.abs(defl) * 1e3, 1e-12)
    else:  # signed where every base has one coordinate, else each run's magnitude
        shown = (np.abs(defl) if panels.magnitude else defl) * 1e3
    series = [(panels.deflection, shown), (panels.det_JJt, tr.det_JJt)]
    if panels.det_Jvs is not None and np.isfinite(tr.det_Jvs).any():
        series.append((panels.det_Jvs, tr.det_Jvs))
    series.append((panels.error, np.maximum(tr.e_track * 1e3, 1e-12)))
    if panels.orientation is not None and tr.robot.task.orientation_axes:
        series.append((panels.orientation, np.maximum(tr.e_rot * 1e3, 1e-12)))
    for ax, y in series:
        ax.plot(t, y, **line)
        if stopped:
            last = np.flatnonzero(np.isfinite(y))
            if last.size:
                j = last[-1]
                ax.plot(t[j], y[j], "x", color=line["color"], ms=7, mew=1.8, zorder=4)
    return peak


def time_span(runs: Sequence[Run]) -> float:
    """End of the shared time axis [s]: the longest planned or recorded run."""
    return max(max(exp.duration, tr.t[-1] if tr.t.shape[0] else 0.0) for _, tr, exp in runs)


def path_end(runs: Sequence[Run], t_max: float) -> float | None:
    """The end of the runs' common path [s] when it comes before ``t_max``, else None."""
    ends = {round(float(exp.path.duration), 9) for _, _, exp in runs}
    end = ends.pop() if len(ends) == 1 else None
    if end is not None and not end < t_max:
        return None
    return end


def dress_time_panels(
    panels: TimePanels, runs: Sequence[Run], peaks: list[float], end: float | None
) -> None:
    """Grids, the shared time axis, the end of the path, and each panel's labels and scale."""
    t_max = time_span(runs)
    for ax in panels.all:
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.set_xlim(0.0, t_max)
        if end is not None:
            ax.axvline(end, color="0.45", lw=0.8, ls=(0, (1, 2)), zorder=2)
        if ax is not panels.last:
            ax.tick_params(labelbottom=False)
    panels.last.set_xlabel("time [s]")
    robots = [exp.robot for _, _, exp in runs]
    _dress_deflection(panels, robots, peaks)
    _dress_singularities(panels, robots)
    letters = iter("cdefg"[1 if panels.det_Jvs is None else 2 :])
    errors = [
        (panels.error, r"$\|e_p\|$ [mm]", "Position error", [tr.e_track * 1e3 for _, tr, _ in runs]),
        (panels.orientation, r"$\|e_o\|$ [mrad]", "Orientation error",
         [tr.e_rot * 1e3 for _, tr, _ in runs if tr.robot.task.orientation_axes]),
    ]  # fmt: skip
    for ax, label, title, values in errors:
        if ax is None:
            continue
        ax.set_yscale("log")
        ax.set_ylabel(label)
        ax.set_title(f"({next(letters)}) {title}", loc="left")
        frame_log(ax, values)


def _dress_deflection(panels: TimePanels, robots: list[Robot], peaks: list[float]) -> None:
    ax = panels.deflection
    unit = units({deflection_unit(r) for r in robots})
    symbol = r"\Delta\xi" if all(r.k == 1 for r in robots) else r"\|\Delta\xi\|"
    if not panels.log_deflection:
        ax.set_ylabel(f"${symbol}$ [{unit}]")
        ax.axhline(0.0, color="0.5", lw=0.6, zorder=2)
        ax.set_title("(b) Base deflection", loc="left")
        return
    symbol = r"|\Delta\xi|" if all(r.k == 1 for r in robots) else symbol
    ax.set_yscale("log")
    ax.set_ylabel(f"${symbol}$ [{unit}], log")
    shown = [p for p in peaks if p > 0.0]  # two at least (deflection_is_log)
    top = 10.0 ** math.ceil(math.log10(max(shown)) + 0.05)
    ax.set_ylim(10.0 ** math.floor(math.log10(min(shown))) / 100.0, top)
    title = "(b) Base deflection, magnitude on a log axis (peaks differ > 20×)"
    if len(shown) < len(peaks):
        title += "\n     a run without deflection (0) is not on it"
    ax.set_title(title, loc="left")


def _dress_singularities(panels: TimePanels, robots: list[Robot]) -> None:
    ax_jjt, ax_jvs = panels.det_JJt, panels.det_Jvs
    unit = units({det_JJt_unit(r) for r in robots})
    ax_jjt.set_ylabel(r"$\det(J J^{\mathsf{T}})$" + (f" [{unit}]" if unit else ""))
    ax_jjt.set_title("(c) Kinematic singularity", loc="left")
    _sci(ax_jjt)
    ax_jjt.set_ylim(bottom=0.0)
    if ax_jvs is not None:
        unit = units({det_Jvs_unit(r) for r in robots if r.n == r.m + r.k})
        ax_jvs.set_ylabel(r"$\det J_{vs}$" + (f" [{unit}]" if unit else ""))
        ax_jvs.set_title("(d) Algorithmic singularity", loc="left")
        ax_jvs.axhline(0.0, color="0.5", lw=0.6, zorder=2)
        _sci(ax_jvs)


def _sci(ax) -> None:
    ax.yaxis.set_major_locator(MaxNLocator(nbins=5, steps=[1, 2, 2.5, 5, 10]))
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3), useMathText=True)


def frame_log(ax, values: list[np.ndarray]) -> None:
    """Log-axis limits: the largest error, down to four decades below it.

    The error starts at zero (the path starts on the tip); the axis does not
    follow it down to the round-off.
    """
    finite = [v[np.isfinite(v) & (v > 0)] for v in values]
    finite = [v for v in finite if v.size]
    if not finite:
        return
    top = max(float(v.max()) for v in finite)
    floor = min(float(np.percentile(v, 5)) for v in finite)
    bottom = max(floor, top * 1e-4)
    ax.set_ylim(10 ** math.floor(math.log10(bottom)), 10 ** math.ceil(math.log10(top) + 0.05))
