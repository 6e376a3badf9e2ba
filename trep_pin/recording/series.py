"""Plotted time series: lines sent column-wise, axes framed on their data, legends."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ..trajectory import Trajectory
from .stream import Color

__all__ = [
    "decade",
    "has_det_Jvs",
    "labelled_range",
    "legend",
    "nice_range",
    "power_label",
    "send_series",
    "time_axis",
    "y_axis",
]


def has_det_Jvs(tr: Trajectory) -> bool:
    r""":math:`\det J_{vs}` was recorded (:math:`J_{vs}` is square), not all nan."""
    return bool(np.isfinite(tr.det_Jvs).any())


def send_series(
    rec: rr.RecordingStream,
    entity: str,
    time: list,
    values: np.ndarray,
    names: Sequence[str],
    colors: Sequence[Color] | None = None,
    widths: Sequence[float] | None = None,
) -> None:
    """Lines of a plot: their static style, then all their values at once.

    Args:
        rec: The recording.
        entity: Entity of the lines.
        time: The index columns (e.g. one ``rr.TimeColumn`` on
            :data:`~trep_pin.recording.stream.TIMELINE`).
        values: One row per index value, one column per line.
        names: Legend name of each line.
        colors: Colour of each line (default: the viewer's).
        widths: Width of each line [UI points] (default: the viewer's).
    """
    values = np.asarray(values, dtype=float)
    rec.log(entity, rr.SeriesLines(names=list(names), colors=colors, widths=widths), static=True)
    rec.send_columns(entity, indexes=time, columns=rr.Scalars.columns(scalars=values))


#: Round steps of an axis, times a power of ten.
_STEPS = (1.0, 2.0, 2.5, 5.0, 10.0)
#: Share of a plot's height one legend entry takes (a plot about 170 points high).
_LEGEND_ENTRY = 0.12


def nice_range(
    values: np.ndarray, max_steps: int = 5, *, zero: bool = True
) -> tuple[float, float] | None:
    """A range around the finite ``values`` (and zero, with ``zero``), cut at round values.

    The step is 1, 2, 2.5 or 5 times a power of ten, the smallest that spans
    the data in at most ``max_steps`` steps; the range is widened to whole
    steps plus a margin of 4 %.  None without finite data or with one value.
    """
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    if finite.size == 0:
        return None
    lo, hi = float(finite.min()), float(finite.max())
    if zero:
        lo, hi = min(lo, 0.0), max(hi, 0.0)
    if not hi > lo:
        return None
    raw = (hi - lo) / max_steps
    power = 10.0 ** math.floor(math.log10(raw))
    step = next(s * power for s in _STEPS if s * power >= raw * (1 - 1e-9))
    lo, hi = math.floor(lo / step + 1e-9) * step, math.ceil(hi / step - 1e-9) * step
    margin = 0.04 * (hi - lo)
    return (lo - margin if lo < 0 or not zero else lo, hi + margin)


def y_axis(
    values: np.ndarray, max_steps: int = 5, legend: int = 0, height: float = 1.0
) -> rrb.ScalarAxis | None:
    """A y axis on :func:`nice_range` of the data (None without finite data).

    With a legend of 2 or 3 entries in the top right corner and data there
    (in the last fifth of the rows), the top is raised so that the legend
    stands above the data (more entries would take most of the plot: they
    stand over it); then the range is widened where the viewer would label
    one value only (:func:`labelled_range`; ``height``: the plot's height
    against a stacked plot's, a taller one labels closer values).
    """
    span = nice_range(values, max_steps)
    if span is None:
        return None
    lo, hi = span
    if 1 < legend <= 3:
        share = min(0.6, _LEGEND_ENTRY * legend + 0.04)
        tail = np.asarray(values, dtype=float)[-max(1, len(values) // 5) :]
        tail = tail[np.isfinite(tail)]
        if tail.size and tail.max() > hi - share * (hi - lo):  # data under the legend
            hi = lo + (hi - lo) / (1.0 - share)
    return rrb.ScalarAxis(range=labelled_range(lo, hi, _LABEL_STEPS * height), zoom_lock=False)


#: The viewer labels a y axis at multiples of a power of ten only, those whose lines
#: stand about 20 points apart or more: at most this many steps in a stacked plot (about
#: 115 points high in a 1000-pixel window; measured with rrd-screenshot, Rerun 0.47).
_LABEL_STEPS = 5.5
#: The top share of a plot where the viewer leaves a label out (cut by the edge).
_TOP_EDGE = 0.08


def labelled_range(lo: float, hi: float, steps: float = _LABEL_STEPS) -> tuple[float, float]:
    """``(lo, hi)`` (``lo <= 0 <= hi``), widened where the viewer would label one value
    only (``0``: a range of 0 to 8 has lines at every 1, too close for labels, and at
    10, past its top): to the next labelled multiple, so that two values are read off it.
    """
    for _ in range(3):
        span = hi - lo
        step = 10.0 ** math.ceil(math.log10(span / steps))
        top = lo + (1.0 - _TOP_EDGE) * span
        first, last = math.ceil(lo / step - 1e-9), math.floor(top / step + 1e-9)
        if last - first >= 1:
            break
        up = lo + ((last + 1) * step - lo) / (1.0 - _TOP_EDGE)  # the next one above in
        down = (first - 1) * step  # or the next one below, at the bottom edge
        if up - hi <= lo - down:
            hi = up
        else:
            lo = down
    return lo, hi


def time_axis(duration: float, linked: bool = True) -> rrb.TimeAxis:
    """The time axis of a plot.

    ``linked``: the plots zoom and pan together (Rerun's global axis); they
    open on the time their data span, which all plots of one run share (up
    to the end of a run that stopped).  Else each plot is drawn from 0 to
    ``duration`` [s], the same for every plot also where runs of several
    lengths are side by side (Rerun ignores the range of a linked axis), and
    zooms on its own.
    """
    link = rrb.components.LinkAxis
    return rrb.TimeAxis(
        link=link.LinkToGlobal if linked else link.Independent,
        view_range=rr.TimeRange(
            start=rr.TimeRangeBoundary.absolute(seconds=0.0),
            end=rr.TimeRangeBoundary.absolute(seconds=float(duration)),
        ),
    )


def legend(entries: int) -> rrb.PlotLegend:
    """A legend in the top right corner for several lines; none for one (the title names it)."""
    return rrb.PlotLegend(rrb.Corner2D.RightTop, visible=entries > 1)


_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


def decade(values: np.ndarray) -> int:
    """The power of ten of the largest finite ``|values|`` (0 without any): plotted in its units.

    A determinant of 0.0002 is plotted as 2 in units of 10⁻⁴, so that every
    plot's tick labels have a few digits and the plots' time axes line up.
    """
    finite = np.abs(np.asarray(values, dtype=float))
    finite = finite[np.isfinite(finite) & (finite > 0)]
    return int(math.floor(math.log10(float(finite.max())))) if finite.size else 0


def power_label(exponent: int, unit: str = "") -> str:
    """``10⁻⁴ m⁴``, ``m⁴`` for exponent 0, ``10⁻⁴`` without a unit; the unit as given."""
    power = f"10{str(exponent).translate(_SUPERSCRIPT)}" if exponent else ""
    return " ".join(p for p in (power, unit) if p) or "-"
