r"""The linear forms the resolvers share: the pseudoinverse, the null-space projector
and basis, the adjugate and the general exact solution (``docs/method.md``,
sections 3 and 4).

Each works on plain arrays; the resolvers apply them to the kinematics of a
control step.
"""

from __future__ import annotations

import functools

import numpy as np

from .. import linalg

__all__ = [
    "adjugate_apply",
    "identity",
    "null_basis",
    "nullspace_projector",
    "pinv_apply",
    "projector_form",
]


def pinv_apply(J: np.ndarray, v: np.ndarray, JJt: np.ndarray | None = None) -> np.ndarray:
    r""":math:`J^+ v` for a wide matrix ``J`` (minimum-norm solution of ``J x = v``).

    Uses :math:`J^T (J J^T)^{-1} v`; falls back to least squares when
    :math:`J J^T` is singular (exactly at a kinematic singularity).

    Args:
        J: Wide matrix (m, n).
        v: Vector (m,).
        JJt: :math:`J J^T`, when already computed (``J @ J.T``).
    """
    try:
        return J.T @ linalg.solve(J @ J.T if JJt is None else JJt, v)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(J, v, rcond=None)[0]


def nullspace_projector(J: np.ndarray, JJt: np.ndarray | None = None) -> np.ndarray:
    r""":math:`P = I - J^+ J`, the orthogonal projector onto the null space of ``J``.

    Uses :math:`J^+ J = J^T (J J^T)^{-1} J`; falls back to the SVD-based
    pseudoinverse when ``J`` loses rank.

    Args:
        J: Wide matrix (m, n).
        JJt: :math:`J J^T`, when already computed (``J @ J.T``).
    """
    try:
        return identity(J.shape[1]) - J.T @ linalg.solve(J @ J.T if JJt is None else JJt, J)
    except np.linalg.LinAlgError:
        return identity(J.shape[1]) - np.linalg.pinv(J) @ J


@functools.lru_cache(maxsize=16)
def identity(n: int) -> np.ndarray:
    """The identity of size ``n``, made once (read-only)."""
    eye = np.eye(n)
    eye.flags.writeable = False
    return eye


def null_basis(J: np.ndarray) -> np.ndarray:
    r"""Orthonormal basis ``N`` (n, n - m) of the null space of a wide ``J`` (m, n).

    The last ``n - m`` right singular vectors: :math:`JN = 0`,
    :math:`N^TN = I`, :math:`NN^T = P`.  Used where the rank of
    :math:`H_{bm}P` must be known exactly (``k > n - m``): :math:`H_{bm}N`
    has ``n - m`` columns, where :math:`H_{bm}P` has spurious singular
    values of rounding size.
    """
    return np.linalg.svd(J)[2][J.shape[0] :].T


def adjugate_apply(A: np.ndarray, y: np.ndarray, det: float | None = None) -> np.ndarray:
    r""":math:`\mathrm{adj}(A)\, y` for a square ``A`` (:math:`\det A\; A^{-1} y`).

    Defined and smooth through singular ``A`` too: there it uses the SVD,
    :math:`\mathrm{adj}(U\Sigma V^T) = \det(UV^T)\, V\,\mathrm{adj}(\Sigma)\,U^T`
    with :math:`\mathrm{adj}(\Sigma)_{ii} = \prod_{j \ne i}\sigma_j`.

    Args:
        A: Square matrix (n, n).
        y: Vector (n,).
        det: :math:`\det A`, when already known.
    """
    if det is None:
        det = linalg.det(A)
    if det != 0.0:
        try:
            return det * linalg.lu_solve(A, y)
        except np.linalg.LinAlgError:
            pass
    U, sig, Vt = np.linalg.svd(A)
    others = np.array([np.prod(np.delete(sig, i)) for i in range(sig.size)])
    return np.linalg.det(U @ Vt) * (Vt.T @ (others * (U.T @ y)))


def projector_form(J: np.ndarray, H_bm: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
    r""":math:`J^+ v + (H_{bm}P)^+ (w - H_{bm}J^+ v)`, the general exact solution.

    Args:
        J: Task Jacobian (m, n), ``n > m``.
        H_bm: Inertia coupling (k, n).
        v: Task velocity :math:`v_{ref}` [m/s], (m,).
        w: Target of eq. (7), :math:`G_b\Delta\xi` [N s], (k,).

    Returns:
        The joint velocities, (n,); ``inf`` where ``k <= n - m`` and
        :math:`H_{bm}PH_{bm}^T` is singular (an algorithmic singularity).
    """
    m, n = J.shape
    k = H_bm.shape[0]
    JJt = J @ J.T  # for J^+ v and P
    dq_t = pinv_apply(J, v, JJt)
    r = w - H_bm @ dq_t
    if k <= n - m:
        PH = nullspace_projector(J, JJt) @ H_bm.T
        try:
            return dq_t + PH @ linalg.lu_solve(H_bm @ PH, r)
        except np.linalg.LinAlgError:
            return np.full(n, np.inf)
    N = null_basis(J)  # (H_bm P)^+ = N (H_bm N)^+, of rank n - m exactly
    return dq_t + N @ np.linalg.lstsq(H_bm @ N, r, rcond=None)[0]
