r"""The plots of one run's recording: its series and the views that show them.

Base deflection, :math:`\det(J J^T)` (kinematic singularity),
:math:`\det J_{vs}` (algorithmic singularity, eq. 8), tracking error and
joint velocities (commanded and measured), each on ``/plots/<name>``, and the
resolver's diagnostics on ``/plots/diagnostics/<name>``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ..experiment import Experiment
from ..robot import Robot
from ..trajectory import Trajectory
from .series import decade, has_det_Jvs, legend, power_label, send_series, time_axis, y_axis
from .stream import TIMELINE, Color

__all__ = [
    "ACTUAL_COLOR",
    "PALETTE",
    "PlotUnits",
    "VELOCITY_SHARE",
    "deflection_limits",
    "diagnostics_view",
    "joint_units",
    "log_run_series",
    "plot_units",
    "run_plot_views",
    "tracking_errors",
    "velocity_names",
]

#: Colour of the actual end-tip path and of the tracking error.
ACTUAL_COLOR: Color = (230, 40, 40)
PALETTE: tuple[Color, ...] = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
)


def joint_units(robot: Robot, joints: Sequence[str], scale: str) -> list[str]:
    """Per joint: ``mm``/``mrad`` (scale 'milli') or ``m/s``/``rad/s``."""
    out = []
    for name in joints:
        prismatic = robot.is_prismatic(name)
        if scale == "milli":
            out.append("mm" if prismatic else "mrad")
        else:
            out.append("m/s" if prismatic else "rad/s")
    return out


#: The deflection plot's title in a kinematic rollout's recording (``Trajectory.dynamics``).
NOT_SIMULATED = ": not simulated (a kinematic rollout on a rigid base)"


def log_run_series(rec: rr.RecordingStream, tr: Trajectory, exp: Experiment) -> None:
    """Every plotted series of one run, at every control step (units: :func:`plot_units`)."""
    if tr.t.shape[0] == 0:
        return
    robot = tr.robot
    time = [rr.TimeColumn(TIMELINE, duration=tr.t)]
    colors = [PALETTE[i % len(PALETTE)] for i in range(max(robot.k, robot.n))]
    units = plot_units(tr)

    if tr.dynamics:  # a kinematic rollout's zero deflection is none simulated: not drawn
        names = [f"Δξ {b} [{u}]" for b, u in zip(robot.base_joints, units.base)]
        send_series(rec, "plots/base_deflection", time, tr.dxi * 1e3, names, colors[: robot.k])
        _log_deflection_limit(rec, tr, exp, time)
    det = tr.det_JJt / 10.0 ** units.det_JJt[0]
    send_series(rec, "plots/det_JJt", time, det, [_det_name("det(J J^T)", units.det_JJt)],
                [(200, 200, 200)])  # fmt: skip
    if has_det_Jvs(tr):
        det = tr.det_Jvs / 10.0 ** units.det_Jvs[0]
        send_series(rec, "plots/det_Jvs", time, det, [_det_name("det J_vs", units.det_Jvs)],
                    [(170, 110, 230)])  # fmt: skip
    errors, names = tracking_errors(tr)
    send_series(rec, "plots/tracking_error", time, errors, names, [ACTUAL_COLOR, (255, 190, 60)])
    _log_joint_velocities(rec, tr, time, colors[: robot.n])
    empty = _empty_diagnostics(tr)  # named in the view's title instead
    for i, (key, values) in enumerate(sorted(tr.diagnostics.items())):
        if key in empty:
            continue
        send_series(
            rec,
            f"plots/diagnostics/{rr.escape_entity_path_part(key)}",  # 'a b': one part
            time,
            values,
            [key],
            [PALETTE[i % len(PALETTE)]],
        )


def _empty_diagnostics(tr: Trajectory) -> list[str]:
    """The diagnostics without a finite value in the run (``b_b`` of ``pinv_sc``'s
    projector form, which has no scalar gain): an empty line in a legend, else."""
    return sorted(k for k, v in tr.diagnostics.items() if not np.isfinite(v).any())


#: The joint velocities' plot's height against each other stacked plot's.
VELOCITY_SHARE = 1.6


class PlotUnits(NamedTuple):
    """Units of the plotted series: per base coordinate, and (power of ten, unit) of the dets."""

    base: list[str]
    det_JJt: tuple[int, str]
    det_Jvs: tuple[int, str]


def plot_units(tr: Trajectory) -> PlotUnits:
    r"""The units the plots use: mm or mrad for :math:`\Delta\xi`, the dets in units of
    their largest power of ten (:func:`~trep_pin.recording.series.decade`)."""
    from ..figures.units import det_JJt_unit, det_Jvs_unit

    robot = tr.robot
    return PlotUnits(
        joint_units(robot, robot.base_joints, "milli"),
        (decade(tr.det_JJt), det_JJt_unit(robot)),
        (decade(tr.det_Jvs), det_Jvs_unit(robot)),
    )


def _det_name(symbol: str, unit: tuple[int, str]) -> str:
    return f"{symbol} [{power_label(*unit)}]"


def tracking_errors(tr: Trajectory) -> tuple[np.ndarray, list[str]]:
    """The position error [mm] and, for a task with orientation axes, the orientation error
    [mrad], one column each, with their line names."""
    task = tr.robot.task
    columns, names = [], []
    if task.position_index:
        columns.append(tr.e_track * 1e3)
        names.append("‖e_p‖ position [mm]")
    if task.orientation_axes:
        columns.append(tr.e_rot * 1e3)
        names.append("‖e_o‖ orientation [mrad]")
    return np.column_stack(columns), names


def deflection_limits(tr: Trajectory, exp: Experiment) -> tuple[np.ndarray, list[str]]:
    r"""The divergence limit as :math:`\Delta\xi` [mm or mrad], where the run comes near it.

    A run diverges at :math:`|\xi| > \xi_{max}` (``exp.limits.max_deflection``),
    that is at :math:`\Delta\xi = \pm\xi_{max} - \xi_{eq}`.  One line per
    base coordinate and side that the run's :math:`\xi` comes within half of;
    none (an array of no columns) for a run that stays far from it.
    """
    robot, limit = tr.robot, float(exp.limits.max_deflection)
    xi_eq = tr.xi - tr.dxi
    columns, names = [], []
    for j, (b, u) in enumerate(
        zip(robot.base_joints, joint_units(robot, robot.base_joints, "milli"))
    ):
        xi = tr.xi[:, j][np.isfinite(tr.xi[:, j])]
        for sign in (1.0, -1.0):
            if xi.size and (sign * xi).max() >= 0.5 * limit:
                columns.append((sign * limit - xi_eq[:, j]) * 1e3)
                names.append(f"divergence limit {b} [{u}]")
    return np.column_stack(columns) if columns else np.empty((tr.t.shape[0], 0)), names


def _log_deflection_limit(
    rec: rr.RecordingStream, tr: Trajectory, exp: Experiment, time: list
) -> None:
    values, names = deflection_limits(tr, exp)
    if names:
        send_series(rec, "plots/base_deflection/limit", time, values, names,
                    [(150, 150, 150)] * len(names), [1.0] * len(names))  # fmt: skip


def _log_joint_velocities(
    rec: rr.RecordingStream, tr: Trajectory, time: list, colors: list[Color]
) -> None:
    """The commanded joint velocities as light bands, the measured ones as thin lines on them;
    both of a joint under its name (:func:`velocity_names`): one legend entry per joint."""
    robot = tr.robot
    names = velocity_names(robot)
    light = [tuple(int(c + 0.55 * (255 - c)) for c in col) for col in colors]
    # entities are drawn in path order: 'measured' after 'commanded'
    send_series(rec, "plots/joint_velocity/commanded", time, tr.dq_cmd, names, light,
                [3.0] * robot.n)  # fmt: skip
    send_series(rec, "plots/joint_velocity/measured", time, tr.dq, names, colors,
                [1.2] * robot.n)  # fmt: skip


def velocity_names(robot: Robot) -> list[str]:
    """The legend names of the joint velocities: the arm joints' names without the prefix
    and the suffix they all share from an ``_`` on (``panda_joint1`` -> ``joint1``,
    ``shoulder_pan_joint`` -> ``shoulder_pan``), with their unit only where the arm has
    revolute and prismatic joints (the plot's title names a common one)."""
    names = list(robot.arm_joints)
    if len(names) > 1:
        head = os.path.commonprefix(names).rfind("_") + 1
        tail = os.path.commonprefix([n[::-1] for n in names]).rfind("_") + 1
        if all(len(n) > head + tail for n in names):
            names = [n[head : len(n) - tail] for n in names]
    units = joint_units(robot, robot.arm_joints, "rate")
    if len(set(units)) > 1:
        names = [f"{n} [{u}]" for n, u in zip(names, units)]
    return names


def run_plot_views(tr: Trajectory, exp: Experiment) -> list[rrb.TimeSeriesView]:
    """The stacked plot views of :func:`log_run_series`, each framed on its data.

    All share one linked time axis (:func:`~trep_pin.recording.series.time_axis`: they
    open on the time the run's series span, to where a run stopped); a view of one
    line has no legend (its name says what and in which unit), one of
    several has its legend above the data.
    """
    units = plot_units(tr)
    robot = tr.robot
    limits, _ = deflection_limits(tr, exp)
    dxi = np.column_stack((tr.dxi * 1e3, limits))
    grey = " (grey: divergence limit)" if limits.shape[1] else ""
    errors, names = tracking_errors(tr)
    shown = f"{_peaks(tr.dxi * 1e3, units.base)}{grey}" if tr.dynamics else NOT_SIMULATED
    views = [
        (f"Base deflection Δξ{shown}", "base_deflection", dxi, robot.k),
        (f"Kinematic singularity {_det_name('det(J J^T)', units.det_JJt)}", "det_JJt",
         tr.det_JJt / 10.0**units.det_JJt[0], 1),
    ]  # fmt: skip
    if has_det_Jvs(tr):
        views.append((f"Algorithmic singularity {_det_name('det J_vs', units.det_Jvs)}",
                      "det_Jvs", tr.det_Jvs / 10.0**units.det_Jvs[0], 1))  # fmt: skip
    error_units = ["mm", "mrad"] if len(names) == 2 else ["mm"]
    views.append((f"Tracking error{_peaks(errors, error_units)}", "tracking_error", errors,
                  len(names)))  # fmt: skip
    axis_x = time_axis(exp.duration)
    plots = [
        rrb.TimeSeriesView(
            name=name,
            origin=f"/plots/{entity}",
            axis_x=axis_x,
            axis_y=y_axis(values, legend=entries if entries > 1 else 0),
            plot_legend=legend(entries),
        )
        for name, entity, values, entries in views
    ]
    # framed on the measured velocities: a command that spikes runs off the axis
    rates = ", ".join(sorted(set(joint_units(robot, robot.arm_joints, "rate")), reverse=True))
    plots.append(
        rrb.TimeSeriesView(
            name=f"Joint velocities (light: commanded) [{rates}]",
            origin="/plots/joint_velocity",
            axis_x=axis_x,
            axis_y=y_axis(tr.dq, max_steps=8, legend=robot.n, height=VELOCITY_SHARE),
            plot_legend=legend(robot.n),
        )
    )
    return plots


def _peak(values: np.ndarray) -> str:
    """The largest finite ``|values|``, three digits."""
    finite = np.abs(values[np.isfinite(values)])
    return f"{finite.max():.3g}" if finite.size else "-"


def _peaks(values: np.ndarray, units: Sequence[str]) -> str:
    """A plot title's unit and peak: `` [mm], peak 1.02`` where the columns of ``values``
    share one unit, else the peak in each unit, ``, peak 0.262 mm, 0.135 mrad``."""
    shown = list(dict.fromkeys(units))
    if len(shown) == 1:
        return f" [{shown[0]}], peak {_peak(values)}"
    columns = np.asarray(units)
    peaks = [f"{_peak(values[:, columns == u])} {u}" for u in shown]
    return ", peak " + ", ".join(peaks)


def diagnostics_view(tr: Trajectory, exp: Experiment) -> rrb.TimeSeriesView | None:
    """The view of the resolver's diagnostics, or None for a resolver without any."""
    if not tr.diagnostics:
        return None
    empty = _empty_diagnostics(tr)
    return rrb.TimeSeriesView(
        name="Resolver diagnostics"
        + (f" ({', '.join(empty)}: no value in this run)" if empty else ""),
        origin="/plots/diagnostics",
        axis_x=time_axis(exp.duration),
        plot_legend=legend(len(tr.diagnostics) - len(empty)),
    )
