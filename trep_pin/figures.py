r"""Figures of runs: the end-tip path and the time series of the paper's Figs. 6 and 7.

:func:`plot_runs` puts several runs side by side, one line per run;
:func:`plot_run` draws one run the same way.  The panels:

(a) the end-tip path in the task plane against the reference (equal aspect;
    a one-axis task shows the tip coordinate against time instead),
(b) the base deflection :math:`\Delta\xi` [mm or mrad] (its norm for a base
    with several coordinates),
(c) :math:`\det(J J^T)`, zero at kinematic singularities,
(d) :math:`\det J_{vs}` (eq. 8), zero at algorithmic singularities; left
    out when no run has a square :math:`J_{vs}`,
(e) the tracking error :math:`\|p_d - p\|` [mm], on a log scale.

The time panels share one time axis.  Each run has a colour and a line style
(:data:`STYLES`), so that the lines stay apart in greyscale print too; a run
that stopped early (diverged or interrupted) ends in a cross and says so in
the legend.

The figures are drawn on a :class:`matplotlib.figure.Figure` with the Agg
canvas, without ``pyplot``: no display is needed and no global matplotlib
state is touched.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator, SymmetricalLogLocator

from .experiment import Experiment
from .outputs import milli
from .paths import sample_many
from .robot import Robot
from .task import POSITION_AXES
from .trajectory import Trajectory

__all__ = [
    "STYLES",
    "comparison_figure",
    "deflection_unit",
    "plot_run",
    "plot_runs",
    "run_style",
    "units",
]

#: (colour, line style) of the runs, in order: Okabe-Ito colours of different
#: lightness, each with its own dash pattern.
STYLES: tuple[tuple[str, object], ...] = (
    ("#000000", "-"),
    ("#D55E00", (0, (6, 2))),
    ("#0072B2", (0, (6, 1.5, 1.5, 1.5))),
    ("#009E73", (0, (1.5, 1.2))),
    ("#CC79A7", (0, (9, 2, 1.5, 2, 1.5, 2))),
    ("#E69F00", (0, (3, 1.5))),
    ("#56B4E9", (0, (9, 3))),
    ("#7F7F7F", (0, (2, 1, 2, 1, 6, 1))),
)
_REFERENCE = dict(color="0.78", linewidth=4.5, solid_capstyle="round", zorder=1)
_DPI = 150
#: Rows of the reference path drawn per second.
_REFERENCE_RATE = 200.0

#: One run: (label, trajectory, experiment).
Run = tuple[str, Trajectory, Experiment]


def run_style(index: int) -> dict:
    """Colour and line style of the ``index``-th run (matplotlib keywords)."""
    color, dashes = STYLES[index % len(STYLES)]
    return {"color": color, "linestyle": dashes}


def plot_runs(path_png: Path | str, runs: Sequence[Run], title: str = "") -> None:
    """Write the Figs. 6/7-style comparison of several runs as a PNG.

    Args:
        path_png: Output file; its folder must exist.
        runs: ``(label, trajectory, experiment)`` per run; the label goes in
            the legend.
        title: Figure title (none if empty).
    """
    fig = comparison_figure(runs, title)
    fig.savefig(path_png, dpi=_DPI)


def plot_run(path_png: Path | str, name: str, tr: Trajectory, exp: Experiment) -> None:
    """Write the figure of one run (a Fig. 6 or Fig. 7 equivalent) as a PNG."""
    fig = comparison_figure([(name, tr, exp)], f"{name}: {_status(tr)}")
    fig.savefig(path_png, dpi=_DPI)


def comparison_figure(runs: Sequence[Run], title: str = "") -> Figure:
    """The figure of :func:`plot_runs`, to save or to add to.

    Raises:
        ValueError: ``runs`` is empty.
    """
    if not runs:
        raise ValueError("comparison_figure: no runs to draw")
    robots = [exp.robot for _, _, exp in runs]
    show_jvs = any(np.isfinite(tr.det_Jvs).any() for _, tr, _ in runs)
    n_time = 4 if show_jvs else 3

    fig = Figure(figsize=(11.0, 1.75 * n_time + 0.9), layout="constrained")
    FigureCanvasAgg(fig)
    left, right = fig.subfigures(1, 2, width_ratios=[1.0, 1.45], wspace=0.02)
    ax_path = left.add_subplot(1, 1, 1)
    heights = [1.35] + [1.0] * (n_time - 1)
    grid = right.add_gridspec(n_time, 1, height_ratios=heights)
    axes = [right.add_subplot(grid[0])]
    axes += [right.add_subplot(grid[i], sharex=axes[0]) for i in range(1, n_time)]
    ax_defl, ax_jjt = axes[0], axes[1]
    ax_jvs = axes[2] if show_jvs else None
    ax_err = axes[-1]

    handles = [Line2D([], [], **_REFERENCE, label="reference")]
    peaks = []
    for i, (label, tr, exp) in enumerate(runs):
        style = run_style(i)
        line = dict(style, linewidth=1.3, zorder=3)
        stopped = not tr.completed and tr.t.shape[0] > 0
        text = label if not stopped else f"{label} ({_stopped(tr)})"
        handles.append(Line2D([], [], **line, label=text))
        _draw_path(ax_path, runs[0][2], tr, exp, line, first=i == 0)
        t = tr.t
        if t.shape[0] == 0:
            continue
        defl = tr.dxi[:, 0] if tr.robot.k == 1 else np.linalg.norm(tr.dxi, axis=1)
        finite = np.abs(defl[np.isfinite(defl)])
        if finite.size:
            peaks.append(float(finite.max()) * 1e3)
        series = [(ax_defl, defl * 1e3), (ax_jjt, tr.det_JJt)]
        if ax_jvs is not None and np.isfinite(tr.det_Jvs).any():
            series.append((ax_jvs, tr.det_Jvs))
        series.append((ax_err, np.maximum(tr.e_track * 1e3, 1e-12)))
        for ax, y in series:
            ax.plot(t, y, **line)
            if stopped:
                last = np.flatnonzero(np.isfinite(y))
                if last.size:
                    j = last[-1]
                    ax.plot(t[j], y[j], "x", color=style["color"], ms=7, mew=1.8, zorder=4)

    # ---- the path panel
    plane = _plane(runs[0][2])
    if plane is None:
        ax_path.set_xlabel("time [s]")
        ax_path.set_ylabel(f"{robots[0].task.axes[0]} [m]")
        ax_path.set_title("(a) End-tip position", loc="left")
    else:
        ax_path.set_aspect("equal", adjustable="box")
        ax_path.set_anchor("N")
        ax_path.set_xlabel(f"{plane[0]} [m]")
        ax_path.set_ylabel(f"{plane[1]} [m]")
        ax_path.set_title("(a) End-tip path", loc="left")
        _frame_path(ax_path, runs, plane)
        ax_path.xaxis.set_major_locator(MaxNLocator(nbins=5, steps=[1, 2, 2.5, 5, 10]))
        ax_path.yaxis.set_major_locator(MaxNLocator(nbins=6, steps=[1, 2, 2.5, 5, 10]))
    ax_path.grid(True, lw=0.4, alpha=0.5)

    # ---- the time panels
    t_max = max(max(exp.duration, tr.t[-1] if tr.t.shape[0] else 0.0) for _, tr, exp in runs)
    ends = {round(float(exp.path.duration), 9) for _, _, exp in runs}
    path_end = ends.pop() if len(ends) == 1 else None
    if path_end is not None and not path_end < t_max:
        path_end = None
    for ax in axes:
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.set_xlim(0.0, t_max)
        if path_end is not None:
            ax.axvline(path_end, color="0.45", lw=0.8, ls=(0, (1, 2)), zorder=2)
        if ax is not ax_err:
            ax.tick_params(labelbottom=False)
    ax_err.set_xlabel("time [s]")

    unit = units({deflection_unit(r) for r in robots})
    symbol = r"\Delta\xi" if all(r.k == 1 for r in robots) else r"\|\Delta\xi\|"
    ax_defl.set_ylabel(f"${symbol}$ [{unit}]")
    ax_defl.axhline(0.0, color="0.5", lw=0.6, zorder=2)
    linear = _frame_deflection(ax_defl, peaks)
    what = "" if linear is None else f" (linear within ±{linear:g} {unit}, logarithmic beyond)"
    ax_defl.set_title(f"(b) Base deflection{what}", loc="left")

    unit = units({_det_JJt_unit(r) for r in robots})
    ax_jjt.set_ylabel(r"$\det(J J^{\mathsf{T}})$" + (f" [{unit}]" if unit else ""))
    ax_jjt.set_title("(c) Kinematic singularity", loc="left")
    _sci(ax_jjt)
    ax_jjt.set_ylim(bottom=0.0)

    if ax_jvs is not None:
        unit = units({_det_Jvs_unit(r) for r in robots if r.n == r.m + r.k})
        ax_jvs.set_ylabel(r"$\det J_{vs}$" + (f" [{unit}]" if unit else ""))
        ax_jvs.set_title("(d) Algorithmic singularity", loc="left")
        ax_jvs.axhline(0.0, color="0.5", lw=0.6, zorder=2)
        _sci(ax_jvs)

    ax_err.set_yscale("log")
    ax_err.set_ylabel(r"$\|p_d - p\|$ [mm]")
    ax_err.set_title(f"({'e' if ax_jvs is not None else 'd'}) Tracking error", loc="left")
    _frame_log(ax_err, [tr.e_track * 1e3 for _, tr, _ in runs])

    if path_end is not None:
        handles.append(
            Line2D(
                [], [], color="0.45", lw=0.8, ls=(0, (1, 2)), label=f"end of path ({path_end:g} s)"
            )
        )
    if any(not tr.completed and tr.t.shape[0] for _, tr, _ in runs):
        handles.append(
            Line2D([], [], color="0.2", marker="x", ls="none", ms=7, mew=1.8, label="run stopped")
        )
    ax_path.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.17),
        frameon=False,
        fontsize=9,
        handlelength=3.2,
        borderaxespad=0.0,
    )
    if title:
        fig.suptitle(title, fontsize=12)
    return fig


# ------------------------------------------------------------ path panel
def _reference(exp: Experiment) -> tuple[np.ndarray, np.ndarray]:
    """Times [s] and task coordinates [m] of the whole planned path."""
    count = max(2, int(math.ceil(exp.duration * _REFERENCE_RATE)) + 1)
    t = np.linspace(0.0, exp.duration, count)
    return t, sample_many(exp.path, t)[0]


def _plane(exp: Experiment) -> tuple[str, str] | None:
    """The two task axes the path panel shows (None for a one-axis task).

    The plane of an arc, else the two axes along which the reference moves
    most.
    """
    axes = exp.robot.task.axes
    if len(axes) < 2:
        return None
    plane = getattr(exp.path, "plane", None)
    if plane is not None and len(plane) == 2:
        return axes[plane[0]], axes[plane[1]]
    _, pd = _reference(exp)
    order = np.argsort(-np.ptp(pd, axis=0), kind="stable")[:2]
    i, j = sorted(int(x) for x in order)
    return axes[i], axes[j]


def _draw_path(ax, exp0: Experiment, tr: Trajectory, exp: Experiment, line: dict, first: bool):
    plane = _plane(exp0)
    axes = exp.robot.task.axes
    if plane is None:
        t_ref, pd = _reference(exp)
        ax.plot(t_ref, pd[:, 0], **_REFERENCE)
        if tr.t.shape[0]:
            ax.plot(tr.t, tr.p[:, 0], **line)
        return
    if not all(a in axes for a in plane):
        return  # a task without these axes: nothing to draw in this plane
    i, j = axes.index(plane[0]), axes.index(plane[1])
    _, pd = _reference(exp)
    ax.plot(pd[:, i], pd[:, j], **_REFERENCE)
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


def _frame_path(ax, runs: Sequence[Run], plane: tuple[str, str]) -> None:
    """Limits around the references, widened for the actual paths up to a point.

    A run that diverges can throw the tip far away; the panel then stays on
    the reference (with at most its own size of margin) instead of shrinking
    it to a dot.
    """
    ref, actual = [], []
    for _, tr, exp in runs:
        axes = exp.robot.task.axes
        if not all(a in axes for a in plane):
            continue
        cols = [axes.index(a) for a in plane]
        ref.append(_reference(exp)[1][:, cols])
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


# ------------------------------------------------------------ time panels
def _sci(ax) -> None:
    ax.yaxis.set_major_locator(MaxNLocator(nbins=5, steps=[1, 2, 2.5, 5, 10]))
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3), useMathText=True)


def _frame_deflection(ax, peaks: list[float], ratio: float = 20.0) -> float | None:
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


def _frame_log(ax, values: list[np.ndarray]) -> None:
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


# ------------------------------------------------------------------ units
_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


def _power(base: str, exponent: int) -> str:
    if exponent == 0:
        return ""
    return base if exponent == 1 else base + str(exponent).translate(_SUPERSCRIPT)


def deflection_unit(robot: Robot) -> str:
    r"""Unit of the base deflection :math:`\Delta\xi` as plotted (scaled by 1e3).

    ``mm`` for a prismatic base, ``mrad`` for a revolute one, ``mm, mrad`` for both.
    """
    return milli(robot.deflection_unit)


def _row_metres(robot: Robot) -> list[int]:
    """Length exponent of each task row: 1 for a position axis [m], 0 for an orientation axis."""
    return [1 if a in POSITION_AXES else 0 for a in robot.task.axes]


def _det_JJt_unit(robot: Robot) -> str:
    r"""Unit of :math:`\det(J J^T)`.

    An entry of :math:`J` is (task row unit) / (joint unit): m or 1 per rad
    for a revolute joint, 1 or 1/m per metre for a prismatic one.
    :math:`J J^T` has one unit per entry only if the arm joints are all of
    one kind: m^(2 p) for revolute joints (``p`` position axes),
    m^(-2 o) for prismatic ones (``o`` orientation axes); mixed: no unit.
    """
    kinds = {robot.is_prismatic(j) for j in robot.arm_joints}
    rows = _row_metres(robot)
    if kinds == {False}:
        return _power("m", 2 * sum(rows))
    if kinds == {True}:
        return _power("m", -2 * rows.count(0)) or "-"
    return ""


def _det_Jvs_unit(robot: Robot) -> str:
    r"""Unit of :math:`\det J_{vs}`, :math:`J_{vs} = [J; H_{bm}]`.

    Length exponents, rows plus columns: a position row of :math:`J` 1, an
    orientation row 0; a row of :math:`H_{bm}` kg m for a prismatic base
    coordinate, kg m^2 for a revolute one; a revolute arm column 0 (per
    rad), a prismatic one -1 (per m).  kg m^3 on TREP-R, kg m^4 for a 6-D
    pose on a translating base.
    """
    metres = sum(_row_metres(robot))
    metres += sum(1 if robot.is_prismatic(b) else 2 for b in robot.base_joints)
    metres -= sum(robot.is_prismatic(j) for j in robot.arm_joints)
    return "·".join(u for u in (_power("kg", robot.k), _power("m", metres)) if u)


def units(found: set[str]) -> str:
    """The units found over several runs in one label, e.g. ``mm / mrad``; empty ones left out."""
    return " / ".join(sorted(u for u in found if u))


def _status(tr: Trajectory) -> str:
    if tr.completed:
        return "completed"
    return _stopped(tr) if tr.t.shape[0] else "no step recorded"


def _stopped(tr: Trajectory) -> str:
    return f"{'interrupted' if tr.interrupted else 'diverged'} at {tr.t[-1]:.3g} s"
