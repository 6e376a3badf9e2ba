r"""The null space of the task Jacobian and the algorithmic singularities of eq. (8).

:func:`cofactor_null_vector` is the smooth null vector :math:`\tilde n_b` of
eq. (21) for any arm with one degree of redundancy, :func:`algorithmic_measure`
the algorithmic-singularity measure for any ``n``, ``m``, ``k`` (it is
:math:`|\det J_{vs}|` when :math:`J_{vs}` is square).  See ``docs/method.md``.
"""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np

from . import linalg
from .exceptions import DimensionError

__all__ = ["algorithmic_measure", "cofactor_null_vector", "minor_columns"]


def cofactor_null_vector(J: np.ndarray, _cols: np.ndarray | None = None) -> np.ndarray:
    r"""Smooth null vector of an ``m x (m+1)`` matrix: its signed maximal minors.

    .. math:: \tilde n_i = (-1)^{m+i}\,\det J_{[:, \neq i]}\quad (i = 0..m)

    Laplace expansion gives :math:`J\tilde n = 0` and, for any row ``h``,
    :math:`\det [J; h] = h\cdot\tilde n`.  The entries are polynomials in the
    entries of ``J``, so :math:`\tilde n` is smooth and does not flip sign the
    way an SVD null vector can.  For a planar 3R arm this is eq. (21).

    Args:
        J: Matrix of shape ``(m, m + 1)``.
        _cols: Precomputed column indices (internal, for speed).
    """
    m, n = J.shape
    if n != m + 1:
        raise DimensionError(f"cofactor null vector needs an m x (m+1) matrix, got {m} x {n}")
    cols = minor_columns(n) if _cols is None else _cols
    if m == 2:  # the cross product of the two rows (eq. 21 for a planar 3R arm)
        (a, b, c), (d, e, f) = J.tolist()
        return np.array((b * f - c * e, c * d - a * f, a * e - b * d))
    if m == 1:
        a, b = J[0].tolist()
        return np.array((-b, a))
    minors = np.linalg.det(np.transpose(J[:, cols], (1, 0, 2)))
    signs = (-1.0) ** (m + np.arange(n))
    return signs * minors


def minor_columns(n: int) -> np.ndarray:
    return np.array([[j for j in range(n) if j != i] for i in range(n)], dtype=int)


def algorithmic_measure(J: np.ndarray, H_bm: np.ndarray) -> float:
    r"""Algorithmic-singularity measure :math:`w_{as}` for any ``n``, ``m``, ``k``.

    With :math:`P = I - J^+J`, :math:`r = \min(k, n - m)` and
    :math:`\lambda_1 \ge \dots \ge \lambda_k` the eigenvalues of the
    (positive semi-definite) null-space coupling :math:`H_{bm} P H_{bm}^T`:

    .. math:: w_{as} = \sqrt{\det(J J^T)\;\prod_{i=1}^{r} \lambda_i}
              = \Big(\sum_{S} \det J_{vs}[S]^2\Big)^{1/2},

    the sum running over the maximal square submatrices of
    :math:`J_{vs} = [J; H_{bm}]` that keep every row of :math:`J`.  Cases:

    * ``k = n - m`` (square :math:`J_{vs}`): :math:`w_{as} = |\det J_{vs}|`,
      because the Schur complement of :math:`JJ^T` in
      :math:`J_{vs}J_{vs}^T` is :math:`H_{bm} P H_{bm}^T`, so
      :math:`\det J_{vs}^2 = \det(JJ^T)\det(H_{bm}PH_{bm}^T)`.
    * ``k < n - m``: the same Schur complement gives
      :math:`w_{as} = \sqrt{\det(J_{vs}J_{vs}^T)}` (Cauchy–Binet: the sum of
      the squared maximal minors of the wide :math:`J_{vs}`): the volume
      of :math:`J_{vs}`, as Yoshikawa's manipulability
      :math:`\sqrt{\det JJ^T}` is that of :math:`J`.
    * ``k > n - m`` (suppression only partial): :math:`H_{bm}PH_{bm}^T` has
      rank at most ``n - m`` and its ``n - m`` nonzero eigenvalues count:
      :math:`w_{as}^2 = \sum_{|S| = n-m} \det [J; H_{bm}[S]]^2`, over the
      subsets ``S`` of ``n - m`` base rows.

    So :math:`w_{as}` is a polynomial's square root in the entries of
    :math:`J` and :math:`H_{bm}` (continuous, also through kinematic
    singularities where :math:`P` jumps), it is zero exactly where
    :math:`J` loses rank or the null-space motion loses its hold on some
    base direction it could control (:math:`H_{bm}P` of rank below ``r``),
    and its unit is that of :math:`\det J_{vs}` (kg m^3 on TREP-R).  It is
    unsigned: only a square :math:`J_{vs}` has a sign, in ``det_Jvs``.

    Returns ``nan`` when ``n <= m`` (no null space, no measure).
    """
    m, n = J.shape
    k = H_bm.shape[0]
    if n <= m:
        return float("nan")
    J_vs = np.concatenate((J, H_bm))
    if k == n - m:
        return abs(linalg.det(J_vs))
    if k < n - m:
        G = J_vs @ J_vs.T
        g = linalg.det(G)
        if g > 1e-8 * math.prod(G.diagonal().tolist()):  # well inside Hadamard's bound
            return math.sqrt(g)
        # near a singularity the Gram determinant keeps only half the digits: minors
        minors = np.linalg.det(np.swapaxes(J_vs.T[_subsets(n, m + k)], 1, 2))
    else:  # every n x n submatrix [J; H_bm[S]], |S| = n - m
        minors = np.linalg.det(J_vs[_rows_with_J(m, k, n - m)])
    return math.sqrt(float(minors @ minors))


@functools.lru_cache(maxsize=64)
def _subsets(count: int, size: int) -> np.ndarray:
    """All ``size``-subsets of ``range(count)``, one a row, in lexicographic order."""
    return np.array(list(itertools.combinations(range(count), size)), dtype=int)


@functools.lru_cache(maxsize=64)
def _rows_with_J(m: int, k: int, r: int) -> np.ndarray:
    """Row indices into ``[J; H_bm]`` of ``[J; H_bm[S]]``, one row per ``r``-subset ``S``."""
    S = _subsets(k, r)
    return np.hstack((np.broadcast_to(np.arange(m), (S.shape[0], m)), m + S))
