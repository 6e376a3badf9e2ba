"""A plane map as a Rerun recording (:func:`write_plane_recording`): two 3-D views of the
measures over the plane, with the path and the arm at its start."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..exceptions import ModelError
from ..experiment import Experiment
from .plane_map import PlaneMap
from .plane_outputs import log_field
from .recording import views_over_summary

# the viewer's background is dark: the reference a lighter blue, the unreached nodes dim
_REFERENCE = (70, 140, 255)
_ZERO = (214, 39, 40)
_UNREACHED = (90, 90, 90)


def field_colours(values: np.ndarray) -> tuple[np.ndarray, tuple[float, float]]:
    """Colours (N, 3) of a measure's ``log10 |values|`` (viridis over the limits of
    :func:`~.plane_outputs.log_field`, as the figure has them) and those limits."""
    import matplotlib

    Z, (lo, hi) = log_field(values)
    rgb = matplotlib.colormaps["viridis"](np.clip((Z - lo) / (hi - lo), 0.0, 1.0))[..., :3]
    return np.round(255.0 * rgb).astype(np.uint8), (lo, hi)


def write_plane_recording(
    path_rrd: str | Path,
    pmap: PlaneMap,
    exp: Experiment,
    units: dict[str, str],
    name: str,
    notes: Sequence[str] = (),
) -> None:
    """Write a plane map as a Rerun recording (``.rrd``).

    Entities, all static, in the world frame (the URDF's root link) [m]:
    ``/plane/kinematic`` and ``/plane/algorithmic`` (the reached nodes as
    points coloured by ``log10`` of the measure), ``/plane/unreached``
    (dim points), ``/plane/zero_curves`` (:math:`\\det J_{vs} = 0`, red),
    ``/reference/path`` (dashed) and ``/reference/start``, the robot at the
    initial configuration (its URDF, joints on ``/tf_static``) and
    ``/docs/summary`` (the colour scales, then ``notes`` verbatim).  Two 3-D
    views side by side, one per measure, above the summary.

    Raises:
        ModelError: The robot's URDF file is missing.
    """
    import rerun as rr

    from ..recording import APPLICATION_ID, recording_id, rrd_file
    from ..recording.geometry import robot_chunks, static_joint_transforms, visual_points
    from ..recording.stream import STATIC_TRANSFORMS
    from ..recording.tip import log_reference_path

    robot = exp.robot
    if not Path(robot.source).is_file():
        raise ModelError(f"{robot.source}: URDF file not found; the recording draws the robot")
    tree = rr.urdf.UrdfTree.from_file_path(robot.source)
    frame = rr.CoordinateFrame(tree.root_link().name)
    chunks = robot_chunks(tree)
    seen = np.vstack((pmap.grid.points.reshape(-1, 3),
                      visual_points(chunks, robot, pmap.xi, exp.q0)))  # fmt: skip
    joints = {**robot.locked_joints, **dict(zip(robot.base_joints, pmap.xi.tolist())),
              **dict(zip(robot.arm_joints, exp.q0.tolist()))}  # fmt: skip
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id(f"{name}/singularities"))
    with rrd_file(rec, path_rrd, _blueprint(pmap, tree.name, seen)):
        rec.send_recording_name(f"{name} singularities")
        rr.send_chunks(chunks, recording=rec)
        rec.send_columns(STATIC_TRANSFORMS, indexes=[],
                         columns=static_joint_transforms(tree, joints))  # fmt: skip
        limits = _log_fields(rec, pmap, frame)
        log_reference_path(rec, "reference/path", exp, frame, _REFERENCE, 1.6)
        start = pmap.grid.plane.world(pmap.path_uv[:1])
        rec.log("reference/start", rr.Points3D(start, colors=_REFERENCE,
                radii=rr.Radius.ui_points(6.0)), frame, static=True)  # fmt: skip
        text = _summary_markdown(name, pmap, units, limits, notes)
        rec.log("docs/summary", rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN),
                static=True)  # fmt: skip


def _log_fields(rec, pmap: PlaneMap, frame) -> dict[str, tuple[float, float]]:
    """Log the nodes, coloured by each measure, and the zero curves; the colour limits."""
    import rerun as rr

    points = pmap.grid.points[pmap.reached]
    radius = 0.5 * pmap.grid.spacing
    limits = {}
    for key, values in (("kinematic", pmap.det_JJt), ("algorithmic", pmap.algorithmic)):
        colours, limits[key] = field_colours(values[pmap.reached])
        rec.log(f"plane/{key}", rr.Points3D(points, colors=colours, radii=radius), frame,
                static=True)  # fmt: skip
    if not pmap.reached.all():
        rec.log("plane/unreached", rr.Points3D(pmap.grid.points[~pmap.reached],
                colors=_UNREACHED, radii=0.25 * pmap.grid.spacing), frame, static=True)  # fmt: skip
    if pmap.zero_curves:
        strips = [pmap.grid.plane.world(c) for c in pmap.zero_curves]
        rec.log("plane/zero_curves", rr.LineStrips3D(strips, colors=_ZERO,
                radii=rr.Radius.ui_points(2.2)), frame, static=True)  # fmt: skip
    return limits


def _blueprint(pmap: PlaneMap, robot_entity: str, seen: np.ndarray):
    """Two 3-D views side by side, looking at the plane from its upper side; the summary below."""
    import rerun.blueprint as rrb

    from ..recording.framing import orbit_eye

    n = pmap.grid.plane.normal
    if abs(n[2]) > 0.1:
        n = n if n[2] > 0 else -n
    elif n @ pmap.grid.points[pmap.grid.start] < 0:  # a vertical plane: seen from outside
        n = -n
    eye = orbit_eye(seen.min(axis=0), seen.max(axis=0), 1.3 * n + np.array([0.25, -0.45, 0.35]))
    hidden = {f"/{robot_entity}/collision_geometries": rrb.EntityBehavior(visible=False)}
    alg = "|det J_vs|" if pmap.square else "det(H_bm P H_bm^T)"
    views = [
        rrb.Spatial3DView(
            name=f"{title} over the plane",
            origin="/",
            eye_controls=eye,
            contents=["+ /**", *(f"- /plane/{x}/**" for x in hide), "- /docs/**"],
            overrides=hidden,
        )
        for title, hide in (
            ("det(J J^T)", ("algorithmic", "zero_curves")),
            (alg, ("kinematic",)),
        )
    ]
    return views_over_summary(views)


def _summary_markdown(
    name: str,
    pmap: PlaneMap,
    units: dict[str, str],
    limits: dict[str, tuple[float, float]],
    notes: Sequence[str],
) -> str:
    alg = "|det J_vs|" if pmap.square else "det(H_bm P H_bm^T)"
    scale = []
    for key, label, unit in (("kinematic", "det(J J^T)", units["det_JJt"]),
                             ("algorithmic", alg, units[pmap.measure])):  # fmt: skip
        lo, hi = limits[key]
        scale.append(f"- **{label}**: colour log₁₀ from {lo:.2f} (dark blue) to {hi:.2f} "
                     f"(yellow){f' [{unit}]' if unit else ''}")  # fmt: skip
    lines = [
        f"# Singularity measures of {name} over {pmap.grid.plane.describe()}",
        "",
        *scale,
        "",
        "Dim grey: nodes the IK does not reach from the start; red: det J_vs = 0; blue: the "
        "reference path (dot: its start); the arm at its initial configuration.",
    ]
    if notes:
        lines += ["", "```", *notes, "```"]
    return "\n".join(lines) + "\n"
