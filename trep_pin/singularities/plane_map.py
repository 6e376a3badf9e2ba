r"""Singularity measures of a spatial task over a plane through its path: :class:`PlaneMap`.

For a task with three position axes (``m = 3``; ``m = 6`` with the
orientation), a map over joints held fixed (:mod:`.map`) is a slice the arm
never lies in.  :func:`plane_map` maps the task workspace instead: a square
grid on a plane through the reference path (:mod:`.plane`), at each node
the configuration the damped IK reaches continued from the initial one
(:mod:`.continuation`), the orientation axes held at the path's rotation at
its start, the base held at the start's static equilibrium.  At each reached
node, from :class:`~.measures.Sampler`'s Jacobians:

* the kinematic measure :math:`\det(JJ^T)`, zero at kinematic singularities;
* the algorithmic measure: :math:`\det J_{vs}` of eq. (8) when
  :math:`J_{vs} = [J; H_{bm}]` is square (``n = m + k``; signed, its sign
  changes are the algorithmic singularities, traced by marching squares on
  the grid), and :math:`\det(H_{bm} P H_{bm}^T)`, :math:`P = I - J^+J`, in
  every case (:func:`~.measures.projected_coupling`; for square
  :math:`J_{vs}` it is :math:`\det(J_{vs})^2/\det(JJ^T)`).

Nodes the continuation does not reach carry no configuration and no
measure.  The map shows the arm where the pseudoinverse would put it moving
straight from the start; a run's joint path (the crossings in full joint
space, ``path.csv``) can differ by self-motion.  :func:`along_path` reads a
field at the reference's samples, :func:`reference_crossings` where the
map's :math:`\det J_{vs}` changes sign along it: on ``panda_pinv_sc`` at
1.545 s and 3.443 s, where the kinematic rollout crosses (1.545 s, 3.443 s;
``xarm7_pinv_sc``: 1.708 s and 3.255 s against 1.713 s and 3.248 s).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import contourpy
import numpy as np

from ..experiment import Experiment
from ..paths import sample_many
from ..robot import Robot
from .command import PLANE_EXTENT, PLANE_RESOLUTION
from .continuation import Continuation, DampedIK, continue_over_grid
from .map import SingularityMapError
from .measures import Sampler, projected_coupling
from .plane import PlaneGrid, path_plane, plane_grid


@dataclass(frozen=True, eq=False)
class PlaneMap:
    r"""The measures of one plane map, node ``[j, i]`` at plane coordinates ``(us[i], vs[j])``.

    Attributes:
        grid: The plane and its nodes (:class:`~.plane.PlaneGrid`).
        q: Arm configuration of each node [rad or m], (N, N, n); ``nan`` where not reached.
        reached: Whether the IK reached the node, (N, N).
        det_JJt: :math:`\det(JJ^T)` (N, N), ``nan`` where not reached.
        det_Jvs: :math:`\det J_{vs}` (N, N), ``nan`` where not reached or not square.
        det_HPH: :math:`\det(H_{bm} P H_{bm}^T)` (N, N), ``nan`` where not reached.
        square: Whether :math:`J_{vs}` is square (``n = m + k``).
        joints: Arm joint names (the last axis of ``q``).
        axes: Task axes.
        xi: Base coordinates of every node [m or rad], (k,).
        rotation: World rotation held on the orientation axes (3, 3), or ``None``.
        path_uv: The reference path in plane coordinates (P, 2) [m].
        path_offset: Largest distance of the reference from the plane [m].
        path_t: Times of the reference's samples [s], (P,), if known.
        zero_curves: Sign changes of :math:`\det J_{vs}` between reached nodes,
            curves in plane coordinates (N, 2) [m] (none unless square).
        iterations: IK steps of the continuation.
    """

    grid: PlaneGrid
    q: np.ndarray
    reached: np.ndarray
    det_JJt: np.ndarray
    det_Jvs: np.ndarray
    det_HPH: np.ndarray
    square: bool
    joints: tuple[str, ...]
    axes: tuple[str, ...]
    xi: np.ndarray
    rotation: np.ndarray | None
    path_uv: np.ndarray
    path_offset: float
    zero_curves: list[np.ndarray] = field(default_factory=list)
    iterations: int = 0
    path_t: np.ndarray | None = None

    @property
    def measure(self) -> str:
        """The algorithmic measure's name: ``"det_Jvs"`` (square) or ``"det_HPH"``."""
        return "det_Jvs" if self.square else "det_HPH"

    @property
    def algorithmic(self) -> np.ndarray:
        """The algorithmic measure's field (N, N): ``det_Jvs`` or ``det_HPH``."""
        return self.det_Jvs if self.square else self.det_HPH

    def __repr__(self) -> str:
        n = self.reached.size
        return (
            f"PlaneMap({self.grid.plane.describe()}, {self.grid.us.size} x {self.grid.vs.size} "
            f"nodes, {int(self.reached.sum())} of {n} reached)"
        )


def experiment_plane_map(
    experiment: Experiment, resolution: int = PLANE_RESOLUTION, extent: float = PLANE_EXTENT
) -> PlaneMap:
    """The plane map of an experiment's reference path (:func:`plane_map`).

    The path sampled from 0 to its duration (at least 201 samples, 100 per
    second), its axes outside the task at the initial tip's; the rotation held
    that of the path at its start; an arc's plane its own; the base at the
    static equilibrium of the initial configuration (``experiment.xi_eq``).
    """
    from ..recording.tip import tip_world, to_world

    exp = experiment
    robot = exp.robot
    duration = float(exp.path.duration)
    t = np.linspace(0.0, duration, max(201, int(np.ceil(duration * 100.0)) + 1))
    fill = tip_world(robot, exp.xi_eq[None, :], exp.q0[None, :])[0]
    P = to_world(robot, sample_many(exp.path, t)[0], fill)
    rotation = exp.path.reference(0.0)[2] if robot.task.orientation_axes else None
    plane = getattr(exp.path, "plane", None)
    arc_axes = None if plane is None else tuple(robot.task.axes[i] for i in plane)
    return plane_map(robot, P, exp.q0, exp.xi_eq, rotation=rotation, arc_axes=arc_axes,
                     resolution=resolution, extent=extent, times=t)  # fmt: skip


def check_task(robot: Robot) -> None:
    """A task a plane map can be drawn for: two or three position axes, a reachable
    constraint (7) (``k <= n - m``)."""
    axes = list(robot.task.axes)
    if len(robot.task.position_axes) < 2:
        raise SingularityMapError(
            f"a plane map needs at least two position axes (x, y, z) in the task, got {axes}"
        )
    if robot.k > robot.n - robot.m:
        raise SingularityMapError(
            f"J_vs = [J; H_bm] has {robot.m + robot.k} rows and only {robot.n} columns: "
            f"the vibration suppression constraint (7) cannot be met in any configuration "
            f"(expected k <= n - m = {robot.n - robot.m})"
        )


def plane_map(
    robot: Robot,
    positions: np.ndarray,
    q0: np.ndarray,
    xi: np.ndarray,
    *,
    rotation: np.ndarray | None = None,
    arc_axes: tuple[str, str] | None = None,
    resolution: int = PLANE_RESOLUTION,
    extent: float = PLANE_EXTENT,
    times: np.ndarray | None = None,
) -> PlaneMap:
    """The plane map of a path (see the module).

    Args:
        robot: The robot: a task with two or three position axes.
        positions: The reference path's world positions (P, 3) [m], from its start.
        q0: Initial arm configuration [rad or m], at (or next to) the path's start.
        xi: Base coordinates held at every node [m or rad], (k,).
        rotation: World rotation to hold on the task's orientation axes (3, 3).
        arc_axes: The two axes of an arc's plane, if the path is an arc.
        resolution: Nodes along each side of the grid (at least 16).
        extent: Side of the grid over the path's larger extent (at least 1).
        times: Times of the path's samples [s] (P,), for :func:`along_path`.

    Raises:
        SingularityMapError: A task without two position axes, ``k > n - m``,
            a bad resolution or extent, no rotation for an oriented task, or an
            IK that does not reach the path's start from ``q0``.
    """
    check_task(robot)
    _check_grid(resolution, extent)
    if robot.task.orientation_axes and rotation is None:
        raise SingularityMapError(
            f"rotation: the task {list(robot.task.axes)} has orientation axes; expected the "
            "rotation to hold"
        )
    P = np.asarray(positions, dtype=float).reshape(-1, 3)
    plane = path_plane(P, robot.task.position_axes, arc_axes)
    grid = plane_grid(plane, plane.coordinates(P), resolution, extent)
    q0 = robot.check_arm(q0, "q0")
    ik = DampedIK(robot, xi, rotation)
    cont = continue_over_grid(ik, grid.points, grid.start, q0)
    if not cont.reached[grid.start]:
        raise SingularityMapError(
            "the IK does not reach the path's start from the initial configuration "
            f"(start {grid.points[grid.start].round(4).tolist()} m)"
        )
    pmap = _measured(robot, grid, cont, np.asarray(xi, dtype=float), rotation, P)
    if times is None:
        return pmap
    return dataclasses.replace(pmap, path_t=np.asarray(times, dtype=float).reshape(-1))


def _check_grid(resolution: int, extent: float) -> None:
    if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)):
        raise SingularityMapError(f"resolution: expected an integer, got {resolution!r}")
    if resolution < 16:
        raise SingularityMapError(f"resolution: expected at least 16 grid nodes, got {resolution}")
    if not (np.isfinite(extent) and extent >= 1.0):
        raise SingularityMapError(
            f"extent: expected a factor of at least 1 (the map covers the path), got {extent}"
        )


def _measured(
    robot: Robot,
    grid: PlaneGrid,
    cont: Continuation,
    xi: np.ndarray,
    rotation: np.ndarray | None,
    P: np.ndarray,
) -> PlaneMap:
    """The measures at the reached nodes of a continuation, and the zero curves of det J_vs."""
    shape = cont.reached.shape
    fields = {key: np.full(shape, np.nan) for key in ("det_JJt", "det_Jvs", "det_HPH")}
    Q = cont.q[cont.reached]
    sampler = Sampler(robot, np.zeros(robot.n), np.arange(robot.n), xi)
    J, H = sampler.couplings(Q)
    fields["det_JJt"][cont.reached] = np.linalg.det(J @ np.swapaxes(J, 1, 2))
    fields["det_HPH"][cont.reached] = np.linalg.det(projected_coupling(J, H) @ np.swapaxes(H, 1, 2))
    curves = []
    if robot.n == robot.m + robot.k:
        fields["det_Jvs"][cont.reached] = np.linalg.det(np.concatenate((J, H), axis=1))
        curves = sign_changes(grid, fields["det_Jvs"])
    plane = grid.plane
    return PlaneMap(
        grid=grid,
        q=cont.q,
        reached=cont.reached,
        **fields,
        square=robot.n == robot.m + robot.k,
        joints=tuple(robot.arm_joints),
        axes=tuple(robot.task.axes),
        xi=xi.copy(),
        rotation=None if rotation is None else np.array(rotation, dtype=float),
        path_uv=plane.coordinates(P),
        path_offset=float(np.max(np.abs(plane.distance(P)))) if len(P) else 0.0,
        zero_curves=curves,
        iterations=cont.iterations,
    )


def sign_changes(grid: PlaneGrid, field: np.ndarray) -> list[np.ndarray]:
    """Zero curves of a signed field on a grid (marching squares over the finite nodes),
    in plane coordinates (N, 2) [m]."""
    Z = np.ma.masked_invalid(field)
    if Z.count() < 4:
        return []
    gen = contourpy.contour_generator(grid.us, grid.vs, Z, line_type=contourpy.LineType.Separate)
    return [np.asarray(c, dtype=float) for c in gen.lines(0.0) if len(c) >= 2]


def along_path(pmap: PlaneMap, values: np.ndarray) -> np.ndarray:
    """A field of the map at the reference's samples (P,), bilinear between the four nodes
    around each (``nan`` where one of them is not reached, or outside the grid)."""
    g = pmap.grid
    h = g.spacing
    fi = (pmap.path_uv[:, 0] - g.us[0]) / h
    fj = (pmap.path_uv[:, 1] - g.vs[0]) / h
    inside = (fi >= 0) & (fi <= g.us.size - 1) & (fj >= 0) & (fj <= g.vs.size - 1)
    i = np.clip(np.floor(fi).astype(int), 0, g.us.size - 2)
    j = np.clip(np.floor(fj).astype(int), 0, g.vs.size - 2)
    a, b = fi - i, fj - j
    out = (
        (1 - a) * (1 - b) * values[j, i]
        + a * (1 - b) * values[j, i + 1]
        + (1 - a) * b * values[j + 1, i]
        + a * b * values[j + 1, i + 1]
    )
    return np.where(inside, out, np.nan)


def reference_crossings(pmap: PlaneMap) -> np.ndarray:
    """Times [s] where the map's :math:`\\det J_{vs}` changes sign along the reference
    (:func:`along_path`, :func:`~trep_pin.rollout.sign_changes`); none unless
    :math:`J_{vs}` is square, the sample times are known and the reference lies in the plane."""
    from ..rollout import sign_changes

    if not pmap.square or pmap.path_t is None or pmap.path_offset > 1e-6:
        return np.empty(0)
    return sign_changes(pmap.path_t, along_path(pmap, pmap.det_Jvs))
