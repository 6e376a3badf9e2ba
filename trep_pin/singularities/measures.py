r"""The fields of a map, sampled over configurations of the free joints.

:class:`_Sampler` evaluates :math:`J`, :math:`H_{bm}` and the tip position in
batches, the base at equilibrium :math:`\xi_{eq}`; :class:`_Measures` turns
them into :math:`\det J_{vs}` (eq. 8), :math:`\det(H_{bm} P H_{bm}^T)`,
:math:`\det(JJ^T)`, :math:`\det J_{free}` and the residuals (minors) whose
squares sum to the non-negative ones (Cauchy–Binet).
"""

from __future__ import annotations

import itertools

import numpy as np
import pinocchio as pin

from ..robot import Robot


class _Sampler:
    """Batch evaluation of a robot's Jacobians over configurations of the free joints."""

    def __init__(self, robot: Robot, q_fixed: np.ndarray, free: np.ndarray, xi=None):
        """``xi``: the base coordinates of every sample (default: the unloaded rest)."""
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
        values (N, m), the base at ``xi`` (one Pinocchio update each)."""
        r, model, data = self.robot, self.model, self.data
        X = np.tile(self.x_template, (F.shape[0], 1))
        X[:, self._xcols] = F
        nv = model.nv
        J6 = np.empty((F.shape[0], 6, nv))
        M = np.empty((F.shape[0], nv, nv))
        P = np.empty((F.shape[0], 3))
        fid, world = r.frame_id, pin.LOCAL_WORLD_ALIGNED
        for i, x in enumerate(X):
            J6[i] = pin.computeFrameJacobian(model, data, x, fid, world)  # and the placement
            P[i] = data.oMf[fid].translation
            M[i] = pin.crba(model, data, x)
        return J6[:, self.rows][:, :, r.arm_v], M[:, r.base_v][:, :, r.arm_v], P[:, self.rows]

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


def _projected_coupling(J: np.ndarray, H: np.ndarray) -> np.ndarray:
    r""":math:`H_{bm} P`, :math:`P = I - J^+ J` (the null-space projector of ``J``)."""
    n = J.shape[2]
    P = np.eye(n) - np.linalg.pinv(J) @ J
    return H @ P


class _Measures:
    """The scalar fields and residuals of one map, as functions of the free joints."""

    def __init__(self, sampler: _Sampler, square: bool):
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
            HP = _projected_coupling(J, H)
            out["algorithmic"] = np.linalg.det(HP @ np.swapaxes(H, 1, 2))
        return out

    def det_Jvs(self, F: np.ndarray) -> np.ndarray:
        J, H, _ = self.s.jacobians(F)
        return np.linalg.det(np.concatenate((J, H), axis=1))

    def det_free(self, F: np.ndarray) -> np.ndarray:
        J, _, _ = self.s.jacobians(F)
        return np.linalg.det(J[:, :, self.s.free])

    def kinematic_residual(self, F: np.ndarray) -> np.ndarray:
        """The ``m x m`` minors of ``J``: their squares sum to det(J Jᵀ)."""
        J, _, _ = self.s.jacobians(F)
        return _minors(J, self.m)

    def algorithmic_residual(self, F: np.ndarray) -> np.ndarray:
        """The ``k x k`` minors of ``H_bm P``: their squares sum to det(H_bm P H_bmᵀ)."""
        J, H, _ = self.s.jacobians(F)
        return _minors(_projected_coupling(J, H), self.k)
