r"""Zero curves of a signed field sampled on a grid (:math:`\det J_{vs}`, :math:`\det J_{free}`).

Marching squares (``contourpy``) finds the curves; each vertex is then moved
onto the zero set along its grid edge, and crossing points that marching
squares cuts across are put back on the curves.
"""

from __future__ import annotations

from collections.abc import Callable

import contourpy
import numpy as np


def _refine_on_edges(
    V: np.ndarray,
    xs: np.ndarray,
    ys: np.ndarray,
    Z: np.ndarray,
    f: Callable[[np.ndarray], np.ndarray],
    tol: float = 1e-13,
    iterations: int = 60,
) -> np.ndarray:
    """Move marching-squares vertices onto the zero set of ``f``, along their grid edges.

    Each vertex lies on a grid edge whose end values (from ``Z``) have
    opposite signs; the Illinois variant of regula falsi finds the root on
    that edge, all vertices at once.  Vertices not on such an edge are kept.
    """
    ok, A, B, fa, fb = _grid_edges(V, xs, ys, Z)
    out = V.copy()
    if ok.size == 0:
        return out
    A, D = A[ok], B[ok] - A[ok]
    r = _illinois(f, A, D, fa[ok], fb[ok], tol, iterations)
    out[ok] = A + r[:, None] * D
    return out


def _grid_edges(
    V: np.ndarray, xs: np.ndarray, ys: np.ndarray, Z: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The grid edge each vertex of ``V`` lies on: its ends ``A``, ``B`` (N, 2), the values
    ``fa``, ``fb`` of ``Z`` there, and the indices of the vertices whose edge brackets a
    sign change (vertices on no edge, or on a grid node, have ``A = B = V``)."""
    hx, hy = xs[1] - xs[0], ys[1] - ys[0]
    nx, ny = xs.size, ys.size
    fi, fj = (V[:, 0] - xs[0]) / hx, (V[:, 1] - ys[0]) / hy
    i, j = np.rint(fi).astype(int), np.rint(fj).astype(int)
    on_v = np.abs(fi - i) < 1e-7  # on a line x = xs[i]
    on_h = np.abs(fj - j) < 1e-7
    i, j = np.clip(i, 0, nx - 1), np.clip(j, 0, ny - 1)
    i0 = np.clip(np.floor(fi).astype(int), 0, nx - 2)
    j0 = np.clip(np.floor(fj).astype(int), 0, ny - 2)
    vert, horiz = on_v & ~on_h, on_h & ~on_v
    A, B = V.copy(), V.copy()
    fa = np.zeros(V.shape[0])
    fb = np.zeros(V.shape[0])
    A[vert] = np.column_stack((xs[i[vert]], ys[j0[vert]]))
    B[vert] = np.column_stack((xs[i[vert]], ys[j0[vert] + 1]))
    fa[vert], fb[vert] = Z[j0[vert], i[vert]], Z[j0[vert] + 1, i[vert]]
    A[horiz] = np.column_stack((xs[i0[horiz]], ys[j[horiz]]))
    B[horiz] = np.column_stack((xs[i0[horiz] + 1], ys[j[horiz]]))
    fa[horiz], fb[horiz] = Z[j[horiz], i0[horiz]], Z[j[horiz], i0[horiz] + 1]
    ok = np.flatnonzero((vert | horiz) & (fa * fb < 0.0))
    return ok, A, B, fa, fb


def _illinois(
    f: Callable[[np.ndarray], np.ndarray],
    A: np.ndarray,
    D: np.ndarray,
    fs: np.ndarray,
    ft: np.ndarray,
    tol: float,
    iterations: int,
) -> np.ndarray:
    """Roots ``r`` in [0, 1] of ``f(A + r D)`` on each segment, ``f(A) = fs`` and
    ``f(A + D) = ft`` of opposite signs: Illinois regula falsi, all segments at once."""
    fs, ft = fs.copy(), ft.copy()  # halved in place by the Illinois step
    s, t = np.zeros(A.shape[0]), np.ones(A.shape[0])  # bracket [s, t] in edge units
    side = np.zeros(A.shape[0], dtype=int)
    r = np.full(A.shape[0], np.nan)  # the last estimate
    active = np.ones(A.shape[0], dtype=bool)
    for _ in range(iterations):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        r_new = (fs[idx] * t[idx] - ft[idx] * s[idx]) / (fs[idx] - ft[idx])
        fr = f(A[idx] + r_new[:, None] * D[idx])
        right = fr * ft[idx] > 0.0  # the root is in [s, r]
        left = fs[idx] * fr > 0.0  # the root is in [r, t]
        a = idx[right]
        t[a], ft[a] = r_new[right], fr[right]
        fs[a[side[a] == -1]] *= 0.5
        side[a] = -1
        b = idx[left]
        s[b], fs[b] = r_new[left], fr[left]
        ft[b[side[b] == 1]] *= 0.5
        side[b] = 1
        done = (fr == 0.0) | (np.abs(r_new - r[idx]) < tol) | (t[idx] - s[idx] < tol)
        r[idx] = r_new
        active[idx[done]] = False
    return r


def zero_curves(
    xs: np.ndarray, ys: np.ndarray, Z: np.ndarray, f: Callable[[np.ndarray], np.ndarray]
) -> list[np.ndarray]:
    """Zero-level curves of a sampled field, refined onto the zero set of ``f``."""
    gen = contourpy.contour_generator(xs, ys, Z, line_type=contourpy.LineType.Separate)
    lines = [np.asarray(ln, dtype=float) for ln in gen.lines(0.0) if len(ln) >= 2]
    if not lines:
        return []
    V = _refine_on_edges(np.concatenate(lines), xs, ys, Z, f)
    return np.split(V, np.cumsum([len(ln) for ln in lines])[:-1])


def through_points(curves: list[np.ndarray], points: np.ndarray, h: np.ndarray) -> list[np.ndarray]:
    r"""Insert each of ``points`` into the curve segments that pass within a grid cell of it.

    Where zero curves cross (a saddle of the field, e.g. at a kinematic
    singularity, where :math:`\det J_{vs}` vanishes to second order), marching
    squares joins the branches by a chord across the cell: the crossing
    point is put back on the chords.
    """
    if not len(points):
        return curves
    out = []
    for C in curves:
        if len(C) < 2:
            out.append(C)
            continue
        A, D = C[:-1], C[1:] - C[:-1]
        inserts = []
        for p in points:
            t = np.clip(
                np.sum((p - A) / h * D / h, axis=1)
                / np.maximum(np.sum((D / h) ** 2, axis=1), 1e-300),
                0.0,
                1.0,
            )
            dist = np.max(np.abs((A + t[:, None] * D - p) / h), axis=1)
            i = int(np.argmin(dist))
            if dist[i] < 1.0 and 0.0 < t[i] < 1.0:
                inserts.append((i, p))
        for i, p in sorted(inserts, key=lambda x: -x[0]):
            C = np.insert(C, i + 1, p, axis=0)
        out.append(C)
    return out
