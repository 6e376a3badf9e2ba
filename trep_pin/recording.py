r"""Rerun recording of one run: the robot in 3D, the paths, the time series.

:func:`write_recording` turns a :class:`~trep_pin.run.Trajectory` into an
``.rrd`` file that opens on a layout like the paper's Figs. 6 and 7: the
robot and the desired and actual end-tip paths in 3D on the left; base
deflection, :math:`\det(J J^T)` (kinematic singularity), :math:`\det J_{vs}`
(algorithmic singularity, eq. 8), tracking error and joint velocities
stacked on the right; the recipe and the run's status in a tab.

Everything that varies in time is sent column-wise (``send_columns``) on the
timeline ``time`` [s]: one ``log`` call per control step would cost more
than the simulation.  The scalar series keep every control step; the 3D
animation is thinned to about :data:`ANIMATION_RATE`.

Entity paths:

* ``/<robot>/...``: the URDF's geometry (static), ``/tf_static`` its fixed
  transforms, ``/tf`` the moving joints' transforms (all joints on one
  entity, told apart by their child frame);
* ``/paths/reference``, ``/paths/actual``: end-tip paths (static strips);
  ``/paths/reference_point``, ``/paths/tip``: where they are now;
* ``/plots/base_deflection``, ``/plots/det_JJt``, ``/plots/det_Jvs``,
  ``/plots/tracking_error``, ``/plots/joint_velocity/{commanded,measured}``,
  ``/plots/diagnostics/<name>``;
* ``/docs/status``, ``/docs/recipe``: text documents.
"""

from __future__ import annotations

import math
import pathlib
import uuid
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
import rerun as rr
import rerun.blueprint as rrb

from .exceptions import ModelError
from .robot import Robot
from .run import Experiment, Trajectory

__all__ = [
    "APPLICATION_ID",
    "TIMELINE",
    "TRANSFORMS",
    "recording_id",
    "run_status",
    "write_recording",
]

APPLICATION_ID = "trep_pin"
TIMELINE = "time"
#: Entity of the moving joints' transforms.
TRANSFORMS = "tf"
#: Highest frame rate of the 3D animation [Hz]; the scalar series keep every step.
ANIMATION_RATE = 100.0
#: Namespace of the recording ids (uuid5 of the run name).
_NAMESPACE = uuid.UUID("5b0e0c1e-7f4a-4d55-9b43-1f5d2f0b8a61")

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


def recording_id(name: str) -> str:
    """Recording id of a run: the same name always gives the same id."""
    return str(uuid.uuid5(_NAMESPACE, name))


def run_status(tr: Trajectory) -> str:
    """``completed``, ``diverged: <reason>`` or ``interrupted: <reason>``."""
    if tr.completed:
        return "completed"
    if tr.diverged:
        return f"diverged: {tr.reason}"
    if tr.interrupted:
        return f"interrupted: {tr.reason}"
    return f"stopped: {tr.reason}" if tr.reason else "stopped"


def write_recording(
    path: pathlib.Path,
    tr: Trajectory,
    exp: Experiment,
    recipe_text: str | None = None,
    urdf_path: pathlib.Path | None = None,
    status: str = "",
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

    Raises:
        ModelError: The URDF to draw does not exist.
    """
    robot = tr.robot
    urdf = pathlib.Path(urdf_path if urdf_path is not None else robot.source)
    if not urdf.is_file():
        raise ModelError(
            f"{urdf}: URDF file not found; pass urdf_path= for a robot not loaded from a file"
        )
    tree = rr.urdf.UrdfTree.from_file_path(urdf)
    status = status or run_status(tr)

    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id(exp.name))
    rec.save(path, default_blueprint=_blueprint(tr, exp, tree))
    try:
        rec.send_recording_name(exp.name)
        rec.send_property("run", _properties(tr, exp, status))
        tree.log_urdf_to_recording(rec)
        _log_documents(rec, tr, exp, recipe_text, status)
        _log_series(rec, tr)
        _log_motion(rec, tr, exp, tree)
        rec.flush()
    finally:
        rec.disconnect()


# ----------------------------------------------------------------- 3D scene
def _frames(tr: Trajectory) -> np.ndarray:
    """Rows shown in the 3D animation: at most about ANIMATION_RATE per second."""
    count = tr.t.shape[0]
    if count < 2:
        return np.arange(count)
    dt = float(tr.t[1] - tr.t[0])
    stride = max(1, int(round(1.0 / (ANIMATION_RATE * dt)))) if dt > 0 else 1
    rows = np.arange(0, count, stride)
    if rows[-1] != count - 1:
        rows = np.append(rows, count - 1)
    return rows


def _tip_world(robot: Robot, xi: np.ndarray, q: np.ndarray) -> np.ndarray:
    """World position of the task frame at each row of (xi, q) [m], shape (rows, 3)."""
    model = robot.model
    data = model.createData()
    x = np.empty((xi.shape[0], model.nq))
    x[:, robot.base_q] = xi
    x[:, robot.arm_q] = q
    out = np.empty((xi.shape[0], 3))
    fid = robot.frame_id
    for i, xq in enumerate(x):
        pin.framesForwardKinematics(model, data, xq)
        out[i] = data.oMf[fid].translation
    return out


def _to_world(robot: Robot, p: np.ndarray, fill: np.ndarray) -> np.ndarray:
    """Task coordinates (rows, m) -> world points (rows, 3); other axes from ``fill``."""
    out = np.tile(np.asarray(fill, dtype=float), (p.shape[0], 1))
    out[:, robot.task.rows] = p
    return out


def _reference_path(exp: Experiment, fill: np.ndarray) -> np.ndarray:
    """The whole planned path, even past the end of a run that stopped early."""
    steps = max(2, int(math.ceil(exp.duration * ANIMATION_RATE)) + 1)
    pd = np.array([exp.path.sample(t)[0] for t in np.linspace(0.0, exp.duration, steps)])
    return _to_world(exp.robot, pd, fill)


def _dashes(points: np.ndarray, count: int = 60) -> list[np.ndarray]:
    """Cut a polyline into at most ``count`` dashes of equal length, with equal gaps.

    The reference is drawn dashed so that the actual path stays visible where
    the two coincide.
    """
    count = min(count, len(points) // 4)
    s = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))))
    if count < 2 or not s[-1] > 0.0:
        return [points]
    piece = np.minimum((s * (2 * count / s[-1])).astype(int), 2 * count - 1)
    cuts = np.flatnonzero(np.diff(piece)) + 1
    strips = np.split(points, cuts)
    dashes = []
    for i, start in enumerate(np.concatenate(([0], cuts))):
        if piece[start] % 2:
            continue
        dash = strips[i] if i + 1 == len(strips) else np.vstack((strips[i], strips[i + 1][:1]))
        if len(dash) >= 2:
            dashes.append(dash)
    return dashes


def _log_motion(rec: rr.RecordingStream, tr: Trajectory, exp: Experiment, tree) -> None:
    robot = tr.robot
    tip0 = _tip_world(robot, exp.xi0[None, :], exp.q0[None, :])[0]
    # the paths are drawn in the frame of the URDF's root link (the world)
    frame = rr.CoordinateFrame(tree.root_link().name)
    reference = rr.LineStrips3D(
        _dashes(_reference_path(exp, tip0)), colors=_REFERENCE_COLOR, radii=rr.Radius.ui_points(2.0)
    )
    rec.log("paths/reference", reference, frame, static=True)
    rows = _frames(tr)
    rows = rows[np.isfinite(tr.xi[rows]).all(axis=1) & np.isfinite(tr.q[rows]).all(axis=1)]
    if rows.size == 0:
        return
    tip = _tip_world(robot, tr.xi[rows], tr.q[rows])
    ref = _to_world(robot, tr.pd[rows], tip0)
    actual = rr.LineStrips3D([tip], colors=_ACTUAL_COLOR, radii=rr.Radius.ui_points(1.2))
    rec.log("paths/actual", actual, frame, static=True)
    time = [rr.TimeColumn(TIMELINE, duration=tr.t[rows])]
    for name, points, color in (
        ("tip", tip, _ACTUAL_COLOR),
        ("reference_point", ref, _REFERENCE_COLOR),
    ):
        style = rr.Points3D.from_fields(colors=color, radii=rr.Radius.ui_points(5.0))
        rec.log(f"paths/{name}", style, frame, static=True)
        rec.send_columns(
            f"paths/{name}", indexes=time, columns=rr.Points3D.columns(positions=points)
        )

    # one Transform3D per moving joint and frame, told apart by child_frame
    values = np.hstack((tr.xi[rows], tr.q[rows]))
    for j, name in enumerate((*robot.base_joints, *robot.arm_joints)):
        joint = tree.get_joint_by_name(name)
        if joint is None or joint.joint_type == "fixed":
            continue
        columns = joint.compute_transform_columns(values[:, j].tolist(), clamp=False)
        rec.send_columns(TRANSFORMS, indexes=time, columns=columns)


# ------------------------------------------------------------- time series
def _log_static(rec: rr.RecordingStream, entity: str, archetype) -> None:
    rec.log(entity, archetype, static=True)


def _send_series(
    rec: rr.RecordingStream,
    entity: str,
    time: list,
    values: np.ndarray,
    names: Sequence[str],
    colors: Sequence[tuple[int, int, int]] | None = None,
    widths: Sequence[float] | None = None,
) -> None:
    values = np.asarray(values, dtype=float)
    _log_static(rec, entity, rr.SeriesLines(names=list(names), colors=colors, widths=widths))
    rec.send_columns(entity, indexes=time, columns=rr.Scalars.columns(scalars=values))


def _units(robot: Robot, joints: Sequence[str], scale: str) -> list[str]:
    """Per joint: ``mm``/``mrad`` (scale 'milli') or ``m/s``/``rad/s``."""
    out = []
    for name in joints:
        prismatic = "P" in robot.model.joints[robot.model.getJointId(name)].shortname()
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
    _send_series(
        rec,
        "plots/base_deflection",
        time,
        tr.dxi * 1e3,
        [f"Δξ {b} [{u}]" for b, u in zip(robot.base_joints, units)],
        colors[: robot.k],
    )
    _send_series(rec, "plots/det_JJt", time, tr.det_JJt, ["det(J Jᵀ)"], [(200, 200, 200)])
    if _has_det_Jvs(tr):
        _send_series(rec, "plots/det_Jvs", time, tr.det_Jvs, ["det J_vs"], [(170, 110, 230)])
    _send_series(
        rec, "plots/tracking_error", time, tr.e_track * 1e3, ["‖p_d − p‖ [mm]"], [_ACTUAL_COLOR]
    )
    units = _units(robot, robot.arm_joints, "rate")
    light = [tuple(int(c + 0.55 * (255 - c)) for c in col) for col in colors[: robot.n]]
    # the command as a light band, the measured velocity as a thin line on it (entities
    # are drawn in path order: 'measured' after 'commanded')
    _send_series(
        rec,
        "plots/joint_velocity/commanded",
        time,
        tr.dq_cmd,
        [f"{a} cmd [{u}]" for a, u in zip(robot.arm_joints, units)],
        light,
        [3.0] * robot.n,
    )
    _send_series(
        rec,
        "plots/joint_velocity/measured",
        time,
        tr.dq,
        [f"{a} [{u}]" for a, u in zip(robot.arm_joints, units)],
        colors[: robot.n],
        [1.2] * robot.n,
    )
    for i, (key, values) in enumerate(sorted(tr.diagnostics.items())):
        _send_series(
            rec, f"plots/diagnostics/{key}", time, values, [key], [_PALETTE[i % len(_PALETTE)]]
        )


def _has_det_Jvs(tr: Trajectory) -> bool:
    return bool(np.isfinite(tr.det_Jvs).any())


def _axis(values: np.ndarray, max_steps: int = 5) -> rrb.ScalarAxis | None:
    """A y axis spanning zero and the data, cut at round values.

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


# ---------------------------------------------------------------- documents
def _properties(tr: Trajectory, exp: Experiment, status: str) -> rr.AnyValues:
    return rr.AnyValues(
        name=exp.name,
        robot=repr(tr.robot),
        resolver=repr(exp.resolver),
        path=repr(exp.path),
        status=status,
        duration_s=float(exp.duration),
        recorded_s=float(tr.t[-1]) if tr.t.shape[0] else 0.0,
        steps=int(tr.t.shape[0]),
        wall_time_s=float(tr.wall_time_s),
    )


def _status_text(tr: Trajectory, exp: Experiment, status: str) -> str:
    r = tr.robot
    lines = [
        f"# {exp.name}",
        "",
        f"**Status:** {status}",
        "",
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
) -> None:
    md = rr.MediaType.MARKDOWN
    _log_static(rec, "docs/status", rr.TextDocument(_status_text(tr, exp, status), media_type=md))
    if recipe_text is None:
        title, lang, body = "Experiment (no recipe file)", "text", _experiment_text(exp)
    else:
        title, lang, body = "Recipe", "yaml", recipe_text.rstrip("\n")
    fence = "````" if "```" in body else "```"
    text = f"# {title}\n\n{fence}{lang}\n{body}\n{fence}\n"
    _log_static(rec, "docs/recipe", rr.TextDocument(text, media_type=md))


# ---------------------------------------------------------------- blueprint
def _eye(tr: Trajectory, exp: Experiment) -> rrb.EyeControls3D:
    """Camera above the workspace, tilted a little towards -y, z up."""
    robot = exp.robot
    data = robot.model.createData()
    pts = [np.zeros(3)]
    rows = _frames(tr)
    rows = rows[:: max(1, rows.size // 50)]
    configs = [(exp.xi0, exp.q0)] + [(tr.xi[i], tr.q[i]) for i in rows]
    for xi, q in configs:
        if not (np.isfinite(xi).all() and np.isfinite(q).all()):
            continue
        pin.forwardKinematics(robot.model, data, robot.full_q(xi, q))
        pin.updateFramePlacements(robot.model, data)
        pts += [m.translation.copy() for m in data.oMi[1:]]
        pts.append(data.oMf[robot.frame_id].translation.copy())
    pts = np.array(pts)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm((hi - lo)[:2])), 0.05)
    position = centre + radius * np.array([0.0, -0.6, 2.0])
    return rrb.EyeControls3D(
        kind=rrb.Eye3DKind.Orbital, position=position, look_target=centre, eye_up=(0.0, 0.0, 1.0)
    )


def _blueprint(tr: Trajectory, exp: Experiment, tree) -> rrb.Blueprint:
    scene = rrb.Spatial3DView(
        name="Robot and end-tip paths",
        origin="/",
        contents=["+ /**", "- /plots/**", "- /docs/**"],
        overrides={f"/{tree.name}/collision_geometries": rrb.EntityBehavior(visible=False)},
        eye_controls=_eye(tr, exp),
    )
    legend = rrb.PlotLegend(rrb.Corner2D.RightTop)
    plots = [
        rrb.TimeSeriesView(
            name="Base deflection",
            origin="/plots/base_deflection",
            axis_y=_axis(tr.dxi * 1e3),
            plot_legend=legend,
        ),
        rrb.TimeSeriesView(
            name="det(J Jᵀ): kinematic singularity",
            origin="/plots/det_JJt",
            axis_y=_axis(tr.det_JJt),
            plot_legend=legend,
        ),
    ]
    if _has_det_Jvs(tr):
        plots.append(
            rrb.TimeSeriesView(
                name="det J_vs: algorithmic singularity",
                origin="/plots/det_Jvs",
                axis_y=_axis(tr.det_Jvs),
                plot_legend=legend,
            )
        )
    plots += [
        rrb.TimeSeriesView(
            name="Tracking error",
            origin="/plots/tracking_error",
            axis_y=_axis(tr.e_track * 1e3),
            plot_legend=legend,
        ),
        # framed on the measured velocities: a command that spikes runs off the axis
        rrb.TimeSeriesView(
            name="Joint velocities",
            origin="/plots/joint_velocity",
            axis_y=_axis(tr.dq, max_steps=8),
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
