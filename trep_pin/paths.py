r"""Reference paths :math:`p_d(t)`, :math:`v_d(t) = \dot p_d(t)` in task coordinates.

Every path has a ``duration`` [s]; after it, the path holds its end point
(:math:`v_d = 0`).  The time law along a path is ``linear`` (constant rate,
the paper's :math:`\dot q_*`) or ``smooth`` (quintic, zero velocity and
acceleration at both ends).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np

from .exceptions import DimensionError, TrepPinError

TIMINGS = ("linear", "smooth")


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


class Path(ABC):
    """A reference path in task coordinates.

    Subclasses implement :meth:`sample`.
    """

    duration: float

    @abstractmethod
    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Desired position [m] and velocity [m/s] at time ``t`` [s]."""

    def _check_common(self, duration: float, timing: str):
        if not (duration > 0.0 and math.isfinite(duration)):
            raise TrepPinError(
                f"path duration: expected a positive number of seconds, got {duration}"
            )
        if timing not in TIMINGS:
            raise TrepPinError(f"path timing: expected one of {list(TIMINGS)}, got {timing!r}")


class Arc(Path):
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

    def __repr__(self):
        return (
            f"Arc(centre={self.centre.round(6).tolist()}, radius={self.radius}, "
            f"start_angle={self.start_angle:.6g}, sweep={self.sweep:.6g}, "
            f"direction={self.direction!r}, duration={self.duration}, timing={self.timing!r})"
        )


class Line(Path):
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

    def __repr__(self):
        return (
            f"Line(start={self.start.round(6).tolist()}, end={self.end.round(6).tolist()}, "
            f"duration={self.duration}, timing={self.timing!r})"
        )


class Hold(Path):
    """Hold still at ``position`` [m]."""

    def __init__(self, position, duration: float = 1.0):
        self.position = np.asarray(position, dtype=float).reshape(-1)
        self._check_common(duration, "linear")
        self.duration = float(duration)

    def sample(self, t):
        return self.position.copy(), np.zeros_like(self.position)

    def __repr__(self):
        return f"Hold(position={self.position.round(6).tolist()}, duration={self.duration})"
