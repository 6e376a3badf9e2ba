r""":func:`~trep_pin.guard_solver.guard_command` of many members at once, where each has a
task of two rows, three arm joints and so a null space of one direction (TREP-R's).

The same steps as the solve of one command, over the batch: the SVD of each
:math:`J` (one LAPACK call per member, as alone), the largest scaling by the
vertices of the arrangement (for :math:`\rho = 2` the vertex of joint
:math:`i` is :math:`(J_{r,1i}, -J_{r,0i})`), and the level 3-4 optimum on the
null-space line, clipped to the interval the bounds leave.  A member whose
:math:`J` is rank-deficient, or whose first try finds no point on the line
(the solve of one command then tries smaller scalings), or whose command is
beyond :data:`~trep_pin.guard_solver.ABSURD` times its bounds, is left to its
guard (``done`` false): its command is then the one its run alone computes.
"""

from __future__ import annotations

import numpy as np

from ..guard_solver import (
    ABSURD,
    SHRINKS_AT_ONE,
    SHRINKS_BELOW_ONE,
    TIE_BREAK,
    beyond,
    bounds_size,
    snap_to_bounds,
)
from ..linalg import clip
from .kinematics import mat_vec
from .resolvers import solve_rows

__all__ = ["guard_rows", "handles"]


def handles(m: int, n: int) -> bool:
    """Whether :func:`guard_rows` solves commands of a task of ``m`` rows and ``n`` joints."""
    return m == 2 and n == 3


def _max_scale(Jr: np.ndarray, v: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``guard_solver.max_scale`` of each member, :math:`\\rho = 2`: (B, 2, n), (B, 2)."""
    n = Jr.shape[2]
    c = np.stack((Jr[:, 1], -Jr[:, 0]), axis=2)  # (B, n, 2): vertex of joint i
    cv = mat_vec(c, v)  # (B, n)
    norm_c = np.sqrt(np.add.reduce(c * c, axis=2))
    norm_v = np.sqrt(np.add.reduce(v * v, axis=1))
    ok = np.abs(cv) > 1e-12 * norm_c * norm_v[:, None]
    u = np.matmul(c, Jr) / np.where(ok, cv, 1.0)[:, :, None]  # (B, n, n)
    u[:, np.arange(n), np.arange(n)] = 0.0  # u_i = 0 on the vertex's own joint
    pick = np.where(u > 0.0, hi[:, None, :], np.where(u < 0.0, lo[:, None, :], 0.0))
    h = np.where(ok, (u * pick).sum(axis=2), np.inf)
    # no vertex (v = 0, or every c orthogonal to it): h is inf throughout, s = 1
    return np.minimum(1.0, np.maximum(0.0, np.min(h, axis=1)))


def _line(H_bm, H_b, w, y_p, y_r, lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """``guard_solver._null_space_line`` of each member; and where it found a point."""
    A = mat_vec(H_bm, w)  # (B, k)
    MA, bad = solve_rows(H_b, A)
    g3 = np.add.reduce(A * MA, axis=1)
    delta = np.where(g3 > 0.0, TIE_BREAK * g3, 1.0)
    d = y_p - y_r
    a = -(np.add.reduce(MA * mat_vec(H_bm, d), axis=1) + delta * np.add.reduce(w * d, axis=1))
    moves = w != 0.0
    ww = np.where(moves, w, 1.0)
    t_lo, t_hi = (lo - y_p) / ww, (hi - y_p) / ww
    low = np.max(np.where(moves, np.minimum(t_lo, t_hi), -np.inf), axis=1)
    high = np.min(np.where(moves, np.maximum(t_lo, t_hi), np.inf), axis=1)
    z = np.minimum(np.maximum(a / (g3 + delta), low), high)
    y = y_p + w * z[:, None]
    return y, (low <= high) & ~beyond(y, lo, hi).any(axis=1) & ~bad


def guard_rows(J, H_bm, H_b, dq, lb, ub) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The guarded commands ``(dq, s, done)`` of members with tasks of two rows and three
    joints (:func:`handles`): (B, 2, 3), (B, k, 3), (B, k, k), (B, 3) and the bounds
    (B, 3); rows not ``done`` are to be guarded one by one."""
    m, n = J.shape[1], J.shape[2]
    x0 = clip(0.0, lb, ub)  # the hold command: zero inside the range
    y_r = dq - x0
    lo, hi = lb - x0, ub - x0
    _, sig, Vt = np.linalg.svd(J)
    tol = sig[:, 0] * max(m, n) * np.finfo(float).eps
    full = (sig > tol[:, None]).all(axis=1)  # m singular values above the tolerance
    Jr = sig[:, :, None] * Vt[:, :m]
    s = _max_scale(Jr, mat_vec(Jr, y_r), lo, hi)
    # the first of guard_command's tries
    s = s * (1.0 - np.where(s == 1.0, SHRINKS_AT_ONE[0], SHRINKS_BELOW_ONE[0]))
    y, found = _line(H_bm, H_b, Vt[:, m], s[:, None] * y_r, y_r, lo, hi)
    # a command beyond the bounds' size by ABSURD: scaled whole, by the guard of one
    sane = np.abs(y_r).max(axis=1) <= ABSURD * bounds_size(lo, hi)
    return snap_to_bounds(x0 + y, lb, ub), s, full & found & sane
