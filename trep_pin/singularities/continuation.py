r"""The arm's configuration over a plane map: a damped IK continued from the path's start.

:class:`DampedIK` solves the task for one target, the base held at given
coordinates: damped least squares (Levenberg–Marquardt with a fixed damping),

.. math:: \Delta q = J^T (J J^T + \lambda^2 I)^{-1} e, \qquad
          e = \begin{bmatrix} p^* - p \\ \log_3(R^* R^T) \end{bmatrix}_{rows},

the rows those of the task (:class:`~trep_pin.task.Task`: world-aligned
position and, on orientation axes, the world-frame rotation error, as the
run's eq. (23) feeds back), each step no longer than :data:`MAX_STEP` in
any joint and clipped to the joint limits.  A target is reached when every
position row is within :data:`TOLERANCE` [m] and every orientation row
within :data:`TOLERANCE` [rad] in at most :data:`MAX_ITERATIONS` steps.

:func:`continue_over_grid` starts from the initial configuration at the
path's start node and walks the grid ring by ring (Chebyshev distance from
the start), each node started from the configuration of its *parent*: the
node one ring in that lies on the straight line back to the start (rounded
to the grid), or, if the IK from there fails, the other neighbours one ring
in.  A node's configuration is so the one the IK reaches moving the tip
straight out from the start in grid-sized steps: for a redundant arm the
minimum-norm steps choose the self-motion as the pseudoinverse laws do at
zero deflection (``pinv``, ``pinv_sc`` with :math:`\Delta\xi = 0`).  A node
no neighbour one ring in leads to is not reached: outside the workspace,
past a joint limit, or reachable only in another configuration (another
branch of the inverse kinematics; for a redundant arm, another self-motion,
e.g. one that turns the wrist outwards to reach further).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ..robot import Robot

#: Largest task error of a reached target [m on position rows, rad on orientation rows].
TOLERANCE = 1e-9
#: Most IK steps per attempt.
MAX_ITERATIONS = 25
#: Damping :math:`\lambda` of the least squares [m or rad].
DAMPING = 1e-4
#: Largest change of one joint in one IK step [rad or m].
MAX_STEP = 0.2


class DampedIK:
    r"""Damped least-squares IK of a robot's task, the base held at ``xi``.

    Args:
        robot: The robot.
        xi: Base coordinates [m or rad], (k,), held.
        rotation: The task frame's world rotation :math:`R^*` to hold on the
            orientation axes (3, 3); ``None`` for a task without them.
    """

    def __init__(self, robot: Robot, xi: np.ndarray, rotation: np.ndarray | None = None):
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.x = robot.full_q(np.asarray(xi, dtype=float), np.zeros(robot.n))
        self.rows = np.array(robot.task.rows)
        self.oriented = bool(robot.task.orientation_axes)
        self.rotation = None if rotation is None else np.array(rotation, dtype=float)
        self.lo = np.where(np.isfinite(robot.q_min), robot.q_min, -np.inf)
        self.hi = np.where(np.isfinite(robot.q_max), robot.q_max, np.inf)
        self.damping = DAMPING**2 * np.eye(robot.m)
        #: IK steps taken, all solves together.
        self.iterations = 0

    def error(self, q: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The task error ``e`` (m,) at ``q`` towards the world point ``target`` [m] and the
        task Jacobian ``J`` (m, n) there (one Pinocchio update)."""
        r, model, data = self.robot, self.model, self.data
        self.x[r.arm_q] = q
        J6 = pin.computeFrameJacobian(model, data, self.x, r.frame_id, pin.LOCAL_WORLD_ALIGNED)
        T = data.oMf[r.frame_id]
        e6 = np.zeros(6)
        e6[:3] = target - T.translation
        if self.oriented:
            e6[3:] = pin.log3(self.rotation @ T.rotation.T)
        return e6[self.rows], J6[self.rows][:, r.arm_v]

    def solve(self, q_start: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, bool]:
        """The configuration reaching ``target`` [m] from ``q_start``, and whether it does."""
        q = np.array(q_start, dtype=float)
        for _ in range(MAX_ITERATIONS + 1):
            e, J = self.error(q, target)
            if np.max(np.abs(e)) <= TOLERANCE:
                return q, True
            self.iterations += 1
            dq = J.T @ np.linalg.solve(J @ J.T + self.damping, e)
            big = float(np.max(np.abs(dq)))
            if big > MAX_STEP:
                dq *= MAX_STEP / big
            q = np.clip(q + dq, self.lo, self.hi)
        return q, False


class Continuation(NamedTuple):
    """The configurations of a grid's nodes.

    Attributes:
        q: Arm configuration of each node [rad or m], (rows, cols, n); ``nan``
            where not reached.
        reached: Whether the IK reached the node, (rows, cols).
        iterations: IK steps taken in all.
    """

    q: np.ndarray
    reached: np.ndarray
    iterations: int


def _rounded(x: float) -> int:
    """``x`` rounded to the nearest integer, halves away from zero (symmetric about 0)."""
    return int(np.sign(x) * np.floor(abs(x) + 0.5))


def ring(center: tuple[int, int], d: int, shape: tuple[int, int]) -> list[tuple[int, int]]:
    """The nodes at Chebyshev distance ``d`` from ``center`` inside a grid of ``shape``."""
    j0, i0 = center
    out = []
    for dj in range(-d, d + 1):
        steps = range(-d, d + 1) if abs(dj) == d else (-d, d)
        for di in steps:
            j, i = j0 + dj, i0 + di
            if 0 <= j < shape[0] and 0 <= i < shape[1]:
                out.append((j, i))
    return out


def parents(center: tuple[int, int], node: tuple[int, int]) -> list[tuple[int, int]]:
    """The neighbours of ``node`` one ring nearer ``center``: first the one on the straight
    line back to ``center`` (rounded), then the others by their distance from it."""
    (j0, i0), (j, i) = center, node
    dj, di = j - j0, i - i0
    d = max(abs(dj), abs(di))
    if d == 0:
        return []
    first = (j0 + _rounded(dj * (d - 1) / d), i0 + _rounded(di * (d - 1) / d))
    inner = [
        (j + a, i + b)
        for a in (-1, 0, 1)
        for b in (-1, 0, 1)
        if max(abs(dj + a), abs(di + b)) == d - 1
    ]
    return sorted(inner, key=lambda p: ((p[0] - first[0]) ** 2 + (p[1] - first[1]) ** 2, p))


def continue_over_grid(
    ik: DampedIK, targets: np.ndarray, start: tuple[int, int], q0: np.ndarray
) -> Continuation:
    """Configurations of every node of a grid, continued from ``q0`` at ``start`` (see the module).

    Args:
        ik: The IK (robot, base coordinates, held rotation).
        targets: World points of the nodes (rows, cols, 3) [m].
        start: Index ``(j, i)`` of the start node.
        q0: The configuration the continuation starts from (at or next to the start node).

    Returns:
        The configurations; the start node is not reached if the IK from ``q0``
        does not reach it (then no node is).
    """
    rows, cols = targets.shape[:2]
    Q = np.full((rows, cols, ik.robot.n), np.nan)
    reached = np.zeros((rows, cols), dtype=bool)
    before = ik.iterations
    q, ok = ik.solve(q0, targets[start])
    if ok:
        Q[start], reached[start] = q, True
        far = max(start[0], rows - 1 - start[0], start[1], cols - 1 - start[1])
        for d in range(1, far + 1):
            for node in ring(start, d, (rows, cols)):
                for p in parents(start, node):
                    if not (0 <= p[0] < rows and 0 <= p[1] < cols) or not reached[p]:
                        continue
                    q, ok = ik.solve(Q[p], targets[node])
                    if ok:
                        Q[node], reached[node] = q, True
                        break
    return Continuation(Q, reached, ik.iterations - before)
