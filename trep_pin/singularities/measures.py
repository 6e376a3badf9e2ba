r"""The fields of a map, sampled over configurations of the free joints.

:class:`Sampler` evaluates :math:`J`, :math:`H_{bm}` and the tip position in
batches, the base at the coordinates :math:`\xi` it is given (default: the
unloaded rest, :math:`\xi = 0`); :class:`Measures` turns them into
:math:`\det J_{vs}` (eq. 8), :math:`\det(H_{bm} P H_{bm}^T)`,
:math:`\det(JJ^T)`, :math:`\det J_{free}` and the residuals (minors) whose
squares sum to the non-negative ones (Cauchy–Binet).
"""

from __future__ import annotations

import itertools

import numpy as np

from ..kinematics import update
from ..robot import Robot


class Sampler:
    r"""Batch evaluation of a robot's Jacobians over configurations of the free joints.

    Args:
        robot: The robot.
        q_fixed: Arm configuration (n,) [rad or m] whose held joints are kept;
            its values at ``free`` are replaced by each sample's.
        free: Indices of the free arm joints (m,), in arm order.
        xi: The base coordinates of every sample (k,) [m or rad]; default:
            the unloaded rest, :math:`\xi = 0`.
    """

    def __init__(
        self,
        robot: Robot,
        q_fixed: np.ndarray,
        free: np.ndarray,
        xi: np.ndarray | None = None,
    ):
        self.robot = robot
        self.xi = np.zeros(robot.k) if xi is None else np.asarray(xi, dtype=float).reshape(-1)
        self.model = robot.model
        self.data = robot.model.createData()
        self.free = free
        self.q_template = q_fixed.copy()
        self.x_template = robot.full_q(self.xi, q_fixed)
        self.rows = np.array(robot.task.rows)
        self._xcols = robot.arm_q[free]

    def q(self, F: np.ndarray) -> np.ndarray:
        """Arm configurations (N, n) from free-joint values (N, m)."""
        Q = np.tile(self.q_template, (F.shape[0], 1))
        Q[:, self.free] = F
        return Q

    def jacobians(self, F: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``J`` (N, m, n), ``H_bm`` (N, k, n) and tip positions (N, m) [m] at free-joint
        values (N, m), the base at ``xi`` (one Pinocchio update each); a task of position
        axes only."""
        J, H, P = self._frames(F)
        return J, H, P[:, self.rows]

    def couplings(self, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``J`` (N, m, n) and ``H_bm`` (N, k, n) at free-joint values, any task axes."""
        return self._frames(F)[:2]

    def _frames(self, F: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``J``, ``H_bm`` and the task frame's world positions (N, 3) at free-joint values."""
        r, model, data = self.robot, self.model, self.data
        X = np.tile(self.x_template, (F.shape[0], 1))
        X[:, self._xcols] = F
        nv = model.nv
        J6 = np.empty((F.shape[0], 6, nv))
        M = np.empty((F.shape[0], nv, nv))
        P = np.empty((F.shape[0], 3))
        fid = r.frame_id
        for i, x in enumerate(X):
            T, J6[i], M[i] = update(model, data, x, fid)
            P[i] = T.translation
        return J6[:, self.rows][:, :, r.arm_v], M[:, r.base_v][:, :, r.arm_v], P

    def tips(self, Q: np.ndarray) -> np.ndarray:
        """Tip positions (N, m) [m] of arm configurations (N, n), base at ``xi``."""
        r = self.robot
        return np.array([r.tip_position(self.xi, q) for q in Q]).reshape(Q.shape[0], r.m)


def _minors(A: np.ndarray, size: int) -> np.ndarray:
    """All ``size x size`` column minors of a stack of ``size x c`` matrices, (N, C(c, size))."""
    cols = list(itertools.combinations(range(A.shape[2]), size))
    if len(cols) == 1:
        return np.linalg.det(A)[:, None]
    return np.stack([np.linalg.det(A[:, :, list(c)]) for c in cols], axis=1)


def projected_coupling(J: np.ndarray, H: np.ndarray) -> np.ndarray:
    r""":math:`H_{bm} P`, :math:`P = I - J^+ J` (the null-space projector of ``J``).

    Args:
        J: Task Jacobians, a stack (N, m, n).
        H: Couplings :math:`H_{bm}`, a stack (N, k, n).

    Returns:
        :math:`H_{bm} P`, a stack (N, k, n): zero where the base coupling is
        unreachable by self-motion; :math:`\det(H_{bm} P H_{bm}^T)` is the
        general algorithmic measure.
    """
    n = J.shape[2]
    P = np.eye(n) - np.linalg.pinv(J) @ J
    return H @ P


class Measures:
    r"""The scalar fields and residuals of one map, as functions of the free joints.

    Args:
        sampler: The map's sampler.
        square: Whether :math:`J_{vs}` is square (``n = m + k``): the
            algorithmic field is then :math:`\det J_{vs}`, otherwise
            :math:`\det(H_{bm} P H_{bm}^T)`.
    """

    def __init__(self, sampler: Sampler, square: bool):
        self.s = sampler
        self.square = square
        self.m = sampler.robot.m
        self.k = sampler.robot.k

    def all(self, F: np.ndarray) -> dict[str, np.ndarray]:
        """Every field at free-joint values (N, m), and the tip positions ``"tip"`` (N, m)."""
        J, H, tip = self.s.jacobians(F)
        out = {
            "tip": tip,
            "kinematic": np.linalg.det(J @ np.swapaxes(J, 1, 2)),
            "free": np.linalg.det(J[:, :, self.s.free]),
        }
        if self.square:
            out["algorithmic"] = np.linalg.det(np.concatenate((J, H), axis=1))
        else:
            HP = projected_coupling(J, H)
            out["algorithmic"] = np.linalg.det(HP @ np.swapaxes(H, 1, 2))
        return out

    def det_Jvs(self, F: np.ndarray) -> np.ndarray:
        r""":math:`\det J_{vs}` (eq. 8) at free-joint values (N, m); ``J_vs`` must be square."""
        J, H, _ = self.s.jacobians(F)
        return np.linalg.det(np.concatenate((J, H), axis=1))

    def det_free(self, F: np.ndarray) -> np.ndarray:
        r""":math:`\det J_{free}` at free-joint values (N, m): zero on the fold curves."""
        J, _, _ = self.s.jacobians(F)
        return np.linalg.det(J[:, :, self.s.free])

    def kinematic_residual(self, F: np.ndarray) -> np.ndarray:
        """The ``m x m`` minors of ``J``: their squares sum to det(J Jᵀ)."""
        J, _, _ = self.s.jacobians(F)
        return _minors(J, self.m)

    def algorithmic_residual(self, F: np.ndarray) -> np.ndarray:
        """The ``k x k`` minors of ``H_bm P``: their squares sum to det(H_bm P H_bmᵀ)."""
        J, H, _ = self.s.jacobians(F)
        return _minors(projected_coupling(J, H), self.k)
