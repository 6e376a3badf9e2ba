r"""The workspace boundary: the outline of the region the tip reaches with the held values.

Candidates are the fold curves :math:`\det J_{free} = 0` and the joint-limit
edges of the grid; a piece of a candidate belongs to the outline where the
image of the grid (its cells as triangles) lies on one side of it only.
"""

from __future__ import annotations

import math

import numpy as np

from .measures import Sampler


def true_runs(mask: np.ndarray, length: int) -> list[slice]:
    """Slices of runs of True in ``mask`` at least ``length`` long."""
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(int), [0]))))
    return [slice(a, b) for a, b in zip(edges[::2], edges[1::2]) if b - a >= length]


class _Cover:
    """The image of the grid in task space, as triangles binned for point queries.

    Each grid cell, mapped by forward kinematics, is split into two
    triangles; a task point is covered (reachable) when a triangle contains
    it.  Triangles are binned by the corner of their bounding box in square
    bins as wide as the largest triangle, so a query looks at 2 x 2 bins.
    """

    def __init__(self, tips: np.ndarray):
        a, b = tips[:-1, :-1], tips[:-1, 1:]
        c, d = tips[1:, 1:], tips[1:, :-1]
        tris = np.concatenate(
            (
                np.stack((a, b, c), axis=2).reshape(-1, 3, 2),
                np.stack((a, c, d), axis=2).reshape(-1, 3, 2),
            )
        )
        lo, hi = tris.min(axis=1), tris.max(axis=1)
        extent = np.max(hi - lo, axis=1)
        self.cell = float(np.median(extent))
        self.size = max(float(extent.max()), 1e-12)
        self.origin = lo.min(axis=0)
        bins = np.floor((lo - self.origin) / self.size).astype(np.int64)
        self.shape = bins.max(axis=0) + 1
        key = bins[:, 0] * self.shape[1] + bins[:, 1]
        order = np.argsort(key, kind="stable")
        self.key, self.tris = key[order], tris[order]

    def covered(self, P: np.ndarray, chunk_pairs: int = 400_000) -> np.ndarray:
        """Whether each task point (N, 2) lies in the image of the grid."""
        out = np.zeros(P.shape[0], dtype=bool)
        b = np.floor((P - self.origin) / self.size).astype(np.int64)
        groups = []
        for dx in (-1, 0):
            for dy in (-1, 0):
                bx, by = b[:, 0] + dx, b[:, 1] + dy
                valid = (bx >= 0) & (by >= 0) & (bx < self.shape[0]) & (by < self.shape[1])
                k = bx * self.shape[1] + by
                start = np.searchsorted(self.key, k, "left")
                count = np.where(valid, np.searchsorted(self.key, k, "right") - start, 0)
                groups.append((np.arange(P.shape[0]), start, count))
        q = np.concatenate([g[0] for g in groups])
        start = np.concatenate([g[1] for g in groups])
        count = np.concatenate([g[2] for g in groups])
        keep = count > 0
        q, start, count = q[keep], start[keep], count[keep]
        ends = np.cumsum(count)
        s = 0
        while s < q.size:  # groups in chunks of about chunk_pairs (point, triangle) pairs
            e = int(np.searchsorted(ends, (ends[s - 1] if s else 0) + chunk_pairs, "right"))
            e = max(e, s + 1)
            c = count[s:e]
            qi = np.repeat(q[s:e], c)
            offsets = np.cumsum(c) - c
            ti = np.repeat(start[s:e] - offsets, c) + np.arange(int(c.sum()))
            T, X = self.tris[ti], P[qi]
            d1 = _cross(T[:, 1] - T[:, 0], X - T[:, 0])
            d2 = _cross(T[:, 2] - T[:, 1], X - T[:, 1])
            d3 = _cross(T[:, 0] - T[:, 2], X - T[:, 2])
            inside = ((d1 >= 0) & (d2 >= 0) & (d3 >= 0)) | ((d1 <= 0) & (d2 <= 0) & (d3 <= 0))
            out[qi[inside]] = True
            s = e
        return out


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]


def _normals(C: np.ndarray) -> np.ndarray:
    """Unit normals (N, 2) of a polyline from central differences (zero where degenerate)."""
    closed = len(C) > 2 and np.allclose(C[0], C[-1], rtol=0.0, atol=1e-12)
    nxt = np.concatenate((C[1:], C[1:2] if closed else C[-1:]))
    prv = np.concatenate((C[-2:-1] if closed else C[:1], C[:-1]))
    t = nxt - prv
    norm = np.linalg.norm(t, axis=1)
    scale = max(float(np.max(norm)), 1e-300)
    n = np.column_stack((-t[:, 1], t[:, 0]))
    ok = norm > 1e-9 * scale
    n[ok] /= norm[ok, None]
    n[~ok] = 0.0
    return n


def _outline_runs(P: np.ndarray, cover: _Cover, delta: float) -> list[slice | tuple[slice, slice]]:
    """Pieces of a candidate curve (task points P) that lie on the outline of the image.

    A vertex is on the outline when a point ``delta`` away along its normal,
    on one side at least, is not covered.  Each run is extended by one
    vertex at both ends, to meet the next piece of the outline; a run
    through the closing point of a loop is a pair of slices (its end, then
    its start).
    """
    n = _normals(P)
    ok = np.any(n != 0.0, axis=1)
    plus = cover.covered(P + delta * n)
    minus = cover.covered(P - delta * n)
    on = ok & ~(plus & minus)
    runs = true_runs(on, 2)
    closed = len(P) > 2 and np.allclose(P[0], P[-1], rtol=0.0, atol=1e-12)
    if closed and len(runs) == 1 and runs[0] == slice(0, len(P)):
        return runs
    out = [slice(max(r.start - 1, 0), min(r.stop + 1, len(P))) for r in runs]
    if closed and len(out) > 1 and on[0] and on[-1]:  # a run through the closing point
        first, last = out.pop(0), out.pop()
        out.append((last, first))
    return out


def limit_edges(
    xs: np.ndarray, ys: np.ndarray, bounds: list[tuple[float, float]], periodic: np.ndarray
) -> list[np.ndarray]:
    """The joint-limit edges of the grid (free-joint coordinates), each (N, 2).

    A revolute joint swept over a full turn has no edge.
    """
    edges = []
    for d, (a, b) in enumerate(bounds):
        if periodic[d] and b - a >= 2.0 * math.pi - 1e-9:
            continue  # a full turn has no edge
        other = ys if d == 0 else xs
        for value in (a, b):
            E = np.empty((other.size, 2))
            E[:, d], E[:, 1 - d] = value, other
            edges.append(E)
    return edges


def workspace_outline(
    sampler: Sampler, candidates: list[np.ndarray], tips: np.ndarray
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The pieces of candidate curves (free-joint coordinates) on the outline of the grid's image.

    Args:
        sampler: The map's sampler, from free-joint values to arm joints and tips.
        candidates: Fold curves and joint-limit edges, each (N, 2).
        tips: Tip positions over the grid (ny, nx, 2) [m].

    Returns:
        The pieces in arm joint coordinates, each (N, n), and the same in task
        coordinates, each (N, 2) [m].
    """
    cover = _Cover(tips)
    delta = max(0.25 * cover.cell, 1e-9)
    bnd_q, bnd_p = [], []
    for C in candidates:
        Q = sampler.q(C)
        P = sampler.tips(Q)
        for piece in _outline_runs(P, cover, delta):
            if isinstance(piece, tuple):  # through the closing point of a loop
                last, first = piece
                bnd_q.append(np.concatenate((Q[last], Q[first][1:])))
                bnd_p.append(np.concatenate((P[last], P[first][1:])))
            else:
                bnd_q.append(Q[piece])
                bnd_p.append(P[piece])
    return bnd_q, bnd_p
