r"""Rerun recording of one run: the robot in 3D, the paths, the time series.

:func:`write_recording` turns a :class:`~trep_pin.trajectory.Trajectory` into an
``.rrd`` file that opens on a layout like the paper's Figs. 6 and 7: the
robot and the desired and actual end-tip paths in 3D on the left; base
deflection, :math:`\det(J J^T)` (kinematic singularity), :math:`\det J_{vs}`
(algorithmic singularity, eq. 8), tracking error and joint velocities
stacked on the right; the recipe and the run's status in a tab.

The compliant base's deflection is drawn in 3D scaled up by a factor
(``deflection_scale``, automatic by default, see
:func:`~trep_pin.recording.layers.auto_deflection_scale`) stated in the 3D
view's name and in the status document; the tip's paths, points and frames
stay at their true positions, so with a factor above 1 the drawn arm's tip is
off them by the extra base motion.  Plots and the CSV hold the true values.

Entity paths:

* ``/<robot>/...``: the URDF's geometry (static), ``/tf_static`` its joints'
  static transforms (the fixed joints, and the locked joints of
  ``Robot.locked_joints`` at their values), ``/tf`` the moving joints'
  transforms (all joints on one entity, told apart by their child frame);
* ``/paths/reference``, ``/paths/actual``: end-tip paths (static strips);
  ``/paths/reference_point``, ``/paths/tip``: where they are now;
  ``/paths/tip_frame``, ``/paths/reference_frame``: the task frame and, for a
  task with orientation axes, the desired one (x, y, z arrows);
* ``/plots/base_deflection``, ``/plots/det_JJt``, ``/plots/det_Jvs``,
  ``/plots/tracking_error``, ``/plots/joint_velocity/{commanded,measured}``,
  ``/plots/diagnostics/<name>``;
* ``/docs/status``, ``/docs/recipe``: text documents.
"""

from __future__ import annotations

import math
import pathlib
from collections.abc import Sequence

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ..exceptions import ModelError
from ..experiment import Experiment
from ..robot import Robot
from ..trajectory import Trajectory
from ..validity import assess, status_label
from .layers import (
    APPLICATION_ID,
    TIMELINE,
    TRANSFORMS,
    auto_deflection_scale,
    code_document,
    deflection_note,
    frame_axes_length,
    has_det_Jvs,
    is_flat,
    log_motion,
    log_reference_path,
    log_robot,
    orbit_eye,
    recording_id,
    send_series,
    workspace_box,
    y_axis,
)

__all__ = ["run_status", "write_recording"]

#: Camera directions (times the workspace's half-diagonal from its centre): above a
#: flat workspace, tilted a little towards -y; beside one that rises (a 3D arm): from
#: -y turned about 23 degrees towards +x, about 25 degrees up.
_TOP_VIEW = (0.0, -0.6, 2.0)
_SIDE_VIEW = (0.75, -1.8, 0.9)
_REFERENCE_COLOR = (40, 120, 255)
_ACTUAL_COLOR = (230, 40, 40)
_PALETTE = (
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


def run_status(tr: Trajectory, warnings: list[dict] | None = None) -> str:
    """``completed``, ``completed (joint_limit, ...)`` with the codes of the run's warnings,
    ``diverged: <reason>``, ``interrupted: <reason>`` or ``failed: <reason>``."""
    label = status_label(tr.status, warnings)
    return label if tr.completed else f"{label}: {tr.reason}"


def write_recording(
    path: pathlib.Path,
    tr: Trajectory,
    exp: Experiment,
    recipe_text: str | None = None,
    urdf_path: pathlib.Path | None = None,
    status: str = "",
    deflection_scale: float | None = None,
    warnings: list[dict] | None = None,
) -> None:
    """Write a Rerun recording (``.rrd``) of one run.

    Args:
        path: Output file; its folder must exist.
        tr: The recorded run (from :func:`trep_pin.run.simulate`).
        exp: The experiment that produced it.
        recipe_text: The recipe (YAML), stored as a text document; without
            it the experiment's parameters are stored instead.
        urdf_path: URDF to draw (default: the robot's source file).
        status: One line on how the run ended (default: from ``tr``, see
            :func:`run_status`).
        deflection_scale: Factor on the base deflection from the static
            equilibrium in the 3D view only (:func:`~trep_pin.recording.layers.shown_base`);
            ``None``: a round factor that draws the largest deflection as about
            2 % of the workspace
            (:func:`~trep_pin.recording.layers.auto_deflection_scale`).
        warnings: The run's warnings as ``summary.json`` holds them (default:
            :func:`trep_pin.validity.assess` with the experiment's thresholds),
            listed in the status document.

    Raises:
        ModelError: The URDF to draw does not exist.
        ValueError: ``deflection_scale`` is not a finite number of at least 1.
    """
    if deflection_scale is not None and not (
        math.isfinite(deflection_scale) and deflection_scale >= 1.0
    ):
        raise ValueError(
            f"deflection_scale: expected a finite factor >= 1 or None, got {deflection_scale!r}"
        )
    robot = tr.robot
    urdf = pathlib.Path(urdf_path if urdf_path is not None else robot.source)
    if not urdf.is_file():
        raise ModelError(
            f"{urdf}: URDF file not found; pass urdf_path= for a robot not loaded from a file"
        )
    tree = rr.urdf.UrdfTree.from_file_path(urdf)
    if warnings is None:
        warnings = [w.to_dict() for w in assess(tr, exp.validity)]
    status = status or run_status(tr, warnings)
    box = workspace_box(tr, exp)
    scale = auto_deflection_scale(tr, box) if deflection_scale is None else deflection_scale

    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id(exp.name))
    rec.save(path, default_blueprint=_blueprint(tr, tree, box, scale))
    try:
        rec.send_recording_name(exp.name)
        rec.send_property("run", _properties(tr, exp, status, scale, warnings))
        log_robot(rec, tree, robot)
        _log_documents(rec, tr, exp, recipe_text, status, scale, warnings)
        _log_series(rec, tr)
        # the paths are drawn in the frame of the URDF's root link (the world)
        frame = rr.CoordinateFrame(tree.root_link().name)
        log_reference_path(rec, "paths/reference", exp, frame, _REFERENCE_COLOR, 2.0)
        log_motion(
            rec,
            tr,
            exp,
            tree,
            paths="paths",
            transforms=TRANSFORMS,
            frame=frame,
            color=_ACTUAL_COLOR,
            radius=1.2,
            reference_color=_REFERENCE_COLOR,
            deflection_scale=scale,
            axes_length=frame_axes_length(box),
        )
        rec.flush()
    finally:
        rec.disconnect()


# ------------------------------------------------------------- time series
def _units(robot: Robot, joints: Sequence[str], scale: str) -> list[str]:
    """Per joint: ``mm``/``mrad`` (scale 'milli') or ``m/s``/``rad/s``."""
    out = []
    for name in joints:
        prismatic = robot.is_prismatic(name)
        if scale == "milli":
            out.append("mm" if prismatic else "mrad")
        else:
            out.append("m/s" if prismatic else "rad/s")
    return out


def _log_series(rec: rr.RecordingStream, tr: Trajectory) -> None:
    if tr.t.shape[0] == 0:
        return
    robot = tr.robot
    time = [rr.TimeColumn(TIMELINE, duration=tr.t)]
    colors = [_PALETTE[i % len(_PALETTE)] for i in range(max(robot.k, robot.n))]

    units = _units(robot, robot.base_joints, "milli")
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
        rec, "plots/tracking_error", time, tr.e_track * 1e3, ["‖p_d − p‖ [mm]"], [_ACTUAL_COLOR]
    )
    units = _units(robot, robot.arm_joints, "rate")
    light = [tuple(int(c + 0.55 * (255 - c)) for c in col) for col in colors[: robot.n]]
    # the command as a light band, the measured velocity as a thin line on it (entities
    # are drawn in path order: 'measured' after 'commanded')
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
        colors[: robot.n],
        [1.2] * robot.n,
    )
    for i, (key, values) in enumerate(sorted(tr.diagnostics.items())):
        send_series(
            rec, f"plots/diagnostics/{key}", time, values, [key], [_PALETTE[i % len(_PALETTE)]]
        )


# ---------------------------------------------------------------- documents
def _properties(
    tr: Trajectory, exp: Experiment, status: str, scale: float, warnings: list[dict]
) -> rr.AnyValues:
    return rr.AnyValues(
        name=exp.name,
        robot=repr(tr.robot),
        resolver=repr(exp.resolver),
        path=repr(exp.path),
        status=status,
        warnings=", ".join(w["code"] for w in warnings) or "none",
        duration_s=float(exp.duration),
        recorded_s=float(tr.t[-1]) if tr.t.shape[0] else 0.0,
        steps=int(tr.t.shape[0]),
        wall_time_s=float(tr.wall_time_s),
        deflection_scale=float(scale),
    )


def _status_text(
    tr: Trajectory, exp: Experiment, status: str, scale: float, warnings: list[dict]
) -> str:
    r = tr.robot
    lines = [
        f"# {exp.name}",
        "",
        f"**Status:** {status}",
        "",
    ]
    if warnings:
        lines += ["**Warnings** (the figures below are not a clean result):", ""]
        lines += [f"- `{w['code']}`: {w['message']}" for w in warnings]
        lines.append("")
    lines += [
        f"- robot: `{r!r}`",
        f"- resolver: `{exp.resolver!r}`",
        f"- path: `{exp.path!r}`",
        f"- recorded: {tr.t.shape[0]} steps of {exp.steps} "
        f"({(tr.t[-1] if tr.t.shape[0] else 0.0):.3f} s of {exp.duration:g} s), "
        f"wall time {tr.wall_time_s:.2f} s",
    ]
    if tr.t.shape[0]:
        dxi = np.max(np.abs(tr.dxi), axis=0) * 1e3
        units = _units(r, r.base_joints, "milli")
        lines += [
            "- max |Δξ|: "
            + ", ".join(f"{b} {v:.3g} {u}" for b, v, u in zip(r.base_joints, dxi, units)),
            f"- max tracking error: {np.nanmax(tr.e_track) * 1e3:.3g} mm",
        ]
    lines.append(deflection_note(scale))
    return "\n".join(lines) + "\n"


def _experiment_text(exp: Experiment) -> str:
    return "\n".join(
        [
            f"robot: {exp.robot!r}",
            f"path: {exp.path!r}",
            f"resolver: {exp.resolver!r}",
            f"K: {np.asarray(exp.K).tolist()}",
            f"G_b: {np.asarray(exp.G_b).tolist()}",
            f"q0: {np.asarray(exp.q0).tolist()}",
            f"duration: {exp.duration}",
            f"simulator: {exp.simulator!r}",
        ]
    )


def _log_documents(
    rec: rr.RecordingStream,
    tr: Trajectory,
    exp: Experiment,
    recipe_text: str | None,
    status: str,
    scale: float,
    warnings: list[dict],
) -> None:
    text = _status_text(tr, exp, status, scale, warnings)
    status_doc = rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN)
    rec.log("docs/status", status_doc, static=True)
    if recipe_text is None:
        recipe_doc = code_document("Experiment (no recipe file)", "text", _experiment_text(exp))
    else:
        recipe_doc = code_document("Recipe", "yaml", recipe_text)
    rec.log("docs/recipe", recipe_doc, static=True)


# ---------------------------------------------------------------- blueprint
def _blueprint(
    tr: Trajectory,
    tree: rr.urdf.UrdfTree,
    box: tuple[np.ndarray, np.ndarray],
    scale: float,
) -> rrb.Blueprint:
    scene = rrb.Spatial3DView(
        name=f"Robot and end-tip paths (base deflection ×{scale:g})",
        origin="/",
        contents=["+ /**", "- /plots/**", "- /docs/**"],
        overrides={f"/{tree.name}/collision_geometries": rrb.EntityBehavior(visible=False)},
        eye_controls=orbit_eye(*box, _TOP_VIEW if is_flat(box) else _SIDE_VIEW),
    )
    legend = rrb.PlotLegend(rrb.Corner2D.RightTop)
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
    docs = [
        rrb.TextDocumentView(name="Status", origin="/docs/status"),
        rrb.TextDocumentView(name="Recipe", origin="/docs/recipe"),
    ]
    if tr.diagnostics:
        docs.append(
            rrb.TimeSeriesView(
                name="Resolver diagnostics", origin="/plots/diagnostics", plot_legend=legend
            )
        )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(scene, rrb.Tabs(*docs, active_tab=0), row_shares=[3, 1]),
            rrb.Vertical(*plots, row_shares=[1.0] * (len(plots) - 1) + [1.6]),
            column_shares=[1, 1],
        ),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        auto_views=False,
        auto_layout=False,
    )
