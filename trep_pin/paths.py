r"""Reference paths :math:`p_d(t)`, :math:`v_d(t) = \dot p_d(t)` in task coordinates.

Every path has a ``duration`` [s]; after it, the path holds its end point
(:math:`v_d = 0`).  The time law along a path is ``linear`` (constant rate,
the paper's :math:`\dot q_*`) or ``smooth`` (quintic, zero velocity and
acceleration at both ends).

:class:`Arc`, :class:`Line` and :class:`Hold` move a point in the
coordinates they are given (2-D or 3-D positions).  A task with orientation
axes (see :class:`~trep_pin.robot.Task`) takes a :class:`TaskPath`: such a
position path for its position axes and an orientation reference,
:class:`OrientationHold` or :class:`Slerp`, giving :math:`R_d(t)` and the
angular velocity :math:`\omega_d(t)` in world axes.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .exceptions import DimensionError, TrepPinError
from .task import TASK_AXES, Task

TIMINGS = ("linear", "smooth")


class Reference(NamedTuple):
    r"""The reference at one control step, as a resolver is given it.

    Attributes:
        t: Time [s].
        p_d: Desired task coordinates (positions [m]; components of
            :math:`\log_3 R_d` [rad] on orientation axes).
        v_d: Desired task velocity :math:`[\dot p_d; \omega_d]` (world axes).
        R_d: Desired world rotation of the task frame, or None without
            orientation axes.
    """

    t: float
    p_d: np.ndarray
    v_d: np.ndarray
    R_d: np.ndarray | None = None


def time_law(t: float, duration: float, timing: str) -> tuple[float, float]:
    """Progress ``s`` in [0, 1] along a path and its rate ``ds/dt`` [1/s]."""
    if t < 0.0:
        return 0.0, 0.0
    if t >= duration:
        return 1.0, 0.0
    u = t / duration
    if timing == "linear":
        return u, 1.0 / duration
    # quintic 10u^3 - 15u^4 + 6u^5
    s = u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
    ds = 30.0 * u * u * (1.0 - u) * (1.0 - u) / duration
    return s, ds


def time_law_many(t: np.ndarray, duration: float, timing: str) -> tuple[np.ndarray, np.ndarray]:
    """:func:`time_law` at many times at once (the same arithmetic, element by element)."""
    t = np.asarray(t, dtype=float)
    u = t / duration
    if timing == "linear":
        s, ds = u.copy(), np.full(u.shape, 1.0 / duration)
    else:
        s = u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
        ds = 30.0 * u * u * (1.0 - u) * (1.0 - u) / duration
    before, after = t < 0.0, t >= duration
    s[before], ds[before] = 0.0, 0.0
    s[after], ds[after] = 1.0, 0.0
    return s, ds


def sample_many(path, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``path.sample`` at many times, rows of positions and velocities, for any path object
    (its ``sample_many`` where it has one)."""
    many = getattr(path, "sample_many", None)
    if many is not None:
        return many(t)
    rows = [path.sample(float(ti)) for ti in np.asarray(t, dtype=float)]
    return np.array([p for p, _ in rows]), np.array([v for _, v in rows])


class ReferencePath(ABC):
    """A reference path in task coordinates.

    Subclasses implement :meth:`sample`.
    """

    duration: float

    @abstractmethod
    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Desired position [m] and velocity [m/s] at time ``t`` [s]."""

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """:meth:`sample` and the desired world rotation (``None``: no orientation axes)."""
        pd, vd = self.sample(t)
        return pd, vd, None

    def sample_many(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`sample` at many times: positions and velocities, one row per time.

        This default calls :meth:`sample` per time; the paths of this module
        compute all rows at once (the same numbers).
        """
        rows = [self.sample(float(ti)) for ti in np.asarray(t, dtype=float)]
        return np.array([p for p, _ in rows]), np.array([v for _, v in rows])

    def reference_many(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, list]:
        """:meth:`reference` at many times: rows of task coordinates and velocities, and
        the rotations (``None`` each without orientation axes).

        This default calls :meth:`reference` per time; :class:`TaskPath` computes
        the rows at once (the same numbers).
        """
        rows = [self.reference(float(ti)) for ti in np.asarray(t, dtype=float)]
        return (
            np.array([p for p, _, _ in rows]),
            np.array([v for _, v, _ in rows]),
            [R for _, _, R in rows],
        )

    def _check_common(self, duration: float, timing: str):
        _check_timing(duration, timing)


def _check_timing(duration: float, timing: str) -> None:
    if not (duration > 0.0 and math.isfinite(duration)):
        raise TrepPinError(f"path duration: expected a positive number of seconds, got {duration}")
    if timing not in TIMINGS:
        raise TrepPinError(f"path timing: expected one of {list(TIMINGS)}, got {timing!r}")


class Arc(ReferencePath):
    r"""Circular arc in the plane of two task axes.

    .. math:: p_d = c + r\,[\cos\theta, \sin\theta],\quad
              \theta = \theta_0 \pm \Delta\theta\, s(t)

    Args:
        centre: Centre in task coordinates [m] (all ``m`` of them; the
            coordinates outside the plane stay constant).
        radius: Radius [m].
        start_angle: :math:`\theta_0` [rad], measured from the first plane
            axis toward the second.
        sweep: :math:`\Delta\theta` [rad], 2π for a full circle.
        direction: ``"ccw"`` (θ increasing) or ``"cw"``.
        duration: Time to travel the arc [s].
        plane: Indices of the two task coordinates that span the plane.
        timing: ``"linear"`` or ``"smooth"``.
    """

    def __init__(
        self,
        centre,
        radius: float,
        start_angle: float = 0.0,
        sweep: float = 2.0 * math.pi,
        direction: str = "ccw",
        duration: float = 6.0,
        plane: tuple[int, int] = (0, 1),
        timing: str = "linear",
    ):
        self.centre = np.asarray(centre, dtype=float).reshape(-1)
        if self.centre.shape[0] < 2:
            raise DimensionError("arc: needs a task with at least two coordinates")
        if not radius > 0.0:
            raise TrepPinError(f"arc radius: expected a positive length, got {radius}")
        if direction not in ("ccw", "cw"):
            raise TrepPinError(f"arc direction: expected 'ccw' or 'cw', got {direction!r}")
        if len(plane) != 2 or len(set(plane)) != 2 or max(plane) >= self.centre.shape[0]:
            raise DimensionError(f"arc plane: expected two distinct task coordinates, got {plane}")
        self._check_common(duration, timing)
        self.radius = float(radius)
        self.start_angle = float(start_angle)
        self.sweep = float(sweep)
        self.direction = direction
        self.duration = float(duration)
        self.plane = tuple(int(i) for i in plane)
        self.timing = timing
        self._sign = 1.0 if direction == "ccw" else -1.0

    @classmethod
    def through(cls, start, radius: float, start_angle: float = 0.0, **kwargs) -> Arc:
        """Arc whose first point is ``start``: the centre is placed accordingly."""
        start = np.asarray(start, dtype=float).reshape(-1)
        plane = kwargs.get("plane", (0, 1))
        centre = start.copy()
        centre[plane[0]] -= radius * math.cos(start_angle)
        centre[plane[1]] -= radius * math.sin(start_angle)
        return cls(centre, radius, start_angle, **kwargs)

    def sample(self, t):
        s, ds = time_law(t, self.duration, self.timing)
        th = self.start_angle + self._sign * self.sweep * s
        dth = self._sign * self.sweep * ds
        i, j = self.plane
        p = self.centre.copy()
        v = np.zeros_like(p)
        c, sn = math.cos(th), math.sin(th)
        p[i] += self.radius * c
        p[j] += self.radius * sn
        v[i] = -self.radius * sn * dth
        v[j] = self.radius * c * dth
        return p, v

    def sample_many(self, t):
        s, ds = time_law_many(t, self.duration, self.timing)
        th = self.start_angle + self._sign * self.sweep * s
        dth = self._sign * self.sweep * ds
        i, j = self.plane
        p = np.tile(self.centre, (th.shape[0], 1))
        v = np.zeros_like(p)
        c = np.array([math.cos(a) for a in th.tolist()])  # math, as sample() does
        sn = np.array([math.sin(a) for a in th.tolist()])
        p[:, i] += self.radius * c
        p[:, j] += self.radius * sn
        v[:, i] = -self.radius * sn * dth
        v[:, j] = self.radius * c * dth
        return p, v

    def __repr__(self):
        return (
            f"Arc(centre={self.centre.round(6).tolist()}, radius={self.radius}, "
            f"start_angle={self.start_angle:.6g}, sweep={self.sweep:.6g}, "
            f"direction={self.direction!r}, duration={self.duration}, timing={self.timing!r})"
        )


class Line(ReferencePath):
    """Straight line from ``start`` to ``end`` [m] in ``duration`` [s]."""

    def __init__(self, start, end, duration: float, timing: str = "smooth"):
        self.start = np.asarray(start, dtype=float).reshape(-1)
        self.end = np.asarray(end, dtype=float).reshape(-1)
        if self.start.shape != self.end.shape:
            raise DimensionError(
                f"line: start has {self.start.shape[0]} coordinates, end {self.end.shape[0]}"
            )
        self._check_common(duration, timing)
        self.duration = float(duration)
        self.timing = timing

    def sample(self, t):
        s, ds = time_law(t, self.duration, self.timing)
        d = self.end - self.start
        return self.start + s * d, ds * d

    def sample_many(self, t):
        s, ds = time_law_many(t, self.duration, self.timing)
        d = self.end - self.start
        return self.start + s[:, None] * d, ds[:, None] * d

    def __repr__(self):
        return (
            f"Line(start={self.start.round(6).tolist()}, end={self.end.round(6).tolist()}, "
            f"duration={self.duration}, timing={self.timing!r})"
        )


class Hold(ReferencePath):
    """Hold still at ``position`` [m]."""

    def __init__(self, position, duration: float = 1.0):
        self.position = np.asarray(position, dtype=float).reshape(-1)
        self._check_common(duration, "linear")
        self.duration = float(duration)

    def sample(self, t):
        return self.position.copy(), np.zeros_like(self.position)

    def sample_many(self, t):
        n = np.asarray(t).shape[0]
        return np.tile(self.position, (n, 1)), np.zeros((n, self.position.shape[0]))

    def __repr__(self):
        return f"Hold(position={self.position.round(6).tolist()}, duration={self.duration})"


# --------------------------------------------------------------- orientation


def _rotation(R, what: str) -> np.ndarray:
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
        self.R = _rotation(R, "orientation hold")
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
        self.start = _rotation(start, "orientation start")
        self.end = _rotation(end, "orientation end")
        _check_timing(duration, timing)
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
