"""The robot drawn from its URDF: its geometry and its joints' static transforms, once.

The moving joints' transforms follow column-wise
(:func:`~trep_pin.recording.motion.log_motion`).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pinocchio as pin
import pyarrow as pa
import rerun as rr

from .. import packages
from ..composition import cache_dir
from ..meshes import resolve_mesh
from ..robot import Robot
from .stream import STATIC_TRANSFORMS

__all__ = [
    "MIN_LUMINANCE",
    "drawn_urdf",
    "log_robot",
    "link_frame_id",
    "log_static_transforms",
    "readable_colours",
    "robot_chunks",
    "static_joint_transforms",
    "visual_points",
]

#: Lowest relative luminance of a robot's colours in the 3D view (the background is near black).
MIN_LUMINANCE = 0.4
#: Relative luminance of linear R, G, B (ITU-R BT.709).
_LUMA = np.array([0.2126, 0.7152, 0.0722])


def static_joint_transforms(
    tree: rr.urdf.UrdfTree, locked_joints: Mapping[str, float]
) -> rr.ComponentColumnList:
    """One static ``Transform3D`` row per joint of ``tree``, as columns.

    A joint in ``locked_joints`` (``{name: value}`` [rad or m], see
    :attr:`~trep_pin.robot.Robot.locked_joints`) is put at its value; every
    other joint at zero, as the Rerun SDK's own static transforms
    (``tree.stream()``) have it: the fixed joints at their origin, the moving
    ones until their first transform on :data:`~trep_pin.recording.stream.TRANSFORMS`.
    Frames carry the tree's prefix.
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
    rec: rr.RecordingStream,
    tree: rr.urdf.UrdfTree,
    robot: Robot,
    prefix: str = "",
    chunks: list[rr.chunk.Chunk] | None = None,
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
        chunks: The geometry, if already read (:func:`robot_chunks` of ``tree``
            and ``prefix``).
    """
    rr.send_chunks(robot_chunks(tree, prefix) if chunks is None else chunks, recording=rec)
    log_static_transforms(rec, tree, robot, prefix)


def drawn_urdf(urdf_path: str | Path) -> Path:
    """The URDF file the viewer draws: ``urdf_path``, or where it names meshes by
    ``package://`` URI (example-robot-data's TALOS, used without a mount), which Rerun
    finds only through ``ROS_PACKAGE_PATH``, a copy with every mesh found at its absolute
    path, written once to the folder of composed URDFs
    (:func:`~trep_pin.composition.cache_dir`).  A mounted arm's URDF has them already."""
    path = Path(urdf_path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError):
        return path  # the viewer says what is wrong with it
    meshes = list(root.iter("mesh"))
    if not any(packages.is_package_uri(m.get("filename", "")) for m in meshes):
        return path
    for mesh in meshes:
        found = resolve_mesh(mesh.get("filename", ""), path.parent)
        if found is not None:
            mesh.set("filename", str(found))
    text = ET.tostring(root, encoding="unicode")
    folder = cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    out = folder / f"{path.stem}-drawn-{hashlib.sha256(text.encode()).hexdigest()[:16]}.urdf"
    if not out.is_file():
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".urdf.tmp")
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, out)
    return out


def robot_chunks(tree: rr.urdf.UrdfTree, prefix: str = "") -> list[rr.chunk.Chunk]:
    """The URDF's static geometry chunks, under the entity path ``prefix`` (if any),
    their dark colours lightened (:func:`readable_colours`)."""
    out = []
    for chunk in tree.stream(include_joint_transforms=False).to_chunks():
        if prefix:
            # the SDK's entity_path_prefix takes one path part only
            chunk = chunk.with_entity_path(f"/{prefix}{chunk.entity_path}")
        out.append(readable_colours(chunk))
    return out


def link_frame_id(model: pin.Model, link: str) -> int:
    """Index of the frame of ``link``: its body frame where a joint shares the name (the Z1's
    fixed joint ``gripperStator`` and its child link), else the one frame of that name."""
    if model.existFrame(link, pin.FrameType.BODY):
        return model.getFrameId(link, pin.FrameType.BODY)
    return model.getFrameId(link)


def visual_points(chunks: list[rr.chunk.Chunk], robot: Robot, xi: np.ndarray, q: np.ndarray,
                  frame_prefix: str = "") -> np.ndarray:  # fmt: skip
    """Corners of the boxes around the robot's visuals at the state (xi, q), in the world [m].

    For framing the camera on the whole robot, its base included (TREP-R's
    beams hang 0.4 m below the arm's plane).  Boxes, cylinders and ellipsoids
    count by their size (a cylinder as a box around it, in its own frame),
    meshes by their origin.  Shape (n, 3); (0, 3) without visuals.
    """
    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, robot.full_q(xi, q))
    by_entity: dict[str, dict] = {}
    for chunk in chunks:
        entity = str(chunk.entity_path)
        if "/visual_geometries/" in entity:
            batch = chunk.to_record_batch()
            fields = by_entity.setdefault(entity, {})
            fields.update((n, batch.column(n).to_pylist()[0]) for n in batch.schema.names[1:])
    points = []
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=float)
    for fields in by_entity.values():
        link = (fields.get("CoordinateFrame:frame") or [""])[0].removeprefix(frame_prefix)
        if not link or not model.existFrame(link):
            continue
        pose = data.oMf[link_frame_id(model, link)]
        origin = np.array((fields.get("InstancePoses3D:translations") or [[0.0, 0.0, 0.0]])[0])
        half = _half_sizes(fields)
        for corner in origin + signs * half:
            points.append(pose.rotation @ corner + pose.translation)
    return np.array(points).reshape(-1, 3)


def _half_sizes(fields: dict) -> np.ndarray:
    """Half sizes [m] of the box around one visual's shape (zero for a mesh)."""
    for name in ("Boxes3D:half_sizes", "Ellipsoids3D:half_sizes"):
        if fields.get(name):
            return np.array(fields[name][0], dtype=float)
    if fields.get("Cylinders3D:radii") and fields.get("Cylinders3D:lengths"):
        r, length = fields["Cylinders3D:radii"][0], fields["Cylinders3D:lengths"][0]
        return np.array([r, r, 0.5 * length], dtype=float)
    return np.zeros(3)


def _lightened(rgba: int) -> int:
    """An RGBA colour (``0xRRGGBBAA``) mixed with white up to :data:`MIN_LUMINANCE`."""
    rgb = np.array([(rgba >> 24) & 255, (rgba >> 16) & 255, (rgba >> 8) & 255], dtype=float)
    luminance = float(np.dot(_LUMA, rgb)) / 255.0
    if luminance >= MIN_LUMINANCE:
        return rgba
    share = (MIN_LUMINANCE - luminance) / (1.0 - luminance)
    r, g, b = (np.round(rgb + share * (255.0 - rgb))).astype(int)
    return int(r) << 24 | int(g) << 16 | int(b) << 8 | (rgba & 255)


def readable_colours(chunk: rr.chunk.Chunk) -> rr.chunk.Chunk:
    """The chunk with its ``*:colors`` lightened to :data:`MIN_LUMINANCE` at least.

    The viewer's background is near black: a URDF's black or dark grey parts
    (TREP-R's motors, 15 % grey) would vanish on it.
    """
    batch = chunk.to_record_batch()
    names = [n for n in batch.schema.names if n.endswith(":colors")]
    if not names:
        return chunk
    for name in names:
        i = batch.schema.get_field_index(name)
        column = batch.column(i)
        values = [[_lightened(c) for c in row] if row is not None else None
                  for row in column.to_pylist()]  # fmt: skip
        batch = batch.set_column(i, batch.schema.field(i), pa.array(values, type=column.type))
    (out,) = rr.chunk.Chunk.from_record_batch(batch, index=None, entity_path=str(chunk.entity_path))
    return out


def log_static_transforms(
    rec: rr.RecordingStream, tree: rr.urdf.UrdfTree, robot: Robot, prefix: str = ""
) -> None:
    """:func:`static_joint_transforms` of ``robot``'s locks, as one chunk on ``<prefix>/tf_static``."""
    entity = f"{prefix}/{STATIC_TRANSFORMS}" if prefix else STATIC_TRANSFORMS
    columns = static_joint_transforms(tree, robot.locked_joints)
    rec.send_columns(entity, indexes=[], columns=columns)
