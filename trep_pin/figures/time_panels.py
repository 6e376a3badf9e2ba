r"""Panels (b)-(e) of a figure: the time series on one shared time axis.

(b) the base deflection :math:`\Delta\xi` [mm or mrad] (its norm for a base
with several coordinates), (c) :math:`\det(J J^T)`, (d) :math:`\det J_{vs}`
(left out when no run has a square :math:`J_{vs}`), (e) the tracking error
:math:`\|p_d - p\|` [mm] on a log scale.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from matplotlib.ticker import MaxNLocator, SymmetricalLogLocator

from ..robot import Robot
from ..trajectory import Trajectory
from .styles import Run
from .units import deflection_unit, det_JJt_unit, det_Jvs_unit, units

__all__ = [
    "TimePanels",
    "draw_series",
    "dress_time_panels",
    "frame_deflection",
    "frame_log",
    "path_end",
    "time_span",
]


class TimePanels(NamedTuple):
    """The axes of the time panels, top to bottom (``jvs`` None when left out)."""

    deflection: object
    det_JJt: object
    det_Jvs: object | None
    error: object

    @property
    def all(self) -> list:
        return [ax for ax in self if ax is not None]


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
    series = [(panels.deflection, defl * 1e3), (panels.det_JJt, tr.det_JJt)]
    if panels.det_Jvs is not None and np.isfinite(tr.det_Jvs).any():
        series.append((panels.det_Jvs, tr.det_Jvs))
    series.append((panels.error, np.maximum(tr.e_track * 1e3, 1e-12)))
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
        if ax is not panels.error:
            ax.tick_params(labelbottom=False)
    panels.error.set_xlabel("time [s]")
    robots = [exp.robot for _, _, exp in runs]
    _dress_deflection(panels.deflection, robots, peaks)
    _dress_singularities(panels, robots)
    ax_err = panels.error
    ax_err.set_yscale("log")
    ax_err.set_ylabel(r"$\|p_d - p\|$ [mm]")
    ax_err.set_title(f"({'e' if panels.det_Jvs is not None else 'd'}) Tracking error", loc="left")
    frame_log(ax_err, [tr.e_track * 1e3 for _, tr, _ in runs])


def _dress_deflection(ax, robots: list[Robot], peaks: list[float]) -> None:
    unit = units({deflection_unit(r) for r in robots})
    symbol = r"\Delta\xi" if all(r.k == 1 for r in robots) else r"\|\Delta\xi\|"
    ax.set_ylabel(f"${symbol}$ [{unit}]")
    ax.axhline(0.0, color="0.5", lw=0.6, zorder=2)
    linear = frame_deflection(ax, peaks)
    what = "" if linear is None else f" (linear within ±{linear:g} {unit}, logarithmic beyond)"
    ax.set_title(f"(b) Base deflection{what}", loc="left")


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


def frame_deflection(ax, peaks: list[float], ratio: float = 20.0) -> float | None:
    """Switch to a symmetric log axis when the runs' peaks differ by more than ``ratio``.

    On a linear axis a run that diverges flattens a run that suppresses the
    vibration into a line at zero.  The symmetric log axis stays linear up to
    the decade of the smallest peak, so that run keeps its shape, and is
    logarithmic beyond.  Returns the end of the linear range, or None for a
    linear axis.
    """
    peaks = [p for p in peaks if p > 0.0]
    if len(peaks) < 2 or max(peaks) < ratio * min(peaks):
        return None
    linear = 10.0 ** math.floor(math.log10(min(peaks)))
    ax.set_yscale("symlog", linthresh=linear, linscale=1.5)
    top = math.ceil(math.log10(max(peaks)) - 1e-9)
    ticks = [linear * 10.0**i for i in range(0, top - int(math.log10(linear)) + 1)]
    ticks = [-t for t in reversed(ticks)] + [0.0] + ticks
    ax.set_yticks(ticks, [f"{t:g}".replace("-", "−") for t in ticks])
    ax.yaxis.set_minor_locator(
        SymmetricalLogLocator(linthresh=linear, base=10.0, subs=range(2, 10))
    )
    return linear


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
