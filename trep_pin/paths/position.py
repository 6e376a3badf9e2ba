r"""Position paths: :class:`Arc`, :class:`Line`, :class:`Hold`, in the coordinates they are
given (2-D or 3-D positions)."""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import DimensionError, TrepPinError
from .base import ReferencePath, time_law, time_law_many

__all__ = ["Arc", "Hold", "Line"]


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
