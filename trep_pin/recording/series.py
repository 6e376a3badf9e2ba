"""Plotted time series: lines sent column-wise, y axes framed on their data."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ..trajectory import Trajectory
from .stream import Color

__all__ = ["has_det_Jvs", "send_series", "y_axis"]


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


def y_axis(values: np.ndarray, max_steps: int = 5) -> rrb.ScalarAxis | None:
    """A y axis spanning zero and the data, cut at round values (None without finite data).

    The viewer labels ticks only at powers of ten, so the range is widened to
    whole multiples of a power of ten ``step`` chosen for at most
    ``max_steps`` steps, plus a small margin: every plot then shows a few
    labelled ticks.
    """
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    if finite.size == 0:
        return None
    lo, hi = min(float(finite.min()), 0.0), max(float(finite.max()), 0.0)
    if not hi > lo:
        return None
    step = 10.0 ** math.ceil(math.log10((hi - lo) / max_steps))
    lo, hi = math.floor(lo / step + 1e-9) * step, math.ceil(hi / step - 1e-9) * step
    margin = 0.04 * (hi - lo)
    return rrb.ScalarAxis(range=(lo - margin if lo < 0 else lo, hi + margin))
