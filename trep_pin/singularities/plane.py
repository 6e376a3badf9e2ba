r"""The plane of a spatial task's map: through the reference path, and a grid on it.

A task with three position axes (``x, y, z``, with or without orientation
axes) is mapped over a plane through its reference path (:func:`path_plane`):

* an arc or a circle (``path.type: arc``): its own plane;
* any other path: the plane of least squares through its samples, spanned by
  the two largest principal directions of the centred points (SVD).  A
  straight line spans no plane: the plane through it and the world vertical
  (``z``) is taken, or for a vertical line the plane through it and the
  world origin; a single point (a hold): the vertical plane through it and
  the world ``z`` axis.

A task with two position axes and orientation axes beside them (e.g.
``x, y, rz``) is mapped over the plane of its two position axes.  A plane
whose normal is a world axis (within :data:`SNAP`) takes world axes as its
directions (``x-y``, ``x-z``, ``y-z``), so that the figures' axes are world
coordinates.

:func:`plane_grid` lays a square grid on the plane around the path: of side
``extent`` times the path's larger extent in the plane (at least
:data:`MIN_SIDE`), centred on the path's bounding box, shifted by less than
half a spacing so that the path's start is a node (the node the continuation
of :mod:`.continuation` starts from).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..task import AXES

#: A plane whose normal is within this of a world axis takes world axes as directions.
SNAP = 1e-9
#: Spread below which a path spans no direction [m] (RMS distance to its centre).
FLAT = 1e-6
#: Smallest side of a plane map [m] (a hold, a short path).
MIN_SIDE = 0.1

_UNIT = {a: np.eye(3)[i] for i, a in enumerate(AXES)}


class MapPlane(NamedTuple):
    r"""A plane in the world: the point ``origin`` and the orthonormal directions ``u``, ``v``.

    Attributes:
        origin: The point ``(u, v) = (0, 0)`` [m], world (3,): the foot of the
            perpendicular from the world origin.
        u: First direction (3,), unit.
        v: Second direction (3,), unit, orthogonal to ``u``.
        kind: How it was found: ``"arc"``, ``"axes"`` (the task's two position
            axes), ``"fit"`` (least squares), ``"line"`` or ``"point"``.
        names: Names of the directions: world axes (``"x"``, ``"z"``) where
            they are world axes, else ``"u"``, ``"v"``.
    """

    origin: np.ndarray
    u: np.ndarray
    v: np.ndarray
    kind: str
    names: tuple[str, str]

    @property
    def normal(self) -> np.ndarray:
        """The unit normal :math:`u \\times v`."""
        return np.cross(self.u, self.v)

    def world(self, uv: np.ndarray) -> np.ndarray:
        """Plane coordinates (..., 2) [m] -> world points (..., 3) [m]."""
        uv = np.asarray(uv, dtype=float)
        return self.origin + uv[..., :1] * self.u + uv[..., 1:2] * self.v

    def coordinates(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3) [m] -> their projections' plane coordinates (..., 2) [m]."""
        d = np.asarray(points, dtype=float) - self.origin
        return np.stack((d @ self.u, d @ self.v), axis=-1)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distances of world points (..., 3) from the plane [m]."""
        return (np.asarray(points, dtype=float) - self.origin) @ self.normal

    def describe(self) -> str:
        """The plane in words, e.g. ``"the arc's plane z = 0.403 m"``."""
        how = {
            "arc": "the arc's plane",
            "axes": "the plane of the task's position axes",
            "fit": "the plane of least squares through the path",
            "line": "the plane through the line and the vertical",
            "point": "the vertical plane through the point and the z axis",
        }[self.kind]
        n = self.normal
        if set(self.names) <= set(AXES):  # normal along a world axis
            axis = next(a for a in AXES if a not in self.names)
            return f"{how} {axis} = {float(self.origin @ _UNIT[axis]):.4g} m"
        o = ", ".join(f"{c:.4g}" for c in self.origin)
        return f"{how}, through ({o}) m, normal ({', '.join(f'{c:.3f}' for c in n)})"


def path_plane(
    positions: np.ndarray,
    position_axes: tuple[str, ...],
    arc_axes: tuple[str, str] | None = None,
) -> MapPlane:
    """The plane of a map through a path (see the module).

    Args:
        positions: The path's world positions (N, 3) [m]; along an axis the
            task does not control, any value (the plane passes through the first).
        position_axes: The task's position axes, e.g. ``("x", "y", "z")``.
        arc_axes: The two axes of an arc's plane, if the path is an arc.
    """
    P = np.asarray(positions, dtype=float).reshape(-1, 3)
    if arc_axes is not None:
        u, v, kind = _UNIT[arc_axes[0]], _UNIT[arc_axes[1]], "arc"
    elif len(position_axes) == 2:
        u, v, kind = _UNIT[position_axes[0]], _UNIT[position_axes[1]], "axes"
    else:
        u, v, kind = _fitted(P)
    return _snapped(P[0], u, v, kind)


def _fitted(P: np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
    """Directions of the plane of least squares through ``P`` (or of a line's, a point's)."""
    c = P.mean(axis=0)
    _, s, Vt = np.linalg.svd(P - c, full_matrices=True)
    spread = np.zeros(3)
    spread[: s.size] = s / np.sqrt(P.shape[0])
    z = _UNIT["z"]
    if spread[1] > FLAT:
        return Vt[0], Vt[1], "fit"
    if spread[0] > FLAT:
        u = Vt[0]
        w = z - (z @ u) * u
        if np.linalg.norm(w) < 0.1:  # a vertical line: the plane through the origin
            w = -c - (-c @ u) * u
            w = w if np.linalg.norm(w) > FLAT else _UNIT["x"] - u[0] * u
        return u, w / np.linalg.norm(w), "line"
    radial = np.array([c[0], c[1], 0.0])
    r = np.linalg.norm(radial)
    return (radial / r if r > FLAT else _UNIT["x"]), z, "point"


def _snapped(origin: np.ndarray, u: np.ndarray, v: np.ndarray, kind: str) -> MapPlane:
    """Orthonormal directions, world axes where the normal is a world axis, signs fixed."""
    u = u / np.linalg.norm(u)
    v = v - (v @ u) * u
    v = v / np.linalg.norm(v)
    n = np.cross(u, v)
    a = int(np.argmax(np.abs(n)))
    if abs(n[a]) > 1.0 - SNAP:  # world axes: the path's own (an arc's), else in world order
        own = [x for d in (u, v) for x in AXES if _UNIT[x] @ d > 1.0 - SNAP]
        names = tuple(own) if len(own) == 2 else tuple(x for i, x in enumerate(AXES) if i != a)
        u, v, n = _UNIT[names[0]], _UNIT[names[1]], np.cross(_UNIT[names[0]], _UNIT[names[1]])
    else:
        names = ("u", "v")
        if n[a] < 0.0:
            n = -n
        if u[int(np.argmax(np.abs(u)))] < 0.0:
            u = -u
        v = np.cross(n, u)
    # the foot of the perpendicular from the world origin: plane coordinates are the world
    # coordinates along u and v (the world's own on a plane of world axes)
    return MapPlane((np.asarray(origin, dtype=float) @ n) * n, u, v, kind, names)


class PlaneGrid(NamedTuple):
    """A square grid on a plane: node ``[j, i]`` at ``(us[i], vs[j])``.

    Attributes:
        plane: The plane.
        us: Node coordinates along ``u`` [m], (N,).
        vs: Node coordinates along ``v`` [m], (N,).
        start: Index ``(j, i)`` of the node at the path's start.
    """

    plane: MapPlane
    us: np.ndarray
    vs: np.ndarray
    start: tuple[int, int]

    @property
    def spacing(self) -> float:
        """Distance between neighbouring nodes [m]."""
        return float(self.us[1] - self.us[0])

    @property
    def side(self) -> float:
        """Side of the square [m]."""
        return float(self.us[-1] - self.us[0])

    @property
    def uv(self) -> np.ndarray:
        """Plane coordinates of the nodes (len(vs), len(us), 2) [m]."""
        U, V = np.meshgrid(self.us, self.vs)
        return np.stack((U, V), axis=-1)

    @property
    def points(self) -> np.ndarray:
        """World points of the nodes (len(vs), len(us), 3) [m]."""
        return self.plane.world(self.uv)


def plane_grid(
    plane: MapPlane, path_uv: np.ndarray, resolution: int, extent: float = 1.5
) -> PlaneGrid:
    """A ``resolution`` x ``resolution`` grid around a path in its plane (see the module).

    Args:
        plane: The plane.
        path_uv: The path in plane coordinates (N, 2) [m]; its first row is the start.
        resolution: Nodes along each side (at least 2).
        extent: Side of the square over the path's larger extent (at least 1).
    """
    path_uv = np.asarray(path_uv, dtype=float).reshape(-1, 2)
    lo, hi = path_uv.min(axis=0), path_uv.max(axis=0)
    side = max(extent * float(np.max(hi - lo)), MIN_SIDE)
    h = side / (resolution - 1)
    first = 0.5 * (lo + hi) - 0.5 * side
    start = path_uv[0]
    steps = np.round((start - first) / h)
    first = first + (start - first - steps * h)  # the start on a node
    idx = np.clip(steps.astype(int), 0, resolution - 1)
    us = first[0] + h * np.arange(resolution)
    vs = first[1] + h * np.arange(resolution)
    return PlaneGrid(plane, us, vs, (int(idx[1]), int(idx[0])))
