r""":meth:`Robot.kinematics <trep_pin.robot.Robot.kinematics>` of B configurations at once.

The Pinocchio update (joint Jacobians, frame placement, CRBA) runs once per
member, on the member's own model and data; everything after it runs on
arrays over the batch, operation for operation as
:meth:`~trep_pin.robot.Robot.kinematics` does it for one: the closed forms
of :mod:`trep_pin.linalg` elementwise, the matrix products as stacked
``matmul`` (one product per member, the one a single run computes), so each
member's numbers are those of its run alone (``tests/test_batch.py``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ..kinematics import Kinematics, update
from ..linalg import fast_index
from ..redundancy import algorithmic_measure, minor_columns
from ..robot import Robot

__all__ = ["BatchKinematics", "KinematicsBatch", "dets", "mat_vec"]


def mat_vec(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``A[b] @ x[b]`` for every member: (B, r, c) and (B, c) -> (B, r)."""
    return np.matmul(A, x[:, :, None])[:, :, 0]


def dets(A: np.ndarray) -> np.ndarray:
    """:func:`trep_pin.linalg.det` of each member's square matrix, (B, n, n) -> (B,):
    the same closed forms up to 3 x 3, ``numpy.linalg.det`` beyond."""
    n = A.shape[-1]
    if n == 1:
        return A[:, 0, 0].copy()
    if n == 2:
        return A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]
    if n == 3:
        a, b, c = A[:, 0, 0], A[:, 0, 1], A[:, 0, 2]
        d, e, f = A[:, 1, 0], A[:, 1, 1], A[:, 1, 2]
        g, h, i = A[:, 2, 0], A[:, 2, 1], A[:, 2, 2]
        return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    return np.linalg.det(A)


class BatchKinematics(NamedTuple):
    """The fields of :class:`~trep_pin.kinematics.Kinematics` with a leading batch axis."""

    xi: np.ndarray
    dxi: np.ndarray
    q: np.ndarray
    p: np.ndarray
    J: np.ndarray
    J_base: np.ndarray
    H_b: np.ndarray
    H_bm: np.ndarray
    H_m: np.ndarray
    K_b: np.ndarray
    D_b: np.ndarray
    det_JJt: np.ndarray
    J_vs: np.ndarray | None
    det_Jvs: np.ndarray
    n_b: np.ndarray | None
    as_measure: np.ndarray
    R: np.ndarray

    def member(self, b: int) -> Kinematics:
        """Member ``b``'s :class:`~trep_pin.kinematics.Kinematics` (what its run computes)."""
        return Kinematics(
            self.xi[b].copy(),
            self.dxi[b].copy(),
            self.q[b].copy(),
            self.p[b].copy(),
            self.J[b],
            self.J_base[b],
            self.H_b[b],
            self.H_bm[b],
            self.H_m[b],
            self.K_b[b],
            self.D_b[b],
            float(self.det_JJt[b]),
            None if self.J_vs is None else self.J_vs[b],
            float(self.det_Jvs[b]),
            None if self.n_b is None else self.n_b[b].copy(),
            float(self.as_measure[b]),
            self.R[b].copy(),
        )


class KinematicsBatch:
    """The kinematics of members that share a robot's structure (joints, task, frame).

    Args:
        robots: Each member's robot (its own model: masses may differ).
    """

    def __init__(self, robots: list[Robot]):
        r = robots[0]
        self.robots = robots
        self.n, self.m, self.k, self.nv = r.n, r.m, r.k, r.model.nv
        self.frame_id = r.frame_id
        self.rows = fast_index(np.array(r.task.rows))
        self.bv, self.av = fast_index(r.base_v), fast_index(r.arm_v)
        self.oriented = bool(r.task.orientation_axes)
        self.square = r.n == r.m + r.k
        self.K_b = np.stack([x.K_b for x in robots])
        self.D_b = np.stack([x.D_b for x in robots])
        n, m = self.n, self.m
        self.signs = self.minors = None
        self.cofactors = n == m + 1 and m <= 2  # _cofactors
        if n == m + 1 and m > 2:  # Robot.kinematics: the minors of the frame Jacobian at once
            self.signs = (-1.0) ** (m + np.arange(n))
            rows = np.arange(6)[self.rows]
            cols = np.arange(self.nv)[self.av][minor_columns(n)]
            self.minors = rows[None, :, None] * self.nv + cols[:, None, :]

    def pinocchio(self, members: np.ndarray, X: np.ndarray):
        """Frame Jacobians (B, 6, nv), mass matrices (B, nv, nv), tip positions and rotations
        of ``members`` at their configurations ``X`` (B, nq): one update each."""
        B, nv, fid = members.shape[0], self.nv, self.frame_id
        J6 = np.empty((B, 6, nv))
        M = np.empty((B, nv, nv))
        placements = np.empty((B, 4, 4))  # one accessor call, not translation and rotation
        robots = self.robots
        for j, (b, x) in enumerate(zip(members.tolist(), X)):
            r = robots[b]
            T, J6[j], M[j] = update(r.model, r.data, x, fid)
            placements[j] = T.homogeneous
        return J6, M, placements[:, :3, 3], np.ascontiguousarray(placements[:, :3, :3])

    def __call__(self, members: np.ndarray, X: np.ndarray, xi_eq: np.ndarray) -> BatchKinematics:
        r"""The kinematics of ``members`` at ``X`` (B, nq), :math:`\Delta\xi` from ``xi_eq``."""
        J6, M, pos, rot = self.pinocchio(members, X)
        bv, av = self.bv, self.av
        Jt = J6[:, self.rows]
        J = Jt[:, :, av]
        H_bm = M[:, bv][:, :, av]
        n_b = None
        if self.signs is not None:
            n_b = self.signs * np.linalg.det(J6.reshape(J6.shape[0], -1)[:, self.minors])
            det_JJt = _dots(n_b, n_b)
        else:
            if self.cofactors:
                n_b = _cofactors(J)
            det_JJt = dets(np.matmul(J, J.transpose(0, 2, 1)))
        if self.square:
            J_vs = np.concatenate((J, H_bm), axis=1)
            if self.signs is not None:
                det_Jvs = _dots(H_bm[:, 0], n_b)
            else:
                det_Jvs = dets(J_vs)
            as_measure = np.abs(det_Jvs)
        else:
            J_vs, det_Jvs = None, np.full(J.shape[0], np.nan)
            as_measure = np.array([algorithmic_measure(J[i], H_bm[i]) for i in range(J.shape[0])])
        if self.oriented:
            logs = np.array([pin.log3(R) for R in rot])
            p = np.concatenate((pos, logs), axis=1)[:, self.rows]
        else:
            p = pos[:, self.rows]
        xi = X[:, bv]
        return BatchKinematics(
            xi,
            xi - xi_eq,
            X[:, av],
            p,
            J,
            Jt[:, :, bv],
            M[:, bv][:, :, bv],
            H_bm,
            M[:, av][:, :, av],
            self.K_b[members],
            self.D_b[members],
            det_JJt,
            J_vs,
            det_Jvs,
            n_b,
            as_measure,
            rot,
        )


def _cofactors(J: np.ndarray) -> np.ndarray:
    """:func:`~trep_pin.redundancy.cofactor_null_vector` of each member's ``J`` (B, m, m+1),
    ``m`` 1 or 2 (beyond, :class:`KinematicsBatch` takes the frame Jacobian's minors)."""
    if J.shape[1] == 2:
        a, b, c = J[:, 0, 0], J[:, 0, 1], J[:, 0, 2]
        d, e, f = J[:, 1, 0], J[:, 1, 1], J[:, 1, 2]
        return np.stack((b * f - c * e, c * d - a * f, a * e - b * d), axis=1)
    return np.stack((-J[:, 0, 1], J[:, 0, 0]), axis=1)


def _dots(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a[i] @ b[i]`` of each member, on arrays of its own as its run has them (NumPy's
    dot of a view into a stack may sum in another order)."""
    return np.array([x.copy() @ y.copy() for x, y in zip(a, b)])
