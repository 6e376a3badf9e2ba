r"""Zeros of a non-negative field :math:`|r(F)|^2`: grid minima refined by Gauss–Newton.

Used where the zeros are isolated points (kinematic singularities, the
general algorithmic measure :math:`\det(H_{bm} P H_{bm}^T)`) and, where the
residual's Jacobian has rank one, curves traced by continuation.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

#: Refined points count as singular where the measure is this small relative to its median.
_ZERO = 1e-7


def _local_minima(Z: np.ndarray, threshold: float) -> np.ndarray:
    """Grid indices (K, 2) as (row, column) of nodes no higher than their 8 neighbours."""
    P = np.pad(Z, 1, constant_values=np.inf)
    ny, nx = Z.shape
    low = Z <= threshold
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di or dj:
                low &= Z <= P[1 + di : 1 + di + ny, 1 + dj : 1 + dj + nx]
    return np.argwhere(low)


def _gauss_newton(
    residual: Callable[[np.ndarray], np.ndarray],
    F: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    step: np.ndarray,
    target: float = 0.0,
    iterations: int = 40,
) -> np.ndarray:
    """Minimise ``|residual(F)|²`` from each row of ``F`` inside the box [lo, hi].

    Gauss–Newton with a central-difference Jacobian (``step`` per
    coordinate), a tiny Levenberg damping and step halving; all starting
    points at once, each until ``|residual| <= target`` or it stalls.  The
    residuals here vanish linearly at the points sought, so it converges
    quadratically there.
    """
    F = F.copy()
    r = residual(F)
    cost = np.sum(r * r, axis=1)
    active = cost > target * target
    for _ in range(iterations):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        dx = _gauss_newton_step(residual, F[idx], r[idx], lo, hi, step)
        accepted, dx = _halve_until_lower(residual, F, r, cost, idx, dx, lo, hi)
        small = np.max(np.abs(dx) / step, axis=1) < 1e-6
        active[idx[~accepted | small | (cost[idx] <= target * target)]] = False
    return F


def _gauss_newton_step(
    residual: Callable[[np.ndarray], np.ndarray],
    Fa: np.ndarray,
    ra: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    step: np.ndarray,
) -> np.ndarray:
    """The damped Gauss–Newton steps (C, d) from points ``Fa`` (C, d), residuals ``ra``.

    The Jacobian is a central difference (``step`` per coordinate); at a
    bound, a step that points out of the box moves along the bound instead.
    """
    d = Fa.shape[1]
    eye = np.eye(d)
    stencil = np.concatenate([Fa + s * step[None, :] * eye[c] for c in range(d) for s in (1, -1)])
    R = residual(stencil).reshape(d, 2, Fa.shape[0], -1)
    Jr = np.moveaxis((R[:, 0] - R[:, 1]) / (2.0 * step[:, None, None]), 0, 2)  # (C, nr, d)
    JtJ = np.swapaxes(Jr, 1, 2) @ Jr
    mu = 1e-12 * np.trace(JtJ, axis1=1, axis2=2)[:, None, None] + 1e-300
    g = np.einsum("crd,cr->cd", Jr, ra)
    dx = -np.linalg.solve(JtJ + mu * eye, g[:, :, None])[:, :, 0]
    held = ((Fa <= lo) & (dx < 0.0)) | ((Fa >= hi) & (dx > 0.0))
    if held.any():
        keep = (~held)[:, :, None] & (~held)[:, None, :]
        A = np.where(keep, JtJ + mu * eye, eye)
        dx = np.where(held, 0.0, -np.linalg.solve(A, np.where(held, 0.0, g)[:, :, None])[:, :, 0])
    return dx


def _halve_until_lower(
    residual: Callable[[np.ndarray], np.ndarray],
    F: np.ndarray,
    r: np.ndarray,
    cost: np.ndarray,
    idx: np.ndarray,
    dx: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Take the steps ``dx`` from the rows ``idx`` of ``F``, each halved (up to 12 times)
    until it lowers the cost; ``F``, ``r`` and ``cost`` are updated in place.

    Returns:
        Which steps were taken (C,), and the steps as last tried (C, d).
    """
    Fa = F[idx]
    accepted = np.zeros(idx.size, dtype=bool)
    for _halving in range(12):
        todo = np.flatnonzero(~accepted)
        if todo.size == 0:
            break
        trial = np.clip(Fa[todo] + dx[todo], lo, hi)
        rt = residual(trial)
        ct = np.sum(rt * rt, axis=1)
        better = ct < cost[idx[todo]]
        win = todo[better]
        F[idx[win]] = trial[better]
        r[idx[win]] = rt[better]
        cost[idx[win]] = ct[better]
        accepted[win] = True
        dx[todo[~better]] *= 0.5
    return accepted, dx


def _unique(F: np.ndarray, periodic: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Rows of ``F`` that differ (revolute joints modulo 2π) by more than ``scale``."""
    keep: list[int] = []
    for a in range(F.shape[0]):
        for b in keep:
            d = F[a] - F[b]
            d[periodic] = (d[periodic] + math.pi) % (2.0 * math.pi) - math.pi
            if np.all(np.abs(d) < scale):
                break
        else:
            keep.append(a)
    return np.array(keep, dtype=int)


def find_zeros(
    grid: np.ndarray,
    values: np.ndarray,
    residual: Callable[[np.ndarray], np.ndarray],
    lo: np.ndarray,
    hi: np.ndarray,
    h: np.ndarray,
    periodic: np.ndarray,
    batch: int = 32,
    limit: int = 512,
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Zeros of a non-negative field ``|residual|²``, sampled as ``values`` on ``grid``.

    Candidates are grid minima well below the median, lowest first, refined
    by Gauss–Newton in batches; those where the residual vanishes (relative
    to its median on the grid) are kept.  Where the residual's Jacobian has
    rank one the zeros form a curve, which is traced (:func:`_trace`), and
    the candidates along it are dropped.  At most ``limit`` candidates are
    refined.

    Returns:
        Isolated zeros (K, 2) and zero curves, each (N, 2), in free-joint coordinates.
    """
    points: list[np.ndarray] = []
    curves: list[np.ndarray] = []
    typical = float(np.median(values))
    idx = _local_minima(values, 1e-2 * typical) if typical > 0.0 else np.empty((0, 2), int)
    cands = grid[idx[:, 0], idx[:, 1]][np.argsort(values[idx[:, 0], idx[:, 1]])]
    fd = 1e-6 * h
    tol = _ZERO * math.sqrt(typical)

    def near_curve(p: np.ndarray, cells: float) -> bool:
        return any(np.min(np.max(np.abs(C - p) / h, axis=1)) < cells for C in curves)

    refined = 0
    while len(cands) and refined < limit:
        F, cands = cands[:batch], cands[batch:]
        refined += len(F)
        F = _gauss_newton(residual, F, lo, hi, fd, 1e-3 * tol)
        r = residual(F)
        for p in F[np.sqrt(np.sum(r * r, axis=1)) < tol]:
            known = np.array(points + [p])
            if len(_unique(known, periodic, 1e-4 * h)) < len(known) or near_curve(p, 2.0):
                continue  # found already
            if _rank_one(residual, p, fd, h):
                curves.append(_trace(residual, p, lo, hi, h, fd, tol))
            else:
                points.append(p)
        if curves:
            cands = np.array([c for c in cands if not near_curve(c, 3.0)]).reshape(-1, 2)
    return (np.array(points) if points else np.empty((0, 2))), curves


def _residual_jacobian(residual, p: np.ndarray, fd: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Central-difference Jacobian (nr, d) of the residual at ``p``, per grid cell ``h``."""
    d = p.size
    stencil = np.concatenate([p + s * fd * np.eye(d)[c] for c in range(d) for s in (1, -1)])
    R = residual(stencil.reshape(2 * d, d)).reshape(d, 2, -1)
    return ((R[:, 0] - R[:, 1]) * (h / (2.0 * fd))[:, None]).T


def _rank_one(residual, p: np.ndarray, fd: np.ndarray, h: np.ndarray) -> bool:
    """Whether the zeros of the residual form a curve through ``p`` (Jacobian of rank one)."""
    sv = np.linalg.svd(_residual_jacobian(residual, p, fd, h), compute_uv=False)
    return bool(sv[0] > 0.0 and sv[-1] < 1e-4 * sv[0])


def _trace(
    residual,
    p0: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    h: np.ndarray,
    fd: np.ndarray,
    tol: float,
    max_steps: int = 20_000,
) -> np.ndarray:
    """Follow a curve of zeros of ``residual`` through ``p0``, one grid cell per step.

    Predictor: a step along the kernel of the residual's Jacobian;
    corrector: Gauss–Newton.  Stops at the edge of the grid, where the
    residual no longer vanishes, or back at the start (a closed curve).
    """
    halves = []
    for sign in (1.0, -1.0):
        pts, p = [], p0.copy()
        tau_prev = None
        for _ in range(max_steps):
            _, _, Vt = np.linalg.svd(_residual_jacobian(residual, p, fd, h))
            tau = Vt[-1] * h  # along the kernel, one grid cell
            if tau_prev is None:
                tau = sign * tau
            elif np.dot(tau / h, tau_prev / h) < 0.0:
                tau = -tau
            # predictor: one cell along the curve, or as far as the edge of the grid
            out = np.where(tau > 0.0, (hi - p) / np.where(tau > 0, tau, 1.0), np.inf)
            out = np.minimum(
                out, np.where(tau < 0.0, (lo - p) / np.where(tau < 0, tau, 1.0), np.inf)
            )
            step = min(1.0, float(np.min(out)))
            inside = step == 1.0
            if step < 1e-3:
                break
            guess = np.clip(p + step * tau, lo, hi)
            q = _gauss_newton(residual, guess[None, :], lo, hi, fd, 1e-3 * tol)[0]
            r = residual(q[None, :])[0]
            if not np.sqrt(np.sum(r * r)) < tol or np.max(np.abs(q - guess) / h) > 0.5:
                break  # the curve ends, or the corrector jumped to another branch
            if len(pts) > 2 and np.max(np.abs(q - p0) / h) < 0.75:
                return np.array([p0, *pts, p0])  # back at the start: a closed curve
            pts.append(q)
            if not inside:
                break
            tau_prev, p = tau, q
        halves.append(pts)
    forward, backward = halves
    return np.array([*backward[::-1], p0, *forward])
