r"""The plots of one run's recording: its series and the views that show them.

Base deflection, :math:`\det(J J^T)` (kinematic singularity),
:math:`\det J_{vs}` (algorithmic singularity, eq. 8), tracking error and
joint velocities (commanded and measured), each on ``/plots/<name>``, and the
resolver's diagnostics on ``/plots/diagnostics/<name>``.
"""

from __future__ import annotations

from collections.abc import Sequence

import rerun as rr
import rerun.blueprint as rrb

from ..robot import Robot
from ..trajectory import Trajectory
from .series import has_det_Jvs, send_series, y_axis
from .stream import TIMELINE, Color

__all__ = [
    "ACTUAL_COLOR",
    "PALETTE",
    "diagnostics_view",
    "joint_units",
    "log_run_series",
    "run_plot_views",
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


def log_run_series(rec: rr.RecordingStream, tr: Trajectory) -> None:
    """Every plotted series of one run, at every control step."""
    if tr.t.shape[0] == 0:
        return
    robot = tr.robot
    time = [rr.TimeColumn(TIMELINE, duration=tr.t)]
    colors = [PALETTE[i % len(PALETTE)] for i in range(max(robot.k, robot.n))]

    units = joint_units(robot, robot.base_joints, "milli")
    send_series(
        rec,
        "plots/base_deflection",
        time,
        tr.dxi * 1e3,
        [f"Δξ {b} [{u}]" for b, u in zip(robot.base_joints, units)],
        colors[: robot.k],
    )
    send_series(rec, "plots/det_JJt", time, tr.det_JJt, ["det(J Jᵀ)"], [(200, 200, 200)])
    if has_det_Jvs(tr):
        send_series(rec, "plots/det_Jvs", time, tr.det_Jvs, ["det J_vs"], [(170, 110, 230)])
    send_series(
        rec, "plots/tracking_error", time, tr.e_track * 1e3, ["‖p_d − p‖ [mm]"], [ACTUAL_COLOR]
    )
    _log_joint_velocities(rec, tr, time, colors[: robot.n])
    for i, (key, values) in enumerate(sorted(tr.diagnostics.items())):
        send_series(
            rec, f"plots/diagnostics/{key}", time, values, [key], [PALETTE[i % len(PALETTE)]]
        )


def _log_joint_velocities(
    rec: rr.RecordingStream, tr: Trajectory, time: list, colors: list[Color]
) -> None:
    """The commanded joint velocities as light bands, the measured ones as thin lines on them."""
    robot = tr.robot
    units = joint_units(robot, robot.arm_joints, "rate")
    light = [tuple(int(c + 0.55 * (255 - c)) for c in col) for col in colors]
    # entities are drawn in path order: 'measured' after 'commanded'
    send_series(
        rec,
        "plots/joint_velocity/commanded",
        time,
        tr.dq_cmd,
        [f"{a} cmd [{u}]" for a, u in zip(robot.arm_joints, units)],
        light,
        [3.0] * robot.n,
    )
    send_series(
        rec,
        "plots/joint_velocity/measured",
        time,
        tr.dq,
        [f"{a} [{u}]" for a, u in zip(robot.arm_joints, units)],
        colors,
        [1.2] * robot.n,
    )


def _legend() -> rrb.PlotLegend:
    return rrb.PlotLegend(rrb.Corner2D.RightTop)


def run_plot_views(tr: Trajectory) -> list[rrb.TimeSeriesView]:
    """The stacked plot views of :func:`log_run_series`, each framed on its data."""
    legend = _legend()
    plots = [
        rrb.TimeSeriesView(
            name="Base deflection",
            origin="/plots/base_deflection",
            axis_y=y_axis(tr.dxi * 1e3),
            plot_legend=legend,
        ),
        rrb.TimeSeriesView(
            name="det(J Jᵀ): kinematic singularity",
            origin="/plots/det_JJt",
            axis_y=y_axis(tr.det_JJt),
            plot_legend=legend,
        ),
    ]
    if has_det_Jvs(tr):
        plots.append(
            rrb.TimeSeriesView(
                name="det J_vs: algorithmic singularity",
                origin="/plots/det_Jvs",
                axis_y=y_axis(tr.det_Jvs),
                plot_legend=legend,
            )
        )
    plots += [
        rrb.TimeSeriesView(
            name="Tracking error",
            origin="/plots/tracking_error",
            axis_y=y_axis(tr.e_track * 1e3),
            plot_legend=legend,
        ),
        # framed on the measured velocities: a command that spikes runs off the axis
        rrb.TimeSeriesView(
            name="Joint velocities",
            origin="/plots/joint_velocity",
            axis_y=y_axis(tr.dq, max_steps=8),
            plot_legend=legend,
        ),
    ]
    return plots


def diagnostics_view(tr: Trajectory) -> rrb.TimeSeriesView | None:
    """The view of the resolver's diagnostics, or None for a resolver without any."""
    if not tr.diagnostics:
        return None
    return rrb.TimeSeriesView(
        name="Resolver diagnostics", origin="/plots/diagnostics", plot_legend=_legend()
    )
