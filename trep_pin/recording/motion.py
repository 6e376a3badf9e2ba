r"""The robot and its end tip moving: the 3D animation of a run.

:func:`log_motion` logs, at the :func:`~trep_pin.recording.stream.animation_rows`
where the state is finite, the end-tip path, points and frames, and the
moving joints' transforms.  The compliant base can be drawn with its
deflection from the static equilibrium scaled up by a factor :math:`s`
(:func:`shown_base`), so that a deflection of a millimetre is visible; the
plots and the CSV always hold the true values.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ..experiment import Experiment
from ..trajectory import Trajectory
from .stream import TIMELINE, Color, finite_animation_rows
from .tip import tip_pose, tip_world, to_world

__all__ = ["GROWING", "log_motion", "shown_base"]

#: Visible time range of an entity drawn as it grows: from the start to the time cursor.
GROWING = rrb.VisibleTimeRange(
    TIMELINE,
    start=rrb.TimeRangeBoundary.infinite(),
    end=rrb.TimeRangeBoundary.cursor_relative(seconds=0.0),
)

#: Colours of a frame's x, y, z arrows; the reference frame's are paler.
_AXES_RGB = ((230, 50, 50), (50, 200, 50), (60, 110, 255))
_PALE_AXES_RGB = ((255, 170, 170), (170, 240, 170), (170, 195, 255))


class _Frames(NamedTuple):
    """A frame drawn as x, y, z arrows at each animation row."""

    name: str
    origins: np.ndarray  # [m], (rows, 3)
    rotations: np.ndarray  # (rows, 3, 3)
    colors: tuple[Color, Color, Color]


def log_motion(
    rec: rr.RecordingStream,
    tr: Trajectory,
    exp: Experiment,
    tree: rr.urdf.UrdfTree,
    *,
    paths: str,
    transforms: str | None,
    frame: rr.CoordinateFrame,
    color: Color,
    radius: float,
    reference_color: Color | None = None,
    deflection_scale: float = 1.0,
    axes_length: float = 0.03,
) -> None:
    r"""The robot and its end tip moving, at the animation rows where the state is finite.

    Logs ``<paths>/actual`` (the end-tip path as it grows, segments of
    ``radius`` UI points to be shown with the visible time range
    :data:`GROWING`), ``<paths>/tip`` (where the tip is now), ``<paths>/tip_frame``
    (the task frame's x, y, z axes as red, green, blue arrows of
    ``axes_length`` [m]) and, with ``reference_color``,
    ``<paths>/reference_point`` (where the tip should be) and, for a task
    with orientation axes, ``<paths>/reference_frame`` (the desired frame
    :math:`R_d` at that point, in paler colours), all in ``frame``; and on
    ``transforms`` (unless None) one ``Transform3D`` per moving joint and
    row, told apart by their child frame (``tree``'s frames, with its prefix).

    The base joints are drawn at :func:`shown_base` with ``deflection_scale``
    :math:`s`; the arm hangs on the drawn base, so for :math:`s > 1` it moves
    with the scaled base.  The paths, points and frames of the tip stay at
    their true positions (forward kinematics of the true state): the drawn
    arm's tip is then off them by the extra base motion,
    :math:`(s - 1)\,\Delta\xi` for a translational base.
    """
    rows = finite_animation_rows(tr)
    if rows.size == 0:
        return
    tip, R_tip = tip_pose(tr.robot, tr.xi[rows], tr.q[rows])
    time = [rr.TimeColumn(TIMELINE, duration=tr.t[rows])]
    _log_actual_path(rec, f"{paths}/actual", tip, tr.t[rows], frame, color, radius)
    points = [("tip", tip, color)]
    frames = [_Frames("tip_frame", tip, R_tip, _AXES_RGB)]
    if reference_color is not None:
        target = _reference_point(tr, exp, rows)
        points.append(("reference_point", target, reference_color))
        reference = _reference_frame(tr, exp, rows, target, tip)
        if reference is not None:
            frames.append(reference)
    for name, positions, point_color in points:
        style = rr.Points3D.from_fields(colors=point_color, radii=rr.Radius.ui_points(5.0))
        rec.log(f"{paths}/{name}", style, frame, static=True)
        rec.send_columns(
            f"{paths}/{name}", indexes=time, columns=rr.Points3D.columns(positions=positions)
        )
    for f in frames:
        _log_frames(rec, f"{paths}/{f.name}", f, time, frame, axes_length)
    if transforms is not None:
        _log_joints(rec, tr, tree, rows, time, transforms, deflection_scale)


def _log_actual_path(
    rec: rr.RecordingStream,
    entity: str,
    tip: np.ndarray,
    t: np.ndarray,
    frame: rr.CoordinateFrame,
    color: Color,
    radius: float,
) -> None:
    """The end-tip path as it grows: at each row the segment from the row before to it.

    The 3D view shows an entity's segments up to the time cursor
    (:data:`GROWING`, a visible time range from the start to the cursor), so
    the path is drawn as far as the tip has come, never ahead of it.  The
    first row has a segment of length zero.
    """
    style = rr.LineStrips3D.from_fields(colors=color, radii=rr.Radius.ui_points(radius))
    rec.log(entity, style, frame, static=True)
    starts = np.vstack((tip[:1], tip[:-1]))
    segments = np.stack((starts, tip), axis=1)  # (rows, 2, 3): one strip of two points a row
    columns = rr.LineStrips3D.columns(strips=segments).partition([1] * len(t))
    rec.send_columns(entity, indexes=[rr.TimeColumn(TIMELINE, duration=t)], columns=columns)


def _reference_point(tr: Trajectory, exp: Experiment, rows: np.ndarray) -> np.ndarray:
    """Where the tip should be at ``rows`` [m], (rows, 3); axes outside the task at the start."""
    robot = tr.robot
    tip0 = tip_world(robot, exp.xi0[None, :], exp.q0[None, :])[0]
    return to_world(robot, tr.pd[rows], tip0)


def _reference_frame(
    tr: Trajectory, exp: Experiment, rows: np.ndarray, target: np.ndarray, tip: np.ndarray
) -> _Frames | None:
    r"""The desired frame :math:`R_d` at ``rows``, for a task with orientation axes, else None.

    Drawn at the reference point, or at the tip for a task without position axes.
    """
    task = tr.robot.task
    if not task.orientation_axes:
        return None
    many = getattr(exp.path, "reference_many", None)
    if many is not None:
        R_d = many(tr.t[rows])[2]
    else:
        R_d = [exp.path.reference(float(t))[2] for t in tr.t[rows]]
    if not all(R is not None for R in R_d):
        return None
    origin = target if task.position_index else tip
    return _Frames("reference_frame", origin, np.array(R_d), _PALE_AXES_RGB)


def _log_frames(
    rec: rr.RecordingStream,
    entity: str,
    frames: _Frames,
    time: list,
    frame: rr.CoordinateFrame,
    axes_length: float,
) -> None:
    """One frame's x, y, z arrows of ``axes_length`` [m] at each row, column-wise."""
    style = rr.Arrows3D.from_fields(colors=frames.colors, radii=rr.Radius.ui_points(2.0))
    rec.log(entity, style, frame, static=True)
    # per row the three columns of R_world_tip, scaled: x, y, z arrows from the origin
    vectors = axes_length * np.swapaxes(frames.rotations, 1, 2).reshape(-1, 3)
    columns = rr.Arrows3D.columns(vectors=vectors, origins=np.repeat(frames.origins, 3, axis=0))
    rows = frames.origins.shape[0]
    rec.send_columns(entity, indexes=time, columns=columns.partition([3] * rows))


def _log_joints(
    rec: rr.RecordingStream,
    tr: Trajectory,
    tree: rr.urdf.UrdfTree,
    rows: np.ndarray,
    time: list,
    transforms: str,
    deflection_scale: float,
) -> None:
    """The moving joints' transforms on ``transforms``, the base at :func:`shown_base`."""
    robot = tr.robot
    values = np.hstack((shown_base(tr, rows, deflection_scale), tr.q[rows]))
    for j, name in enumerate((*robot.base_joints, *robot.arm_joints)):
        joint = tree.get_joint_by_name(name)
        if joint is None or joint.joint_type == "fixed":
            continue
        columns = joint.compute_transform_columns(values[:, j].tolist(), clamp=False)
        rec.send_columns(transforms, indexes=time, columns=columns)


def shown_base(tr: Trajectory, rows: np.ndarray, scale: float) -> np.ndarray:
    r"""Base coordinates drawn in the 3D view at ``rows``: the deflection scaled by ``scale``.

    .. math:: \xi_{shown} = \xi_{eq} + s\,(\xi - \xi_{eq}) = \xi_{eq} + s\,\Delta\xi

    with :math:`\xi_{eq}` the static equilibrium of each row
    (``Trajectory.dxi``): the static sag under gravity is drawn true, the
    vibration about it :math:`s` times larger.  Without gravity
    (:math:`\xi_{eq} = 0`) this is :math:`s\,\xi`; ``scale`` 1 gives ``tr.xi``.
    """
    xi = tr.xi[rows]
    if scale == 1.0:
        return xi.copy()
    dxi = tr.dxi[rows]
    return (xi - dxi) + scale * dxi
