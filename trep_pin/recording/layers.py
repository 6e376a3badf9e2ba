r"""Building blocks of the Rerun recordings: ids, the 3D animation, series, framing.

:mod:`~trep_pin.recording.single` (one run) and
:mod:`~trep_pin.recording.multi` (several runs side by side) put their
recordings together from these.  Everything that varies in time goes
column-wise (``send_columns``) on the timeline :data:`TIMELINE` [s]; the
scalar series keep every control step, the 3D animation is thinned to about
:data:`ANIMATION_RATE` (:func:`animation_rows`).

The robot is drawn from its URDF (:func:`log_robot`): the geometry and the
joints' static transforms once, with the locked joints at their values, then
the moving joints' transforms column-wise (:func:`log_motion`).

The compliant base of the 3D animation can be drawn with its deflection from
the static equilibrium scaled up by a factor :math:`s`
(:func:`auto_deflection_scale`, :func:`shown_base`) so that a deflection of a
millimetre is visible; the plots and the CSV always hold the true values.
"""

from __future__ import annotations

import math
import uuid
from collections.abc import Mapping, Sequence

import numpy as np
import pinocchio as pin
import rerun as rr
import rerun.blueprint as rrb

from ..experiment import Experiment
from ..paths import sample_many
from ..robot import Robot
from ..task import POSITION_AXES
from ..trajectory import Trajectory

__all__ = [
    "ANIMATION_RATE",
    "APPLICATION_ID",
    "AXES_SHARE",
    "DEFLECTION_SHARE",
    "STATIC_TRANSFORMS",
    "TIMELINE",
    "TRANSFORMS",
    "animation_rows",
    "auto_deflection_scale",
    "code_document",
    "dashes",
    "deflection_note",
    "frame_axes_length",
    "has_det_Jvs",
    "is_flat",
    "log_motion",
    "log_reference_path",
    "log_robot",
    "orbit_eye",
    "recording_id",
    "reference_path",
    "send_series",
    "shown_base",
    "static_joint_transforms",
    "tip_pose",
    "tip_world",
    "workspace_box",
    "y_axis",
]

APPLICATION_ID = "trep_pin"
TIMELINE = "time"
#: Entity of the moving joints' transforms.
TRANSFORMS = "tf"
#: Entity of the joints' static transforms: the URDF's fixed joints, the locked joints.
STATIC_TRANSFORMS = "tf_static"
#: Highest frame rate of the 3D animation [Hz]; the scalar series keep every step.
ANIMATION_RATE = 100.0
#: Size of the largest base deflection in the 3D view, as a share of the workspace size.
DEFLECTION_SHARE = 0.02
#: Length of the end-tip frame's axes, as a share of the workspace size.
AXES_SHARE = 0.1
#: Namespace of the recording ids (uuid5 of the run name).
_NAMESPACE = uuid.UUID("5b0e0c1e-7f4a-4d55-9b43-1f5d2f0b8a61")

Color = tuple[int, int, int]
#: Colours of a frame's x, y, z arrows; the reference frame's are paler.
_AXES_RGB = ((230, 50, 50), (50, 200, 50), (60, 110, 255))
_PALE_AXES_RGB = ((255, 170, 170), (170, 240, 170), (170, 195, 255))


def recording_id(name: str) -> str:
    """Recording id of a run: the same name always gives the same id."""
    return str(uuid.uuid5(_NAMESPACE, name))


def has_det_Jvs(tr: Trajectory) -> bool:
    r""":math:`\det J_{vs}` was recorded (:math:`J_{vs}` is square), not all nan."""
    return bool(np.isfinite(tr.det_Jvs).any())


# ------------------------------------------------------------------ 3D scene
def animation_rows(tr: Trajectory) -> np.ndarray:
    """Rows shown in the 3D animation: at most about ANIMATION_RATE per second, and the last."""
    count = tr.t.shape[0]
    if count < 2:
        return np.arange(count)
    dt = float(tr.t[1] - tr.t[0])
    stride = max(1, int(round(1.0 / (ANIMATION_RATE * dt)))) if dt > 0 else 1
    rows = np.arange(0, count, stride)
    if rows[-1] != count - 1:
        rows = np.append(rows, count - 1)
    return rows


def static_joint_transforms(
    tree: rr.urdf.UrdfTree, locked_joints: Mapping[str, float]
) -> rr.ComponentColumnList:
    """One static ``Transform3D`` row per joint of ``tree``, as columns.

    A joint in ``locked_joints`` (``{name: value}`` [rad or m], see
    :attr:`~trep_pin.robot.Robot.locked_joints`) is put at its value; every
    other joint at zero, as the Rerun SDK's own static transforms
    (``tree.stream()``) have it: the fixed joints at their origin, the moving
    ones until their first transform on :data:`TRANSFORMS`.  Frames carry the
    tree's prefix.
    """
    rows = [
        joint.compute_transform(float(locked_joints.get(joint.name, 0.0)), clamp=False)
        for joint in tree.joints()
    ]

    def field(name: str) -> list:
        return [getattr(t, name).as_arrow_array().to_pylist()[0] for t in rows]

    return rr.Transform3D.columns(
        translation=field("translation"),
        quaternion=field("quaternion"),
        parent_frame=field("parent_frame"),
        child_frame=field("child_frame"),
    )


def log_robot(
    rec: rr.RecordingStream, tree: rr.urdf.UrdfTree, robot: Robot, prefix: str = ""
) -> None:
    """The robot's URDF, static: its geometry, and its joints' transforms on ``tf_static``.

    The joints' transforms are :func:`static_joint_transforms` with
    ``robot.locked_joints``: the locked joints are no joints of the Pinocchio
    model but still moving joints of the URDF, drawn at their values (the
    SDK's own static transforms would put them at zero).  They go as one chunk
    on one entity, ``<prefix>/tf_static``, in place of the SDK's: of two static
    chunks on one entity the viewer keeps the later only, and a child frame
    given statically on two entities is an error in the viewer (Rerun 0.41).

    Args:
        rec: The recording.
        tree: The URDF to draw (with its frame prefix, if any).
        robot: The robot it draws (for its locked joints; those that ``tree``
            does not have are left out).
        prefix: Entity path put before the URDF's entities (``runs/<key>``), or none.
    """
    stream = tree.stream(include_joint_transforms=False)
    if prefix:
        # the SDK's entity_path_prefix takes one path part only
        stream = stream.map(lambda c: c.with_entity_path(f"/{prefix}{c.entity_path}"))
    rr.send_chunks(stream, recording=rec)
    entity = f"{prefix}/{STATIC_TRANSFORMS}" if prefix else STATIC_TRANSFORMS
    columns = static_joint_transforms(tree, robot.locked_joints)
    rec.send_columns(entity, indexes=[], columns=columns)


def tip_pose(robot: Robot, xi: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World pose of the task frame at each row of (xi, q) (forward kinematics).

    Returns:
        Positions [m], shape (rows, 3), and rotations ``R_world_tip``, shape (rows, 3, 3).
    """
    model = robot.model
    data = model.createData()
    x = np.empty((xi.shape[0], model.nq))
    x[:, robot.base_q] = xi
    x[:, robot.arm_q] = q
    positions = np.empty((xi.shape[0], 3))
    rotations = np.empty((xi.shape[0], 3, 3))
    fid = robot.frame_id
    for i, xq in enumerate(x):
        pin.framesForwardKinematics(model, data, xq)
        positions[i] = data.oMf[fid].translation
        rotations[i] = data.oMf[fid].rotation
    return positions, rotations


def tip_world(robot: Robot, xi: np.ndarray, q: np.ndarray) -> np.ndarray:
    """World position of the task frame at each row of (xi, q) [m], shape (rows, 3)."""
    return tip_pose(robot, xi, q)[0]


def _to_world(robot: Robot, p: np.ndarray, fill: np.ndarray) -> np.ndarray:
    """Task coordinates (rows, m) -> world points (rows, 3); other axes from ``fill``.

    Only the position axes of the task place a point; orientation coordinates
    are not positions and are left out.
    """
    task = robot.task
    out = np.tile(np.asarray(fill, dtype=float), (p.shape[0], 1))
    out[:, [POSITION_AXES.index(task.axes[i]) for i in task.position_index]] = p[
        :, task.position_index
    ]
    return out


def reference_path(exp: Experiment, fill: np.ndarray) -> np.ndarray:
    """The whole planned path in the world [m], even past the end of a run that stopped early.

    Axes outside the task are taken from ``fill`` (the initial tip).
    """
    steps = max(2, int(math.ceil(exp.duration * ANIMATION_RATE)) + 1)
    pd = sample_many(exp.path, np.linspace(0.0, exp.duration, steps))[0]
    return _to_world(exp.robot, pd, fill)


def dashes(points: np.ndarray, count: int = 60) -> list[np.ndarray]:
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
    out = []
    for i, start in enumerate(np.concatenate(([0], cuts))):
        if piece[start] % 2:
            continue
        dash = strips[i] if i + 1 == len(strips) else np.vstack((strips[i], strips[i + 1][:1]))
        if len(dash) >= 2:
            out.append(dash)
    return out


def log_reference_path(
    rec: rr.RecordingStream,
    entity: str,
    exp: Experiment,
    frame: rr.CoordinateFrame,
    color: Color,
    radius: float,
) -> None:
    """The planned end-tip path, dashed, as a static strip in ``frame`` (radius in UI points)."""
    tip0 = tip_world(exp.robot, exp.xi0[None, :], exp.q0[None, :])[0]
    strips = rr.LineStrips3D(
        dashes(reference_path(exp, tip0)), colors=color, radii=rr.Radius.ui_points(radius)
    )
    rec.log(entity, strips, frame, static=True)


def log_motion(
    rec: rr.RecordingStream,
    tr: Trajectory,
    exp: Experiment,
    tree: rr.urdf.UrdfTree,
    *,
    paths: str,
    transforms: str,
    frame: rr.CoordinateFrame,
    color: Color,
    radius: float,
    reference_color: Color | None = None,
    deflection_scale: float = 1.0,
    axes_length: float = 0.03,
) -> None:
    r"""The robot and its end tip moving, at the animation rows where the state is finite.

    Logs ``<paths>/actual`` (the end-tip path, a static strip of ``radius``
    UI points), ``<paths>/tip`` (where the tip is now), ``<paths>/tip_frame``
    (the task frame's x, y, z axes as red, green, blue arrows of
    ``axes_length`` [m]) and, with ``reference_color``,
    ``<paths>/reference_point`` (where the tip should be) and, for a task
    with orientation axes, ``<paths>/reference_frame`` (the desired frame
    :math:`R_d` at that point, in paler colours), all in ``frame``; and on
    ``transforms`` one ``Transform3D`` per moving joint and row, told apart
    by their child frame (``tree``'s frames, with its prefix).

    The base joints are drawn at :func:`shown_base` with ``deflection_scale``
    :math:`s`; the arm hangs on the drawn base, so for :math:`s > 1` it moves
    with the scaled base.  The paths, points and frames of the tip stay at
    their true positions (forward kinematics of the true state): the drawn
    arm's tip is then off them by the extra base motion,
    :math:`(s - 1)\,\Delta\xi` for a translational base.
    """
    robot = tr.robot
    rows = animation_rows(tr)
    rows = rows[np.isfinite(tr.xi[rows]).all(axis=1) & np.isfinite(tr.q[rows]).all(axis=1)]
    if rows.size == 0:
        return
    tip, R_tip = tip_pose(robot, tr.xi[rows], tr.q[rows])
    actual = rr.LineStrips3D([tip], colors=color, radii=rr.Radius.ui_points(radius))
    rec.log(f"{paths}/actual", actual, frame, static=True)
    time = [rr.TimeColumn(TIMELINE, duration=tr.t[rows])]
    points = [("tip", tip, color)]
    frames = [("tip_frame", tip, R_tip, _AXES_RGB)]
    if reference_color is not None:
        tip0 = tip_world(robot, exp.xi0[None, :], exp.q0[None, :])[0]
        target = _to_world(robot, tr.pd[rows], tip0)
        points.append(("reference_point", target, reference_color))
        if robot.task.orientation_axes:
            many = getattr(exp.path, "reference_many", None)
            if many is not None:
                R_d = many(tr.t[rows])[2]
            else:
                R_d = [exp.path.reference(float(t))[2] for t in tr.t[rows]]
            if all(R is not None for R in R_d):
                origin = target if robot.task.position_index else tip
                frames.append(("reference_frame", origin, np.array(R_d), _PALE_AXES_RGB))
    for name, positions, point_color in points:
        style = rr.Points3D.from_fields(colors=point_color, radii=rr.Radius.ui_points(5.0))
        rec.log(f"{paths}/{name}", style, frame, static=True)
        rec.send_columns(
            f"{paths}/{name}", indexes=time, columns=rr.Points3D.columns(positions=positions)
        )
    for name, origins, rotations, axes_colors in frames:
        style = rr.Arrows3D.from_fields(colors=axes_colors, radii=rr.Radius.ui_points(2.0))
        rec.log(f"{paths}/{name}", style, frame, static=True)
        # per row the three columns of R_world_tip, scaled: x, y, z arrows from the origin
        vectors = axes_length * np.swapaxes(rotations, 1, 2).reshape(-1, 3)
        columns = rr.Arrows3D.columns(vectors=vectors, origins=np.repeat(origins, 3, axis=0))
        rec.send_columns(
            f"{paths}/{name}", indexes=time, columns=columns.partition([3] * rows.size)
        )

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


def auto_deflection_scale(tr: Trajectory, box: tuple[np.ndarray, np.ndarray]) -> float:
    r"""A round factor (1, 2, 5, 10, 20, 50, ...) for the base deflection in the 3D view.

    Chosen, of the round values, nearest (on a log scale) to the one that
    draws the largest recorded :math:`|\Delta\xi|` as :data:`DEFLECTION_SHARE`
    (2 %) of the workspace size :math:`L` (the largest side of ``box``,
    :func:`workspace_box`); never below 1.  A rotational base coordinate
    counts as the arc it sweeps at :math:`L`, :math:`|\Delta\theta|\,L`.
    """
    robot = tr.robot
    lo, hi = box
    size = float(np.max(np.asarray(hi) - np.asarray(lo)))
    dxi = np.abs(tr.dxi[animation_rows(tr)])
    if dxi.size == 0 or not size > 0.0:
        return 1.0
    rotational = [not robot.is_prismatic(b) for b in robot.base_joints]
    lever = np.where(rotational, size, 1.0)
    finite = dxi[np.isfinite(dxi).all(axis=1)]
    largest = float(np.max(finite * lever)) if finite.size else 0.0
    if not largest > 0.0:
        return 1.0
    wanted = DEFLECTION_SHARE * size / largest
    if wanted <= 1.0:
        return 1.0
    decade = 10.0 ** math.floor(math.log10(wanted))
    candidates = [m * decade for m in (1.0, 2.0, 5.0, 10.0)]
    best = min(candidates, key=lambda c: abs(math.log(c / wanted)))
    return float(f"{max(best, 1.0):.12g}")


def deflection_note(scale: float) -> str:
    """How the 3D view draws the base deflection, one Markdown line."""
    if scale == 1.0:
        return "- 3D view: base deflection drawn to scale (×1)"
    return (
        f"- 3D view: base deflection from equilibrium drawn **×{scale:g}** (3D view only; "
        "the arm rides on the scaled base, while the end-tip paths, points and frames "
        "stay at their true positions)"
    )


def frame_axes_length(box: tuple[np.ndarray, np.ndarray]) -> float:
    """Length of the end-tip frame's arrows [m]: :data:`AXES_SHARE` of the workspace size."""
    lo, hi = box
    return max(AXES_SHARE * float(np.max(np.asarray(hi) - np.asarray(lo))), 0.005)


def workspace_box(tr: Trajectory, exp: Experiment) -> tuple[np.ndarray, np.ndarray]:
    """Box (lo, hi) around the world origin, the joints and the end tip over the run [m].

    Taken at the initial state and at about 50 of the animation rows.
    """
    robot = exp.robot
    data = robot.model.createData()
    rows = animation_rows(tr)
    rows = rows[:: max(1, rows.size // 50)]
    pts = [np.zeros(3)]
    for xi, q in [(exp.xi0, exp.q0)] + [(tr.xi[i], tr.q[i]) for i in rows]:
        if not (np.isfinite(xi).all() and np.isfinite(q).all()):
            continue
        pin.forwardKinematics(robot.model, data, robot.full_q(xi, q))
        pin.updateFramePlacements(robot.model, data)
        pts += [m.translation.copy() for m in data.oMi[1:]]
        pts.append(data.oMf[robot.frame_id].translation.copy())
    pts = np.array(pts)
    return pts.min(axis=0), pts.max(axis=0)


def is_flat(box: tuple[np.ndarray, np.ndarray]) -> bool:
    """The box is about horizontal: its height is under a tenth of its largest horizontal side.

    A planar arm moving in the horizontal plane (TREP-R) is best seen from
    above, an arm that rises out of it from the side.
    """
    lo, hi = box
    size = np.asarray(hi, dtype=float) - np.asarray(lo, dtype=float)
    return bool(size[2] <= 0.1 * float(np.max(size[:2])))


def orbit_eye(lo: np.ndarray, hi: np.ndarray, direction: Sequence[float]) -> rrb.EyeControls3D:
    """Camera looking at the centre of the box (lo, hi), z up.

    It stands at ``direction`` times the box's half-diagonal (at least 5 cm)
    from the centre; for a flat box (height 0) the horizontal half-diagonal.
    """
    centre = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 0.05)
    return rrb.EyeControls3D(
        kind=rrb.Eye3DKind.Orbital,
        position=centre + radius * np.asarray(direction, dtype=float),
        look_target=centre,
        eye_up=(0.0, 0.0, 1.0),
    )


# ------------------------------------------------------------- time series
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
        time: The index columns (e.g. one ``rr.TimeColumn`` on :data:`TIMELINE`).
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


# ---------------------------------------------------------------- documents
def code_document(title: str, lang: str, body: str) -> rr.TextDocument:
    """A Markdown document: ``# title`` and ``body`` in a fenced block of language ``lang``."""
    body = body.rstrip("\n")
    fence = "````" if "```" in body else "```"
    text = f"# {title}\n\n{fence}{lang}\n{body}\n{fence}\n"
    return rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN)
