r"""Orientation references (:class:`OrientationHold`, :class:`Slerp`) and the
:class:`TaskPath` that joins one to a position path for a task with orientation axes."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
import pinocchio as pin

from ..exceptions import DimensionError
from ..task import TASK_AXES, Task
from .base import ReferencePath, check_timing, time_law

__all__ = [
    "Orientation",
    "OrientationHold",
    "Slerp",
    "TaskPath",
    "as_rotation",
    "rotation_from_rpy",
]


def as_rotation(R, what: str) -> np.ndarray:
    """``R`` as a 3x3 rotation matrix (a copy); ``what`` names it in the error."""
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-9):
        raise DimensionError(f"{what}: expected a 3x3 rotation matrix")
    if np.linalg.det(R) < 0.0:
        raise DimensionError(f"{what}: expected a rotation (determinant +1)")
    return R.copy()


def rotation_from_rpy(rpy) -> np.ndarray:
    """World rotation from roll, pitch, yaw [rad] (URDF convention, ``R = Rz Ry Rx``)."""
    r, p, y = (float(a) for a in rpy)
    return pin.rpy.rpyToMatrix(r, p, y)


class Orientation(ABC):
    r"""An orientation reference: world rotation :math:`R_d(t)` and :math:`\omega_d(t)`."""

    duration: float

    @abstractmethod
    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Desired world rotation (3x3) and angular velocity in world axes [rad/s]."""


class OrientationHold(Orientation):
    r"""Hold the world rotation ``R`` (:math:`\omega_d = 0`)."""

    def __init__(self, R, duration: float = 0.0):
        self.R = as_rotation(R, "orientation hold")
        self.duration = float(duration)

    def sample(self, t):
        return self.R.copy(), np.zeros(3)

    def __repr__(self):
        return f"OrientationHold(rpy={pin.rpy.matrixToRpy(self.R).round(6).tolist()})"


class Slerp(Orientation):
    r"""Rotate from ``start`` to ``end`` about one fixed world axis (geodesic, slerp).

    .. math:: R_d = \exp_3(s(t)\,\varphi)\,R_0, \quad
              \varphi = \log_3(R_1 R_0^T), \quad \omega_d = \dot s\,\varphi

    (world frame: :math:`\varphi` and :math:`\exp_3(s\varphi)` commute, so
    :math:`\dot R_d R_d^T = \dot s\,[\varphi]_\times` exactly).  Then the end
    rotation is held.

    Args:
        start: :math:`R_0`, world rotation at ``t = 0``.
        end: :math:`R_1`, world rotation at ``t >= duration``.
        duration: [s].
        timing: ``"smooth"`` (default) or ``"linear"``.
    """

    def __init__(self, start, end, duration: float, timing: str = "smooth"):
        self.start = as_rotation(start, "orientation start")
        self.end = as_rotation(end, "orientation end")
        check_timing(duration, timing)
        self.duration = float(duration)
        self.timing = timing
        self.phi = pin.log3(self.end @ self.start.T)

    def sample(self, t):
        s, ds = time_law(t, self.duration, self.timing)
        if t >= self.duration:
            return self.end.copy(), np.zeros(3)
        return pin.exp3(s * self.phi) @ self.start, ds * self.phi

    def __repr__(self):
        return (
            f"Slerp(end_rpy={pin.rpy.matrixToRpy(self.end).round(6).tolist()}, "
            f"angle={float(np.linalg.norm(self.phi)):.6g}, duration={self.duration}, "
            f"timing={self.timing!r})"
        )


class TaskPath(ReferencePath):
    r"""Reference of a task with orientation axes: a position path and an orientation.

    :meth:`sample` gives task coordinates in the order of ``task.axes``
    (positions from ``position``; on orientation axes the components of
    :math:`\log_3 R_d` and of :math:`\omega_d`), :meth:`reference` adds
    :math:`R_d` for the log-map error of
    :meth:`~trep_pin.robot.Task.error`.

    Args:
        task: The task; it must have orientation axes.
        position: Path over the task's position axes, in their task order
            (``None`` for an orientation-only task).
        orientation: Orientation reference.
    """

    def __init__(self, task: Task, position: ReferencePath | None, orientation: Orientation):
        if not task.orientation_axes:
            raise DimensionError(
                f"orientation path: the task {list(task.axes)} has no orientation axes (rx, ry, rz)"
            )
        npos = len(task.position_axes)
        if (position is None) != (npos == 0):
            raise DimensionError(
                f"task path: the task has {npos} position axes; expected "
                + ("a position path" if npos else "no position path")
            )
        if position is not None:
            got = position.sample(0.0)[0].shape[0]
            if got != npos:
                raise DimensionError(
                    f"task path: the position path has {got} coordinates, the task "
                    f"{npos} position axes {list(task.position_axes)}"
                )
        self.task, self.position, self.orientation = task, position, orientation
        self.duration = max(position.duration if position else 0.0, orientation.duration)
        self._pi = task.position_index
        self._oi = task.orientation_index
        self._oc = [TASK_AXES.index(task.axes[i]) - 3 for i in self._oi]
        plane = getattr(position, "plane", None)
        if plane is not None:  # an arc's plane, as indices into the task coordinates
            self.plane = tuple(self._pi[i] for i in plane)

    def reference_many(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
        """:meth:`reference` at many times: rows of task coordinates and velocities, the rotations."""
        t = np.asarray(t, dtype=float)
        m = len(self.task.axes)
        pd, vd = np.empty((t.shape[0], m)), np.empty((t.shape[0], m))
        if self.position is not None:
            pd[:, self._pi], vd[:, self._pi] = self.position.sample_many(t)
        if isinstance(self.orientation, OrientationHold):  # one rotation for all rows
            R = self.orientation.R
            pd[:, self._oi] = pin.log3(R)[self._oc]
            vd[:, self._oi] = 0.0
            return pd, vd, [R.copy() for _ in range(t.shape[0])]
        rotations = []
        for k, ti in enumerate(t.tolist()):
            R_d, w_d = self.orientation.sample(ti)
            pd[k, self._oi] = pin.log3(R_d)[self._oc]
            vd[k, self._oi] = w_d[self._oc]
            rotations.append(R_d)
        return pd, vd, rotations

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r"""Desired task coordinates, velocity :math:`[\dot p_d; \omega_d]` and :math:`R_d`."""
        m = len(self.task.axes)
        pd, vd = np.empty(m), np.empty(m)
        if self.position is not None:
            pd[self._pi], vd[self._pi] = self.position.sample(t)
        R_d, w_d = self.orientation.sample(t)
        pd[self._oi] = pin.log3(R_d)[self._oc]
        vd[self._oi] = w_d[self._oc]
        return pd, vd, R_d

    def sample(self, t):
        pd, vd, _ = self.reference(t)
        return pd, vd

    def sample_many(self, t):
        pd, vd, _ = self.reference_many(t)
        return pd, vd

    def __repr__(self):
        return (
            f"TaskPath(axes={list(self.task.axes)}, position={self.position!r}, "
            f"orientation={self.orientation!r})"
        )
