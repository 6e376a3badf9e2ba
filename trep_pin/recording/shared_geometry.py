r"""Geometry logged once in a recording of several robots: one entity, one instance per use.

The Rerun SDK logs a URDF's visuals on one entity per link, each in its
link's frame; a recording of four copies of an arm would hold its mesh files
four times (the Panda's are 11 MB).  Here each distinct visual (the same
mesh file's bytes, or the same box, cylinder, ...) is logged once, on
``/meshes/<n>_<link>`` in the scene's frame, with one instance per robot and
link that uses it:
``InstancePoses3D`` on the time line, at each animation row the pose

.. math:: T_{scene,visual} = T_{scene,root}\,T_{root,link}(\xi_{shown}, q)\,T_{link,visual}

of each use (the placement of the robot in the scene, the link by forward
kinematics with the base drawn as in
:func:`~trep_pin.recording.motion.shown_base`, the URDF's visual origin).
A run that stopped early holds its last pose.  No link frame is used, so the
joints' moving transforms are not needed.  The collision geometries, hidden
in the 3D view, are left out.
"""

from __future__ import annotations

import hashlib
from collections import defaultdict
from collections.abc import Iterable, Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin
import rerun as rr

from ..trajectory import Trajectory
from .geometry import link_frame_id
from .motion import shown_base
from .stream import TIMELINE

_ROW_ID = "rerun.controls.RowId"
#: Components that place a visual; the rest is its geometry.
_PLACEMENT = {
    "CoordinateFrame:frame",
    "InstancePoses3D:translations",
    "InstancePoses3D:quaternions",
}

__all__ = ["MeshUse", "RobotPoses", "Visual", "log_shared_geometry", "robot_poses", "split_visuals"]


class Visual(NamedTuple):
    """A visual of a URDF link: its geometry, where it sits on the link."""

    chunks: tuple[rr.chunk.Chunk, ...]  #: its data (a mesh file's bytes, a box's sizes, ...)
    key: str  #: hash of the data
    link: str  #: the link (without frame prefix)
    translation: np.ndarray  #: visual origin in the link frame [m], (3,)
    rotation: np.ndarray  #: visual origin's rotation, (3, 3)


class RobotPoses(NamedTuple):
    """Where one robot's links are drawn: in the scene frame, at the robot's animation rows."""

    t: np.ndarray  #: times [s], (rows,)
    positions: dict[str, np.ndarray]  #: per link [m], (rows, 3)
    rotations: dict[str, np.ndarray]  #: per link, (rows, 3, 3)


class MeshUse(NamedTuple):
    """One use of a mesh: robot ``robot`` (index into the poses), one of its visuals."""

    robot: int
    visual: Visual


def _content_key(chunks: Sequence[rr.chunk.Chunk]) -> str:
    """A hash of the chunks' data columns (a mesh file's bytes hashed as bytes)."""
    digest = hashlib.sha1()
    columns = {}
    for chunk in chunks:
        batch = chunk.to_record_batch()
        columns.update((n, batch.column(n)) for n in batch.schema.names if n != _ROW_ID)
    for name in sorted(columns):
        digest.update(name.encode())
        if name == "Asset3D:blob":
            digest.update(np.asarray(columns[name].flatten().flatten()).tobytes())
        else:
            digest.update(repr(columns[name].to_pylist()).encode())
    return digest.hexdigest()


def _origin(chunk: rr.chunk.Chunk | None) -> tuple[np.ndarray, np.ndarray]:
    """The visual origin (translation [m], rotation) of an ``InstancePoses3D`` chunk."""
    if chunk is None:
        return np.zeros(3), np.eye(3)
    batch = chunk.to_record_batch()
    names = batch.schema.names
    p = np.zeros(3)
    R = np.eye(3)
    if "InstancePoses3D:translations" in names:
        p = np.array(batch.column("InstancePoses3D:translations").to_pylist()[0][0], dtype=float)
    if "InstancePoses3D:quaternions" in names:
        x, y, z, w = batch.column("InstancePoses3D:quaternions").to_pylist()[0][0]
        R = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
    return p, R


def split_visuals(
    chunks: Iterable[rr.chunk.Chunk], frame_prefix: str
) -> tuple[list[rr.chunk.Chunk], list[Visual]]:
    """Take the visuals out of a URDF's static chunks (``UrdfTree.stream``).

    Returns:
        The chunks to log as they are (the robot's root entity; a visual with
        a scale), and the visuals.  The collision geometries are dropped.
    """
    by_entity: dict[str, list[rr.chunk.Chunk]] = defaultdict(list)
    for chunk in chunks:
        by_entity[str(chunk.entity_path)].append(chunk)
    keep, visuals = [], []
    for entity, group in by_entity.items():
        if "/collision_geometries/" in entity:
            continue
        names = {n: c for c in group for n in c.to_record_batch().schema.names}
        frame = names.get("CoordinateFrame:frame")
        data = tuple(c for c in group if not set(c.to_record_batch().schema.names) & _PLACEMENT)
        if "/visual_geometries/" not in entity or frame is None or not data:
            keep += group
            continue
        if "InstancePoses3D:scales" in names or len(data) + 2 < len(group):
            keep += group  # a visual with a scale, or placed in a way not read here
            continue
        link = frame.to_record_batch().column("CoordinateFrame:frame").to_pylist()[0][0]
        p, R = _origin(names.get("InstancePoses3D:translations"))
        visuals.append(Visual(data, _content_key(data), link.removeprefix(frame_prefix), p, R))
    return keep, visuals


def robot_poses(
    tr: Trajectory, rows: np.ndarray, links: Sequence[str], offset: np.ndarray, scale: float
) -> RobotPoses:
    """The links' poses in the scene at ``rows``: the robot at ``offset`` [m], base ×``scale``."""
    robot = tr.robot
    model = robot.model
    data = model.createData()
    xi = shown_base(tr, rows, scale)
    ids = {link: link_frame_id(model, link) for link in links}
    positions = {link: np.empty((rows.size, 3)) for link in links}
    rotations = {link: np.empty((rows.size, 3, 3)) for link in links}
    for i, row in enumerate(rows):
        pin.framesForwardKinematics(model, data, robot.full_q(xi[i], tr.q[row]))
        for link, fid in ids.items():
            positions[link][i] = data.oMf[fid].translation + offset
            rotations[link][i] = data.oMf[fid].rotation
    return RobotPoses(tr.t[rows], positions, rotations)


def _quaternions(R: np.ndarray) -> np.ndarray:
    """Rotations (n, 3, 3) -> quaternions (n, 4) as x, y, z, w."""
    return np.array([pin.Quaternion(r).coeffs() for r in R])


def log_shared_geometry(
    rec: rr.RecordingStream, uses: Sequence[MeshUse], poses: Sequence[RobotPoses], frame: str
) -> list[str]:
    """Each distinct visual once, in ``frame``, one instance per use (see the module docstring).

    Returns:
        The entities logged, ``/meshes/<n>_<link>``.
    """
    groups: dict[str, list[MeshUse]] = defaultdict(list)
    for use in uses:
        groups[use.visual.key].append(use)
    times = np.unique(np.concatenate([p.t for p in poses])) if poses else np.empty(0)
    index = [np.maximum(np.searchsorted(p.t, times, side="right") - 1, 0) for p in poses]
    entities = []
    for n, group in enumerate(groups.values()):
        entity = f"meshes/{n}_{group[0].visual.link}"
        chunks = [c.with_entity_path(f"/{entity}") for c in group[0].visual.chunks]
        rr.send_chunks(chunks, recording=rec)
        rec.log(entity, rr.CoordinateFrame(frame), static=True)
        translations, rotations = [], []
        for robot, visual in group:
            pose, rows = poses[robot], index[robot]
            R_link = pose.rotations[visual.link][rows]
            translations.append(pose.positions[visual.link][rows] + R_link @ visual.translation)
            rotations.append(R_link @ visual.rotation)
        # per time: one instance per use, in the order of the uses
        p = np.stack(translations, axis=1).reshape(-1, 3)
        q = _quaternions(np.stack(rotations, axis=1).reshape(-1, 3, 3))
        columns = rr.InstancePoses3D.columns(translations=p, quaternions=q)
        rec.send_columns(
            entity,
            indexes=[rr.TimeColumn(TIMELINE, duration=times)],
            columns=columns.partition([len(group)] * times.size),
        )
        entities.append(f"/{entity}")
    return entities
