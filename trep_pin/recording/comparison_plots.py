r"""The plots of a comparison recording: each run's series and the views that show them.

The base deflection and the tracking error differ between runs by orders of
magnitude (a resolver that suppresses the vibration against one that does
not), so each run has its own small plot of them, framed on its own data,
its peak in its name.  :math:`\det(J J^T)` and :math:`\det J_{vs}` are
shared plots, one line per run, in the runs' colours (the colours of their
labels in the 3D view), in units of a power of ten common to the runs.

The series are thinned to at most :data:`PLOT_RATE` (the recording of one
run keeps every control step): a comparison of four runs stays small.

Entities: ``/runs/<key>/plots/{base_deflection,det_JJt,det_Jvs,tracking_error}``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ..trajectory import Trajectory
from .series import decade, has_det_Jvs, legend, power_label, send_series, time_axis, y_axis
from .stream import TIMELINE, Color, rows_at_rate

__all__ = [
    "PLOT_RATE",
    "PlottedRun",
    "plot_rows",
    "comparison_plot_views",
    "det_decades",
    "log_comparison_series",
]

#: Highest rate of a comparison's series [Hz]: every second step of a 1 kHz run.
PLOT_RATE = 500.0
#: The shared plots: entity, symbol, what it shows.
_SHARED = (
    ("det_JJt", "det(J J^T)", "Kinematic singularity"),
    ("det_Jvs", "det J_vs", "Algorithmic singularity"),
)


class PlottedRun(NamedTuple):
    """What the plots need of one run."""

    label: str
    key: str
    trajectory: Trajectory


def det_decades(trajectories: Sequence[Trajectory]) -> dict[str, int]:
    """Power of ten each shared plot is drawn in: that of the largest value of the runs
    that completed (of all runs if none did), see :func:`~trep_pin.recording.series.decade`."""
    framed = [tr for tr in trajectories if tr.completed] or list(trajectories)
    return {
        "det_JJt": decade(np.concatenate([tr.det_JJt for tr in framed])),
        "det_Jvs": decade(np.concatenate([tr.det_Jvs for tr in framed])),
    }


def _own(tr: Trajectory) -> dict[str, np.ndarray]:
    """The run's own plots: base deflection [mm or mrad], position error [mm]."""
    return {"base_deflection": tr.dxi * 1e3, "tracking_error": tr.e_track[:, None] * 1e3}


def _shared(tr: Trajectory, decades: dict[str, int]) -> dict[str, np.ndarray]:
    out = {"det_JJt": tr.det_JJt / 10.0 ** decades["det_JJt"]}
    if has_det_Jvs(tr):
        out["det_Jvs"] = tr.det_Jvs / 10.0 ** decades["det_Jvs"]
    return out


def plot_rows(tr: Trajectory) -> np.ndarray:
    """Rows of the series: at most about :data:`PLOT_RATE` per second, and the last."""
    return rows_at_rate(tr, PLOT_RATE)


def log_comparison_series(
    rec: rr.RecordingStream,
    prefix: str,
    run: PlottedRun,
    color: Color,
    decades: dict[str, int],
) -> None:
    """One run's series under ``<prefix>/plots/``, all in the run's colour."""
    tr = run.trajectory
    rows = plot_rows(tr)
    time = [rr.TimeColumn(TIMELINE, duration=tr.t[rows])]
    robot = tr.robot
    names = [run.label] if robot.k == 1 else [f"{run.label} {b}" for b in robot.base_joints]
    series = {**_own(tr), **_shared(tr, decades)}
    for entity, values in series.items():
        lines = names if entity == "base_deflection" else [run.label]
        send_series(
            rec, f"{prefix}/plots/{entity}", time, values[rows], lines, [color] * len(lines)
        )


def _peak(values: np.ndarray) -> str:
    finite = np.abs(values[np.isfinite(values)])
    return f"{finite.max():.3g}" if finite.size else "-"


def _grid(views: list[rrb.TimeSeriesView], name: str) -> rrb.Grid:
    return rrb.Grid(*views, grid_columns=min(2, len(views)), name=name)


def comparison_plot_views(
    runs: Sequence[PlottedRun], duration: float, decades: dict[str, int], units: dict[str, str]
) -> tuple[list, list[float]]:
    """The plot containers of the right column, top to bottom, and their height shares.

    Args:
        runs: The runs.
        duration: End of the shared time axis [s]: every plot is drawn from 0
            to it where the runs end at different times (a run that stopped);
            where they all end together, the plots zoom and pan together
            (:func:`~trep_pin.recording.series.time_axis`).
        decades: Power of ten of each shared plot (:func:`det_decades`).
        units: Units of the shared plots: ``det_JJt``, ``det_Jvs``.
    """
    from ..figures.units import deflection_unit

    ends = {float(r.trajectory.t[-1]) if r.trajectory.t.size else 0.0 for r in runs}
    axis_x = time_axis(duration, linked=len(ends) == 1)
    hide = legend(1)
    own = []
    for entity, what in (("base_deflection", "Δξ"), ("tracking_error", "‖e_p‖")):
        views = []
        for run in runs:
            values = _own(run.trajectory)[entity]
            unit = deflection_unit(run.trajectory.robot) if entity == "base_deflection" else "mm"
            views.append(
                rrb.TimeSeriesView(
                    # the run and its status first: a narrow panel cuts the title's end
                    name=f"{run.label}: {what} peak {_peak(values)} {unit}",
                    origin=f"/runs/{run.key}/plots/{entity}",
                    axis_x=axis_x,
                    axis_y=y_axis(values),
                    plot_legend=hide,
                )
            )
        own.append(views)
    framed = [run for run in runs if run.trajectory.completed] or list(runs)
    shared = []
    for entity, symbol, title in _SHARED:
        keys = [r.key for r in runs if entity in _shared(r.trajectory, decades)]
        if not keys:
            continue
        values = [_shared(r.trajectory, decades).get(entity) for r in framed]
        values = [np.ravel(v) for v in values if v is not None]
        unit = power_label(decades[entity], units[entity])
        shared.append(
            rrb.TimeSeriesView(
                name=f"{title} {symbol} [{unit}], colours of the run labels",
                origin="/",
                contents=[f"/runs/{k}/plots/{entity}" for k in keys],
                axis_x=axis_x,
                axis_y=y_axis(np.concatenate(values)) if values else None,
                plot_legend=hide,
            )
        )
    rows = (len(runs) + 1) // 2
    containers = [_grid(own[0], "Base deflection"), *shared, _grid(own[1], "Tracking error")]
    shares = [1.2 * rows] + [1.0] * len(shared) + [1.2 * rows]
    return containers, shares
