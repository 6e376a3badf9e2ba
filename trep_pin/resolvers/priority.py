r"""Two more laws from the literature: the reaction null space with the base first, and
the weighted pseudoinverse (``docs/method.md``, §3.10).

* ``rns`` (task priority, after Nenchev's reaction null space): the base momentum
  target of eq. (7) first, tracking in what is left,

  .. math:: \dot q = H_{bm}^+ w + (J P_b)^+ (v_{ref} - J H_{bm}^+ w), \qquad
            P_b = I - H_{bm}^+ H_{bm}, \quad w = G_b\Delta\xi .

  :math:`H_{bm}\dot q = w` holds wherever :math:`H_{bm}` has full row rank;
  tracking holds where :math:`JP_b` has full row rank (``n - k >= m``),
  in the least-squares sense otherwise.  The reverse of ``exact``'s priority.
  With ``rows: angular`` only the rows of rotational base coordinates are
  held first (the orientation-only variant for rotational bases); the other
  base rows then get no suppression.
* ``wpinv``: tracking by the weighted pseudoinverse, the least
  :math:`\dot q^T W \dot q` among the joint velocities that track,
  :math:`J_W^+ = W^{-1}J^T (JW^{-1}J^T)^{-1}`, plus the damped vibration
  suppression of ``pinv_sc`` in the same metric,
  :math:`\dot q_n = P_W W^{-1} H_{bm}^T (H_{bm} P_W W^{-1} H_{bm}^T + \lambda^2 I)^{-1} w`,
  :math:`P_W = I - J_W^+ J` (so :math:`J\dot q_n = 0`); a heavy weight makes a
  joint move less.
"""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import ResolverError
from ..kinematics import Kinematics
from ..robot import Robot
from .base import Gains, Resolution, Resolver, check_redundancy
from .registry import register_resolver

ROWS = ("all", "angular")


@register_resolver("rns")
class ReactionNullSpace(Resolver):
    r"""The base-momentum target of eq. (7) first, tracking in its null space (reaction
    null space; see :mod:`trep_pin.resolvers.priority`).

    Args:
        rows: ``all`` base rows first, or ``angular`` (the rotational base
            coordinates only).
    """

    def __init__(self, rows: str = "all"):
        if rows not in ROWS:
            raise ResolverError(
                f"rns: rows must be one of {list(ROWS)}, got {rows!r}", field="params"
            )
        self.rows = rows
        self._rows = None

    def setup(self, robot: Robot, control_period: float, gains: Gains) -> None:
        super().setup(robot, control_period, gains)
        check_redundancy(robot, "rns", required=False)
        if self.rows == "angular":
            keep = [i for i, j in enumerate(robot.base_joints) if not robot.is_prismatic(j)]
            if not keep:
                raise ResolverError(
                    f"rns: rows 'angular' needs a rotational base coordinate; the base joints "
                    f"{list(robot.base_joints)} are all prismatic",
                    field="params",
                )
            self._rows = np.array(keep)
        else:
            self._rows = np.arange(robot.k)

    def solve(self, kin: Kinematics, v_ref, ref) -> Resolution:
        H = kin.H_bm[self._rows]
        w = (self.gains.G_b @ kin.dxi)[self._rows]
        H_pinv = np.linalg.pinv(H)
        dq_b = H_pinv @ w
        P_b = np.eye(kin.n) - H_pinv @ H
        dq = dq_b + np.linalg.pinv(kin.J @ P_b) @ (v_ref - kin.J @ dq_b)
        return Resolution(dq)


def weight_matrix(weights, n: int, who: str = "wpinv") -> np.ndarray:
    """``weights`` (n positive numbers, or an n x n symmetric positive definite matrix)
    as a matrix.

    Raises:
        ResolverError: The wrong size, or not positive definite (``field="params"``).
    """
    W = np.asarray(weights, dtype=float)
    if W.ndim == 1:
        if W.shape != (n,):
            raise ResolverError(
                f"{who}: weights: expected {n} numbers (one per arm joint) or an {n}x{n} "
                f"matrix, got {W.shape[0]} numbers",
                field="params",
            )
        W = np.diag(W)
    if W.shape != (n, n):
        raise ResolverError(
            f"{who}: weights: expected {n} numbers or an {n}x{n} matrix, got shape {W.shape}",
            field="params",
        )
    if not np.all(np.isfinite(W)) or not np.allclose(W, W.T, rtol=1e-12, atol=0.0):
        raise ResolverError(f"{who}: weights: expected a finite symmetric matrix", field="params")
    if np.linalg.eigvalsh(W).min() <= 0.0:
        raise ResolverError(
            f"{who}: weights: expected a positive definite matrix (every weight > 0), "
            f"smallest eigenvalue {np.linalg.eigvalsh(W).min():.3g}",
            field="params",
        )
    return W


@register_resolver("wpinv")
class WeightedPinv(Resolver):
    r"""Weighted-pseudoinverse tracking with damped vibration suppression in the same
    metric (see :mod:`trep_pin.resolvers.priority`).

    Args:
        weights: The joint weights: ``None`` (all 1), n positive numbers, or an
            n x n symmetric positive definite matrix [per (rad/s)^2].
        lam: :math:`\lambda` of the suppression, in the unit of :math:`H_{bm}`
            (kg m for a translating base).
    """

    def __init__(self, weights=None, lam: float = 1.0e-3):
        if not (isinstance(lam, (int, float)) and math.isfinite(lam) and lam > 0):
            raise ResolverError(
                f"wpinv: lam must be a positive number, got {lam!r}", field="params"
            )
        self.weights = weights
        self.lam = float(lam)
        self._W_inv = None

    def setup(self, robot: Robot, control_period: float, gains: Gains) -> None:
        super().setup(robot, control_period, gains)
        check_redundancy(robot, "wpinv")
        W = np.eye(robot.n) if self.weights is None else weight_matrix(self.weights, robot.n)
        self._W_inv = np.linalg.inv(W)

    def solve(self, kin: Kinematics, v_ref, ref) -> Resolution:
        J, Wi = kin.J, self._W_inv
        J_w = Wi @ J.T @ np.linalg.inv(J @ Wi @ J.T)
        P_w = np.eye(kin.n) - J_w @ J
        B = P_w @ Wi @ kin.H_bm.T
        S = kin.H_bm @ B + self.lam * self.lam * np.eye(kin.k)
        dq_n = B @ np.linalg.solve(S, self.gains.G_b @ kin.dxi)
        return Resolution(J_w @ v_ref + dq_n)
