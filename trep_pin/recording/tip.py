"""The end tip in the world: its pose by forward kinematics, the planned path, dashed."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import rerun as rr

from ..experiment import Experiment
from ..paths import sample_many
from ..robot import Robot
from ..task import POSITION_AXES
from .stream import ANIMATION_RATE, Color

__all__ = [
    "dashes",
    "log_reference_path",
    "reference_path",
    "tip_pose",
    "tip_world",
    "to_world",
]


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


def to_world(robot: Robot, p: np.ndarray, fill: np.ndarray) -> np.ndarray:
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
    return to_world(exp.robot, pd, fill)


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
