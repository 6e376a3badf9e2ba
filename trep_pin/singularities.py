r"""Singularity maps: where a controller's singularities lie in the task workspace.

Fig. 2 of the paper draws, for TREP-R with :math:`q_1` held at 0° and 45°,
the end-tip positions where :math:`\det J_{vs} = 0` (Section 3.1).  A
:class:`SingularityMap` is that picture for any robot: the arm joints named in
``fixed`` are held, the other ``m`` arm joints (the *free* joints, as many as
task coordinates) span a grid over their ranges, and the base sits at its
equilibrium :math:`\xi_{eq}`.  On that grid:

* **Algorithmic singularities.**  When :math:`J_{vs} = [J; H_{bm}]` of eq. (8)
  is square (``n = m + k``), the zero set of the signed :math:`\det J_{vs}`:
  curves, found by marching squares (``contourpy``), each vertex then moved
  onto the zero set by bracketed root finding (Illinois regula falsi) along
  its grid edge.  Otherwise the general measure
  :math:`\det(H_{bm} P H_{bm}^T)`, :math:`P = I - J^+J`, which for the square
  case equals :math:`\det(J_{vs})^2/\det(JJ^T)`.  It is non-negative, and for
  ``k < n - m`` it vanishes where the ``k x (n-m)`` matrix
  :math:`H_{bm} N` (``N`` a null basis of ``J``) loses rank, a set of
  codimension ``n - m - k + 1 >= 2``: isolated points of the map, found as
  grid minima and refined by Gauss–Newton on the ``k x k`` minors of
  :math:`H_{bm} P` (and traced as curves where, for special values of the
  held joints, they form curves).  For ``k > n - m`` the constraint (7)
  cannot be met anywhere and there is no map.
* **Kinematic singularities.**  By Cauchy–Binet
  :math:`\det(JJ^T) = \sum_S \det(J_S)^2` over the ``m x m`` minors of
  :math:`J`: it vanishes where all minors do, on sets of codimension
  ``n - m + 1`` (points of a TREP-R map: :math:`q_2, q_3 \in \{0, \pi\}`).
  They are found as grid minima of :math:`\det(JJ^T)`, refined by
  Gauss–Newton on the minors; where the minors' Jacobian has rank one the
  zeros form a curve, traced by continuation.  One minor is
  :math:`\det J_{free}`: the kinematic set lies on its zero set.  Every
  kinematic singularity is also an algorithmic one (:math:`J_{vs}` is
  singular where :math:`J` is); the curves of :math:`\det J_{vs} = 0` cross
  there.
* **Workspace boundary.**  The outline of the region the tip reaches with
  the held values: pieces of the fold curves :math:`\det J_{free} = 0`
  (``J_free``, the ``m x m`` Jacobian with respect to the free joints) and
  of the joint-limit edges, mapped to task space; a piece belongs to the
  outline where the image of the grid (its cells as triangles) lies on one
  side of it only.

Every point is mapped to task coordinates by forward kinematics
(:meth:`Robot.tip_position`).  :func:`write_csv`, :func:`plot_maps` and
:func:`write_recording` write the maps; ``trep-pin singularities RECIPE``
(:func:`add_subcommand`) does it all from a recipe.
"""

from __future__ import annotations

import argparse
import itertools
import math
import re
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import contourpy
import numpy as np
import pinocchio as pin

from .exceptions import TrepPinError
from .robot import AXES, Robot

__all__ = [
    "KINDS",
    "NEAR",
    "Approach",
    "Passage",
    "SingularityMap",
    "SingularityMapError",
    "add_subcommand",
    "closest_approach",
    "cmd_singularities",
    "distance_to_curves",
    "parse_fixed",
    "plot_maps",
    "singularity_map",
    "write_csv",
    "write_recording",
]

#: The ``kind`` column of the CSV file.
KINDS = ("algorithmic", "kinematic", "boundary")
#: Default distance [m] under which the reference path counts as close to a singularity.
NEAR = 0.005
#: Refined points count as singular where the measure is this small relative to its median.
_ZERO = 1e-7

_COLORS = {
    "algorithmic": "#d62728",
    "kinematic": "#111111",
    "boundary": "#8c8c8c",
    "reference": "#1f5fd6",
}
# the viewer's background is dark: kinematic points in amber, the reference a lighter blue
_RR_KINEMATIC = (255, 190, 40)
_RR_REFERENCE = (70, 140, 255)


class SingularityMapError(TrepPinError):
    """Bad input to a singularity map: joints, fixed values, ranges or dimensions."""


@dataclass(frozen=True, eq=False)
class SingularityMap:
    r"""Singular sets of one map, in task and joint coordinates.

    Attributes:
        fixed: The held arm joints and their values [rad or m], in arm order.
        algorithmic: Algorithmic singularities in task coordinates [m], each
            curve of shape (N, m).  An isolated point (general measure,
            non-square :math:`J_{vs}`) is a curve of one vertex.
        algorithmic_q: The same curves in arm joint coordinates, (N, n).
        kinematic: Isolated kinematic singularities, tip positions (K, m) [m].
        kinematic_q: The same points in arm joint coordinates, (K, n).
        boundary: Outline of the reachable region (N, m) [m]: pieces of the
            fold curves :math:`\det J_{free} = 0`, then of the joint-limit edges.
        boundary_q: The same curves in arm joint coordinates, (N, n).
        joints: Arm joint names, the order of the columns of the ``*_q`` arrays.
        axes: Task axes, the order of the columns of the task arrays.
        label: Human-readable fixed values, e.g. ``"joint1 = 45°"``.
        measure: ``"det_Jvs"`` (square :math:`J_{vs}`) or ``"det_HPH"``
            (:math:`\det(H_{bm} P H_{bm}^T)`).
        ranges: Grid range of each free joint [rad or m].
        kinematic_curves: Kinematic singularities that form curves (N, m), usually none.
        kinematic_curves_q: The same in arm joint coordinates, (N, n).
    """

    fixed: dict[str, float]
    algorithmic: list[np.ndarray]
    algorithmic_q: list[np.ndarray]
    kinematic: np.ndarray
    kinematic_q: np.ndarray
    boundary: list[np.ndarray]
    boundary_q: list[np.ndarray]
    joints: tuple[str, ...]
    axes: tuple[str, ...]
    label: str
    measure: str = "det_Jvs"
    ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    kinematic_curves: list[np.ndarray] = field(default_factory=list)
    kinematic_curves_q: list[np.ndarray] = field(default_factory=list)

    @property
    def free(self) -> tuple[str, ...]:
        """The joints that span the map, in arm order."""
        return tuple(j for j in self.joints if j not in self.fixed)

    @property
    def name(self) -> str:
        """The fixed values in ASCII, e.g. ``joint1=45deg`` (the CSV's ``map`` column)."""
        text = self.label.replace(" = ", "=").replace("°", "deg").replace(" m", "m")
        return text.replace(", ", ";")

    @property
    def slug(self) -> str:
        """The fixed values as an entity path part, e.g. ``joint1_45deg``."""
        text = self.name.replace("=", "_").replace(";", "__")
        return re.sub(r"[^A-Za-z0-9_.-]+", "_", text)

    def __repr__(self) -> str:
        return f"SingularityMap({self.label}: {_counts(self)})"


# ------------------------------------------------------------------ sampling
class _Sampler:
    """Batch evaluation of a robot's Jacobians over configurations of the free joints."""

    def __init__(self, robot: Robot, q_fixed: np.ndarray, free: np.ndarray):
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.free = free
        self.q_template = q_fixed.copy()
        self.x_template = robot.full_q(robot.xi_eq, q_fixed)
        self.rows = np.array(robot.task.rows)
        self._xcols = robot.arm_q[free]

    def q(self, F: np.ndarray) -> np.ndarray:
        """Arm configurations (N, n) from free-joint values (N, m)."""
        Q = np.tile(self.q_template, (F.shape[0], 1))
        Q[:, self.free] = F
        return Q

    def jacobians(self, F: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``J`` (N, m, n), ``H_bm`` (N, k, n) and tip positions (N, m) [m] at free-joint
        values (N, m), the base at equilibrium (one Pinocchio update each)."""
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
        """Tip positions (N, m) [m] of arm configurations (N, n), base at equilibrium."""
        r = self.robot
        return np.array([r.tip_position(r.xi_eq, q) for q in Q]).reshape(Q.shape[0], r.m)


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


# ---------------------------------------------------------- zero-set finding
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
    out = V.copy()
    if ok.size == 0:
        return out
    A, D = A[ok], B[ok] - A[ok]
    s, t = np.zeros(ok.size), np.ones(ok.size)  # bracket [s, t] in edge units
    fs, ft = fa[ok], fb[ok]
    side = np.zeros(ok.size, dtype=int)
    r = np.full(ok.size, np.nan)  # the last estimate
    active = np.ones(ok.size, dtype=bool)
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
    out[ok] = A + r[:, None] * D
    return out


def _zero_curves(
    xs: np.ndarray, ys: np.ndarray, Z: np.ndarray, f: Callable[[np.ndarray], np.ndarray]
) -> list[np.ndarray]:
    """Zero-level curves of a sampled field, refined onto the zero set of ``f``."""
    gen = contourpy.contour_generator(xs, ys, Z, line_type=contourpy.LineType.Separate)
    lines = [np.asarray(ln, dtype=float) for ln in gen.lines(0.0) if len(ln) >= 2]
    if not lines:
        return []
    V = _refine_on_edges(np.concatenate(lines), xs, ys, Z, f)
    return np.split(V, np.cumsum([len(ln) for ln in lines])[:-1])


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
    C, d = F.shape
    r = residual(F)
    cost = np.sum(r * r, axis=1)
    active = cost > target * target
    eye = np.eye(d)
    for _ in range(iterations):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        Fa = F[idx]
        stencil = np.concatenate(
            [Fa + s * step[None, :] * eye[c] for c in range(d) for s in (1, -1)]
        )
        R = residual(stencil).reshape(d, 2, idx.size, -1)
        Jr = np.moveaxis((R[:, 0] - R[:, 1]) / (2.0 * step[:, None, None]), 0, 2)  # (C, nr, d)
        JtJ = np.swapaxes(Jr, 1, 2) @ Jr
        mu = 1e-12 * np.trace(JtJ, axis1=1, axis2=2)[:, None, None] + 1e-300
        g = np.einsum("crd,cr->cd", Jr, r[idx])
        dx = -np.linalg.solve(JtJ + mu * eye, g[:, :, None])[:, :, 0]
        # at a bound, a step that points out of the box moves along the bound instead
        held = ((Fa <= lo) & (dx < 0.0)) | ((Fa >= hi) & (dx > 0.0))
        if held.any():
            keep = (~held)[:, :, None] & (~held)[:, None, :]
            A = np.where(keep, JtJ + mu * eye, eye)
            dx = np.where(
                held, 0.0, -np.linalg.solve(A, np.where(held, 0.0, g)[:, :, None])[:, :, 0]
            )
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
        small = np.max(np.abs(dx) / step, axis=1) < 1e-6
        active[idx[~accepted | small | (cost[idx] <= target * target)]] = False
    return F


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


def _zeros(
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
        closed = False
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
                closed = True
                break
            pts.append(q)
            if not inside:
                break
            tau_prev, p = tau, q
        halves.append((pts, closed))
        if closed:
            return np.array([p0, *pts, p0])
    forward, backward = halves[0][0], halves[1][0]
    return np.array([*backward[::-1], p0, *forward])


def _runs(mask: np.ndarray, length: int) -> list[slice]:
    """Slices of runs of True in ``mask`` at least ``length`` long."""
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(int), [0]))))
    return [slice(a, b) for a, b in zip(edges[::2], edges[1::2]) if b - a >= length]


def _through_points(
    curves: list[np.ndarray], points: np.ndarray, h: np.ndarray
) -> list[np.ndarray]:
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


# ------------------------------------------------------------ the outline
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


def _outline_runs(P: np.ndarray, cover: _Cover, delta: float) -> list[slice]:
    """Pieces of a candidate curve (task points P) that lie on the outline of the image.

    A vertex is on the outline when a point ``delta`` away along its normal,
    on one side at least, is not covered.  Each run is extended by one
    vertex at both ends, to meet the next piece of the outline.
    """
    n = _normals(P)
    ok = np.any(n != 0.0, axis=1)
    plus = cover.covered(P + delta * n)
    minus = cover.covered(P - delta * n)
    on = ok & ~(plus & minus)
    runs = _runs(on, 2)
    closed = len(P) > 2 and np.allclose(P[0], P[-1], rtol=0.0, atol=1e-12)
    if closed and len(runs) == 1 and runs[0] == slice(0, len(P)):
        return runs
    out = [slice(max(r.start - 1, 0), min(r.stop + 1, len(P))) for r in runs]
    if closed and len(out) > 1 and on[0] and on[-1]:  # a run through the closing point
        first, last = out.pop(0), out.pop()
        out.append((last, first))
    return out


# ------------------------------------------------------------------- the map
def _is_revolute(robot: Robot, joint: str) -> bool:
    shortname = robot.model.joints[robot.model.getJointId(joint)].shortname()
    return "R" in shortname.replace("JointModel", "")


def _format_value(robot: Robot, joint: str, value: float) -> str:
    if _is_revolute(robot, joint):
        return f"{joint} = {math.degrees(value):.6g}°"
    return f"{joint} = {value:.6g} m"


def _check_fixed(robot: Robot, fixed: dict[str, float]) -> dict[str, float]:
    if not isinstance(fixed, dict):
        raise SingularityMapError(
            f"fixed: expected a mapping {{joint: value}}, got {type(fixed).__name__}"
        )
    arm = list(robot.arm_joints)
    for j in fixed:
        if j not in arm:
            raise SingularityMapError(f"fixed: unknown arm joint {j!r}; arm joints are {arm}")
    count = robot.n - robot.m
    if len(fixed) != count:
        raise SingularityMapError(
            f"fixed: expected n - m = {robot.n} - {robot.m} = {count} held arm joints "
            f"(the other {robot.m} span the map), got {len(fixed)}: {list(fixed)}; "
            f"arm joints are {arm}"
        )
    out = {}
    for j in arm:
        if j not in fixed:
            continue
        try:
            v = float(fixed[j])
        except (TypeError, ValueError):
            raise SingularityMapError(f"fixed: {j}: expected a number, got {fixed[j]!r}") from None
        i = arm.index(j)
        lo, hi = robot.q_min[i], robot.q_max[i]
        if not math.isfinite(v):
            raise SingularityMapError(f"fixed: {j}: expected a finite value, got {v}")
        if not lo - 1e-9 <= v <= hi + 1e-9:
            show = (lambda x: f"{math.degrees(x):.4g}°") if _is_revolute(robot, j) else str
            raise SingularityMapError(
                f"fixed: {j} = {show(v)} is outside its joint range [{show(lo)}, {show(hi)}]"
            )
        out[j] = v
    return out


def _free_ranges(
    robot: Robot, free: list[str], ranges: dict[str, tuple[float, float]] | None
) -> list[tuple[float, float]]:
    ranges = dict(ranges or {})
    for j in ranges:
        if j not in free:
            raise SingularityMapError(
                f"ranges: {j!r} is not a free joint of this map; free joints are {free}"
            )
    out = []
    arm = list(robot.arm_joints)
    for j in free:
        i = arm.index(j)
        lo, hi = ranges.get(j, (robot.q_min[i], robot.q_max[i]))
        lo, hi = float(lo), float(hi)
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise SingularityMapError(
                f"{j}: the joint has no finite range [{lo}, {hi}]; give ranges={{{j!r}: (lo, hi)}}"
            )
        if not hi > lo:
            raise SingularityMapError(f"ranges: {j}: expected lo < hi, got ({lo}, {hi})")
        out.append((lo, hi))
    return out


def singularity_map(
    robot: Robot,
    fixed: dict[str, float],
    resolution: int = 400,
    *,
    ranges: dict[str, tuple[float, float]] | None = None,
) -> SingularityMap:
    r"""Algorithmic and kinematic singularities and the workspace boundary of one map.

    Args:
        robot: The robot; the map needs ``m = 2`` task coordinates (a plane).
        fixed: Held arm joints and their values [rad or m]: exactly ``n - m``
            of them, inside their joint ranges.
        resolution: Grid nodes along each free joint (``>= 16``).
        ranges: Grid range of some free joints [rad or m] instead of their
            joint limits, e.g. ``{"joint3": (-math.pi, math.pi)}`` for a
            full turn.

    Raises:
        SingularityMapError: Unknown or wrongly counted fixed joints, values
            outside the joint ranges, a task that is not planar, a bad range
            or resolution, or a :math:`J_{vs}` with more rows than columns.
    """
    if robot.m != 2:
        raise SingularityMapError(
            f"singularity maps are drawn in a plane: expected m = 2 task coordinates, "
            f"got m = {robot.m} ({list(robot.task.axes)})"
        )
    if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)):
        raise SingularityMapError(f"resolution: expected an integer, got {resolution!r}")
    if resolution < 16:
        raise SingularityMapError(f"resolution: expected at least 16 grid nodes, got {resolution}")
    if robot.k > robot.n - robot.m:
        raise SingularityMapError(
            f"J_vs = [J; H_bm] has {robot.m + robot.k} rows and only {robot.n} columns: "
            f"the vibration suppression constraint (7) cannot be met in any configuration "
            f"(expected k <= n - m = {robot.n - robot.m})"
        )
    fixed = _check_fixed(robot, fixed)
    arm = list(robot.arm_joints)
    free = [j for j in arm if j not in fixed]
    free_idx = np.array([arm.index(j) for j in free])
    bounds = _free_ranges(robot, free, ranges)
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    periodic = np.array([_is_revolute(robot, j) for j in free])

    q_fixed = np.zeros(robot.n)
    for j, v in fixed.items():
        q_fixed[arm.index(j)] = v
    sampler = _Sampler(robot, q_fixed, free_idx)
    square = robot.n == robot.m + robot.k
    meas = _Measures(sampler, square)

    xs = np.linspace(lo[0], hi[0], resolution)
    ys = np.linspace(lo[1], hi[1], resolution)
    grid = np.stack(np.meshgrid(xs, ys), axis=-1)  # (ny, nx, 2), grid[j, i] = (xs[i], ys[j])
    fields = {
        key: v.reshape(resolution, resolution, *v.shape[1:])
        for key, v in meas.all(grid.reshape(-1, 2)).items()
    }
    h = np.array([xs[1] - xs[0], ys[1] - ys[0]])

    # algorithmic singularities
    if square:
        alg_F = _zero_curves(xs, ys, fields["algorithmic"], meas.det_Jvs)
    else:
        pts, curves = _zeros(
            grid, fields["algorithmic"], meas.algorithmic_residual, lo, hi, h, periodic
        )
        alg_F = curves + [p[None, :] for p in pts]

    # kinematic singularities: isolated points, and curves where they form curves
    kin_F, kin_curves_F = _zeros(
        grid, fields["kinematic"], meas.kinematic_residual, lo, hi, h, periodic
    )

    # workspace boundary: the outline of the grid's image, made of pieces of the
    # fold curves det J_free = 0 (which hold the kinematic singularities) and of
    # the joint-limit edges
    folds_F = _through_points(_zero_curves(xs, ys, fields["free"], meas.det_free), kin_F, h)
    edges_F = []
    for d, (a, b) in enumerate(bounds):
        if periodic[d] and b - a >= 2.0 * math.pi - 1e-9:
            continue  # a full turn has no edge
        other = ys if d == 0 else xs
        for value in (a, b):
            E = np.empty((resolution, 2))
            E[:, d], E[:, 1 - d] = value, other
            edges_F.append(E)
    cover = _Cover(fields["tip"])
    delta = max(0.25 * cover.cell, 1e-9)
    bnd_q, bnd_p = [], []
    for C in folds_F + edges_F:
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

    if square:  # J_vs = [J; H_bm] is singular where J is: the curves cross there
        alg_F = _through_points(alg_F, kin_F, h)
    alg_q = [sampler.q(C) for C in alg_F]
    kin_q = sampler.q(kin_F) if len(kin_F) else np.empty((0, robot.n))
    kc_q = [sampler.q(C) for C in kin_curves_F]
    return SingularityMap(
        fixed=fixed,
        algorithmic=[sampler.tips(Q) for Q in alg_q],
        algorithmic_q=alg_q,
        kinematic=sampler.tips(kin_q) if len(kin_q) else np.empty((0, robot.m)),
        kinematic_q=kin_q,
        boundary=bnd_p,
        boundary_q=bnd_q,
        joints=tuple(arm),
        axes=tuple(robot.task.axes),
        label=", ".join(_format_value(robot, j, v) for j, v in fixed.items()),
        measure="det_Jvs" if square else "det_HPH",
        ranges={j: (float(a), float(b)) for j, (a, b) in zip(free, bounds)},
        kinematic_curves=[sampler.tips(Q) for Q in kc_q],
        kinematic_curves_q=kc_q,
    )


# --------------------------------------------------------- reference path
def distance_to_curves(points: np.ndarray, curves: Sequence[np.ndarray]) -> np.ndarray:
    """Distance [m] from each point (P, m) to the nearest of the polylines ``curves``.

    A curve of one vertex counts as a point.  Returns ``inf`` when there are no curves.
    """
    points = np.asarray(points, dtype=float)
    curves = [np.asarray(c, dtype=float) for c in curves if len(c)]
    if not curves:
        return np.full(points.shape[0], np.inf)
    A = np.concatenate([c[:-1] if len(c) > 1 else c for c in curves])
    B = np.concatenate([c[1:] if len(c) > 1 else c for c in curves])
    D = B - A
    DD = np.maximum(np.sum(D * D, axis=1), 1e-300)
    out = np.empty(points.shape[0])
    chunk = max(1, 2_000_000 // max(1, A.shape[0]))
    for s in range(0, points.shape[0], chunk):
        P = points[s : s + chunk, None, :]
        t = np.clip(np.sum((P - A) * D, axis=2) / DD, 0.0, 1.0)
        d = P - A - t[:, :, None] * D
        out[s : s + chunk] = np.sqrt(np.min(np.sum(d * d, axis=2), axis=1))
    return out


class Passage(NamedTuple):
    """A stretch of a path within the tolerance of an algorithmic singularity.

    Attributes:
        start: First path time within the tolerance [s].
        end: Last path time within the tolerance [s].
        distance: Closest approach in the stretch [m].
        time: Path time of that closest approach [s].
    """

    start: float
    end: float
    distance: float
    time: float


@dataclass(frozen=True)
class Approach:
    """Where a reference path comes closest to a map's algorithmic singularities.

    Attributes:
        distance: Closest approach [m].
        time: Path time of the closest approach [s].
        point: Reference point there [m].
        passages: The stretches of the path within ``tolerance``, in time order.
        tolerance: The threshold [m].
    """

    distance: float
    time: float
    point: np.ndarray
    passages: list[Passage]
    tolerance: float


def closest_approach(
    smap: SingularityMap,
    reference: np.ndarray,
    times: np.ndarray,
    tolerance: float = NEAR,
    sample: Callable[[float], np.ndarray] | None = None,
) -> Approach | None:
    """Closest approach of a path to the algorithmic singularities of a map.

    Args:
        smap: The map.
        reference: Path points (P, m) [m] at ``times`` (P,) [s].
        tolerance: Distance [m] under which a stretch of the path is reported.
        sample: The path as a function of time, to resample each closest
            approach finely (optional).

    Returns:
        ``None`` when the map has no algorithmic singularity.
    """
    if not smap.algorithmic:
        return None
    reference = np.asarray(reference, dtype=float)
    times = np.asarray(times, dtype=float)
    d = distance_to_curves(reference, smap.algorithmic)
    minima = [int(np.argmin(d))]
    runs = _runs(d < tolerance, 1)
    minima += [r.start + int(np.argmin(d[r])) for r in runs]
    found = {}
    for i in set(minima):
        t, p, dist = float(times[i]), reference[i].copy(), float(d[i])
        if sample is not None and len(times) > 1:
            a, b = times[max(i - 1, 0)], times[min(i + 1, len(times) - 1)]
            ts = np.linspace(a, b, 201)
            ps = np.array([np.asarray(sample(float(u)), dtype=float) for u in ts])
            ds = distance_to_curves(ps, smap.algorithmic)
            j = int(np.argmin(ds))
            if ds[j] < dist:
                t, p, dist = float(ts[j]), ps[j], float(ds[j])
        found[i] = (dist, t, p)
    passages = []
    for r in runs:
        i = r.start + int(np.argmin(d[r]))
        dist, t, _ = found[i]
        passages.append(Passage(float(times[r.start]), float(times[r.stop - 1]), dist, t))
    dist, t, p = found[minima[0]]
    return Approach(dist, t, p, passages, float(tolerance))


# ------------------------------------------------------------------- outputs
def write_csv(path: str | Path, maps: Sequence[SingularityMap]) -> None:
    """Write maps in long format, one row per point.

    Columns: ``map`` (the fixed values, e.g. ``joint1=45deg``), ``kind``
    (``algorithmic``, ``kinematic`` or ``boundary``), ``curve`` (index within
    the map and kind; each isolated kinematic point is a curve of one point,
    kinematic curves follow them), ``point`` (index along the curve),
    ``q_<joint>`` for every arm joint [rad or m], ``p_<axis>`` [m].
    """
    if not maps:
        raise SingularityMapError("write_csv: expected at least one map")
    joints, axes = maps[0].joints, maps[0].axes
    for smap in maps:
        if smap.joints != joints or smap.axes != axes:
            raise SingularityMapError("write_csv: the maps are of different robots or tasks")
    header = [
        "map",
        "kind",
        "curve",
        "point",
        *(f"q_{j}" for j in joints),
        *(f"p_{a}" for a in axes),
    ]
    lines = [",".join(header)]
    for smap in maps:
        groups = {
            "algorithmic": list(zip(smap.algorithmic_q, smap.algorithmic)),
            "kinematic": [
                (q[None, :], p[None, :]) for q, p in zip(smap.kinematic_q, smap.kinematic)
            ]
            + list(zip(smap.kinematic_curves_q, smap.kinematic_curves)),
            "boundary": list(zip(smap.boundary_q, smap.boundary)),
        }
        for kind in KINDS:
            for c, (Q, P) in enumerate(groups[kind]):
                values = np.hstack((Q, P))
                for i, row in enumerate(values):
                    lines.append(
                        f"{smap.name},{kind},{c},{i}," + ",".join(f"{v:.12g}" for v in row.tolist())
                    )
    Path(path).write_text("\n".join(lines) + "\n")


def _limits(maps: Sequence[SingularityMap], reference: np.ndarray | None) -> tuple:
    pts = [c for m in maps for c in (*m.boundary, *m.algorithmic) if len(c)]
    pts += [m.kinematic for m in maps if len(m.kinematic)]
    if reference is not None:
        pts.append(reference)
    P = np.concatenate(pts) if pts else np.zeros((1, 2))
    lo, hi = P.min(axis=0), P.max(axis=0)
    pad = 0.05 * max(float(np.max(hi - lo)), 1e-3)
    return (lo[0] - pad, hi[0] + pad), (lo[1] - pad, hi[1] + pad)


def plot_maps(
    path_png: str | Path,
    maps: Sequence[SingularityMap],
    reference: np.ndarray | None = None,
    title: str = "",
) -> None:
    """Draw the maps side by side, like Fig. 2 (a), (b) of the paper; write a PNG.

    Each subplot shows the workspace boundary (grey), the algorithmic
    singularities (red), the kinematic ones (black) and, on top, the
    reference path (blue, dashed) with its start marked.  Equal aspect,
    shared axes in metres.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    if not maps:
        raise SingularityMapError("plot_maps: expected at least one map")
    cols = min(len(maps), 3)
    rows = math.ceil(len(maps) / cols)
    fig, axs = plt.subplots(
        rows, cols, figsize=(max(5.2 * cols, 7.8), 5.0 * rows + 1.1), squeeze=False,
        sharex=True, sharey=True, layout="constrained",
    )  # fmt: skip
    xlim, ylim = _limits(maps, reference)
    ax_names = maps[0].axes
    handles = {}
    for n, (ax, smap) in enumerate(zip(axs.flat, maps)):
        for c in smap.boundary:
            (handles["boundary"],) = ax.plot(
                c[:, 0], c[:, 1], color=_COLORS["boundary"], lw=0.9,
                label=f"workspace boundary ({', '.join(smap.fixed)} held)",
            )  # fmt: skip
        alg_label = (
            "algorithmic singularity (det J_vs = 0)"
            if smap.measure == "det_Jvs"
            else "algorithmic singularity (det H_bm P H_bmᵀ = 0)"
        )
        for c in smap.algorithmic:
            style = dict(lw=1.8) if len(c) > 1 else dict(ls="none", marker="D", ms=6)
            (handles["algorithmic"],) = ax.plot(
                c[:, 0], c[:, 1], color=_COLORS["algorithmic"], label=alg_label, **style
            )
        for c in smap.kinematic_curves:
            (handles["kinematic"],) = ax.plot(
                c[:, 0], c[:, 1], color=_COLORS["kinematic"], lw=2.2,
                label="kinematic singularity (det J Jᵀ = 0)",
            )  # fmt: skip
        if len(smap.kinematic):
            (handles["kinematic"],) = ax.plot(
                smap.kinematic[:, 0], smap.kinematic[:, 1], ls="none", marker="o", ms=7,
                mfc=_COLORS["kinematic"], mec="white", mew=1.2, zorder=5,
                label="kinematic singularity (det J Jᵀ = 0)",
            )  # fmt: skip
        if reference is not None and len(reference):
            (handles["reference"],) = ax.plot(
                reference[:, 0], reference[:, 1], color=_COLORS["reference"], lw=1.5, ls="--",
                label="reference path", zorder=6,
            )  # fmt: skip
            (handles["start"],) = ax.plot(
                reference[0, 0], reference[0, 1], ls="none", marker="o", ms=7,
                mfc=_COLORS["reference"], mec="white", mew=1.0, zorder=7, label="start of the path",
            )  # fmt: skip
        (handles["origin"],) = ax.plot(
            0.0, 0.0, marker="+", ms=9, color="0.35", ls="none", zorder=4, label="world origin"
        )
        letter = chr(ord("a") + n) if n < 26 else str(n)
        ax.set_title(f"({letter}) {smap.label}")
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.set_xlabel(f"{ax_names[0]} [m]")
        ax.set_ylabel(f"{ax_names[1]} [m]")
        ax.tick_params(labelbottom=True, labelleft=True)
    for ax in list(axs.flat)[len(maps) :]:
        ax.set_visible(False)
    order = [
        k
        for k in ("algorithmic", "kinematic", "boundary", "reference", "start", "origin")
        if k in handles
    ]
    fig.legend(
        [handles[k] for k in order], [handles[k].get_label() for k in order],
        loc="outside lower center", ncols=min(3 if cols > 1 else 2, len(order)), frameon=False,
    )  # fmt: skip
    if title:
        fig.suptitle(title, fontsize="large")
        fig.get_layout_engine().set(h_pad=0.08)  # room between the title and the subplots'
    fig.savefig(path_png, dpi=130)
    plt.close(fig)


def _world(points: np.ndarray, axes: Sequence[str]) -> np.ndarray:
    """Task coordinates (N, m) -> world points (N, 3), the other axes at 0."""
    out = np.zeros((points.shape[0], 3))
    out[:, [AXES.index(a) for a in axes]] = points
    return out


def write_recording(
    path_rrd: str | Path,
    maps: Sequence[SingularityMap],
    reference: np.ndarray | None,
    name: str,
) -> None:
    """Write the maps as a Rerun recording (``.rrd``), one top view per map.

    Entities: ``/singularities/<map>/algorithmic`` (line strips, isolated
    points as points), ``.../kinematic`` (points), ``.../kinematic_curves``,
    ``.../boundary`` (line strips); ``/reference/path`` and
    ``/reference/start``; ``/docs/summary``.  Everything is static, in world
    coordinates [m] (task plane at 0 along the other axis).
    """
    import rerun as rr
    import rerun.blueprint as rrb

    from .recording import APPLICATION_ID, recording_id

    if not maps:
        raise SingularityMapError("write_recording: expected at least one map")
    axes = maps[0].axes
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id(f"{name}/singularities"))
    views = []
    xlim, ylim = _limits(maps, reference)
    centre2 = np.array([0.5 * (xlim[0] + xlim[1]), 0.5 * (ylim[0] + ylim[1])])
    span = max(xlim[1] - xlim[0], ylim[1] - ylim[0])
    centre = _world(centre2[None, :], axes)[0]
    up_axis = _world(np.array([[0.0, 1.0]]), axes)[0]
    normal = np.cross(_world(np.array([[1.0, 0.0]]), axes)[0], up_axis)
    for smap in maps:
        views.append(
            rrb.Spatial3DView(
                name=f"{smap.label}",
                origin="/",
                contents=[f"+ /singularities/{smap.slug}/**", "+ /reference/**"],
                eye_controls=rrb.EyeControls3D(
                    kind=rrb.Eye3DKind.Orbital,
                    position=centre + 1.25 * span * normal - 1e-3 * span * up_axis,
                    look_target=centre,
                    eye_up=up_axis,
                ),
                line_grid=rrb.LineGrid3D(
                    visible=True, spacing=0.05, plane=rr.components.Plane3D(normal)
                ),
            )
        )
    blueprint = rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(*views),
            rrb.TextDocumentView(name="Summary", origin="/docs/summary"),
            row_shares=[4, 1],
        ),
        rrb.TimePanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        auto_views=False,
        auto_layout=False,
    )
    rec.save(path_rrd, default_blueprint=blueprint)
    try:
        rec.send_recording_name(f"{name} singularities")
        thin, thick = rr.Radius.ui_points(1.2), rr.Radius.ui_points(2.2)
        for smap in maps:
            base = f"singularities/{smap.slug}"
            curves = [c for c in smap.algorithmic if len(c) > 1]
            points = [c for c in smap.algorithmic if len(c) == 1]
            if curves:
                rec.log(
                    f"{base}/algorithmic",
                    rr.LineStrips3D(
                        [_world(c, axes) for c in curves], colors=(214, 39, 40), radii=thick
                    ),
                    static=True,
                )
            if points:
                rec.log(
                    f"{base}/algorithmic_points",
                    rr.Points3D(_world(np.concatenate(points), axes), colors=(214, 39, 40),
                                radii=rr.Radius.ui_points(5.0)),
                    static=True,
                )  # fmt: skip
            if len(smap.kinematic):
                rec.log(
                    f"{base}/kinematic",
                    rr.Points3D(_world(smap.kinematic, axes), colors=_RR_KINEMATIC,
                                radii=rr.Radius.ui_points(6.0)),
                    static=True,
                )  # fmt: skip
            if smap.kinematic_curves:
                rec.log(
                    f"{base}/kinematic_curves",
                    rr.LineStrips3D([_world(c, axes) for c in smap.kinematic_curves],
                                    colors=_RR_KINEMATIC, radii=thick),
                    static=True,
                )  # fmt: skip
            if smap.boundary:
                rec.log(
                    f"{base}/boundary",
                    rr.LineStrips3D([_world(c, axes) for c in smap.boundary],
                                    colors=(165, 165, 165), radii=thin),
                    static=True,
                )  # fmt: skip
        if reference is not None and len(reference):
            ref = _world(np.asarray(reference, dtype=float), axes)
            rec.log(
                "reference/path",
                rr.LineStrips3D([ref], colors=_RR_REFERENCE, radii=rr.Radius.ui_points(1.6)),
                static=True,
            )
            rec.log(
                "reference/start",
                rr.Points3D(ref[:1], colors=_RR_REFERENCE, radii=rr.Radius.ui_points(6.0)),
                static=True,
            )
        rec.log(
            "docs/summary",
            rr.TextDocument(_summary_markdown(name, maps), media_type=rr.MediaType.MARKDOWN),
            static=True,
        )
        rec.flush()
    finally:
        rec.disconnect()


def _summary_markdown(name: str, maps: Sequence[SingularityMap]) -> str:
    lines = [
        f"# Singularity maps of {name}",
        "",
        "Red: algorithmic singularities (det J_vs = 0); amber: kinematic singularities; grey: "
        "workspace boundary for the held joints; blue: reference path (dot: its start).",
        "",
    ]
    for smap in maps:
        lines.append(f"- **{smap.label}**: {_counts(smap)}")
    return "\n".join(lines) + "\n"


def _plural(count: int, word: str) -> str:
    return f"{count} {word}" + ("" if count == 1 else "s")


def _counts(smap: SingularityMap) -> str:
    alg_curves = sum(1 for c in smap.algorithmic if len(c) > 1)
    alg_points = sum(1 for c in smap.algorithmic if len(c) == 1)
    vertices = sum(len(c) for c in smap.algorithmic if len(c) > 1)
    parts = [f"{_plural(alg_curves, 'algorithmic curve')} ({_plural(vertices, 'point')})"]
    if alg_points:
        parts.append(_plural(alg_points, "isolated algorithmic point"))
    parts.append(_plural(len(smap.kinematic), "kinematic point"))
    if smap.kinematic_curves:
        parts.append(_plural(len(smap.kinematic_curves), "kinematic curve"))
    parts.append(_plural(len(smap.boundary), "boundary curve"))
    return ", ".join(parts)


def _approach_text(distance: float, t: float) -> str:
    if distance < 1e-5:  # below the resolution of the sampled path
        return f"crosses at t = {t:.3f} s"
    return f"closest {distance * 1e3:.2f} mm at t = {t:.3f} s"


# -------------------------------------------------------------- command line
def parse_fixed(items: Sequence[str] | None, robot: Robot) -> list[dict[str, float]]:
    """``--fixed`` values -> one dict {joint: value [rad or m]} per map.

    Each item is ``JOINT=V[,V...]``, several joints in one item separated by
    commas (``joint1=0,45,joint2=10``) or in repeated options; values are in
    degrees for revolute joints and metres for prismatic ones.  Several
    values of a joint make several maps (all combinations).
    """
    values: dict[str, list[float]] = {}
    arm = list(robot.arm_joints)
    expected = "expected JOINT=DEG[,DEG...], e.g. joint1=0,45"
    for item in items or []:
        joint = None
        for token in (t.strip() for t in item.split(",")):
            if "=" in token:
                joint, _, token = (s.strip() for s in token.partition("="))
                if not joint:
                    raise SingularityMapError(f"--fixed {item!r}: missing joint name; {expected}")
                if joint not in arm:
                    raise SingularityMapError(
                        f"--fixed {item!r}: unknown arm joint {joint!r}; arm joints are {arm}"
                    )
                if joint in values:
                    raise SingularityMapError(f"--fixed {item!r}: joint {joint!r} given twice")
                values[joint] = []
            if joint is None:
                raise SingularityMapError(f"--fixed {item!r}: {expected}")
            try:
                v = float(token)
            except ValueError:
                raise SingularityMapError(
                    f"--fixed {item!r}: {token!r} is not a number; {expected}"
                ) from None
            if not math.isfinite(v):
                raise SingularityMapError(
                    f"--fixed {item!r}: expected finite values, got {token!r}"
                )
            values[joint].append(math.radians(v) if _is_revolute(robot, joint) else v)
    joints = [j for j in arm if j in values]
    return [dict(zip(joints, combo)) for combo in itertools.product(*(values[j] for j in joints))]


def add_subcommand(subparsers) -> None:
    """Add ``singularities RECIPE [--fixed ..] [--resolution N] [--out DIR]`` to a CLI."""
    p = subparsers.add_parser(
        "singularities",
        help="map the algorithmic and kinematic singularities of a recipe's robot (Fig. 2)",
        description=(
            "Draw where det J_vs = 0 (algorithmic) and det(J J^T) = 0 (kinematic singularities) "
            "lie in the task workspace, for held values of n - m arm joints, with the recipe's "
            "reference path on top. Writes singularities.png, .csv and .rrd."
        ),
    )
    p.add_argument("recipe", type=Path, help="YAML recipe file")
    p.add_argument(
        "--fixed",
        action="append",
        metavar="JOINT=DEG[,DEG...]",
        help="held joints and their values (degrees; metres for prismatic joints), one map per "
        "value, e.g. --fixed joint1=0,45; repeat for more joints "
        "(default: the first n - m arm joints at the recipe's initial values)",
    )
    p.add_argument(
        "--resolution", type=int, default=400, help="grid nodes per free joint (default: 400)"
    )
    p.add_argument(
        "--full-turn",
        action="store_true",
        help="sweep revolute free joints over a full turn instead of their joint limits",
    )
    p.add_argument(
        "--tolerance",
        type=float,
        default=NEAR * 1e3,
        metavar="MM",
        help=f"report where the path comes this close to an algorithmic singularity "
        f"(default: {NEAR * 1e3:g} mm)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: runs/singularities-<recipe name>)",
    )
    p.set_defaults(func=cmd_singularities)


def _reference(exp) -> tuple[np.ndarray, np.ndarray]:
    duration = float(exp.path.duration)
    times = np.linspace(0.0, duration, max(201, int(math.ceil(duration * 100.0)) + 1))
    return times, np.array([exp.path.sample(float(t))[0] for t in times])


def cmd_singularities(args) -> int:
    """``trep-pin singularities``: maps of a recipe's robot with its reference path."""
    from .recipe import build_experiment, load_recipe

    t0 = time.perf_counter()
    recipe = load_recipe(args.recipe)
    exp = build_experiment(recipe)
    robot = exp.robot
    arm = list(robot.arm_joints)
    if args.fixed:
        fixed_sets = parse_fixed(args.fixed, robot)
    else:
        count = max(robot.n - robot.m, 0)
        fixed_sets = [{j: float(exp.q0[i]) for i, j in enumerate(arm[:count])}]
    tolerance = float(getattr(args, "tolerance", NEAR * 1e3)) * 1e-3
    if not tolerance > 0.0:
        raise SingularityMapError(
            f"--tolerance: expected a positive distance [mm], got {args.tolerance}"
        )
    ranges = None
    if getattr(args, "full_turn", False):
        ranges = {j: (-math.pi, math.pi) for j in arm if _is_revolute(robot, j)}
    maps = []
    for fixed in fixed_sets:
        rng = None
        if ranges is not None:
            rng = {j: r for j, r in ranges.items() if j not in fixed}
        maps.append(singularity_map(robot, fixed, args.resolution, ranges=rng))
    t_maps = time.perf_counter() - t0
    times, reference = _reference(exp)

    out = Path(args.out) if args.out is not None else Path("runs") / f"singularities-{recipe.name}"
    if out.exists() and not out.is_dir():
        raise SingularityMapError(f"{out}: output path exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    png, csv, rrd = out / "singularities.png", out / "singularities.csv", out / "singularities.rrd"
    title = f"{recipe.name}: singularities in the workspace (base at equilibrium)"
    plot_maps(png, maps, reference, title)
    write_csv(csv, maps)
    write_recording(rrd, maps, reference, recipe.name)

    free = ", ".join(maps[0].free)
    print(
        f"{recipe.name}: {len(maps)} singularity map(s) of {robot!r}, "
        f"{args.resolution} x {args.resolution} grid over {free}, in {t_maps:.2f} s"
    )
    for smap in maps:
        print(f"  {smap.label}: {_counts(smap)}")
        a = closest_approach(smap, reference, times, tolerance, lambda t: exp.path.sample(t)[0])
        if a is None:
            print("    reference path: no algorithmic singularity in this map")
            continue
        where = f"({', '.join(f'{v:.3f}' for v in a.point)}) m"
        print(
            f"    reference path vs algorithmic singularities: "
            f"{_approach_text(a.distance, a.time)}, {where}"
        )
        if a.passages:
            spans = "; ".join(
                f"[{ps.start:.3f}, {ps.end:.3f}] s ({_approach_text(ps.distance, ps.time)})"
                for ps in a.passages
            )
            print(f"    within {tolerance * 1e3:g} mm for t in {spans}")
    print(f"  files: {png}, {csv.name}, {rrd.name}")
    sys.stdout.flush()
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the sub-command on its own (``python -m trep_pin.singularities RECIPE ...``)."""
    parser = argparse.ArgumentParser(prog="trep-pin")
    add_subcommand(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["singularities", *(sys.argv[1:] if argv is None else argv)])
    try:
        return args.func(args)
    except TrepPinError as exc:
        print(f"trep-pin: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
