"""The robot drawn from its URDF: its geometry and its joints' static transforms, once.

The moving joints' transforms follow column-wise
(:func:`~trep_pin.recording.motion.log_motion`).
"""

from __future__ import annotations

from collections.abc import Mapping

import rerun as rr

from ..robot import Robot
from .stream import STATIC_TRANSFORMS

__all__ = ["log_robot", "log_static_transforms", "robot_chunks", "static_joint_transforms"]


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
    rr.send_chunks(robot_chunks(tree, prefix), recording=rec)
    log_static_transforms(rec, tree, robot, prefix)


def robot_chunks(tree: rr.urdf.UrdfTree, prefix: str = "") -> rr.chunk.LazyChunkStream:
    """The URDF's static geometry chunks, under the entity path ``prefix`` (if any)."""
    stream = tree.stream(include_joint_transforms=False)
    if prefix:
        # the SDK's entity_path_prefix takes one path part only
        stream = stream.map(lambda c: c.with_entity_path(f"/{prefix}{c.entity_path}"))
    return stream


def log_static_transforms(
    rec: rr.RecordingStream, tree: rr.urdf.UrdfTree, robot: Robot, prefix: str = ""
) -> None:
    """:func:`static_joint_transforms` of ``robot``'s locks, as one chunk on ``<prefix>/tf_static``."""
    entity = f"{prefix}/{STATIC_TRANSFORMS}" if prefix else STATIC_TRANSFORMS
    columns = static_joint_transforms(tree, robot.locked_joints)
    rec.send_columns(entity, indexes=[], columns=columns)
