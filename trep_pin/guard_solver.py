r"""The solve behind :meth:`~trep_pin.limits.LimitGuard.enforce`: strict priorities, exactly.

The guard's levels (:mod:`trep_pin.limits`): 1. the bounds
:math:`l \le \dot q \le u`, 2. the task velocity scaled by the largest
feasible :math:`s`, 3. the base momentum, 4. the smallest change.

Level 2 is the linear program :math:`\max s` over the polytope
:math:`\{\dot q \in [l, u] : J\dot q = J\dot q_0 + s\,(v - J\dot q_0)\}`,
solved exactly by its dual: with :math:`y = \dot q - \dot q_0 \in
[l - \dot q_0, u - \dot q_0] =: B` (which contains 0) and
:math:`v' = v - J\dot q_0`, :math:`s\,v' \in JB` iff
:math:`s\,c^Tv' \le h(c)` for every :math:`c`, where
:math:`h(c) = \sum_i \max(u_i\, l'_i, u_i\, u'_i)`, :math:`u = J^Tc`, is the
support function of the zonotope :math:`JB`.  Hence

.. math:: s^* = \min\big(1,\; \min_{c^Tv' = 1} h(c)\big).

:math:`h` is convex and linear on each cell of the arrangement of the
hyperplanes :math:`J_i^Tc = 0` (one per joint); on the affine set
:math:`c^Tv' = 1` of dimension :math:`\rho - 1` (:math:`\rho` the rank of
:math:`J`, in the coordinates of its row space) the minimum is attained at a
vertex of that arrangement: :math:`\rho - 1` joints :math:`I` with
:math:`J_I^Tc = 0`.  The guard evaluates :math:`h` at every such vertex,
:math:`\binom{n}{\rho - 1}` small solves (3 on TREP-R, 21 on a 7-joint arm
with a 3-D task): exact, finite, no iteration.

Where :math:`s^* < 1` the guard uses :math:`s^*(1 - 10^{-10})`: at
:math:`s^*` itself the task leaves a degenerate set (a vertex or an edge of
the polytope), on which the QP below is ill-posed.  A command beyond
:data:`ABSURD` times the bounds' size is scaled into the bounds as a whole
(the largest :math:`s` with :math:`s\,\dot q_r` within them): the QP's
constraints, a bound less such a command, hold the bounds below rounding.

Levels 3 and 4 then move in the null space of :math:`J`:
:math:`\dot q = \dot q_0 + s^*(\dot q_r - \dot q_0) + N z` with an
orthonormal null basis :math:`N`, so level 2 holds by construction, and
:math:`z` solves one strictly convex QP (quadprog, finitely many active-set
steps; in closed form where the null space has one direction, as TREP-R's:
the minimiser clipped to the interval the bounds leave)

.. math:: \min_z\; \|H_{bm}\dot q - H_{bm}\dot q_r\|^2_{H_b^{-1}}
          + \delta\,\|\dot q - \dot q_r\|^2
          \quad\text{s.t.}\quad l \le \dot q \le u,

with :math:`\delta = 10^{-8}\,\mathrm{tr}(N^TH_{bm}^TH_b^{-1}H_{bm}N)/(n - \rho)`:
level 4 only breaks the ties level 3 leaves (``k < n - m``, or at an
algorithmic singularity), at a relative cost of about :math:`10^{-8}` to
level 3.  The momentum metric :math:`H_b^{-1}` is the base's own (twice the
kinetic energy the base would take from that momentum), so it weighs
prismatic and revolute base coordinates consistently.  Because each level is
an optimum over the set the previous levels leave, no priority depends on the
units of :math:`J`'s rows (m/s, rad/s) or of the base coordinates (:math:`H_{bm}`
in kg m or kg m^2): scaling a row, or a base coordinate, changes none of the
solutions (``tests/test_limits.py`` checks it).

This is a hierarchical solve of the problem that Saturation in the Null Space
(SNS; Flacco, De Luca, Khatib, "Control of Redundant Robots Under Hard Joint
Constraints: Saturation in the Null Space", IEEE T-RO 31(3), 2015) addresses:
SNS saturates the most critical joint, re-solves the task with the remaining
joints in the null space, and keeps the best task scaling it met on the way.
That greedy order can stop at a smaller scaling than the largest feasible one
(``tests/test_limits.py`` shows cases); the dual computation above cannot,
and the momentum level makes the vibration suppression an explicit priority
rather than a null-space velocity that is saturated with the rest.
"""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np
import quadprog

from . import linalg
from .linalg import clip

__all__ = [
    "ABSURD",
    "SHRINKS_AT_ONE",
    "SHRINKS_BELOW_ONE",
    "TIE_BREAK",
    "beyond",
    "bounds_size",
    "guard_command",
    "max_scale",
    "slack",
    "snap_to_bounds",
]

#: Relative weight of level 4 (smallest change) against level 3 (base momentum).
TIE_BREAK = 1.0e-8
#: The scalings :func:`guard_command` tries, as fractions taken off :math:`s^*`, when
#: :math:`s^* = 1` and when :math:`s^* < 1` (module docstring): the first that quadprog
#: (or the line step) solves is kept.
SHRINKS_AT_ONE = (0.0, 1e-9, 1e-6)
SHRINKS_BELOW_ONE = (1e-10, 1e-8, 1e-6)
#: A command this many times the bounds' size (the largest finite bound, at least 1) is
#: scaled into the bounds as a whole instead of solved for: the QP's constraints, a bound
#: less the command, lose the bounds in rounding there, and quadprog can cycle on them
#: without end (a run hung in it, deaf to Ctrl-C, at 1e15 rad/s a command).
ABSURD = 1e8


def guard_command(
    J: np.ndarray,
    H_bm: np.ndarray,
    H_b: np.ndarray,
    dq: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
) -> tuple[np.ndarray, float, np.ndarray]:
    """The guarded command ``(dq, s, saturated)`` for bounds ``lb <= dq <= ub``.

    The solve behind :meth:`LimitGuard.enforce` (module docstring), for any
    command, within the bounds or not.
    """
    n = dq.shape[0]
    x0 = clip(0.0, lb, ub)  # the hold command: zero inside the range
    y_r = dq - x0
    lo, hi = lb - x0, ub - x0  # bounds on y = dq - x0; they contain 0
    if np.abs(y_r).max() > ABSURD * bounds_size(lo, hi):
        s = _box_scale(y_r, lo, hi)  # the whole command scaled: task and self-motion
        x = snap_to_bounds(x0 + s * y_r, lb, ub)
        return x, s, ((x == lb) | (x == ub)) & (x != dq)
    U, sig, Vt = np.linalg.svd(J)
    tol = sig[0] * max(J.shape) * np.finfo(float).eps if sig.size else 0.0
    rho = int(np.count_nonzero(sig > tol))
    Jr = sig[:rho, None] * Vt[:rho]  # J in the coordinates of its range: U_1^T J
    N = Vt[rho:].T  # orthonormal null basis (n, n - rho)
    s = max_scale(Jr, Jr @ y_r, lo, hi)
    # at s* < 1 the task leaves a degenerate set (a vertex, or an edge), where quadprog may
    # stop at a feasible point that is not the optimum: 1e-10 less gives it an interior
    for shrink in SHRINKS_AT_ONE if s == 1.0 else SHRINKS_BELOW_ONE:
        s_try = s * (1.0 - shrink)
        y = _null_space_qp(H_bm, H_b, N, s_try * y_r, y_r, lo, hi)
        if y is not None:
            s = s_try
            break
    else:  # cannot happen for consistent bounds: hold
        s, y = 0.0, np.zeros(n)
    x = snap_to_bounds(x0 + y, lb, ub)
    saturated = ((x == lb) | (x == ub)) & (x != dq)
    return x, float(s), saturated


def bounds_size(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The bounds' size, over their last axis (a command's, or each of a batch's): the
    largest finite bound's magnitude, at least 1."""
    finite = np.abs(np.where(np.isfinite(lo), lo, 0.0)), np.abs(np.where(np.isfinite(hi), hi, 0.0))
    return np.maximum(1.0, np.maximum(finite[0].max(axis=-1), finite[1].max(axis=-1)))


def _box_scale(y: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    r"""The largest :math:`s \in [0, 1]` with :math:`s\,y` within ``[lo, hi]`` (which
    contain 0)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(y > 0.0, hi / y, np.where(y < 0.0, lo / y, np.inf))
    return float(min(1.0, max(0.0, np.nanmin(room))))


@functools.lru_cache(maxsize=64)
def _minor_index(n: int, rho: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Index arrays of the arrangement's vertices for :func:`max_scale`.

    ``I`` (count, rho - 1): every (rho - 1)-subset of the n joints; ``rows``,
    ``cols`` (count, rho, rho - 1, rho - 1): ``Jr[cols, rows]`` are the minors
    of the rows :math:`J_i^T`, i in I, without coordinate k, for each k.
    """
    subsets = np.array(list(itertools.combinations(range(n), rho - 1)), dtype=int)
    I = subsets.reshape(-1, rho - 1)  # noqa: E741
    keep = np.array([[j for j in range(rho) if j != k] for k in range(rho)], dtype=int)
    keep = keep.reshape(rho, rho - 1)
    rows = np.broadcast_to(I[:, None, :, None], (I.shape[0], rho, rho - 1, rho - 1))
    cols = np.broadcast_to(keep[None, :, None, :], rows.shape)
    return I, np.ascontiguousarray(rows), np.ascontiguousarray(cols)


def max_scale(Jr: np.ndarray, v: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    r"""The largest :math:`s \in [0, 1]` with :math:`s\,v \in J_r[lo, hi]`, exactly.

    :math:`\min(1, \min_{c^Tv = 1} h(c))` over the vertices of the
    hyperplane arrangement :math:`J_{r,i}^Tc = 0` (module docstring).  The
    vertex of the joints ``I`` is the generalised cross product of their
    rows, :math:`\tilde c_k = (-1)^k \det(J_I^T \text{ without column } k)`
    (then :math:`x^T\tilde c = \det[x^T; J_I^T]`), scaled to
    :math:`c^Tv = 1`; subsets whose rows, with :math:`v`, are dependent
    give no vertex.

    Args:
        Jr: Full-row-rank matrix (rho, n).
        v: Target direction (rho,).
        lo: Lower bounds (n,), ``<= 0`` (``-inf`` allowed).
        hi: Upper bounds (n,), ``>= 0`` (``inf`` allowed).
    """
    rho, n = Jr.shape
    if rho == 0 or not np.any(v):
        return 1.0
    if rho == 1:
        c = np.ones((1, 1))
        I = np.zeros((1, 0), dtype=int)  # noqa: E741
    elif rho == 2:  # the 1 x 1 minors: c of joint i is (J_r[1, i], -J_r[0, i])
        c = np.stack((Jr[1], -Jr[0]), axis=1)
        I = _minor_index(n, rho)[0]  # noqa: E741
    else:
        I, rows, cols = _minor_index(n, rho)  # noqa: E741
        c = linalg.dets(Jr[cols, rows])  # (count, rho)
        c[:, 1::2] *= -1.0
    cv = c @ v
    # |c| |v| as numpy.linalg.norm computes them
    ok = np.abs(cv) > 1e-12 * np.sqrt(np.add.reduce(c * c, axis=1)) * math.sqrt(v @ v)
    if not ok.any():
        return 1.0
    u = (c[ok] @ Jr) / cv[ok, None]  # (count, n): u_i = J_i^T c, with c^T v = 1
    u[np.arange(u.shape[0])[:, None], I[ok]] = 0.0  # exactly: 0 * inf does not arise
    # u_i hi_i, u_i lo_i or 0 (the bound picked first: no 0 * inf where u_i = 0)
    h = (u * np.where(u > 0.0, hi, np.where(u < 0.0, lo, 0.0))).sum(axis=1)
    return float(min(1.0, max(0.0, np.min(h))))


def _null_space_qp(H_bm, H_b, N, y_p, y_r, lo, hi):
    r""":math:`y = y_p + N z` with :math:`z` of the level 3-4 QP, or None if quadprog finds
    no feasible point (rounding at a vertex).

    Objective :math:`\|H_{bm}(y - y_r)\|^2_{H_b^{-1}} + \delta\|y - y_r\|^2`.
    """
    r = N.shape[1]
    if r == 0:
        inside = (y_p >= lo - slack(lo)) & (y_p <= hi + slack(hi))
        return y_p if inside.all() else None
    if r == 1:
        return _null_space_line(H_bm, H_b, N[:, 0], y_p, y_r, lo, hi)
    A = H_bm @ N
    MA = linalg.solve(H_b, A)  # H_b^{-1} H_bm N
    G3 = A.T @ MA
    t3 = G3.trace()
    delta = TIE_BREAK * t3 / r if t3 > 0.0 else 1.0
    G = G3 + delta * np.eye(r)  # N^T N = I
    G = 0.5 * (G + G.T)
    d = y_p - y_r
    a = -(MA.T @ (H_bm @ d) + delta * (N.T @ d))
    fl, fh = np.isfinite(lo), np.isfinite(hi)
    if fl.all() and fh.all():
        C = np.concatenate((N.T, -N.T), axis=1)
        b = np.concatenate((lo - y_p, y_p - hi))
    else:
        C = np.concatenate((N[fl].T, -N[fh].T), axis=1)
        b = np.concatenate((lo[fl] - y_p[fl], y_p[fh] - hi[fh]))
    if not C.shape[1]:
        return y_p + N @ linalg.solve(G, a)
    try:
        z, _, _, _, _, active = quadprog.solve_qp(G, a, C, b, 0)
    except ValueError:  # "constraints are inconsistent, no solution"
        return None
    # polish: the active bounds exactly (quadprog meets them to cond(G) * eps), by the
    # smallest move of z onto them; a null-space move, so J y does not change
    act = active[active > 0] - 1
    if act.size:
        Ca = C[:, act]
        r_a = b[act] - Ca.T @ z
        try:
            z = z + Ca @ linalg.solve(Ca.T @ Ca, r_a)
        except np.linalg.LinAlgError:
            z = z + Ca @ np.linalg.lstsq(Ca.T @ Ca, r_a, rcond=None)[0]
    return _within(y_p + N @ z, lo, hi)


def _null_space_line(H_bm, H_b, w, y_p, y_r, lo, hi):
    r""":func:`_null_space_qp` for a null space of one direction ``w`` (a unit vector): the
    same objective in the one variable :math:`z`, :math:`\tfrac12 g z^2 - a z`, whose
    minimiser :math:`a/g` is clipped to the interval the bounds leave
    (:math:`lo \le y_p + w z \le hi`); at an active bound :math:`z` is that bound's
    own, :math:`(lo_i - y_{p,i})/w_i`, the point the polish of the general case moves to.
    None if the interval is empty (the bounds cannot be met on this line).
    """
    A = H_bm @ w
    MA = linalg.solve(H_b, A)  # H_b^{-1} H_bm w (a vector: the closed form up to 2 x 2)
    g3 = float(A @ MA)
    delta = TIE_BREAK * g3 if g3 > 0.0 else 1.0
    d = y_p - y_r
    a = -(float(MA @ (H_bm @ d)) + delta * float(w @ d))
    moves = w != 0.0  # a joint off the line is checked by _within
    wm = w[moves]
    t_lo, t_hi = (lo[moves] - y_p[moves]) / wm, (hi[moves] - y_p[moves]) / wm
    low = float(np.max(np.minimum(t_lo, t_hi))) if wm.size else -np.inf
    high = float(np.min(np.maximum(t_lo, t_hi))) if wm.size else np.inf
    if low > high:
        return None
    z = min(max(a / (g3 + delta), low), high)
    return _within(y_p + w * z, lo, hi)


def _within(y: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray | None:
    """``y``, or None where it is past a bound by more than rounding."""
    return None if beyond(y, lo, hi).any() else y


def beyond(y: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Where ``y`` is past a bound by more than rounding (a thousand times :func:`slack`),
    elementwise: the test of a solution the solve of levels 3-4 gives."""
    return (y < lo - 1e3 * slack(lo)) | (y > hi + 1e3 * slack(hi))


def snap_to_bounds(x: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """``x`` at a bound to rounding put exactly there (a change of a few ulps, no excess
    left), elementwise: the guarded command."""
    return clip(np.where(x <= lb + slack(lb), lb, np.where(x >= ub - slack(ub), ub, x)), lb, ub)


def slack(bound: np.ndarray) -> np.ndarray:
    """Rounding room on a bound: a few ulps of its size (0 for infinite bounds)."""
    return np.where(np.isfinite(bound), 1e-12 * np.maximum(1.0, np.abs(bound)), 0.0)
